"""tcpest calibrate end to end: a simulated calibration round trip with known offsets through the
CLI, the calibrated boom file applied exactly by every reader, and every refusal (exit 2)."""
from __future__ import annotations

import json
import re
import tomllib
from importlib.resources import files
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from calibration_synth import OFFSETS, POSES, tour_log
from tcpest.boom import boom_from_dict, load_boom
from tcpest.errors import ConfigError
from tcpest.io import read_log, write_log
from tcpest.io.reference import write_reference
from tcpest_cli.main import main

REPO = Path(__file__).resolve().parents[2]
BASE_TRUE, BASE_NOMINAL, CLOCK = 4.043, 4.0, 6.25  # m, m, s: t_log = t_ref + CLOCK


def _boom_text(base=BASE_NOMINAL) -> str:
    """The default boom with the rigid kinematics the exact tour logs follow (and a comment that
    the calibrated file must keep)."""
    text = files("tcpest.data").joinpath("default_boom.toml").read_text()
    text = text.replace("base_height = 4.0 ", f"base_height = {base!r} ", 1)
    return text.replace("[boom]\n", "[boom]\n# our truck, serial 0815\nkinematics = \"rigid\"\n", 1)


def _reference(log, path, fs=20.0, offset=CLOCK, noise=0.002, seed=0):
    """A reference instrument: t_ref = t_log - offset, ``fs`` Hz, noise, a dropout."""
    rng = np.random.default_rng(seed)
    t_ref = np.arange(0.11, log.t[-1] - offset, 1.0 / fs)
    t_ref = t_ref[(t_ref + offset >= log.t[0]) & ((t_ref < 30) | (t_ref > 33))]
    y = np.interp(t_ref + offset, log.t, log.truth["true_y_tcp"]) + rng.normal(0, noise, t_ref.size)
    x = np.interp(t_ref + offset, log.t, log.truth["true_x_tcp"]) + rng.normal(0, noise, t_ref.size)
    return write_reference(path, t_ref, y, x)


@pytest.fixture(scope="module")
def tour(tmp_path_factory):
    """A tour of 8 still poses of the boom standing BASE_TRUE above the ground with IMUs mounted
    at OFFSETS, its reference, the boom file a user starts from (nominal base height)."""
    d = tmp_path_factory.mktemp("cal")
    boom = boom_from_dict(tomllib.loads(_boom_text(BASE_TRUE)), "true")
    log, _ = tour_log(boom, POSES, hold=8.0, move=6.0)
    write_log(log, d / "tour.csv")
    _reference(log, d / "tour_ref.csv")
    (d / "boom.toml").write_text(_boom_text())
    return d


@pytest.fixture(scope="module")
def calibrated(tour):
    out = tour / "calibrated.toml"
    assert main(["calibrate", str(tour / "tour.csv"), "--reference", str(tour / "tour_ref.csv"),
                 "--boom", str(tour / "boom.toml"), "--out", str(out), "--time-offset",
                 str(CLOCK), "--quiet"]) == 0
    return out


def test_round_trip_recovers_the_offsets_and_the_base_height(tour, calibrated):
    before = (tour / "boom.toml").read_text()
    boom = load_boom(calibrated)
    cal = boom.calibration
    np.testing.assert_allclose(cal.imu_offsets_deg, np.degrees(OFFSETS), atol=0.02)
    assert boom.base_height == pytest.approx(BASE_TRUE, abs=0.005)
    assert cal.base_height_m == boom.base_height and cal.base_height_input_m == BASE_NOMINAL
    # the standard errors describe the errors (3 sigma) and are small
    err = np.abs(np.asarray(cal.imu_offsets_deg) - np.degrees(OFFSETS))
    assert np.all(err <= 3 * np.asarray(cal.imu_offsets_se_deg) + 1e-3)
    assert max(cal.imu_offsets_se_deg) < 0.02
    assert cal.poses == 8 and len(cal.pose) == 8 and cal.rms_after_m < 0.005 < cal.rms_before_m
    assert {f.role for f in cal.file} == {"log", "reference"}
    assert {f.name for f in cal.file} == {"tour.csv", "tour_ref.csv"}
    assert all(len(f.sha256) == 64 for f in cal.file)
    assert cal.version and cal.date
    # the input is untouched; everything else in it, comments too, is kept
    assert (tour / "boom.toml").read_text() == before
    text = calibrated.read_text()
    assert "# our truck, serial 0815" in text and "[[imu]]" in text
    assert tomllib.loads(text)["imu"] == tomllib.loads(before)["imu"]


