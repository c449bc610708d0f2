"""Luenberger observer of eq. (27) and its error dynamics (29): loop reference, closed forms,
the starts (gyro bias fitted, robust, first), the one stability check."""
import math
import statistics

import numpy as np
import pytest
from scipy import signal

from synth import rigid_boom_log, sine_motion
from tcpest.boom import Boom
from tcpest.errors import ConfigError
from tcpest.estimate.gyro_bias import fit_gyro_bias
from tcpest.estimate.observer import (check_gains, error_dynamics, luenberger_observer,
                                      observer_coefficients, observer_systems, run_observer)
from tcpest.estimate.params import ObserverParams

DT = 0.01
FS = 1 / DT
BOOM = Boom(base_height=4.0, segment_lengths=(9.0, 8.0, 8.0, 7.5))


def fast_tau(dt, kt, kb):
    """Shorter time constant of eq. (29) from the closed-form eigenvalues (real or complex)."""
    disc = complex(kt * kt / 4 - dt * kb) ** 0.5
    return min(-dt / math.log(abs(1 + kt / 2 + disc)), -dt / math.log(abs(1 + kt / 2 - disc)))


def robust_start(theta_a, omega, dt, kt, kb, b0=0.0):
    """theta_hat_0 of the robust start, by hand: median over the fast time constant of the
    accelerometer inclinations carried back to t = 0 by the integrated gyro (minus b0)."""
    m = min(len(theta_a) - 1, int(round(fast_tau(dt, kt, kb) / dt)))
    back, carried = 0.0, []
    for k in range(m + 1):
        carried.append(theta_a[k] - back)
        back += dt * (omega[k] - b0)
    return statistics.median(carried)


def loop_27(theta_a, omega, dt, kt, kb, theta0=None, b0=0.0):
    """Plain per-sample loop of eq. (27a)/(27b) as printed, from (theta0, b0)."""
    th = [float(theta_a[0]) if theta0 is None else theta0]
    b = [b0]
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


@pytest.mark.parametrize("kt, kb, tol", [
    (-5e-3, 1e-4, 1e-12),                 # the paper's gains: two real eigenvalues
    (-5e-3, 1e-2, 1e-12),                 # complex pair
    (-0.2, 0.5, 1e-12),                   # fast
    (-5e-3, (5e-3) ** 2 / (4 * DT), 5e-12),  # repeated eigenvalue (defective Phi_e): the
])                                        # transfer functions, round-off of a double pole
def test_matches_plain_loop_of_eq27(kt, kb, tol):
    theta_a, omega = _signals(20000)
    th, b = luenberger_observer(theta_a, omega, FS, kt, kb, start="robust")
    th0 = robust_start(theta_a, omega, DT, kt, kb)
    th_ref, b_ref = loop_27(theta_a, omega, DT, kt, kb, th0)
    assert th[0] == pytest.approx(th0, abs=1e-15)
    assert np.max(np.abs(th - th_ref)) < tol
    assert np.max(np.abs(b - b_ref)) < tol
    # the default start: from the fitted gyro bias (0.02 rad/s in these signals)
    th, b = luenberger_observer(theta_a, omega, FS, kt, kb)
    b0 = fit_gyro_bias(theta_a, omega, FS).bias
    th0 = robust_start(theta_a, omega, DT, kt, kb, b0)
    th_ref, b_ref = loop_27(theta_a, omega, DT, kt, kb, th0, b0)
    assert b[0] == b0 and abs(b0 - 0.02) < 1e-3
    assert th[0] == pytest.approx(th0, abs=1e-14)
    assert np.max(np.abs(th - th_ref)) < tol
    assert np.max(np.abs(b - b_ref)) < tol
    th, b = luenberger_observer(theta_a, omega, FS, kt, kb, start="first")
    th_ref, b_ref = loop_27(theta_a, omega, DT, kt, kb)
    assert np.max(np.abs(th - th_ref)) < tol
    assert np.max(np.abs(b - b_ref)) < tol


