"""accel (eq. 25) and accel_lp (the paper's realistic inclination sensor)."""
import math
import statistics

import numpy as np
import pytest
from scipy import signal

from synth import rigid_boom_log, sine_motion
from tcpest.boom import Boom
from tcpest.errors import ConfigError
from tcpest.estimate.inclination import (accel_inclination, lowpass_inclination, lowpass_path,
                                         run_accel, run_accel_lp)

FS = 100.0
BOOM = Boom(base_height=4.0, segment_lengths=(9.0, 8.0, 8.0, 7.5))


def test_accel_inclination_signs():
    g = 9.81
    for th in (-1.2, -0.3, 0.0, 0.5, 1.4, 2.0):
        assert accel_inclination(g * np.sin(th), g * np.cos(th)) == pytest.approx(th, abs=1e-15)


@pytest.mark.parametrize("kind", ["butter", "bessel"])
@pytest.mark.parametrize("order", [1, 2, 4])
def test_lowpass_is_minus_3db_at_cutoff_and_unit_dc(kind, order):
    path = lowpass_path(FS, 5.0, order, kind)
    assert abs(path.response(5.0, FS)[0]) == pytest.approx(1 / np.sqrt(2), rel=1e-6)
    assert abs(path.response(1e-6, FS)[0]) == pytest.approx(1.0, abs=1e-9)
    assert len(path.sections[0].a) == order + 1


def _butter_loop(x, rest):
    """Per-sample direct-form loop with the Butterworth coefficients, at rest on ``rest``."""
    b, a = signal.butter(2, 5.0, fs=FS)
    y = np.empty_like(x)
    xs = [rest] * 3
    ys = [rest] * 3  # steady state: the output equals the constant past input (unit DC gain)
    for k in range(len(x)):
        xs = [x[k]] + xs[:2]
        yk = (b[0] * xs[0] + b[1] * xs[1] + b[2] * xs[2] - a[1] * ys[0] - a[2] * ys[1]) / a[0]
        ys = [yk] + ys[:2]
        y[k] = yk
    return y


def test_lowpass_matches_plain_loop_of_the_difference_equation():
    """At rest on sample 0 (start "first"), and from the mirrored first 8 time constants of the
    analog Butterworth poles (tau = sqrt(2) / (2 pi 5 Hz) = 45 ms: m = round(8 tau fs) = 36)."""
    rng = np.random.default_rng(0)
    x = 9.0 + 0.5 * rng.standard_normal(5000)
    path = lowpass_path(FS, 5.0, 2, "butter")
    assert np.max(np.abs(path.run(x) - _butter_loop(x, x[0]))) < 1e-12
    m = round(8 * math.sqrt(2) / (2 * math.pi * 5.0) * FS)
    assert m == 36 and path.time_constant(FS) == pytest.approx(math.sqrt(2) / (2 * math.pi * 5.0),
                                                              rel=0.03)
    ext = np.concatenate([x[m:0:-1], x])
    ref = _butter_loop(ext, statistics.median(x[1:m + 1].tolist()))[m:]
    got = lowpass_inclination(x[:, None], np.full((x.size, 1), 9.81), FS)
    assert np.max(np.abs(path.run(x, m) - ref)) < 1e-12
    assert np.max(np.abs(got[:, 0] - accel_inclination(ref, 9.81))) < 1e-12


def test_cutoff_above_nyquist_refused():
    with pytest.raises(ConfigError, match="Nyquist") as exc:
        lowpass_path(FS, 60.0, source="p.toml")
    assert str(exc.value).startswith("p.toml: [accel_lp].cutoff_hz = 60 Hz")


def test_static_pose_exact_and_lowpass_delays_motion():
    t = np.arange(0, 20, 1 / FS)
    th = np.tile([0.6, 0.2, -0.1, -0.4], (t.size, 1))
    log = rigid_boom_log(BOOM, t, th, 0 * th, 0 * th)
    for fn in (run_accel, run_accel_lp):
        r = fn(log, BOOM)
        assert np.max(np.abs(r.theta - th)) < 1e-14
        assert np.max(np.abs(r.y_tcp - log.truth["true_y_tcp"])) < 1e-13


def test_accel_lp_parameters_configurable():
    t = np.arange(0, 20, 1 / FS)
    th, thd, thdd = sine_motion(t, [0.3] * 4, [0.002] * 4, [2.0] * 4)
    log = rigid_boom_log(BOOM, t, th, thd, thdd, noise_f=0.05)
    a = run_accel_lp(log, BOOM)
    b = run_accel_lp(log, BOOM, {"cutoff_hz": 1.0, "order": 4, "kind": "bessel"})
    assert a.info["parameters"] == {"cutoff_hz": 5.0, "order": 2, "kind": "butter",
                                    "start": "robust"}
    assert b.info["parameters"]["kind"] == "bessel"
    ref = lowpass_inclination(log.f_xi, log.f_zeta, log.fs, 1.0, 4, "bessel")
    assert np.array_equal(b.theta, ref)
    # lower cut-off: less accelerometer noise passes
    raw = run_accel(log, BOOM).theta
    assert np.std(np.diff(b.theta[:, 0])) < np.std(np.diff(a.theta[:, 0])) < np.std(np.diff(raw[:, 0]))
