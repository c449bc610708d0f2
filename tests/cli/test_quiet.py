"""-q/--quiet on every command: nothing on stdout or stderr but warnings and errors, and for the
commands whose purpose is to print (info, compare) their result as JSON."""
import argparse
import json

import numpy as np
import pytest

from synth import rigid_boom_log, sine_motion
from tcpest.boom import load_boom
from tcpest.io import write_log
from tcpest_cli.main import build_parser, main

FAST = ["--pipelines", "observer", "--warmup", "1"]


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    """A clean 8 s log with truth (no warnings of its own)."""
    boom = load_boom(None)
    t = np.arange(0, 8, 0.01)
    th, thd, thdd = sine_motion(t, [0.5, 0.2, -0.1, -0.3], [0.003] * 4, [0.3] * 4)
    p = tmp_path_factory.mktemp("q") / "log.csv"
    write_log(rigid_boom_log(boom, t, th, thd, thdd), p)
    return p


def _silent(capsys):
    cap = capsys.readouterr()
    assert cap.out == "" and cap.err == "", cap
    return cap


def test_every_command_takes_quiet():
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    for name, p in sub.choices.items():
        opts = {o for a in p._actions for o in a.option_strings}
        assert {"-q", "--quiet"} <= opts, name


def test_info_quiet_prints_only_the_json_description(log, capsys):
    assert main(["info", str(log), "--json"]) == 0
    want = json.loads(capsys.readouterr().out)
    assert main(["info", str(log), "-q"]) == 0
    cap = capsys.readouterr()
    assert json.loads(cap.out) == want and cap.err == ""
    assert want["log"]["segments"] == 4


def test_writing_commands_print_nothing(log, tmp_path, capsys):
    assert main(["convert", str(log), str(tmp_path / "log.mcap"), "-q"]) == 0
    _silent(capsys)
    assert (tmp_path / "log.mcap").is_file()
    for name in ("ra", "rb"):
        assert main(["run", str(log), "--out", str(tmp_path / name), *FAST, "-q"]) == 0
        _silent(capsys)
    assert main(["report", str(tmp_path / "ra"), "-q"]) == 0
    _silent(capsys)
    assert (tmp_path / "ra" / "report.html").is_file()
    base = tmp_path / "base.json"
    assert main(["regress", str(log), "--baseline", str(base), "--update-baseline", *FAST,
                 "-q"]) == 0
    _silent(capsys)
    assert main(["regress", str(log), "--baseline", str(base), "-q"]) == 0
    _silent(capsys)
    assert main(["simulate", "paper-pose1", "--duration", "0.5", "--out",
                 str(tmp_path / "sim.csv"), "-q"]) == 0
    _silent(capsys)
    assert main(["tune", str(log), "--pipelines", "cf3", "--budget", "2", "--warmup", "1",
                 "--out", str(tmp_path / "p.toml"), "-q"]) == 0
    _silent(capsys)
    assert (tmp_path / "p.toml").is_file()


def test_compare_quiet_prints_only_the_json(log, tmp_path, capsys):
    for name in ("ra", "rb"):
        assert main(["run", str(log), "--out", str(tmp_path / name), *FAST, "-q"]) == 0
    runs = [str(tmp_path / "ra"), str(tmp_path / "rb")]
    capsys.readouterr()
    assert main(["compare", *runs, "--json"]) == 0
    want = json.loads(capsys.readouterr().out)
    assert main(["compare", *runs, "-q"]) == 0
    cap = capsys.readouterr()
    assert json.loads(cap.out) == want and cap.err == ""
    assert main(["compare", *runs, "-q", "--out", str(tmp_path / "cmp")]) == 0
    _silent(capsys)
    assert json.loads((tmp_path / "cmp" / "comparison.json").read_text()) == want


def test_quiet_keeps_warnings_and_errors(log, tmp_path, capsys):
    assert main(["convert", str(log), str(tmp_path / "x.txt"), "-q"]) == 2
    cap = capsys.readouterr()
    assert cap.out == "" and cap.err.startswith("tcpest: error: ")
    shifted = tmp_path / "neg.csv"  # time stamps before 0 s: a warning, the run goes on
    text = log.read_text().splitlines()
    cols = text[0].split(",")
    rows = [",".join([str(float(r.split(",")[0]) - 1.0)] + r.split(",")[1:]) for r in text[1:]]
    shifted.write_text("\n".join([",".join(cols), *rows]) + "\n")
    assert main(["run", str(shifted), "--out", str(tmp_path / "neg"), *FAST, "-q"]) == 0
    cap = capsys.readouterr()
    assert cap.out == "" and "tcpest: warning: " in cap.err and "neg.csv" in cap.err
