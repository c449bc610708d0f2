"""Exact sensor logs of a RIGID boom on a slewing turret, from 3D positions and orientations: the
one slewing oracle of the tests (the simulator's sensor model, the slewing compensation, the
3-axis readers and writers, the benchmark's one-hour slewing log).

Independent of tcpest's simulator and of the rotating-frame formulas it and the compensation
use (centripetal, tangential, Coriolis terms are never written down here): the IMUs' world
positions and orientations are functions of time (the turret turned by psi(t) about the
vertical Y, the planar chain of theta_i(t) in the turned plane, each IMU frame turned by its
mounting rotation R_n(offset) R_xi(roll) R_zeta(yaw), built with scipy's intrinsic Euler
angles), differentiated by 8th-order central differences in time: accelerometers read
R_ws^T (d^2 p/dt^2 + g Y), gyros the vee of R_ws^T dR_ws/dt. World frame: X the boom plane's
x0 at psi = 0, Y up, Z = X x Y (the boom-plane normal n at psi = 0); psi counter-clockwise seen
from above, about +Y.

Motions are callables of time (s): ``theta(t) -> (n, N)`` (rad; :func:`joint_sines`,
:func:`luffing`, :func:`static`), ``psi(t) -> (n,)`` (rad; :func:`ramp_slews` with the
minimum-jerk ramps of ``tcpest simulate --slew``, :func:`erf_slews`). Accuracy: differences of
step ``H`` = 2 ms, truncation negligible for smooth motions (the ramps' sixth derivative jumps:
below 1e-9 m/s^2), round-off about 1e-8 m/s^2 (1e-9 rad of an inclination) and 1e-12 rad/s.
"""
from __future__ import annotations

import dataclasses

import numpy as np
from scipy.special import erf
from scipy.spatial.transform import Rotation

from tcpest.log import LogMeta, SensorLog

G = 9.81  # m/s^2 (the value tcpest uses everywhere)
H = 2e-3  # s, difference step
#: 8th-order central difference weights of the first and second derivative, offsets -4..4
D1 = np.array([1 / 280, -4 / 105, 1 / 5, -4 / 5, 0, 4 / 5, -1 / 5, 4 / 105, -1 / 280])
D2 = np.array([-1 / 560, 8 / 315, -1 / 5, 8 / 5, -205 / 72, 8 / 5, -1 / 5, 8 / 315, -1 / 560])
#: samples per block of the differences (bounds the memory of long logs)
BLOCK = 20_000


def with_slew_axis_offset(boom, offset: float):
    """The boom with ``[boom].slew_axis_offset`` = ``offset`` (m)."""
    return dataclasses.replace(boom, slew_axis_offset=float(offset))


# ------------------------------------------------------------------------------------ motions
def ramp_slews(slews):
    """psi(t) of slews [(t_start, rate, hold_s[, ramp_s = 3]), ...] (s, rad/s), the order of
    ``--slew``: the rate ramps from rest to ``rate`` in ramp_s (minimum jerk, s(u) = 10u^3 -
    15u^4 + 6u^5), holds, and ramps back; psi the exact integral (S(u) = 2.5u^4 - 3u^5 + u^6),
    0 before the first slew."""
    slews = [tuple(s) + (3.0,) * (4 - len(s)) for s in slews]

    def S(u):
        u = np.clip(u, 0.0, 1.0)
        return u ** 4 * (2.5 - 3.0 * u + u * u)

    def psi(t):
        t = np.asarray(t, float)
        out = np.zeros(t.shape)
        for t0, rate, hold, ramp in slews:
            up, down = (t - t0) / ramp, (t - t0 - ramp - hold) / ramp
            out += rate * (ramp * S(up) + np.clip(t - t0 - ramp, 0.0, hold)
                           + ramp * (np.clip(down, 0.0, 1.0) - S(down)))
        return out
    return psi


def erf_slews(slews, width=1.0):
    """psi(t) of slews [(t_a, t_b, rate), ...]: Omega = rate/2 (erf((t - t_a)/w) -
    erf((t - t_b)/w)), a smooth (C-infinity) ramp up at t_a and down at t_b; psi its exact
    integral, 0 long before the first slew."""
    def F(x):  # int erf(x/w) dx
        return x * erf(x / width) + width / np.sqrt(np.pi) * np.exp(-(x / width) ** 2)

    def psi(t):
        t = np.asarray(t, float)
        return sum(0.5 * r * (F(t - a) - F(t - b)) for a, b, r in slews)
    return psi


