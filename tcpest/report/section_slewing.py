"""The slewing part of a run's report (a subsection of section 3), for a run whose log has a
slew-rate source: what the slewing compensation did (run.json ``slew``), the slew rate over
time with the slewing intervals shaded, and the TCP height errors while slewing and while not
(:mod:`tcpest.evaluate.slew_errors`). A run without slewing shows one line or nothing.
"""
from __future__ import annotations

import numpy as np

from tcpest.evaluate.metrics import finite_stretches
from tcpest.evaluate.slew_errors import slew_split, slewing_at
from tcpest.report import figures as F
from tcpest.report.blocks import add_figure, cm, fmt, kv_table, row_colors
from tcpest.report.context import ReportContext
from tcpest.report.document import Document, Table


def has_slewing_part(c: ReportContext) -> bool:
    """The run records a slew compensation and its log a slew rate (the estimates' columns)."""
    return c.run.settings.slew is not None and c.run.estimates.slewing is not None


def slewing(doc: Document, c: ReportContext) -> None:
    """What was compensated, the slew rate and the slewing intervals, the split errors."""
    s = doc.section("slewing", "Slewing", 3)
    rec, est = c.run.settings.slew, c.run.estimates
    if not rec.applied:
        s.add(f"Slewing: nothing compensated ({rec.reason or 'not applied'}).")
        return
    s.add(kv_table([
        ("slew rate from", f"{rec.source} (--slew {rec.mode})"),
        ("radius model (centripetal acceleration removed, eq. S2)", rec.radius_model),
        ("slewing axis to joint 1 / m", rec.slew_axis_offset_m),
        ("iterations (converged)", f"{fmt(rec.iterations)} ({fmt(rec.converged)})"),
        ("largest change of an inclination / deg", fmt(rec.max_correction_deg)),
        ("threshold of the 1-s mean rate / (deg/s)",
         fmt(np.degrees(rec.threshold_rad_s)) if rec.threshold_rad_s is not None else None),
        ("slewing: intervals, time / s, share of the log",
         f"{len(rec.intervals)}, {fmt(rec.slewing_s)}, {fmt(100 * (rec.fraction_slewing or 0.0))} %"),
        ("max |slew rate| / (deg/s)",
         fmt(np.degrees(rec.max_abs_rate_rad_s)) if rec.max_abs_rate_rad_s is not None else None)],
        "slewing compensation", caption="what the run compensated before every pipeline "
                                        "(run.json slew, docs/slewing.md)"))
    if rec.intervals:
        s.add(Table(["t start / s", "t end / s", "duration / s", "max |slew rate| / (deg/s)"],
                    [[fmt(i.t_start, 6), fmt(i.t_end, 6), fmt(i.t_end - i.t_start, 4),
                      fmt(np.degrees(i.max_abs_rate)) if i.max_abs_rate is not None else "–"]
                     for i in rec.intervals], caption="slewing intervals (compensated)",
                    collapsed=len(rec.intervals) > 10))
    mask = est.slewing
    runs = [(c.t[a], c.t[b - 1]) for a, b in finite_stretches(mask)]
    add_figure(doc, "fig-slew-rate", "Slew rate over time",
               c.png(F.slew_rate_over_time(c.t, est.column("slew_rate"), runs, c.warmup)),
               "the slew rate the compensation used inside the intervals, its estimate elsewhere; "
               "shaded: where the compensation was applied (estimates.csv slewing)")
    s.add(_split_table(c, mask))


def _split_table(c: ReportContext, mask: np.ndarray) -> Table | str:
    """rmse and max_abs of the TCP height error while slewing and while not, per pipeline."""
    if c.against_reference:
        if c.instrument is None:
            return f"Errors while slewing: {c.instrument_note}."
        split = slew_split(c.instrument.errors, slewing_at(c.t, mask, c.instrument.t_used))
    elif c.has_truth:
        split = slew_split({p: (y - c.truth)[c.after] for p, y in c.heights.items()}, mask[c.after])
    else:
        return ("Errors while slewing: none, the log has no ground truth and the run no "
                "reference instrument.")
    share = next(iter(split.values())).share if split else 0.0
    rows = [[p, cm(v.slewing["rmse"]), cm(v.still["rmse"]), cm(v.slewing["max_abs"]),
             cm(v.still["max_abs"])] for p, v in split.items()]
    return Table(["pipeline", "rmse slewing / cm", "rmse not slewing / cm",
                  "max_abs slewing / cm", "max_abs not slewing / cm"], rows,
                 caption=f"TCP height error ({c.error_what}) after the {c.warmup:g} s warm-up, "
                         f"split by estimates.csv slewing: slewing during {fmt(100 * share)} % "
                         f"of those samples, not slewing during {fmt(100 * (1 - share))} %",
                 colors=row_colors(split))
