"""Build the report of one run folder: ``report.html``, ``report.md`` + ``figures/*.png``.

Reads what ``tcpest run`` wrote (estimates, metrics.json, run.json via
:func:`tcpest.runfolder.load_run_folder`) and, for the raw-sensor panels, the log itself
(passed in, or re-read from the path in run.json). Never re-runs an estimator.

Results come first: the summary (verdict, summary table), the key figures, the figures, data
quality, then an appendix with the log details, boom, versions and every parameter.
:func:`report_steps` lists the steps (one per section or figure, each a short function below
or in :mod:`tcpest.report.quality`, reading the shared :class:`ReportContext`);
:func:`build_report` runs them, reporting progress.
"""
from __future__ import annotations

import datetime as _dt
import math
import re
from collections.abc import Callable
from functools import partial
from pathlib import Path

import numpy as np

from tcpest.estimate.pipelines import PIPELINES, is_causal
from tcpest.evaluate.headline import best_pipelines, headline_text
from tcpest.evaluate.reference_view import reference_block
from tcpest.io.atomic import atomic_dir, check_writable, write_text_atomic
from tcpest.report import analysis
from tcpest.report import figures as F
from tcpest.report.blocks import add_figure, cm, fmt, kv_table, readable_rows, row_colors, stat
from tcpest.report.context import (REFERENCE_ORDER, ReportContext, RunData, inclination_inputs,
                                   load_run_data, report_context)
from tcpest.report.document import Document, Table, Verdict
from tcpest.report.html import render_html
from tcpest.report.markdown import figure_path, render_markdown
from tcpest.report.quality import data_quality, reference_quality
from tcpest.report.thresholds import Thresholds, load_thresholds

#: Key figures of the TCP height error in the key-figures table, in this order.
KEY_METRICS = ("rmse", "dyn_rmse", "max_abs", "p95_abs", "bias")
#: The shorter set of the summary table (the same statistics as the compare page's summary).
SUMMARY_METRICS = ("rmse", "dyn_rmse", "max_abs")
REPORT_FILES = ("report.html", "report.md", "figures")
#: Readable names of the run.json "log" keys in the appendix.
LOG_LABELS = {"source": "log file", "sha256": "SHA-256", "format": "format", "n_samples": "samples",
              "duration": "duration / s", "fs": "rate / Hz", "dt": "sample period / s",
              "n_segments": "segment IMUs (N)", "imus": "IMUs", "tcp_omega": "TCP gyro",
              "truth": "ground-truth columns", "time_base": "time base", "window": "time window / s"}
#: Readable names of the run.json "boom" keys.
BOOM_LABELS = {"source": "boom file", "label": "label", "synthetic": "synthetic (not a measured machine)",
               "base_height": "base height / m", "segment_lengths": "segment lengths / m",
               "imu_positions": "IMU positions (fraction of the segment)"}

Progress = Callable[[int, int, str], None]


# ---------------------------------------------------------------------------------------------
def report_steps(c: ReportContext) -> list[tuple[str, Callable[[Document, ReportContext], None]]]:
    """The report's steps in document order: (what, step(doc, context)), one per section or figure."""
    steps = [("summary", _summary), ("key figures", _key_figures), ("figures", _figures_heading),
             ("figure: TCP height", _tcp_height_figure)]
    steps += [(f"figure: segment {i} inclination", partial(_inclination_figure, i=i)) for i in c.segments]
    if c.has_errors:
        steps += [("figure: error over time", _error_time_figure),
                  ("figure: error distribution", _error_box_figure)]
    steps += [("figure: spectra", _psd_figure), ("figure: gyro bias", _bias_figure)]
    if c.has_errors and c.nis:
        steps.append(("figure: EKF innovations", _nis_blocks))
    steps.append(("data quality", data_quality))
    if c.against_reference:
        steps.append(("reference and clock alignment", reference_quality))
    if not c.has_errors:
        steps += [("without truth", _no_truth_heading),
                  ("figures: pipelines against the reference", _reference_figures),
                  ("figure: amplitude per cycle", _cycle_amplitude_figure),
                  ("figure: EKF innovations", _nis_or_none)]
    steps.append(("appendix", _appendix))
    return steps


