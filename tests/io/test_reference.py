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


# ---- rows: a cut last line, ragged rows (the log reader's rules, tcpest.io.csvlog) ----------
def _rows(tmp_path, n=100, x=True):
    t = 10.0 + 0.05 * np.arange(n)
    y = 3.7 + 0.1 * np.sin(t)
    p = write_reference(tmp_path / "src.csv", t, y, 29.0 + 0.01 * np.cos(t) if x else None)
    return t, y, p.read_text().splitlines()


def _read_warned(p):
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        ref = read_reference(p)
    return ref, [str(w.message) for w in rec]


@pytest.mark.parametrize("x", [True, False])
@pytest.mark.parametrize("cut", ["inside_y", "after_y_comma", "inside_last_number", "only_t"])
def test_a_last_line_without_line_break_is_ignored_with_a_warning(tmp_path, x, cut):
    """The field pump reference cut to ``85.58,3.`` was read as y = 3.0 m: a line without its
    line break may be cut anywhere, also inside its last number, so it is never used."""
    t, y, lines = _rows(tmp_path, x=x)
    last = lines[-1]
    cells = last.split(",")
    cutted = {"inside_y": f"{cells[0]},{cells[1][:2]}", "after_y_comma": f"{cells[0]},",
              "inside_last_number": last[:-2], "only_t": cells[0][:3]}[cut]
    p = tmp_path / "cut.csv"
    p.write_text("\n".join(lines[:-1] + [cutted]))
    ref, msgs = _read_warned(p)
    assert ref.n == t.size - 1 and ref.n_rows == t.size - 1 and ref.n_skipped == 0
    np.testing.assert_array_equal(ref.t, t[:-1])
    np.testing.assert_array_equal(ref.y_tcp, y[:-1])
    assert [m for m in msgs if "last line" in m] == [
        f"{p}: last line is incomplete (no newline): ignored; the file was probably cut short"]
    assert ref.warnings == msgs


def test_a_complete_file_with_its_line_break_loses_nothing(tmp_path):
    t, y, lines = _rows(tmp_path)
    p = tmp_path / "ok.csv"
    p.write_text("\n".join(lines) + "\n")
    ref, msgs = _read_warned(p)
    assert msgs == [] and ref.n == t.size
    np.testing.assert_array_equal(ref.y_tcp, y)


@pytest.mark.parametrize("row, keep, n_fields", [(40, 2, 2), (40, 1, 1), (77, 4, 4)])
def test_a_ragged_row_is_refused_naming_its_line(tmp_path, row, keep, n_fields):
    _, _, lines = _rows(tmp_path)
    cells = lines[row].split(",")
    lines[row] = ",".join((cells + ["1.5"])[:keep])  # too few fields, or one too many
    p = tmp_path / "ragged.csv"
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError) as exc:
        read_reference(p)
    msg = str(exc.value)
    assert msg.startswith(f"{p}: line {row + 1} has {n_fields} fields, the header has 3;")
    assert "\n" not in msg


def test_empty_cells_are_nan_rows_not_ragged_rows(tmp_path):
    t, y, lines = _rows(tmp_path)
    c = lines[30].split(",")
    lines[30] = f"{c[0]},,{c[2]}"  # the prism lost: y empty, every field there
    c = lines[50].split(",")
    lines[50] = f"{c[0]},{c[1]},"  # x empty
    p = tmp_path / "nan.csv"
    p.write_text("\n".join(lines) + "\n")
    ref, msgs = _read_warned(p)
    assert ref.n == t.size - 1 and ref.n_skipped == 1
    assert msgs == [f"{p}: 1 of {t.size} reference rows without a finite t and y_tcp skipped"]
    assert np.isnan(ref.x_tcp[49 - 1])  # data row 50 -> sample 48 after the skipped row 30
