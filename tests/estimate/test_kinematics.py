"""Rigid-body kinematics eq. (22)-(24) and the sensor conventions eq. (25)/(32), checked
against plain per-sample loops written from the paper (independent of the vectorised code).

The loop follows the paper literally: enclosed angles phi_bar_i = theta_i - theta_{i-1}
(theta_0 = 0), the chain of 2x2 rotations R_0^i = R_0^{i-1} R_{i-1}^i of eq. (23), the
displacements d_0^i = R_0^{i-1} d_{i-1}^i + d_0^{i-1} of eq. (24) with d_0^1 = 0 and
d_{j}^{j+1} = [L_j, 0], and the TCP r_0^N = R_0^N [L_N, 0] + d_0^N of eq. (22). The project
puts joint 1 at (0, base_height), i.e. every point is shifted by [0, base_height].
"""
import math

import numpy as np
import pytest

from synth import rigid_boom_log
from tcpest.boom import Boom
from tcpest.conventions import G, specific_force, theta_from_specific_force, vertical_acceleration
from tcpest.estimate.kinematics import rigid_body_joints, rigid_body_tcp

LENGTHS = {3: (10.0, 9.0, 8.0), 4: (9.0, 8.0, 8.0, 7.5), 5: (9.0, 8.0, 7.0, 6.0, 5.0)}


def _rot(phi):
    """eq. (23) as a list-of-lists 2x2 matrix."""
    c, s = math.cos(phi), math.sin(phi)
    return [[c, -s], [s, c]]


def _matmul(a, b):
    return [[sum(a[r][k] * b[k][c] for k in range(2)) for c in range(2)] for r in range(2)]


def _matvec(a, v):
    return [a[0][0] * v[0] + a[0][1] * v[1], a[1][0] * v[0] + a[1][1] * v[1]]


def _chain_one_sample(theta, lengths, base_height):
    """Joint positions [d_0^1, ..., d_0^N, r_0^N(L_N)] + [0, h0] for one sample, eq. (22)-(24)."""
    n = len(lengths)
    R = [[[1.0, 0.0], [0.0, 1.0]]]  # R_0^0 = I
    prev = 0.0  # theta_0
    for i in range(1, n + 1):
        phi_bar = theta[i - 1] - prev  # phi_bar_i = theta_i - theta_{i-1}
        R.append(_matmul(R[i - 1], _rot(phi_bar)))  # R_0^i = R_0^{i-1} R_{i-1}^i
        prev = theta[i - 1]
    d = {1: [0.0, 0.0]}  # d_0^1
    for i in range(2, n + 1):
        step = _matvec(R[i - 1], [lengths[i - 2], 0.0])  # R_0^{i-1} d_{i-1}^i, d = [L_{i-1}, 0]
        d[i] = [step[0] + d[i - 1][0], step[1] + d[i - 1][1]]
    tip = _matvec(R[n], [lengths[n - 1], 0.0])  # R_0^N r_N^N(L_N)
    r = [tip[0] + d[n][0], tip[1] + d[n][1]]
    pts = [d[i] for i in range(1, n + 1)] + [r]
    return [p[0] for p in pts], [p[1] + base_height for p in pts]


@pytest.mark.parametrize("n_seg", [3, 4, 5])
def test_rigid_body_tcp_and_joints_match_the_chain_of_eq_22_24(n_seg):
    rng = np.random.default_rng(22 + n_seg)
    lengths, h0 = LENGTHS[n_seg], 3.5
    theta = rng.uniform(-math.pi, math.pi, (300, n_seg))
    x_t, y_t = rigid_body_tcp(theta, lengths, h0)
    xj, yj = rigid_body_joints(theta, lengths, h0)
    assert x_t.shape == y_t.shape == (300,) and xj.shape == yj.shape == (300, n_seg + 1)
    for k in range(theta.shape[0]):
        ref_x, ref_y = _chain_one_sample(list(theta[k]), lengths, h0)
        assert abs(x_t[k] - ref_x[-1]) < 1e-12 and abs(y_t[k] - ref_y[-1]) < 1e-12
        np.testing.assert_allclose(xj[k], ref_x, rtol=0, atol=1e-12)
        np.testing.assert_allclose(yj[k], ref_y, rtol=0, atol=1e-12)


