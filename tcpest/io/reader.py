"""``read_log`` / ``write_log``: format sniffing and dispatch to the readers and writers."""
from __future__ import annotations

import math
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np

from tcpest.boom import load_boom, mounting_correction, mounting_correction3
from tcpest.conventions import mounting_rotation
from tcpest.errors import InputError, UsageError
from tcpest.io import can_log, csvlog, mcap_json, mcap_ros2, mdf_log
from tcpest.io.checks import convert_columns, plausibility, unit_factors
from tcpest.io.mcap_scan import MAGIC, scan, scan_parts
from tcpest.io.rosbag2 import bag_parts, is_bag_dir, part_summary
from tcpest.io.timebase import assemble, onto
from tcpest.log import (AXES3, TRUTH_PREFIX, LogMeta, SensorLog, axes3_columns, axes3_of,
                        imu_columns, segment_count)


class IngestWarning(UserWarning):
    """A problem with a log that did not stop it from being read (also in meta.warnings)."""


LOG_SUFFIXES = (".csv", ".mcap") + can_log.SUFFIXES
SLEW_CHANNEL = mcap_ros2.SLEW_CHANNEL
SENSOR_CHECK = ("error", "warn")
#: bus recordings: CAN logs read through python-can, MDF4 through asammdf (docs/formats.md)
BUS_FORMATS = tuple(can_log.READERS) + ("mf4",)
_BUS_NAMES = {".blf": ("blf", "BLF"), ".mf4": ("mf4", "MDF4"), ".mdf": ("mf4", "MDF")}


def sniff_format(path) -> str:
    """'mcap', 'csv', 'rosbag2' (a folder) or a bus recording (:data:`BUS_FORMATS`: 'blf',
    'asc', 'candump', 'trc', 'mf4') by content; InputError for missing, empty or unrecognised
    files and folders that hold no rosbag2 recording."""
    p = Path(path)
    if not p.exists():
        raise InputError(f"{p}: file not found; check the path")
    if p.is_dir():
        if is_bag_dir(p):
            return "rosbag2"
        bag_parts(p)  # names a sqlite3 bag, else "is a directory, not a log file ..."
    with open(p, "rb") as f:
        head = f.read(4096)
    if not head:
        raise InputError(f"{p}: empty file (0 bytes); pass a recorded CSV or MCAP log")
    if head.startswith(MAGIC):
        return "mcap"
    bus = can_log.sniff_bus(head)
    want = _BUS_NAMES.get(p.suffix.lower())
    if want and bus != want[0]:
        raise InputError(f"{p}: not a {want[1]} file (its content does not start like one"
                         f"{'; too short' if len(head) < 16 else ''}); pass a complete recording")
    if bus:
        return bus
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


def _is_log_file(p: Path) -> bool:
    """A file with a log suffix (:data:`LOG_SUFFIXES`), or a ``.log`` that is candump text."""
    suffix = p.suffix.lower()
    return p.is_file() and (suffix in LOG_SUFFIXES or (suffix == ".log" and can_log.is_candump(p)))


def is_log_path(path) -> bool:
    """Whether ``path`` is something :func:`read_log` takes: a *.csv / *.mcap / bus recording
    file (*.blf, *.asc, *.trc, *.mf4, *.mdf, candump *.log) or a rosbag2 folder (``tcpest batch``
    discovery)."""
    p = Path(path)
    return _is_log_file(p) or is_bag_dir(p, strict=True)


def find_logs(folder) -> list[Path]:
    """The logs under ``folder``, recursively, sorted: *.csv and *.mcap files, bus recordings
    (:func:`is_log_path`), and rosbag2 folders as one log each (their MCAP parts are not listed
    on their own)."""
    out = []

    def walk(d: Path):
        for f in sorted(d.iterdir()):
            if f.is_dir():
                if is_bag_dir(f, strict=True):
                    out.append(f)
                else:
                    walk(f)
            elif _is_log_file(f):
                out.append(f)

    root = Path(folder)
    if is_bag_dir(root, strict=True):
        return [root]
    walk(root)
    return sorted(out)