def _new_document(data: RunData) -> Document:
    return Document(title=f"tcpest report: {data.log_name}",
                    subtitle=f"run folder {data.run_dir.name} · report generated "
                             f"{_dt.datetime.now(_dt.timezone.utc).strftime('%Y-%m-%d %H:%M UTC')}")


def _run_steps(doc, c, steps, progress: Progress | None, done: int = 0, total: int | None = None):
    """Run the steps in order; ``progress(done, total, what)`` as each starts."""
    total = len(steps) if total is None else total
    for what, step in steps:
        if progress is not None:
            progress(done, total, what)
        step(doc, c)
        done += 1
    return done


# --- 1 summary --------------------------------------------------------------------------------
def _summary(doc: Document, c: ReportContext) -> None:
    """Verdict, what was recorded in one line, the summary table and the run's notes."""
    s = doc.section("header", "1 Summary")
    s.add(_verdict(c))
    s.add(_identity_line(c))
    if c.has_errors and c.data.metrics:
        s.add(_summary_table(c))
    elif len(c.heights) > 1 or not c.has_truth:
        s.add(_field_summary_table(c))
    for n in list(c.data.notes) + list(c.data.run.get("notes", []) or []):
        s.add(f"!{n}")


def _verdict(c: ReportContext) -> Verdict:
    """One line: the best causal and the best offline pipeline by TCP height RMSE, each with its
    band, and the window (:mod:`tcpest.evaluate.headline`); coloured by the run's best."""
    window = f"over {c.window_s:.0f} s after the {c.data.warmup:g} s warm-up"
    if not c.has_errors:
        return _field_verdict(c, window)
    if c.against_reference:
        window = f"against the reference instrument {window}"
    rmse = {p: v for p in c.data.pipelines if (v := stat(c.data.metrics, p, "rmse")) is not None}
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
    if c.ref and len(c.heights) > 1:
        rms = {p: analysis.abs_error_quantiles((y - c.yref)[c.after])["rms"]
               for p, y in c.heights.items() if p != c.ref}
        lo, hi = min(rms, key=rms.get), max(rms, key=rms.get)
        text += (f". Shown instead, {window}: the pipelines differ from {c.ref} by "
                 f"{cm(rms[lo])} cm ({lo}) to {cm(rms[hi])} cm ({hi}) rms ({c.ref}: the "
                 f"reference pipeline, the first of {', '.join(REFERENCE_ORDER)} in the run)")
    amp = c.mean_amp.get(c.ref)
    if amp is not None and math.isfinite(amp):
        text += f"; TCP movement amplitude {cm(amp)} cm peak-to-peak ({c.ref})"
    return Verdict(text + ".")


def _identity_line(c: ReportContext) -> str:
    """Log, duration, rate, sensors, truth, boom and run date in one line."""
    info, data = c.data.log_info, c.data
    n = info.get("n_samples", c.t.size)
    dur = info.get("duration", float(c.t[-1] - c.t[0]))
    fs = info.get("fs", data.fs)
    imus = info.get("imus") or []
    n_seg = info.get("n_segments", data.n_segments)
    parts = [data.log_name, f"{fmt(float(dur), 1)} s at {fmt(float(fs), 4)} Hz ({n} samples)",
             f"{n_seg} segment IMUs" + (" + TCP IMU" if "tcp" in imus else ""),
             "ground truth" if c.has_truth else "no ground truth"]
    blk = reference_block(c.data.metrics)
    if blk is not None:
        parts.append(f"reference {Path(str(blk.get('file', ''))).name} at "
                     f"{fmt(blk.get('rate_hz'), 3)} Hz, offset {fmt(blk['time_offset_s'], 4)} s "
                     f"({blk.get('method', 'auto')})")
    win = info.get("window")
    if isinstance(win, dict) and {"start", "end"} <= set(win):
        parts.append(f"window {fmt(win['start'], 6)}-{fmt(win['end'], 6)} s of the recording")
    boom = data.run.get("boom") if isinstance(data.run.get("boom"), dict) else {}
    if boom.get("label"):
        parts.append(f"boom: {boom['label']}")
    if data.run.get("date"):
        parts.append(f"run {data.run['date']}")
    return " · ".join(parts)


