"""tcpest batch: a broken log is reported and does not stop the others; layout and index."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from report_fixtures import write_pumping_log
from tcpest.errors import OutputExistsError, UsageError
from tcpest.workflows.batch import find_logs, run_batch, run_names
from tcpest_cli.main import main

PIPES = ["accel", "observer", "cf3"]


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    d = tmp_path_factory.mktemp("batch") / "logs"
    d.mkdir()
    write_pumping_log(d / "a_truth.csv", T=30.0, fs=50.0, seed=1)
    write_pumping_log(d / "b_field.mcap", T=30.0, fs=50.0, seed=2, truth=False)
    (d / "c_broken.csv").write_text("t,imu1_f_xi\n0,1\nnot,a,number\n")
    (d / "notes.txt").write_text("not a log")
    return d


def test_batch_with_a_broken_log_finishes_the_rest(folder, tmp_path):
    out = tmp_path / "out"
    done = []
    recs = run_batch(str(folder), out, jobs=2, pipelines=PIPES, warmup=10.0, progress=done.append)
    assert [Path(r["log"]).name for r in recs] == ["a_truth.csv", "b_field.mcap", "c_broken.csv"]
    assert done[-1] == 3
    status = {Path(r["log"]).name: r for r in recs}
    assert status["a_truth.csv"]["status"] == "ok" and status["b_field.mcap"]["status"] == "ok"
    broken = status["c_broken.csv"]
    assert broken["status"] == "error" and "c_broken.csv" in broken["error"]
    # one run folder per good log, complete; none for the broken one
    for name in ("a_truth", "b_field"):
        assert (out / "runs" / name / "estimates.csv").is_file()
        assert (out / "runs" / name / "run.json").is_file()
    assert (out / "runs" / "a_truth" / "metrics.json").is_file()
    assert not (out / "runs" / "b_field" / "metrics.json").exists()
    assert not (out / "runs" / "c_broken").exists()
    # the NDJSON index: one valid object per log, in input order
    lines = (out / "index.ndjson").read_text().splitlines()
    idx = [json.loads(ln) for ln in lines]
    assert [Path(r["log"]).name for r in idx] == ["a_truth.csv", "b_field.mcap", "c_broken.csv"]
    assert idx[2]["status"] == "error" and idx[2]["error"]
    # run_dir names a folder that exists, and is null for the failed log (no folder was made)
    assert idx[2]["run_dir"] is None
    for rec in idx[:2]:
        assert rec["run_dir"] == f"runs/{rec['name']}" and (out / rec["run_dir"] / "run.json").is_file()
    # the index metrics equal an independent computation from the run folder
    est = pd.read_csv(out / "runs" / "a_truth" / "estimates.csv")
    after = est["t"] >= est["t"].iloc[0] + 10.0
    e = (est["y_tcp_observer"] - est["true_y_tcp"])[after].to_numpy()
    assert idx[0]["metrics"]["observer"]["rmse"] == pytest.approx(np.sqrt(np.mean(e ** 2)), rel=1e-6)
    # the summary lists every log (the broken one with its error) and has the box plots
    html = (out / "summary.html").read_text()
    assert "c_broken.csv" in html and "data:image/png;base64," in html
    md = (out / "summary.md").read_text()
    for ref in [ln.split("(")[1].rstrip(")") for ln in md.splitlines() if ln.startswith("![")]:
        assert (out / ref).is_file()


def test_batch_cli_reports_and_exit_code(folder, tmp_path, capsys):
    out = tmp_path / "cli_out"
    rc = main(["batch", str(folder / "a_*.csv"), "--out", str(out), "--jobs", "1",
               "--pipelines", ",".join(PIPES), "--warmup", "10", "--report", "--quiet"])
    assert rc == 0
    assert (out / "runs" / "a_truth" / "report.html").is_file()
    assert capsys.readouterr().out == ""  # --quiet: the index and summary have the results
    # existing batch output is not overwritten without --force
    rc = main(["batch", str(folder / "a_*.csv"), "--out", str(out), "--jobs", "1", "--quiet",
               "--pipelines", ",".join(PIPES)])
    assert rc == 2 and "holds a batch already" in capsys.readouterr().err
    rc = main(["batch", str(folder), "--out", str(tmp_path / "o2"), "--jobs", "1", "--quiet",
               "--pipelines", ",".join(PIPES), "--warmup", "10"])
    assert rc == 1  # one log failed: with --quiet one error line on stderr, nothing on stdout
    cap = capsys.readouterr()
    assert cap.out == ""
    err = cap.err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("tcpest: error: ") and "c_broken.csv" in err[0]
    rc = main(["batch", str(folder), "--out", str(tmp_path / "o3"), "--jobs", "1",
               "--pipelines", ",".join(PIPES), "--warmup", "10"])
    assert rc == 1 and "c_broken.csv" in capsys.readouterr().out  # without: the per-log table


def test_find_logs_and_names(folder, tmp_path):
    assert [f.name for f in find_logs(str(folder))] == ["a_truth.csv", "b_field.mcap", "c_broken.csv"]
    assert [f.name for f in find_logs(str(folder / "*.mcap"))] == ["b_field.mcap"]
    with pytest.raises(UsageError):
        find_logs(str(tmp_path / "nothing*.csv"))
    # named after the path relative to the input folder: sub/a.csv and a.csv are distinct
    assert run_names([Path("d/a.csv"), Path("d/sub/a.csv"), Path("d/sub/b.csv")], "d") == \
        ["a", "sub/a", "sub/b"]
    assert run_names([Path("x/p.csv"), Path("x/p.mcap"), Path("x/q.csv")]) == ["p_csv", "p_mcap", "q"]
    assert run_names([Path("x/p.csv"), Path("y/p.mcap")]) == ["x/p", "y/p"]
    out = tmp_path / "o"
    out.mkdir()
    (out / "index.ndjson").write_text("")
    with pytest.raises(OutputExistsError):
        run_batch(str(folder / "a_*.csv"), out, pipelines=PIPES)


def test_reference_files_are_skipped_and_listed(tmp_path, capsys):
    """A reference beside its log (<stem>.ref.csv) and a CSV of only reference columns are
    never read as logs: the batch processes the log, lists both as skipped (stdout and index,
    after the logs) and exits 0; the summary is about the logs."""
    d = tmp_path / "logs"
    d.mkdir()
    write_pumping_log(d / "a.csv", T=30.0, fs=50.0, seed=1)
    (d / "a.ref.csv").write_text("t,y_tcp,x_tcp\n0.0,1.5,30.0\n0.05,1.5,30.0\n")
    (d / "tracker_ref.csv").write_text("t,y_tcp\n0.0,1.5\n0.05,1.5\n")
    out = tmp_path / "out"
    rc = main(["batch", str(d), "--out", str(out), "--jobs", "1", "--pipelines", ",".join(PIPES),
               "--warmup", "10"])
    text = capsys.readouterr().out
    assert rc == 0, text
    idx = [json.loads(line) for line in (out / "index.ndjson").read_text().splitlines()]
    assert [(Path(r["log"]).name, r["status"]) for r in idx] == [
        ("a.csv", "ok"), ("a.ref.csv", "skipped"), ("tracker_ref.csv", "skipped")]
    assert all(r["run_dir"] is None and "--reference" in r["reason"] for r in idx[1:])
    assert "name it <log stem>.ref.csv" in idx[2]["reason"]
    assert sorted(p.name for p in (out / "runs").iterdir()) == ["a"]
    skipped = [line for line in text.splitlines() if line.startswith("skipped")]
    assert len(skipped) == 2 and "a.ref.csv" in skipped[0] and "tracker_ref.csv" in skipped[1]
    assert "1/1 logs processed, 2 reference file(s) skipped" in text
    assert "tracker_ref.csv" not in (out / "summary.md").read_text()
    # with --reference the log is evaluated against the file the batch skipped
    recs = run_batch(str(d), tmp_path / "o2", pipelines=PIPES, warmup=10.0, reference="")
    assert recs[0]["reference"] == str(d / "a.ref.csv")


def test_a_folder_of_references_only_names_them(tmp_path):
    (tmp_path / "x.ref.csv").write_text("t,y_tcp\n0,1\n")
    with pytest.raises(UsageError, match=r"no logs .* found \(only 1 reference file\(s\), e\.g\. "
                                          r".*x\.ref\.csv, which are read with --reference"):
        find_logs(str(tmp_path))
    with pytest.raises(UsageError, match="reference file"):
        find_logs(str(tmp_path / "x.ref.csv"))


def test_a_log_without_a_boom_file_is_judged_as_by_run(tmp_path, capsys):
    """Without --boom the sensor check has only the default boom's geometry, so its whole-boom
    finding (here the seg3 gyro's sign flipped) is a warning (docs/sensor-check.md): `run`
    estimates the log, and so do `batch` and `regress` (the same run_log), naming the finding."""
    repo = Path(__file__).resolve().parents[2]
    d = tmp_path / "logs"
    d.mkdir()
    text = (repo / "sample_logs" / "pose1.csv").read_text().splitlines()
    head = text[0].split(",")
    k = head.index("imu3_omega")
    rows = [r.split(",") for r in text[1:]]
    for r in rows:
        r[k] = repr(-float(r[k]))
    (d / "seg3.csv").write_text("\n".join([text[0]] + [",".join(r) for r in rows]) + "\n")
    assert main(["run", str(d / "seg3.csv"), "--out", str(tmp_path / "run"), "-q",
                 "--pipelines", "accel,observer"]) == 0
    assert "IMU seg3" in capsys.readouterr().err
    recs = run_batch(str(d), tmp_path / "out", pipelines=["accel", "observer"])
    assert recs[0]["status"] == "ok", recs[0]["error"]
    assert any("IMU seg3" in w and "default boom" in w for w in recs[0]["warnings"])
    run_m = json.loads((tmp_path / "run" / "metrics.json").read_text())
    batch_m = json.loads((tmp_path / "out" / "runs" / "seg3" / "metrics.json").read_text())
    assert batch_m["pipelines"] == run_m["pipelines"]
    from tcpest.workflows.regress import regress  # and regress measures it the same way
    summary = regress([d / "seg3.csv"], tmp_path / "base.json", update=True,
                      pipelines=["accel", "observer"])
    assert summary["exit_code"] == 0 and summary["logs"][0]["status"] == "new"
