"""`tcpest simulate` option checks: too short --duration for the sample rate, --pose with a
paper-pose scenario, accelerometer low pass at/above Nyquist, joint angles outside +-180 deg.

Every refusal is exit 2 with one stderr line and no output file."""
from importlib.resources import files

import pytest

from tcpest.errors import ConfigError, UsageError
from tcpest.io import read_log
from tcpest.sim.params import SensorParams, SimParams, check_accel_lowpass, check_sim_params
from tcpest.sim.scenarios import POSE_LIMIT_DEG, get_scenario
from tcpest_cli.main import main

FAST = ["--actuators", "ideal", "--sensors", "ideal", "--control", "none", "--quiet"]


def _refused(tmp_path, capsys, args, *needles):
    out = tmp_path / "s.csv"
    assert main(["simulate", *args, "--out", str(out), *FAST]) == 2
    err = capsys.readouterr().err
    assert err.startswith("tcpest: error: ") and err.count("\n") == 1, err
    assert "Traceback" not in err and not out.exists()
    for n in needles:
        assert n in err, (n, err)
    return err


def _boom_with_sim(tmp_path, sim: str):
    text = (files("tcpest") / "data" / "default_boom.toml").read_text()
    assert "[sim" not in text
    boom = tmp_path / "b.toml"
    boom.write_text(text + "\n" + sim + "\n")
    return boom


# --- duration: at least 2 samples ------------------------------------------------------------

@pytest.mark.parametrize("duration, fs, minimum", [("0.001", None, "0.01"), ("0.005", None, "0.01"),
                                                   ("0.5", "1", "1"), ("0.0001", "1000", "0.001")])
def test_duration_below_one_sample_interval_is_refused(tmp_path, capsys, duration, fs, minimum):
    opts = ["paper-pose1", "--duration", duration] + (["--fs", fs] if fs else [])
    err = _refused(tmp_path, capsys, opts, "--duration", "at least 2 samples")
    assert f"--duration {minimum} or more" in err


def test_duration_of_one_sample_interval_gives_a_two_sample_log(tmp_path, capsys):
    """The stated minimum 1/fs really works and every other command can read the result."""
    out = tmp_path / "s.csv"
    assert main(["simulate", "paper-pose1", "--duration", "0.01", "--out", str(out), *FAST]) == 0
    log = read_log(out)
    assert log.n_samples == 2 and abs(log.t[1] - log.t[0] - 0.01) < 1e-12


def test_duration_check_uses_the_boom_files_rate(tmp_path, capsys):
    boom = _boom_with_sim(tmp_path, "[sim.sensors]\nfs = 10")
    _refused(tmp_path, capsys, ["paper-pose1", "--boom", str(boom), "--duration", "0.05"],
             "--duration 0.1 or more", "10 Hz")


# --- --pose only with scenario pose ----------------------------------------------------------

@pytest.mark.parametrize("scenario", ["paper-pose1", "paper-pose2"])
def test_pose_with_a_paper_scenario_is_refused(tmp_path, capsys, scenario):
    _refused(tmp_path, capsys, [scenario, "--pose", "10,10,10,10", "--duration", "0.1"],
             f"--pose overrides the pose of scenario {scenario}", "scenario 'pose'", "drop --pose")


