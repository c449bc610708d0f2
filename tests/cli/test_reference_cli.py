"""`--reference` on run, report, batch and regress: the metrics at the reference's times, the
alignment in metrics.json / run.json / the report, and every bad reference as a one-line exit 2."""
import json
import shutil

import numpy as np
import pandas as pd
import pytest

from tcpest.sim.field import joint_move_log, make_reference
from tcpest.evaluate.compare import run_metrics
from tcpest.io import write_log
from tcpest.io.reference import write_reference
from tcpest.runfolder import load_run_folder
from tcpest_cli.main import main

OFFSET = 2.345
PIPES = "accel_lp,observer,cf3"


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("field")
    log, _ = joint_move_log(100.0, fs=50.0, seed=4)
    write_log(log, d / "moves.csv")
    t, y, x = make_reference(log, rate=20, offset=OFFSET, noise=0.003, dropouts=[(40, 42)],
                             nan_every=61)
    write_reference(d / "moves.ref.csv", t, y, x)
    log.truth = {}
    write_log(log, d / "field.csv")  # the same recording without truth columns
    pump, _ = joint_move_log(60.0, fs=50.0, moves=False, seed=5)
    write_log(pump, d / "pump.csv")
    write_reference(d / "pump.ref.csv", *make_reference(pump, rate=20, offset=1.0, noise=0.003))
    still, _ = joint_move_log(60.0, fs=50.0, moves=False, pumping=False, seed=6)
    write_log(still, d / "still.csv")
    write_reference(d / "still.ref.csv", *make_reference(still, rate=20, offset=1.0, noise=0.003))
    return d


def _run(files, tmp_path, *extra, log="moves.csv", ref="moves.ref.csv"):
    out = tmp_path / "run"
    args = ["run", str(files / log), "--out", str(out), "--pipelines", PIPES, "--kinematics",
            "rigid", "--warmup", "10"]
    if ref is not None:
        args += ["--reference", str(files / ref)]
    return main(args + list(extra)), out


def test_run_against_a_reference(files, tmp_path, capsys):
    rc, out = _run(files, tmp_path, "--report")
    assert rc == 0
    text = capsys.readouterr().out
    assert "reference: " in text and "time offset +2.3" in text and "(auto: peak r = " in text
    m = json.loads((out / "metrics.json").read_text())
    ref = m["reference"]
    assert abs(ref["time_offset_s"] - OFFSET) < 0.010 and ref["method"] == "auto"
    assert ref["drift_ppm"] == 0.0 and ref["sha256"] and ref["skipped"] > 0
    assert ref["samples_used"] == m["evaluation"]["n_samples"] < ref["samples_read"]
    assert m["evaluation"]["against"] == "reference"
    assert set(m["pipelines"]) == set(PIPES.split(","))
    assert {"y_tcp", "x_tcp"} <= set(m["pipelines"]["observer"])
    # the log's own truth columns are kept beside, and agree to within the reference's noise
    tc = m["truth_columns"]["pipelines"]["cf3"]["y_tcp"]["rmse"]
    assert m["pipelines"]["cf3"]["y_tcp"]["rmse"] == pytest.approx(tc, rel=0.1)
    run = json.loads((out / "run.json").read_text())
    assert run["has_reference"] and run["has_truth"]
    assert run["reference"]["time_offset_s"] == ref["time_offset_s"]
    assert run_metrics(load_run_folder(out))[1] == "reference"
    # the report: alignment and reference-time error figures
    md = (out / "report.md").read_text()
    assert "against the reference instrument" in md
    assert "### Reference instrument and clock alignment" in md
    for fig in ("fig-alignment", "fig-error-time", "fig-error-box", "fig-reference-intervals"):
        assert (out / "figures" / f"{fig}.png").is_file(), fig
    assert "at its " in md and "sample times" in md


