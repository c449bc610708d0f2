"""The rigid chain's points, accelerations and the linearised specific force
(tcpest.rigid_chain), checked against finite differences of positions written out from eq.
(22)-(24) and of the specific force f = R(theta)^T (r_ddot + g e_y)."""
import numpy as np
import pytest

from tcpest.conventions import G, specific_force
from tcpest.rigid_chain import (chain_acceleration, chain_levers, rigid_body_joints,
                                specific_force_sensitivity)

LENGTHS = (9.0, 8.0, 8.0, 7.5)
FRACTIONS = (0.5, 0.2, 0.9, 0.5)


def _points(theta, levers, h0=4.0):
    """Positions (x, y) of the points with lever arms ``levers`` for inclinations theta (n, N):
    (0, h0) + sum_j l_j (cos, sin) theta_j, one point at a time."""
    x = np.zeros((theta.shape[0], levers.shape[0]))
    y = np.full_like(x, h0)
    for m, lev in enumerate(levers):
        for j, lj in enumerate(lev):
            x[:, m] += lj * np.cos(theta[:, j])
            y[:, m] += lj * np.sin(theta[:, j])
    return x, y


def test_levers_place_the_imus_and_the_tcp_on_the_chain():
    lev = chain_levers(LENGTHS, FRACTIONS, tcp=True)
    assert lev.shape == (5, 4)
    np.testing.assert_allclose(lev[2], [9.0, 8.0, 0.9 * 8.0, 0.0])
    np.testing.assert_allclose(lev[4], LENGTHS)  # the TCP: the tip of segment N
    theta = np.array([[0.3, -0.1, 0.2, -0.4]])
    xj, yj = rigid_body_joints(theta, LENGTHS, 4.0)
    x, y = _points(theta, lev)
    assert x[0, 4] == pytest.approx(xj[0, -1]) and y[0, 4] == pytest.approx(yj[0, -1])
    # IMU 3 lies on the segment between joints 3 and 4, at 90 % of its length
    np.testing.assert_allclose([x[0, 2], y[0, 2]], [xj[0, 2] + 0.9 * (xj[0, 3] - xj[0, 2]),
                                                    yj[0, 2] + 0.9 * (yj[0, 3] - yj[0, 2])])


def test_acceleration_is_the_second_derivative_of_the_positions():
    dt = 1e-3
    t = np.arange(-2, 3) * dt + 0.7
    w = np.array([0.4, 1.3, 2.1, 0.9])
    a = np.array([0.3, 0.2, 0.15, 0.25])
    th0 = np.array([0.5, 0.1, -0.3, -0.6])
    theta = th0 + a * np.sin(w * t[:, None])
    thd = a * w * np.cos(w * t[:, None])
    thdd = -a * w ** 2 * np.sin(w * t[:, None])
    lev = chain_levers(LENGTHS, FRACTIONS, tcp=True)
    x, y = _points(theta, lev)
    ax, ay = chain_acceleration(theta, thd, thdd, lev)
    # fourth-order central second difference at the middle sample
    c = np.array([-1, 16, -30, 16, -1]) / (12 * dt * dt)
    np.testing.assert_allclose(ax[2], c @ x, rtol=0, atol=1e-6)
    np.testing.assert_allclose(ay[2], c @ y, rtol=0, atol=1e-6)
    assert np.abs(ax[2]).max() > 0.1  # a real motion


def test_sensitivity_is_the_derivative_of_the_specific_force_at_rest():
    rng = np.random.default_rng(4)
    theta = rng.uniform(-0.8, 1.2, 4)
    theta_imu = np.append(theta + rng.uniform(-0.05, 0.05, 4), theta[-1] + 0.03)
    lev = chain_levers(LENGTHS, FRACTIONS, tcp=True)
    d_own, d_acc = specific_force_sensitivity(theta_imu, theta, lev)
    assert d_own.shape == (5, 2) and d_acc.shape == (5, 2, 4)

    def f(theta_m, thdd):
        ax, ay = chain_acceleration(theta[None], np.zeros((1, 4)), thdd[None], lev)
        return np.stack(specific_force(theta_m, ax[0], ay[0]), axis=-1)  # (5, 2)

    h = 1e-6
    zero = np.zeros(4)
    for m in range(5):
        e = np.zeros(5)
        e[m] = h
        num = (f(theta_imu + e, zero) - f(theta_imu - e, zero))[m] / (2 * h)
        np.testing.assert_allclose(d_own[m], num, rtol=0, atol=1e-6)
    for j in range(4):
        e = np.zeros(4)
        e[j] = h
        num = (f(theta_imu, e) - f(theta_imu, -e)) / (2 * h)
        np.testing.assert_allclose(d_acc[..., j], num, rtol=0, atol=1e-6)
    np.testing.assert_allclose(np.hypot(*d_own.T), G)
    assert np.all(d_acc[:2, :, 2:] == 0)  # the IMUs of segments 1, 2 do not feel segments 3, 4
