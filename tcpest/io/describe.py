"""``describe``: what ``tcpest info --json`` prints about a log or any MCAP file."""
from __future__ import annotations

import os
import warnings

import numpy as np
from mcap.well_known import MessageEncoding

from tcpest.errors import TcpestError
from tcpest.io import can_log, mdf_log
from tcpest.io.mcap_scan import scan, scan_parts
from tcpest.io.reader import BUS_FORMATS, read_log, sniff_format
from tcpest.io.rosbag2 import bag_parts, part_summary
from tcpest.log import AXES3

MAX_GAPS_LISTED = 20


def _mcap_summary(res) -> dict:
    chans = []
    for cid, ch in sorted(res.channels.items()):
        sc = res.schemas.get(ch.schema_id)
        n = res.counts.get(cid, 0)
        tr = res.time_range.get(cid)
        span = (tr[1] - tr[0]) * 1e-9 if tr else 0.0
        chans.append({"id": cid, "topic": ch.topic, "message_encoding": ch.message_encoding,
                      "schema": sc.name if sc else None,
                      "schema_encoding": sc.encoding if sc else None,
                      "messages": n,
                      "rate_hz": (n - 1) / span if n > 1 and span > 0 else None,
                      "start_ns": tr[0] if tr else None, "end_ns": tr[1] if tr else None})
    return {"profile": res.profile, "library": res.library, "complete": res.damage is None,
            "footer": res.footer, "chunks": res.chunks, "compression": sorted(res.compressions),
            "message_count": res.n_messages, "channels": chans,
            "schemas": [{"id": s.id, "name": s.name, "encoding": s.encoding}
                        for s in sorted(res.schemas.values(), key=lambda s: s.id)],
            "attachments": [{"name": a[0], "media_type": a[1], "bytes": a[2]} for a in res.attachments],
            "metadata": [{"name": m[0], "keys": sorted(m[1])} for m in res.metadata]}


def log_summary(log) -> dict:
    """Summary of a SensorLog: duration, rate, roles, gaps, NaN counts, truth, warnings."""
    m = log.meta
    cols = log.columns()
    gaps = m.gaps
    return {
        "format": m.format, "samples": log.n_samples, "duration_s": log.duration,
        "t_start": float(log.t[0]) if log.n_samples else None,
        "t_end": float(log.t[-1]) if log.n_samples else None,
        "rate_hz": m.fs, "dt_s": m.dt, "segments": log.n_segments,
        "roles": m.channel_info.get("roles") or {
            **{f"seg{i}": [f"imu{i}_f_xi", f"imu{i}_f_zeta", f"imu{i}_omega"]
               for i in range(1, log.n_segments + 1)},
            **({"tcp": [c for c in ("tcp_f_xi", "tcp_f_zeta", "tcp_omega") if c in cols]}
               if log.has_tcp else {})},
        "tcp": log.has_tcp, "tcp_omega": log.tcp_omega is not None,
        "axes3": axes3_summary(log),
        "slew_channels": [c for c in ("slew_rate", "slew_angle") if c in log.extra],
        "truth": log.has_truth, "truth_columns": sorted(log.truth),
        "extra_columns": sorted(log.extra),
        "gap_count": len(gaps),
        "gap_total_s": float(sum(g.duration for g in gaps)),
        "gaps": [{"index": g.index, "t_before": g.t_before, "t_after": g.t_after,
                  "duration_s": g.duration} for g in gaps[:MAX_GAPS_LISTED]],
        "nan_counts": {k: v for k, v in m.nan_counts.items() if v},
        "time_base": m.time_base, "units": m.units, "input_units": m.attrs.get("input_units"),
        "channels": m.channel_info.get("channels", {}),
        "warnings": list(m.warnings),
        "sensor_check": list(m.sensor_check),
        "slew_check": m.attrs.get("slew_check"),
        "window": m.window,
        "ranges": {k: [float(np.nanmin(v)), float(np.nanmax(v))] if np.isfinite(v).any() else None
                   for k, v in cols.items() if k != "t"},
    }