def read_log(path, boom=None, *, accel_units: str | None = None, gyro_units: str | None = None,
             start=None, end=None, sensor_check: str = "error") -> SensorLog:
    """Read a CSV, tcpest JSON MCAP, ROS 2 Imu MCAP or rosbag2 folder into one SensorLog.

    ``boom`` maps ROS 2 topics and axes (default: the shipped default boom); when given, its
    segment count must match the log. ``accel_units`` ("m/s^2", "g") and ``gyro_units``
    ("rad/s", "deg/s") as recorded, None when not stated: stated units are used as they are
    (data that disagree give a warning), unstated ones are judged by the checks
    (docs/formats.md#units-and-plausibility-checks). ``start``/``end``: a time window in log
    seconds, ``start <= t < end`` (``"+S"``: S seconds after the first sample), see
    :meth:`SensorLog.window`. Clear sensor-configuration findings raise InputError unless
    ``sensor_check="warn"`` (docs/sensor-check.md); warnings go to warnings.warn and
    meta.warnings, the per-IMU results to meta.sensor_check. A ``boom`` with a
    ``[calibration]`` table or ``[[imu]]`` roll/yaw is applied after the checks
    (:func:`apply_calibration`).
    """
    unit_factors(accel_units, gyro_units)
    if sensor_check not in SENSOR_CHECK:
        raise UsageError(f"unknown sensor_check {sensor_check!r}; use one of {', '.join(SENSOR_CHECK)}")
    fmt = sniff_format(path)
    meta = LogMeta(source=str(path), units={"f": "m/s^2", "omega": "rad/s", "t": "s"})
    meta.attrs["input_units"] = {"accel": accel_units, "gyro": gyro_units}
    #: the keywords this log was read with (a report that re-reads the log passes them again)
    meta.attrs["read_options"] = {"accel_units": accel_units, "gyro_units": gyro_units,
                                  "start": start, "end": end, "sensor_check": sensor_check}
    if fmt == "csv":
        chans, info = csvlog.read_csv_channels(path)
        meta.format = "csv"
        meta.warnings += info.pop("warnings", [])
        meta.channel_info.update(info)
        strict = True
    elif fmt in BUS_FORMATS:  # units applied by the reader, per signal
        chans = _read_bus(path, fmt, boom if boom is not None else load_boom(None), meta,
                          accel_units, gyro_units)
        strict = False
    else:
        the_boom = boom if boom is not None else load_boom(None)
        chans, res, warns = _read_mcap(path, the_boom, meta, bag=fmt == "rosbag2",
                                       gyro_factor=unit_factors(accel_units, gyro_units)[1])
        meta.warnings += warns
        strict = False
    slew = [c for c in chans if c.name == SLEW_CHANNEL]
    chans = [c for c in chans if c.name != SLEW_CHANNEL]
    for c in chans if fmt not in BUS_FORMATS else ():
        convert_columns(c.columns, accel_units, gyro_units)
    t, cols = assemble(chans, meta, strict_order=strict)
    for c in slew:  # on the IMUs' time base, which it does not change
        cols.update(onto(t, c, meta))
    log = _to_log(t, cols, meta)
    if boom is not None:
        boom.check_segments(log.n_segments, f"log {path}")
    if start is not None or end is not None:
        log = log.window(start, end)
    if fmt in BUS_FORMATS:  # the database or the file stated every unit
        accel_units, gyro_units = accel_units or "m/s^2", gyro_units or "rad/s"
    try:
        log.meta.warnings += plausibility(log, accel_units, gyro_units, sensor_check=sensor_check,
                                          boom=boom)
    finally:
        _emit(log.meta)
    if boom is not None and has_mounting(boom):
        log = apply_calibration(log, boom)
    return log


def has_mounting(boom) -> bool:
    """Whether reading with ``boom`` changes the IMU data: a ``[calibration]`` table or an
    ``[[imu]]`` roll_deg / yaw_deg."""
    return boom.calibration is not None or any(s.roll_deg or s.yaw_deg for s in boom.imus)