def test_stdout_names_parameters_standard_errors_rms_and_poses(tour, tmp_path, capsys):
    out = tmp_path / "c.toml"
    assert main(["calibrate", str(tour / "tour.csv"), "--reference", str(tour / "tour_ref.csv"),
                 "--boom", str(tour / "boom.toml"), "--out", str(out), "--time-offset",
                 str(CLOCK)]) == 0
    text = capsys.readouterr().out
    boom = load_boom(out)
    row = next(line for line in text.splitlines() if line.startswith("offset2 / deg")).split()
    assert float(row[3]) == pytest.approx(boom.calibration.imu_offsets_deg[1], abs=1e-5)
    assert float(row[4]) == pytest.approx(boom.calibration.imu_offsets_se_deg[1], abs=1e-5)
    assert "poses: 8 still stretches, 8 distinct" in text and "residual RMS: before" in text
    line = next(ln for ln in text.splitlines() if ln.startswith("residual RMS: before"))
    noise, limit = map(float, re.search(r"reference noise on the still poses (\S+) mm, refused "
                                        r"above (\S+) mm", line).groups())
    assert noise == pytest.approx(2.0, rel=0.2) and limit == pytest.approx(max(5 * noise, 10.0),
                                                                           abs=0.3)


def test_calibration_applied_gives_the_estimates_of_the_offset_free_log(tour, calibrated,
                                                                        tmp_path):
    """The same motion and noise recorded by IMUs mounted at OFFSETS, read with the calibrated
    boom file, and by IMUs without offsets, read without calibration: same estimates."""
    true_boom = boom_from_dict(tomllib.loads(_boom_text(BASE_TRUE)), "true")
    log, _ = tour_log(true_boom, POSES[:3], offsets=np.zeros(4), seed=7)
    write_log(log, tmp_path / "plain.csv")
    mounted, _ = tour_log(true_boom, POSES[:3], seed=7,
                          offsets=np.radians(load_boom(calibrated).calibration.imu_offsets_deg))
    write_log(mounted, tmp_path / "mounted.csv")
    plain_boom = tmp_path / "plain.toml"  # the calibrated file without its [calibration]
    text = calibrated.read_text()
    plain_boom.write_text(text[:text.index("[calibration]")])
    for name, boom in (("plain", plain_boom), ("mounted", calibrated)):
        assert main(["run", str(tmp_path / f"{name}.csv"), "--boom", str(boom), "--out",
                     str(tmp_path / f"run_{name}"), "--warmup", "5"]) == 0
    a = pd.read_csv(tmp_path / "run_plain" / "estimates.csv")
    b = pd.read_csv(tmp_path / "run_mounted" / "estimates.csv")
    assert list(a.columns) == list(b.columns)
    np.testing.assert_allclose(b.to_numpy(), a.to_numpy(), atol=1e-9, rtol=0)
    # read_log itself: the corrected specific force equals the offset-free one
    la, lb = read_log(tmp_path / "plain.csv"), read_log(tmp_path / "mounted.csv", load_boom(calibrated))
    np.testing.assert_allclose(lb.f_xi, la.f_xi, atol=1e-9)
    np.testing.assert_allclose(lb.f_zeta, la.f_zeta, atol=1e-9)
    np.testing.assert_array_equal(lb.omega, la.omega)
    # the run records the calibration it applied
    info = json.loads((tmp_path / "run_mounted" / "run.json").read_text())
    applied = info["log"]["attrs"]["calibration"]
    assert applied["imu_offsets_deg"] == list(load_boom(calibrated).calibration.imu_offsets_deg)
    assert "calibration" not in json.loads((tmp_path / "run_plain" / "run.json").read_text())[
        "log"]["attrs"]
    # and the report's data-quality section shows it: offsets, standard errors, pose residuals
    assert main(["report", str(tmp_path / "run_mounted")]) == 0
    md = (tmp_path / "run_mounted" / "report.md").read_text()
    cal = load_boom(calibrated).calibration
    row = next(line for line in md.splitlines() if "IMU 2 offset / deg" in line).split("|")
    assert float(row[2]) == pytest.approx(cal.imu_offsets_deg[1], abs=1e-4)
    assert float(row[3]) == pytest.approx(cal.imu_offsets_se_deg[1], abs=1e-4)
    assert sum("residual y / x / mm" in line for line in md.splitlines()) == 8
    assert main(["report", str(tmp_path / "run_plain")]) == 0
    assert "IMU mounting calibration: none applied" in (tmp_path / "run_plain" /
                                                        "report.md").read_text()


