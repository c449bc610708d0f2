"""Section 4 of a run's report, data quality: the time base's sample intervals, the sensor
check, the IMU calibration the run applied, channels, gaps, NaN counts, warnings; and, for a
run against a reference instrument, that instrument and its clock alignment.
"""
from __future__ import annotations

import math

import numpy as np

from tcpest.evaluate.reference_view import reference_block
from tcpest.report import analysis
from tcpest.report import figures as F
from tcpest.report.blocks import add_figure, fmt, kv_table
from tcpest.report.context import ReportContext, RunData
from tcpest.report.document import Document, Table

#: Verdict of a sensor-configuration check -> colour band.
CHECK_BANDS = {"ok": "green", "warning": "orange", "error": "red"}


def data_quality(doc: Document, c: ReportContext) -> None:
    """Sample intervals and jitter, time base and window, sensor check, channels, gaps, NaNs, warnings."""
    data = c.data
    s = doc.section("data-quality", "4 Data quality")
    meta = data.log.meta if data.log is not None else None
    q = _quality_record(data)
    gap = analysis.gap_mask(c.t.size - 1, [g.get("index") for g in q["gaps"]
                                           if isinstance(g, dict) and g.get("index") is not None])
    st = analysis.sample_interval_stats(c.t, meta.dt if meta is not None else None, gap=gap)
    add_figure(doc, "fig-sample-intervals", "Sample-interval histogram",
               c.png(F.sample_intervals(np.diff(c.t), st.get("nominal_s", 0.01), gap)),
               "intervals of the time base the estimators ran on; a uniform time base is one bar, "
               "jitter spreads it, the gaps of the gap table below are counted in the legend")
    s.add(_interval_table(st))
    if q["time_base"]:
        s.add(f"Time base: {q['time_base']}")
    win = data.log_info.get("window")
    if isinstance(win, dict) and {"start", "end"} <= set(win):
        s.add(f"Time window: the run used {fmt(win['start'], 6)} s to {fmt(win['end'], 6)} s of the recording.")
    s.add(_sensor_check_block(data.log_info.get("sensor_check")))
    attrs = (data.log.meta.attrs if data.log is not None else data.log_info.get("attrs")) or {}
    s.add(calibration_table(attrs.get("calibration")))
    if q["channels"]:
        s.add(_channel_table(q["channels"]))
    s.add(_gap_table(q["gaps"]) if q["gaps"] else "Gaps: none.")
    nz = {k: v for k, v in (q["nans"] or {}).items() if v}
    if nz:
        s.add(Table(["channel", "NaN/inf samples"], [[k, fmt(v)] for k, v in nz.items()],
                    caption="NaN counts per channel"))
    else:
        s.add("NaN counts: none in any channel." if q["nans"] is not None else "NaN counts: not recorded.")
    if q["warnings"]:
        s.add(Table(["plausibility / ingest warning"], [[w] for w in q["warnings"]]))
    else:
        s.add("Plausibility warnings from ingest: none.")


