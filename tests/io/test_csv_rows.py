"""CSV rows and time stamps: short rows, a last line cut short, implausible sample rates, a boom
path that is a folder."""
import warnings

import numpy as np
import pandas as pd
import pytest

from io_fixtures import make_log
from tcpest.boom import load_boom
from tcpest.errors import ConfigError, InputError
from tcpest.io import csvlog, read_log, write_log
from tcpest.io.reader import IngestWarning
from tcpest.io.timebase import check_rate
from tcpest_cli.main import main


def _lines(tmp_path, n=300, **kw):
    """Header + data lines (without line breaks) of a canonical CSV written by tcpest."""
    p = tmp_path / "src.csv"
    log = make_log(n=n, **kw)
    write_log(log, p)
    return log, p.read_text().splitlines()


def _fields(line):
    return line.count(",") + 1


def _read_quiet(path, **kw):
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        log = read_log(path, **kw)
    return log, [str(w.message) for w in rec if issubclass(w.category, IngestWarning)]


# ---- rows with too few fields -------------------------------------------------------

@pytest.mark.parametrize("keep", [1, 5, -1])
def test_short_row_is_refused_with_file_and_line(tmp_path, keep):
    _, lines = _lines(tmp_path)
    n = _fields(lines[0])
    keep = keep % n  # -1: only the last field missing
    lines[100] = ",".join(lines[100].split(",")[:keep])  # data row 100 = line 101
    p = tmp_path / "short.csv"
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError) as exc:
        read_log(p)
    msg = str(exc.value)
    assert msg.startswith(f"{p}: line 101 has {keep} fields, the header has {n};")
    assert "\n" not in msg


def test_first_of_several_short_rows_is_named_and_blank_lines_count(tmp_path):
    _, lines = _lines(tmp_path)
    lines[200] = ",".join(lines[200].split(",")[:5])
    lines[50] = ",".join(lines[50].split(",")[:7])
    lines.insert(10, "")  # blank lines are skipped but counted as lines
    lines.insert(10, "   ")
    p = tmp_path / "short.csv"
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError, match=r"short\.csv: line 53 has 7 fields"):
        read_log(p)


def test_short_row_in_crlf_file(tmp_path):
    _, lines = _lines(tmp_path)
    lines[3] = ",".join(lines[3].split(",")[:2])
    p = tmp_path / "crlf.csv"
    p.write_bytes(("\r\n".join(lines) + "\r\n").encode())
    with pytest.raises(InputError, match=r"crlf\.csv: line 4 has 2 fields"):
        read_log(p)