def test_recalibrating_a_calibrated_file_starts_from_the_raw_data(tour, calibrated, tmp_path,
                                                                  capsys):
    again = tmp_path / "again.toml"
    assert main(["calibrate", str(tour / "tour.csv"), "--reference", str(tour / "tour_ref.csv"),
                 "--boom", str(calibrated), "--out", str(again), "--time-offset", str(CLOCK)]) == 0
    assert "already has a [calibration]; it is not applied" in capsys.readouterr().out
    a, b = load_boom(calibrated).calibration, load_boom(again).calibration
    np.testing.assert_allclose(b.imu_offsets_deg, a.imu_offsets_deg, atol=1e-6)
    assert again.read_text().count("[calibration]") == 1


# --- refusals ----------------------------------------------------------------------------------
def _calibrate(tour, log, ref, *extra):
    return main(["calibrate", str(log), "--reference", str(ref), "--boom",
                 str(tour / "boom.toml"), "--out", str(tour / "never.toml"), "--time-offset",
                 str(CLOCK), *extra])


def test_a_log_without_still_stretches_is_refused(tour, tmp_path, capsys):
    from tcpest.sim.rigid import rigid_boom_log
    t = np.arange(6000) / 100.0
    w = 2 * np.pi * 0.1
    th = np.radians([30, 10, -10, -30]) + 0.05 * np.sin(w * t)[:, None]
    log = rigid_boom_log(load_boom(None), t, th, 0.05 * w * np.cos(w * t)[:, None] * np.ones(4),
                         -0.05 * w * w * np.sin(w * t)[:, None] * np.ones(4), noise_f=0.02,
                         noise_omega=0.002)
    write_log(log, tmp_path / "moving.csv")
    _reference(log, tmp_path / "moving_ref.csv")
    assert _calibrate(tour, tmp_path / "moving.csv", tmp_path / "moving_ref.csv") == 2
    err = capsys.readouterr().err
    assert "moving.csv: no still stretch" in err and "distinct poses" in err
    assert not (tour / "never.toml").exists()


def test_too_few_distinct_poses_say_how_many_are_needed(tour, tmp_path, capsys):
    boom = boom_from_dict(tomllib.loads(_boom_text(BASE_TRUE)), "true")
    log, _ = tour_log(boom, POSES[:2])
    write_log(log, tmp_path / "two.csv")
    _reference(log, tmp_path / "two_ref.csv")
    assert _calibrate(tour, tmp_path / "two.csv", tmp_path / "two_ref.csv") == 2
    err = capsys.readouterr().err.strip()
    assert "2 distinct still pose(s)" in err and "record at least 3 distinct poses" in err
    assert len(err.splitlines()) == 1 and "Traceback" not in err


