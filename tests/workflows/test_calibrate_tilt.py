"""tcpest calibrate on 3-axis IMUs: roll and yaw of every IMU fitted by default from the still poses
and the slews of an exact slewing-boom tour (tests/slew_synth.py) and of the simulator, applied
where the log is read, the one rule between [calibration] and [[imu]] roll_deg / yaw_deg, planar
logs unchanged, and an undetermined angle refused."""
from __future__ import annotations

import math
import tomllib
from dataclasses import replace
from importlib.resources import files

import numpy as np
import pytest

from calibration_synth import OFFSETS, POSES, tour_log, tour_motion
from slew_synth import erf_slews, slewing_rigid_log
from tcpest.boom import boom_from_dict, load_boom
from tcpest.conventions import G
from tcpest.estimate.calibration import still_stretches
from tcpest.io import read_log, write_log
from tcpest.io.reference import write_reference
from tcpest_cli.main import main

BASE_TRUE, BASE_NOMINAL, CLOCK = 4.043, 4.0, 6.25  # m, m, s: t_log = t_ref + CLOCK
ROLL = np.array([2.0, 1.5, -2.5, 3.0, 1.0])  # deg, segment IMUs and the TCP IMU
YAW = np.array([-1.5, 2.0, 2.5, -3.0, -2.0])
#: holds (s) of the 8 poses; a slew in the middle of the three long ones
HOLDS = [10, 26, 10, 26, 10, 10, 26, 10]
RATES = {1: 0.12, 3: -0.15, 6: 0.2}  # rad/s


def _boom_text(base=BASE_NOMINAL) -> str:
    text = files("tcpest.data").joinpath("default_boom.toml").read_text()
    text = text.replace("base_height = 4.0 ", f"base_height = {base!r} ", 1)
    return text.replace("[boom]\n", "[boom]\nkinematics = \"rigid\"\n", 1)


def _reference(log, path, noise=0.002, seed=0):
    rng = np.random.default_rng(seed)
    t_ref = np.arange(0.11, log.t[-1] - CLOCK, 0.05)
    t_ref = t_ref[t_ref + CLOCK >= log.t[0]]
    y, x = (np.interp(t_ref + CLOCK, log.t, log.truth[k]) + rng.normal(0, noise, t_ref.size)
            for k in ("true_y_tcp", "true_x_tcp"))
    return write_reference(path, t_ref, y, x)


def slewing_tour(poses=POSES, holds=HOLDS, rates=RATES, seed=1, noise=(0.02, 0.002), **kw):
    """The exact rigid tour of ``poses`` with IMUs mounted at OFFSETS, ROLL, YAW, slewing in the
    middle of the holds named in ``rates`` (ramps centred 9 and 17 s after the hold starts)."""
    boom = boom_from_dict(tomllib.loads(_boom_text(BASE_TRUE)), "true")
    theta, spans = tour_motion(poses, holds)
    slews = [(spans[k][0] + 9.0, spans[k][0] + 17.0, r) for k, r in rates.items()]
    t = np.arange(0.0, spans[-1][1], 0.01)
    gb = np.random.default_rng(seed + 1).normal(0, 0.003, (5, 3))
    log = slewing_rigid_log(boom, t, theta, erf_slews(slews) if slews else (lambda t: 0 * t),
                            axis_offset=1.5, offsets=np.append(OFFSETS, np.radians(0.1)),
                            roll=np.radians(ROLL), yaw=np.radians(YAW), gyro_bias=gb,
                            noise_f=noise[0], noise_omega=noise[1], seed=seed, **kw)
    return log


@pytest.fixture(scope="module")
def tour3(tmp_path_factory):
    d = tmp_path_factory.mktemp("cal3")
    log = slewing_tour()
    write_log(log, d / "tour.csv")
    _reference(log, d / "tour_ref.csv")
    (d / "boom.toml").write_text(_boom_text())
    return d


def _calibrate(d, *extra, log="tour.csv", boom="boom.toml", out="cal.toml"):
    return main(["calibrate", str(d / log), "--reference", str(d / log.replace(".csv", "_ref.csv")),
                 "--boom", str(d / boom), "--out", str(d / out), "--time-offset", str(CLOCK),
                 "--force", *extra])


@pytest.fixture(scope="module")
def calibrated(tour3):
    assert _calibrate(tour3, "-q") == 0
    return tour3 / "cal.toml"


def _close(value, true, se, k=4.0, floor=1e-3):
    return abs(value - true) <= k * se + floor


