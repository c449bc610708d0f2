"""`tcpest simulate`: modes table, CSV/MCAP output with truth, overwrite protection, errors."""
from pathlib import Path

import numpy as np
import pytest

from tcpest.conventions import theta_from_specific_force
from tcpest.io import read_log
from tcpest_cli.main import main


def test_modes_table(capsys):
    assert main(["simulate", "paper-pose1", "--modes"]) == 0
    out = capsys.readouterr().out
    assert "locked joints" in out and "compliant joints" in out
    locked = float(out.split("locked joints (ideal servo):")[1].split()[0])
    assert 0.3 < locked < 0.6


@pytest.mark.parametrize("ext", ["csv", "mcap"])
def test_simulate_writes_a_readable_log_with_truth(tmp_path, capsys, ext):
    out = tmp_path / f"s.{ext}"
    rc = main(["simulate", "paper-pose2", "--duration", "1", "--sensors", "ideal", "--no-pumping",
               "--control", "none", "--actuators", "ideal", "--out", str(out), "--quiet"])
    assert rc == 0 and out.exists()
    log = read_log(out)
    assert log.n_segments == 4 and log.n_samples == 101 and log.has_truth
    # static pose, ideal sensors: the accelerometer inclination is the truth (through the file)
    np.testing.assert_allclose(theta_from_specific_force(log.f_xi, log.f_zeta), log.true_theta(),
                               atol=1e-6)
    assert "strain1" in log.extra and "F_d" in log.extra


def test_refuses_to_overwrite_and_validates(tmp_path, capsys):
    out = tmp_path / "s.csv"
    args = ["simulate", "pose", "--pose", "20,-10,-5,0", "--duration", "0.2", "--out", str(out),
            "--quiet", "--actuators", "ideal"]
    assert main(args) == 0
    assert main(args) == 2
    assert "exists" in capsys.readouterr().err
    assert main(args + ["--force"]) == 0
    assert main(["simulate", "pose", "--pose", "20,-10", "--out", str(tmp_path / "b.csv")]) == 2
    assert main(["simulate", "paper-pose1", "--out", str(tmp_path / "x.txt")]) == 2
    err = capsys.readouterr().err
    assert "tcpest: error:" in err and "Traceback" not in err


@pytest.mark.parametrize("opts, name", [
    (["--fs", "0"], "--fs"), (["--fs", "-5"], "--fs"), (["--fs", "nan"], "--fs"),
    (["--duration", "nan"], "--duration"), (["--duration", "0"], "--duration"),
    (["--duration", "inf"], "--duration"), (["--seed", "-1"], "--seed"),
    (["--lowpass", "-5"], "--lowpass"), (["--lowpass", "0"], "--lowpass"),
    (["--pumping-start", "nan"], "--pumping-start"),
])
def test_bad_options_exit_2_with_one_line(tmp_path, capsys, opts, name):
    out = tmp_path / "s.csv"
    assert main(["simulate", "paper-pose1", "--out", str(out), "--quiet"] + opts) == 2
    err = capsys.readouterr().err
    assert err.startswith("tcpest: error: ") and name in err and err.count("\n") == 1
    assert "Traceback" not in err and not out.exists()


def test_non_finite_pose_exits_2(tmp_path, capsys):
    assert main(["simulate", "pose", "--pose", "nan,0,0,0", "--out", str(tmp_path / "s.csv")]) == 2
    err = capsys.readouterr().err
    assert "--pose" in err and err.count("\n") == 1


@pytest.mark.parametrize("sim, key", [("damping_ratio = -0.5", "damping_ratio"),
                                      ("[sim.sensors]\nnoise_f = -1", "noise_f"),
                                      ("f_rayleigh1 = 3.0\nf_rayleigh2 = 0.5", "f_rayleigh")])