def test_a_given_offset_of_the_wrong_sign_is_warned_and_the_fit_refused(tour, capsys):
    """--time-offset -6.25 for +6.25: the reference's means come from the wrong stretches; the
    correlation's offset is named in a warning, and the fit, with residuals far above the
    reference's noise, is refused before anything is written."""
    rc = main(["calibrate", str(tour / "tour.csv"), "--reference", str(tour / "tour_ref.csv"),
               "--boom", str(tour / "boom.toml"), "--out", str(tour / "never.toml"),
               "--time-offset", str(-CLOCK)])
    assert rc == 2 and not (tour / "never.toml").exists()
    err = capsys.readouterr().err.strip().splitlines()
    warned = [ln for ln in err if "given --time-offset" in ln]
    assert len(warned) == 1 and warned[0].startswith(f"tcpest: warning: {tour / 'tour_ref.csv'}: "
                                                     "given --time-offset -6.250 s, the "
                                                     "correlation finds +6.2")
    assert "the opposite sign" in warned[0]
    msg = err[-1]
    assert msg.startswith(f"tcpest: error: {tour / 'tour.csv'}: the calibration does not fit: "
                          "residual RMS ")
    rms = float(re.search(r"residual RMS (\d+(?:\.\d+)?) mm", msg).group(1))
    noise = float(re.search(r"noise on the still poses is (\d+(?:\.\d+)?) mm", msg).group(1))
    assert rms > 50 and noise == pytest.approx(2.0, rel=0.2)  # the tour's reference: 2 mm
    assert "(-6.250 s given; the correlation finds +6.2" in msg
    for cause in ("wrong clock offset", "a pose that moved", "wrong boom file", "nothing written"):
        assert cause in msg


def test_the_reference_noise_of_the_still_poses_is_measured(tour):
    """The tour's reference has 2 mm of white noise: the still poses give it back; the good fit
    stays far below the refusal limit."""
    from tcpest.workflows.calibrate import calibrate
    run = calibrate([tour / "tour.csv"], [tour / "tour_ref.csv"], tour / "boom.toml",
                    time_offset=CLOCK)
    assert run.reference_noise_m == pytest.approx(0.002, rel=0.15)
    assert run.fit.rms_after < 0.2 * run.residual_limit_m
    assert run.residual_limit_m == pytest.approx(max(5 * run.reference_noise_m, 0.01))


def test_the_walkthrough_still_log_with_its_offset_2_5_s_off_warns(tmp_path, capsys):
    """The field sample's reference runs 12.5 s ahead (t_log = t_ref - 12.5); -10 given was used
    silently and moved offset1 by 0.1 deg."""
    field = REPO / "sample_logs" / "field"
    ref = next(p for p in (field / "still.ref.csv", field / "still_ref.csv") if p.exists())
    rc = main(["calibrate", str(field / "still.mcap"), "--reference", str(ref), "--boom",
               str(field / "boom.toml"), "--out", str(tmp_path / "c.toml"), "--time-offset",
               "-10", "-q"])
    assert rc == 0
    err = capsys.readouterr().err
    assert f"tcpest: warning: {ref}: given --time-offset -10.000 s, the correlation finds -12.5" \
        in err


def test_boom_is_a_required_option(tour, capsys):
    from tcpest_cli.main import build_parser
    sub = build_parser()._subparsers._group_actions[0].choices["calibrate"]
    usage = sub.format_usage()
    assert " --boom FILE" in usage and "[--boom FILE]" not in usage
    with pytest.raises(SystemExit) as exc:
        main(["calibrate", str(tour / "tour.csv"), "--reference", str(tour / "tour_ref.csv"),
              "--out", str(tour / "never.toml")])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "the following arguments are required: --boom" in err[0]


def test_progress_is_shown_on_a_terminal_and_hidden_with_quiet(tour, tmp_path, monkeypatch):
    import io
    import sys

    class Tty(io.StringIO):
        def isatty(self):
            return True

    from tcpest_cli import progress
    monkeypatch.setattr(progress.Progress.__init__, "__defaults__",
                        (False, None, 0.0, "it", 0.0))  # no delay, no rate limit
    for quiet in (False, True):
        tty = Tty()
        monkeypatch.setattr(sys, "stderr", tty)
        args = ["calibrate", str(tour / "tour.csv"), "--reference", str(tour / "tour_ref.csv"),
                "--boom", str(tour / "boom.toml"), "--out", str(tmp_path / f"c{quiet}.toml"),
                "--time-offset", str(CLOCK)] + (["-q"] if quiet else [])
        assert main(args) == 0
        text = tty.getvalue()
        if quiet:
            assert "calibrate:" not in text
        else:
            for stage in ("calibrate: reading tour.csv", "calibrate: aligning tour_ref.csv",
                          "calibrate: still poses of tour.csv", "calibrate: fitting",
                          "calibrate: writing"):
                assert stage in text, stage


