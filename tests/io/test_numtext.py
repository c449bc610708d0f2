"""tcpest.io.numtext against Python's own number formatting, value by value."""
import json
import math

import numpy as np
import pytest

from tcpest.io.numtext import Text, g10_text, join, repr_text


def _edge_values() -> np.ndarray:
    """Zeros, non-finite, subnormal and extreme values, powers of ten and their neighbours,
    exact binary ties at the tenth significant digit, and values next to them."""
    v = [0.0, -0.0, math.nan, math.inf, -math.inf, 5e-324, -5e-324, 2.2250738585072014e-308,
         1.7976931348623157e308, -1.7976931348623157e308, 1e-280, 1e280, 1e-281, 1e281,
         0.1, 0.5, 1.5, 2.5, 3.0, 1200.0, 1e-4, 1e-5, 9.99999e-5, 1e16, 1e15, 9999999999999998.0,
         9999999999.5, 9999999999.4, 9999999999.6, 9.9999999995, 9.9999999996, 99999.999995,
         1234567890.5, 1234567891.5, 0.030000000000000002, 1700000000.01, 1.7e9 + 1 / 3]
    for k in range(-300, 301):
        p = 10.0 ** k
        v += [p, np.nextafter(p, 0), np.nextafter(p, np.inf), -p]
    ties = np.arange(1_000_000_000, 1_000_000_000 + 2000, dtype=np.float64) + 0.5  # exact
    v += ties.tolist() + (ties / 1024).tolist() + (ties * 2.0 ** 40).tolist()
    return np.array(v)


@pytest.fixture(scope="module")
def values() -> np.ndarray:
    rng = np.random.default_rng(11)
    n = 80_000
    wide = rng.uniform(1, 10, n) * 10.0 ** rng.uniform(-30, 30, n) * rng.choice([-1, 1], n)
    typical = rng.normal(size=n) * rng.choice([1e-6, 1e-3, 0.5, 30.0, 1e3], n)
    grid = np.arange(10_000) / 100.0 + rng.choice([0.0, 1.7e9], 10_000)  # time stamps
    bits = rng.integers(0, 2 ** 63, 20_000, dtype=np.uint64).view(np.float64)  # any double
    return np.concatenate([_edge_values(), wide, typical, np.round(typical, 3), grid, bits])


def test_g10_text_is_printf_10g_for_every_value(values):
    got = g10_text(values, nan=b"").strings()
    want = [b"" if v != v else ("%.10g" % v).encode() for v in values.tolist()]
    bad = [(v, g, w) for v, g, w in zip(values.tolist(), got, want) if g != w]
    assert not bad, bad[:5]


def test_repr_text_is_repr_for_every_value(values):
    got = repr_text(values, nonfinite=None).strings()
    want = [repr(v).encode() for v in values.tolist()]
    bad = [(v, g, w) for v, g, w in zip(values.tolist(), got, want) if g != w]
    assert not bad, bad[:5]


def test_repr_text_reads_back_exactly_and_writes_json_null(values):
    got = repr_text(values).strings()
    finite = np.isfinite(values)
    assert all(g == b"null" for g, f in zip(got, finite) if not f)
    back = np.array([float(g) for g, f in zip(got, finite) if f])
    assert np.array_equal(back.view(np.uint64), values[finite].view(np.uint64))  # -0.0 too
    assert json.loads(b"[" + b",".join(got) + b"]")[3] is None  # inf


def test_empty_and_non_contiguous_input():
    assert g10_text(np.array([])).strings() == [] and repr_text(np.array([])).strings() == []
    a = np.arange(20.0).reshape(4, 5)[:, 1]
    assert repr_text(a).strings() == [repr(v).encode() for v in a.tolist()]
    assert g10_text(a).strings() == [("%.10g" % v).encode() for v in a.tolist()]


def test_join_lays_out_rows_and_interleaves_layouts():
    x = np.array([1.5, -0.25, np.nan])
    y = np.array([1e-7, 2.0, 3e20])
    a, b = g10_text(x, nan=b""), repr_text(y)
    data, lengths = join([[a, b";", b, b"\n"], [b"<", a, b">"]], 3)
    want = []
    for i in range(3):
        xs, ys = a.strings()[i], b.strings()[i]
        want += [xs + b";" + ys + b"\n", b"<" + xs + b">"]
    assert bytes(data) == b"".join(want)
    assert lengths.tolist() == [len(w) for w in want]


def test_text_strings_follow_the_keep_mask():
    t = Text(np.frombuffer(b"abcdef", np.uint8).reshape(2, 3).copy(),
             np.array([[True, False, True], [False, False, False]]))
    assert t.strings() == [b"ac", b""] and t.lengths.tolist() == [2, 0]


def test_repr_text_below_1e_4_is_repr_value_by_value():
    """The values below 1e-4 (a gyro bias near zero fills whole columns with them) are laid out
    anew from orjson's digits: dense in every magnitude down to the subnormals, both signs,
    and around the powers of ten where orjson's and repr's layouts change."""
    rng = np.random.default_rng(5)
    v = rng.uniform(1, 10, 300_000) * 10.0 ** rng.integers(-323, -4, 300_000)
    v *= rng.choice([-1.0, 1.0], v.size)
    v = np.concatenate([v, np.round(rng.uniform(-1e-4, 1e-4, 50_000), 9)])
    for k in range(-323, -3):
        p = 10.0 ** k
        v = np.concatenate([v, [p, np.nextafter(p, 0), np.nextafter(p, 1), -p]])
    v = v[(v != 0) & (np.abs(v) < 1e-4)]
    got = repr_text(v).strings()
    want = [repr(x).encode() for x in v.tolist()]
    bad = [(x, g, w) for x, g, w in zip(v.tolist(), got, want) if g != w]
    assert not bad, bad[:5]
