"""Error statistics, dynamic error (eq. 21), movement amplitude, metrics structure."""
import numpy as np
import pytest

from synth import rigid_boom_log, sine_motion
from tcpest.boom import Boom
from tcpest.errors import UsageError
from tcpest.estimate.result import PipelineResult
from tcpest.evaluate.metrics import (compute_metrics, dynamic_error, error_stats,
                                     movement_amplitude)

FS = 100.0
BOOM = Boom(base_height=4.0, segment_lengths=(9.0, 8.0, 8.0, 7.5))


def test_error_stats_closed_forms():
    s = error_stats(np.full(100, -0.2))
    assert s["rmse"] == pytest.approx(0.2) and s["bias"] == pytest.approx(-0.2)
    assert s["std"] == pytest.approx(0.0, abs=1e-15) and s["max_abs"] == pytest.approx(0.2)
    s = error_stats(np.tile([1.0, -1.0], 50))
    assert (s["rmse"], s["mae"], s["bias"], s["std"]) == pytest.approx((1.0, 1.0, 0.0, 1.0))
    s = error_stats(np.linspace(0, 100, 100001))
    assert s["p95_abs"] == pytest.approx(95.0) and s["p99_abs"] == pytest.approx(99.0)
    assert s["max_abs"] == 100.0 and s["n"] == 100001
    s = error_stats([1.0, np.nan, 3.0])
    assert s["n"] == 2 and s["bias"] == 2.0
    assert error_stats([])["rmse"] is None


def test_dynamic_error_is_highpass_eq21():
    t = np.arange(0, 60, 1 / FS)
    assert np.all(dynamic_error(np.full(t.size, 0.3), FS) == 0.0)  # offsets vanish, no transient
    for w in (0.3, 1.0, 5.0):
        e = dynamic_error(np.sin(w * t), FS)
        sl = t > 30
        M = np.column_stack([np.sin(w * t[sl]), np.cos(w * t[sl])])
        c, d = np.linalg.lstsq(M, e[sl], rcond=None)[0]
        h = 1j * w / (1j * w + 1.0)
        assert np.hypot(c, d) == pytest.approx(abs(h), rel=1e-4)
        assert np.arctan2(d, c) == pytest.approx(np.angle(h), abs=1e-3)


def test_movement_amplitude_of_sine():
    t = np.arange(0, 100, 1 / FS)
    y = 12 + 0.04 * np.sin(2 * np.pi * 0.3 * t + 0.4)
    a = movement_amplitude(y, t, 0.3)
    assert a["n_cycles"] == 29  # full 1/0.3 s windows in 99.99 s
    assert a["mean"] == pytest.approx(0.08, rel=1e-3) and a["max"] <= 0.08 + 1e-12
    assert movement_amplitude(y[:100], t[:100])["n_cycles"] == 0


def _log(truth=True):
    t = np.arange(0, 40, 1 / FS)
    th, thd, thdd = sine_motion(t, [0.5, 0.2, -0.1, -0.3], [0.003] * 4, [0.3] * 4)
    log = rigid_boom_log(BOOM, t, th, thd, thdd)
    if not truth:
        log.truth = {}
    return log


def _result(log, dy, dth=None):
    th = None if dth is None else log.true_theta() + dth
    return PipelineResult(name="x", t=log.t, y_tcp=log.truth["true_y_tcp"] + dy,
                          x_tcp=log.truth["true_x_tcp"], theta=th)


def test_compute_metrics_structure_and_warmup():
    log = _log()
    dy = np.where(log.t < 20, 5.0, 0.01)  # big error only inside the warm-up
    m = compute_metrics(log, {"a": _result(log, dy, 0.002), "b": _result(log, 0.0 * dy)}, 20.0)
    y = m["pipelines"]["a"]["y_tcp"]
    for k in ("rmse", "mae", "max_abs", "p95_abs", "p99_abs", "bias", "std",
              "dyn_rmse", "dyn_mae", "dyn_max_abs", "dyn_p95_abs", "dyn_p99_abs", "dyn_bias",
              "dyn_std", "amp_true", "amp_est", "amp_ratio", "n_cycles"):
        assert k in y
    assert y["rmse"] == pytest.approx(0.01) and y["bias"] == pytest.approx(0.01)
    assert y["n"] == np.sum(log.t >= 20)
    assert m["pipelines"]["a"]["theta3"]["bias"] == pytest.approx(0.002)
    assert "theta1" not in m["pipelines"]["b"]  # no per-segment estimate
    assert m["pipelines"]["b"]["y_tcp"]["amp_ratio"] == pytest.approx(1.0)
    assert m["evaluation"]["warmup_s"] == 20.0


