"""Canonical CSV: round trips, bit-exact pass-through, and every bad-input message."""
import numpy as np
import pytest

from io_fixtures import boom_n, make_log
from tcpest.errors import InputError, OutputExistsError
from tcpest.io import read_log, write_log
from tcpest.io.reader import IngestWarning


def _write_cols(path, cols: dict, fmt=repr):
    names = list(cols)
    n = len(cols[names[0]])
    lines = [",".join(names)]
    for k in range(n):
        lines.append(",".join(cols[c][k] if isinstance(cols[c][k], str) else fmt(float(cols[c][k]))
                              for c in names))
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.mark.parametrize("N", [3, 4, 5])
def test_round_trip_any_segment_count(tmp_path, N):
    log = make_log(boom_n(N), n=400)
    write_log(log, tmp_path / "a.csv")
    back = read_log(tmp_path / "a.csv", boom_n(N))
    assert back.n_segments == N and back.has_tcp and back.tcp_omega is not None and back.has_truth
    for k, v in log.columns().items():
        assert np.array_equal(back.columns()[k], v), k
    assert back.meta.format == "csv" and back.meta.gaps == [] and back.meta.dt == pytest.approx(0.01)


def test_uniform_csv_passes_through_bit_exact(tmp_path):
    # t written with arbitrary decimals: 0.1 + k * 0.01 (not exactly representable) is kept as is
    log = make_log(n=300, t0=0.1)
    write_log(log, tmp_path / "a.csv")
    back = read_log(tmp_path / "a.csv")
    assert np.array_equal(back.t, log.t)
    assert "kept as recorded" in back.meta.time_base


def test_output_never_overwritten_without_force(tmp_path):
    log = make_log(n=50)
    p = tmp_path / "a.csv"
    write_log(log, p)
    before = p.read_bytes()
    with pytest.raises(OutputExistsError):
        write_log(make_log(n=60), p)
    assert p.read_bytes() == before
    write_log(make_log(n=60), p, force=True)
    assert read_log(p).n_samples == 60


def test_missing_columns_are_named(tmp_path):
    cols = make_log(n=20).columns()
    del cols["imu2_omega"], cols["imu3_f_zeta"]
    p = _write_cols(tmp_path / "m.csv", cols)
    with pytest.raises(InputError, match=r"m\.csv: missing required columns: imu2_omega, imu3_f_zeta"):
        read_log(p)


def test_no_time_column(tmp_path):
    cols = make_log(n=20).columns()
    del cols["t"]
    with pytest.raises(InputError, match="missing required columns: t"):
        read_log(_write_cols(tmp_path / "m.csv", cols))


def test_only_one_tcp_axis_is_missing_column(tmp_path):
    cols = make_log(n=20).columns()
    del cols["tcp_f_zeta"]
    with pytest.raises(InputError, match="tcp_f_zeta"):
        read_log(_write_cols(tmp_path / "m.csv", cols))


def test_non_numeric_cell_names_column_and_row(tmp_path):
    cols = {k: [repr(x) for x in v.tolist()] for k, v in make_log(n=30).columns().items()}
    cols["imu2_f_zeta"][17] = "9.8x"
    p = _write_cols(tmp_path / "bad.csv", cols, fmt=str)
    with pytest.raises(InputError, match=r"bad\.csv: non-numeric value in column imu2_f_zeta, "
                                         r"data row 18 \(line 19\): '9\.8x'"):
        read_log(p)


def test_ragged_rows(tmp_path):
    p = tmp_path / "r.csv"
    cols = make_log(n=5).columns()
    _write_cols(p, cols)
    p.write_text(p.read_text() + "1,2,3\n" + ",".join(["1"] * (len(cols) + 2)) + "\n")
    with pytest.raises(InputError, match=r"r\.csv: "):
        read_log(p)


def test_header_only_and_duplicate_columns(tmp_path):
    log = make_log(n=5)
    names = list(log.columns())
    p = tmp_path / "h.csv"
    p.write_text(",".join(names) + "\n")
    with pytest.raises(InputError, match="no data rows"):
        read_log(p)
    p.write_text(",".join(names + ["imu1_omega"]) + "\n" + ",".join(["1"] * (len(names) + 1)) + "\n")
    with pytest.raises(InputError, match="duplicate columns imu1_omega"):
        read_log(p)


