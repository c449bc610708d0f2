"""SensorLog model: canonical columns round trip, pieces at gaps, clear errors."""
import numpy as np
import pytest

from tcpest.errors import InputError
from tcpest.log import Gap, LogMeta, SensorLog, segment_count


def _cols(n=10, N=3, tcp=True):
    rng = np.random.default_rng(1)
    cols = {"t": np.arange(n) * 0.01}
    for i in range(1, N + 1):
        for k in ("f_xi", "f_zeta", "omega"):
            cols[f"imu{i}_{k}"] = rng.standard_normal(n)
    if tcp:
        cols["tcp_f_xi"] = rng.standard_normal(n)
        cols["tcp_f_zeta"] = rng.standard_normal(n)
    cols["true_y_tcp"] = rng.standard_normal(n)
    cols["strain1"] = rng.standard_normal(n)
    return cols


@pytest.mark.parametrize("N", [3, 4, 5])
def test_columns_round_trip(N):
    cols = _cols(N=N)
    log = SensorLog.from_columns(cols)
    assert log.n_segments == N and segment_count(cols) == N
    assert log.has_tcp and log.has_truth and "strain1" in log.extra
    back = log.columns()
    assert list(back) == list(cols)
    for k in cols:
        np.testing.assert_array_equal(back[k], cols[k])


def test_missing_columns_are_named():
    cols = _cols()
    del cols["imu2_omega"]
    with pytest.raises(InputError, match="imu2_omega"):
        SensorLog.from_columns(cols, LogMeta(source="x.csv"))


def test_pieces_and_slice():
    cols = _cols(n=20)
    meta = LogMeta(gaps=[Gap(5, 0.04, 0.5), Gap(12, 0.6, 1.0)])
    log = SensorLog.from_columns(cols, meta)
    assert log.pieces() == [slice(0, 5), slice(5, 12), slice(12, 20)]
    sub = log.slice(slice(5, 20))
    assert [g.index for g in sub.meta.gaps] == [7]
    np.testing.assert_array_equal(sub.f_xi, log.f_xi[5:])


def test_json_safe_handles_numpy_and_non_finite():
    import json
    from tcpest.jsonsafe import json_safe
    obj = {"a": np.float64(1.5), "b": [np.nan, np.inf, 2.0], "c": np.arange(3), "d": (np.int64(4),),
           "e": np.bool_(True), 5: complex(1, -2)}
    out = json_safe(obj)
    assert json.loads(json.dumps(out, allow_nan=False)) == {
        "a": 1.5, "b": [None, None, 2.0], "c": [0, 1, 2], "d": [4], "e": True, "5": [1.0, -2.0]}


# ---- time windows ----------------------------------------------------------------------------

def _log(n=100, dt=0.01, t0=5.0, gaps=()):
    cols = _cols(n=n)
    cols["t"] = t0 + np.arange(n) * dt
    meta = LogMeta(source="w.csv", dt=dt, gaps=[Gap(i, cols["t"][i - 1], cols["t"][i]) for i in gaps])
    return SensorLog.from_columns(cols, meta)


def test_window_keeps_start_inclusive_end_exclusive():
    log = _log()
    w = log.window(5.1, 5.5)
    assert w.t[0] == pytest.approx(5.1) and w.t[-1] == pytest.approx(5.49) and w.n_samples == 40
    np.testing.assert_array_equal(w.f_xi, log.f_xi[10:50])
    np.testing.assert_array_equal(w.truth["true_y_tcp"], log.truth["true_y_tcp"][10:50])
    assert w.meta.window == {"start": 5.1, "end": 5.5, "requested": [5.1, 5.5], "t_first": w.t[0],
                             "t_last": w.t[-1], "samples": 40, "log_t_first": 5.0,
                             "log_t_last": log.t[-1], "log_samples": 100}
    assert log.meta.window is None and log.n_samples == 100  # the original is untouched
    assert log.window(None, 5.05).n_samples == 5 and log.window(5.95).n_samples == 5


def test_window_relative_bounds_and_gaps():
    log = _log(gaps=[30, 70])
    w = log.window("+0.2", "+0.8")
    assert w.t[0] == pytest.approx(5.2) and w.n_samples == 60
    assert [g.index for g in w.meta.gaps] == [10, 50]
    assert w.meta.window["requested"] == ["+0.2", "+0.8"]
    w.meta.warnings.append("x")
    assert "x" not in log.meta.warnings  # meta lists are the window's own


def test_window_bounds_outside_the_log_warn_or_fail():
    log = _log()
    w = log.window(0.0, 100.0)
    assert w.n_samples == 100 and len(w.meta.warnings) == 2
    assert "window start 0 s lies outside the log (the log spans 5 .. 5.99 s)" in w.meta.warnings[0]
    for a, b, msg in [(6.0, 7.0, r"window start 6 s is after the last sample \(the log spans "
                                  r"5 \.\. 5\.99 s\)"),
                      (1.0, 5.0, r"window end 5 s is at or before the first sample"),
                      (5.5, 5.2, r"window start 5\.5 s is not before its end 5\.2 s; give "
                                 r"--start < --end"),
                      (5.5, 5.505, r"window 5\.5 \.\. 5\.505 s keeps 1 sample\(s\), at least 2 "
                                   r"are needed"),
                      ("x", None, r"window start 'x' is not a time in seconds"),
                      (float("nan"), None, r"window start nan is not finite")]:
        with pytest.raises(InputError, match=msg) as exc:
            log.window(a, b)
        assert str(exc.value).startswith("w.csv: ") and "\n" not in str(exc.value)