def test_no_truth_gives_none_and_bad_warmup_is_refused():
    log = _log(truth=False)
    r = PipelineResult(name="x", t=log.t, y_tcp=log.t * 0, x_tcp=log.t * 0)
    assert compute_metrics(log, {"x": r}) is None
    with pytest.raises(UsageError, match="warm-up"):
        compute_metrics(_log(), {"x": _result(_log(), 0.0)}, warmup=100.0)


def test_nan_truth_stretch_does_not_spoil_dynamic_error():
    log = _log()
    log.truth["true_y_tcp"] = log.truth["true_y_tcp"].copy()
    log.truth["true_y_tcp"][2500:2600] = np.nan
    dy = np.where(log.t < 35, 0.01, 0.02)
    m = compute_metrics(log, {"a": _result(log, dy)}, 20.0)["pipelines"]["a"]["y_tcp"]
    assert m["n"] == np.sum(log.t >= 20) - 100 and m["n_missing"] == 100
    # the stretch after the NaNs (26-40 s) loses its first 5/w_HP = 5 s of start-up
    assert m["dyn_n"] == m["n"] - 500 and np.isfinite(m["dyn_rmse"])
    assert m["dyn_max_abs"] == pytest.approx(0.01, rel=1e-2)  # the 1 cm step through s/(s+1)


def _movement_amplitude_loop(y, t, f_pump):
    """The former implementation's formula as a plain loop (y[idx == k] per window)."""
    y, t = np.asarray(y, float), np.asarray(t, float)
    period = 1.0 / f_pump
    none = {"mean": None, "median": None, "max": None, "n_cycles": 0}
    if t.size == 0 or t[-1] - t[0] < period:
        return none
    idx = np.floor((t - t[0]) / period).astype(int)
    n_full = int((t[-1] - t[0]) // period)
    pp = []
    for k in range(n_full):
        seg = [v for v, i in zip(y, idx) if i == k and np.isfinite(v)]
        if seg:
            pp.append(max(seg) - min(seg))
    if not pp:
        return none
    pp = np.array(pp)
    return {"mean": float(pp.mean()), "median": float(np.median(pp)), "max": float(pp.max()),
            "n_cycles": int(pp.size)}


AMP_CASES = ["plain", "nan", "inf", "gap", "all_nan_window", "jitter", "unsorted", "short",
             "all_nan"]


@pytest.mark.parametrize("case", AMP_CASES)
def test_movement_amplitude_equals_reference_loop(case):
    rng = np.random.default_rng(AMP_CASES.index(case))
    t = np.arange(0, 40, 0.05) + 3.7
    y = rng.normal(10, 0.3, t.size)
    if case == "nan":
        y[rng.random(t.size) < 0.2] = np.nan
    if case == "inf":
        y[rng.integers(0, t.size, 20)] = np.inf
        y[rng.integers(0, t.size, 20)] = -np.inf
        y[rng.integers(0, t.size, 20)] = np.nan
    if case == "gap":  # 9 s without samples: whole windows empty
        keep = (t < 12) | (t > 21)
        t, y = t[keep], y[keep]
    if case == "all_nan_window":
        y[(t > 10) & (t < 17.5)] = np.nan
    if case == "jitter":
        t = np.sort(t + rng.uniform(-0.02, 0.02, t.size))
    if case == "unsorted":
        p = rng.permutation(t.size - 2) + 1  # keep first and last stamp in place
        t = np.concatenate([t[:1], t[1:-1][p - 1], t[-1:]])
    if case == "short":
        t, y = t[:70], y[:70]  # 3.45 s: one full window of 1/0.3 s
    if case == "all_nan":
        y[:] = np.nan
    for f in (0.3, 0.17, 1.0):
        assert movement_amplitude(y, t, f) == _movement_amplitude_loop(y, t, f)
    ref = _movement_amplitude_loop(y, t, 0.3)
    assert ref["n_cycles"] == {"gap": 9, "all_nan_window": 9, "short": 1,
                               "all_nan": 0}.get(case, 11)