def reference_quality(doc: Document, c: ReportContext) -> None:
    """The reference instrument: its rate, gaps, noise and samples used; the clock alignment
    (correlation against lag with the chosen peak, window offsets and drift)."""
    blk = reference_block(c.data.metrics) or {}
    q = blk.get("quality") or {}
    s = doc.section("reference-quality", "Reference instrument and clock alignment", 3)
    step = blk.get("step_s") or {}
    s.add(kv_table([
        ("reference file", blk.get("file")), ("SHA-256", blk.get("sha256")),
        ("rows / samples read / skipped (NaN)", f"{fmt(blk.get('rows'))} / "
         f"{fmt(blk.get('samples_read'))} / {fmt(blk.get('skipped'))}"),
        ("median rate / Hz", blk.get("rate_hz")),
        ("median / longest step / s", f"{fmt(step.get('median'), 4)} / {fmt(step.get('max'), 4)}"),
        ("dropouts (steps > 3 median steps)", len(blk.get("gaps") or [])),
        ("noise / mm (3-point estimate, an upper bound)", fmt(1e3 * blk["noise_m"])
         if isinstance(blk.get("noise_m"), (int, float)) else None),
        ("samples used / in the warm-up / outside the log / in log gaps",
         " / ".join(fmt(blk.get(k)) for k in ("samples_used", "samples_in_warmup",
                                                "samples_outside_log", "samples_in_log_gaps"))),
        ("span on the log's clock / s", f"{fmt(blk.get('t_log_start'), 6)} – "
                                        f"{fmt(blk.get('t_log_end'), 6)}")], "reference", 6))
    s.add(_alignment_table(blk, q))
    for w in q.get("warnings") or []:
        s.add(f"!{w}")
    curve = blk.get("curve") or {}
    if curve.get("lags_s"):
        runner = (q.get("runner_up_lag_s"), q.get("runner_up_corr"))
        add_figure(doc, "fig-alignment", "Clock alignment of the reference",
                   c.png(F.alignment_curve(curve["lags_s"], curve["corr"], blk["time_offset_s"],
                                           blk.get("method", "auto"), runner, q.get("windows"),
                                           blk.get("drift_ppm") or 0.0, blk.get("pivot_s") or 0.0)),
                   f"correlation of the reference height with the lag-free height estimate "
                   f"({q.get('height', 'zero_phase_height')}) against t_log - t_ref; the dashed line is "
                   "the offset used" + ("; below: the offset of each window and the clock model"
                                        if any("offset_s" in w for w in q.get("windows") or []) else ""))
    elif (q.get("check") or {}).get("status") == "failed":
        s.add(f"The automatic check of the given offset could not run: {q['check']['reason']}")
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
    gaps = blk.get("gaps") or []
    if gaps:
        s.add(Table(["t before / s", "t after / s", "duration / s"],
                    [[fmt(g.get("t_before"), 6), fmt(g.get("t_after"), 6),
                      fmt(float(g["t_after"]) - float(g["t_before"]), 4)] for g in gaps],
                    caption="dropouts of the reference (its own clock): no statistic "
                            "interpolates across them", collapsed=len(gaps) > 10))


def _alignment_table(blk: dict, q: dict) -> Table:
    used = [w for w in q.get("windows") or [] if w.get("used")]
    rows = [("how the offset was obtained", "automatic (correlation)" if blk.get("method") == "auto"
             else "given (--time-offset)"),
            ("time offset t_log - t_ref / s", fmt(blk.get("time_offset_s"), 6)),
            ("clock drift / ppm", fmt(blk.get("drift_ppm"), 4)),
            ("drift", q.get("drift") or "–")]
    if blk.get("method") == "auto":
        rows += [("peak correlation r", fmt(q.get("peak_corr"), 6)),
                 ("runner-up peak: offset / s, r", f"{fmt(q.get('runner_up_lag_s'), 3)}, "
                                                   f"{fmt(q.get('runner_up_corr'), 4)}"),
                 ("uniqueness margin (residual variance ratio, needs >= "
                  f"{fmt(q.get('min_margin'))})", fmt(q.get("margin"), 4)),
                 ("overlap / s", fmt(q.get("overlap_s"), 4)),
                 ("windows used", f"{len(used)} of {len(q.get('windows') or [])}"),
                 ("residual lag std of the windows / ms",
                  fmt(1e3 * q["residual_lag_std_s"]) if q.get("residual_lag_std_s") is not None
                  else "–")]
    else:
        chk = q.get("check") or {}
        rows += [("automatic check", chk.get("status", "–")),
                 ("offset found by the check / s", fmt(chk.get("auto_offset_s"), 6))]
    return Table(["alignment", "value"], [[k, str(v)] for k, v in rows],
                 caption="clock alignment t_log = t_ref + offset + drift (t_ref - pivot) "
                         "(docs/field.md)")


