"""Exact 3-axis sensor logs of a RIGID boom that slews about the vertical, in closed form: the
reference of the slewing tests, independent of tcpest's simulator and of its estimators.

The boom plane turns about +y0 (counter-clockwise seen from above) by the slew angle psi(t),
rate Omega = d psi/dt. In the turning plane segment i is a rigid link at inclination theta_i(t);
the point at fraction q of segment i lies at x = sum_{j<i} L_j cos(theta_j) + q L_i cos(theta_i)
from joint 1 along x0 (horizontal radius r = offset + x) and height y. Its acceleration in the
turning axes (x0, y0, n = x0 x y0) is

    (x_dd - Omega^2 r,  y_dd,  -(Omega_dot r + 2 Omega x_d))

(centripetal in the plane, tangential and Coriolis along n); the specific force is that plus
g y0, read in the sensor axes xi = (cos, sin, 0), zeta = (-sin, cos, 0), n. The gyros read the
frame's rate Omega y0 + theta_dot n: (Omega sin theta, Omega cos theta, theta_dot).
:func:`test_slew_closed_form` in tests/estimate/test_slew.py checks all of it against finite
differences of the 3-D motion.
"""
from __future__ import annotations

import numpy as np

from tcpest.log import LogMeta, SensorLog

G = 9.81  # m/s^2, as tcpest's conventions


def slew_profile(t, slews=()):
    """(Omega, Omega_dot, psi) at times t of slews ``(t_start, ramp_s, hold_s, rate)``: a
    raised-cosine ramp from 0 to ``rate`` (rad/s) over ramp_s, a hold, the ramp back to 0."""
    t = np.asarray(t, float)
    om, dom, psi = np.zeros_like(t), np.zeros_like(t), np.zeros_like(t)
    for t0, ramp, hold, rate in slews:
        k = np.pi / ramp
        up = (t >= t0) & (t < t0 + ramp)
        tau = t[up] - t0
        om[up] += rate * (1 - np.cos(k * tau)) / 2
        dom[up] += rate * k * np.sin(k * tau) / 2
        psi[up] += rate * (tau / 2 - np.sin(k * tau) / (2 * k))
        mid = (t >= t0 + ramp) & (t < t0 + ramp + hold)
        om[mid] += rate
        psi[mid] += rate * (ramp / 2 + t[mid] - t0 - ramp)
        t1 = t0 + ramp + hold
        down = (t >= t1) & (t < t1 + ramp)
        tau = t[down] - t1
        om[down] += rate * (1 + np.cos(k * tau)) / 2
        dom[down] -= rate * k * np.sin(k * tau) / 2
        psi[down] += rate * (ramp / 2 + hold + tau / 2 + np.sin(k * tau) / (2 * k))
        after = t >= t1 + ramp
        psi[after] += rate * (ramp + hold)
    return om, dom, psi


def point_motion(L, theta, thd, thdd, i, q):
    """(x, y, x_d, y_d, x_dd, y_dd) of the point at fraction q of segment i (0-based), relative
    to joint 1, for inclinations theta (n, N) and their derivatives."""
    out = [np.zeros(theta.shape[0]) for _ in range(6)]
    for j in range(i + 1):
        lj = L[j] * (q if j == i else 1.0)
        c, s = np.cos(theta[:, j]), np.sin(theta[:, j])
        out[0] += lj * c
        out[1] += lj * s
        out[2] -= lj * thd[:, j] * s
        out[3] += lj * thd[:, j] * c
        out[4] -= lj * (thdd[:, j] * s + thd[:, j] ** 2 * c)
        out[5] += lj * (thdd[:, j] * c - thd[:, j] ** 2 * s)
    return out


def sensor_readings(th, x, xd, xdd, ydd, om, dom, offset):
    """(f_xi, f_zeta, f_n, omega_xi, omega_zeta) of an IMU at inclination th on the point with
    horizontal motion x, xd, xdd and vertical acceleration ydd (see the module docstring)."""
    r = offset + x
    ax, ay, an = xdd - om ** 2 * r, ydd + G, -(dom * r + 2 * om * xd)
    c, s = np.cos(th), np.sin(th)
    return c * ax + s * ay, -s * ax + c * ay, an, om * s, om * c