def _summary_table(c: ReportContext) -> Table:
    names, rows, classes = c.data.pipelines, [], []
    vals = {p: [stat(c.data.metrics, p, m) for m in SUMMARY_METRICS] for p in names}
    best = _column_best(vals, names, len(SUMMARY_METRICS))
    for p in names:
        rows.append([p + (" ★" if best[0] == p else ""), _estimate_kind(p)]
                    + [cm(v) for v in vals[p]])
        classes.append(["best" if best[0] == p else "", ""] + [
            ((c.thresholds.band(m, vals[p][j]) or "") + (" best" if best[j] == p else "")).strip()
            for j, m in enumerate(SUMMARY_METRICS)])
    return Table(["pipeline", "estimate"] + [f"{m} / cm" for m in SUMMARY_METRICS], rows, classes,
                 caption=f"TCP height error ({c.error_what}) over the {c.window_s:.0f} s after "
                         f"the {c.data.warmup:g} s warm-up; colour bands from the thresholds "
                         f"({c.thresholds.source}); ★ lowest rmse, bold: best in its column; "
                         "estimate: causal (from the samples up to the present, usable by a "
                         "controller) or offline (from later samples too); every statistic in "
                         "section 2",
                 colors=row_colors(names))


def _estimate_kind(p: str) -> str:
    return {True: "causal", False: "offline"}.get(is_causal(p), "–")


def _column_best(vals: dict, names, n: int) -> list[str | None]:
    """Per column the pipeline with the smallest |value| (None when the column is empty)."""
    out = []
    for j in range(n):
        cand = [(abs(vals[p][j]), p) for p in names if vals[p][j] is not None]
        out.append(min(cand)[1] if cand else None)
    return out


def _field_summary_table(c: ReportContext) -> Table:
    rows = []
    for p, y in c.heights.items():
        q = analysis.abs_error_quantiles((y - c.yref)[c.after]) if c.ref and p != c.ref else {}
        rows.append([p + (" (reference)" if p == c.ref else ""), cm(c.mean_amp.get(p)),
                     cm(q.get("rms")), cm(q.get("max_abs"))])
    return Table(["pipeline", "amplitude / cm", f"rms diff. to {c.ref} / cm", f"max |diff| to {c.ref} / cm"],
                 rows, caption=f"over the {c.window_s:.0f} s after the {c.data.warmup:g} s warm-up; "
                               "amplitude: mean peak-to-peak TCP height per pumping window",
                 colors=row_colors(c.heights))


# --- 2 key figures ----------------------------------------------------------------------------
def _key_figures(doc: Document, c: ReportContext) -> None:
    """Every error statistic with colour bands (truth) or the pipelines against the reference."""
    s = doc.section("key-figures", "2 Key figures")
    data, th = c.data, c.thresholds
    if c.has_errors and data.metrics:
        s.add(_key_table(c))
        if c.against_reference and (data.metrics.get("truth_columns") or {}).get("pipelines"):
            s.add(_truth_columns_table(c))
        s.add(f"Bands ({th.source}): green up to the first value, orange up to the second, "
              f"red above (m): " + "; ".join(f"{k} {v[0]:g}/{v[1]:g}" for k, v in th.as_dict().items())
              + ". Statistics skip the first "
              f"{data.warmup:g} s (warm-up). dyn_*: error after the high-pass s/(s + w_HP) of eq. (21).")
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
    rows = []
    for p, y in c.heights.items():
        q = analysis.abs_error_quantiles((y - c.yref)[c.after]) if c.ref and p != c.ref else {}
        rows.append([p, cm(c.mean_amp.get(p)), cm(q.get("rms")), cm(q.get("p95_abs")), cm(q.get("max_abs"))])
    return Table(["pipeline", "amplitude / cm", f"rms diff. to {c.ref} / cm", "p95 |diff| / cm",
                  "max |diff| / cm"], rows,
                 caption="amplitude: mean peak-to-peak TCP height per pumping window "
                         "(tcpest.evaluate.metrics.movement_amplitude), after the warm-up",
                 colors=row_colors(c.heights))