def apply_calibration(log: SensorLog, boom) -> SensorLog:
    """The log as seen in the segments' tangent frames (boom axes), the one place the IMU
    mounting is applied (docs/calibration.md, docs/boom-file.md#3-axis-imus).

    Planar data: every IMU's specific force corrected by the boom's ``[calibration]`` (biases
    subtracted, rotated by -offset, :meth:`tcpest.boom.Calibration.segment_force`), so theta_a =
    atan2(f_xi, f_zeta) loses exactly the mounting offset; gyros unchanged. 3-axis data (f_n,
    omega_xi, omega_zeta present): accelerometer and gyro vectors rotated by
    :func:`tcpest.conventions.mounting_rotation` of the offset, the roll and the yaw (the
    ``[calibration]``'s fitted ones where it has them, else ``[[imu]]`` roll_deg / yaw_deg;
    :meth:`tcpest.boom.Calibration.tilt_deg`) after the biases (b_n too) are subtracted
    (:func:`tcpest.boom.mounting_correction3`; identical to the planar correction of f_xi, f_zeta
    when roll = yaw = b_n = 0); roll and yaw on an IMU without 3-axis data cannot be applied (a
    warning). ``meta.attrs`` records the calibration and the roll/yaw applied."""
    cal = boom.calibration
    out, applied, notes = {}, {}, []
    for role, *_ in log.imus():
        i = None if role == "tcp" else int(role[3:]) - 1
        spec = boom.imu_for_role(role)
        roll, yaw = (0.0, 0.0) if spec is None else (spec.roll_deg, spec.yaw_deg)
        off = 0.0 if cal is None else (cal.tcp_imu_offset_deg if i is None else cal.imu_offsets_deg[i])
        bias = (0.0, 0.0, 0.0) if cal is None else (*cal.bias(i), cal.bias_n(i))
        what = f"[[imu]] {role} roll_deg = {roll:g}, yaw_deg = {yaw:g}"
        if cal is not None and (roll, yaw) != cal.tilt_deg(i, (roll, yaw)):
            roll, yaw = cal.tilt_deg(i, (roll, yaw))  # fitted roll and yaw replace the [[imu]] ones
            what = f"[calibration] {role} roll {roll:g} deg, yaw {yaw:g} deg"
        ch = _imu_arrays(log, i)
        if (roll or yaw) and ch["f_n"] is None:
            notes.append(f"{log.meta.source}: {what} not applied: the log has no 3-axis data for "
                         f"{role} (f_n, omega_xi, omega_zeta); its in-plane axes are used as they "
                         "are")
            roll = yaw = 0.0
        elif roll or yaw:
            applied[role] = {"roll_deg": roll, "yaw_deg": yaw}
        if cal is None and not (roll or yaw):
            continue
        res = _mount(ch, math.radians(off), math.radians(roll), math.radians(yaw), bias)
        for kind, v in res.items():
            if i is None:
                out[f"tcp_{kind}"] = v
            else:
                out.setdefault(kind, getattr(log, kind).copy(order="K"))[:, i] = v
    attrs = dict(log.meta.attrs)
    if cal is not None:
        attrs["calibration"] = cal.summary(boom.source)
    if applied:
        attrs["mounting"] = applied
    for w in notes:
        warnings.warn(w, IngestWarning, stacklevel=3)
    meta = replace(log.meta, attrs=attrs, warnings=log.meta.warnings + notes)
    return replace(log, meta=meta, **out)


def _imu_arrays(log: SensorLog, i: int | None) -> dict:
    """Channels of segment IMU i (0-based) or of the TCP IMU (None) by kind (None if absent)."""
    kinds = ("f_xi", "f_zeta", "omega") + AXES3
    if i is None:
        return {k: getattr(log, f"tcp_{k}") for k in kinds}
    return {k: None if getattr(log, k) is None else getattr(log, k)[:, i] for k in kinds}