def test_roll_and_yaw_are_fitted_by_default_from_poses_and_slews(tour3, calibrated, capsys):
    cal = load_boom(calibrated).calibration
    for key, true in (("roll", ROLL), ("yaw", YAW)):
        got, se = getattr(cal, f"imu_{key}_deg"), getattr(cal, f"imu_{key}_se_deg")
        assert all(_close(g, t, s) for g, t, s in zip(got, true[:4], se)), (key, got, se)
        assert max(se) < 0.02
        assert _close(getattr(cal, f"tcp_imu_{key}_deg"), true[4],
                      getattr(cal, f"tcp_imu_{key}_se_deg"))
    assert cal.tilt_slews == 3 and cal.tilt_poses >= 8
    assert {"roll1", "yaw4", "tcp_roll", "tcp_yaw"} <= set(cal.fitted)
    # the in-plane fit on the tilt-corrected poses: offsets and base height as on a planar log
    np.testing.assert_allclose(cal.imu_offsets_deg, np.degrees(OFFSETS), atol=0.02)
    assert cal.base_height_m == pytest.approx(BASE_TRUE, abs=0.005)
    # the summary prints them
    assert _calibrate(tour3, out="again.toml") == 0
    text = capsys.readouterr().out
    row = next(ln for ln in text.splitlines() if ln.startswith("yaw2 / deg")).split()
    assert float(row[3]) == pytest.approx(cal.imu_yaw_deg[1], abs=1e-5)
    assert float(row[4]) == pytest.approx(cal.imu_yaw_se_deg[1], abs=1e-5)
    line = next(ln for ln in text.splitlines() if ln.startswith("roll/yaw equations"))
    assert "seg1 " in line and " + 3 (" in line and "tcp " in line


def test_the_fitted_roll_and_yaw_are_applied_where_the_log_is_read(tour3, calibrated, tmp_path):
    """Read with the calibrated file, gravity at the still poses has no component on the boom
    normal and the accelerometer inclinations are the segments' tangents; run and report show
    the roll and yaw."""
    raw, log = read_log(tour3 / "tour.csv"), read_log(tour3 / "tour.csv", load_boom(calibrated))
    found, _ = still_stretches(raw)
    assert len(found) >= 8
    true = np.column_stack([raw.truth[f"true_theta{i}"] for i in range(1, 5)])
    for s in found:
        sl = slice(s.start, s.stop)
        assert np.sqrt(np.mean(raw.f_n[sl].mean(axis=0) ** 2)) / G > 0.01  # 1.5-3 deg off
        assert np.all(np.abs(log.f_n[sl].mean(axis=0)) / G < 4e-4)
        theta = np.arctan2(log.f_xi[sl].mean(axis=0), log.f_zeta[sl].mean(axis=0))
        np.testing.assert_allclose(np.degrees(theta - true[s.start]), 0.0, atol=0.03)
    assert log.meta.attrs["mounting"]["seg2"]["roll_deg"] == load_boom(calibrated).calibration \
        .imu_roll_deg[1]
    assert main(["run", str(tour3 / "tour.csv"), "--boom", str(calibrated), "--out",
                 str(tmp_path / "run"), "--pipelines", "accel_lp", "-q"]) == 0
    assert main(["report", str(tmp_path / "run")]) == 0
    md = (tmp_path / "run" / "report.md").read_text()
    row = next(ln for ln in md.splitlines() if "IMU 2 roll / deg" in ln).split("|")
    cal = load_boom(calibrated).calibration
    # the report prints 4 significant digits (the value) and 3 (its standard error)
    assert float(row[2]) == pytest.approx(cal.imu_roll_deg[1], rel=5e-4)
    assert float(row[3]) == pytest.approx(cal.imu_roll_se_deg[1], rel=5e-3)
    assert "TCP IMU yaw / deg" in md and "by roll and yaw too" in md


def _with_imu_keys(text, role, **keys):
    """The boom file text with ``keys`` added to the [[imu]] entry of ``role``."""
    body = "".join(f"{k} = {v!r}\n" for k, v in keys.items())
    return text.replace(f'role = "{role}"\n', f'role = "{role}"\n{body}', 1)


