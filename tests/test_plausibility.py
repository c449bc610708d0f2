"""Plausibility of inputs: finite/plausible boom-file numbers, unknown boom tables, per-IMU
accelerometer warnings (dead, upside down, wrong axis, stuck), corner frequencies vs Nyquist."""
import math
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent / "io"))  # tests/io/io_fixtures.py
from io_fixtures import boom_n, make_log  # noqa: E402
from tcpest.boom import MAX_LENGTH, boom_from_dict, load_boom
from tcpest.errors import ConfigError
from tcpest.estimate.params import CfParams
from tcpest.io import read_log, write_log
from tcpest.io.checks import imu_checks
from tcpest.io.mcap_ros2 import write_ros2_imu
from tcpest.io.reader import IngestWarning
from tcpest_cli.main import main

BOOM = """
[boom]
base_height = 4.0
segment_lengths = [9.0, 8.0, 8.0, 7.5]
mass_per_length = [295.0, 235.0, 170.0, 125.0]
EI = [1.5e8, 8e7, 4e7, 1.5e7]
tip_mass = 70.0
joint_offsets = [0.0, 0.0, 0.0, 0.0]
support_x1 = 1.5
imu_positions = [0.5, 0.5, 0.5, 0.5]
"""


def _boom_file(tmp_path, key, value, name="b.toml"):
    lines = [ln for ln in BOOM.splitlines() if not ln.startswith(f"{key} =")]
    lines.insert(2, f"{key} = {value}")
    p = tmp_path / name
    p.write_text("\n".join(lines) + "\n")
    return p


# ---------------------------------------------------------------- boom file numbers


@pytest.mark.parametrize("key, value", [
    ("segment_lengths", "[9.0, nan, 8.0, 7.5]"), ("segment_lengths", "[9.0, inf, 8.0, 7.5]"),
    ("base_height", "nan"), ("base_height", "-inf"), ("mass_per_length", "[295.0, nan, 170.0, 125.0]"),
    ("EI", "[inf, 8e7, 4e7, 1.5e7]"), ("tip_mass", "nan"), ("joint_offsets", "[0.0, nan, 0.0, 0.0]"),
    ("support_x1", "nan"), ("imu_positions", "[0.5, nan, 0.5, 0.5]"),
])
def test_non_finite_boom_numbers_are_refused(tmp_path, key, value):
    p = _boom_file(tmp_path, key, value)
    with pytest.raises(ConfigError, match=rf"^{p}: \[boom\]\.{key} must be finite, got .*; give "
                                          "a finite number$"):
        load_boom(p)


@pytest.mark.parametrize("key, value", [
    ("segment_lengths", "[1e308, 1e308, 8.0, 7.5]"),
    ("segment_lengths", f"[{MAX_LENGTH + 0.5}, 8.0, 8.0, 7.5]"),
    ("base_height", "1e6"), ("base_height", f"{-MAX_LENGTH - 1}"),
    ("joint_offsets", "[0.0, 0.0, 0.0, -2e3]"),
    ("mass_per_length", "[1e300, 235.0, 170.0, 125.0]"), ("EI", "[1e300, 8e7, 4e7, 1.5e7]"),
    ("tip_mass", "1e300"),
])
def test_absurd_boom_numbers_are_refused(tmp_path, key, value):
    p = _boom_file(tmp_path, key, value)
    with pytest.raises(ConfigError, match=rf"^{p}: \[boom\]\.{key} = .* is implausible for a boom "
                                          r"\(\|value\| at most .*\); check the units and the value$"):
        load_boom(p)


def test_plausible_extremes_still_load(tmp_path):
    b = load_boom(_boom_file(tmp_path, "segment_lengths", f"[{MAX_LENGTH}, 8.0, 8.0, 7.5]"))
    assert b.segment_lengths[0] == MAX_LENGTH
    b = load_boom(_boom_file(tmp_path, "base_height", f"{-MAX_LENGTH}", name="c.toml"))
    assert b.base_height == -MAX_LENGTH


