"""The HTML page of ``tcpest compare``: summary first, then every metric, the error box plot, the runs.

Takes plain data: the comparison dict of :func:`tcpest.evaluate.compare.compare_runs` and the
TCP height errors per pipeline and run; never reads a run folder. When the comparison carries a
``"summary"`` ({"stats": [...], "units": "m", "rows": [{"pipeline", "run", "kind", <stat>: v,
"best": {<stat>: bool}}]}) its table comes first, best values marked.
"""
from __future__ import annotations

import math

import numpy as np

from tcpest.evaluate.compare import table_rows
from tcpest.report import figures as F
from tcpest.report.document import Document, Figure, Table
from tcpest.report.html import render_html
from tcpest.report.palette import pipeline_color

#: Full metric tables longer than this are folded (one click opens them).
FOLD_ROWS = 30


def group_errors(labels: list[str], errors_per_run: list[dict[str, np.ndarray]]) -> dict:
    """{pipeline: {run label: errors}} from one {pipeline: errors} dict per run (in run order)."""
    groups: dict[str, dict[str, np.ndarray]] = {}
    for lab, errs in zip(labels, errors_per_run):
        for p, e in errs.items():
            groups.setdefault(p, {})[lab] = e
    return groups


def errors_box_png(error_groups: dict, dpi: int = F.DPI) -> bytes | None:
    """Box plot of the TCP height errors, one panel per pipeline, one box per run (None if empty)."""
    if not error_groups:
        return None
    fig = F.per_pipeline_boxes(error_groups, "TCP height error / m",
                               "TCP height error per pipeline and run (after each run's warm-up)")
    return F.to_png(fig, dpi)


def compare_html(cmp: dict, error_groups: dict | None = None, *, box_png: bytes | None = None) -> str:
    """A self-contained HTML page: summary (when present), every metric, error box plot, runs.

    ``error_groups``: {pipeline: {run label: TCP height errors after the run's warm-up}} (see
    :func:`group_errors`); ``box_png``: the already drawn :func:`errors_box_png` of them, so a
    caller that also writes the PNG draws it once.
    """
    if box_png is None and error_groups:
        box_png = errors_box_png(error_groups)
    doc = Document(title="tcpest compare: " + " vs ".join(cmp["runs"]),
                   subtitle=f"differences and ratios against {cmp['runs'][0]}; {_window_text(cmp)}")
    if cmp.get("summary"):
        doc.section("summary", "Summary").add(summary_table(cmp["summary"]))
    head, rows = table_rows(cmp)
    doc.section("metrics", "Metrics side by side").add(Table(head, rows, collapsed=len(rows) > FOLD_ROWS))
    _errors_section(doc, cmp, box_png)
    s = doc.section("runs", "Runs")
    s.add(Table(["run", "folder", "metrics"], [[r, p, k] for r, p, k in zip(cmp["runs"], cmp["paths"], cmp["kinds"])]))
    return render_html(doc)


def _window_text(cmp: dict) -> str:
    w = cmp.get("warmups")
    if isinstance(w, list) and w and all(isinstance(x, (int, float)) for x in w):
        return "statistics after each run's warm-up (" + ", ".join(f"{x:g} s" for x in w) + ")"
    return "statistics after each run's warm-up (the window of its metrics.json)"


def summary_table(summary: dict) -> Table:
    """The comparison's summary rows: pipeline, run, kind and each statistic, best ones ★ and bold."""
    stats = list(summary.get("stats") or [])
    to_cm = summary.get("units", "m") == "m"
    unit = "cm" if to_cm else summary.get("units", "")
    rows, classes, colors = [], [], []
    for r in summary.get("rows") or []:
        best = r.get("best") or {}
        cells = [_value(r.get(s), to_cm) + (" ★" if best.get(s) else "") for s in stats]
        rows.append([str(r.get("pipeline", "")), str(r.get("run", "")), str(r.get("kind", ""))] + cells)
        classes.append(["", "", ""] + ["best" if best.get(s) else "" for s in stats])
        colors.append(pipeline_color(str(r.get("pipeline", ""))))
    return Table(["pipeline", "run", "kind"] + [f"{s} / {unit}" if unit else s for s in stats], rows, classes,
                 caption="TCP height error statistics per pipeline and run (truth runs) or field "
                         "statistics (runs without truth); ★ and bold: the best value of a pipeline "
                         "across the runs", colors=colors)


def _value(v, to_cm: bool) -> str:
    if v is None or not isinstance(v, (int, float)) or not math.isfinite(v):
        return "–"
    return f"{100 * v:.2f}" if to_cm else f"{v:.4g}"


def _errors_section(doc, cmp, box_png) -> None:
    s = doc.section("errors", "Error distributions")
    if box_png:
        s.add(Figure("fig-compare-box", "TCP height error per pipeline and run", box_png,
                     "one panel per pipeline (in its colour), one box per run: quartiles, whiskers 1.5 IQR"))
    elif len(cmp.get("metrics_only", [])) == len(cmp["runs"]):
        s.add("No run folder holds estimates.csv (metrics only), so there is no error box plot.")
    else:
        s.add("No run has ground truth, so there are no errors to plot.")
    for n in cmp.get("notes", []):
        s.add(f"Note: {n}.")