def _key_table(c: ReportContext) -> Table:
    names, rows, classes = c.data.pipelines, [], []
    vals = {p: [stat(c.data.metrics, p, m) for m in KEY_METRICS] for p in names}
    col_best = _column_best(vals, names, len(KEY_METRICS))
    best = col_best[0]
    for p in names:
        rows.append([p + (" ★ best" if p == best else "")] + [cm(v) for v in vals[p]]
                    + [cm(c.mean_amp.get(p))])
        classes.append(["best" if p == best else ""] + [
            ((c.thresholds.band(m, vals[p][j]) or "") + (" best" if col_best[j] == p else "")).strip()
            for j, m in enumerate(KEY_METRICS)] + [""])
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
    tc = c.data.metrics["truth_columns"]
    names = [p for p in c.data.pipelines if p in tc["pipelines"]]
    rows = [[p] + [cm(stat(tc, p, m)) for m in SUMMARY_METRICS] for p in names]
    return Table(["pipeline"] + [f"{m} / cm" for m in SUMMARY_METRICS], rows,
                 caption="the same run against the log's own truth columns (true_y_tcp, every "
                         "log sample after the warm-up; metrics.json truth_columns); the tables "
                         "above are against the reference instrument", colors=row_colors(names))


# --- 3 figures --------------------------------------------------------------------------------
def _figures_heading(doc: Document, c: ReportContext) -> None:
    doc.section("figures", "3 Figures")
    if c.data.log_note:
        doc.sections[-1].add(f"Inclination figures: {c.data.log_note}.")


def _tcp_height_figure(doc, c: ReportContext) -> None:
    title = "TCP height, truth against the pipelines" if c.has_truth else "TCP height of the pipelines"
    inst = c.instrument
    ref = (inst.t, inst.y) if inst is not None else None
    if inst is not None:
        title = title.replace("TCP height", "TCP height, reference instrument (points)", 1)
    add_figure(doc, "fig-tcp-height", title,
               c.png(F.tcp_height(c.t, c.heights, c.truth, c.data.warmup, reference=ref)),
               tcp_height_caption(c))


#: How each kinematics model of run.json's boom.kinematics turns inclinations into the TCP.
KINEMATICS_TEXT = {"rigid": "rigid-body kinematics (eq. 22)",
                   "elastic": "elastic kinematics (the bending lines of the sagging segments, "
                              "docs/kinematics.md)"}


def tcp_height_caption(c: ReportContext) -> str:
    """The TCP height figure's caption from the run's facts: its kinematics model, which
    pipelines fuse the TCP accelerometer, what the black line or the points are."""
    model = ((c.data.run.get("boom") or {}) if isinstance(c.data.run.get("boom"), dict) else {}
             ).get("kinematics")
    how = KINEMATICS_TEXT.get(model, "kinematics (the run does not record which model)")
    fusing = [p for p in c.heights if p in PIPELINES and PIPELINES[p].tcp_accel]
    text = f"Paper Fig. 8, 12, 14: the pipelines' inclinations through the boom's {how}"
    if fusing:
        text += f", fused with the TCP accelerometer by {', '.join(fusing)}"
    if c.has_truth:
        text += "; black: the log's true TCP height (true_y_tcp)"
    if c.instrument is not None:
        text += "; points: the reference instrument on the log's clock"
    return text + "; shaded: warm-up."