def test_kinematics_broadcast_over_leading_axes():
    rng = np.random.default_rng(5)
    theta = rng.uniform(-1, 1, (4, 6, 3))
    x_t, y_t = rigid_body_tcp(theta, LENGTHS[3], 2.0)
    assert y_t.shape == (4, 6)
    ref_x, ref_y = _chain_one_sample(list(theta[2, 3]), LENGTHS[3], 2.0)
    assert abs(y_t[2, 3] - ref_y[-1]) < 1e-12 and abs(x_t[2, 3] - ref_x[-1]) < 1e-12


def test_synthetic_truth_matches_the_independent_chain():
    """tests/synth.py builds its truth with rigid_body_tcp; check it against the loop too."""
    boom = Boom(base_height=4.0, segment_lengths=LENGTHS[4])
    rng = np.random.default_rng(1)
    t = np.arange(0, 0.5, 0.01)
    th = rng.uniform(-1, 1, (t.size, 4))
    log = rigid_boom_log(boom, t, th, 0 * th, 0 * th)
    for k in range(t.size):
        ref_x, ref_y = _chain_one_sample(list(th[k]), boom.segment_lengths, boom.base_height)
        assert abs(log.truth["true_y_tcp"][k] - ref_y[-1]) < 1e-12
        assert abs(log.truth["true_x_tcp"][k] - ref_x[-1]) < 1e-12


def test_vertical_acceleration_eq_32_per_sample():
    """a_y = (R(theta) f)_y - g: the specific force rotated into the inertial frame, gravity removed."""
    rng = np.random.default_rng(32)
    f_xi, f_zeta = rng.normal(0, 12, 500), rng.normal(G, 12, 500)
    theta = rng.uniform(-math.pi, math.pi, 500)
    a_y = vertical_acceleration(f_xi, f_zeta, theta)
    for k in range(500):
        f_inertial = _matvec(_rot(theta[k]), [f_xi[k], f_zeta[k]])
        ref = f_xi[k] * math.sin(theta[k]) + f_zeta[k] * math.cos(theta[k]) - G
        assert abs(a_y[k] - (f_inertial[1] - G)) < 1e-12 and abs(a_y[k] - ref) < 1e-12
    # and it inverts the sensor model f = R(theta)^T (a + g e_y)
    a_x, a_y_true = rng.normal(0, 3, 500), rng.normal(0, 3, 500)
    fx, fz = specific_force(theta, a_x, a_y_true)
    np.testing.assert_allclose(vertical_acceleration(fx, fz, theta), a_y_true, rtol=0, atol=1e-12)


def test_theta_from_specific_force_eq_25_per_sample():
    rng = np.random.default_rng(25)
    f_xi, f_zeta = rng.normal(0, 10, 500), rng.normal(0, 10, 500)
    th = theta_from_specific_force(f_xi, f_zeta)
    theta = rng.uniform(-math.pi + 1e-6, math.pi - 1e-6, 500)
    th_static = theta_from_specific_force(*specific_force(theta, 0.0, 0.0))
    for k in range(500):
        assert abs(th[k] - math.atan2(f_xi[k], f_zeta[k])) < 1e-12
        # at rest the sensor sees R(theta)^T [0, g] and eq. (25) returns theta itself
        f_rest = _matvec(_rot(-theta[k]), [0.0, G])
        assert abs(math.atan2(f_rest[0], f_rest[1]) - theta[k]) < 1e-12
        assert abs(th_static[k] - theta[k]) < 1e-12
    assert theta_from_specific_force(0.0, G) == 0.0  # horizontal at rest: f_zeta = +g
    assert theta_from_specific_force(G, 0.0) == pytest.approx(math.pi / 2)  # pointing up
