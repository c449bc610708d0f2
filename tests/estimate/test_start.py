"""How the batch pipelines start (``start = "fit"``, the default, and ``"robust"``): observers
from the gyro bias fitted over the first 30 s and the gyro-carried median of their first fast
time constant, filters from the mirror image of their first samples. A log that starts in
motion or on a spike no longer starts on a transient of metres, and the observers' bias
estimate no longer starts 48 s away from the gyro's bias."""
import dataclasses
import warnings
from pathlib import Path

import numpy as np
import pytest
from scipy import signal

from synth import rigid_boom_log, sine_motion
from tcpest.boom import Boom, load_boom
from tcpest.estimate.complementary import cf3_filters, cf_filters, run_cf, run_cf3
from tcpest.estimate.gyro_bias import fit_gyro_bias
from tcpest.estimate.inclination import accel_inclination
from tcpest.estimate.pipelines import get_pipeline
from tcpest.io import read_log

BOOM = Boom(base_height=4.0, segment_lengths=(9.0, 8.0, 8.0, 7.5))
FS = 100.0
SAMPLES = Path(__file__).resolve().parents[2] / "sample_logs"
SAMPLE = SAMPLES / "pose1.csv"
#: the default boom with rigid kinematics, as in the measurement of docs/estimators.md
DEFAULT_RIGID = dataclasses.replace(load_boom(None), kinematics="rigid")


def _static_log(spike=0.0, duration=150.0, noise_f=0.0):
    t = np.arange(0, duration, 1 / FS)
    th = np.tile([0.6, 0.3, -0.1, -0.5], (t.size, 1))
    log = rigid_boom_log(BOOM, t, th, 0 * th, 0 * th, noise_f=noise_f, seed=3)
    log.tcp_f_zeta[0] += spike
    return log


