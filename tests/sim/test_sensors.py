"""Simulated IMUs and strain gauges agree with the simulated truth (section 4 sensor model)."""
from dataclasses import replace

import numpy as np
import pytest

from tcpest.boom import load_boom
from tcpest.conventions import theta_from_specific_force, vertical_acceleration
from tcpest.sim.mechanics import BoomModel
from tcpest.sim.params import DisturbanceParams, SensorParams, SimParams
from tcpest.sim.simulate import run_simulation

POSE1 = np.radians([10, -10, -10, -10])
QUIET = SimParams(disturbance=DisturbanceParams(amplitude=0.0))


@pytest.fixture(scope="module")
def boom():
    return load_boom(None)


@pytest.fixture(scope="module")
def static_run(boom):
    return run_simulation(boom, POSE1, 1.0, control="none", params=QUIET, actuators="ideal")


def test_static_pose_accelerometer_inclination_equals_truth(static_run):
    log = static_run.log
    th = theta_from_specific_force(log.f_xi, log.f_zeta)
    np.testing.assert_allclose(th, log.true_theta(), atol=1e-9)
    np.testing.assert_allclose(theta_from_specific_force(log.tcp_f_xi, log.tcp_f_zeta),
                               log.truth["true_theta_tcp"], atol=1e-9)
    assert np.max(np.abs(log.omega)) < 1e-9
    np.testing.assert_allclose(np.hypot(log.f_xi, log.f_zeta), 9.81, rtol=1e-9)


def test_true_inclination_is_the_slope_of_the_deflected_boom(boom, static_run):
    """true_theta{i} = direction of the bending line at the IMU, from positions along x (up to
    the small-slope approximation (6), atan(w') = w' - w'^3/3: ~2e-6 rad here)."""
    m = static_run.model
    q = static_run.q[0]
    for i in range(m.n):
        x = boom.imu_fraction(i + 1) * m.L[i]
        d = m.point(q, i, x + 1e-5) - m.point(q, i, x - 1e-5)
        assert np.arctan2(d[1], d[0]) == pytest.approx(static_run.log.true_theta()[0, i], abs=1e-5)
    assert static_run.log.truth["true_y_tcp"][0] == pytest.approx(m.tcp(q)[1], abs=1e-12)


def test_tcp_accelerometer_vertical_acceleration_is_second_derivative_of_truth(boom):
    """Free vibration sampled at 1 kHz: eq. (32) on the TCP accelerometer with the true
    inclination equals d^2 y_T / dt^2 by a 6th-order central difference; the gyros equal the
    derivative of the true inclinations."""
    p = replace(QUIET, sensors=SensorParams(fs=1000.0))
    m = BoomModel(boom, p)
    q0 = m.static_state(POSE1, F_d=-5000.0)  # released from a deflected state
    out = run_simulation(boom, POSE1, 2.0, control="none", params=p, q0=q0, actuators="ideal")
    log = out.log
    h = log.dt
    y = log.truth["true_y_tcp"]
    c = np.array([1 / 90, -3 / 20, 3 / 2, -49 / 18, 3 / 2, -3 / 20, 1 / 90]) / h ** 2
    a_fd = np.convolve(y, c[::-1], mode="valid")
    a_y = vertical_acceleration(log.tcp_f_xi, log.tcp_f_zeta, log.truth["true_theta_tcp"])[3:-3]
    assert np.ptp(a_fd) > 1.0  # it really vibrates
    assert np.max(np.abs(a_y - a_fd)) < 1e-4 * np.max(np.abs(a_fd))
    d1 = np.array([-1 / 60, 3 / 20, -3 / 4, 0, 3 / 4, -3 / 20, 1 / 60]) / h
    for i in range(boom.n_segments):
        w_fd = np.convolve(log.true_theta()[:, i], d1[::-1], mode="valid")
        assert np.max(np.abs(log.omega[3:-3, i] - w_fd)) < 1e-5 * max(1e-3, np.max(np.abs(w_fd)))


def _frames(static_run, sens, seed, n=20000):
    from tcpest.sim.sensors import SensorGeometry, SensorNoise
    m = static_run.model
    fr = SensorGeometry(m).frame(static_run.q[0], static_run.qd[0], static_run.qdd[0])
    noise = SensorNoise(m.n + 1, m.n, sens, seed)
    out = [noise.apply(fr) for _ in range(n)]
    return fr, [np.array([o[k] for o in out]) for k in range(4)]


def test_noise_bias_statistics(static_run):
    sens = SensorParams(noise_f=0.05, noise_omega=0.01, gyro_bias=0.02, accel_bias=0.1,
                        tcp_accel_bias=0.2, noise_strain=1e-5)
    fr, (f_xi, f_zeta, omega, strain) = _frames(static_run, sens, seed=7)
    e_w, e_f = omega - fr.omega, f_zeta - fr.f_zeta
    np.testing.assert_allclose(np.std(e_w, axis=0), 0.01, rtol=0.03)
    np.testing.assert_allclose(np.std(e_f, axis=0), 0.05, rtol=0.03)
    np.testing.assert_allclose(np.std(strain - fr.strain, axis=0), 1e-5, rtol=0.03)
    # constant biases: per-IMU means differ by far more than the noise of a mean allows
    assert np.std(np.mean(e_w, axis=0)) > 20 * 0.01 / np.sqrt(e_w.shape[0])
    b_tcp = np.mean(np.stack([f_xi[:, -1] - fr.f_xi[-1], e_f[:, -1]]), axis=1)
    assert np.all(np.abs(b_tcp) < 5 * 0.2) and np.any(np.abs(b_tcp) > 0.01)


def test_accelerometer_lowpass_filters_noise(static_run):
    fc, fs = 5.0, 100.0
    fr, (f_xi, *_rest) = _frames(static_run, SensorParams(noise_f=0.1, accel_lowpass=fc), seed=3)
    a = 1 - np.exp(-2 * np.pi * fc / fs)
    expected = 0.1 * np.sqrt(a / (2 - a))  # white noise through y += a (x - y)
    np.testing.assert_allclose(np.std(f_xi[100:] - fr.f_xi, axis=0), expected, rtol=0.05)


def test_seeded_runs_are_deterministic(boom):
    from tcpest.sim.params import REALISTIC_SENSORS
    p = replace(SimParams(), sensors=REALISTIC_SENSORS)
    run = lambda seed: run_simulation(boom, POSE1, 1.0, control="damping+pd", params=p,
                                      seed=seed, actuators="ideal").log
    a, b, c = run(7), run(7), run(8)
    for k, v in a.columns().items():
        np.testing.assert_array_equal(v, b.columns()[k])
    assert not np.array_equal(a.f_xi, c.f_xi)
