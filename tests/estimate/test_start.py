"""How the batch pipelines start (``start = "robust"``): observers from the gyro-carried median
of their first fast time constant, filters from the mirror image of their first samples. A log
that starts in motion or on a spike no longer starts on a transient of metres."""
import dataclasses
import warnings
from pathlib import Path

import numpy as np
import pytest
from scipy import signal

from synth import rigid_boom_log
from tcpest.boom import Boom, load_boom
from tcpest.estimate.complementary import cf3_filters, cf_filters, run_cf, run_cf3
from tcpest.estimate.pipelines import get_pipeline
from tcpest.io import read_log

BOOM = Boom(base_height=4.0, segment_lengths=(9.0, 8.0, 8.0, 7.5))
FS = 100.0
SAMPLE = Path(__file__).resolve().parents[2] / "sample_logs" / "pose1.csv"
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