@pytest.mark.parametrize("run, filters", [(run_cf, cf_filters), (run_cf3, cf3_filters)])
def test_spiked_first_sample_enters_once(run, filters):
    """Static boom, TCP accelerometer spiked by 3 m/s^2 in sample 0: a_y_0 is off by
    3 cos(theta_T), and the error is exactly the acceleration path's zero-state impulse response
    to it (3 cm). Started in the steady state of that sample it is the held step instead."""
    log = _static_log(spike=3.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        res = run(log, BOOM)
    err = res.y_tcp - log.truth["true_y_tcp"]
    acc = filters(FS)[1]
    imp = np.zeros(log.n_samples)
    imp[0] = 3.0 * np.cos(-0.5)
    h = imp
    for sec in acc.sections:
        h = signal.lfilter(sec.b, sec.a, h)
    assert np.max(np.abs(err - h)) < 1e-9
    assert np.max(np.abs(err)) < 0.05
    held = run(log, BOOM, {"start": "first"}).y_tcp - log.truth["true_y_tcp"]
    step = np.full(log.n_samples, -imp[0])
    step[0] = 0.0
    for sec in acc.sections:
        step = signal.lfilter(sec.b, sec.a, step)
    dc = float(np.prod([sec.dc for sec in acc.sections]))
    assert np.max(np.abs(held - (dc * imp[0] + step))) < 1e-9
    assert np.max(np.abs(held)) > 5.0  # metres: 6.8 s^2 (cf3) or 10 s^2 (cf) x 2.6 m/s^2


@pytest.mark.parametrize("run", [run_cf, run_cf3])
def test_log_starting_at_rest_starts_without_transient(run):
    log = _static_log(noise_f=0.02)
    res = run(log, BOOM)
    assert np.max(np.abs(res.y_tcp - log.truth["true_y_tcp"])) < 0.05


@pytest.fixture(scope="module")
def sample():
    return read_log(SAMPLE, DEFAULT_RIGID)


@pytest.mark.parametrize("drop, old_max", [(1, 6.0), (37, 0.9), (250, 0.5)])
@pytest.mark.parametrize("name", ["cf", "cf3"])
def test_sample_log_cut_in_motion(sample, drop, old_max, name):
    """pose1.csv pumps from t = 0; without its first rows the first a_y is far from its mean.
    After the 20 s warm-up the old start leaves cf3 errors of 6.8 m (one row dropped), 1.1 m
    (37) and 0.64 m (250); the robust start stays within 0.2 m of the full log's worst error
    (the transient of the 37-row cut, 0.58 m at most, has decayed to 0.18 m by then)."""
    boom = DEFAULT_RIGID
    full = get_pipeline(name)(sample, boom)
    log = sample.slice(slice(drop, None))
    sl = log.t - log.t[0] >= 20.0
    truth = log.truth["true_y_tcp"]
    worst_full = np.max(np.abs((full.y_tcp - sample.truth["true_y_tcp"])[drop:][sl]))
    new = np.abs(get_pipeline(name)(log, boom).y_tcp - truth)
    old = np.abs(get_pipeline(name)(log, boom, {"start": "first"}).y_tcp - truth)
    assert new[sl].max() < worst_full + 0.2 and new.max() < 0.6
    assert np.sqrt(np.mean(new[sl] ** 2)) < 0.2
    if name == "cf3":
        assert old[sl].max() > old_max


def test_spiked_first_row_of_the_sample_log(sample):
    """Every accelerometer of the first row off by 3 m/s^2: observer, accel_lp and cf3 start
    from the spike-free state (the old start: metres, and 13 cm after the warm-up)."""
    boom = DEFAULT_RIGID
    log = sample.slice(slice(0, None))
    for name in ("f_xi", "f_zeta", "tcp_f_xi", "tcp_f_zeta"):
        a = getattr(log, name).copy()
        a[0] += 3.0
        setattr(log, name, a)
    truth = log.truth["true_y_tcp"]
    for name, bound in (("observer", 0.1), ("accel_lp", 1.5), ("cf3", 0.35)):
        err = np.abs(get_pipeline(name)(log, boom).y_tcp - truth)
        old = np.abs(get_pipeline(name)(log, boom, {"start": "first"}).y_tcp - truth)
        assert err.max() < bound < old.max()


def test_cf3_corner_above_nyquist_is_refused_through_the_cli(tmp_path, capsys):
    from tcpest_cli.main import main
    params = tmp_path / "p.toml"
    params.write_text("[cf3]\nw = 1e9\n")
    code = main(["run", str(SAMPLE), "--pipelines", "cf3", "--params", str(params),
                 "--out", str(tmp_path / "r"), "-q"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "Nyquist" in err[0]
    assert f"{params}: [cf3].w = 1e+09 rad/s" in err[0]  # names the params file, table, key
    assert not (tmp_path / "r").exists()


def _bias_after_warmup(log, res, truth=None):
    """Mean error of y_T after the 20 s warm-up (m)."""
    late = log.t - log.t[0] >= 20.0
    return float(np.mean((res.y_tcp - log.truth["true_y_tcp"])[late]))


def test_observer_bias_on_pose2_is_the_accelerometers():
    """pose2.csv (seg4 gyro bias -0.012 rad/s): from b_hat_0 = 0 the observer's bias estimate
    needs its 48 s slow mode, and its mean error after the warm-up was -7.9 cm against
    accel_lp's -0.5 cm; from the fitted bias the two agree within 1 cm, and every segment's
    mean inclination error within 0.01 deg."""
    boom = load_boom(None)
    log = read_log(SAMPLES / "pose2.csv", boom)
    acc = get_pipeline("accel_lp")(log, boom)
    obs = get_pipeline("observer")(log, boom)
    assert abs(_bias_after_warmup(log, obs) - _bias_after_warmup(log, acc)) < 0.01
    late = log.t >= 20.0
    th = log.true_theta()[late]
    for i in range(log.n_segments):
        d = np.mean(obs.theta[late, i] - th[:, i]) - np.mean(acc.theta[late, i] - th[:, i])
        assert abs(np.degrees(d)) < 0.01, i
    old = get_pipeline("observer")(log, boom, {"start": "robust"})
    assert abs(_bias_after_warmup(log, old) - _bias_after_warmup(log, acc)) > 0.05
    for name in ("cf", "cf3"):  # their observer stage starts the same way
        res = get_pipeline(name)(log, boom)
        assert np.array_equal(res.theta, obs.theta)


def _field_file(d, stem):
    """The walkthrough's reference file (<stem>_ref.csv, or <stem>.ref.csv)."""
    return next(p for p in (d / f"{stem}_ref.csv", d / f"{stem}.ref.csv") if p.exists())


def test_observer_bias_on_the_calibrated_field_walkthrough(tmp_path):
    """The README walkthrough: calibrate on still.mcap, then the pumping log against its
    reference. The observer's mean error after the warm-up is within 1 cm of accel_lp's
    (from b_hat_0 = 0 it was -10.3 cm against +0.3 cm: its start-up transient)."""
    from tcpest.io.reference import read_reference
    from tcpest.runner import run_pipelines
    from tcpest.workflows.calibrate import calibrate
    d = SAMPLES / "field"
    cal = tmp_path / "field-boom.toml"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        calibrate([d / "still.mcap"], [_field_file(d, "still")], d / "boom.toml", cal)
        boom = load_boom(cal)
        log = read_log(d / "pump", boom)
        ref = read_reference(_field_file(d, "pump"), boom)
        bias = {}
        for start in ("fit", "robust"):
            params = {"observer": {"start": start}, "cf3": {"start": start}}
            run = run_pipelines(log, boom, ["accel_lp", "observer", "cf3"], params, reference=ref)
            bias[start] = {p: run.metrics["pipelines"][p]["y_tcp"]["bias"] for p in run.pipelines}
    assert abs(bias["fit"]["observer"] - bias["fit"]["accel_lp"]) < 0.01
    assert abs(bias["fit"]["cf3"] - bias["fit"]["accel_lp"]) < 0.01
    assert bias["robust"]["observer"] - bias["robust"]["accel_lp"] < -0.05


@pytest.mark.parametrize("name", ["ekf_attitude", "ekf", "ekf_rts"])
def test_kalman_filters_start_from_the_fitted_gyro_bias(name):
    """The EKFs' bias states start at the fit (the first update corrects theta only: P0 is
    diagonal; the smoother's first sample is smoothed), within 2e-4 rad/s of the gyros'
    biases of 0.01; start = "first": at 0."""
    t = np.arange(0, 40, 1 / FS)
    th, thd, thdd = sine_motion(t, [0.6, 0.3, -0.1, -0.5], [0.01] * 4, [0.3] * 4)
    log = rigid_boom_log(BOOM, t, th, thd, thdd, noise_f=0.02, noise_omega=0.002,
                         gyro_bias=np.array([0.01, -0.01, 0.005, 0.0]), seed=4)
    res = get_pipeline(name)(log, BOOM)
    theta_a = accel_inclination(log.f_xi, log.f_zeta)
    for i, bias in enumerate([0.01, -0.01, 0.005, 0.0]):
        fit = fit_gyro_bias(theta_a[:, i], log.omega[:, i], log.fs)
        b0 = res.channels[f"bias{i + 1}"][0]
        assert abs(fit.bias - bias) < 2e-4 and abs(b0 - bias) < 2e-4
        if name != "ekf_rts":
            assert b0 == fit.bias
    assert res.info["start"] == {"rule": "fit", "bias_fit_window_s": 30.0}
    if name != "ekf_rts":
        first = get_pipeline(name)(log, BOOM, {"start": "first"})
        assert all(first.channels[f"bias{i + 1}"][0] == 0.0 for i in range(4))