def test_pose_with_a_paper_scenario_is_refused_for_modes_too(capsys):
    assert main(["simulate", "paper-pose1", "--pose", "10,10,10,10", "--modes"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--pose overrides" in err
    assert "eigenfrequencies" not in capsys.readouterr().out


def test_get_scenario_keeps_paper_poses_and_takes_free_poses():
    assert get_scenario("paper-pose1", 4).pose_deg == (10.0, -10.0, -10.0, -10.0)
    assert get_scenario("paper-pose2", 4).pose_deg == (60.0, -60.0, -45.0, 45.0)
    assert get_scenario("pose", 4, "10,10,10,10").pose_deg == (10.0,) * 4
    with pytest.raises(UsageError, match="overrides the pose of scenario paper-pose1"):
        get_scenario("paper-pose1", 4, (10.0, 10.0, 10.0, 10.0))
    with pytest.raises(UsageError, match="scenario 'pose'"):
        get_scenario("paper-pose2", 3)


# --- accelerometer low pass below Nyquist ----------------------------------------------------

@pytest.mark.parametrize("lowpass, fs, nyq", [("80", None, "50"), ("50", None, "50"),
                                              ("5", "10", "5"), ("30", "40", "20")])
def test_lowpass_at_or_above_nyquist_is_refused(tmp_path, capsys, lowpass, fs, nyq):
    opts = ["paper-pose1", "--duration", "1", "--lowpass", lowpass] + (["--fs", fs] if fs else [])
    _refused(tmp_path, capsys, opts, f"--lowpass {lowpass} Hz", f"Nyquist frequency {nyq} Hz")


def test_boom_file_lowpass_above_nyquist_is_refused(tmp_path, capsys):
    boom = _boom_with_sim(tmp_path, "[sim.sensors]\naccel_lowpass = 80")
    _refused(tmp_path, capsys, ["paper-pose1", "--boom", str(boom), "--duration", "1"],
             "b.toml: [sim.sensors].accel_lowpass = 80 Hz", "Nyquist frequency 50 Hz")


def test_lowering_fs_below_the_boom_files_lowpass_is_refused(tmp_path, capsys):
    boom = _boom_with_sim(tmp_path, "[sim.sensors]\naccel_lowpass = 30")
    _refused(tmp_path, capsys, ["paper-pose1", "--boom", str(boom), "--duration", "1", "--fs", "40"],
             "b.toml: [sim.sensors].accel_lowpass = 30 Hz", "Nyquist frequency 20 Hz",
             "40 Hz sample rate")


def test_lowpass_rule_in_the_library():
    """Nyquist fs/2 is the boundary; None and 0 mean no low pass."""
    check_accel_lowpass(SensorParams(fs=100.0, accel_lowpass=49.99), "x")
    check_accel_lowpass(SensorParams(fs=100.0, accel_lowpass=None), "x")
    check_accel_lowpass(SensorParams(fs=100.0, accel_lowpass=0.0), "x")
    with pytest.raises(ConfigError, match="Nyquist"):
        check_accel_lowpass(SensorParams(fs=100.0, accel_lowpass=50.0), "x")
    with pytest.raises(ConfigError, match="<code>: \\[sim.sensors\\].accel_lowpass = 80 Hz"):
        check_sim_params(SimParams(sensors=SensorParams(fs=100.0, accel_lowpass=80.0)), "<code>")
    from tcpest.sim.sensors import SensorNoise
    with pytest.raises(ConfigError, match="Nyquist"):
        SensorNoise(5, 4, SensorParams(fs=100.0, accel_lowpass=80.0), seed=0)


# --- joint angles within +-180 deg -----------------------------------------------------------

@pytest.mark.parametrize("pose, joint, value", [("720,-720,0,0", 1, "720"),
                                                ("10,-10,-10,-181", 4, "-181"),
                                                ("0,200,0,0", 2, "200")])
def test_joint_angles_outside_180_deg_are_refused(tmp_path, capsys, pose, joint, value):
    _refused(tmp_path, capsys, ["pose", "--pose", pose, "--duration", "0.1"],
             f"--pose {pose}", f"joint angle {joint} = {value} deg", "-180..180 deg")


def test_joint_angle_range_is_inclusive():
    assert POSE_LIMIT_DEG == 180.0
    assert get_scenario("pose", 4, "180,-180,0,0").pose_deg == (180.0, -180.0, 0.0, 0.0)
    with pytest.raises(UsageError, match="outside"):
        get_scenario("pose", 4, (180.0001, 0.0, 0.0, 0.0))
