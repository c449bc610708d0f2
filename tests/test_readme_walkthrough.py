"""The README's walkthroughs "Your own recording" and "A slewing pump", run as written: the
commands are parsed from the README's code blocks (so the README and this test cannot drift
apart) and run from a copy of the repository root with the bundled samples linked in."""
from __future__ import annotations

import json
import re
import shlex
import tomllib
from pathlib import Path

import pandas as pd

from tcpest.boom import load_boom
from tcpest_cli.main import main

REPO = Path(__file__).resolve().parent.parent
SAMPLES = REPO / "sample_logs"


def walkthrough_commands(title: str = "Your own recording") -> list[list[str]]:
    """Every ``tcpest ...`` line of the code blocks of the README section ``title``."""
    text = (REPO / "README.md").read_text()
    section = text[text.index(f"## {title}"):]
    section = section[:section.index("\n## ", 3)]
    blocks = re.findall(r"```\n(.*?)\n *```", section, re.S)
    return [shlex.split(line.strip()) for b in blocks for line in b.splitlines()
            if line.strip().startswith("tcpest ")]


def _inputs() -> dict[str, tuple[int, int]]:
    return {str(f.relative_to(SAMPLES)): (f.stat().st_size, f.stat().st_mtime_ns)
            for f in SAMPLES.rglob("*")}


def _metric(run: Path, pipeline: str, stat: str) -> float:
    return json.loads((run / "metrics.json").read_text())["pipelines"][pipeline]["y_tcp"][stat]


def test_the_walkthrough_names_every_step():
    assert [c[1] for c in walkthrough_commands()] == [
        "info", "calibrate", "run", "report", "run", "compare", "regress", "regress", "tune",
        "run"]


def test_the_readme_walkthrough_runs_as_written(tmp_path, monkeypatch, capsys):
    """Each command exits 0; the calibrated boom file and the report carry the calibration; the
    calibration lowers the absolute height error against the reference; the regress baseline
    is written and then checked; tune finds the pumping log's reference by its name and the
    tuned params file is no worse on it; the sample files are untouched."""
    before = _inputs()
    (tmp_path / "sample_logs").symlink_to(SAMPLES)
    monkeypatch.chdir(tmp_path)
    outs = []
    for cmd in walkthrough_commands():
        rc = main(cmd[1:])
        outs.append(capsys.readouterr())
        assert rc == 0, (cmd, outs[-1].err)
    info, calibrate, _, _, _, compare, update, check, tune, _ = (o.out for o in outs)
    assert "rosbag2" in info and "seg4" in info
    assert "offset1 / deg" in calibrate and "residual RMS: before" in calibrate
    out = tmp_path / "out"
    cal = load_boom(out / "field-boom.toml").calibration
    assert len(cal.imu_offsets_deg) == 4 and cal.poses >= 7
    assert "IMU mounting calibration" in (out / "field-pump" / "report.md").read_text()
    # step 5: the calibrated run is closer to the reference in absolute height
    for p in ("observer", "cf3"):
        assert _metric(out / "field-pump", p, "rmse") < _metric(out / "field-pump-nominal", p, "rmse")
    # cf (eq. 33) is not: its acceleration path has the DC gain 1/(w_a w_CF) = 10 s^2, so the TCP
    # accelerometer's bias becomes a constant height offset that calibrating the segment IMUs
    # does not remove (docs/estimators.md); it is that offset, to the closed form
    est = pd.read_csv(out / "field-pump" / "estimates.csv")
    after = est["t"] > est["t"].iloc[0] + 20.0
    offset = (est["y_tcp_cf"] - est["y_kin_cf"])[after].mean()
    assert abs(offset - est["a_y_cf"][after].mean() / (0.2 * 0.5)) < 0.003
    assert "field-pump-nominal" in compare and "field-pump " in compare
    baseline = json.loads((out / "field-baseline.json").read_text())
    assert baseline["format"] == "tcpest-regress-baseline" and "pump" in baseline["logs"]
    assert "baseline written" in update and "within tolerance" in check
    # step 6: pump.ref.csv found beside the log; the tuned corner is no worse there
    assert "against reference sample_logs/field/pump.ref.csv" in tune
    tuned = tomllib.loads((out / "field-params.toml").read_text())
    assert tuned["cf3"]["w"] > 0
    assert (_metric(out / "field-pump-tuned", "cf3", "dyn_rmse")
            <= _metric(out / "field-pump", "cf3", "dyn_rmse") + 1e-9)
    assert _inputs() == before  # inputs never modified, nothing written beside them


def test_the_slewing_walkthrough_names_every_step():
    assert [c[1] for c in walkthrough_commands("A slewing pump")] == [
        "info", "run", "run", "compare", "report"]


def test_the_slewing_walkthrough_runs_as_written(tmp_path, monkeypatch, capsys):
    """Each command exits 0; info shows the three axes and the slew truth; the compensated run
    finds the three slews and beats --slew off by a large factor on every pipeline (by more than
    20 on those that fuse the gyros); compare and the report show both; the sample files are
    untouched."""
    before = _inputs()
    (tmp_path / "sample_logs").symlink_to(SAMPLES)
    monkeypatch.chdir(tmp_path)
    outs = []
    for cmd in walkthrough_commands("A slewing pump"):
        rc = main(cmd[1:])
        outs.append(capsys.readouterr())
        assert rc == 0, (cmd, outs[-1].err)
    info, auto, off, compare, _ = (o.out for o in outs)
    assert "3-axis:     yes, segment IMUs: f_n, omega_xi, omega_zeta; TCP IMU: f_n" in info
    assert "true_slew_rate" in info
    assert "note: slew compensation (gyros, --slew auto): 3 slewing interval(s)" in auto
    assert "slew compensation" not in off
    out = tmp_path / "out"
    slew = json.loads((out / "slew-auto" / "run.json").read_text())["slew"]
    assert slew["applied"] and len(slew["intervals"]) == 3 and slew["converged"]
    assert slew["max_abs_rate_rad_s"] > 0.19
    assert json.loads((out / "slew-off" / "run.json").read_text())["slew"]["reason"] == "--slew off"
    pipes = json.loads((out / "slew-auto" / "metrics.json").read_text())["pipelines"]
    assert len(pipes) == 8
    for p in pipes:
        ratio = _metric(out / "slew-off", p, "rmse") / _metric(out / "slew-auto", p, "rmse")
        assert ratio > (3 if p.startswith("accel") else 20), (p, ratio)
    assert "slew-off" in compare and "slew-auto" in compare
    assert "slew compensation (gyros, --slew auto)" in (out / "slew-auto" / "report.md").read_text()
    assert (out / "slew-auto" / "report.html").is_file()
    assert _inputs() == before  # inputs never modified, nothing written beside them