def test_initial_state_and_report_time():
    theta_a, omega = _signals(50)
    th, b = luenberger_observer(theta_a, omega, FS, start="first")
    assert th[0] == theta_a[0] and b[0] == 0.0
    # theta_hat_1 depends on sample 0 only (estimate at k uses inputs up to k - 1)
    assert th[1] == pytest.approx(theta_a[0] + DT * omega[0], abs=1e-15)
    th, b = luenberger_observer(theta_a, omega, FS, start="robust")
    th0 = robust_start(theta_a, omega, DT, -5e-3, 1e-4)  # the window is the whole of 50 samples
    assert th[0] == pytest.approx(th0, abs=1e-15) and b[0] == 0.0
    assert th[1] == pytest.approx(th0 - 5e-3 * (th0 - theta_a[0]) + DT * omega[0], abs=1e-15)


def test_robust_start_ignores_a_spiked_first_sample_and_follows_motion():
    """Static pose with a 0.3 rad spike in sample 0: the robust start is the true angle, and the
    spike then enters once, as the impulse response of eq. (27) from theta_a; the old start
    (theta_a,0) starts the slow bias mode (4.6 % of the spike with a 48 s time constant)."""
    n = 30000
    theta_a = np.full(n, 0.4)
    theta_a[0] += 0.3
    omega = np.zeros(n)
    th, b = luenberger_observer(theta_a, omega, FS, start="robust")
    a, th_nums, b_nums = observer_coefficients(FS, -5e-3, 1e-4)
    imp = np.zeros(n)
    imp[0] = 0.3
    assert th[0] == 0.4
    assert np.max(np.abs(th - 0.4 - signal.lfilter(th_nums[1], a, imp))) < 1e-14
    assert np.max(np.abs(b - signal.lfilter(b_nums[1], a, imp))) < 1e-14
    assert np.max(np.abs(th - 0.4)) <= 0.3 * 5e-3 * (1 + 1e-9)  # one innovation k_theta x spike
    old, _ = luenberger_observer(theta_a, omega, FS, start="first")
    assert abs(old[int(60 * FS)] - 0.4) > 0.045 * 0.3 * math.exp(-60 / 47.9) * 0.9
    # a boom slewing at 0.05 rad/s from the first sample: the start carries the window back
    t = np.arange(n) * DT
    theta_a, omega = 0.4 + 0.05 * t, np.full(n, 0.05)
    th, _ = luenberger_observer(theta_a, omega, FS, start="robust")
    assert abs(th[0] - 0.4) < 1e-12 and np.max(np.abs(th - theta_a)) < 1e-12
    # the fitted start: the spike is one of the m = 3000 samples of the 30 s fit, whose slope
    # weighs sample 0 by (0 - t_mean) / S_tt = -6 / (T m (m + 1)): b_hat_0 = 2.0e-5 rad/s;
    # the slewing boom has no bias to fit
    theta_a = np.full(n, 0.4)
    theta_a[0] += 0.3
    _, b = luenberger_observer(theta_a, np.zeros(n), FS)
    m = 3000
    assert b[0] == pytest.approx(0.3 * 6 / (DT * m * (m + 1)), rel=1e-9)
    th, b = luenberger_observer(0.4 + 0.05 * t, np.full(n, 0.05), FS)
    assert abs(b[0]) < 1e-12 and np.max(np.abs(th - (0.4 + 0.05 * t))) < 1e-11


def test_error_dynamics_closed_form():
    kt, kb = -5e-3, 1e-4
    eig, poles = error_dynamics(FS, kt, kb)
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
    a, th_nums, b_nums = observer_coefficients(FS, kt, kb)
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
    with pytest.raises(ConfigError, match="unstable") as exc:
        luenberger_observer(theta_a, omega, FS, kt, kb)
    msg = str(exc.value)
    assert "[observer].k_theta" in msg and "[observer].k_b" in msg and "\n" not in msg


