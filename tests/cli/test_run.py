"""`tcpest run`: files written, stdout table, params, units, no-truth note, errors."""
import json
import re
import subprocess
import sys

import numpy as np
import pytest

from synth import rigid_boom_log, sine_motion
from tcpest.boom import load_boom
from tcpest.estimate.pipelines import DEFAULT_PIPELINES
from tcpest.io import write_log
from tcpest_cli.cmd_run import default_log_path
from tcpest_cli.main import main


def _write(path, truth=True, n_seg=4, scale=1.0):
    boom = load_boom(None)
    t = np.arange(0, 30, 0.01)
    th, thd, thdd = sine_motion(t, [0.5, 0.2, -0.1, -0.3], [0.003] * 4, [0.3] * 4)
    log = rigid_boom_log(boom, t, th, thd, thdd, noise_f=0.01, noise_omega=0.001)
    if not truth:
        log.truth = {}
    if scale != 1.0:  # accelerations in g
        log.f_xi, log.f_zeta = log.f_xi * scale, log.f_zeta * scale
        log.tcp_f_xi, log.tcp_f_zeta = log.tcp_f_xi * scale, log.tcp_f_zeta * scale
    write_log(log, path)
    return path


@pytest.fixture(scope="module")
def csv_log(tmp_path_factory):
    return _write(tmp_path_factory.mktemp("logs") / "pose.csv")


