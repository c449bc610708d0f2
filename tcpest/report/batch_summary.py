"""The ``tcpest batch`` summary: summary.html (self-contained) and summary.md + summary_figures/
across the logs of a batch, from the batch records and the run folders."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from tcpest.evaluate.compare import reference_differences, run_errors
from tcpest.io.atomic import atomic_dir, write_text_atomic
from tcpest.report import figures as F
from tcpest.report.document import Document, Figure, Table
from tcpest.report.html import render_html
from tcpest.report.markdown import render_markdown
from tcpest.runfolder import load_run_folder

SUMMARY_STATS = ("rmse", "dyn_rmse", "max_abs", "p95_abs", "bias")


def _errors_of(run_dir: Path) -> tuple[dict[str, np.ndarray], str]:
    """Per pipeline the TCP height error (or difference to the reference without truth)."""
    loaded = load_run_folder(run_dir)
    errs = run_errors(loaded)
    if errs:
        return errs, "error"
    diffs, ref = reference_differences(loaded)
    return diffs, f"difference to {ref}"


def write_summary(out: Path, recs: list[dict], force: bool = True) -> dict:
    """summary.html (self-contained) and summary.md + summary_figures/ across the logs."""
    ok = [r for r in recs if r["status"] == "ok"]
    bad = [r for r in recs if r["status"] != "ok"]
    doc = Document(title=f"tcpest batch summary: {len(recs)} logs",
                   subtitle=f"{len(ok)} processed, {len(bad)} failed")
    s = doc.section("logs", "Logs")
    s.add(Table(["log", "status", "run folder", "duration / s", "truth", "report", "error"],
                [[Path(r["log"]).name, r["status"], r.get("run_dir") or "",
                  f"{r['duration_s']:.1f}" if "duration_s" in r else "–",
                  {True: "yes", False: "no"}.get(r.get("has_truth"), "–"),
                  r.get("report", "–"), r.get("error") or ""] for r in recs],
                [["", "red" if r["status"] != "ok" else "green"] + [""] * 5 for r in recs]))
    if bad:
        s.add(f"!{len(bad)} log(s) failed; see the error column (the others were processed).")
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
    err_groups: dict[str, dict[str, np.ndarray]] = {}
    diff_groups: dict[str, dict[str, np.ndarray]] = {}
    refs = set()
    for r in ok:
        try:
            errs, kind = _errors_of(out / r["run_dir"])
        except Exception:  # noqa: BLE001 - a summary must not fail on one odd folder
            continue
        target = err_groups if kind == "error" else diff_groups
        if kind != "error":
            refs.add(kind)
        for p, e in errs.items():
            target.setdefault(p, {})[r["name"]] = e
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
    with atomic_dir(out / "summary_figures", force=True) as tmp:
        for f in doc.figures():
            (tmp / f"{f.id}.png").write_bytes(f.png)
    write_text_atomic(out / "summary.md", render_markdown(doc, "summary_figures"), force=force)
    write_text_atomic(out / "summary.html", render_html(doc), force=force)
    return {"html": out / "summary.html", "md": out / "summary.md"}