def test_report_rereads_the_reference_and_survives_its_loss(files, tmp_path, capsys):
    ref = tmp_path / "copy.ref.csv"
    shutil.copy(files / "moves.ref.csv", ref)
    rc, out = _run(files, tmp_path, ref=None)  # run first, then the reference by path
    assert rc == 0
    out2 = tmp_path / "run2"
    assert main(["run", str(files / "moves.csv"), "--out", str(out2), "--pipelines", PIPES,
                 "--warmup", "10", "--reference", str(ref), "-q"]) == 0
    assert main(["report", str(out2)]) == 0
    assert (out2 / "figures" / "fig-alignment.png").is_file()
    assert (out2 / "figures" / "fig-error-time.png").is_file()
    ref.unlink()
    assert main(["report", str(out2), "--force"]) == 0
    md = (out2 / "report.md").read_text()
    assert "reference file is not found" in md
    assert (out2 / "figures" / "fig-alignment.png").is_file()  # from metrics.json


def test_given_offset_and_a_field_log(files, tmp_path, capsys):
    rc, out = _run(files, tmp_path, "--time-offset", str(OFFSET), log="field.csv")
    assert rc == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["reference"]["method"] == "given" and m["reference"]["time_offset_s"] == OFFSET
    assert abs(m["reference"]["quality"]["check"]["auto_offset_s"] - OFFSET) < 0.010
    assert "truth_columns" not in m
    assert not json.loads((out / "run.json").read_text())["has_truth"]


def test_a_given_offset_of_the_wrong_sign_warns_with_both_offsets(files, tmp_path, capsys):
    rc, out = _run(files, tmp_path, "--time-offset", str(-OFFSET))
    assert rc == 0
    err = [ln for ln in capsys.readouterr().err.splitlines() if "time-offset" in ln]
    found = json.loads((out / "metrics.json").read_text())["reference"]["quality"]["check"]
    assert abs(found["auto_offset_s"] - OFFSET) < 0.010
    assert err == [f"tcpest: warning: {files / 'moves.ref.csv'}: given --time-offset "
                   f"{-OFFSET:+.3f} s, the correlation finds {found['auto_offset_s']:+.3f} s "
                   f"(t_log = t_ref + offset; r = {found['peak_corr']:.3f} there, "
                   f"{found['given_corr']:.3f} at the given one): the opposite sign (a reference "
                   "clock ahead of the log's has a negative offset); the given offset is used: "
                   "check it, or use --time-offset auto"]


def test_a_given_offset_that_leaves_little_overlap_warns_with_the_coverage(files, tmp_path,
                                                                           capsys):
    """--time-offset -60 on a 100 s log whose reference runs 2.3 s behind: the statistics come
    from the last 40 s of the log only; the coverage is in metrics.json and in a warning."""
    rc, out = _run(files, tmp_path, "--time-offset", "-60")
    assert rc == 0
    err = capsys.readouterr().err
    ref = json.loads((out / "metrics.json").read_text())["reference"]
    log_end = float(pd.read_csv(files / "moves.csv", usecols=["t"])["t"].iloc[-1])
    t_ref = pd.read_csv(files / "moves.ref.csv")["t"].to_numpy() - 60.0
    expected = (t_ref.max() - 10.0) / (log_end - 10.0)  # the reference's end, after the warm-up
    assert ref["coverage"] == pytest.approx(expected, abs=0.01) and ref["coverage"] < 0.5
    assert ref["evaluated_log_s"] == pytest.approx(log_end - 10.0)
    assert "given --time-offset -60.000 s, the correlation finds +2.3" in err
    assert (f"{files / 'moves.ref.csv'}: the reference covers {100 * ref['coverage']:.0f} % of "
            f"the log after the 10 s warm-up ({ref['samples_used']} of {ref['samples_read']} "
            "reference samples used, with time offset -60 s (given))") in err
    assert err.count("the reference covers") == 1


def _bad(files, tmp_path, capsys, *extra, **kw):
    rc, _ = _run(files, tmp_path, *extra, **kw)
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    last = err[-1]
    assert last.startswith("tcpest: error: ") or last.startswith("tcpest run: error: ")
    return last


def _variant(files, tmp_path, name, fn):
    df = pd.read_csv(files / "moves.ref.csv")
    fn(df)
    p = tmp_path / name
    df.to_csv(p, index=False)
    return p


