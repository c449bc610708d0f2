"""Outputs never destroy inputs (also with --force), a folder is replaced only when it is ours,
an output file may not be a folder, and all of it is refused (exit 2, one line) before any work."""
import json
import os
import re
from pathlib import Path

import numpy as np
import pytest

from synth import rigid_boom_log, sine_motion
from tcpest.boom import load_boom
from tcpest.errors import OutputError, OutputExistsError, UsageError
from tcpest.io import write_log
from tcpest.io.atomic import atomic_dir, atomic_path, check_output
from tcpest_cli.main import main

FAST = ["--pipelines", "observer", "--warmup", "1", "-q"]


def _log(path, t0=0.0):
    boom = load_boom(None)
    t = np.arange(0, 4, 0.01)
    th, thd, thdd = sine_motion(t, [0.5, 0.2, -0.1, -0.3], [0.003] * 4, [0.3] * 4)
    log = rigid_boom_log(boom, t, th, thd, thdd)
    log.t = log.t + t0
    write_log(log, path)
    return path


@pytest.fixture(scope="module")
def logbytes(tmp_path_factory):
    return _log(tmp_path_factory.mktemp("src") / "log.csv").read_bytes()


@pytest.fixture
def log(tmp_path, logbytes):
    p = tmp_path / "log.csv"
    p.write_bytes(logbytes)
    return p


def _tree(d):
    return sorted(str(p.relative_to(d)) for p in d.rglob("*"))


def _err(capsys):
    cap = capsys.readouterr()
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("tcpest: error: "), cap.err
    return cap.out, lines[0]


# ------------------------------------------------------------------------------- run
def test_run_out_is_the_log(log, logbytes, tmp_path, capsys):
    for out in (log, tmp_path / "." / "log.csv", tmp_path / "sub" / ".." / "log.csv"):
        (tmp_path / "sub").mkdir(exist_ok=True)
        assert main(["run", str(log), "--out", str(out), "--force", *FAST]) == 2
        assert "is the input" in _err(capsys)[1]
        assert log.is_file() and log.read_bytes() == logbytes
    link = tmp_path / "link.csv"
    link.symlink_to(log)
    assert main(["run", str(link), "--out", str(log), "--force", *FAST]) == 2
    assert log.read_bytes() == logbytes


def test_run_out_folder_holding_the_log(tmp_path, logbytes, capsys):
    d = tmp_path / "d"
    d.mkdir()
    (d / "log.csv").write_bytes(logbytes)
    (d / "notes.txt").write_text("keep me")
    assert main(["run", str(d / "log.csv"), "--out", str(d), "--force", *FAST]) == 2
    assert "contains the input" in _err(capsys)[1]
    assert _tree(tmp_path) == ["d", "d/log.csv", "d/notes.txt"]
    assert (d / "notes.txt").read_text() == "keep me"


def test_run_out_cwd_or_parent(tmp_path, logbytes, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "log.csv").write_bytes(logbytes)
    assert main(["run", "log.csv", "--out", ".", "--force", *FAST]) == 2
    _err(capsys)
    assert _tree(tmp_path) == ["log.csv"]  # no ..XXXX.old / .tmp leftovers
    # a cwd that holds no input: still refused, nothing written beside it
    w = tmp_path / "a" / "w"
    w.mkdir(parents=True)
    monkeypatch.chdir(w)
    for out in (".", "..", "../w/", str(w)):
        assert main(["run", str(tmp_path / "log.csv"), "--out", out, "--force", *FAST]) == 2
        assert "current folder" in _err(capsys)[1]
    assert _tree(tmp_path) == ["a", "a/w", "log.csv"]


def test_force_replaces_only_run_folders(log, tmp_path, capsys):
    other = tmp_path / "other"
    other.mkdir()
    (other / "data.txt").write_text("unrelated")
    assert main(["run", str(log), "--out", str(other), "--force", *FAST]) == 2
    assert "not a tcpest output folder" in _err(capsys)[1]
    assert _tree(other) == ["data.txt"]
    f = tmp_path / "victim.csv"
    f.write_text("a file")
    assert main(["run", str(log), "--out", str(f), "--force", *FAST]) == 2
    assert "is a file, not a folder" in _err(capsys)[1]
    assert f.read_text() == "a file"
    # empty folder: fine; a run folder: needs --force, then replaced
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["run", str(log), "--out", str(empty), *FAST]) == 0
    assert (empty / "run.json").is_file()
    assert main(["run", str(log), "--out", str(empty), *FAST]) == 2
    assert "--force" in _err(capsys)[1]
    (empty / "run.json").write_text("{}")
    assert main(["run", str(log), "--out", str(empty), "--force", *FAST]) == 0
    assert json.loads((empty / "run.json").read_text())["pipelines"] == ["observer"]