def _sensor_check_block(checks) -> Table | str:
    """The per-IMU sensor-configuration check of run.json (imu, verdict, gain, coherence, message)."""
    if not isinstance(checks, list) or not checks:
        return "Sensor-configuration check: not recorded for this run."
    rows, classes = [], []
    for ch in checks:
        ch = ch if isinstance(ch, dict) else {"message": str(ch)}
        verdict = str(ch.get("verdict", "no verdict"))
        rows.append([str(ch.get("imu", "–")), verdict, fmt(ch.get("gain"), 4), fmt(ch.get("coherence"), 4),
                     str(ch.get("message", ""))])
        classes.append(["", CHECK_BANDS.get(verdict, ""), "", "", ""])
    return Table(["IMU", "verdict", "gain", "coherence", "message"], rows, classes,
                 caption="sensor-configuration check per IMU: the gyro against the rate of its own "
                         "accelerometer inclination, as recorded by the run")


def calibration_table(cal) -> Table | str:
    """The IMU mounting calibration the run applied (run.json log.attrs.calibration, written by
    tcpest calibrate into the boom file): offsets with standard errors, base height, the
    residual of every still pose it was fitted on (docs/calibration.md). Each parameter says
    whether the calibration fitted it or it is the boom file's value."""
    if not isinstance(cal, dict) or "imu_offsets_deg" not in cal:
        return "IMU mounting calibration: none applied (the boom file has no [calibration])."
    fitted = cal.get("fitted")
    status = lambda name, kept="the boom file's value": (
        "not recorded" if not isinstance(fitted, list) else
        "fitted" if name in fitted else f"not fitted ({kept})")
    se = cal.get("imu_offsets_se_deg") or [None] * len(cal["imu_offsets_deg"])
    rows = [[f"IMU {i} offset / deg", fmt(v, 4), fmt(e), status(f"offset{i}")]
            for i, (v, e) in enumerate(zip(cal["imu_offsets_deg"], se), 1)]
    tcp = status("tcp_offset", "none applied" if not cal.get("tcp_imu_offset_deg") else
                 "the boom file's value")
    rows.append(["TCP IMU offset / deg", fmt(cal.get("tcp_imu_offset_deg", 0.0), 4),
                 fmt(cal.get("tcp_imu_offset_se_deg")), tcp])
    for kind in ("roll", "yaw"):  # 3-axis IMUs: out of the boom plane
        vals, errs = cal.get(f"imu_{kind}_deg") or [], cal.get(f"imu_{kind}_se_deg") or []
        rows += [[f"IMU {i} {kind} / deg", fmt(v, 4), fmt(errs[i - 1] if errs else None),
                  status(f"{kind}{i}")] for i, v in enumerate(vals, 1)]
        if f"tcp_imu_{kind}_deg" in cal:
            rows.append([f"TCP IMU {kind} / deg", fmt(cal[f"tcp_imu_{kind}_deg"], 4),
                         fmt(cal.get(f"tcp_imu_{kind}_se_deg")), status(f"tcp_{kind}")])
    base = status("base_height")
    if base == "fitted" and cal.get("base_height_input_m") is not None:
        base += f" (the boom file said {fmt(cal['base_height_input_m'], 4)} m)"
    rows.append(["base height / m", fmt(cal.get("base_height_m"), 4),
                 fmt(cal.get("base_height_se_m")), base])
    if cal.get("base_x_m") is not None:
        rows.append(["reference's x of joint 1 / m", fmt(cal["base_x_m"], 4),
                     fmt(cal.get("base_x_se_m")), status("base_x") + "; reported, not applied"])
    rows.append(["residual RMS before / after / mm",
                 f"{fmt(1e3 * cal.get('rms_before_m', math.nan), 3)} / "
                 f"{fmt(1e3 * cal.get('rms_after_m', math.nan), 3)}", "", ""])
    for k, p in enumerate(cal.get("pose") or [], 1):
        rows.append([f"pose {k} ({p.get('log', '')} {fmt(p.get('t_start'), 5)}-"
                     f"{fmt(p.get('t_end'), 5)} s) residual y / x / mm",
                     f"{fmt(1e3 * p.get('residual_y_m', math.nan), 3)} / "
                     f"{fmt(1e3 * p['residual_x_m'], 3) if 'residual_x_m' in p else '–'}", "", ""])
    files = ", ".join(f.get("name", "") for f in cal.get("file") or [])
    return Table(["IMU mounting calibration", "value", "std. error", "status"], rows,
                 caption=f"applied from {cal.get('source', 'the boom file')} (fitted "
                         f"{cal.get('date', '')} by tcpest {cal.get('version', '')} on "
                         f"{cal.get('poses', '?')} still poses of {files or 'unrecorded files'}); "
                         "every IMU's specific force is rotated by -offset before the pipelines"
                         + (" (3-axis IMUs: by roll and yaw too)" if "imu_roll_deg" in cal
                            or "imu_yaw_deg" in cal else "") + "; status: fitted by the calibration, or not fitted (the value in use)")


