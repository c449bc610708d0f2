"""Section 4 of a run's report, data quality: the time base's sample intervals, the sensor
check, the IMU calibration the run applied, channels, gaps, NaN counts, warnings; and, for a
run against a reference instrument, that instrument and its clock alignment.
"""
from __future__ import annotations


import numpy as np

from tcpest.report import analysis
from tcpest.report import figures as F
from tcpest.report.blocks import add_figure, fmt, kv_table
from tcpest.report.context import ReportContext
from tcpest.report.document import Document, Table

#: Verdict of a sensor-configuration check -> colour band.
CHECK_BANDS = {"ok": "green", "warning": "orange", "error": "red"}


def data_quality(doc: Document, c: ReportContext) -> None:
    """Sample intervals and jitter, time base and window, sensor check, channels, gaps, NaNs, warnings."""
    s = doc.section("data-quality", "4 Data quality")
    rec = c.run.info.log
    q = c.meta if c.meta is not None else rec  # the log as read now, else as run.json records it
    gap = analysis.gap_mask(c.t.size - 1, [g.index for g in q.gaps if g.index is not None])
    st = analysis.sample_interval_stats(c.t, c.meta.dt if c.meta is not None else None, gap=gap)
    add_figure(doc, "fig-sample-intervals", "Sample-interval histogram",
               c.png(F.sample_intervals(np.diff(c.t), st["nominal_s"], gap)),
               "intervals of the time base the estimators ran on; a uniform time base is one bar, "
               "jitter spreads it, the gaps of the gap table below are counted in the legend")
    s.add(_interval_table(st))
    if q.time_base:
        s.add(f"Time base: {q.time_base}")
    if rec.window is not None:
        s.add(f"Time window: the run used {fmt(rec.window.start, 6)} s to {fmt(rec.window.end, 6)} "
              "s of the recording.")
    s.add(_sensor_check_block(rec.sensor_check))
    s.add(calibration_table(c.run.calibration, c.run.calibration_source))
    channels = q.channel_info.get("channels") or {}  # the reader's own per-channel record
    if channels:
        s.add(_channel_table(channels))
    s.add(_gap_table(q.gaps) if q.gaps else "Gaps: none.")
    nz = {k: v for k, v in (q.nan_counts or {}).items() if v}
    if nz:
        s.add(Table(["channel", "NaN/inf samples"], [[k, fmt(v)] for k, v in nz.items()],
                    caption="NaN counts per channel"))
    else:
        s.add("NaN counts: none in any channel." if q.nan_counts is not None else "NaN counts: not recorded.")
    if q.warnings:
        s.add(Table(["plausibility / ingest warning"], [[w] for w in q.warnings]))
    else:
        s.add("Plausibility warnings from ingest: none.")


def reference_quality(doc: Document, c: ReportContext) -> None:
    """The reference instrument: its rate, gaps, noise and samples used; the clock alignment
    (correlation against lag with the chosen peak, window offsets and drift)."""
    blk, al = c.run.reference, c.run.alignment
    q = blk.quality
    s = doc.section("reference-quality", "Reference instrument and clock alignment", 3)
    s.add(kv_table([
        ("reference file", blk.file), ("SHA-256", blk.sha256),
        ("rows / samples read / skipped (NaN)", f"{fmt(blk.rows)} / {fmt(blk.samples_read)} / "
                                                f"{fmt(blk.skipped)}"),
        ("median rate / Hz", blk.rate_hz),
        ("median / longest step / s", f"{fmt(blk.step_median_s, 4)} / {fmt(blk.step_max_s, 4)}"),
        ("dropouts (steps > 3 median steps)", len(blk.gaps)),
        ("noise / mm (3-point estimate, an upper bound)",
         fmt(1e3 * blk.noise_m) if blk.noise_m is not None else None),
        ("samples used / in the warm-up / outside the log / in log gaps",
         " / ".join(fmt(v) for v in (blk.samples_used, blk.samples_in_warmup,
                                     blk.samples_outside_log, blk.samples_in_log_gaps))),
        ("span on the log's clock / s", f"{fmt(blk.t_log_start, 6)} – {fmt(blk.t_log_end, 6)}")],
        "reference", 6))
    s.add(_alignment_table(al, q))
    for w in q.warnings:
        s.add(f"!{w}")
    if al.lags_s is not None and al.lags_s.size:
        add_figure(doc, "fig-alignment", "Clock alignment of the reference",
                   c.png(F.alignment_curve(al.lags_s, al.corr, al.offset_s, al.method,
                                           (q.runner_up_lag_s, q.runner_up_corr), q.windows,
                                           al.drift_ppm, al.pivot_s)),
                   f"correlation of the reference height with the lag-free height estimate "
                   f"({q.height}) against t_log - t_ref; the dashed line is the offset used"
                   + ("; below: the offset of each window and the clock model"
                      if any(w.offset_s is not None for w in q.windows) else ""))
    elif q.check_status == "failed":
        s.add(f"The automatic check of the given offset could not run: {q.check_reason}")
    inst = c.instrument
    if inst is not None and inst.t_ref is not None and inst.t_ref.size > 2:
        d = np.diff(inst.t_ref)
        add_figure(doc, "fig-reference-intervals", "Sample intervals of the reference",
                   c.png(F.sample_intervals(d, float(np.median(d)), inst.dropouts(), "dropouts",
                                            "Sample-interval histogram of the reference's clock")),
                   "intervals of the reference's own time stamps; the dropouts of the table "
                   "above (steps > 3 median steps) are counted in the legend")
    elif c.instrument_note:
        s.add(f"!{c.instrument_note}")
    if blk.gaps:
        s.add(Table(["t before / s", "t after / s", "duration / s"],
                    [[fmt(g.t_before, 6), fmt(g.t_after, 6), fmt(g.t_after - g.t_before, 4)]
                     for g in blk.gaps],
                    caption="dropouts of the reference (its own clock): no statistic "
                            "interpolates across them", collapsed=len(blk.gaps) > 10))


