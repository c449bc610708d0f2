"""Luenberger observer of eq. (27) and its error dynamics (29): loop reference, closed forms."""
import numpy as np
import pytest

from synth import rigid_boom_log, sine_motion
from tcpest.boom import Boom
from tcpest.errors import EstimatorError
from tcpest.estimate.observer import (error_dynamics, luenberger_observer, observer_coefficients,
                                      run_observer)
from tcpest.estimate.params import ObserverParams

DT = 0.01
BOOM = Boom(base_height=4.0, segment_lengths=(9.0, 8.0, 8.0, 7.5))


def loop_27(theta_a, omega, dt, kt, kb):
    """Plain per-sample loop of eq. (27a)/(27b) as printed."""
    th = [float(theta_a[0])]
    b = [0.0]
    for k in range(len(theta_a) - 1):
        innov = th[k] - theta_a[k]
        th.append(th[k] - dt * b[k] + dt * omega[k] + kt * innov)
        b.append(b[k] + kb * innov)
    return np.array(th), np.array(b)


def _signals(n, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(n) * DT
    theta_a = 0.4 + 0.1 * np.sin(0.7 * t) + 0.03 * rng.standard_normal(n)
    omega = 0.07 * np.cos(0.7 * t) + 0.02 + 0.005 * rng.standard_normal(n)
    return theta_a, omega


@pytest.mark.parametrize("kt, kb", [
    (-5e-3, 1e-4),                 # the paper's gains: two real eigenvalues
    (-5e-3, 1e-2),                 # complex pair
    (-0.2, 0.5),                   # fast
    (-5e-3, (5e-3) ** 2 / (4 * DT)),  # repeated eigenvalue (defective Phi_e)
])
def test_matches_plain_loop_of_eq27(kt, kb):
    theta_a, omega = _signals(20000)
    th, b = luenberger_observer(theta_a, omega, DT, kt, kb)
    th_ref, b_ref = loop_27(theta_a, omega, DT, kt, kb)
    assert np.max(np.abs(th - th_ref)) < 1e-12
    assert np.max(np.abs(b - b_ref)) < 1e-12


def test_initial_state_and_report_time():
    theta_a, omega = _signals(50)
    th, b = luenberger_observer(theta_a, omega, DT)
    assert th[0] == theta_a[0] and b[0] == 0.0
    # theta_hat_1 depends on sample 0 only (estimate at k uses inputs up to k - 1)
    assert th[1] == pytest.approx(theta_a[0] + DT * omega[0], abs=1e-15)


def test_error_dynamics_closed_form():
    kt, kb = -5e-3, 1e-4
    eig, poles = error_dynamics(DT, kt, kb)
    # roots of det(zI - Phi_e) = z^2 - (2 + kt) z + (1 + kt + T kb):
    # z = 1 + kt/2 +- sqrt(kt^2/4 - T kb)
    disc = np.sqrt(kt * kt / 4 - DT * kb)
    expected = [1 + kt / 2 + disc, 1 + kt / 2 - disc]
    assert np.allclose(eig.real, expected, rtol=0, atol=1e-14) and np.all(eig.imag == 0)
    assert np.allclose(poles, np.log(np.array(expected)) / DT, rtol=1e-12)
    # the paper's gains: time constants about 48 s and 2.1 s
    tau = -1 / poles.real
    assert tau[0] == pytest.approx(47.9, abs=0.1) and tau[1] == pytest.approx(2.08, abs=0.01)


def test_transfer_functions_are_eq27():
    """The closed-form z^-1 transfer functions reproduce the state-space impulse responses."""
    kt, kb = -0.01, 0.02
    a, th_nums, b_nums = observer_coefficients(DT, kt, kb)
    A = np.array([[1 + kt, -DT], [kb, 1.0]])
    B = np.array([[DT, -kt], [0.0, -kb]])
    from scipy import signal
    imp = np.zeros(30)
    imp[0] = 1
    for j in range(2):
        x = np.zeros(2)
        h = []
        for k in range(30):
            h.append(x.copy())
            x = A @ x + B[:, j] * imp[k]
        h = np.array(h)
        assert np.allclose(signal.lfilter(th_nums[j], a, imp), h[:, 0], atol=1e-15)
        assert np.allclose(signal.lfilter(b_nums[j], a, imp), h[:, 1], atol=1e-15)


@pytest.mark.parametrize("kt, kb", [(0.01, 1e-4), (-5e-3, -1e-4), (-2.5, 1e-4), (-5e-3, 10.0)])
def test_unstable_gains_are_refused(kt, kb):
    theta_a, omega = _signals(10)
    with pytest.raises(EstimatorError, match="unstable"):
        luenberger_observer(theta_a, omega, DT, kt, kb)


def test_unstable_gain_of_one_segment_refused_in_pipeline():
    t = np.arange(0, 2, DT)
    th, thd, thdd = sine_motion(t, [0.3, 0.1, -0.1, -0.2], [0] * 4, [0.1] * 4)
    log = rigid_boom_log(BOOM, t, th, thd, thdd)
    with pytest.raises(EstimatorError, match="segment 3"):
        run_observer(log, BOOM, ObserverParams(k_theta=(-5e-3, -5e-3, 0.1, -5e-3)))


def test_constant_gyro_bias_converges_with_predicted_time_constant():
    """Static pose, gyro bias b: e_k = Phi_e^k e_0 (eq. 29 with d_a = 0), slow pole dominates."""
    kt, kb, bias = -5e-3, 1e-4, 0.01
    t = np.arange(0, 400, DT)
    th, thd, thdd = sine_motion(t, [0.3, 0.1, -0.1, -0.2], [0] * 4, [0.1] * 4)
    log = rigid_boom_log(BOOM, t, th, thd, thdd, gyro_bias=bias)
    res = run_observer(log, BOOM)
    e_b = res.channels["bias1"] - bias
    e_th = res.theta[:, 0] - 0.3
    # exact error sequence of eq. (29) by matrix powers
    phi = np.array([[1 + kt, -DT], [kb, 1.0]])
    e = np.array([0.0, -bias])
    ref = np.empty((2000, 2))
    for k in range(2000):
        ref[k] = e
        e = phi @ e
    assert np.max(np.abs(e_th[:2000] - ref[:, 0])) < 1e-12
    assert np.max(np.abs(e_b[:2000] - ref[:, 1])) < 1e-12
    # late decay rate equals the slowest continuous pole
    eig, poles = error_dynamics(DT, kt, kb)
    k1, k2 = int(150 / DT), int(350 / DT)
    rate = np.log(abs(e_b[k2]) / abs(e_b[k1])) / ((k2 - k1) * DT)
    assert rate == pytest.approx(poles[0].real, rel=1e-3)
    assert abs(e_b[-1]) < bias * np.exp(-300 / 48)  # converges to the true bias


def test_rotation_with_translational_acceleration_accel_wrong_observer_right():
    from tcpest.estimate.inclination import run_accel
    t = np.arange(0, 60, DT)
    th, thd, thdd = sine_motion(t, [0.4, 0.1, -0.1, -0.2], [0.002] * 4, [1.0] * 4)
    log = rigid_boom_log(BOOM, t, th, thd, thdd)
    acc = run_accel(log, BOOM)
    obs = run_observer(log, BOOM)
    sl = slice(int(20 / DT), None)
    true_y = log.truth["true_y_tcp"][sl]
    rms = lambda e: float(np.sqrt(np.mean(e ** 2)))
    err_acc = rms(acc.y_tcp[sl] - true_y)
    err_obs = rms(obs.y_tcp[sl] - true_y)
    assert err_acc > 0.4  # accelerometer inclination is fooled by the motion
    assert err_obs < 0.15 * err_acc
    for i in range(4):
        e_a = rms(acc.theta[sl, i] - th[sl, i])
        e_o = rms(obs.theta[sl, i] - th[sl, i])
        assert e_o < 0.2 * e_a
