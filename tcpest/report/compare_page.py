"""The ``tcpest compare`` page: summary first, then every metric, the error box plot, the runs.

A self-contained HTML page from the comparison data of :mod:`tcpest.evaluate.compare` (plain
data: the comparison dict and the TCP height errors per pipeline and run from
:func:`tcpest.evaluate.compare.error_groups`); never reads a run folder. The comparison's
``"summary"`` ({"stats", "field_stats", "units", "rows": [{"pipeline", "run", "kind",
<stat>: v, "best": {<stat>: bool}}]}) comes first, best values marked.
"""
from __future__ import annotations

import numpy as np

from tcpest.evaluate.compare import summary_rows, table_rows
from tcpest.report import figures as F
from tcpest.report.document import Document, Figure, Table
from tcpest.report.html import render_html
from tcpest.report.palette import pipeline_color

#: Full metric tables longer than this are folded (one click opens them).
FOLD_ROWS = 30


def boxplot_png(groups: dict[str, dict[str, np.ndarray]], dpi: int = F.DPI) -> bytes | None:
    """Box plot of the TCP height errors {pipeline: {run: errors}}: one panel per pipeline in its
    colour, one box per run (None without errors)."""
    if not groups:
        return None
    fig = F.per_pipeline_boxes(groups, "TCP height error / m",
                               "TCP height error per pipeline and run (after each run's warm-up)")
    return F.to_png(fig, dpi)


def compare_html(cmp: dict, box_png: bytes | None) -> str:
    """A self-contained HTML page: summary, every metric side by side (folded when long), the
    error box plot (``box_png`` from :func:`boxplot_png`, None without errors) and the runs."""
    doc = Document(title="tcpest compare: " + " vs ".join(cmp["runs"]),
                   subtitle=f"differences and ratios against {cmp['runs'][0]}; {_window_text(cmp)}")
    if cmp.get("summary"):
        doc.section("summary", "Summary").add(summary_table(cmp))
    head, rows = table_rows(cmp)
    doc.section("metrics", "Metrics side by side").add(Table(head, rows, collapsed=len(rows) > FOLD_ROWS))
    _errors_section(doc, cmp, box_png)
    s = doc.section("runs", "Runs")
    s.add(Table(["run", "folder", "metrics"], [[r, p, k] for r, p, k in zip(cmp["runs"], cmp["paths"], cmp["kinds"])]))
    return render_html(doc)


def _window_text(cmp: dict) -> str:
    w = cmp.get("warmup_s")
    if isinstance(w, list) and w and all(isinstance(x, (int, float)) for x in w):
        return "statistics after each run's warm-up (" + ", ".join(f"{x:g} s" for x in w) + ")"
    return "statistics after each run's warm-up (the window of its metrics.json)"


def summary_table(cmp: dict) -> Table:
    """Per pipeline and run: its kind and the summary statistics (error statistics for truth and
    reference runs, signal statistics for field runs), in cm; the best values ★ and bold."""
    head, rows, best = summary_rows(cmp, " ★")
    return Table(head, rows, [["", "", ""] + ["best" if b else "" for b in r] for r in best],
                 caption="error statistics of the TCP height (truth and reference runs) and signal "
                         "statistics of the estimated height (field runs); ★ and bold: the best "
                         "value of a pipeline among the runs of the same log and reference",
                 colors=[pipeline_color(r[0]) for r in rows])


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
