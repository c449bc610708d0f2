"""``read_log`` / ``write_log``: format sniffing and dispatch to the readers and writers."""
from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from tcpest.errors import InputError, UsageError
from tcpest.io import csvlog, mcap_json, mcap_ros2
from tcpest.io.checks import convert_columns, plausibility, unit_factors
from tcpest.io.mcap_scan import MAGIC, scan
from tcpest.io.timebase import assemble
from tcpest.log import TRUTH_PREFIX, LogMeta, SensorLog, imu_columns, segment_count


class IngestWarning(UserWarning):
    """A problem with a log that did not stop it from being read (also in meta.warnings)."""


def sniff_format(path) -> str:
    """'mcap' or 'csv' by content; InputError for missing, empty or unrecognised files."""
    p = Path(path)
    if not p.exists():
        raise InputError(f"{p}: file not found; check the path")
    if p.is_dir():
        raise InputError(f"{p}: is a directory, not a log file; pass a CSV or MCAP file")
    with open(p, "rb") as f:
        head = f.read(4096)
    if not head:
        raise InputError(f"{p}: empty file (0 bytes); pass a recorded CSV or MCAP log")
    if head.startswith(MAGIC):
        return "mcap"
    if len(head) < len(MAGIC) and MAGIC.startswith(head):
        raise InputError(f"{p}: truncated MCAP file ({len(head)} bytes, not even the magic)")
    if b"\0" in head:
        raise InputError(f"{p}: not a CSV or MCAP file (binary content); pass a canonical CSV "
                         "or an MCAP log")
    try:
        head.decode("utf-8")
    except UnicodeDecodeError as exc:
        if exc.start < len(head) - 4:  # not just a character cut at the 4 kB boundary
            raise InputError(f"{p}: not a CSV or MCAP file (not UTF-8 text); pass a canonical "
                             "CSV or an MCAP log") from None
    return "csv"


def _emit(meta: LogMeta, start: int = 0):
    for w in meta.warnings[start:]:
        warnings.warn(w, IngestWarning, stacklevel=3)


def read_log(path, boom=None, *, accel_units: str = "m/s^2", gyro_units: str = "rad/s") -> SensorLog:
    """Read a CSV, tcpest JSON MCAP or ROS 2 Imu MCAP log into a SensorLog on one time base.

    ``boom`` maps ROS 2 topics and axes (default: the shipped default boom); when given, its
    segment count must match the log. Units are converted on ingest; plausibility checks raise
    InputError for data that cannot be meant and warn otherwise (warnings.warn + meta.warnings).
    """
    from tcpest.boom import load_boom
    unit_factors(accel_units, gyro_units)
    fmt = sniff_format(path)
    meta = LogMeta(source=str(path), units={"f": "m/s^2", "omega": "rad/s", "t": "s"})
    meta.attrs["input_units"] = {"accel": accel_units, "gyro": gyro_units}
    if fmt == "csv":
        chans, info = csvlog.read_csv_channels(path)
        meta.format = "csv"
        meta.warnings += info.pop("warnings", [])
        meta.channel_info.update(info)
        strict = True
    else:
        the_boom = boom if boom is not None else load_boom(None)
        chans, res, warns = _read_mcap(path, the_boom, meta)
        meta.warnings += warns
        strict = False
    for c in chans:
        convert_columns(c.columns, accel_units, gyro_units)
    t, cols = assemble(chans, meta, strict_order=strict)
    log = _to_log(t, cols, meta)
    if boom is not None:
        boom.check_segments(log.n_segments, f"log {path}")
    meta.warnings += plausibility(log, accel_units, gyro_units)
    _emit(meta)
    return log


