"""The ``tcpest compare`` page: a self-contained HTML page of a comparison (summary, error box
plot, every metric side by side), from the comparison data of :mod:`tcpest.evaluate.compare`."""
from __future__ import annotations

import numpy as np

from tcpest.evaluate.compare import summary_rows, table_rows
from tcpest.report import figures as F
from tcpest.report.document import Document, Figure, Table
from tcpest.report.html import render_html


def boxplot_png(groups: dict[str, dict[str, np.ndarray]]) -> bytes | None:
    """Box plot of the TCP height errors {pipeline: {run: errors}} (None without errors)."""
    if not groups:
        return None
    fig = F.per_pipeline_boxes(groups, "TCP height error in m",
                               "TCP height error per pipeline and run (after the warm-up)")
    return F.to_png(fig)


def compare_html(cmp: dict, box_png: bytes | None) -> str:
    """A self-contained HTML page: summary, the error box plot and every metric side by side."""
    doc = Document(title="tcpest compare: " + " vs ".join(cmp["runs"]),
                   subtitle=f"differences and ratios against {cmp['runs'][0]}")
    s = doc.section("runs", "Runs")
    s.add(Table(["run", "folder", "metrics"], [[r, p, k] for r, p, k in zip(cmp["runs"], cmp["paths"], cmp["kinds"])]))
    doc.section("summary", "Summary (best per pipeline marked *)").add(Table(*summary_rows(cmp)))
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
