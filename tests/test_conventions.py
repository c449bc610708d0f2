"""The IMU mounting rotation of tcpest.conventions: R = R_n(offset) R_xi(roll) R_zeta(yaw)."""
import numpy as np
import pytest

from tcpest.boom import mounting_correction
from tcpest.conventions import mounting_rotation, specific_force

XI, ZETA, N = np.eye(3)


def test_is_a_proper_rotation_and_broadcasts():
    rng = np.random.default_rng(0)
    a, b, c = rng.uniform(-1, 1, (3, 5))
    R = mounting_rotation(a, b, c)
    assert R.shape == (5, 3, 3)
    np.testing.assert_allclose(R @ np.swapaxes(R, -1, -2), np.broadcast_to(np.eye(3), R.shape),
                               atol=1e-15)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-15)
    np.testing.assert_array_equal(mounting_rotation(0.0), np.eye(3))


@pytest.mark.parametrize("ang", [0.3, -0.05])
def test_each_angle_turns_the_axes_it_names(ang):
    """Columns are the sensor axes in boom axes: the offset turns xi towards zeta (in the plane),
    roll turns zeta towards n, yaw turns n towards xi (right-handed about n, xi, zeta)."""
    c, s = np.cos(ang), np.sin(ang)
    R = mounting_rotation(ang)
    np.testing.assert_allclose(R[:, 0], [c, s, 0], atol=1e-15)
    np.testing.assert_allclose(R[:, 2], N, atol=1e-15)
    R = mounting_rotation(0.0, ang)
    np.testing.assert_allclose(R[:, 0], XI, atol=1e-15)
    np.testing.assert_allclose(R[:, 1], [0, c, s], atol=1e-15)
    R = mounting_rotation(0.0, 0.0, ang)
    np.testing.assert_allclose(R[:, 1], ZETA, atol=1e-15)
    np.testing.assert_allclose(R[:, 2], [s, 0, c], atol=1e-15)


def test_intrinsic_order_offset_then_roll_then_yaw():
    """Roll turns about the xi axis already turned by the offset, yaw about the zeta axis already
    turned by both: xi_s stays in the plane under roll, zeta_s keeps its direction under yaw."""
    d, r, y = 0.4, 0.2, -0.3
    R = mounting_rotation(d, r)
    np.testing.assert_allclose(R[:, 0], [np.cos(d), np.sin(d), 0], atol=1e-15)
    np.testing.assert_allclose(R[:, 1], np.cos(r) * np.array([-np.sin(d), np.cos(d), 0])
                               + np.sin(r) * N, atol=1e-15)
    np.testing.assert_allclose(mounting_rotation(d, r, y)[:, 1], R[:, 1], atol=1e-15)
    assert not np.allclose(mounting_rotation(d, r, y), mounting_rotation(0, r, y)
                           @ mounting_rotation(d))  # the order matters


def test_in_plane_offset_is_the_planar_sensor_model_and_its_calibration():
    """v_sensor = R^T v_boom with roll = yaw = 0 is specific_force at theta + offset, and
    boom.mounting_correction (v_boom = R v_sensor) undoes it."""
    theta, d, ax, ay = 0.7, 0.05, 1.3, -0.4
    f_boom = np.array([*specific_force(theta, ax, ay), 0.0])
    f_s = mounting_rotation(d).T @ f_boom
    np.testing.assert_allclose(f_s[:2], specific_force(theta + d, ax, ay), atol=1e-14)
    np.testing.assert_allclose(mounting_correction(f_s[0], f_s[1], d), f_boom[:2], atol=1e-14)