def _to_log(t, cols: dict, meta: LogMeta) -> SensorLog:
    """SensorLog from canonical columns, as SensorLog.from_columns but stacking the (n, N)
    arrays column-contiguous (Fortran order), which is several times faster for long logs."""
    n_seg = segment_count(cols)
    if n_seg == 0 or any(c not in cols for i in range(1, n_seg + 1) for c in imu_columns(i)):
        return SensorLog.from_columns({"t": t, **cols}, meta)  # its error names what is missing

    def stack(kind):
        return np.array([cols[f"imu{i}_{kind}"] for i in range(1, n_seg + 1)], dtype=float).T

    used = {"tcp_f_xi", "tcp_f_zeta", "tcp_omega"} | {c for i in range(1, n_seg + 1)
                                                      for c in imu_columns(i)}
    truth = {k: v for k, v in cols.items() if k.startswith(TRUTH_PREFIX)}
    extra = {k: v for k, v in cols.items() if k not in used and k not in truth}
    return SensorLog(t=t, f_xi=stack("f_xi"), f_zeta=stack("f_zeta"), omega=stack("omega"),
                     tcp_f_xi=cols.get("tcp_f_xi"), tcp_f_zeta=cols.get("tcp_f_zeta"),
                     tcp_omega=cols.get("tcp_omega"), truth=truth, extra=extra, meta=meta)


def _read_mcap(path, boom, meta):
    """One linear scan feeding both the JSON and the ROS 2 collectors; picks the flavour."""
    jsink, rsink = mcap_json.Collector(str(path)), mcap_ros2.ImuSink()
    topics = {s.topic for s in boom.imus if s.topic}
    route = {}

    def want(ch, sc):
        if mcap_json.want_log(ch, sc):
            route[ch.id] = jsink
        elif mcap_ros2.is_ros2_imu(ch, sc) and ch.topic in topics:
            route[ch.id] = rsink
        else:
            return False
        return True

    res = scan(path, lambda buf, cid, *a: route[cid](buf, cid, *a), want)
    meta.channel_info["mcap"] = {"profile": res.profile, "library": res.library,
                                 "messages": res.n_messages, "complete": res.damage is None}
    damage = res.damage_message()
    if damage:
        meta.warnings.append(damage)
    if mcap_json.is_tcpest_json(res):
        meta.format = "mcap-json"
        chans, warns = mcap_json.json_channels(path, res, jsink)
        meta.channel_info["roles"] = {c.name: mcap_json.IMU_TOPIC.format(role=c.name)
                                      for c in chans if c.required}
    elif any(mcap_ros2.is_ros2_imu(ch, res.schemas.get(ch.schema_id)) for ch in res.channels.values()):
        meta.format = "mcap-ros2"
        chans, warns = mcap_ros2.ros2_channels(path, res, rsink, boom)
        meta.channel_info["roles"] = {c.name: s.topic for c in chans
                                      for s in boom.imus if s.role == c.name}
    else:
        present = ", ".join(sorted({c.topic for c in res.channels.values()})) or "none"
        what = f" ({damage})" if damage else ""
        raise InputError(f"{path}: no IMU data in this MCAP{what}: no /tcpest/imu/* JSON or "
                         f"sensor_msgs/msg/Imu topics (topics present: {present}); use "
                         "`tcpest info` to list its contents")
    empty = [c.name for c in chans if c.required and c.t.shape[0] == 0]
    if empty:
        what = f" ({damage})" if damage else ""
        raise InputError(f"{path}: no messages recovered for {', '.join(empty)}{what}")
    return chans, res, warns


def write_log(log: SensorLog, path, *, force: bool = False, batch_seconds: float | None = None):
    """Write by extension: ``.csv`` canonical CSV, ``.mcap`` tcpest JSON MCAP. Atomic."""
    suffix = Path(path).suffix.lower()
    if suffix == ".csv":
        return csvlog.write_csv(log, path, force=force)
    if suffix == ".mcap":
        return mcap_json.write_json_log(log, path, force=force, batch_seconds=batch_seconds)
    raise UsageError(f"{path}: unknown output format {suffix or '(no extension)'!r}; "
                     "use .csv (canonical CSV) or .mcap (tcpest JSON MCAP)")
