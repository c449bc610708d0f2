"""Checks of the analytic test-log generator itself (so other tests can trust it)."""
import numpy as np

from synth import rigid_boom_log, sine_motion
from tcpest.boom import load_boom
from tcpest.conventions import G, theta_from_specific_force, vertical_acceleration


def test_static_sensors_read_gravity():
    boom = load_boom()
    t = np.arange(0, 1, 0.01)
    th = np.tile(np.radians([10, -10, -10, -10]), (t.size, 1))
    log = rigid_boom_log(boom, t, th, 0 * th, 0 * th)
    np.testing.assert_allclose(np.hypot(log.f_xi, log.f_zeta), G)
    np.testing.assert_allclose(theta_from_specific_force(log.f_xi, log.f_zeta), th, atol=1e-14)


def test_tcp_vertical_acceleration_is_second_derivative_of_height():
    boom = load_boom()
    t = np.arange(0, 4, 1e-3)
    th, thd, thdd = sine_motion(t, np.radians([10, -10, -10, -10]), [0.05, 0.02, 0.03, 0.04],
                                [0.3, 0.5, 0.2, 0.7])
    log = rigid_boom_log(boom, t, th, thd, thdd)
    a_y = vertical_acceleration(log.tcp_f_xi, log.tcp_f_zeta, th[:, -1])
    y = log.truth["true_y_tcp"]
    y_dd = (y[2:] - 2 * y[1:-1] + y[:-2]) / 1e-6
    np.testing.assert_allclose(a_y[1:-1], y_dd, atol=2e-5 * np.abs(y_dd).max() + 1e-6)