def slewing_log(boom, t, theta, thd, thdd, slews=(), *, offset=None, gyro_bias=0.0,
                bias_xi=0.0, bias_zeta=0.0, noise_f=0.0, noise_omega=0.0, seed=0, tcp=True,
                tcp_omega=True, axes3=True) -> SensorLog:
    """SensorLog of a rigid boom following theta(t) (n, N) while slewing by ``slews`` (see
    :func:`slew_profile`), 3-axis IMUs (``axes3``) in boom axes. ``offset``: horizontal distance
    of joint 1 from the slewing axis (default: the boom's slew_axis_offset). Biases: gyro_bias on
    the rate about n, bias_xi / bias_zeta on the in-plane gyro axes (scalars or (N,)); white
    noise noise_f (m/s^2) on every accelerometer axis and noise_omega (rad/s) on every gyro axis.
    Truth: true_y_tcp, true_x_tcp, true_theta{i}, true_slew_rate, true_slew_angle."""
    t = np.asarray(t, float)
    theta, thd, thdd = (np.asarray(a, float).reshape(t.size, -1) for a in (theta, thd, thdd))
    n, N = theta.shape
    L = np.asarray(boom.segment_lengths, float)
    offset = boom.slew_axis_offset if offset is None else offset
    om, dom, psi = slew_profile(t, slews)
    rng = np.random.default_rng(seed)
    noise = lambda std, *shape: std * rng.standard_normal(shape or (n,))  # noqa: E731
    cols = {k: np.empty((n, N)) for k in ("f_xi", "f_zeta", "f_n", "omega_xi", "omega_zeta")}
    for i in range(N):
        x, _, xd, _, xdd, ydd = point_motion(L, theta, thd, thdd, i, boom.imu_fraction(i + 1))
        for k, v in zip(cols, sensor_readings(theta[:, i], x, xd, xdd, ydd, om, dom, offset)):
            cols[k][:, i] = v
    for k in ("f_xi", "f_zeta", "f_n"):
        cols[k] += noise(noise_f, n, N)
    cols["omega_xi"] += np.broadcast_to(bias_xi, (N,)) + noise(noise_omega, n, N)
    cols["omega_zeta"] += np.broadcast_to(bias_zeta, (N,)) + noise(noise_omega, n, N)
    omega = thd + gyro_bias + noise(noise_omega, n, N)
    xt, yt, xtd, _, xtdd, ytdd = point_motion(L, theta, thd, thdd, N - 1, 1.0)
    truth = {"true_y_tcp": boom.base_height + yt, "true_x_tcp": xt}
    truth.update({f"true_theta{i + 1}": theta[:, i] for i in range(N)})
    truth.update(true_slew_rate=om, true_slew_angle=psi)
    kw = {}
    if tcp:
        fx, fz, fn, wx, wz = sensor_readings(theta[:, -1], xt, xtd, xtdd, ytdd, om, dom, offset)
        kw.update(tcp_f_xi=fx + noise(noise_f), tcp_f_zeta=fz + noise(noise_f))
        if axes3:
            kw["tcp_f_n"] = fn + noise(noise_f)
        if tcp_omega:
            kw["tcp_omega"] = thd[:, -1] + noise(noise_omega)
            if axes3:
                kw.update(tcp_omega_xi=wx + noise(noise_omega),
                          tcp_omega_zeta=wz + noise(noise_omega))
    if axes3:
        kw.update({k: cols[k] for k in ("f_n", "omega_xi", "omega_zeta")})
    meta = LogMeta(source="<closed-form slewing rigid boom>", format="synthetic",
                   dt=float(np.median(np.diff(t))), time_base="synthetic uniform grid")
    return SensorLog(t=t, f_xi=cols["f_xi"], f_zeta=cols["f_zeta"], omega=omega, truth=truth,
                     meta=meta, **kw)


def luffing_motion(t, theta0, amp, period):
    """theta_i = theta0_i + amp_i (1 - cos(2 pi t / period_i)) / 2: a slow luffing move from
    theta0, with exact derivatives; three (n, N) arrays."""
    t = np.asarray(t, float)[:, None]
    theta0, amp, period = (np.atleast_1d(np.asarray(a, float)) for a in (theta0, amp, period))
    w = 2 * np.pi / period
    return (theta0 + amp * (1 - np.cos(w * t)) / 2, amp * w * np.sin(w * t) / 2,
            amp * w * w * np.cos(w * t) / 2)
