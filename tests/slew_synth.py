"""Exact sensor logs of a RIGID boom on a slewing turret, from closed-form 3D kinematics: the
oracle of the simulator's slewing sensor model and of the slewing compensation.

Independent of tcpest's simulator and of its rotating-frame formulas: the IMUs' world positions
and orientations are written down as functions of time (the turret turned by psi(t) about the
vertical Y, the planar chain of theta_i(t) in the turned plane, each IMU frame turned by its
mounting rotation R_n(offset) R_xi(roll) R_zeta(yaw), built here with scipy's intrinsic Euler
angles), and differentiated by 8th-order central differences in time: accelerometers read
R_ws^T (d^2 p/dt^2 + g Y), gyros the vee of R_ws^T dR_ws/dt. World frame: X the boom plane's
x0 at psi = 0, Y up, Z = X x Y (the boom-plane normal n at psi = 0); psi counter-clockwise
seen from above, about +Y.

Motions are callables of time (s): ``theta(t) -> (n, N)`` (rad), ``psi(t) -> (n,)`` (rad).
Accuracy: differences of step ``h`` = 2 ms, truncation negligible for smooth motions (C^10
and slow), round-off about 1e-8 m/s^2 and 1e-12 rad/s.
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


def with_slew_axis_offset(boom, offset: float):
    """The boom with ``slew_axis_offset`` (m): the field if the Boom has it, else a subclass
    carrying it."""
    names = {f.name for f in dataclasses.fields(boom)}
    if "slew_axis_offset" in names:
        return dataclasses.replace(boom, slew_axis_offset=offset)
    cls = dataclasses.make_dataclass("SlewingBoom", [("slew_axis_offset", float, 0.0)],
                                     bases=(type(boom),), frozen=True)
    return cls(**{n: getattr(boom, n) for n in names}, slew_axis_offset=float(offset))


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
    ps = np.asarray(psi_f(t), float)
    turret = Rotation.from_euler("Y", ps[:, None]).as_matrix()  # (n, 3, 3), about +Y
    local = np.stack([p2[..., 0] + axis_offset, p2[..., 1], np.zeros(p2.shape[:2])], -1)
    pos = np.einsum("nij,nsj->nsi", turret, local)
    incl = Rotation.from_euler("Z", th.reshape(-1, 1)).as_matrix().reshape(th.shape + (3, 3))
    R = turret[:, None] @ incl @ mount[None]
    return pos, R


def slewing_rigid_log(boom, t, theta, psi, *, axis_offset=0.0, offsets=None, roll=None,
                      yaw=None, accel_bias=0.0, gyro_bias=0.0, noise_f=0.0, noise_omega=0.0,
                      seed=0, axes3=True) -> SensorLog:
    """SensorLog of a rigid boom following theta(t) (callable -> (n, N), rad) on a turret at
    slew angle psi(t) (callable -> (n,), rad), joint 1 ``axis_offset`` m from the slewing axis.

    ``offsets``, ``roll``, ``yaw``: (N+1,) mounting angles in rad of the segment IMUs and the TCP
    IMU (R = R_n(offset) R_xi(roll) R_zeta(yaw)); ``accel_bias``, ``gyro_bias``: scalars or
    (N+1, 3) per IMU and axis (xi, zeta, n); white noise std ``noise_f`` (m/s^2) and
    ``noise_omega`` (rad/s), seeded. ``axes3`` False: the planar channels only. Truth:
    true_y_tcp, true_x_tcp (in the turning plane, x from joint 1), true_theta{i},
    true_theta_tcp, true_slew_angle, true_slew_rate.
    """
    t = np.asarray(t, float)
    n, N = t.size, boom.n_segments
    S = N + 1
    ang = [np.zeros(S) if a is None else np.asarray(a, float) for a in (offsets, roll, yaw)]
    mount = Rotation.from_euler("ZXY", np.column_stack(ang)).as_matrix()  # intrinsic n, xi, zeta
    acc = np.zeros((n, S, 3))
    Rdot = np.zeros((n, S, 3, 3))
    R = None
    for k, (c1, c2) in enumerate(zip(D1, D2)):
        pos, Rk = _frames(boom, theta, psi, t + (k - 4) * H, axis_offset, mount)
        acc += c2 * pos
        Rdot += c1 * Rk
        if k == 4:
            R = Rk
    acc /= H * H
    Rdot /= H
    f = np.einsum("nsji,nsj->nsi", R, acc + np.array([0.0, G, 0.0]))
    W = np.swapaxes(R, -1, -2) @ Rdot  # skew(omega) in sensor axes
    w = np.stack([W[..., 2, 1], W[..., 0, 2], W[..., 1, 0]], -1)
    rng = np.random.default_rng(seed)
    f = f + accel_bias + noise_f * rng.standard_normal(f.shape)
    w = w + gyro_bias + noise_omega * rng.standard_normal(w.shape)
    th = theta(t)
    p = _chain_points(boom, th)
    ps = np.asarray(psi(t), float)
    rate = sum(c * np.asarray(psi(t + (k - 4) * H), float) for k, c in enumerate(D1)) / H
    truth = {"true_y_tcp": p[:, -1, 1], "true_x_tcp": p[:, -1, 0]}
    truth.update({f"true_theta{i + 1}": th[:, i] for i in range(N)})
    truth.update(true_theta_tcp=th[:, -1], true_slew_angle=ps, true_slew_rate=rate)
    kw = {}
    if axes3:
        kw = dict(f_n=f[:, :N, 2], omega_xi=w[:, :N, 0], omega_zeta=w[:, :N, 1],
                  tcp_f_n=f[:, N, 2], tcp_omega_xi=w[:, N, 0], tcp_omega_zeta=w[:, N, 1])
    dt = float(np.median(np.diff(t))) if n > 1 else 0.01
    meta = LogMeta(source="<synthetic slewing rigid boom>", format="synthetic", dt=dt,
                   time_base="synthetic uniform grid",
                   attrs={"slew_axis_offset": float(axis_offset)})
    return SensorLog(t=t, f_xi=f[:, :N, 0], f_zeta=f[:, :N, 1], omega=w[:, :N, 2],
                     tcp_f_xi=f[:, N, 0], tcp_f_zeta=f[:, N, 1], tcp_omega=w[:, N, 2],
                     truth=truth, meta=meta, **kw)
