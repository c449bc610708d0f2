"""--slew on every command that runs pipelines: parsed the same way and passed on to the
compensation (docs/slewing.md); --slew on where it cannot work stops each of them."""
import json

import numpy as np
import pytest

from synth import rigid_boom_log, sine_motion
from tcpest.boom import load_boom
from tcpest.io import write_log
from tcpest_cli.main import build_parser, main

COMMANDS = ("run", "regress", "batch", "tune", "calibrate")


def _planar(path, duration=30.0):
    boom = load_boom(None)
    t = np.arange(0, duration, 0.01)
    th = sine_motion(t, [0.5, 0.2, -0.1, -0.3], [0.003] * 4, [0.3] * 4)
    return write_log(rigid_boom_log(boom, t, *th, noise_f=0.01, noise_omega=1e-3), path)


@pytest.mark.parametrize("cmd", COMMANDS)
def test_slew_option_is_shared(cmd):
    sub = build_parser()._subparsers._group_actions[0].choices[cmd]
    action = next(a for a in sub._actions if "--slew" in a.option_strings)
    # regress: not given means the baseline's setting (auto for a baseline without one)
    assert action.choices == ["auto", "on", "off"]
    assert action.default == (None if cmd == "regress" else "auto")


def test_regress_records_and_checks_the_slew_setting(tmp_path, capsys):
    """--slew is a setting of the baseline: recorded, the default of a check, a change stated."""
    import json
    log = _planar(tmp_path / "planar.csv")
    base = tmp_path / "base.json"
    assert main(["regress", str(log), "--baseline", str(base), "--update-baseline",
                 "--pipelines", "accel", "--slew", "off", "-q"]) == 0
    assert json.loads(base.read_text())["settings"]["slew"] == "off"
    out = tmp_path / "check.json"
    assert main(["regress", str(log), "--baseline", str(base), "--json-out", str(out),
                 "-q"]) == 0
    assert json.loads(out.read_text())["changes"] == []
    assert main(["regress", str(log), "--baseline", str(base), "--json-out", str(out),
                 "--slew", "auto", "-q", "--force"]) == 0  # planar: auto compensates nothing
    changes = json.loads(out.read_text())["changes"]
    assert [c["setting"] for c in changes] == ["slew"], changes


def test_slew_on_reaches_regress_and_batch(tmp_path, capsys):
    (tmp_path / "logs").mkdir()
    log = _planar(tmp_path / "logs" / "planar.csv")
    base = tmp_path / "base.json"
    assert main(["regress", str(log), "--baseline", str(base), "--update-baseline",
                 "--pipelines", "accel", "--slew", "off"]) == 0
    capsys.readouterr()
    assert main(["regress", str(log), "--baseline", str(base), "--pipelines", "accel",
                 "--slew", "on"]) == 1  # the log cannot be processed
    assert "--slew on needs a slew-rate source" in capsys.readouterr().out
    assert main(["batch", str(tmp_path / "logs"), "--out", str(tmp_path / "b"), "--pipelines",
                 "accel", "--slew", "on", "--jobs", "1", "-q"]) == 1
    rec = [json.loads(x) for x in (tmp_path / "b" / "index.ndjson").read_text().splitlines()]
    assert "--slew on needs a slew-rate source" in rec[0]["error"]


def test_slew_on_reaches_tune_and_calibrate(tmp_path, capsys):
    log = _planar(tmp_path / "planar.csv")
    assert main(["tune", str(log), "--pipelines", "observer", "--out", str(tmp_path / "p.toml"),
                 "--budget", "2", "--slew", "on", "-q"]) == 2
    assert "--slew on needs a slew-rate source" in capsys.readouterr().err
    ref = tmp_path / "ref.csv"
    ref.write_text("t,y_tcp\n" + "".join(f"{k * 0.05:.2f},20.0\n" for k in range(600)))
    boom = tmp_path / "b.toml"
    boom.write_text("[boom]\nbase_height = 4.0\nsegment_lengths = [9.0, 8.0, 8.0, 7.5]\n")
    assert main(["calibrate", str(log), "--reference", str(ref), "--boom", str(boom), "--out",
                 str(tmp_path / "c.toml"), "--slew", "on"]) == 2
    assert "--slew on needs a slew-rate source" in capsys.readouterr().err
    assert not (tmp_path / "c.toml").exists() and not (tmp_path / "p.toml").exists()