def test_cli_short_row_exit_2_one_line(tmp_path, capsys):
    _, lines = _lines(tmp_path)
    lines[100] = ",".join(lines[100].split(",")[:5])
    p = tmp_path / "short.csv"
    p.write_text("\n".join(lines) + "\n")
    assert main(["info", str(p)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and err.startswith("tcpest: error: ")
    assert f"{p}: line 101 has 5 fields" in err


def test_blank_lines_and_empty_last_cells_are_still_fine(tmp_path):
    log, lines = _lines(tmp_path)
    # an empty cell in the last column (all fields present) is a NaN, not a short row
    cells = lines[20].split(",")
    cells[-1] = ""
    lines[20] = ",".join(cells)
    body = lines[:5] + ["", "  "] + lines[5:] + ["", ""]
    for name, text in [("lf.csv", "\n".join(body) + "\n"), ("crlf.csv", "\r\n".join(body) + "\r\n")]:
        p = tmp_path / name
        p.write_bytes(text.encode())
        back, warns = _read_quiet(p)
        assert back.n_samples == log.n_samples and warns == []
        assert np.array_equal(back.f_xi, log.f_xi) and np.array_equal(back.t, log.t)
        last = list(log.columns())[-1]
        assert back.meta.nan_counts.get(last) == 1


def test_ragged_scan_across_blocks_matches_a_line_by_line_reference(tmp_path, monkeypatch):
    _, lines = _lines(tmp_path, n=400)
    rng = np.random.default_rng(4)
    n = _fields(lines[0])
    body = list(lines)
    for k in sorted(rng.choice(np.arange(1, len(body)), 40, replace=False), reverse=True):
        body.insert(int(k), "" if k % 2 else " \t")
    bad_at = 300
    body[bad_at] = ",".join(body[bad_at].split(",")[:9]) if body[bad_at].strip() else "1,2"
    text = "\r\n".join(body) + "\r\n"
    p = tmp_path / "blocks.csv"
    p.write_bytes(text.encode())
    ref = next((i + 1, _fields(s)) for i, s in enumerate(text.split("\r\n"))
               if s.strip() and _fields(s) != n)
    for block in (97, 1000, 1 << 24):  # lines cut across blocks, and a single block
        monkeypatch.setattr(csvlog, "_BLOCK", block)
        assert csvlog._first_ragged_line(p, n, p.stat().st_size) == ref


# ---- last line cut short (no final line break) ---------------------------------------

@pytest.mark.parametrize("cut", ["mid_row", "mid_number_of_a_middle_field", "after_a_comma",
                                 "only_t"])
def test_cut_last_line_is_dropped_with_a_warning(tmp_path, cut):
    log, lines = _lines(tmp_path)
    last = lines[-1]
    cells = last.split(",")
    cutted = {"mid_row": ",".join(cells[:12]),
              "mid_number_of_a_middle_field": ",".join(cells[:4]) + "," + cells[4][:3],
              "after_a_comma": last[:last.rfind(",") + 1],
              "only_t": cells[0][:2]}[cut]
    p = tmp_path / "cut.csv"
    p.write_text("\n".join(lines[:-1] + [cutted]))
    back, warns = _read_quiet(p)
    assert warns == [f"{p}: last line is incomplete (no newline): ignored; the file was "
                     "probably cut short"]
    assert back.n_samples == log.n_samples - 1
    assert np.array_equal(back.t, log.t[:-1]) and np.array_equal(back.omega, log.omega[:-1])
    assert back.meta.nan_counts == {} or all(v == 0 for v in back.meta.nan_counts.values())


def test_complete_last_line_without_newline_is_accepted_silently(tmp_path):
    log, lines = _lines(tmp_path)
    p = tmp_path / "noeol.csv"
    p.write_text("\n".join(lines))
    back, warns = _read_quiet(p)
    assert warns == [] and back.n_samples == log.n_samples
    for k, v in log.columns().items():
        assert np.array_equal(back.columns()[k], v), k


def test_cut_last_line_and_a_short_middle_row(tmp_path):
    _, lines = _lines(tmp_path)
    lines[40] = ",".join(lines[40].split(",")[:3])
    p = tmp_path / "both.csv"
    p.write_text("\n".join(lines[:-1] + [lines[-1][:20]]))
    with pytest.raises(InputError, match=r"both\.csv: line 41 has 3 fields"):
        _read_quiet(p)


def test_only_data_row_cut_short(tmp_path):
    _, lines = _lines(tmp_path)
    p = tmp_path / "one.csv"
    p.write_text(lines[0] + "\n" + lines[1][:25])
    with pytest.raises(InputError, match=r"one\.csv: no complete data row \(the only one is cut "
                                         r"short, no newline\); the log is empty"):
        read_log(p)


def test_cli_cut_last_line_warns_once(tmp_path, capsys):
    _, lines = _lines(tmp_path)
    p = tmp_path / "cut.csv"
    p.write_text("\n".join(lines[:-1] + [lines[-1][:30]]))
    assert main(["info", str(p)]) == 0
    err = capsys.readouterr().err
    assert err.count("last line is incomplete (no newline)") == 1
    assert f"tcpest: warning: {p}: last line is incomplete" in err


# ---- implausible sample rates -----------------------------------------------------------

def _rescaled(tmp_path, factor, name, n=300):
    p = tmp_path / "src.csv"
    write_log(make_log(n=n), p)
    df = pd.read_csv(p)
    df["t"] = df["t"] * factor
    for c in df.columns:  # the same motion, slower: rates in rad/s of the new time base
        if c.endswith("_omega"):
            df[c] = df[c] / factor
    out = tmp_path / name
    df.to_csv(out, index=False)
    return out


@pytest.mark.parametrize("factor, unit, step", [(1e3, "milliseconds", "10 s"),
                                                (1e6, "microseconds", "10000 s"),
                                                (1e9, "nanoseconds", "1e+07 s")])
def test_time_stamps_in_other_units_are_refused(tmp_path, factor, unit, step):
    p = _rescaled(tmp_path, factor, "t_unit.csv")
    with pytest.raises(InputError) as exc:
        read_log(p)
    msg = str(exc.value)
    assert msg.startswith(f"{p}: time stamps look like {unit} (median step {step}")
    assert msg.endswith("convert t to seconds") and "\n" not in msg


def test_cli_run_t_in_ms_names_the_time_column_not_a_filter(tmp_path, capsys):
    p = _rescaled(tmp_path, 1e3, "t_ms.csv", n=1500)
    assert main(["run", str(p), "--out", str(tmp_path / "run"), "-q"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "look like milliseconds (median step 10 s" in err
    assert "Nyquist" not in err and not (tmp_path / "run").exists()


@pytest.mark.parametrize("fs", [3.0, 1e5, 1e6])
def test_other_implausible_rates_warn_naming_the_rate(tmp_path, fs):
    p = _rescaled(tmp_path, 100.0 / fs, "odd.csv")
    back, warns = _read_quiet(p, gyro_units="rad/s")  # 100 kHz: p99 |omega| 67 rad/s, as stated
    assert back.dt == pytest.approx(1 / fs)
    hits = [w for w in warns if "implausible for boom IMUs" in w]
    assert len(hits) == 1 and hits[0].startswith(f"{p}: sample rate {fs:.3g} Hz")
    assert hits[0] in back.meta.warnings


@pytest.mark.parametrize("fs", [5.0, 25.0, 100.0, 1000.0, 10e3])
def test_plausible_rates_are_silent(fs):
    assert check_rate(1.0 / fs, "x.csv") is None


def test_rate_bands():
    # typical IMU periods (20 Hz .. 2 kHz) times 1e3 are ms stamps; just outside: a warning
    for dt in (0.5, 1.0, 10.0, 50.0):
        with pytest.raises(InputError, match="milliseconds"):
            check_rate(dt, "x.csv")
    for dt in (0.3, 60.0, 1e-5):
        assert "implausible" in check_rate(dt, "x.csv")


# ---- boom path that is a folder ----------------------------------------------------------

def test_boom_folder_is_not_a_boom_file(tmp_path):
    d = tmp_path / "dir.toml"
    d.mkdir()
    with pytest.raises(ConfigError, match=r"dir\.toml: is a directory, not a boom file; pass a "
                                          r"TOML file with --boom"):
        load_boom(d)
    with pytest.raises(ConfigError, match=r"none\.toml: boom file not found"):
        load_boom(tmp_path / "none.toml")


def test_cli_boom_folder_exit_2(tmp_path, capsys):
    p = tmp_path / "a.csv"
    write_log(make_log(n=600), p)
    d = tmp_path / "boomdir"
    d.mkdir()
    assert main(["run", str(p), "--boom", str(d), "--out", str(tmp_path / "r"), "-q"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"tcpest: error: {d}: is a directory, not a boom file; pass a TOML file with --boom"