def test_run_messages_for_bad_paths(log, tmp_path, capsys):
    assert main(["run", str(log), "--out", str(log / "sub"), *FAST]) == 2
    assert "is a file, not a directory" in _err(capsys)[1]
    assert main(["run", str(tmp_path), "--out", str(tmp_path / "r"), *FAST]) == 2
    assert "is a directory, not a log file" in _err(capsys)[1]
    assert main(["run", os.devnull, "--out", str(tmp_path / "r"), *FAST]) == 2
    assert "empty file" in _err(capsys)[1]
    assert not (tmp_path / "r").exists()


def test_run_negative_time_stamps_runs_without_estimates_mcap(tmp_path, capsys):
    neg = _log(tmp_path / "neg.csv", t0=-1.0)
    out = tmp_path / "r"
    assert main(["run", str(neg), "--out", str(out), *FAST]) == 0
    err = capsys.readouterr().err
    warn = [ln for ln in err.splitlines() if "estimates.mcap not written" in ln]
    assert len(warn) == 1 and str(neg) in warn[0] and ".tmp" not in warn[0]
    assert (out / "estimates.csv").exists() and not (out / "estimates.mcap").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == [".tcpest-files", "neg.csv", "r"]


# ------------------------------------------------------------------------ regress, compare
@pytest.fixture
def runs(log, tmp_path):
    for name in ("ra", "rb"):
        assert main(["run", str(log), "--out", str(tmp_path / name), *FAST]) == 0
    return tmp_path / "ra", tmp_path / "rb"


def test_regress_json_out_never_an_input_or_folder(log, logbytes, tmp_path, capsys):
    base = tmp_path / "b.json"
    assert main(["regress", str(log), "--baseline", str(base), "--update-baseline",
                 "--pipelines", "observer", "--warmup", "1"]) == 0
    capsys.readouterr()
    before = base.read_bytes()
    for target in (log, base):
        assert main(["regress", str(log), "--baseline", str(base), "--pipelines", "observer",
                     "--warmup", "1", "--json-out", str(target), "--force"]) == 2
        out, line = _err(capsys)
        assert "is the input" in line and out == ""
    assert log.read_bytes() == logbytes and base.read_bytes() == before
    d = tmp_path / "existing"
    d.mkdir()
    assert main(["regress", str(log), "--baseline", str(base), "--pipelines", "observer",
                 "--warmup", "1", "--json-out", str(d), "--force"]) == 2
    out, line = _err(capsys)
    assert "existing folder" in line and out == ""  # refused before any work is printed


def test_compare_html_never_in_a_run_or_a_folder(runs, tmp_path, capsys):
    ra, rb = runs
    before = (ra / "run.json").read_bytes()
    assert main(["compare", str(ra), str(rb), "--html", str(ra / "run.json"), "--force"]) == 2
    out, line = _err(capsys)
    assert "inside the input folder" in line and out == ""
    assert (ra / "run.json").read_bytes() == before
    d = tmp_path / "somedir"
    d.mkdir()
    assert main(["compare", str(ra), str(rb), "--html", str(d), "--force"]) == 2
    out, line = _err(capsys)
    assert "existing folder" in line and out == ""
    assert main(["compare", str(ra), str(rb), "--out", str(rb), "--force"]) == 2
    assert "is the input" in _err(capsys)[1]
    assert not (rb / "comparison.txt").exists()


def test_report_never_over_its_thresholds(runs, capsys):
    ra, _ = runs
    th = ra / "report.md"
    th.write_text("[thresholds]\nrmse = [0.01, 0.02]\n")
    assert main(["report", str(ra), "--thresholds", str(th), "--force"]) == 2
    assert "is the input" in _err(capsys)[1]
    assert th.read_text().startswith("[thresholds]") and not (ra / "report.html").exists()


