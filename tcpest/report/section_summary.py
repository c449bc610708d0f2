"""Section 1 of a run's report, the summary: the verdict (the best causal and the best offline
pipeline, :mod:`tcpest.evaluate.headline`), what was recorded in one line, the summary table
and the run's notes.
"""
from __future__ import annotations

import math
from pathlib import Path

from tcpest.estimate.pipelines import is_causal
from tcpest.evaluate.headline import best_pipelines, headline_text
from tcpest.report.blocks import cm, column_best, fmt, row_colors
from tcpest.evaluate.compare import FIELD_REFERENCE
from tcpest.report.context import ReportContext
from tcpest.report.document import Document, Table, Verdict

#: The statistics of the summary table (the same as the compare page's summary).
SUMMARY_METRICS = ("rmse", "dyn_rmse", "max_abs")


def summary(doc: Document, c: ReportContext) -> None:
    """Verdict, what was recorded in one line, the summary table and the run's notes."""
    s = doc.section("header", "1 Summary")
    s.add(_verdict(c))
    s.add(_identity_line(c))
    if c.has_errors and c.run.metrics:
        s.add(_summary_table(c))
    elif len(c.heights) > 1 or not c.has_truth:
        s.add(_field_summary_table(c))
    for n in list(c.run.notes) + list(c.run.info.notes):
        s.add(f"!{n}")


def _verdict(c: ReportContext) -> Verdict:
    """One line: the best causal and the best offline pipeline by TCP height RMSE, each with its
    band, and the window (:mod:`tcpest.evaluate.headline`); coloured by the run's best."""
    window = f"over {c.window_s:.0f} s after the {c.warmup:g} s warm-up"
    if not c.has_errors:
        return _field_verdict(c, window)
    if c.against_reference:
        window = f"against the reference instrument {window}"
    rmse = {p: v for p in c.run.pipelines if (v := c.stat(p, "rmse")) is not None}
    if not rmse:
        return Verdict("The log has ground truth but the run folder holds no error statistics "
                       "(metrics.json missing or empty); rerun tcpest run to get them.")
    h = best_pipelines(rmse)
    text = headline_text(h, "TCP height RMSE", window,
                         value=lambda v: f"{cm(v)} cm{_band_note(c, v)}")
    return Verdict(text[0].upper() + text[1:] + ".", c.thresholds.band("rmse", h.best.value) or "")


def _band_note(c: ReportContext, rmse: float) -> str:
    band = c.thresholds.band("rmse", rmse)
    return f" ({band})" if band else ""


def _field_verdict(c: ReportContext, window: str) -> Verdict:
    """Without truth or reference: no errors, so no best pipeline; what the summary shows
    instead (the spread of the pipelines around the reference pipeline, the amplitude)."""
    text = ("No ground truth in this log and no reference instrument, so no error statistics and "
            "no best pipeline")
    rms = {p: q["rmse"] for p, q in c.diffs.items() if q["rmse"] is not None}
    if c.ref and rms:
        lo, hi = min(rms, key=rms.get), max(rms, key=rms.get)
        text += (f". Shown instead, {window}: the pipelines differ from {c.ref} by "
                 f"{cm(rms[lo])} cm ({lo}) to {cm(rms[hi])} cm ({hi}) rms ({c.ref}: the "
                 f"reference pipeline, the first of {', '.join(FIELD_REFERENCE)} in the run)")
    amp = c.mean_amp[c.ref] if c.ref else None
    if amp is not None and math.isfinite(amp):
        text += f"; TCP movement amplitude {cm(amp)} cm peak-to-peak ({c.ref})"
    return Verdict(text + ".")


def _identity_line(c: ReportContext) -> str:
    """Log, duration, rate, sensors, truth, boom and run date in one line."""
    log, info = c.run.info.log, c.run.info
    dur = log.duration if log.duration is not None else float(c.t[-1] - c.t[0])
    parts = [c.log_name, f"{fmt(dur, 1)} s at {fmt(log.fs or c.fs, 4)} Hz "
                         f"({log.n_samples or c.t.size} samples)",
             f"{log.n_segments or c.n_segments} segment IMUs" + (" + TCP IMU" if "tcp" in log.imus else ""),
             "ground truth" if c.has_truth else "no ground truth"]
    blk, al = c.run.reference, c.run.alignment
    if blk is not None:
        parts.append(f"reference {Path(blk.file or '').name} at {fmt(blk.rate_hz, 3)} Hz, offset "
                     f"{fmt(al.offset_s, 4)} s ({al.method})")
    if log.window is not None:
        parts.append(f"window {fmt(log.window.start, 6)}-{fmt(log.window.end, 6)} s of the recording")
    if info.boom.label:
        parts.append(f"boom: {info.boom.label}")
    if info.date:
        parts.append(f"run {info.date}")
    return " · ".join(parts)


def error_cells(c: ReportContext, stats, star: str) -> tuple[list, list]:
    """Per pipeline its name (``star`` at the lowest rmse) and the TCP height error statistics
    in cm, with their CSS classes: the threshold band, "best" where lowest in the column."""
    names = c.run.pipelines
    vals = {p: [c.stat(p, m) for m in stats] for p in names}
    best = column_best(vals, names, len(stats))
    rows = [[p + (star if p == best[0] else "")] + [cm(v) for v in vals[p]] for p in names]
    classes = [["best" if p == best[0] else ""] + [
        ((c.thresholds.band(m, vals[p][j]) or "") + (" best" if best[j] == p else "")).strip()
        for j, m in enumerate(stats)] for p in names]
    return rows, classes


def _summary_table(c: ReportContext) -> Table:
    names = c.run.pipelines
    rows, classes = error_cells(c, SUMMARY_METRICS, " ★")
    rows = [[r[0], _estimate_kind(p)] + r[1:] for p, r in zip(names, rows)]
    classes = [[k[0], ""] + k[1:] for k in classes]
    return Table(["pipeline", "estimate"] + [f"{m} / cm" for m in SUMMARY_METRICS], rows, classes,
                 caption=f"TCP height error ({c.error_what}) over the {c.window_s:.0f} s after "
                         f"the {c.warmup:g} s warm-up; colour bands from the thresholds "
                         f"({c.thresholds.source}); ★ lowest rmse, bold: best in its column; "
                         "estimate: causal (from the samples up to the present, usable by a "
                         "controller) or offline (from later samples too); every statistic in "
                         "section 2",
                 colors=row_colors(names))


def _estimate_kind(p: str) -> str:
    return {True: "causal", False: "offline"}.get(is_causal(p), "–")


def _field_summary_table(c: ReportContext) -> Table:
    rows = []
    for p in c.heights:
        rows.append([p + (" (reference)" if p == c.ref else ""), cm(c.mean_amp[p]),
                     cm(c.diff(p, "rmse")), cm(c.diff(p, "max_abs"))])
    return Table(["pipeline", "amplitude / cm", f"rms diff. to {c.ref} / cm", f"max |diff| to {c.ref} / cm"],
                 rows, caption=f"over the {c.window_s:.0f} s after the {c.warmup:g} s warm-up; "
                               "amplitude: mean peak-to-peak TCP height per pumping window",
                 colors=row_colors(c.heights))