def test_fitted_roll_and_yaw_replace_the_boom_files_imu_keys(tour3, calibrated, capsys):
    """One rule: a [calibration] roll or yaw (fitted) replaces the [[imu]] roll_deg / yaw_deg of
    the IMUs it covers; where [calibration] has none, the [[imu]] value is applied."""
    text = calibrated.read_text()
    given = _with_imu_keys(text, "seg2", roll_deg=1.0, yaw_deg=-0.5)
    both = read_log(tour3 / "tour.csv", boom_from_dict(tomllib.loads(given), "both"))
    fitted = read_log(tour3 / "tour.csv", load_boom(calibrated))
    for k in ("f_xi", "f_zeta", "f_n", "omega", "omega_xi", "omega_zeta"):
        np.testing.assert_array_equal(getattr(both, k), getattr(fitted, k))
    # without a fitted yaw the [[imu]] yaw_deg applies: the same data as a [calibration] whose
    # yaws are 0 but for seg2's -0.5
    raw = tomllib.loads(given)
    raw["calibration"] = {k: v for k, v in raw["calibration"].items()
                          if not k.startswith(("imu_yaw", "tcp_imu_yaw"))}
    held = read_log(tour3 / "tour.csv", boom_from_dict(raw, "held"))
    ref = boom_from_dict(tomllib.loads(text), "ref")
    cal = replace(ref.calibration, imu_yaw_deg=(0.0, -0.5, 0.0, 0.0), tcp_imu_yaw_deg=None)
    expect = read_log(tour3 / "tour.csv", replace(ref, calibration=cal))
    for k in ("f_xi", "f_zeta", "f_n", "omega_xi"):
        np.testing.assert_allclose(getattr(held, k), getattr(expect, k), atol=1e-12)
    assert held.meta.attrs["mounting"]["seg2"] == {"roll_deg": cal.imu_roll_deg[1],
                                                   "yaw_deg": -0.5}
    # calibrate starts from the raw data: the [[imu]] values are the start, the fit replaces them
    (tour3 / "given.toml").write_text(_with_imu_keys(_boom_text(), "seg2", roll_deg=1.0,
                                                     yaw_deg=-0.5))
    assert _calibrate(tour3, boom="given.toml", out="given_cal.toml") == 0
    out = capsys.readouterr().out
    assert "[[imu]] seg2 roll_deg = 1 is the fit's start; the fitted value in [calibration] " \
           "replaces it" in out
    a, b = load_boom(calibrated).calibration, load_boom(tour3 / "given_cal.toml").calibration
    np.testing.assert_allclose(b.imu_roll_deg, a.imu_roll_deg, atol=1e-6)


def test_the_in_plane_fit_uses_roll_and_yaw(tour3):
    """Roll and yaw held (not fitted): at the true values given in [[imu]] the offsets come back
    as when fitted; held at 0 the poses' inclinations are off by about sin(roll) sin(yaw) and the
    offsets by hundredths of a degree."""
    from tcpest.workflows.calibrate import calibrate
    text = _boom_text()
    for i in range(1, 5):
        text = _with_imu_keys(text, f"seg{i}", roll_deg=float(ROLL[i - 1]),
                              yaw_deg=float(YAW[i - 1]))
    (tour3 / "true_tilt.toml").write_text(text)
    plane = "offsets,base_height,base_x"
    held = calibrate([tour3 / "tour.csv"], [tour3 / "tour_ref.csv"], tour3 / "true_tilt.toml",
                     fit=plane, time_offset=CLOCK)
    flat = calibrate([tour3 / "tour.csv"], [tour3 / "tour_ref.csv"], tour3 / "boom.toml",
                     fit=plane, time_offset=CLOCK)
    off = [f"offset{i}" for i in range(1, 5)]
    got = np.array([held.fit.values[n] for n in off])
    np.testing.assert_allclose(got, np.degrees(OFFSETS), atol=0.02)
    assert "imu_roll_deg" not in held.table and "tilt_poses" not in held.table
    worse = np.array([flat.fit.values[n] for n in off]) - np.degrees(OFFSETS)
    assert np.max(np.abs(worse)) > 0.03 and flat.fit.rms_after > held.fit.rms_after


def test_a_planar_log_fits_no_roll_or_yaw_and_its_file_is_unchanged(tmp_path, capsys):
    """A planar tour: no roll or yaw is fitted, and an [[imu]] roll_deg in the boom file (which
    a planar log cannot use) changes nothing in the calibrated file but its [[imu]] lines."""
    boom = boom_from_dict(tomllib.loads(_boom_text(BASE_TRUE)), "true")
    log, _ = tour_log(boom, POSES[:5])
    write_log(log, tmp_path / "tour.csv")
    _reference(log, tmp_path / "tour_ref.csv")
    (tmp_path / "boom.toml").write_text(_boom_text())
    (tmp_path / "rolled.toml").write_text(_with_imu_keys(_boom_text(), "seg1", roll_deg=2.0))
    assert _calibrate(tmp_path, "-q", out="a.toml") == 0
    assert _calibrate(tmp_path, boom="rolled.toml", out="b.toml") == 0
    assert "[[imu]] seg1 roll_deg = 2 not applied: the logs have no 3-axis data for seg1" in \
        capsys.readouterr().out

    def table(p):
        text = p.read_text()
        return [ln for ln in text[text.index("# tcpest calibrate"):].splitlines()
                if not ln.startswith(("date", "# tcpest calibrate"))]
    assert table(tmp_path / "a.toml") == table(tmp_path / "b.toml")
    assert not any(k in "\n".join(table(tmp_path / "a.toml")) for k in ("roll", "yaw", "tilt"))
    assert _calibrate(tmp_path, "--fit", "offsets,base_height,roll", out="c.toml") == 2
    err = capsys.readouterr().err
    assert "--fit roll1, roll2, roll3, roll4: the log has no 3-axis data for the segment " \
           "IMUs" in err
    assert not (tmp_path / "c.toml").exists()