# ------------------------------------------------------------------ convert, simulate
def test_convert_same_file_by_other_name(log, logbytes, tmp_path, capsys):
    link = tmp_path / "link.csv"
    link.symlink_to(log)
    for out in (str(link), str(tmp_path / "." / "log.csv")):
        assert main(["convert", str(log), out, "--force"]) == 2
        assert "the input is never modified" in _err(capsys)[1]
    assert log.read_bytes() == logbytes


def test_simulate_out_existing_folder(tmp_path, capsys):
    d = tmp_path / "x.csv"
    d.mkdir()
    assert main(["simulate", "paper-pose1", "--duration", "0.1", "--out", str(d), "--force",
                 "--quiet"]) == 2
    assert "existing folder" in _err(capsys)[1]
    assert _tree(tmp_path) == ["x.csv"]


# ------------------------------------------------------------------------------ batch
def _logs(tmp_path, logbytes):
    src = tmp_path / "logs"
    src.mkdir()
    for n in ("a", "b"):
        (src / f"{n}.csv").write_bytes(logbytes)
    return src


def test_batch_out_inside_input_folder(tmp_path, logbytes, capsys):
    src = _logs(tmp_path, logbytes)
    for out in (src, src / "out"):
        assert main(["batch", str(src), "--out", str(out), "--force", "--jobs", "1", *FAST]) == 2
        out_, line = _err(capsys)
        assert "inside the input folder" in line and out_ == ""
    assert _tree(src) == ["a.csv", "b.csv"]
    assert main(["batch", str(src), "--out", str(tmp_path), "--force", "--jobs", "1", *FAST]) == 2
    assert "contains the input" in _err(capsys)[1]
    assert _tree(src) == ["a.csv", "b.csv"]


def test_batch_refuses_up_front(tmp_path, logbytes, capsys):
    src = _logs(tmp_path, logbytes)
    out = tmp_path / "out"
    # an interrupted batch: a run folder under runs/, no index.ndjson yet
    assert main(["run", str(src / "a.csv"), "--out", str(out / "runs" / "a"), *FAST]) == 0
    assert main(["batch", str(src), "--out", str(out), "--jobs", "1", *FAST]) == 2
    stdout, line = _err(capsys)
    assert "--force" in line and stdout == ""  # not one "error" line per log
    assert not (out / "index.ndjson").exists()
    assert main(["batch", str(src), "--out", str(out), "--force", "--jobs", "1", *FAST]) == 0
    assert len((out / "index.ndjson").read_text().splitlines()) == 2
    capsys.readouterr()
    # --force never touches a folder that holds no batch
    other = tmp_path / "other"
    other.mkdir()
    (other / "keep.txt").write_text("x")
    assert main(["batch", str(src), "--out", str(other), "--force", "--jobs", "1", *FAST]) == 2
    assert "not a tcpest batch folder" in _err(capsys)[1]
    assert _tree(other) == ["keep.txt"]


# ------------------------------------------------------------------------------ the helpers
def test_check_output_rules(tmp_path, monkeypatch):
    inp = tmp_path / "in.csv"
    inp.write_text("x")
    d = tmp_path / "folder"
    d.mkdir()
    (d / "f.toml").write_text("x")
    with pytest.raises(UsageError, match="is the input"):
        check_output(tmp_path / "sub" / ".." / "in.csv", [inp], force=True)
    with pytest.raises(UsageError, match="inside the input folder"):
        check_output(d / "new.html", [d], force=True)
    with pytest.raises(UsageError, match="contains the input"):
        check_output(d, [d / "f.toml"], force=True, kind="dir")
    with pytest.raises(OutputError, match="existing folder"):
        check_output(d, [], force=True)
    with pytest.raises(OutputError, match="not a tcpest output folder"):
        check_output(d, [], force=True, kind="dir", marker="run.json")
    with pytest.raises(OutputError, match="not a directory"):
        check_output(inp / "x", [], force=True)
    with pytest.raises(OutputExistsError):
        check_output(inp, [])
    assert check_output(tmp_path / "new" / "x.json", [inp, None]) == tmp_path / "new" / "x.json"
    monkeypatch.chdir(d)
    with pytest.raises(UsageError, match="current folder"):
        check_output(tmp_path, [], force=True, kind="dir")


def test_atomic_dir_never_replaces_cwd_or_a_file(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "keep").write_text("x")
    with pytest.raises(UsageError, match="current folder"):
        with atomic_dir(".", force=True):
            pass
    with pytest.raises(OutputError, match="is a file"):
        with atomic_dir("keep", force=True):
            pass
    with pytest.raises(OutputError, match="existing folder"):
        with atomic_path(tmp_path, force=True):
            pass
    assert _tree(tmp_path) == ["keep"]