@pytest.mark.parametrize("kind", ["decreasing", "duplicate"])
def test_non_monotonic_time_says_where(tmp_path, kind):
    cols = make_log(n=100).columns()
    t = cols["t"].copy()
    t[41] = t[40] if kind == "duplicate" else t[40] - 0.005
    cols["t"] = t
    p = _write_cols(tmp_path / "t.csv", cols)
    with pytest.raises(InputError, match=rf"t\.csv: {kind} time stamp at sample 41 \(t = 0\.4 then (0\.4|0\.395);"):
        read_log(p)


def test_nan_rows_counted_short_holes_interpolated_long_holes_gaps(tmp_path):
    log = make_log(n=1000, noise=0.0)
    cols = {k: v.copy() for k, v in log.columns().items()}
    # a linear channel so interpolation has a closed form
    cols["imu1_omega"] = 0.01 + 0.002 * cols["t"]
    cols["imu1_omega"][100:102] = np.nan  # 2 samples: neighbours 3 dt apart -> interpolated
    cols["imu2_f_xi"][500] = np.inf  # 1 sample -> interpolated
    cols["imu3_f_zeta"][700:710] = np.nan  # 10 samples -> rows dropped, a gap
    cols["true_y_tcp"][5] = np.nan  # optional column: counted, kept as NaN
    p = _write_cols(tmp_path / "n.csv", cols)
    with pytest.warns(IngestWarning, match="13 rows with NaN/inf IMU values: 3 values interpolated"):
        back = read_log(p)
    m = back.meta
    assert m.nan_counts["imu1_omega"] == 2 and m.nan_counts["imu2_f_xi"] == 1
    assert m.nan_counts["imu3_f_zeta"] == 10 and m.nan_counts["true_y_tcp"] == 1
    assert back.n_samples == 990
    assert np.allclose(back.omega[100:102, 0], 0.01 + 0.002 * back.t[100:102], rtol=0, atol=1e-15)
    # the interpolated value of a non-linear channel lies between its neighbours
    lo, hi = sorted((cols["imu2_f_xi"][499], cols["imu2_f_xi"][501]))
    assert lo <= back.f_xi[500, 1] <= hi
    assert len(m.gaps) == 1 and m.gaps[0].index == 700
    assert m.gaps[0].t_before == pytest.approx(6.99) and m.gaps[0].t_after == pytest.approx(7.10)
    assert np.isnan(back.truth["true_y_tcp"][5])
    # untouched samples are bit-exact
    assert np.array_equal(back.f_xi[:, 0], np.delete(cols["imu1_f_xi"], np.s_[700:710]))
    assert any("NaN/inf" in w for w in m.warnings)


def test_mostly_missing_channel_is_refused(tmp_path):
    cols = make_log(n=100).columns()
    cols["tcp_f_xi"] = cols["tcp_f_xi"].copy()
    cols["tcp_f_xi"][::3] = np.nan
    cols["tcp_f_xi"][1::3] = np.nan
    with pytest.raises(InputError, match=r"channel tcp_f_xi .* is 67% NaN/inf \(67 of 100 samples\)"):
        read_log(_write_cols(tmp_path / "x.csv", cols))


def test_nan_time_is_refused(tmp_path):
    cols = make_log(n=30).columns()
    cols["t"] = cols["t"].copy()
    cols["t"][7] = np.nan
    with pytest.raises(InputError, match="time column t is NaN/inf at data row 8"):
        read_log(_write_cols(tmp_path / "x.csv", cols))


def test_jittery_csv_is_resampled_onto_uniform_grid(tmp_path):
    rng = np.random.default_rng(3)
    n = 500
    t = np.arange(n) * 0.01 + rng.uniform(-0.002, 0.002, n)
    cols = {"t": t}
    for i in (1, 2):  # linear in t: linear interpolation is exact
        cols[f"imu{i}_f_xi"] = 0.5 + 0.1 * t
        cols[f"imu{i}_f_zeta"] = 9.7 - 0.05 * t
        cols[f"imu{i}_omega"] = 0.02 * t
    back = read_log(_write_cols(tmp_path / "j.csv", cols))
    assert "resampled" in back.meta.time_base
    d = np.diff(back.t)
    assert np.allclose(d, back.meta.dt, rtol=0, atol=1e-12)
    assert back.meta.dt == pytest.approx(np.median(np.diff(t)))
    assert np.allclose(back.f_xi, 0.5 + 0.1 * back.t[:, None], atol=1e-12)
    assert np.allclose(back.omega, 0.02 * back.t[:, None], atol=1e-12)
    assert back.t[0] == t[0] and back.t[-1] <= t[-1]