def test_run_writes_folder_and_table(csv_log, tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", str(csv_log), "--out", str(out), "--warmup", "10"]) == 0
    text = capsys.readouterr().out
    assert {p.name for p in out.iterdir()} == {"estimates.csv", "metrics.json", "estimates.mcap", "run.json",
                                              ".tcpest-files"}
    lines = text.splitlines()
    header = next(l for l in lines if l.startswith("pipeline"))
    assert header.split() == ["pipeline", "rmse_m", "dyn_rmse_m", "max_abs_m", "runtime_s"]
    metrics = json.loads((out / "metrics.json").read_text())
    row = next(l for l in lines if l.startswith("observer")).split()
    assert float(row[1]) == pytest.approx(metrics["pipelines"]["observer"]["y_tcp"]["rmse"], abs=1e-4)
    assert list(metrics["pipelines"]) == list(DEFAULT_PIPELINES)
    assert {"ekf", "ekf_rts"} <= set(metrics["pipelines"])  # the best estimate runs by default
    # the headline: the best causal and the best offline pipeline by rmse, with their numbers
    rmse = {p: m["y_tcp"]["rmse"] for p, m in metrics["pipelines"].items()}
    causal = min((p for p in rmse if p != "ekf_rts"), key=rmse.get)
    head = next(l for l in lines if l.startswith("best causal:"))
    m = re.fullmatch(r"best causal: (\w+), TCP height rmse ([0-9.]+) cm after the 10 s warm-up; "
                     r"best offline: ekf_rts ([0-9.]+) cm(, no better than (\w+) here)?", head)
    assert m, head
    assert m.group(1) == causal and float(m.group(2)) == pytest.approx(100 * rmse[causal], abs=0.006)
    assert float(m.group(3)) == pytest.approx(100 * rmse["ekf_rts"], abs=0.006)
    assert (m.group(4) is not None) == (rmse["ekf_rts"] >= rmse[causal])
    assert len(metrics["log"]["sha256"]) == 64
    # refuses to overwrite, --force replaces
    assert main(["run", str(csv_log), "--out", str(out), "--warmup", "10"]) == 2
    assert "--force" in capsys.readouterr().err
    assert main(["run", str(csv_log), "--out", str(out), "--warmup", "10", "--force",
                 "--pipelines", "observer"]) == 0
    assert set(json.loads((out / "metrics.json").read_text())["pipelines"]) == {"observer"}


def test_params_file_and_default_out(csv_log, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    p = tmp_path / "p.toml"
    p.write_text("[observer]\nk_theta = -1e-2\n[cf]\nw_cf = 0.7\n")
    assert main(["run", str(csv_log), "--params", str(p), "--pipelines", "observer,cf",
                 "--warmup", "5", "-q"]) == 0
    assert capsys.readouterr().out == ""
    info = json.loads((tmp_path / "out" / "run-pose" / "run.json").read_text())
    assert info["parameters"]["observer"]["k_theta"] == -1e-2
    assert info["parameters"]["cf"] == {"w_cf": 0.7, "w_a": 0.2, "theta_source": "observer",
                                        "k_theta": -1e-2, "k_b": None, "start": "fit"}


def test_accel_units_g(tmp_path):
    a = _write(tmp_path / "a.csv")
    g = _write(tmp_path / "g.csv", scale=1 / 9.80665)
    assert main(["run", str(a), "--out", str(tmp_path / "ra"), "--pipelines", "observer", "-q", "--warmup", "5"]) == 0
    assert main(["run", str(g), "--out", str(tmp_path / "rg"), "--pipelines", "observer", "-q",
                 "--warmup", "5", "--accel-units", "g"]) == 0
    ra = json.loads((tmp_path / "ra" / "metrics.json").read_text())["pipelines"]["observer"]["y_tcp"]
    rg = json.loads((tmp_path / "rg" / "metrics.json").read_text())["pipelines"]["observer"]["y_tcp"]
    assert rg["rmse"] == pytest.approx(ra["rmse"], rel=1e-6)


def test_log_without_truth(tmp_path, capsys):
    f = _write(tmp_path / "nt.csv", truth=False)
    out = tmp_path / "r"
    assert main(["run", str(f), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "no ground truth" in text and "no error statistics" in text
    # the headline says what the table shows instead of naming a best pipeline
    assert "no truth and no reference, so no errors and no best pipeline: the table shows the mean " \
           "and std of each pipeline's estimated TCP height after the 20 s warm-up" in text
    assert "best causal" not in text
    assert not (out / "metrics.json").exists()
    assert any("no ground truth" in n for n in json.loads((out / "run.json").read_text())["notes"])


@pytest.mark.parametrize("args, match", [
    (["run", "/nonexistent/x.csv"], "not found"),
    (["run", "LOG", "--pipelines", "nope"], "unknown pipeline"),
    (["run", "LOG", "--params", "/nonexistent.toml"], "params file not found"),
    (["run", "LOG", "--warmup", "1000"], "warm-up"),
])
def test_errors_are_one_line_exit_2(csv_log, tmp_path, capsys, args, match):
    args = [str(csv_log) if a == "LOG" else a for a in args] + ["--out", str(tmp_path / "o")]
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert match in err and len(err.splitlines()) == 1 and err.startswith("tcpest: error:")


def test_default_log_resolves_to_project_sample(tmp_path, monkeypatch):
    """The bundled sample log ships inside the package: `tcpest run` without LOG works from any
    folder, also far from a checkout, and it is the project's sample log byte for byte."""
    import json
    from pathlib import Path
    project = Path(__file__).resolve().parents[2] / "sample_logs" / "pose1.csv"
    assert Path(str(default_log_path())).read_bytes() == project.read_bytes()
    p = subprocess.run([sys.executable, "-m", "tcpest_cli", "run", "--out", str(tmp_path / "o"),
                        "--pipelines", "accel,observer"], capture_output=True, text=True, cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    run = json.loads((tmp_path / "o" / "run.json").read_text())
    assert run["log"]["n_samples"] == 12001 and "pose1" in run["log"]["source"]


def test_missing_default_log_is_a_clear_error(tmp_path, monkeypatch):
    import tcpest_cli.cmd_run as cmd_run
    monkeypatch.setattr(cmd_run, "default_log_path", lambda: tmp_path / "nope" / "pose1.csv")
    assert main(["run", "--out", str(tmp_path / "o")]) == 2


def test_three_segment_log_needs_matching_boom(tmp_path, capsys):
    from tcpest.boom import Boom
    boom = Boom(base_height=3.0, segment_lengths=(10.0, 9.0, 8.0))
    t = np.arange(0, 20, 0.01)
    th, thd, thdd = sine_motion(t, [0.7, -0.2, -0.5], [0.003] * 3, [0.3] * 3)
    log = rigid_boom_log(boom, t, th, thd, thdd)
    f = tmp_path / "n3.csv"
    write_log(log, f)
    assert main(["run", str(f), "--out", str(tmp_path / "a"), "--warmup", "5"]) == 2
    assert "boom has 4 segments" in capsys.readouterr().err
    bf = tmp_path / "b3.toml"
    bf.write_text("[boom]\nbase_height = 3.0\nsegment_lengths = [10.0, 9.0, 8.0]\n")
    assert main(["run", str(f), "--boom", str(bf), "--out", str(tmp_path / "b"), "--warmup", "5"]) == 0
    m = json.loads((tmp_path / "b" / "metrics.json").read_text())
    p = m["pipelines"]
    assert p["observer"]["y_tcp"]["rmse"] < p["accel"]["y_tcp"]["rmse"]
    assert "theta3" in m["pipelines"]["observer"] and "theta4" not in m["pipelines"]["observer"]


def test_log_with_gap_runs_piecewise(tmp_path):
    boom = load_boom(None)
    t1 = np.arange(0, 30, 0.01)
    t = np.concatenate([t1, t1 + 40.0])
    th, thd, thdd = sine_motion(t, [0.5, 0.2, -0.1, -0.3], [0.003] * 4, [0.3] * 4)
    f = tmp_path / "gap.csv"
    write_log(rigid_boom_log(boom, t, th, thd, thdd, noise_f=0.01), f)
    out = tmp_path / "r"
    assert main(["run", str(f), "--out", str(out), "--pipelines", "observer,cf", "-q"]) == 0
    info = json.loads((out / "run.json").read_text())
    assert len(info["log"]["gaps"]) == 1
    assert info["info"]["observer"]["pieces"] == 2 and info["info"]["cf"]["pieces"] == 2


def test_ekf_pipelines_through_tcpest_run(tmp_path):
    """The EKF pipelines appear in estimates.csv and metrics.json exactly like the others."""
    import json

    import pandas as pd
    log = _write(tmp_path / "log.csv")
    out = tmp_path / "run"
    assert main(["run", str(log), "--pipelines", "observer,ekf_attitude,ekf,ekf_rts",
                 "--warmup", "5", "--out", str(out), "-q"]) == 0
    est = pd.read_csv(out / "estimates.csv")
    for p in ("ekf_attitude", "ekf", "ekf_rts"):
        for col in (f"y_tcp_{p}", f"x_tcp_{p}", f"theta1_{p}", f"theta4_{p}", f"bias1_{p}", f"nis_{p}"):
            assert col in est.columns, col
        err = est[f"y_tcp_{p}"] - est["true_y_tcp"]
        m = json.loads((out / "metrics.json").read_text())["pipelines"][p]["y_tcp"]
        keep = est["t"] >= est["t"].iloc[0] + 5.0
        assert m["rmse"] == pytest.approx(float(np.sqrt(np.mean(err[keep] ** 2))), rel=1e-6)  # CSV rounding
    assert "tcp_accel_bias_ekf" in est.columns and "tcp_accel_bias_ekf_rts" in est.columns


# --- slewing: --slew and the bad inputs of docs/slewing.md ----------------------------------------
@pytest.fixture(scope="module")
def slewing_csv(tmp_path_factory):
    import dataclasses

    from slew_synth import luffing, ramp_slews, slewing_rigid_log
    boom = dataclasses.replace(load_boom(None), kinematics="rigid")
    t = np.arange(0, 60, 0.01)
    th = luffing([0.6, 0.2, -0.1, -0.4], [0.1] * 4, [60.0] * 4)
    log = slewing_rigid_log(boom, t, th, ramp_slews([(20.0, 0.15, 10.0, 2.0)]), noise_f=0.02,
                            noise_omega=1e-3)
    return write_log(log, tmp_path_factory.mktemp("slew") / "slewing.csv")


def test_run_records_the_slew_compensation(slewing_csv, tmp_path, capsys):
    import pandas as pd

    from tcpest.runfolder import load_run_folder
    out = tmp_path / "run"
    assert main(["run", str(slewing_csv), "--out", str(out), "--pipelines", "accel,observer",
                 "--kinematics", "rigid"]) == 0
    assert "note: slew compensation (gyros, --slew auto): 1 slewing interval(s)" in capsys.readouterr().out
    run = json.loads((out / "run.json").read_text())
    slew = run["slew"]
    assert slew["applied"] and slew["source"] == "gyros" and slew["radius_model"] == "rigid"
    assert len(slew["intervals"]) == 1 and 18 < slew["intervals"][0]["t_start"] < 20.1
    assert slew["max_abs_rate_rad_s"] == pytest.approx(0.15, abs=0.003) and slew["iterations"] >= 3
    est = pd.read_csv(out / "estimates.csv")
    assert est["slewing"].sum() == pytest.approx(100 * (slew["slewing_s"]), abs=1)
    true = pd.read_csv(slewing_csv)["true_slew_rate"].to_numpy()
    assert np.abs(est["slew_rate"].to_numpy() - true).max() < 0.01
    mc = load_run_folder(out)  # the same columns from estimates.mcap
    (out / "estimates.csv").rename(tmp_path / "moved.csv")
    back = load_run_folder(out).estimates
    assert np.allclose(back.column("slew_rate"), mc.estimates.column("slew_rate"), rtol=1e-9,
                       atol=1e-12)
    off = tmp_path / "off"
    assert main(["run", str(slewing_csv), "--out", str(off), "--pipelines", "accel",
                 "--slew", "off", "-q"]) == 0
    assert json.loads((off / "run.json").read_text())["slew"] == {"mode": "off", "applied": False,
                                                                   "reason": "--slew off"}
    m_on = json.loads((out / "metrics.json").read_text())["pipelines"]["accel"]["y_tcp"]["rmse"]
    m_off = json.loads((off / "metrics.json").read_text())["pipelines"]["accel"]["y_tcp"]["rmse"]
    assert m_off > 3 * m_on


@pytest.mark.parametrize("boom_text, args, match", [
    ("", ["--slew", "on"], r"pose\.csv: --slew on needs a slew-rate source, but the log has no "
                           r"in-plane gyro axes"),
    ('[slew]\nsource = "joint"\ntopic = "/joint_states"\njoint = "slew"\n', [],
     r"pose\.csv: the boom file's \[slew\] source = \"joint\" names the joint 'slew' of the "
     r"JointState on topic /joint_states, which the log does not have"),
    ("[slew]\nsource = \"column\"\n", [], r"names a slew_rate or slew_angle column, which the log "
                                          r"does not have"),
    ("SLEW_OFFSET = -2.0", [], r"b\.toml: \[boom\]\.slew_axis_offset must not be negative, got -2\.0"),
    ("SLEW_OFFSET = nan", [], r"b\.toml: \[boom\]\.slew_axis_offset must be finite"),
    ('[[imu]]\nrole = "seg1"\nnormal = "+y"\n', [], r"b\.toml: \[\[imu\]\] seg1: the accelerometer "
                                                    r"\(xi, zeta, normal\) mapping \+x, \+z, \+y is left-handed"),
])
def test_slew_bad_inputs_exit_2_nothing_written(csv_log, tmp_path, capsys, boom_text, args, match):
    import re
    text = "[boom]\nbase_height = 4.0\nsegment_lengths = [9.0, 8.0, 8.0, 7.5]\n"
    if boom_text.startswith("SLEW_OFFSET"):
        text += boom_text.replace("SLEW_OFFSET", "slew_axis_offset") + "\n"
    else:
        text += boom_text
    (tmp_path / "b.toml").write_text(text)
    out = tmp_path / "run"
    assert main(["run", str(csv_log), "--boom", str(tmp_path / "b.toml"), "--out", str(out),
                 *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len([e for e in err if e.startswith("tcpest: error:")]) == 1
    assert re.search(match, err[-1]) and "Traceback" not in "\n".join(err)
    assert not out.exists()


def test_help_names_the_default_pipelines(capsys):
    """The help's pipeline lists come from the registry when it is printed."""
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert f"(default: {','.join(DEFAULT_PIPELINES)}; 'all' adds ekf_attitude)" in text
    assert f"(by default {', '.join(DEFAULT_PIPELINES)}, those the log can feed)" in text


def test_the_command_line_is_built_without_the_heavy_libraries():
    """Building the parser of every command (what each `tcpest ...` does first) imports neither
    scipy.stats (1.5 s, once pulled in by the simulate command's scenario choices) nor numba."""
    code = ("import sys; from tcpest_cli.main import build_parser; build_parser(); "
            "print(sorted(m for m in ('scipy.stats', 'numba', 'matplotlib') if m in sys.modules))")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert p.stdout.strip() == "[]", p.stdout