def _error_time_figure(doc, c: ReportContext) -> None:
    if c.against_reference:
        inst = c.instrument
        if inst is None:
            doc.sections[-1].add(f"Error figures: {c.instrument_note}.")
            return
        t, errors = inst.error_lines()
        # the warm-up starts at the log's first sample, the errors at the first reference time
        warm = max(c.t[0] + c.data.warmup - t[0], 0.0)
        add_figure(doc, "fig-error-time", "TCP height error over time at the reference's times",
                   c.png(F.error_over_time(t, errors, warm,
                                           title="TCP height error $\\hat y_T - y_{ref}$ per pipeline")),
                   f"{c.error_what}; every reference sample inside the log, lines broken at dropouts "
                   "and gaps; shaded: warm-up")
        return
    errors = {p: y - c.truth for p, y in c.heights.items()}
    add_figure(doc, "fig-error-time", "TCP height error over time",
               c.png(F.error_over_time(c.t, errors, c.data.warmup)), "estimate minus truth; shaded: warm-up")


def _error_box_figure(doc, c: ReportContext) -> None:
    if c.against_reference:
        if c.instrument is None:
            return
        add_figure(doc, "fig-error-box", "TCP height error distribution per pipeline",
                   c.png(F.error_boxplot(c.instrument.errors)),
                   f"{c.error_what}, after the {c.data.warmup:g} s warm-up")
        return
    errors = {p: (y - c.truth)[c.after] for p, y in c.heights.items()}
    add_figure(doc, "fig-error-box", "TCP height error distribution per pipeline",
               c.png(F.error_boxplot(errors)), f"after the {c.data.warmup:g} s warm-up")


def _psd_figure(doc, c: ReportContext) -> None:
    after, fs = c.after, c.data.fs
    if c.has_truth:
        spectra = {f"{p} error": analysis.welch_psd((y - c.truth)[after], fs) for p, y in c.heights.items()}
        movement = analysis.welch_psd(c.truth[after], fs)
    else:
        spectra = {f"{p} height": analysis.welch_psd(y[after], fs) for p, y in c.heights.items()}
        movement = None
    note = "" if c.pump_src.startswith("stated") else " (estimated)"
    add_figure(doc, "fig-psd", "Power spectral density of the TCP movement and the errors" if c.has_truth
               else "Power spectral density of the TCP movement per pipeline",
               c.png(F.psd(spectra, c.f_pump, note, movement, fmax=min(10.0, fs / 2))),
               "after the warm-up, mean removed")


def _bias_figure(doc, c: ReportContext) -> None:
    biases = c.data.channels_matching(r"bias\d+")
    if not biases:
        doc.sections[-1].add("No pipeline in this run estimates a gyro bias (run observer or an EKF).")
        return
    per_seg: dict[int, dict[str, np.ndarray]] = {}
    for col, v in biases.items():
        m = re.match(r"bias(\d+)_(.+)", col)
        per_seg.setdefault(int(m.group(1)), {})[m.group(2)] = v
    names = list(dict.fromkeys(p for seg in per_seg.values() for p in seg))
    what = [f"{p} (state b_g of eq. 27b)" if p == "observer" else f"{p} (its bias state)"
            for p in names]
    add_figure(doc, "fig-gyro-bias", "Gyro bias estimates over time",
               c.png(F.bias_over_time(c.t, dict(sorted(per_seg.items())), c.data.warmup)),
               f"per segment: {', '.join(what)}")


def _inclination_figure(doc, c: ReportContext, i: int) -> None:
    a = inclination_inputs(c, i)
    title = f"Segment {i}: inclination" + (", accelerations and angular rate" if a["f_xi"] is not None
                                           else "")
    add_figure(doc, f"fig-inclination-seg{i}", title,
               c.png(F.segment_inclination(c.t, i, a["theta_accel"], a["theta_obs"], a["theta_true"],
                                           a["f_xi"], a["f_zeta"], a["omega"], c.data.warmup,
                                           a["extra"])),
               inclination_caption(a, c.data.log_note))


