"""Section 2 of a run's report, the key figures: every error statistic per pipeline with colour
bands (against the truth or a reference instrument), or, without either, the pipelines
against the reference pipeline; the pumping frequency.
"""
from __future__ import annotations

from tcpest.report.blocks import cm, row_colors
from tcpest.report.context import ReportContext
from tcpest.report.document import Document, Table
from tcpest.report.section_summary import SUMMARY_METRICS, error_cells

#: Key figures of the TCP height error in the key-figures table, in this order.
KEY_METRICS = ("rmse", "dyn_rmse", "max_abs", "p95_abs", "bias")


def key_figures(doc: Document, c: ReportContext) -> None:
    """Every error statistic with colour bands (truth) or the pipelines against the reference."""
    s = doc.section("key-figures", "2 Key figures")
    th, metrics = c.thresholds, c.run.metrics
    if c.has_errors and metrics:
        s.add(_key_table(c))
        if c.against_reference and metrics.truth_columns and metrics.truth_columns.pipelines:
            s.add(_truth_columns_table(c))
        s.add(f"Bands ({th.source}): green up to the first value, orange up to the second, "
              f"red above (m): " + "; ".join(f"{k} {v[0]:g}/{v[1]:g}" for k, v in th.as_dict().items())
              + ". Statistics skip the first "
              f"{c.warmup:g} s (warm-up). dyn_*: error after the high-pass s/(s + w_HP) of eq. (21).")
    else:
        why = ("!No ground truth: the log has no true_y_tcp column (a field recording), so no error "
               "statistics can be computed; the sections below compare the pipelines with each other "
               "instead (section 5).") if not c.has_truth else "!metrics.json is missing from the run folder."
        s.add(why)
        s.add(_reference_table(c))
    if c.f_pump:
        s.add(f"Pumping frequency {c.f_pump:.4g} Hz ({c.pump_src}); movement amplitude = mean "
              f"peak-to-peak of y_T over the complete pumping windows after the warm-up.")
    else:
        s.add("Pumping frequency unknown (no run parameter and no spectral peak), so no amplitudes.")


def _reference_table(c: ReportContext) -> Table:
    rows = [[p, cm(c.mean_amp[p])] + [cm(c.diff(p, q)) for q in ("rmse", "p95_abs", "max_abs")]
            for p in c.heights]
    return Table(["pipeline", "amplitude / cm", f"rms diff. to {c.ref} / cm", "p95 |diff| / cm",
                  "max |diff| / cm"], rows,
                 caption="amplitude: mean peak-to-peak TCP height per pumping window "
                         "(tcpest.evaluate.metrics.movement_amplitude), after the warm-up",
                 colors=row_colors(c.heights))


def _key_table(c: ReportContext) -> Table:
    names = c.run.pipelines
    rows, classes = error_cells(c, KEY_METRICS, " ★ best")
    rows = [r + [cm(c.mean_amp[p])] for p, r in zip(names, rows)]
    classes = [k + [""] for k in classes]
    lbl = c.truth_label
    if lbl in c.mean_amp:
        rows.append([lbl] + ["–"] * len(KEY_METRICS) + [cm(c.mean_amp[lbl])])
        classes.append([""] * (len(KEY_METRICS) + 2))
    return Table(["pipeline"] + [f"{m} / cm" for m in KEY_METRICS] + ["amplitude / cm"], rows, classes,
                 caption=f"TCP height error y_T ({c.error_what}); ★ lowest rmse, bold: best in "
                         "its column (|bias| for bias); amplitude: mean peak-to-peak per pumping "
                         "window (metrics.json amp_est / amp_true)",
                 colors=row_colors(names) + ([None] if lbl in c.mean_amp else []))


def _truth_columns_table(c: ReportContext) -> Table:
    """The statistics against the log's own truth columns, kept beside the reference's."""
    tc = c.run.metrics.truth_columns
    names = [p for p in c.run.pipelines if p in tc.pipelines]
    rows = [[p] + [cm(tc.stat(p, m)) for m in SUMMARY_METRICS] for p in names]
    return Table(["pipeline"] + [f"{m} / cm" for m in SUMMARY_METRICS], rows,
                 caption="the same run against the log's own truth columns (true_y_tcp, every "
                         "log sample after the warm-up; metrics.json truth_columns); the tables "
                         "above are against the reference instrument", colors=row_colors(names))