def _quality_record(data: RunData) -> dict:
    """Gaps, NaN counts, warnings, time base and channel info: from the log, else run.json."""
    meta = data.log.meta if data.log is not None else None
    info = data.log_info
    if meta is not None:
        q = {"gaps": [{"index": g.index, "t_before": g.t_before, "t_after": g.t_after} for g in meta.gaps],
             "nans": meta.nan_counts, "warnings": list(meta.warnings), "time_base": meta.time_base}
    else:
        q = {"gaps": info.get("gaps") or data.run.get("gaps") or [],
             "nans": info.get("nan_counts", data.run.get("nan_counts")),
             "warnings": list(info.get("warnings") or data.run.get("warnings") or []),
             "time_base": info.get("time_base", "")}
    q["channels"] = ((meta.channel_info if meta is not None else info.get("channel_info")) or {}).get("channels") or {}
    return q


def _interval_table(st: dict) -> Table:
    return Table(["quantity", "value"],
                 [["nominal interval / ms", fmt(1e3 * st.get("nominal_s", math.nan), 4)],
                  ["median / min / max interval / ms", " / ".join(fmt(1e3 * st.get(k, math.nan), 4)
                                                                  for k in ("median_s", "min_s", "max_s"))],
                  ["rate jitter (std of interval deviation) / ms", fmt(1e3 * st.get("jitter_std_s", 0), 4)],
                  ["max |interval deviation| / ms", fmt(1e3 * st.get("jitter_max_abs_s", 0), 4)],
                  ["gaps (as in the gap table)", fmt(st.get("gaps", 0))]],
                 caption="rate jitter")


#: Readable column names of the per-channel ingest table.
CHANNEL_COLUMNS = {"samples": "samples", "rate_hz": "rate / Hz", "max_jitter_s": "max jitter / s",
                   "gaps": "gaps", "start": "start / s", "end": "end / s"}


def _channel_table(chinfo: dict) -> Table:
    keys = [k for k in CHANNEL_COLUMNS if any(isinstance(v, dict) and k in v for v in chinfo.values())]
    return Table(["recorded channel"] + [CHANNEL_COLUMNS[k] for k in keys],
                 [[name] + [fmt(v.get(k), 6) for k in keys] for name, v in chinfo.items()
                  if isinstance(v, dict)],
                 caption="per recorded channel as ingested (max jitter: largest deviation of "
                         "a raw stamp interval from the channel's median period)")


def _gap_table(gaps: list) -> Table:
    rows = []
    for g in gaps:
        g = g if isinstance(g, dict) else {"index": g[0], "t_before": g[1], "t_after": g[2]}
        rows.append([fmt(g.get("index")), fmt(g.get("t_before"), 6), fmt(g.get("t_after"), 6),
                     fmt(float(g.get("t_after", 0)) - float(g.get("t_before", 0)), 4)])
    return Table(["first sample after", "t before / s", "t after / s", "duration / s"], rows,
                 caption="gaps: every estimator restarts after a gap")