def test_reference_without_overlap(files, tmp_path, capsys):
    p = _variant(files, tmp_path, "late.ref.csv", lambda df: df.__setitem__("t", df["t"] + 500))
    msg = _bad(files, tmp_path, capsys, ref=p)
    assert f"{p}: no overlap with the log" in msg and "--time-offset" in msg
    msg = _bad(files, tmp_path, capsys, "--time-offset", "0", ref=p)
    assert f"{p}: no overlap with the log: with time offset 0 s (given)" in msg


@pytest.mark.parametrize("name, fn, words", [
    ("mm.ref.csv", lambda df: df.__setitem__("y_tcp", df["y_tcp"] * 1000), "(millimetres?)"),
    ("ms.ref.csv", lambda df: df.__setitem__("t", df["t"] * 1000), "look like milliseconds"),
    ("back.ref.csv", lambda df: df.__setitem__("t", df["t"].where(df.index != 100, 0.0)),
     "reference time not increasing at data row 101"),
])
def test_bad_reference_files(files, tmp_path, capsys, name, fn, words):
    p = _variant(files, tmp_path, name, fn)
    msg = _bad(files, tmp_path, capsys, ref=p)
    assert msg.startswith(f"tcpest: error: {p}: ") and words in msg


def _cut(files, tmp_path, name, edit):
    """moves.ref.csv with its lines edited by ``edit(lines) -> text``."""
    p = tmp_path / name
    p.write_text(edit((files / "moves.ref.csv").read_text().splitlines()))
    return p


def test_a_reference_cut_in_its_last_row_warns_and_ignores_it(files, tmp_path, capsys):
    """A reference whose last line lost its end (``85.58,3.``) was evaluated with y = 3 m."""
    lines = (files / "moves.ref.csv").read_text().splitlines()
    cut = lines[-1][:lines[-1].index(",") + 3]  # t, then the first two characters of y
    p = _cut(files, tmp_path, "cut.ref.csv", lambda ls: "\n".join(ls[:-1] + [cut]))
    rc, out = _run(files, tmp_path, ref=p)
    assert rc == 0
    err = capsys.readouterr().err
    assert f"tcpest: warning: {p}: last line is incomplete (no newline): ignored" in err
    ref = json.loads((out / "metrics.json").read_text())["reference"]
    assert ref["rows"] == len(lines) - 2  # the header and the cut line are no rows
    assert any("last line is incomplete" in w for w in ref["warnings"])


def test_a_reference_row_with_a_missing_cell_is_refused(files, tmp_path, capsys):
    def drop_x(ls):
        ls[200] = ls[200][:ls[200].rindex(",")]
        return "\n".join(ls) + "\n"
    p = _cut(files, tmp_path, "ragged.ref.csv", drop_x)
    msg = _bad(files, tmp_path, capsys, ref=p)
    assert msg.startswith(f"tcpest: error: {p}: line 201 has 2 fields, the header has 3;")


def test_flat_and_ambiguous_references_suggest_a_time_offset(files, tmp_path, capsys):
    msg = _bad(files, tmp_path, capsys, log="still.csv", ref="still.ref.csv")
    assert "cannot align" in msg and "too flat" in msg and "pass --time-offset" in msg
    msg = _bad(files, tmp_path, capsys, log="pump.csv", ref="pump.ref.csv")
    assert "cannot align" in msg and "no unique peak" in msg and "pass --time-offset" in msg
    # with the offset given, the periodic reference is evaluated
    rc, out = _run(files, tmp_path, "--time-offset", "1.0", log="pump.csv", ref="pump.ref.csv")
    assert rc == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["reference"]["method"] == "given"
    # ... and says that the correlation could not confirm the offset, and why
    note = (f"{files / 'pump.ref.csv'}: the given --time-offset +1.000 s is used unchecked: the "
            "correlation cannot confirm it (cannot align: ")
    assert any(n.startswith(note) for n in m["notes"])
    assert f"note: {note}" in capsys.readouterr().out


