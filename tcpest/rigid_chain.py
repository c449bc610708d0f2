"""The rigid-body chain of the boom, eq. (22)-(24): positions, accelerations and specific forces
of points on it (the TCP, the joints, the IMUs' mounting points).

With the enclosed angles phi_bar_i = theta_i - theta_{i-1} (theta_0 = 0) the product of the
rotations (23) is a rotation by theta_i, so a point at lever arms l_j along segments j = 1..N
(l_j = L_j for the segments before the point's own, the distance from its joint on its own
segment, 0 after it) sits at

    r = (0, h_0) + sum_j l_j e(theta_j),   e = (cos, sin),   e_perp = (-sin, cos),

and accelerates with r_ddot = sum_j l_j (theta_ddot_j e_perp(theta_j) - theta_dot_j^2 e(theta_j)).
An accelerometer at inclination theta_m there measures f = R(theta_m)^T (r_ddot + g e_y)
(:func:`tcpest.conventions.specific_force`). The estimators (:mod:`tcpest.estimate.kinematics`),
the rigid-boom simulator (:mod:`tcpest.sim.rigid`) and the sensor check
(:mod:`tcpest.io.kinematic_check`) all use this one chain. Sines and cosines from
:mod:`tcpest.trig`.
"""
from __future__ import annotations

import numpy as np

from tcpest.conventions import G
from tcpest.trig import SMALL, sin_cos, sin_cos_chunks


def rigid_body_joints(theta, segment_lengths, base_height):
    """Joint positions of the rigid-body chain, eq. (22)-(24).

    theta: (..., N) inclinations in rad; returns x, y of shape (..., N + 1) in m, joint 1 at
    (0, base_height) and the last entry the TCP.
    """
    theta = np.asarray(theta, dtype=float)
    L = np.asarray(segment_lengths, dtype=float)
    if theta.shape[-1] != L.shape[0]:
        raise ValueError(f"theta has {theta.shape[-1]} segments, segment_lengths {L.shape[0]}")
    zeros = np.zeros(theta.shape[:-1] + (1,))
    s, c = sin_cos(theta)
    x = np.concatenate([zeros, np.cumsum(L * c, axis=-1)], axis=-1)
    y = base_height + np.concatenate([zeros, np.cumsum(L * s, axis=-1)], axis=-1)
    return x, y


def rigid_body_tcp(theta, segment_lengths, base_height):
    """TCP position (x_T, y_T) in m from inclinations, eq. (22): y_T = h_0 + sum L_i sin(theta_i).

    theta: (..., N) in rad. Returns two arrays of shape (...).
    """
    theta = np.asarray(theta, dtype=float)
    L = np.asarray(segment_lengths, dtype=float)
    if theta.shape[-1] != L.shape[0]:
        raise ValueError(f"theta has {theta.shape[-1]} segments, segment_lengths {L.shape[0]}")
    if theta.size < SMALL or theta.ndim == 1:
        s, c = sin_cos(theta)
        return c @ L, base_height + s @ L
    flat = theta.reshape(-1, L.shape[0])
    x, y = np.empty(flat.shape[0]), np.empty(flat.shape[0])
    for rows, s, c in sin_cos_chunks(flat):
        np.matmul(c, L, out=x[rows])
        np.matmul(s, L, out=y[rows])
    y += base_height
    return x.reshape(theta.shape[:-1]), y.reshape(theta.shape[:-1])


def chain_levers(segment_lengths, fractions, tcp: bool = False) -> np.ndarray:
    """(M, N) lever arms in m of points on the chain: point i (0-based) at ``fractions[i]`` of
    segment i (the segment IMUs), and with ``tcp`` one more at the tip of segment N (the TCP IMU).
    Row m holds L_j for the segments before the point's own, the distance from its joint on its
    own segment, 0 after it."""
    L = np.asarray(segment_lengths, dtype=float)
    n = L.shape[0]
    frac = list(fractions) + ([1.0] if tcp else [])
    seg = list(range(len(fractions))) + ([n - 1] if tcp else [])
    out = np.zeros((len(frac), n))
    for m, (s, p) in enumerate(zip(seg, frac)):
        out[m, :s] = L[:s]
        out[m, s] = p * L[s]
    return out


def chain_acceleration(theta, theta_dot, theta_ddot, levers):
    """Accelerations (a_x, a_y) in m/s^2, each (n, M), of the points with lever arms ``levers``
    (M, N) on the rigid chain moving with theta, theta_dot, theta_ddot (n, N) (rad, rad/s,
    rad/s^2): the second time derivative of r = (0, h_0) + sum_j l_j e(theta_j)."""
    theta, thd, thdd = (np.asarray(a, dtype=float) for a in (theta, theta_dot, theta_ddot))
    s, c = sin_cos(theta)
    ax = -(thdd * s + thd ** 2 * c) @ np.asarray(levers, dtype=float).T
    ay = (thdd * c - thd ** 2 * s) @ np.asarray(levers, dtype=float).T
    return ax, ay


def specific_force_sensitivity(theta_imu, theta, levers):
    """Linearisation of an accelerometer's specific force on the chain at rest, f = R(theta_m)^T
    (r_ddot + g e_y) (eq. 25/32 inverted), about inclinations theta_imu (..., M) of the sensors
    and theta (..., N) of the segments: returns ``d_own`` (..., M, 2) = d(f_xi, f_zeta) / d
    theta_m = g (cos theta_m, -sin theta_m) (the sensor turning in gravity) and ``d_acc`` (..., M,
    2, N) = d(f_xi, f_zeta) / d theta_ddot_j = l_mj (sin(theta_m - theta_j), cos(theta_m -
    theta_j)) (the point accelerated by segment j). The rate terms theta_dot^2 are second order."""
    theta_imu = np.asarray(theta_imu, dtype=float)
    d = theta_imu[..., :, None] - np.asarray(theta, dtype=float)[..., None, :]
    d_own = G * np.stack([np.cos(theta_imu), -np.sin(theta_imu)], axis=-1)
    d_acc = np.stack([np.sin(d), np.cos(d)], axis=-2) * np.asarray(levers, dtype=float)[..., :, None, :]
    return d_own, d_acc