def _alignment_table(al, q) -> Table:
    rows = [("how the offset was obtained", "automatic (correlation)" if al.method == "auto"
             else "given (--time-offset)"),
            ("time offset t_log - t_ref / s", fmt(al.offset_s, 6)),
            ("clock drift / ppm", fmt(al.drift_ppm, 4)),
            ("drift", q.drift or "–")]
    if al.method == "auto":
        rows += [("peak correlation r", fmt(q.peak_corr, 6)),
                 ("runner-up peak: offset / s, r", f"{fmt(q.runner_up_lag_s, 3)}, "
                                                   f"{fmt(q.runner_up_corr, 4)}"),
                 ("uniqueness margin (residual variance ratio, needs >= "
                  f"{fmt(q.min_margin)})", fmt(q.margin, 4)),
                 ("overlap / s", fmt(q.overlap_s, 4)),
                 ("windows used", f"{sum(w.used for w in q.windows)} of {len(q.windows)}"),
                 ("residual lag std of the windows / ms",
                  fmt(1e3 * q.residual_lag_std_s) if q.residual_lag_std_s is not None else "–")]
    else:
        rows += [("automatic check", q.check_status or "–"),
                 ("offset found by the check / s", fmt(q.check_offset_s, 6))]
    return Table(["alignment", "value"], [[k, str(v)] for k, v in rows],
                 caption="clock alignment t_log = t_ref + offset + drift (t_ref - pivot) "
                         "(docs/field.md)")


def _sensor_check_block(checks) -> Table | str:
    """The per-IMU sensor-configuration check of run.json (imu, verdict, gain, coherence, message)."""
    if not checks:
        return "Sensor-configuration check: not recorded for this run."
    rows, classes = [], []
    for ch in checks:
        verdict = ch.verdict or "no verdict"
        rows.append([ch.imu or "–", verdict, fmt(ch.gain, 4), fmt(ch.coherence, 4), ch.message or ""])
        classes.append(["", CHECK_BANDS.get(verdict, ""), "", "", ""])
    return Table(["IMU", "verdict", "gain", "coherence", "message"], rows, classes,
                 caption="sensor-configuration check per IMU: the gyro against the rate of its own "
                         "accelerometer inclination, as recorded by the run")