@pytest.mark.parametrize("args, words", [
    (["--time-offset", "abc"], "argument --time-offset: 'abc' is neither 'auto' nor a number"),
    (["--max-offset", "-3"], "argument --max-offset: '-3' is not a number of seconds > 0"),
])
def test_bad_alignment_options(files, tmp_path, capsys, args, words):
    with pytest.raises(SystemExit) as exc:  # argparse's usage error: one line, exit 2
        _run(files, tmp_path, *args)
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("tcpest run: error: ") and words in err[0]


def test_time_offset_needs_a_reference(files, tmp_path, capsys):
    assert "--time-offset needs --reference" in _bad(files, tmp_path, capsys, "--time-offset",
                                                     "1", ref=None)


# ----------------------------------------------------------------------------------- batch
@pytest.fixture(scope="module")
def batch_dir(files, tmp_path_factory):
    d = tmp_path_factory.mktemp("batch") / "logs"
    d.mkdir()
    for name in ("moves.csv", "moves.ref.csv", "field.csv"):
        shutil.copy(files / name, d / name)
    return d


def test_batch_with_references_beside_some_logs(batch_dir, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["batch", str(batch_dir), "--out", str(out), "--jobs", "1", "--pipelines", PIPES,
                 "--warmup", "10", "--reference"]) == 0
    text = capsys.readouterr().out
    index = list(map(json.loads, (out / "index.ndjson").read_text().splitlines()))
    recs = {r["name"]: r for r in index if r["status"] != "skipped"}
    assert set(recs) == {"moves", "field"}  # moves.ref.csv is not a log: listed as skipped
    assert [r["log"] for r in index if r["status"] == "skipped"] == [str(batch_dir / "moves.ref.csv")]
    assert recs["moves"]["reference"].endswith("moves.ref.csv")
    assert abs(recs["moves"]["time_offset_s"] - OFFSET) < 0.010
    assert recs["field"]["reference"] is None
    assert "no reference file" in recs["field"]["reference_note"]
    assert "references: 1 of 2 logs" in text and "evaluated without a reference" in text
    md = (out / "summary.md").read_text()
    assert "1 log(s) have no reference file and were evaluated without one: field.csv" in md
    assert "moves.ref.csv (+2.3" in md
    m = json.loads((out / "runs" / "moves" / "metrics.json").read_text())
    assert m["evaluation"]["against"] == "reference"


def test_batch_with_a_reference_folder(batch_dir, tmp_path):
    refs = tmp_path / "refs"
    refs.mkdir()
    shutil.copy(batch_dir / "moves.ref.csv", refs / "field.ref.csv")  # field.csv is moves.csv
    out = tmp_path / "out"
    assert main(["batch", str(batch_dir), "--out", str(out), "--jobs", "1", "--pipelines", PIPES,
                 "--warmup", "10", "-q", "--reference", str(refs)]) == 0
    recs = {r["name"]: r for r in map(json.loads, (out / "index.ndjson").read_text().splitlines())}
    assert recs["field"]["reference"] == str(refs / "field.ref.csv")
    assert recs["moves"]["reference"] is None  # not in the folder


# --------------------------------------------------------------------------------- regress
def test_regress_against_references(batch_dir, tmp_path, capsys):
    base = tmp_path / "base.json"
    logs = [str(batch_dir / "moves.csv")]
    common = ["--pipelines", PIPES, "--warmup", "10", "--reference"]
    assert main(["regress", *logs, "--baseline", str(base), "--update-baseline", *common]) == 0
    doc = json.loads(base.read_text())
    entry = doc["logs"]["moves.csv"]
    assert entry["kind"] == "reference" and len(entry["reference"]["sha256"]) == 64
    assert "observer.y_tcp.rmse" in entry["metrics"]
    out = tmp_path / "sum.json"
    assert main(["regress", *logs, "--baseline", str(base), "--json-out", str(out), *common]) == 0
    s = json.loads(out.read_text())
    assert s["logs"][0]["status"] == "ok" and s["logs"][0]["kind"] == "reference"