def inclination_caption(a: dict, log_note: str = "") -> str:
    """The inclination figure's caption from what it draws (``a``: :func:`inclination_inputs`)."""
    drawn = (["accelerometer-only inclination (eq. 25)"] * (a["theta_accel"] is not None)
             + ["observer (eq. 27)"] * (a["theta_obs"] is not None) + list(a["extra"])
             + ["the log's true inclination (dashed)"] * (a["theta_true"] is not None))
    beneath = (["the measured specific forces"] * (a["f_xi"] is not None)
               + ["the gyro rate"] * (a["omega"] is not None))
    text = "paper Fig. 10/11: " + ", ".join(drawn)
    if beneath:
        return text + "; beneath " + " and ".join(beneath)
    return text + (f"; no raw-sensor panels: {log_note}" if log_note else "")


def _nis_blocks(doc, c: ReportContext) -> None:
    """EKF innovation statistics: the EKF's own NIS summary (run.json info) and running means."""
    data = c.data
    s = doc.section("ekf-innovation", "EKF innovation statistics", 3)
    info = data.run.get("info") or {}
    rows, norm, dofs = [], {}, []
    w = max(1, int(round(10.0 * data.fs)))
    for col, v in c.nis.items():
        p = next(q for q in sorted(data.pipelines, key=len, reverse=True) if col.endswith("_" + q))
        st = (info.get(p) or {}).get("nis") or {}
        dof = st.get("expected_mean") or st.get("dof") or 1.0
        dofs.append(dof)
        mb = st.get("mean_bounds_95") or [None, None]
        verdict = ("–" if st.get("mean") is None or mb[0] is None else
                   "consistent" if mb[0] <= st["mean"] <= mb[1] else
                   "innovations smaller than predicted (filter pessimistic)" if st["mean"] < mb[0] else
                   "innovations larger than predicted (filter optimistic)")
        rows.append([p, fmt(st.get("samples")), fmt(dof), fmt(st.get("mean")),
                     f"{fmt(mb[0])} – {fmt(mb[1])}", fmt(100 * st["fraction_inside_95"], 3)
                     if "fraction_inside_95" in st else "–", verdict])
        norm[p] = analysis.running_mean(v / dof, w)
    s.add(Table(["pipeline", "samples", "dof (mean)", "mean NIS", "95 % band of the mean",
                 "% samples inside 95 %", "verdict"], rows,
                caption="normalised innovation squared over the whole log (tcpest.estimate.nis."
                        "nis_summary); a consistent filter has mean NIS = dof and 95 % of samples "
                        "inside the per-sample chi-square interval", colors=row_colors(norm)))
    band = analysis.nis_window_band(w, float(np.mean(dofs))) if dofs else None
    add_figure(doc, "fig-nis", "EKF normalised innovation squared over time",
               c.png(F.nis_over_time(c.t, norm, band)), "running mean over 10 s of NIS / dof")


# --- 5 without truth --------------------------------------------------------------------------
def _no_truth_heading(doc: Document, c: ReportContext) -> None:
    s = doc.section("no-truth", "5 Without ground truth")
    s.add("!This log carries no ground truth (no true_y_tcp), so there are no error sections; "
          "instead the pipelines are compared with each other, the TCP movement amplitude is "
          "shown per pumping cycle, and the EKF innovations are checked for consistency.")