def axes3_summary(log) -> dict:
    """Which 3-axis channels (tcpest.log.AXES3) the segment IMUs and the TCP IMU carry:
    {"segments": [kinds], "tcp": [kinds]}, empty lists for planar IMUs."""
    return {"segments": [k for k in AXES3 if getattr(log, k) is not None],
            "tcp": [k for k in AXES3 if getattr(log, f"tcp_{k}") is not None]}


def describe(path, boom=None, *, accel_units: str | None = None, gyro_units: str | None = None,
             start=None, end=None) -> dict:
    """Describe a CSV log, a rosbag2 folder, any MCAP file (IMU log or not) or a bus recording
    (CAN, MDF) as a JSON-ready dict.

    MCAP files and rosbag2 folders always get the topic/schema/count listing (folders also their
    parts: file, messages, time span), CAN recordings the id table (``can``: messages and
    signals of the boom's databases, which it maps, rates, lost frames, error and remote frames),
    MDF files their channel groups (``mdf``, with the id table of CAN bus logging); if the file
    can be read as a sensor log its summary is added (``log``), else ``log_error``. The sensor
    check reports, it never refuses (``sensor_check="warn"``). CSV errors raise.
    """
    fmt = sniff_format(path)
    kw = dict(accel_units=accel_units, gyro_units=gyro_units, start=start, end=end,
              sensor_check="warn")
    out = {"file": str(path), "container": fmt,
           "size_bytes": os.path.getsize(path) if fmt != "rosbag2" else None}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if fmt == "csv":
            log = read_log(path, boom, **kw)
            out["format"] = "csv"
            out["log"] = log_summary(log)
            out["warnings"] = list(log.meta.warnings)
            return out
        if fmt in BUS_FORMATS:
            return _describe_bus(path, fmt, boom, kw, out)
        if fmt == "rosbag2":
            parts = bag_parts(path)
            res, part_res = scan_parts(parts.files, name=path)
            out["size_bytes"] = res.size
            out["rosbag2"] = {"order": parts.order, "metadata": parts.metadata is not None,
                              "parts": [part_summary(r) for r in part_res], "listed": parts.listed}
            out["warnings"] = list(parts.warnings) + [m for r in part_res if (m := r.damage_message())]
        else:
            res = scan(path)
            out["warnings"] = [res.damage_message()] if res.damage else []
        out["mcap"] = _mcap_summary(res)
        imu_like = any(ch.message_encoding == MessageEncoding.JSON and ch.topic.startswith("/tcpest/imu/")
                       or (res.schemas.get(ch.schema_id) is not None
                           and res.schemas[ch.schema_id].name == "sensor_msgs/msg/Imu")
                       for ch in res.channels.values())
        out["format"] = fmt
        if imu_like:
            try:
                log = read_log(path, boom, **kw)
            except TcpestError as exc:
                out["log_error"] = str(exc)
                out["warnings"].append(f"not readable as a sensor log: {exc}")
            else:
                out["format"] = log.meta.format
                out["log"] = log_summary(log)
                out["warnings"] = list(log.meta.warnings)
    return out


def _describe_bus(path, fmt, boom, kw, out) -> dict:
    """The CAN id table or the MDF groups, and the sensor log when the boom maps its signals."""
    if fmt == "mf4":
        out["mdf"], warns = mdf_log.describe_mdf(path, boom)
    else:
        out["can"], warns = can_log.describe_bus(path, fmt, boom)
    out["format"] = fmt
    out["warnings"] = list(warns)
    try:
        log = read_log(path, boom, **kw)
    except TcpestError as exc:
        out["log_error"] = str(exc)
        out["warnings"].append(f"not readable as a sensor log: {exc}")
    else:
        out["log"] = log_summary(log)
        out["warnings"] = list(log.meta.warnings)
    return out