def test_bad_sim_table_in_boom_file_exits_2(tmp_path, capsys, sim, key):
    from importlib.resources import files
    text = (files("tcpest") / "data" / "default_boom.toml").read_text()
    assert "[sim" not in text  # the shipped boom has no [sim] table to clash with
    boom = tmp_path / "b.toml"
    boom.write_text(text + "\n[sim]\n" + sim + "\n")
    out = tmp_path / "s.csv"
    assert main(["simulate", "paper-pose1", "--boom", str(boom), "--duration", "0.1",
                 "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "b.toml" in err and key in err and err.count("\n") == 1 and not out.exists()


def test_default_out_is_out_sim_scenario_csv_and_never_overwritten(tmp_path, monkeypatch, capsys):
    """Without --out the log goes to out/sim-<scenario>.csv in the working folder (like run's
    out/run-<log>); a second run refuses to overwrite it (exit 2, file unchanged) unless --force."""
    monkeypatch.chdir(tmp_path)
    args = ["simulate", "paper-pose2", "--duration", "0.5", "--actuators", "ideal", "--seed", "1"]
    assert main(args) == 0
    out = tmp_path / "out" / "sim-paper-pose2.csv"
    assert f"wrote out/sim-paper-pose2.csv: 51 samples" in capsys.readouterr().err
    log = read_log(out)
    assert log.n_samples == 51 and log.has_truth
    before = out.read_bytes()
    assert main(args + ["--seed", "2", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "already exists; use --force" in err and err.count("\n") == 1
    assert out.read_bytes() == before
    assert main(args + ["--seed", "2", "--quiet", "--force"]) == 0
    assert out.read_bytes() != before  # another seed, other noise
    assert main(["simulate", "pose", "--pose", "20,-10,-5,0", "--duration", "0.2", "--quiet",
                 "--actuators", "ideal"]) == 0
    assert (tmp_path / "out" / "sim-pose.csv").is_file()


def test_accel_in_the_loop_warns_on_stderr(tmp_path, capsys):
    out = tmp_path / "s.csv"
    assert main(["simulate", "paper-pose1", "--estimator", "accel", "--actuators", "ideal",
                 "--duration", "1.5", "--out", str(out), "--quiet"]) == 0
    err = capsys.readouterr().err
    assert "tcpest: warning: simulation left the plausible range" in err
    assert out.exists()


def test_modes_with_hydraulic_actuators_use_the_oil_columns(tmp_path, capsys):
    """--modes --actuators hydraulic prints the oil-column frequencies (the notes' frame model:
    about 0.33 Hz in pose 1), even when [sim] joint_stiffness would override the compliant line;
    an unknown actuator name is a usage error, also with --modes."""
    import re

    from tcpest_cli.main import main
    assert main(["simulate", "paper-pose1", "--modes", "--actuators", "hydraulic"]) == 0
    out = capsys.readouterr().out
    f1 = float(re.search(r"hydraulic actuators \(oil column\): ([0-9.]+)", out).group(1))
    assert 0.30 < f1 < 0.37
    src = (Path(__file__).resolve().parents[2] / "tcpest" / "data" / "default_boom.toml").read_text()
    boom = tmp_path / "stiff.toml"
    boom.write_text(src.replace("[[imu]]", "[sim]\njoint_stiffness = [1e9, 1e9, 1e9, 1e9]\n\n[[imu]]", 1))
    assert main(["simulate", "paper-pose1", "--modes", "--actuators", "hydraulic", "--boom", str(boom)]) == 0
    out = capsys.readouterr().out
    assert float(re.search(r"hydraulic actuators \(oil column\): ([0-9.]+)", out).group(1)) == f1
    assert main(["simulate", "paper-pose1", "--modes", "--actuators", "compliant", "--boom", str(boom)]) == 0
    out = capsys.readouterr().out
    assert float(re.search(r"compliant joints \(oil column\): ([0-9.]+)", out).group(1)) > 0.45
    assert main(["simulate", "paper-pose1", "--modes", "--actuators", "bogus"]) == 2