def joint_sines(theta0, amp, freq, phase=0.0):
    """theta(t) = theta0 + amp sin(2 pi f t + phase) per segment, (n, N)."""
    theta0, amp, freq, phase = (np.atleast_1d(np.asarray(v, float)) for v in
                                (theta0, amp, freq, phase))
    return lambda t: theta0 + amp * np.sin(2 * np.pi * freq * np.asarray(t, float)[:, None] + phase)


def luffing(theta0, amp, period):
    """theta(t) = theta0 + amp (1 - cos(2 pi t / period)) / 2 per segment, (n, N): a slow
    luffing move from theta0 and back."""
    theta0, amp, period = (np.atleast_1d(np.asarray(a, float)) for a in (theta0, amp, period))
    return lambda t: theta0 + amp * (1 - np.cos(2 * np.pi * np.asarray(t, float)[:, None]
                                                / period)) / 2


def static(theta0):
    """theta(t) = theta0 at all times, (n, N)."""
    theta0 = np.atleast_1d(np.asarray(theta0, float))
    return lambda t: np.tile(theta0, (np.asarray(t).size, 1))


# --------------------------------------------------------------------------------- the oracle
def _chain_points(boom, theta):
    """(n, N+1, 2) in-plane positions (x from joint 1, y with base_height) of the segment IMUs
    and the TCP of a rigid chain of inclinations theta (n, N), joint offsets D_i included."""
    L = np.asarray(boom.segment_lengths, float)
    D = np.zeros(len(L)) if boom.joint_offsets is None else np.asarray(boom.joint_offsets, float)
    e = np.stack([np.cos(theta), np.sin(theta)], -1)  # (n, N, 2)
    nv = np.stack([-np.sin(theta), np.cos(theta)], -1)
    joint = np.zeros(theta.shape + (2,))
    for i in range(1, len(L)):
        joint[:, i] = joint[:, i - 1] + L[i - 1] * e[:, i - 1] + D[i] * nv[:, i]
    frac = np.array([boom.imu_fraction(i + 1) for i in range(len(L))])
    pts = joint + (frac * L)[None, :, None] * e
    tcp = joint[:, -1] + L[-1] * e[:, -1]
    out = np.concatenate([pts, tcp[:, None]], axis=1)
    out[..., 1] += boom.base_height
    return out


def _frames(boom, theta_f, psi_f, t, axis_offset, mount):
    """World positions (n, S, 3) and sensor orientations R_ws (n, S, 3, 3) of the S = N+1 IMUs."""
    th = theta_f(t)
    th = np.concatenate([th, th[:, -1:]], axis=1)  # the TCP IMU on the last segment
    p2 = _chain_points(boom, th[:, :-1])
    ps = np.asarray(psi_f(t), float) * np.ones(t.shape)
    turret = Rotation.from_euler("Y", ps[:, None]).as_matrix()  # (n, 3, 3), about +Y
    local = np.stack([p2[..., 0] + axis_offset, p2[..., 1], np.zeros(p2.shape[:2])], -1)
    pos = np.einsum("nij,nsj->nsi", turret, local)
    incl = Rotation.from_euler("Z", th.reshape(-1, 1)).as_matrix().reshape(th.shape + (3, 3))
    R = turret[:, None] @ incl @ mount[None]
    return pos, R


def _readings(boom, theta, psi, t, axis_offset, mount):
    """Noise-free specific force f and body rate w (n, S, 3) in sensor axes (xi, zeta, n)."""
    acc = 0.0
    Rdot = 0.0
    for k, (c1, c2) in enumerate(zip(D1, D2)):
        pos, Rk = _frames(boom, theta, psi, t + (k - 4) * H, axis_offset, mount)
        acc = acc + c2 * pos
        Rdot = Rdot + c1 * Rk
        if k == 4:
            R = Rk
    f = np.einsum("nsji,nsj->nsi", R, acc / (H * H) + np.array([0.0, G, 0.0]))
    W = np.swapaxes(R, -1, -2) @ (Rdot / H)  # skew(omega) in sensor axes
    return f, np.stack([W[..., 2, 1], W[..., 0, 2], W[..., 1, 0]], -1)


