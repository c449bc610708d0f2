"""Section 3 of a run's report, the figures: the TCP height (paper Fig. 8/12/14), each
segment's inclination (Fig. 10/11), the errors over time and their distribution, the spectra,
the gyro bias estimates and the EKF innovation statistics.
"""
from __future__ import annotations

import numpy as np

from tcpest.estimate.pipelines import PIPELINES
from tcpest.report import analysis
from tcpest.report import figures as F
from tcpest.report.blocks import add_figure, fmt, row_colors
from tcpest.report.context import ReportContext, inclination_inputs
from tcpest.report.document import Document, Table

#: How each kinematics model of run.json's boom.kinematics turns inclinations into the TCP.
KINEMATICS_TEXT = {"rigid": "rigid-body kinematics (eq. 22)",
                   "elastic": "elastic kinematics (the bending lines of the sagging segments, "
                              "docs/kinematics.md)"}


def figures_heading(doc: Document, c: ReportContext) -> None:
    doc.section("figures", "3 Figures")
    if c.log_note:
        doc.sections[-1].add(f"Inclination figures: {c.log_note}.")


def tcp_height_figure(doc, c: ReportContext) -> None:
    title = "TCP height, truth against the pipelines" if c.has_truth else "TCP height of the pipelines"
    inst = c.instrument
    ref = (inst.t, inst.y) if inst is not None else None
    if inst is not None:
        title = title.replace("TCP height", "TCP height, reference instrument (points)", 1)
    add_figure(doc, "fig-tcp-height", title,
               c.png(F.tcp_height(c.t, c.heights, c.truth, c.warmup, reference=ref)),
               tcp_height_caption(c))


def tcp_height_caption(c: ReportContext) -> str:
    """The TCP height figure's caption from the run's facts: its kinematics model, which
    pipelines fuse the TCP accelerometer, what the black line or the points are."""
    how = KINEMATICS_TEXT.get(c.run.settings.kinematics,
                              "kinematics (the run does not record which model)")
    fusing = [p for p in c.heights if p in PIPELINES and PIPELINES[p].tcp_accel]
    text = f"Paper Fig. 8, 12, 14: the pipelines' inclinations through the boom's {how}"
    if fusing:
        text += f", fused with the TCP accelerometer by {', '.join(fusing)}"
    if c.has_truth:
        text += "; black: the log's true TCP height (true_y_tcp)"
    if c.instrument is not None:
        text += "; points: the reference instrument on the log's clock"
    return text + "; shaded: warm-up."


def error_time_figure(doc, c: ReportContext) -> None:
    if c.against_reference:
        inst = c.instrument
        if inst is None:
            doc.sections[-1].add(f"Error figures: {c.instrument_note}.")
            return
        t, errors = inst.error_lines()
        # the warm-up starts at the log's first sample, the errors at the first reference time
        warm = max(c.t[0] + c.warmup - t[0], 0.0)
        add_figure(doc, "fig-error-time", "TCP height error over time at the reference's times",
                   c.png(F.error_over_time(t, errors, warm,
                                           title="TCP height error $\\hat y_T - y_{ref}$ per pipeline")),
                   f"{c.error_what}; every reference sample inside the log, lines broken at dropouts "
                   "and gaps; shaded: warm-up")
        return
    errors = {p: y - c.truth for p, y in c.heights.items()}
    add_figure(doc, "fig-error-time", "TCP height error over time",
               c.png(F.error_over_time(c.t, errors, c.warmup)), "estimate minus truth; shaded: warm-up")


def error_box_figure(doc, c: ReportContext) -> None:
    if c.against_reference:
        if c.instrument is None:
            return
        add_figure(doc, "fig-error-box", "TCP height error distribution per pipeline",
                   c.png(F.error_boxplot(c.instrument.errors)),
                   f"{c.error_what}, after the {c.warmup:g} s warm-up")
        return
    errors = {p: (y - c.truth)[c.after] for p, y in c.heights.items()}
    add_figure(doc, "fig-error-box", "TCP height error distribution per pipeline",
               c.png(F.error_boxplot(errors)), f"after the {c.warmup:g} s warm-up")


def psd_figure(doc, c: ReportContext) -> None:
    after, fs = c.after, c.fs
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


