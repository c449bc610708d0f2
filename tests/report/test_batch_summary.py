"""The batch summary pages from plain records and error arrays (no run folders needed)."""
from __future__ import annotations

import re

import numpy as np
import pytest

from html_parse import decode_data_uri, parse, png_size
from tcpest.report.batch_summary import SUMMARY_STATS, write_batch_summary


def _records():
    ok_truth = {"log": "/logs/a_truth.csv", "name": "a_truth", "run_dir": "runs/a_truth", "status": "ok",
                "error": None, "duration_s": 30.0, "has_truth": True, "pipelines": ["accel", "observer"],
                "metrics": {"accel": {"rmse": 0.1234, "dyn_rmse": 0.1, "max_abs": 0.4, "p95_abs": 0.3,
                                      "bias": -0.02},
                            "observer": {"rmse": 0.0151, "dyn_rmse": 0.009, "max_abs": 0.05,
                                         "p95_abs": 0.03, "bias": None}}}
    ok_field = {"log": "/logs/b_field.mcap", "name": "b_field", "run_dir": "runs/b_field", "status": "ok",
                "error": None, "duration_s": 30.0, "has_truth": False, "pipelines": ["accel", "observer"],
                "metrics": None}
    bad = {"log": "/logs/c_broken.csv", "name": "c_broken", "run_dir": None, "status": "error",
           "error": "InputError: c_broken.csv: line 3 has 3 fields"}
    return [ok_truth, ok_field, bad]


def _groups():
    rng = np.random.default_rng(1)
    err = {"accel": {"a_truth": rng.normal(0, 0.1, 300)}, "observer": {"a_truth": rng.normal(0, 0.02, 300)}}
    diff = {"accel": {"b_field": rng.normal(0, 0.05, 300)}}
    return err, diff


def test_summary_lists_every_log_and_the_metrics(tmp_path):
    err, diff = _groups()
    out = write_batch_summary(tmp_path, _records(), err, diff, {"difference to observer"})
    p = parse(out["html"])
    assert p.sections == ["summary", "metrics", "boxes", "logs"] and not p.external
    logs = next(tb for tb in p.tables if tb[0][0][0] == "log" and tb[0][1][0] == "status")
    status = {r[0][0]: r[1] for r in logs[1:]}
    assert status == {"a_truth.csv": ("ok", "green"), "b_field.mcap": ("ok", "green"),
                      "c_broken.csv": ("error", "red")}
    assert "InputError: c_broken.csv: line 3 has 3 fields" in " ".join(p.text)
    assert "1 log(s) failed" in " ".join(p.text)
    met = next(tb for tb in p.tables if tb[0][0][0] == "log" and tb[0][1][0] == "pipeline")
    assert [c[0] for c in met[0]][2:] == [f"{k} / cm" for k in SUMMARY_STATS]
    rows = {(r[0][0], r[1][0].replace(" ★", "")): r[2:] for r in met[1:]}
    assert set(rows) == {("a_truth.csv", "accel"), ("a_truth.csv", "observer")}  # b_field: no truth
    assert [c[0] for c in rows[("a_truth.csv", "accel")]] == ["12.34", "10.00", "40.00", "30.00", "-2.00"]
    assert rows[("a_truth.csv", "observer")][-1][0] == "–"
    # default bands: rmse 0.1234 m orange (0.05 < v <= 0.15), observer's 1.51 cm green
    assert "orange" in rows[("a_truth.csv", "accel")][0][1].split()
    assert "green" in rows[("a_truth.csv", "observer")][0][1].split()
    assert [r[1][0] for r in met[1:]] == ["accel", "observer ★"]  # lowest rmse of the log


def test_box_plots_are_embedded_and_written_for_the_markdown(tmp_path):
    err, diff = _groups()
    out = write_batch_summary(tmp_path, _records(), err, diff, {"difference to observer"})
    p = parse(out["html"])
    assert set(p.figures) == {"fig-batch-box", "fig-batch-box-field"}
    md = out["md"].read_text()
    refs = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", md)
    assert sorted(refs) == ["summary_figures/fig-batch-box-field.png", "summary_figures/fig-batch-box.png"]
    for r in refs:
        data = (tmp_path / r).read_bytes()
        assert data == decode_data_uri(p.figures[r.split("/")[1][:-4]])  # the same PNG in both
        w, h = png_size(data)
        assert w > 500 and h > 200
    assert "TCP height difference to observer, one box per log" in " ".join(p.text)  # the reference named


def test_nothing_processed(tmp_path):
    out = write_batch_summary(tmp_path, [_records()[2]])
    text = " ".join(parse(out["html"]).text)
    assert "No processed log has ground truth" in text and "Nothing to plot" in text
    assert not list((tmp_path / "summary_figures").glob("*.png"))