# ------------------------------------------- --force never deletes a file tcpest did not write
def test_every_force_keeps_the_users_files(log, tmp_path, capsys):
    """run, report, batch, compare, regress, simulate, calibrate and tune with --force: a note the user put into an output
    folder survives; a user's file where tcpest would write its own is refused, named, kept."""
    out = tmp_path / "r"
    assert main(["run", str(log), "--out", str(out), *FAST]) == 0
    (out / "mynotes.txt").write_text("mine")
    (out / "figures").mkdir()
    (out / "figures" / "sketch.png").write_bytes(b"mine")
    assert main(["run", str(log), "--out", str(out), "--force", "--report", *FAST]) == 0
    assert (out / "mynotes.txt").read_text() == "mine"
    assert (out / "figures" / "sketch.png").read_bytes() == b"mine"
    assert (out / "report.html").is_file()
    assert main(["report", str(out), "--force"]) == 0  # report again: its own files replaced
    assert (out / "figures" / "sketch.png").read_bytes() == b"mine"
    capsys.readouterr()

    # a file of the user's own where run would write its estimates: refused up front, kept
    other = tmp_path / "r2"
    assert main(["run", str(log), "--out", str(other), *FAST]) == 0
    (other / "estimates.csv").unlink()
    (other / "estimates.csv").write_text("the user's own table")
    (other / ".tcpest-files").write_text((other / ".tcpest-files").read_text().replace("estimates.csv\n", ""))
    assert main(["run", str(log), "--out", str(other), "--force", *FAST]) == 2
    assert "estimates.csv: not written by tcpest" in _err(capsys)[1]
    assert (other / "estimates.csv").read_text() == "the user's own table"

    # batch --force: notes in the batch folder and in a run folder survive
    logs = tmp_path / "logs"
    logs.mkdir()
    _log(logs / "a.csv")
    bout = tmp_path / "b"
    args = ["batch", str(logs), "--out", str(bout), "--pipelines", "observer", "--warmup", "1", "-q"]
    assert main(args) == 0
    (bout / "notes.md").write_text("mine")
    run_dir = next((bout / "runs").iterdir())
    (run_dir / "notes.md").write_text("mine")
    assert main(args + ["--force"]) == 0
    assert (bout / "notes.md").read_text() == "mine" and (run_dir / "notes.md").read_text() == "mine"

    # single output files the user owns: compare --html, regress --json-out, simulate/convert
    html = tmp_path / "page.html"
    html.write_text("mine")
    assert main(["compare", str(out), str(out), "--html", str(html), "--force"]) == 2
    assert "not written by tcpest" in _err(capsys)[1] and html.read_text() == "mine"
    base = tmp_path / "base.json"
    assert main(["regress", str(log), "--baseline", str(base), "--update-baseline",
                 "--pipelines", "observer", "--warmup", "1"]) == 0
    capsys.readouterr()
    jout = tmp_path / "summary.json"
    jout.write_text("mine")
    assert main(["regress", str(log), "--baseline", str(base), "--pipelines", "observer",
                 "--warmup", "1", "--json-out", str(jout), "--force"]) == 2
    assert "not written by tcpest" in _err(capsys)[1] and jout.read_text() == "mine"
    sim = tmp_path / "sim.csv"
    sim.write_text("mine")
    assert main(["simulate", "paper-pose1", "--duration", "1", "--out", str(sim), "--force", "-q"]) == 2
    assert "not written by tcpest" in _err(capsys)[1] and sim.read_text() == "mine"
    # the files calibrate and tune write: a user's file of that name is refused with --force
    field = Path(__file__).resolve().parents[2] / "sample_logs" / "field"
    mine = tmp_path / "mine.toml"
    mine.write_text("mine")
    assert main(["calibrate", str(field / "still.mcap"), "--reference", str(field / "still.ref.csv"),
                 "--boom", str(field / "boom.toml"), "--out", str(mine), "--force"]) == 2
    assert "not written by tcpest" in _err(capsys)[1] and mine.read_text() == "mine"
    assert main(["tune", str(log), "--pipelines", "cf3", "--out", str(mine), "--force"]) == 2
    assert "not written by tcpest" in _err(capsys)[1] and mine.read_text() == "mine"


