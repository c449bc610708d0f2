"""Rigid-body kinematics of the boom from segment inclinations, eq. (22)-(24).

With the enclosed angles phi_bar_i = theta_i - theta_{i-1} (theta_0 = 0) the product of the
rotations (23) is a rotation by theta_i, so the chain (22)/(24) reduces to sums of L_i (cos, sin)
theta_i. The single implementation used by every pipeline, the simulator's checks and the reports.
The sines and cosines come from :mod:`tcpest.trig` (half-angle tangent, in chunks).
"""
import numpy as np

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


def boom_tcp(theta, boom):
    """TCP position (x_T, y_T) in m of ``boom`` from its IMUs' inclinations theta (..., N) rad.

    The one entry point every pipeline uses to turn inclinations into the TCP: the boom's
    kinematics model applied to the measured angles (today the rigid-body chain, eq. 22).
    """
    return rigid_body_tcp(theta, boom.segment_lengths, boom.base_height)