def test_cli_run_with_nan_boom_exits_2_with_one_line(tmp_path, capsys):
    log = tmp_path / "a.csv"
    write_log(make_log(n=300), log)
    p = _boom_file(tmp_path, "segment_lengths", "[9.0, nan, 8.0, 7.5]")
    rc = main(["run", str(log), "--boom", str(p), "--out", str(tmp_path / "r"), "-q"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and not (tmp_path / "r").exists()
    assert err == (f"tcpest: error: {p}: [boom].segment_lengths must be finite, got "
                   "[9.0, nan, 8.0, 7.5]; give a finite number")


def test_unknown_table_warns_known_tables_do_not(tmp_path):
    data = {"boom": {"base_height": 4.0, "segment_lengths": [9.0, 8.0]}, "bom": {"x": 1},
            "sim": {"damping_ratio": 0.02}, "hydraulics": {}}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        b = boom_from_dict(data, "f.toml")
    msgs = [str(w.message) for w in caught]
    assert msgs == ["f.toml: unknown top-level table(s) or key(s): [bom] (ignored; a boom file "
                    "has the tables [boom], [[imu]], [calibration], [slew], [can], [sim], [hydraulics])"]
    assert b.tables == {"sim": {"damping_ratio": 0.02}, "hydraulics": {}}
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        boom_from_dict({k: v for k, v in data.items() if k != "bom"}, "g.toml")
        load_boom(None)


# ---------------------------------------------------------------- per-IMU checks


def _ingest_warnings(path, boom=None):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        log = read_log(path, boom)
    got = [str(w.message) for w in caught if issubclass(w.category, IngestWarning)]
    assert got == log.meta.warnings  # every warning is both emitted and kept in meta
    return got


def test_good_logs_give_no_per_imu_warnings(tmp_path):
    for n_seg in (1, 4):
        p = tmp_path / f"ok{n_seg}.csv"
        write_log(make_log(boom_n(n_seg), n=400), p)
        assert _ingest_warnings(p) == []


def test_upside_down_imu_warns_naming_it(tmp_path):
    log = make_log(n=400)
    log.f_xi[:, 1] *= -1
    log.f_zeta[:, 1] *= -1  # IMU 2 mounted upside down: rotated by 180 deg about the normal
    p = tmp_path / "u.csv"
    write_log(log, p)
    got = _ingest_warnings(p)
    assert len(got) == 1, got
    mz = float(np.median(-make_log(n=400).f_zeta[:, 1]))
    assert got[0].startswith(f"{p}: IMU seg2 (imu2_f_xi, imu2_f_zeta): median f_zeta = "
                             f"{mz:.3g} m/s^2 is negative")
    assert "upside down" in got[0] and "\n" not in got[0]


def test_dead_and_stuck_accelerometers_warn(tmp_path):
    log = make_log(n=400)
    log.f_xi[:, 2] = 0.0
    log.f_zeta[:, 2] = 0.0  # IMU 3 dead
    log.tcp_f_xi[:] = 0.31  # TCP f_xi stuck at a plausible value, f_zeta fine
    p = tmp_path / "d.csv"
    write_log(log, p)
    got = _ingest_warnings(p)
    assert got == [
        f"{p}: IMU seg3 (imu3_f_xi, imu3_f_zeta): constant imu3_f_xi = 0 m/s^2 and imu3_f_zeta "
        "= 0 m/s^2 in all 400 samples checked: a stuck or disconnected accelerometer; check the "
        "sensor and its wiring",
        f"{p}: IMU seg3 (imu3_f_xi, imu3_f_zeta): median |f| = 0 m/s^2 = 0 g, outside 0.5 g .. "
        "1.5 g: a dead accelerometer, a wrong axis or wrong units; check the sensor, its units "
        "and the column wiring",
        f"{p}: IMU tcp (tcp_f_xi, tcp_f_zeta): constant tcp_f_xi = 0.31 m/s^2 in all 400 samples "
        "checked: a stuck or disconnected accelerometer; check the sensor and its wiring"]


def test_magnitude_bounds_are_0p5_to_1p5_g(tmp_path):
    """An IMU in the wrong scale (x0.45, x1.6) warns, one at x0.55/x1.45 does not."""
    for k, warns in ((0.45, True), (0.55, False), (1.45, False), (1.6, True)):
        log = make_log(n=300)
        log.f_xi[:, 0] *= k
        log.f_zeta[:, 0] *= k
        msgs = imu_checks(log)
        assert any("IMU seg1" in m and "median |f|" in m for m in msgs) is warns, (k, msgs)
        assert all("IMU seg1" in m for m in msgs)


def test_ros2_zeta_on_the_wrong_axis_warns_with_the_boom_mapping(tmp_path):
    boom = boom_n(3)
    log = make_log(boom, n=300)
    p = write_ros2_imu(tmp_path / "r.mcap", log, boom)
    # +y: the out-of-plane axis, which reads exactly 0 here (stuck + far from g); -z: flipped
    for zeta, whats in (("+y", ("constant imu2_f_zeta = 0 m/s^2", "median |f| = ")),
                        ("-z", ("median f_zeta = ",))):
        imus = [{"role": s.role, "topic": s.topic, "xi": s.xi, "zeta": s.zeta, "omega": s.omega}
                for s in boom.imus]
        imus[1]["zeta"] = zeta
        wrong = boom_from_dict({"boom": {"base_height": 3.0, "segment_lengths": [6.0] * 3},
                                "imu": imus}, source="wrong.toml")
        got = _ingest_warnings(p, wrong)
        assert len(got) == len(whats), got
        for msg, what in zip(got, whats):
            assert msg.startswith(f"{p}: IMU seg2 (imu2_f_xi, imu2_f_zeta, topic /b/seg2/imu): "
                                  f"{what}"), msg
        assert got[-1].endswith("xi/zeta mapping of [[imu]] seg2 in the boom file")
    assert _ingest_warnings(p, boom) == []


def test_pooled_unit_warning_is_not_repeated_per_imu(tmp_path):
    log = make_log(n=300)
    for name in ("f_xi", "f_zeta", "tcp_f_xi", "tcp_f_zeta"):
        setattr(log, name, getattr(log, name) * 3.0)
    p = tmp_path / "x3.csv"
    write_log(log, p)
    got = _ingest_warnings(p)
    assert len(got) == 1 and "median |f| of the segment IMUs is" in got[0]


def test_warnings_reach_info_and_run_stderr(tmp_path, capsys):
    log = make_log(n=600)
    log.f_xi[:, 1] *= -1
    log.f_zeta[:, 1] *= -1
    p = tmp_path / "u.csv"
    write_log(log, p)
    assert main(["info", str(p)]) == 0
    cap = capsys.readouterr()
    line = [ln for ln in cap.err.splitlines() if "IMU seg2" in ln]
    assert len(line) == 1 and line[0].startswith(f"tcpest: warning: {p}: IMU seg2")
    assert "upside down" in cap.out  # also listed under warnings: in the summary
    assert main(["run", str(p), "--out", str(tmp_path / "r"), "--pipelines", "observer",
                 "--warmup", "1", "-q"]) == 0
    err = capsys.readouterr().err
    assert sum("IMU seg2" in ln and "upside down" in ln for ln in err.splitlines()) == 1


# ---------------------------------------------------------------- params: Nyquist


def test_corner_frequencies_at_or_above_nyquist_are_refused_where_the_filters_are_built():
    from tcpest.estimate.complementary import cf3_filters, cf_filters
    fs = 100.0
    nyq = math.pi * fs
    cf3_filters(fs, 0.999 * nyq)
    cf_filters(fs, 0.5 * nyq, 0.1)
    with pytest.raises(ConfigError, match=r"^cf3: \[cf3\]\.w = 1e\+09 rad/s is at or above the "
                                          r"Nyquist frequency 314\.2 rad/s \(pi x 100 Hz\) of the "
                                          r"log; lower \[cf3\]\.w \(default 0\.2 rad/s\)$"):
        cf3_filters(fs, 1e9)
    with pytest.raises(ConfigError, match=r"\[cf\]\.w_cf = 314\.159"):
        cf_filters(fs, nyq, 0.2)
    with pytest.raises(ConfigError, match=r"\[cf\] needs w_a < w_cf"):  # refused when built
        CfParams(w_cf=100.0, w_a=1000.0)
    # a params file's corner above Nyquist names the file
    with pytest.raises(ConfigError, match=r"^p\.toml: \[cf3\]\.w = 1000 rad/s is at or above"):
        cf3_filters(fs, 1000.0, source="p.toml")