# ------------------------------------------------ read-only outputs, folders that cannot move
from mounts import read_only, unswappable  # noqa: E402,F401 (fixtures)


def _no_work(monkeypatch):
    """The work of run and simulate fails the test if it starts."""
    def work(*a, **kw):
        raise AssertionError("the work started before the output was checked")
    monkeypatch.setattr("tcpest.runner.run_pipelines", work)
    monkeypatch.setattr("tcpest.sim.simulate.run_simulation", work)


def test_every_command_refuses_a_read_only_output_before_any_work(read_only, log, runs, tmp_path,
                                                                  monkeypatch, capsys):
    """run, simulate, convert, report, compare, regress, batch, calibrate, tune, paper-figures
    into a read-only folder (a read-only mount, for root too): exit 2, one line naming the folder
    and what to do, nothing printed or written."""
    ro = read_only.path
    assert main(["run", str(log), "--out", str(ro / "run"), *FAST]) == 0  # a run to report on
    capsys.readouterr()
    base = tmp_path / "base.json"
    assert main(["regress", str(log), "--baseline", str(base), "--update-baseline",
                 "--pipelines", "observer", "--warmup", "1", "-q"]) == 0
    ref = tmp_path / "log.ref.csv"
    ref.write_text("t,y_tcp\n0,1\n")
    logs = tmp_path / "logs"
    logs.mkdir()
    (logs / "a.csv").write_bytes(log.read_bytes())
    ra, rb = (str(r) for r in runs)
    commands = [
        ["run", str(log), "--out", str(ro / "new"), *FAST],
        ["run", str(log), "--out", str(ro / "run"), "--force", *FAST],
        ["simulate", "paper-pose1", "--duration", "1", "--out", str(ro / "sim.csv")],
        ["convert", str(log), str(ro / "log.mcap")],
        ["report", str(ro / "run")],
        ["compare", ra, rb, "--out", str(ro / "cmp")],
        ["compare", ra, rb, "--html", str(ro / "cmp.html")],
        ["regress", str(log), "--baseline", str(base), "--json-out", str(ro / "r.json")],
        ["regress", str(log), "--baseline", str(ro / "b.json"), "--update-baseline"],
        ["batch", str(logs), "--out", str(ro / "batch"), "-j", "1"],
        ["calibrate", str(log), "--reference", str(ref), "--boom", str(tmp_path / "nope.toml"),
         "--out", str(ro / "cal.toml")],
        ["tune", str(log), "--pipelines", "cf3", "--out", str(ro / "p.toml")],
        ["tune", str(log), "--pipelines", "cf3", "--out", str(tmp_path / "p.toml"), "--report",
         str(ro / "tune")],
        ["paper-figures", "--out", str(ro / "figures")],
    ]
    before = _tree(ro)
    read_only.seal()
    _no_work(monkeypatch)
    for cmd in commands:
        assert main(cmd) == 2, (read_only.mechanism, cmd)
        out, line = _err(capsys)
        assert out == "" and re.search(rf"error: {re.escape(str(ro))}(/run)?: folder is not "
                                       r"writable \(", line), (cmd, line)
        assert "; choose an output in a writable folder" in line
    assert _tree(ro) == before
    assert not (tmp_path / "p.toml").exists()


def test_run_into_a_folder_that_cannot_be_renamed(unswappable, log, tmp_path, capsys):
    """run --out on a mount point (a container volume) or a folder whose parent may not
    change: written inside it, also again with --force (the user's file kept, tcpest's file the
    new run does not write removed, nothing left over), exit 0 both times."""
    d = unswappable.path
    assert main(["run", str(log), "--out", str(d), *FAST, "--outputs", "csv,mcap"]) == 0, \
        (unswappable.mechanism, capsys.readouterr().err)
    assert {"run.json", "estimates.csv", "estimates.mcap"} <= set(os.listdir(d))
    (d / "mynotes.txt").write_text("mine")
    assert main(["run", str(log), "--out", str(d), *FAST, "--outputs", "csv", "--force"]) == 0, \
        capsys.readouterr().err
    names = set(os.listdir(d))
    assert names == {".tcpest-files", "run.json", "metrics.json", "estimates.csv", "mynotes.txt"}
    assert (d / "mynotes.txt").read_text() == "mine"
    assert "estimates.mcap" not in (d / ".tcpest-files").read_text()
    assert sorted(os.listdir(d.parent)) == ["vol"]  # no temporary folder left beside it