def test_stability_check_is_jurys_conditions():
    """|z| < 1 for both roots of z^2 - (2 + kt) z + (1 + kt + T kb) exactly when kb > 0,
    -2 < kt + T kb < 0 and 2 kt + T kb > -4 (checked on a grid against the roots)."""
    T = DT
    for kt in np.linspace(-2.2, 0.2, 25) + 0.0123:  # off the boundaries
        for kb in (-1.0, -1e-4, 1e-6, 1e-4, 0.1, 10.0, 150.0, 250.0):
            roots = np.roots([1.0, -(2.0 + kt), 1.0 + kt + T * kb])
            jury = kb > 0 and -2 < kt + T * kb < 0 and 2 * kt + T * kb > -4
            assert (np.max(np.abs(roots)) < 1) == jury
            if jury:
                check_gains(FS, kt, kb)
            else:
                with pytest.raises(ConfigError):
                    check_gains(FS, kt, kb)


def test_unstable_gain_of_one_segment_refused_in_pipeline_naming_file_table_keys():
    t = np.arange(0, 2, DT)
    th, thd, thdd = sine_motion(t, [0.3, 0.1, -0.1, -0.2], [0] * 4, [0.1] * 4)
    log = rigid_boom_log(BOOM, t, th, thd, thdd)
    with pytest.raises(ConfigError, match="segment 3") as exc:
        run_observer(log, BOOM, ObserverParams(k_theta=(-5e-3, -5e-3, 0.1, -5e-3)))
    assert str(exc.value).startswith(
        "[observer].k_theta = 0.1, [observer].k_b = 0.0001 of segment 3")
    p = ObserverParams(k_b=20.0)
    with pytest.raises(ConfigError) as exc:
        observer_systems(FS, p, 4, table="cf3", source="params.toml")
    msg = str(exc.value)
    assert msg.startswith("params.toml: [cf3].k_theta = -0.005, [cf3].k_b = 20 of segment 1")
    assert "fs = 100 Hz" in msg and "\n" not in msg


def test_constant_gyro_bias_converges_with_predicted_time_constant():
    """Static pose, gyro bias b: e_k = Phi_e^k e_0 (eq. 29 with d_a = 0), slow pole dominates.

    e_0 = (theta_hat_0 - theta, -b): the robust start carries the window back with the biased
    gyro, so theta_hat_0 = theta - b T m/2 (the median of theta - b T k, k = 0..m)."""
    kt, kb, bias = -5e-3, 1e-4, 0.01
    t = np.arange(0, 400, DT)
    th, thd, thdd = sine_motion(t, [0.3, 0.1, -0.1, -0.2], [0] * 4, [0.1] * 4)
    log = rigid_boom_log(BOOM, t, th, thd, thdd, gyro_bias=bias)
    res = run_observer(log, BOOM, {"start": "robust"})
    e_b = res.channels["bias1"] - bias
    e_th = res.theta[:, 0] - 0.3
    # exact error sequence of eq. (29) by matrix powers
    phi = np.array([[1 + kt, -DT], [kb, 1.0]])
    th0 = robust_start(log.f_xi[:, 0] * 0 + 0.3, log.omega[:, 0], DT, kt, kb)
    m = int(round(fast_tau(DT, kt, kb) / DT))
    assert th0 - 0.3 == pytest.approx(-bias * DT * (m // 2), abs=1e-15)
    e = np.array([th0 - 0.3, -bias])
    ref = np.empty((2000, 2))
    for k in range(2000):
        ref[k] = e
        e = phi @ e
    assert np.max(np.abs(e_th[:2000] - ref[:, 0])) < 1e-12
    assert np.max(np.abs(e_b[:2000] - ref[:, 1])) < 1e-12
    # late decay rate equals the slowest continuous pole
    eig, poles = error_dynamics(FS, kt, kb)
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


@pytest.mark.parametrize("table", ["observer", "cf3"])
def test_unstable_gains_through_the_cli_name_the_params_file(tmp_path, capsys, table):
    from pathlib import Path
    from tcpest_cli.main import main
    src = Path(__file__).resolve().parents[2] / "sample_logs" / "pose1.csv"
    params = tmp_path / "p.toml"
    params.write_text(f"[{table}]\nk_b = 20.0\n")
    code = main(["run", str(src), "--pipelines", table, "--params", str(params),
                 "--out", str(tmp_path / "r"), "-q"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1
    assert f"{params}: [{table}].k_theta = -0.005, [{table}].k_b = 20 of segment 1" in err[0]
    assert not (tmp_path / "r").exists()