def test_semicolon_separated_export_gets_a_hint(tmp_path):
    from tcpest.errors import InputError
    from tcpest.io import read_log
    p = tmp_path / "excel.csv"
    p.write_text("t;imu1_f_xi;imu1_f_zeta;imu1_omega\n0;1,5;9,7;0,01\n0,01;1,5;9,7;0,01\n")
    with pytest.raises(InputError) as exc:
        read_log(p)
    assert str(exc.value) == (f"{p}: looks like a semicolon-separated file (columns separated by "
                              "';', decimal commas, as a European Excel export writes it); export "
                              "with commas as separator and points as decimal marks (see "
                              "docs/formats.md#canonical-csv)")
    p.write_text("t;imu1_f_xi;imu1_f_zeta;imu1_omega\n0;1.5;9.7;0.01\n")
    with pytest.raises(InputError, match=r"semicolon-separated file \(columns separated by ';', "
                                         r"as a European"):
        read_log(p)


def test_decimal_commas_in_a_comma_file_get_a_hint(tmp_path):
    from tcpest.errors import InputError
    from tcpest.io import read_log
    p = tmp_path / "dc.csv"
    p.write_text("t,imu1_f_xi,imu1_f_zeta,imu1_omega\n0,0,1,5,9,7,0,01\n0,01,1,5,9,7,0,01\n")
    with pytest.raises(InputError, match=r"line 2 has 8 fields, the header has 4; .*or written "
                                         r"with decimal commas: export with points as the "
                                         r"decimal mark\)$"):
        read_log(p)


# --- 3-axis IMUs ---------------------------------------------------------------------------------
def test_three_axis_round_trip_and_column_order(tmp_path):
    """The 3-axis columns follow the planar IMU columns (and the TCP's), before the truth; every
    value reads back bit for bit."""
    from io_fixtures import make_log3
    log = make_log3(n=300)
    write_log(log, tmp_path / "a.csv")
    header = (tmp_path / "a.csv").read_text().splitlines()[0].split(",")
    assert header[:13] == ["t"] + [f"imu{i}_{k}" for i in (1, 2, 3, 4) for k in ("f_xi", "f_zeta", "omega")]
    assert header[13:16] == ["tcp_f_xi", "tcp_f_zeta", "tcp_omega"]
    assert header[16:19] == ["imu1_f_n", "imu1_omega_xi", "imu1_omega_zeta"]
    assert header[28:31] == ["tcp_f_n", "tcp_omega_xi", "tcp_omega_zeta"]
    assert header[31].startswith("true_")
    back = read_log(tmp_path / "a.csv")
    assert back.has_axes3 and back.tcp_omega_xi is not None
    for k, v in log.columns().items():
        assert np.array_equal(back.columns()[k], v), k


def test_three_axis_columns_for_some_imus_only(tmp_path):
    from io_fixtures import make_log3
    cols = make_log3(n=50).columns()
    del cols["imu3_f_n"]
    p = _write_cols(tmp_path / "p.csv", cols)
    with pytest.raises(InputError, match=r"p\.csv: 3-axis column\(s\) imu1_f_n, imu2_f_n, imu4_f_n "
                                         r"without imu3_f_n; give f_n for every segment IMU or for none"):
        read_log(p)


def test_three_axis_columns_get_the_units(tmp_path):
    """--accel-units g scales f_n like f_xi; --gyro-units deg/s scales omega_xi/omega_zeta."""
    from io_fixtures import make_log3
    log = make_log3(n=400)
    cols = log.columns()
    scaled = {k: (v / 9.81 if k.endswith(("_f_xi", "_f_zeta", "_f_n")) and not k.startswith("true")
                  else np.degrees(v) if k.endswith(("_omega", "_omega_xi", "_omega_zeta"))
                  else v) for k, v in cols.items()}
    p = _write_cols(tmp_path / "u.csv", scaled)
    back = read_log(p, accel_units="g", gyro_units="deg/s")
    assert np.allclose(back.f_n, log.f_n, rtol=1e-14, atol=1e-13)
    assert np.allclose(back.omega_zeta, log.omega_zeta, rtol=1e-14, atol=1e-16)
    assert np.allclose(back.tcp_omega_xi, log.tcp_omega_xi, rtol=1e-14, atol=1e-16)
