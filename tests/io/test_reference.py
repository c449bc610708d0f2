"""Reference files of a separate instrument: read, checked, bad input refused in one line."""
import math
import warnings

import numpy as np
import pytest

from tcpest.boom import load_boom
from tcpest.errors import InputError
from tcpest.io.reference import read_reference, write_reference


def _ref(tmp_path, text, name="ref.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_round_trip_with_nan_rows_and_irregular_stamps(tmp_path):
    rng = np.random.default_rng(1)
    t = np.cumsum(rng.uniform(0.04, 0.06, 500)) + 1234.5  # ~20 Hz, jittered, own clock
    y = 3.0 + 0.1 * np.sin(2 * math.pi * 0.3 * t)
    x = 30.0 + 0.01 * np.cos(t)
    y[[10, 11, 300]] = np.nan
    p = write_reference(tmp_path / "r.csv", t, y, x)
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        ref = read_reference(p, load_boom(None))
    assert ref.n == 497 and ref.n_rows == 500 and ref.n_skipped == 3
    assert any("3 of 500 reference rows" in str(w.message) for w in rec)
    ok = np.isfinite(y)
    np.testing.assert_array_equal(ref.t, t[ok])  # exact: shortest round-trip decimals
    np.testing.assert_array_equal(ref.y_tcp, y[ok])
    np.testing.assert_array_equal(ref.x_tcp, x[ok])
    assert ref.rate_hz == pytest.approx(20.0, rel=0.05)
    s = ref.summary()
    assert s["samples_read"] == 497 and s["skipped"] == 3 and len(s["sha256"]) == 64
    assert s["has_x_tcp"]
    # the only dropout longer than 3 steps can be the two skipped rows 10, 11
    assert all((g["t_before"], g["t_after"]) == (t[9], t[12]) for g in s["gaps"])


def test_dropouts_are_listed_as_gaps(tmp_path):
    t = np.r_[np.arange(0, 10, 0.1), np.arange(15, 20, 0.1)]
    ref = read_reference(write_reference(tmp_path / "r.csv", t, np.ones_like(t)))
    assert ref.x_tcp is None
    assert ref.gaps() == [(pytest.approx(9.9), pytest.approx(15.0))]


@pytest.mark.parametrize("text, match", [
    ("t,y_tcp\n0,1\n0.1,1\n0.05,1\n", r"reference time not increasing at data row 3: t = 0.05 after 0.1; sort"),
    ("t,y_tcp\n0,1\n50,1\n100,1\n150,1\n", r"look like milliseconds \(median step 50; 20 Hz if t were in ms\)"),
    ("t,y_tcp\n0,3100\n0.05,3120\n0.1,3090\n", r"heights are implausible: median \|y_tcp\| = 3100.*\(millimetres\?\)"),
    ("t,height\n0,1\n1,2\n", r"lacks column\(s\) y_tcp \(has t, height\)"),
    ("t;y_tcp\n0;1\n1;2\n", r"semicolon-separated"),
    ("t,y_tcp\n0,1\n0.1,abc\n", r"non-numeric value 'abc' in column y_tcp, data row 2"),
    ("t,y_tcp\n0,1\n0.1,nan\n", r"1 usable rows \(of 2\)"),
    ("", r"empty reference file"),
])
def test_bad_reference_files_are_one_line_errors(tmp_path, text, match):
    p = _ref(tmp_path, text)
    with pytest.raises(InputError, match=match) as exc:
        read_reference(p, load_boom(None))
    assert str(exc.value).startswith(str(p)) and "\n" not in str(exc.value)


def test_missing_file_and_folder(tmp_path):
    with pytest.raises(InputError, match="reference file not found"):
        read_reference(tmp_path / "none.csv")
    with pytest.raises(InputError, match="is a directory"):
        read_reference(tmp_path)


def test_odd_rate_and_extra_columns_warn(tmp_path):
    t = np.arange(0, 20, 0.002)  # 500 Hz
    p = tmp_path / "r.csv"
    import pandas as pd
    pd.DataFrame({"t": t, "y_tcp": np.ones_like(t), "quality": 1}).to_csv(p, index=False)
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        ref = read_reference(p)
    msgs = [str(w.message) for w in rec]
    assert any("reference rate 500 Hz" in m for m in msgs)
    assert any("columns quality ignored" in m for m in msgs)
    assert ref.warnings == msgs