def _mount(ch: dict, off: float, roll: float, yaw: float, bias) -> dict:
    """One IMU's channels in boom axes (see :func:`apply_calibration`; ``bias``: b_xi, b_zeta,
    b_n); the kinds it changes."""
    out = {}
    if not (roll or yaw) and (ch["f_n"] is None or not bias[2]):
        out["f_xi"], out["f_zeta"] = mounting_correction(ch["f_xi"], ch["f_zeta"], off, *bias[:2])
        if ch["omega_xi"] is not None and off:
            c, s = math.cos(off), math.sin(off)
            out["omega_xi"] = c * ch["omega_xi"] - s * ch["omega_zeta"]
            out["omega_zeta"] = s * ch["omega_xi"] + c * ch["omega_zeta"]
        return out
    r = mounting_rotation(off, roll, yaw)
    out["f_xi"], out["f_zeta"], out["f_n"] = mounting_correction3(ch["f_xi"], ch["f_zeta"],
                                                                  ch["f_n"], off, roll, yaw, bias)
    if ch["omega"] is not None and ch["omega_xi"] is not None:
        w = r @ np.array([ch["omega_xi"], ch["omega_zeta"], ch["omega"]])
        out.update(omega_xi=w[0], omega_zeta=w[1], omega=w[2])
    return out


def _to_log(t, cols: dict, meta: LogMeta) -> SensorLog:
    """SensorLog from canonical columns, as SensorLog.from_columns but stacking the (n, N)
    arrays column-contiguous (Fortran order), which is several times faster for long logs."""
    n_seg = segment_count(cols)
    if n_seg == 0 or any(c not in cols for i in range(1, n_seg + 1) for c in imu_columns(i)):
        return SensorLog.from_columns({"t": t, **cols}, meta)  # its error names what is missing

    def stack(kind):
        return np.array([cols[f"imu{i}_{kind}"] for i in range(1, n_seg + 1)], dtype=float).T

    tcp = ("tcp_f_xi", "tcp_f_zeta", "tcp_omega") + tuple(f"tcp_{k}" for k in AXES3)
    used = set(tcp) | {c for i in range(1, n_seg + 1)
                       for c in imu_columns(i) + axes3_columns(f"imu{i}")}
    truth = {k: v for k, v in cols.items() if k.startswith(TRUTH_PREFIX)}
    extra = {k: v for k, v in cols.items() if k not in used and k not in truth}
    return SensorLog(t=t, f_xi=stack("f_xi"), f_zeta=stack("f_zeta"), omega=stack("omega"),
                     truth=truth, extra=extra, meta=meta, **axes3_of(cols, n_seg, meta.source),
                     **{k: cols.get(k) for k in tcp})


def _read_bus(path, fmt, boom, meta, accel_units, gyro_units):
    """Time-base channels of a CAN recording or an MDF file (units converted per signal)."""
    if fmt == "mf4":
        return mdf_log.read_mdf_channels(path, boom, meta, accel_units, gyro_units)
    return can_log.read_can_channels(path, fmt, boom, meta, accel_units, gyro_units)