def slewing_rigid_log(boom, t, theta, psi=None, *, axis_offset=None, offsets=None, roll=None,
                      yaw=None, accel_bias=0.0, gyro_bias=0.0, noise_f=0.0, noise_omega=0.0,
                      seed=0, axes3=True, tcp=True, tcp_omega=True) -> SensorLog:
    """SensorLog of a rigid boom following theta(t) (callable -> (n, N), rad) on a turret at
    slew angle psi(t) (callable -> (n,), rad; None: no slewing), joint 1 ``axis_offset`` m from
    the slewing axis (default the boom's ``slew_axis_offset``).

    ``offsets``, ``roll``, ``yaw``: (N+1,) mounting angles in rad of the segment IMUs and the TCP
    IMU (R = R_n(offset) R_xi(roll) R_zeta(yaw)); ``accel_bias``, ``gyro_bias``: scalars or
    (N+1, 3) per IMU (the TCP last) and axis (xi, zeta, n); white noise std ``noise_f``
    (m/s^2) and ``noise_omega`` (rad/s), seeded. ``axes3`` False: the planar channels only;
    ``tcp`` False: no TCP IMU; ``tcp_omega`` False: a TCP accelerometer without gyro. Truth:
    true_y_tcp, true_x_tcp (in the turning plane, x from joint 1), true_theta{i},
    true_theta_tcp, true_slew_angle, true_slew_rate.
    """
    t = np.asarray(t, float)
    psi = psi if psi is not None else (lambda x: np.zeros(np.shape(x)))
    axis_offset = boom.slew_axis_offset if axis_offset is None else axis_offset
    n, N = t.size, boom.n_segments
    S = N + 1
    ang = [np.zeros(S) if a is None else np.asarray(a, float) for a in (offsets, roll, yaw)]
    mount = Rotation.from_euler("ZXY", np.column_stack(ang)).as_matrix()  # intrinsic n, xi, zeta
    f, w = np.empty((n, S, 3)), np.empty((n, S, 3))
    for a in range(0, n, BLOCK):
        f[a:a + BLOCK], w[a:a + BLOCK] = _readings(boom, theta, psi, t[a:a + BLOCK], axis_offset,
                                                   mount)
    rng = np.random.default_rng(seed)
    f = f + accel_bias + noise_f * rng.standard_normal(f.shape)
    w = w + gyro_bias + noise_omega * rng.standard_normal(w.shape)
    th = theta(t)
    p = _chain_points(boom, th)
    rate = sum(c * np.asarray(psi(t + (k - 4) * H), float) for k, c in enumerate(D1)) / H
    truth = {"true_y_tcp": p[:, -1, 1], "true_x_tcp": p[:, -1, 0]}
    truth.update({f"true_theta{i + 1}": th[:, i] for i in range(N)})
    truth.update(true_theta_tcp=th[:, -1], true_slew_angle=np.asarray(psi(t), float) * np.ones(n),
                 true_slew_rate=rate * np.ones(n))
    kw = {}
    if tcp:
        kw.update(tcp_f_xi=f[:, N, 0], tcp_f_zeta=f[:, N, 1])
        if tcp_omega:
            kw["tcp_omega"] = w[:, N, 2]
    if axes3:
        kw.update(f_n=f[:, :N, 2], omega_xi=w[:, :N, 0], omega_zeta=w[:, :N, 1])
        if tcp:
            kw["tcp_f_n"] = f[:, N, 2]
            if tcp_omega:
                kw.update(tcp_omega_xi=w[:, N, 0], tcp_omega_zeta=w[:, N, 1])
    dt = float(np.median(np.diff(t))) if n > 1 else 0.01
    meta = LogMeta(source="<synthetic slewing rigid boom>", format="synthetic", dt=dt,
                   time_base="synthetic uniform grid",
                   attrs={"slew_axis_offset": float(axis_offset)})
    return SensorLog(t=t, f_xi=f[:, :N, 0], f_zeta=f[:, :N, 1], omega=w[:, :N, 2], truth=truth,
                     meta=meta, **kw)
