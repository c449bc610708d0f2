"""Exact sensor logs of a RIGID boom following a prescribed motion (no dynamics): the
kinematic ground truth of the analytic tests and of the benchmark logs (independent of the
flexible-boom simulator and of every estimator).

Each segment i is a rigid link with inclination theta_i(t); a point at fraction p of segment i is
r = (0, h0) + sum_{j<i} L_j e(theta_j) + p L_i e(theta_i), e = (cos, sin). Its acceleration is
sum L (theta_dd e_perp - theta_d^2 e) with e_perp = (-sin, cos). Sensors follow the project's
conventions (tcpest.conventions.specific_force).
"""
from __future__ import annotations

import numpy as np

from tcpest.conventions import specific_force
from tcpest.estimate.kinematics import rigid_body_tcp
from tcpest.log import LogMeta, SensorLog


def _point_acc(L, frac_last, theta, thd, thdd, i):
    """Acceleration (ax, ay) of the point at fraction frac_last of segment i (0-based)."""
    ax = np.zeros(theta.shape[0])
    ay = np.zeros(theta.shape[0])
    for j in range(i + 1):
        lj = L[j] * (frac_last if j == i else 1.0)
        c, s = np.cos(theta[:, j]), np.sin(theta[:, j])
        ax += lj * (-thdd[:, j] * s - thd[:, j] ** 2 * c)
        ay += lj * (thdd[:, j] * c - thd[:, j] ** 2 * s)
    return ax, ay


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
    f_xi = np.empty((n, N))
    f_zeta = np.empty((n, N))
    for i in range(N):
        ax, ay = _point_acc(L, boom.imu_fraction(i + 1), theta, thd, thdd, i)
        f_xi[:, i], f_zeta[:, i] = specific_force(theta[:, i], ax, ay)
    f_xi += accel_bias + noise_f * rng.standard_normal((n, N))
    f_zeta += accel_bias + noise_f * rng.standard_normal((n, N))
    omega = thd + gyro_bias + noise_omega * rng.standard_normal((n, N))
    x_tcp, y_tcp = rigid_body_tcp(theta, L, boom.base_height)
    truth = {"true_y_tcp": y_tcp, "true_x_tcp": x_tcp}
    truth.update({f"true_theta{i + 1}": theta[:, i] for i in range(N)})
    kw = {}
    if tcp:
        ax, ay = _point_acc(L, 1.0, theta, thd, thdd, N - 1)
        fx, fz = specific_force(theta[:, -1], ax, ay)
        kw["tcp_f_xi"] = fx + tcp_accel_bias[0] + noise_f * rng.standard_normal(n)
        kw["tcp_f_zeta"] = fz + tcp_accel_bias[1] + noise_f * rng.standard_normal(n)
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