def test_unknown_fit_parameter_and_overwriting_the_input_are_refused(tour, capsys):
    assert _calibrate(tour, tour / "tour.csv", tour / "tour_ref.csv", "--fit",
                      "offsets,heigth") == 2
    assert "unknown parameter(s) heigth" in capsys.readouterr().err
    assert main(["calibrate", str(tour / "tour.csv"), "--reference", str(tour / "tour_ref.csv"),
                 "--boom", str(tour / "boom.toml"), "--out", str(tour / "boom.toml"),
                 "--time-offset", str(CLOCK)]) == 2
    assert "--out" in capsys.readouterr().err


def test_a_calibrated_boom_file_of_another_segment_count_is_refused(tour, calibrated, tmp_path,
                                                                    capsys):
    log, _ = tour_log(load_boom(None), POSES[:1])
    log3 = type(log)(t=log.t, f_xi=log.f_xi[:, :3], f_zeta=log.f_zeta[:, :3],
                     omega=log.omega[:, :3], meta=log.meta)
    write_log(log3, tmp_path / "three.csv")
    assert main(["run", str(tmp_path / "three.csv"), "--boom", str(calibrated), "--out",
                 str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert "3" in err and "4" in err and "segment" in err


def _with_calibration(tmp_path, table: str):
    p = tmp_path / "b.toml"
    p.write_text(_boom_text() + "\n[calibration]\n" + table)
    return p


def test_calibration_table_checks(tmp_path):
    with pytest.warns(UserWarning, match=r"unknown key\(s\) in \[calibration\]: offsetz"):
        b = load_boom(_with_calibration(tmp_path, "imu_offsets_deg = [0.1, 0.2, 0.3, 0.4]\n"
                                                  "offsetz = 1\n"))
    assert b.calibration.imu_offsets_deg == (0.1, 0.2, 0.3, 0.4)
    with pytest.raises(ConfigError, match=r"imu_offsets_deg.*3.*4"):
        load_boom(_with_calibration(tmp_path, "imu_offsets_deg = [0.1, 0.2, 0.3]\n"))
    for bad in ("nan", "inf"):
        with pytest.raises(ConfigError, match="imu_offsets_deg"):
            load_boom(_with_calibration(tmp_path, f"imu_offsets_deg = [0.1, {bad}, 0.3, 0.4]\n"))
    with pytest.raises(ConfigError, match="missing key"):
        load_boom(_with_calibration(tmp_path, "tcp_imu_offset_deg = 0.1\n"))


def test_calibration_table_errors_exit_2_in_the_cli(tour, tmp_path, capsys):
    p = _with_calibration(tmp_path, "imu_offsets_deg = [0.1, nan, 0.3, 0.4]\n")
    assert main(["info", str(tour / "tour.csv"), "--boom", str(p)]) == 2
    err = capsys.readouterr().err
    assert "b.toml" in err and "imu_offsets_deg" in err and len(err.strip().splitlines()) == 1


def test_convert_keeps_the_raw_data_so_the_calibration_is_applied_once(tour, calibrated,
                                                                       tmp_path):
    out = tmp_path / "converted.csv"
    assert main(["convert", str(tour / "tour.csv"), str(out), "--boom", str(calibrated)]) == 0
    raw, conv = read_log(tour / "tour.csv"), read_log(out)
    np.testing.assert_allclose(conv.f_xi, raw.f_xi, rtol=0, atol=1e-12)
    once = read_log(out, load_boom(calibrated))
    direct = read_log(tour / "tour.csv", load_boom(calibrated))
    np.testing.assert_allclose(once.f_xi, direct.f_xi, rtol=0, atol=1e-12)