def _read_mcap(path, boom, meta, bag: bool = False, gyro_factor: float = 1.0):
    """One linear scan (per part of a rosbag2 folder) feeding both the JSON and the ROS 2
    collectors; picks the flavour. The slew channel the boom's [slew] names (a turret Imu or a
    JointState topic) comes back as an optional channel named SLEW_CHANNEL."""
    jsink, rsink = mcap_json.Collector(str(path)), mcap_ros2.ImuSink()
    slew = boom.slew
    joints = mcap_ros2.JointSink(slew.joint) if slew.source == "joint" else None
    topics = {s.topic for s in boom.imus if s.topic} | (
        {slew.topic} if slew.source == "imu" else set())
    route = {}

    def want(ch, sc):
        if mcap_json.want_log(ch, sc):
            route[ch.id] = jsink
        elif mcap_ros2.is_ros2_imu(ch, sc) and ch.topic in topics:
            route[ch.id] = rsink
        elif joints is not None and mcap_ros2.is_joint_state(ch, sc) and ch.topic == slew.topic:
            route[ch.id] = joints
        else:
            return False
        return True

    sink = lambda buf, cid, *a: route[cid](buf, cid, *a)  # noqa: E731
    warns = []
    if bag:
        parts = bag_parts(path)
        warns += parts.warnings
        res, part_res = scan_parts(parts.files, sink, want, name=path)
        meta.channel_info["rosbag2"] = {
            "order": parts.order, "listed": parts.listed,
            "parts": [part_summary(r) for r in part_res]}
        damage = "; ".join(m for r in part_res if (m := r.damage_message()))
        complete = not damage
    else:
        res = scan(path, sink, want)
        damage, complete = res.damage_message(), res.damage is None
    meta.channel_info["mcap"] = {"profile": res.profile, "library": res.library,
                                 "messages": res.n_messages, "complete": complete}
    if damage:
        warns.append(damage)
    if mcap_json.is_tcpest_json(res):
        meta.format = "mcap-json"
        chans, w = mcap_json.json_channels(path, res, jsink)
        meta.channel_info["roles"] = {c.name: mcap_json.IMU_TOPIC.format(role=c.name)
                                      for c in chans if c.required}
    elif any(mcap_ros2.is_ros2_imu(ch, res.schemas.get(ch.schema_id)) for ch in res.channels.values()):
        meta.format = "rosbag2" if bag else "mcap-ros2"
        chans, w = mcap_ros2.ros2_channels(path, res, rsink, boom)
        chans += mcap_json.json_channels(path, res, jsink, optional_only=True)[0]
        meta.channel_info["roles"] = {c.name: s.topic for c in chans
                                      for s in boom.imus if s.role == c.name}
    else:
        present = ", ".join(sorted({c.topic for c in res.channels.values()})) or "none"
        what = f" ({damage})" if damage else ""
        raise InputError(f"{path}: no IMU data in this {'rosbag2 folder' if bag else 'MCAP'}"
                         f"{what}: no /tcpest/imu/* JSON or sensor_msgs/msg/Imu topics (topics "
                         f"present: {present}); use `tcpest info` to list its contents")
    warns += w
    if slew.source in ("imu", "joint"):
        chan, meta.channel_info["slew"] = mcap_ros2.slew_channel(path, res, rsink, joints, slew,
                                                                 gyro_factor)
        chans += [chan] if chan is not None and chan.t.shape[0] else []
    empty = [c.name for c in chans if c.required and c.t.shape[0] == 0]
    if empty:
        what = f" ({damage})" if damage else ""
        raise InputError(f"{path}: no messages recovered for {', '.join(empty)}{what}")
    return chans, res, warns


WRITE_FORMATS = {".csv": "csv", ".mcap": "json"}


def output_format(path, to: str | None = None) -> str:
    """The format ``write_log`` writes to ``path``: ``to`` ("csv", "json", "ros2") checked
    against the extension, or the extension's default; UsageError when they do not fit."""
    suffix = Path(path).suffix.lower()
    fmt = to or WRITE_FORMATS.get(suffix)
    if fmt not in ("csv", "json", "ros2") or (fmt == "csv") != (suffix == ".csv"):
        raise UsageError(f"{path}: unknown output format {suffix or '(no extension)'!r}; the output "
                         "must end in .csv (canonical CSV) or .mcap (tcpest JSON MCAP, or ROS 2 "
                         "MCAP with --to ros2)" + (f" to match --to {to}" if to else ""))
    return fmt


def write_log(log: SensorLog, path, *, force: bool = False, batch_seconds: float | None = None,
              to: str | None = None, boom=None, with_truth: bool = False):
    """Write a log atomically; returns the path. The writer's warnings go to warnings.warn.

    ``to``: "csv" (canonical CSV), "json" (tcpest JSON MCAP) or "ros2" (ROS 2
    ``sensor_msgs/msg/Imu`` MCAP with the topics and axes of ``boom``'s ``[[imu]]`` entries,
    default: the shipped boom; ``with_truth`` adds truth and extra columns as JSON channels);
    default by extension: ``.csv`` -> csv, ``.mcap`` -> json.
    """
    to = output_format(path, to)
    warns = []
    if to == "csv":
        csvlog.write_csv(log, path, force=force)
    elif to == "json":
        mcap_json.write_json_log(log, path, force=force, batch_seconds=batch_seconds)
    else:
        mcap_ros2.write_ros2_imu(path, log, boom if boom is not None else load_boom(None),
                                 force=force, with_truth=with_truth, notes=warns)
    for w in warns:
        warnings.warn(w, IngestWarning, stacklevel=2)
    return path