def _reference_figures(doc, c: ReportContext) -> None:
    ref = c.ref
    if not (ref and len(c.heights) > 1):
        doc.sections[-1].add("Only one pipeline in this run, so nothing to compare it with.")
        return
    diffs = {p: y - c.yref for p, y in c.heights.items() if p != ref}
    doc.section("pipelines-vs-reference", f"Pipelines against {ref}", 3)
    add_figure(doc, "fig-pipelines-vs-reference", f"TCP height of each pipeline minus {ref}",
               c.png(F.error_over_time(c.t, diffs, c.data.warmup, ylabel=f"difference to {ref} / m",
                                       title=f"TCP height minus {ref}")),
               f"reference {ref}: the first of {', '.join(REFERENCE_ORDER)} present in the run")
    add_figure(doc, "fig-pipelines-vs-reference-box", f"Distribution of the differences to {ref}",
               c.png(F.error_boxplot({p: d[c.after] for p, d in diffs.items()},
                                     ylabel=f"difference to {ref} / m", title=f"TCP height minus {ref}")))


def _cycle_amplitude_figure(doc, c: ReportContext) -> None:
    doc.section("cycle-amplitude", "TCP movement amplitude per pumping cycle", 3)
    if c.f_pump and any(a.size for _, a in c.amps.values()):
        add_figure(doc, "fig-cycle-amplitude", "TCP movement amplitude per pumping cycle",
                   c.png(F.cycle_amplitude(c.amps, c.f_pump)), f"pumping frequency {c.f_pump:.4g} Hz ({c.pump_src})")
    else:
        doc.sections[-1].add("No pumping frequency found, so no per-cycle amplitude.")


def _nis_or_none(doc, c: ReportContext) -> None:
    if c.nis:
        _nis_blocks(doc, c)
    else:
        doc.section("ekf-innovation", "EKF innovation statistics", 3).add(
            "No EKF pipeline (ekf_attitude, ekf, ekf_rts) in this run, so no innovation "
            "statistics; run with --pipelines including an EKF to get them.")


# --- appendix ---------------------------------------------------------------------------------
def _appendix(doc: Document, c: ReportContext) -> None:
    """Folded: the recording, boom, versions, the run, every parameter and each pipeline's info."""
    data, run = c.data, c.data.run
    doc.section("appendix", "Appendix: log, boom, versions and parameters", folded=True)
    _recording_tables(doc, data)
    doc.section("appendix-boom", "Boom", 3).add(
        kv_table(readable_rows(run.get("boom") or {}, BOOM_LABELS) or [("boom", "not recorded")], "boom"))
    vers = run.get("versions") or {k: v for k, v in run.items() if "version" in k}
    doc.section("appendix-versions", "Versions", 3).add(
        Table(["package", "version"], [[k, str(v)] for k, v in vers.items()] or [["versions", "not recorded"]]))
    _run_tables(doc, data)
    _parameter_tables(doc, data)


def _recording_tables(doc, data: RunData) -> None:
    s = doc.section("appendix-recording", "Recording", 3)
    log_all = data.log_info
    skip = ("gaps", "warnings", "nan_counts", "sensor_check", "channel_info", "attrs", "units")
    pairs = [(LOG_LABELS.get(k, k.replace("_", " ")), _window_text(v) if k == "window" else v)
             for k, v in log_all.items() if k not in skip]
    if not pairs and data.log is not None:
        pairs = [("log file", data.log.meta.source), ("samples", data.log.n_samples),
                 ("duration / s", data.log.duration), ("rate / Hz", data.log.fs),
                 ("segment IMUs (N)", data.log.n_segments), ("TCP IMU", data.log.has_tcp)]
    s.add(kv_table(pairs, "recording"))
    units = log_all.get("units") or {}
    cols = (log_all.get("channel_info") or {}).get("columns") or []
    extra = [(f"unit of {k}", v) for k, v in units.items()]
    extra += [("recorded columns", ", ".join(map(str, cols)))] if cols else []
    extra += readable_rows({f"log attribute {k}": v for k, v in (log_all.get("attrs") or {}).items()})
    if extra:
        s.add(kv_table(extra, "recording details", collapsed=True))


