"""Exact sensor logs of a RIGID boom following a prescribed motion (no dynamics): the
kinematic ground truth of the analytic tests and of the benchmark logs (independent of the
flexible-boom simulator and of every estimator).

Each segment i is a rigid link with inclination theta_i(t); a point at fraction p of segment i is
r = (0, h0) + sum_{j<i} L_j e(theta_j) + p L_i e(theta_i), e = (cos, sin); its acceleration
comes from the chain (:func:`tcpest.rigid_chain.chain_acceleration`). Sensors follow the project's
conventions (tcpest.conventions.specific_force).
"""
from __future__ import annotations

import numpy as np

from tcpest.conventions import specific_force
from tcpest.log import LogMeta, SensorLog
from tcpest.rigid_chain import chain_acceleration, chain_levers, rigid_body_tcp


def rigid_boom_log(boom, t, theta, theta_dot, theta_ddot, *, gyro_bias=0.0, accel_bias=0.0,
                   tcp_accel_bias=(0.0, 0.0), noise_f=0.0, noise_omega=0.0, seed=0, tcp=True,
                   tcp_omega=False) -> SensorLog:
    """SensorLog of a rigid boom following theta(t) (n, N) with exact derivatives.

    gyro_bias / accel_bias: scalar or (N,) added to every segment gyro / both accel axes;
    tcp_accel_bias: (b_xi, b_zeta) of the TCP accelerometer; white noise std noise_f (m/s^2)
    and noise_omega (rad/s), seeded.
    """
    t = np.asarray(t, float)
    theta, thd, thdd = (np.asarray(a, float).reshape(t.shape[0], -1)
                        for a in (theta, theta_dot, theta_ddot))
    n, N = theta.shape
    boom.check_segments(N, "theta")
    L = np.asarray(boom.segment_lengths)
    rng = np.random.default_rng(seed)
    levers = chain_levers(L, [boom.imu_fraction(i + 1) for i in range(N)], tcp=True)
    ax, ay = chain_acceleration(theta, thd, thdd, levers)  # (n, N + 1), the last the TCP
    fx_all, fz_all = specific_force(theta[:, np.r_[:N, N - 1]], ax, ay)
    f_xi, f_zeta = np.ascontiguousarray(fx_all[:, :N]), np.ascontiguousarray(fz_all[:, :N])
    f_xi += accel_bias + noise_f * rng.standard_normal((n, N))
    f_zeta += accel_bias + noise_f * rng.standard_normal((n, N))
    omega = thd + gyro_bias + noise_omega * rng.standard_normal((n, N))
    x_tcp, y_tcp = rigid_body_tcp(theta, L, boom.base_height)
    truth = {"true_y_tcp": y_tcp, "true_x_tcp": x_tcp}
    truth.update({f"true_theta{i + 1}": theta[:, i] for i in range(N)})
    kw = {}
    if tcp:
        kw["tcp_f_xi"] = fx_all[:, N] + tcp_accel_bias[0] + noise_f * rng.standard_normal(n)
        kw["tcp_f_zeta"] = fz_all[:, N] + tcp_accel_bias[1] + noise_f * rng.standard_normal(n)
        if tcp_omega:
            kw["tcp_omega"] = thd[:, -1] + noise_omega * rng.standard_normal(n)
    dt = float(np.median(np.diff(t))) if n > 1 else 0.01
    meta = LogMeta(source="<synthetic rigid boom>", format="synthetic", dt=dt,
                   time_base="synthetic uniform grid")
    return SensorLog(t=t, f_xi=f_xi, f_zeta=f_zeta, omega=omega, truth=truth, meta=meta, **kw)


def sine_motion(t, theta0, amp, freq):
    """theta_i = theta0_i + amp_i sin(2 pi f_i t) with exact derivatives; returns 3 (n, N) arrays."""
    t = np.asarray(t, float)[:, None]
    theta0, amp, freq = (np.atleast_1d(np.asarray(a, float)) for a in (theta0, amp, freq))
    w = 2 * np.pi * freq
    th = theta0 + amp * np.sin(w * t)
    thd = amp * w * np.cos(w * t)
    thdd = -amp * w ** 2 * np.sin(w * t)
    return th, thd, thdd