def calibration_table(cal, source: str = "") -> Table | str:
    """The IMU mounting calibration the run applied (``cal``: a :class:`tcpest.boom.Calibration`
    from run.json's log.attrs, written by tcpest calibrate into the boom file ``source``):
    offsets with standard errors, base height, the residual of every still pose it was fitted
    on (docs/calibration.md). Each parameter says whether the calibration fitted it or it is
    the boom file's value."""
    if cal is None:
        return "IMU mounting calibration: none applied (the boom file has no [calibration])."
    status = lambda name, kept="the boom file's value": (
        "not recorded" if not cal.fitted else
        "fitted" if name in cal.fitted else f"not fitted ({kept})")
    se = cal.imu_offsets_se_deg or [None] * len(cal.imu_offsets_deg)
    rows = [[f"IMU {i} offset / deg", fmt(v, 4), fmt(e), status(f"offset{i}")]
            for i, (v, e) in enumerate(zip(cal.imu_offsets_deg, se), 1)]
    tcp = status("tcp_offset", "none applied" if not cal.tcp_imu_offset_deg else
                 "the boom file's value")
    rows.append(["TCP IMU offset / deg", fmt(cal.tcp_imu_offset_deg, 4),
                 fmt(cal.tcp_imu_offset_se_deg), tcp])
    tilt = lambda name: getattr(cal, name, None)  # 3-axis IMUs (a Calibration may not have them)
    for kind in ("roll", "yaw"):  # out of the boom plane
        vals, errs = tilt(f"imu_{kind}_deg") or (), tilt(f"imu_{kind}_se_deg") or ()
        rows += [[f"IMU {i} {kind} / deg", fmt(v, 4), fmt(errs[i - 1] if errs else None),
                  status(f"{kind}{i}")] for i, v in enumerate(vals, 1)]
        if tilt(f"tcp_imu_{kind}_deg") is not None:
            rows.append([f"TCP IMU {kind} / deg", fmt(tilt(f"tcp_imu_{kind}_deg"), 4),
                         fmt(tilt(f"tcp_imu_{kind}_se_deg")), status(f"tcp_{kind}")])
    base = status("base_height")
    if base == "fitted" and cal.base_height_input_m is not None:
        base += f" (the boom file said {fmt(cal.base_height_input_m, 4)} m)"
    rows.append(["base height / m", fmt(cal.base_height_m, 4), fmt(cal.base_height_se_m), base])
    if cal.base_x_m is not None:
        rows.append(["reference's x of joint 1 / m", fmt(cal.base_x_m, 4), fmt(cal.base_x_se_m),
                     status("base_x") + "; reported, not applied"])
    rows.append(["residual RMS before / after / mm",
                 f"{_mm(cal.rms_before_m)} / {_mm(cal.rms_after_m)}", "", ""])
    for k, p in enumerate(cal.pose, 1):
        rows.append([f"pose {k} ({p.log} {fmt(p.t_start, 5)}-{fmt(p.t_end, 5)} s) residual y / x / mm",
                     f"{_mm(p.residual_y_m)} / {_mm(p.residual_x_m)}", "", ""])
    files = ", ".join(f.name or "" for f in cal.file)
    return Table(["IMU mounting calibration", "value", "std. error", "status"], rows,
                 caption=f"applied from {source or 'the boom file'} (fitted {cal.date} by tcpest "
                         f"{cal.version} on {cal.poses} still poses of "
                         f"{files or 'unrecorded files'}); "
                         "every IMU's specific force is rotated by -offset before the pipelines"
                         + (" (3-axis IMUs: by roll and yaw too)" if tilt("imu_roll_deg")
                            or tilt("imu_yaw_deg") else "")
                         + "; status: fitted by the calibration, or not fitted (the value in use)")


def _mm(v: float | None) -> str:
    """A length in m as mm with 3 significant digits ("–" when missing)."""
    return fmt(1e3 * v if v is not None else None, 3)


def _interval_table(st: dict) -> Table:
    return Table(["quantity", "value"],
                 [["nominal interval / ms", fmt(1e3 * st["nominal_s"], 4)],
                  ["median / min / max interval / ms", " / ".join(fmt(1e3 * st[k], 4)
                                                                  for k in ("median_s", "min_s", "max_s"))],
                  ["rate jitter (std of interval deviation) / ms", fmt(1e3 * st["jitter_std_s"], 4)],
                  ["max |interval deviation| / ms", fmt(1e3 * st["jitter_max_abs_s"], 4)],
                  ["gaps (as in the gap table)", fmt(st["gaps"])]],
                 caption="rate jitter")


#: Readable column names of the per-channel ingest table.
CHANNEL_COLUMNS = {"samples": "samples", "rate_hz": "rate / Hz", "max_jitter_s": "max jitter / s",
                   "gaps": "gaps", "start": "start / s", "end": "end / s"}


def _channel_table(chinfo: dict) -> Table:
    """The reader's per-channel record (LogMeta.channel_info["channels"]: name -> facts)."""
    keys = [k for k in CHANNEL_COLUMNS if any(k in v for v in chinfo.values())]
    return Table(["recorded channel"] + [CHANNEL_COLUMNS[k] for k in keys],
                 [[name] + [fmt(v.get(k), 6) for k in keys] for name, v in chinfo.items()],
                 caption="per recorded channel as ingested (max jitter: largest deviation of "
                         "a raw stamp interval from the channel's median period)")


def _gap_table(gaps: list) -> Table:
    return Table(["first sample after", "t before / s", "t after / s", "duration / s"],
                 [[fmt(g.index), fmt(g.t_before, 6), fmt(g.t_after, 6), fmt(g.duration, 4)]
                  for g in gaps],
                 caption="gaps: every estimator restarts after a gap")