def test_existing_summary_needs_force(tmp_path):
    from tcpest.errors import OutputExistsError
    write_batch_summary(tmp_path, _records())
    with pytest.raises(OutputExistsError):
        write_batch_summary(tmp_path, _records(), force=False)


def _truth_record(name, rmse: dict):
    return {"log": f"/logs/{name}.csv", "name": name, "run_dir": f"runs/{name}", "status": "ok", "error": None,
            "duration_s": 10.0, "has_truth": True, "pipelines": list(rmse),
            "metrics": {p: {"rmse": v, "dyn_rmse": v / 2, "max_abs": 3 * v, "p95_abs": 2 * v, "bias": -v / 4}
                        for p, v in rmse.items()}}


def test_summary_first_a_verdict_and_the_medians_across_logs(tmp_path):
    recs = [_truth_record("a", {"observer": 0.010, "cf": 0.20, "ekf_rts": 0.005}),
            _truth_record("b", {"observer": 0.030, "cf": 0.04, "ekf_rts": 0.012}),
            _truth_record("c", {"observer": 0.020, "cf": 0.06, "ekf_rts": 0.030}), _records()[2]]
    out = write_batch_summary(tmp_path, recs, warmup=15.0)
    p = parse(out["html"])
    text = " ".join(p.text)
    html = out["html"].read_text()
    assert html.index('<section id="summary">') < html.index('<section id="logs">')
    verdict = next(x for x in p.text if x.startswith("3 of 4 logs processed"))
    assert "(1 failed: c_broken.csv)" in verdict
    # the best causal and the best offline pipeline by their medians (observer 2.00, ekf_rts 1.20)
    assert verdict.endswith("best causal: observer, median TCP height RMSE 2.00 cm (green) over the "
                            "3 log(s) with truth; best offline: ekf_rts 1.20 cm (green).")
    assert 'class="verdict red"' in html  # a failed log colours the verdict
    md = out["md"].read_text().splitlines()
    line = next(ln for ln in md if ln.startswith("**Verdict"))
    assert line.startswith("**Verdict (red):** 3 of 4 logs processed") and line.endswith("(green).")
    assert not re.search(r"[\U0001F300-\U0001FAFF]", line)  # words, not an emoji
    med = p.tables[0]
    assert [c[0] for c in med[0]] == ["pipeline", "logs", "median rmse / cm", "median dyn_rmse / cm",
                                      "median max_abs / cm", "worst rmse / cm (log)"]
    rows = {r[0][0]: [c[0] for c in r] for r in med[1:]}
    assert rows["observer"][1:] == ["3", "2.00", "1.00", "6.00", "3.00 (b.csv)"]
    assert rows["cf"][1:] == ["3", "6.00", "3.00", "18.00", "20.00 (a.csv)"]
    assert rows["ekf_rts"][1:] == ["3", "1.20", "0.60", "3.60", "3.00 (c.csv)"]
    assert "after the 15 s warm-up" in text


def test_the_run_folders_give_the_errors_and_the_reference_differences(tmp_path):
    """batch_error_groups reads each processed log's run folder: errors against the truth, else
    differences to the reference pipeline, and the common warm-up; write_summary draws them."""
    from report_fixtures import make_run, write_pumping_log
    from tcpest.evaluate.compare import reference_differences, run_errors
    from tcpest.report.batch_summary import batch_error_groups, write_summary
    from tcpest.runfolder import load_run_folder
    pipes = ("accel", "observer", "cf3")
    for name, truth in (("a", True), ("b", False)):
        make_run(write_pumping_log(tmp_path / f"{name}.csv", T=30.0, fs=25.0, truth=truth, seed=2),
                 tmp_path / "runs" / name, pipes, warmup=8.0)
    recs = [{"log": f"{n}.csv", "name": n, "run_dir": f"runs/{n}", "status": "ok", "pipelines": list(pipes),
             "metrics": None} for n in ("a", "b")] + [_records()[2]]
    errs, diffs, refs, warmup = batch_error_groups(tmp_path, recs)
    want_e, note = run_errors(load_run_folder(tmp_path / "runs" / "a"))
    assert note == ""
    want_d, ref = reference_differences(load_run_folder(tmp_path / "runs" / "b"))
    assert ref == "cf3" and refs == {"difference to cf3"} and warmup == 8.0
    assert set(errs) == set(pipes) and set(diffs) == {"accel", "observer"}
    for p in pipes:
        assert list(errs[p]) == ["a"] and np.array_equal(errs[p]["a"], want_e[p])
    for p in diffs:
        assert list(diffs[p]) == ["b"] and np.array_equal(diffs[p]["b"], want_d[p])
    p = parse(write_summary(tmp_path, recs)["html"])
    assert set(p.figures) == {"fig-batch-box", "fig-batch-box-field"}
    assert "after the 8 s warm-up" in " ".join(p.text)