def bias_figure(doc, c: ReportContext) -> None:
    biases = c.run.estimates.channels(r"bias\d+")
    if not biases:
        doc.sections[-1].add("No pipeline in this run estimates a gyro bias (run observer or an EKF).")
        return
    per_seg: dict[int, dict[str, np.ndarray]] = {}
    for (name, p), v in biases.items():
        per_seg.setdefault(int(name[len("bias"):]), {})[p] = v
    names = list(dict.fromkeys(p for seg in per_seg.values() for p in seg))
    what = [", ".join(names) + " (each its gyro-bias estimate: the observer's state b_g of eq. "
            "27b, a Kalman filter's bias state)"]
    add_figure(doc, "fig-gyro-bias", "Gyro bias estimates over time",
               c.png(F.bias_over_time(c.t, dict(sorted(per_seg.items())), c.warmup)),
               f"per segment: {', '.join(what)}")


def inclination_figure(doc, c: ReportContext, i: int) -> None:
    a = inclination_inputs(c, i)
    title = f"Segment {i}: inclination" + (", accelerations and angular rate" if a["f_xi"] is not None
                                           else "")
    add_figure(doc, f"fig-inclination-seg{i}", title,
               c.png(F.segment_inclination(c.t, i, a["curves"], a["theta_true"], a["f_xi"],
                                           a["f_zeta"], a["omega"], c.warmup)),
               inclination_caption(a, c.log_note))


def inclination_caption(a: dict, log_note: str = "") -> str:
    """The inclination figure's caption from what it draws (``a``: :func:`inclination_inputs`)."""
    drawn = a["drawn"] + ["the log's true inclination (dashed)"] * (a["theta_true"] is not None)
    beneath = (["the measured specific forces"] * (a["f_xi"] is not None)
               + ["the gyro rate"] * (a["omega"] is not None))
    text = "paper Fig. 10/11: " + ", ".join(drawn)
    if beneath:
        return text + "; beneath " + " and ".join(beneath)
    return text + (f"; no raw-sensor panels: {log_note}" if log_note else "")


def nis_blocks(doc, c: ReportContext) -> None:
    """EKF innovation statistics: the EKF's own NIS summary (run.json info) and running means."""
    s = doc.section("ekf-innovation", "EKF innovation statistics", 3)
    rows, norm, dofs = [], {}, []
    w = max(1, int(round(10.0 * c.fs)))
    for (_, p), v in c.nis.items():
        st = c.run.info.pipeline_info.get(p, {}).get("nis") or {}  # the EKF's own summary
        dof = st.get("expected_mean") or st.get("dof") or 1.0
        dofs.append(dof)
        mb = st.get("mean_bounds_95_correlated") or st.get("mean_bounds_95") or [None, None]
        verdict = ("–" if st.get("mean") is None or mb[0] is None else
                   "consistent" if mb[0] <= st["mean"] <= mb[1] else
                   "innovations smaller than predicted (filter pessimistic)" if st["mean"] < mb[0] else
                   "innovations larger than predicted (filter optimistic)")
        rows.append([p, fmt(st.get("samples")), fmt(dof), fmt(st.get("mean")),
                     f"{fmt(mb[0])} – {fmt(mb[1])}", fmt(100 * st["fraction_inside_95"], 3)
                     if "fraction_inside_95" in st else "–", verdict])
        norm[p] = analysis.running_mean(v / dof, w)
    s.add(Table(["pipeline", "samples", "dof (mean)", "mean NIS",
                 "95 % band of the mean (correlated samples)",
                 "% samples inside 95 %", "verdict"], rows,
                caption="normalised innovation squared over the whole log (tcpest.estimate.nis."
                        "nis_summary); a consistent filter has mean NIS = dof and 95 % of samples "
                        "inside the per-sample chi-square interval; the band of the mean counts "
                        "the innovations' correlation (pumping) by their effective number of "
                        "independent samples", colors=row_colors(norm)))
    band = analysis.nis_window_band(w, float(np.mean(dofs))) if dofs else None
    add_figure(doc, "fig-nis", "EKF normalised innovation squared over time",
               c.png(F.nis_over_time(c.t, norm, band)), "running mean over 10 s of NIS / dof")
