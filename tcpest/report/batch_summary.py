"""The summary pages of ``tcpest batch``: summary.html (self-contained), summary.md + figures.

:func:`write_batch_summary` takes plain data: the batch records (one dict per log, as in
index.ndjson) and the TCP height errors (or differences to a reference pipeline) per pipeline
and log. :func:`write_summary` collects those from the batch's run folders first
(:func:`batch_error_groups`). Results first: a verdict and one row per pipeline across the logs,
then the statistics per log, the box plots and the status of every log.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from tcpest.errors import TcpestError
from tcpest.evaluate.compare import reference_differences, run_errors
from tcpest.evaluate.headline import best_pipelines, headline_text
from tcpest.io.atomic import atomic_dir, write_text_atomic
from tcpest.report import figures as F
from tcpest.report.blocks import cm
from tcpest.report.document import Document, Figure, Table, Verdict
from tcpest.report.html import render_html
from tcpest.report.markdown import render_markdown
from tcpest.report.palette import pipeline_color
from tcpest.report.thresholds import Thresholds, load_thresholds
from tcpest.runfolder import load_run_folder

#: Error statistics per log and pipeline in the summary table (index.ndjson "metrics").
SUMMARY_STATS = ("rmse", "dyn_rmse", "max_abs", "p95_abs", "bias")


def batch_error_groups(out_dir, records: list[dict]) -> tuple[dict, dict, set, float | None]:
    """From the run folders of the processed logs: (error_groups, field_groups, references,
    warm-up) for :func:`write_batch_summary`; the warm-up is the logs' common one (None if they
    differ). A folder that cannot be read is left out of the box plots (its record stays)."""
    errs, diffs, refs, warmups = {}, {}, set(), set()
    for r in records:
        if r.get("status") != "ok" or not r.get("run_dir"):
            continue
        try:
            loaded = load_run_folder(Path(out_dir) / r["run_dir"])
        except TcpestError:
            continue
        warmups.add(loaded.warmup)
        e, _ = run_errors(loaded)  # against the reference at its times, or the truth
        target = errs
        if not e:
            e, ref = reference_differences(loaded)
            target = diffs
            if ref is not None:
                refs.add(f"difference to {ref}")
        for p, v in e.items():
            target.setdefault(p, {})[r["name"]] = v
    return errs, diffs, refs, (warmups.pop() if len(warmups) == 1 else None)


def write_summary(out, recs: list[dict], force: bool = True, *, thresholds=None) -> dict:
    """The summary pages of a finished batch in ``out``, its run folders read for the box plots."""
    errs, diffs, refs, warmup = batch_error_groups(out, recs)
    return write_batch_summary(out, recs, errs, diffs, refs, warmup=warmup, thresholds=thresholds,
                               force=force)


def write_batch_summary(out_dir, records: list[dict], error_groups: dict | None = None,
                        field_groups: dict | None = None, references=(), *, warmup: float | None = None,
                        thresholds=None, force: bool = True) -> dict:
    """Write summary.html, summary.md and summary_figures/ into ``out_dir``.

    ``records``: the batch records in input order; ``error_groups``: {pipeline: {log name: TCP
    height errors after the warm-up}} of the logs with truth; ``field_groups``: the same with the
    differences to the reference pipeline for logs without truth, whose ``references`` (e.g.
    "difference to ekf_rts") name the reference; ``warmup``: the batch's warm-up in s (the window
    of every metrics.json); ``thresholds``: colour bands (a Thresholds, a TOML path or None for
    the defaults). Returns {"html": path, "md": path}.
    """
    out = Path(out_dir)
    th = thresholds if isinstance(thresholds, Thresholds) else load_thresholds(thresholds)
    doc = batch_document(records, error_groups or {}, field_groups or {}, set(references), warmup, th)
    with atomic_dir(out / "summary_figures", force=True) as tmp:
        for f in doc.figures():
            (tmp / f"{f.id}.png").write_bytes(f.png)
    write_text_atomic(out / "summary.md", render_markdown(doc, "summary_figures"), force=force)
    write_text_atomic(out / "summary.html", render_html(doc), force=force)
    return {"html": out / "summary.html", "md": out / "summary.md"}


def batch_document(recs, err_groups, diff_groups, refs, warmup, th: Thresholds) -> Document:
    """The summary document: summary, statistics per log, distributions, logs."""
    ok = [r for r in recs if r["status"] == "ok"]
    bad = [r for r in recs if r["status"] != "ok"]
    doc = Document(title=f"tcpest batch summary: {len(recs)} logs",
                   subtitle=f"{len(ok)} processed, {len(bad)} failed; statistics "
                            + (f"after the {warmup:g} s warm-up" if warmup is not None
                               else "after each log's warm-up (the window of its metrics.json)"))
    _summary_section(doc, ok, bad, th)
    _metrics_section(doc, ok, th)
    _boxes_section(doc, err_groups, diff_groups, refs)
    _logs_section(doc, recs, bad)
    return doc


def pipeline_medians(ok: list[dict]) -> dict[str, dict]:
    """Per pipeline across the logs with truth: number of logs, the median of each statistic
    (of |bias| for bias) and the worst rmse as (value, log name)."""
    per: dict[str, dict[str, list]] = {}
    for r in ok:
        for p, m in (r.get("metrics") or {}).items():
            d = per.setdefault(p, {k: [] for k in SUMMARY_STATS} | {"worst": []})
            for k in SUMMARY_STATS:
                if m.get(k) is not None:
                    d[k].append(abs(m[k]) if k == "bias" else m[k])
            if m.get("rmse") is not None:
                d["worst"].append((m["rmse"], Path(r["log"]).name))
    return {p: {"logs": len(d["worst"]), **{k: float(np.median(v)) if v else None for k, v in d.items()
                                            if k != "worst"},
                "worst": max(d["worst"]) if d["worst"] else None} for p, d in per.items()}


def _summary_section(doc, ok, bad, th: Thresholds) -> None:
    s = doc.section("summary", "1 Summary")
    med = pipeline_medians(ok)
    n_truth = sum(1 for r in ok if r.get("metrics"))
    text = f"{len(ok)} of {len(ok) + len(bad)} logs processed"
    text += f" ({len(bad)} failed: {', '.join(Path(r['log']).name for r in bad)})" if bad else ""
    ranked = {p: m["rmse"] for p, m in med.items() if m["rmse"] is not None}
    band = ""
    if ranked:
        h = best_pipelines(ranked)
        band = th.band("rmse", h.best.value) or ""
        what = "with truth or a reference" if any(r.get("reference") for r in ok) else "with truth"
        note = lambda v: f"{cm(v)} cm" + (f" ({b})" if (b := th.band("rmse", v)) else "")
        text += ". " + headline_text(h, "median TCP height RMSE",
                                     f"over the {n_truth} log(s) {what}", value=note)
    else:
        text += "; no processed log has ground truth or a reference, so there are no error statistics"
    s.add(Verdict(text + ".", "red" if bad else band))
    if ranked:
        s.add(_median_table(med, th))


def _median_table(med: dict, th: Thresholds) -> Table:
    names = [p for p in med if med[p]["rmse"] is not None]
    cols = ("rmse", "dyn_rmse", "max_abs")
    best = {k: min(names, key=lambda p: med[p][k] if med[p][k] is not None else np.inf) for k in cols}
    rows, classes = [], []
    for p in names:
        m = med[p]
        rows.append([p, str(m["logs"])] + [cm(m[k]) for k in cols]
                    + [f"{cm(m['worst'][0])} ({m['worst'][1]})"])
        classes.append(["", ""] + [((th.band(k, m[k]) or "") + (" best" if best[k] == p else "")).strip()
                                   for k in cols] + [th.band("rmse", m["worst"][0]) or ""])
    return Table(["pipeline", "logs", "median rmse / cm", "median dyn_rmse / cm", "median max_abs / cm",
                  "worst rmse / cm (log)"], rows, classes,
                 caption=f"across the logs with ground truth; colour bands ({th.source}) on the medians; "
                         "bold: the best median", colors=[pipeline_color(p) for p in names])


def _metrics_section(doc, ok, th: Thresholds) -> None:
    s = doc.section("metrics", "2 TCP height error per log and pipeline")
    pipes = []
    for r in ok:
        pipes += [p for p in (r.get("pipelines") or []) if p not in pipes]
    rows, classes = [], []
    for r in ok:
        ms = {p: m for p in pipes if (m := (r.get("metrics") or {}).get(p))}
        rmse = {p: m["rmse"] for p, m in ms.items() if m.get("rmse") is not None}
        best = min(rmse, key=rmse.get) if rmse else None
        for p, m in ms.items():
            rows.append([Path(r["log"]).name, p + (" ★" if p == best else "")] + [cm(m.get(k)) for k in SUMMARY_STATS])
            classes.append(["", "best" if p == best else ""] + [th.band(k, m.get(k)) or "" for k in SUMMARY_STATS])
    if rows:
        s.add(Table(["log", "pipeline"] + [f"{k} / cm" for k in SUMMARY_STATS], rows, classes,
                    caption="★ the lowest rmse of each log; colour bands from the thresholds"))
    else:
        s.add("No processed log has ground truth or a reference, so there are no error statistics.")


def _boxes_section(doc, err_groups, diff_groups, refs) -> None:
    s = doc.section("boxes", "3 Distributions per pipeline")
    if err_groups:
        png = F.to_png(F.per_pipeline_boxes(err_groups, "TCP height error / m",
                                            "TCP height error (estimate - truth or reference) per "
                                            "pipeline, one box per log (after the warm-up)"))
        s.add(Figure("fig-batch-box", "TCP height error per pipeline across the logs", png,
                     "one panel per pipeline (in its colour), one box per log with ground truth or a "
                     "reference instrument (its errors at the reference's times)"))
    if diff_groups:
        what = " / ".join(sorted(refs)) or "difference to the reference pipeline"
        png = F.to_png(F.per_pipeline_boxes(diff_groups, "difference / m",
                                            f"Logs without ground truth: TCP height {what}"
                                            " per pipeline, one box per log (after the warm-up)"))
        s.add(Figure("fig-batch-box-field", "Logs without truth: pipelines against the reference", png,
                     f"logs without ground truth: TCP height {what}, one box per log"))
    if not err_groups and not diff_groups:
        s.add("Nothing to plot (no processed logs).")


def _logs_section(doc, recs, bad) -> None:
    s = doc.section("logs", "4 Logs")
    if bad:
        s.add(f"!{len(bad)} log(s) failed; see the error column (the others were processed).")
    no_ref = [r for r in recs if r.get("reference_note")]
    if no_ref:
        s.add(f"!{len(no_ref)} log(s) have no reference file and were evaluated without one: "
              + ", ".join(Path(r["log"]).name for r in no_ref) + ".")
    s.add(Table(["log", "status", "run folder", "duration / s", "truth", "reference", "report",
                 "error"],
                [[Path(r["log"]).name, r["status"], r.get("run_dir") or "",
                  f"{r['duration_s']:.1f}" if "duration_s" in r else "–",
                  {True: "yes", False: "no"}.get(r.get("has_truth"), "–"), _reference_cell(r),
                  r.get("report", "–"), r.get("error") or ""] for r in recs],
                [["", "red" if r["status"] != "ok" else "green"] + [""] * 6 for r in recs]))


def _reference_cell(r: dict) -> str:
    """The reference column of a log: its file and offset, "none found", or "–"."""
    if r.get("reference"):
        off = r.get("time_offset_s")
        return Path(r["reference"]).name + (f" ({off:+.3f} s)" if isinstance(off, float) else "")
    return "none found" if r.get("reference_note") else "–"
