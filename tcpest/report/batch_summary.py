"""The summary pages of ``tcpest batch``: summary.html (self-contained), summary.md + figures.

Takes plain data: the batch records (one dict per log, as in index.ndjson) and the TCP height
errors (or differences to a reference pipeline) per pipeline and log; never reads a run folder.
"""
from __future__ import annotations

from pathlib import Path

from tcpest.io.atomic import atomic_dir, write_text_atomic
from tcpest.report import figures as F
from tcpest.report.document import Document, Figure, Table
from tcpest.report.html import render_html
from tcpest.report.markdown import render_markdown

#: Error statistics per log and pipeline in the summary table (index.ndjson "metrics").
SUMMARY_STATS = ("rmse", "dyn_rmse", "max_abs", "p95_abs", "bias")


def write_batch_summary(out_dir, records: list[dict], error_groups: dict | None = None,
                        field_groups: dict | None = None, references=(), force: bool = True) -> dict:
    """Write summary.html, summary.md and summary_figures/ into ``out_dir``.

    ``records``: the batch records in input order; ``error_groups``: {pipeline: {log name: TCP
    height errors after the warm-up}} of the logs with truth; ``field_groups``: the same with the
    differences to the reference pipeline for logs without truth, whose ``references`` (e.g.
    "difference to ekf_rts") name the reference. Returns {"html": path, "md": path}.
    """
    out = Path(out_dir)
    doc = _summary_document(records, error_groups or {}, field_groups or {}, set(references))
    with atomic_dir(out / "summary_figures", force=True) as tmp:
        for f in doc.figures():
            (tmp / f"{f.id}.png").write_bytes(f.png)
    write_text_atomic(out / "summary.md", render_markdown(doc, "summary_figures"), force=force)
    write_text_atomic(out / "summary.html", render_html(doc), force=force)
    return {"html": out / "summary.html", "md": out / "summary.md"}


def _summary_document(recs, err_groups, diff_groups, refs) -> Document:
    ok = [r for r in recs if r["status"] == "ok"]
    bad = [r for r in recs if r["status"] != "ok"]
    doc = Document(title=f"tcpest batch summary: {len(recs)} logs",
                   subtitle=f"{len(ok)} processed, {len(bad)} failed")
    _logs_section(doc, recs, bad)
    _metrics_section(doc, ok)
    _boxes_section(doc, err_groups, diff_groups, refs)
    return doc


def _logs_section(doc, recs, bad) -> None:
    s = doc.section("logs", "Logs")
    s.add(Table(["log", "status", "run folder", "duration / s", "truth", "report", "error"],
                [[Path(r["log"]).name, r["status"], r.get("run_dir") or "",
                  f"{r['duration_s']:.1f}" if "duration_s" in r else "–",
                  {True: "yes", False: "no"}.get(r.get("has_truth"), "–"),
                  r.get("report", "–"), r.get("error") or ""] for r in recs],
                [["", "red" if r["status"] != "ok" else "green"] + [""] * 5 for r in recs]))
    if bad:
        s.add(f"!{len(bad)} log(s) failed; see the error column (the others were processed).")


def _metrics_section(doc, ok) -> None:
    s = doc.section("metrics", "TCP height error per log and pipeline")
    pipes = []
    for r in ok:
        pipes += [p for p in (r.get("pipelines") or []) if p not in pipes]
    rows = []
    for r in ok:
        for p in pipes:
            m = (r.get("metrics") or {}).get(p)
            if m:
                rows.append([Path(r["log"]).name, p] + [("–" if m.get(k) is None else f"{100 * m[k]:.2f}")
                                                         for k in SUMMARY_STATS])
    if rows:
        s.add(Table(["log", "pipeline"] + [f"{k} / cm" for k in SUMMARY_STATS], rows))
    else:
        s.add("No processed log has ground truth, so there are no error statistics.")


def _boxes_section(doc, err_groups, diff_groups, refs) -> None:
    s = doc.section("boxes", "Distributions per pipeline")
    if err_groups:
        png = F.to_png(F.per_pipeline_boxes(err_groups, "TCP height error in m",
                                            "TCP height error (estimate - truth) per pipeline, one box "
                                            "per log with ground truth (after the warm-up)"))
        s.add(Figure("fig-batch-box", "TCP height error per pipeline across the logs", png))
    if diff_groups:
        png = F.to_png(F.per_pipeline_boxes(diff_groups, "difference in m",
                                            f"Logs without ground truth: TCP height {' / '.join(sorted(refs))}"
                                            " per pipeline, one box per log (after the warm-up)"))
        s.add(Figure("fig-batch-box-field", "Logs without truth: pipelines against the reference", png))
    if not err_groups and not diff_groups:
        s.add("Nothing to plot (no processed logs).")
