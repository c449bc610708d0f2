"""The HTML page of ``tcpest compare``: the runs, the error box plot, the metrics side by side.

Takes plain data: the comparison dict of :func:`tcpest.evaluate.compare.compare_runs` and the
TCP height errors per pipeline and run; never reads a run folder.
"""
from __future__ import annotations

import numpy as np

from tcpest.evaluate.compare import table_rows
from tcpest.report import figures as F
from tcpest.report.document import Document, Figure, Table
from tcpest.report.html import render_html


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
    fig = F.per_pipeline_boxes(error_groups, "TCP height error in m",
                               "TCP height error per pipeline and run (after the warm-up)")
    return F.to_png(fig, dpi)


def compare_html(cmp: dict, error_groups: dict | None = None, *, box_png: bytes | None = None) -> str:
    """A self-contained HTML page: the runs, the error box plot and the metrics table.

    ``error_groups``: {pipeline: {run label: TCP height errors after the warm-up}} (see
    :func:`group_errors`); ``box_png``: the already drawn :func:`errors_box_png` of them, so a
    caller that also writes the PNG draws it once.
    """
    if box_png is None and error_groups:
        box_png = errors_box_png(error_groups)
    doc = Document(title="tcpest compare: " + " vs ".join(cmp["runs"]),
                   subtitle=f"differences and ratios against {cmp['runs'][0]}")
    s = doc.section("runs", "Runs")
    s.add(Table(["run", "folder", "metrics"], [[r, p, k] for r, p, k in zip(cmp["runs"], cmp["paths"], cmp["kinds"])]))
    s = doc.section("errors", "Error distributions")
    if box_png:
        s.add(Figure("fig-compare-box", "TCP height error per pipeline and run", box_png))
    elif len(cmp.get("metrics_only", [])) == len(cmp["runs"]):
        s.add("No run folder holds estimates.csv (metrics only), so there is no error box plot.")
    else:
        s.add("No run has ground truth, so there are no errors to plot.")
    for n in cmp.get("notes", []):
        s.add(f"Note: {n}.")
    head, rows = table_rows(cmp)
    doc.section("metrics", "Metrics side by side").add(Table(head, rows))
    return render_html(doc)
