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