def _window_text(win) -> str:
    if isinstance(win, dict) and {"start", "end"} <= set(win):
        return f"{fmt(win['start'], 6)} – {fmt(win['end'], 6)}"
    return fmt(win)


def _run_tables(doc, data: RunData) -> None:
    run = data.run
    s = doc.section("appendix-run", "Run", 3)
    cmd = run.get("command")
    pairs = [("date", run.get("date")), ("command", " ".join(map(str, cmd)) if isinstance(cmd, list) else cmd),
             ("pipelines", ", ".join(data.pipelines)), ("warm-up / s", data.warmup),
             ("ground truth", run.get("has_truth", data.truth_y is not None))]
    s.add(kv_table([(k, v) for k, v in pairs if v is not None], "run"))
    rt = run.get("runtime_s") or {}
    if rt:
        s.add(Table(["pipeline", "run time / s"], [[p, fmt(v, 6)] for p, v in rt.items()],
                    colors=row_colors(rt)))


def _parameter_tables(doc, data: RunData) -> None:
    s = doc.section("appendix-parameters", "Every parameter used", 3)
    prm = data.run.get("parameters") or (data.metrics or {}).get("parameters") or {}
    rows = []
    for p, block in prm.items():
        items = readable_rows(block) if isinstance(block, dict) else [("value", block)]
        rows += [[p, k, fmt(v, 8)] for k, v in items] or [[p, "(none)", "–"]]
    s.add(Table(["pipeline", "parameter", "value"], rows or [["–", "none recorded", "–"]]))
    if data.run.get("info"):
        rows = []
        for p, i in data.run["info"].items():
            items = readable_rows({k: v for k, v in i.items() if k != "parameters"}) if isinstance(i, dict) else []
            rows += [[p, k, fmt(v, 6)] for k, v in items]
        if rows:
            s.add(Table(["pipeline", "item", "value"], rows, collapsed=True,
                        caption="what each pipeline derived (error dynamics, NIS summary, final states)"))


# ---------------------------------------------------------------------------------------------
def build_report(run_dir, log=None, thresholds=None, force: bool = False, dpi: int = 100,
                 progress: Progress | None = None, reference=None) -> dict:
    """Write report.html, report.md and figures/*.png into the run folder ``run_dir``.

    ``log``: the run's SensorLog (re-read from run.json's path when None); ``reference``: the
    run's Reference (re-read from metrics.json's reference block when None); ``thresholds``: a
    :class:`Thresholds`, a TOML path, or None for the defaults. Existing report files are kept
    unless ``force``. ``progress(done, total, what)`` is called as each step starts (``done``
    steps finished; first (0, 1, "reading the run folder") while the total is not known yet:
    then every section and figure, writing the files) and once at the end (done == total).
    Returns {"html": path, "md": path, "figures": [paths]}.
    """
    run_dir = Path(run_dir)
    th = thresholds if isinstance(thresholds, Thresholds) else load_thresholds(thresholds)
    for name in REPORT_FILES:
        check_writable(run_dir / name, force)
    say = progress or (lambda done, total, what: None)
    say(0, 1, "reading the run folder")
    data = load_run_data(run_dir, log, reference)
    c = report_context(data, th, dpi)
    steps = report_steps(c)
    total = len(steps) + 2
    doc = _new_document(data)
    done = _run_steps(doc, c, steps, say, done=1, total=total)
    say(done, total, "writing report.html, report.md and figures/")
    figs = doc.figures()
    with atomic_dir(run_dir / "figures", force=True) as tmp:
        for f in figs:
            (tmp / f"{f.id}.png").write_bytes(f.png)
    write_text_atomic(run_dir / "report.md", render_markdown(doc), force)
    write_text_atomic(run_dir / "report.html", render_html(doc), force)
    say(total, total, "wrote report.html, report.md and figures/")
    return {"html": run_dir / "report.html", "md": run_dir / "report.md",
            "figures": [run_dir / figure_path(f) for f in figs]}