def test_poses_at_one_inclination_of_a_segment_refuse_its_roll_and_yaw(tmp_path, capsys):
    """Every pose with joint 1 at 40 deg: segment 1's IMU always sees gravity from the same
    direction; calibrate refuses, names its undetermined angles and what would fix it."""
    poses = POSES[:5].copy()
    poses[:, 0] = 40.0
    log = slewing_tour(poses, [10] * 5, {})
    write_log(log, tmp_path / "one.csv")
    _reference(log, tmp_path / "one_ref.csv")
    (tmp_path / "boom.toml").write_text(_boom_text())
    assert _calibrate(tmp_path, log="one.csv") == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert "5 still pose(s) and 0 slew(s) see seg1 at an inclination of 40.3 deg: roll1 and " \
           "yaw1 not determined, only roll1 cos(phi) - yaw1 sin(phi) at phi = 40.3 deg" in err
    assert "at least 5 deg apart" in err  # 40.3: joint 1 at 40 deg and the 0.3 deg offset
    assert "out of --fit" in err and not (tmp_path / "cal.toml").exists()


def test_the_simulators_slewing_tour_gives_back_its_roll_and_yaw(tmp_path):
    """tcpest simulate still-poses with IMUs 1.5-3 deg out of the plane and three slews
    (flexible boom, MEMS noise and gyro biases, no accelerometer biases): calibrate's roll and
    yaw of every IMU are the simulated ones within their standard errors."""
    boom = tmp_path / "boom.toml"
    boom.write_text(files("tcpest.data").joinpath("default_boom.toml").read_text()
                    + "\n[sim.sensors]\nnoise_f = 0.02\nnoise_omega = 0.002\ngyro_bias = 0.005\n")
    assert main(["simulate", "still-poses", "--boom", str(boom), "--poses", "5", "--hold", "22",
                 "--joint-rate", "15", "--mounting-offsets=0.3,-0.2,0.25,-0.15",
                 "--mounting-roll=" + ",".join(map(str, ROLL[:4])),
                 "--mounting-yaw=" + ",".join(map(str, YAW[:4])),
                 f"--tcp-mounting-roll={ROLL[4]}", f"--tcp-mounting-yaw={YAW[4]}",
                 "--slew", "7:0.12:2,37:-0.15:2,97:0.2:2", "--out", str(tmp_path / "sim.csv"),
                 "-q"]) == 0
    _reference(read_log(tmp_path / "sim.csv"), tmp_path / "sim_ref.csv")
    assert _calibrate(tmp_path, "-q", log="sim.csv") == 0
    cal = load_boom(tmp_path / "cal.toml").calibration
    assert cal.tilt_slews == 3
    for key, true in (("roll", ROLL), ("yaw", YAW)):
        got = list(getattr(cal, f"imu_{key}_deg")) + [getattr(cal, f"tcp_imu_{key}_deg")]
        se = list(getattr(cal, f"imu_{key}_se_deg")) + [getattr(cal, f"tcp_imu_{key}_se_deg")]
        assert all(_close(g, t, s, floor=0.003) for g, t, s in zip(got, true, se)), (got, se)
        assert max(se) < 0.03


def test_a_fitted_normal_axis_bias_is_subtracted_before_the_rotation(tour3, calibrated, tmp_path):
    text = calibrated.read_text().replace("[calibration]\n", "[calibration]\naccel_bias_n = "
                                          "[0.05, 0.0, -0.02, 0.0]\ntcp_accel_bias_n = 0.01\n", 1)
    (tmp_path / "b.toml").write_text(text)
    raw = read_log(tour3 / "tour.csv")
    shifted = replace(raw, f_n=raw.f_n - [0.05, 0.0, -0.02, 0.0], tcp_f_n=raw.tcp_f_n - 0.01)
    write_log(shifted, tmp_path / "shifted.csv")
    a = read_log(tour3 / "tour.csv", load_boom(tmp_path / "b.toml"))
    b = read_log(tmp_path / "shifted.csv", load_boom(calibrated))
    for k in ("f_xi", "f_zeta", "f_n", "tcp_f_xi", "tcp_f_n", "omega_xi"):
        np.testing.assert_allclose(getattr(a, k), getattr(b, k), atol=1e-9)
    assert not np.allclose(a.f_xi, read_log(tour3 / "tour.csv", load_boom(calibrated)).f_xi,
                           atol=1e-6)
