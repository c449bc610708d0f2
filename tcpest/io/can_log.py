"""CAN bus recordings (Vector BLF and ASC, candump ``.log``, PCAN ``.trc``): frames -> channels.

The boom file's ``[[imu]]`` axis strings name signals ``[+-]MESSAGE.SIGNAL`` of the CAN
database(s) of ``[can].dbc`` (cantools: DBC, KCD, SYM, ARXML); scale and offset come from the
database, units from its unit strings (:mod:`tcpest.io.signal_units`). Each mapped message
becomes one time-base :class:`~tcpest.io.timebase.Channel` with the stamps of its own frames
(the nodes are not synchronous), so the time-base rules merge them onto one grid. Frames of other
ids are counted, error and remote frames counted and reported. MF4 bus logging
(:mod:`tcpest.io.mdf_log`) shares the mapping and the decoding. docs/formats.md#can-and-mdf4-recordings.
"""
from __future__ import annotations

import difflib
import io
import re
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tcpest.errors import ConfigError, InputError
from tcpest.io.can_decode import SignalLayout, clipped, layout_of, payload_words, physical, raw_values
from tcpest.io.can_frames import Frames, frames_from_messages, id_text
from tcpest.io.checks import ACCEL_UNITS, GYRO_UNITS
from tcpest.io.signal_units import unit_factor, unit_kind
from tcpest.io.timebase import Channel

INSTALL = "pip install 'tcpest[can]'"
#: CAN recording formats read through python-can (format name -> its reader class name)
READERS = {"blf": "BLFReader", "asc": "ASCReader", "candump": "CanutilsLogReader",
           "trc": "TRCReader"}
#: file name endings of bus recordings (``find_logs``); a ``.log`` only when it is candump text
SUFFIXES = (".blf", ".asc", ".trc", ".mf4", ".mdf")
_CANDUMP = re.compile(rb"^\s*\(\s*\d+(\.\d+)?\s*\)\s+\S+\s+[0-9A-Fa-f]{1,8}#", re.M)
_MAX_IDS_LISTED = 12


def sniff_bus(head: bytes) -> str | None:
    """"blf", "mf4", "asc", "candump" or "trc" from the first bytes of a file, else None."""
    if head.startswith(b"LOGG"):
        return "blf"
    if head.startswith((b"MDF     ", b"UnFinMF ")):
        return "mf4"
    text = head.lstrip(b"\xef\xbb\xbf")
    first = next((ln.strip() for ln in text.splitlines() if ln.strip()), b"")
    if first.startswith((b";$FILEVERSION", b";##########")):
        return "trc"
    if first.lower().startswith((b"date ", b"base ")) or b"Begin Triggerblock" in text[:2048]:
        return "asc"
    if _CANDUMP.match(first):
        return "candump"
    return None


def is_candump(path) -> bool:
    """Whether a file's first line is a candump ``-l`` frame line (``(time) can0 181#...``)."""
    try:
        with open(path, "rb") as f:
            return sniff_bus(f.read(512)) == "candump"
    except OSError:
        return False


def python_can(path):
    """The ``can`` module; InputError saying what to install when the extra is missing."""
    try:
        import can
    except ImportError:
        raise InputError(f"{path}: reading CAN recordings needs python-can, cantools and asammdf; "
                         f"install them with {INSTALL}") from None
    return can


def read_frames(path, fmt: str) -> tuple[Frames, list[str]]:
    """All frames of a CAN recording and the warnings about its damage."""
    can = python_can(path)
    warns = []
    if fmt == "blf":  # can_blf needs python-can at import: imported once the extra is known there
        from tcpest.io.can_blf import read_blf_frames
        fr = read_blf_frames(path)
    else:
        src, cut = _text_source(path)
        if cut:
            warns.append(f"{path}: last line is incomplete (no newline): ignored; the file was "
                         "probably cut short")
        reader = getattr(can, READERS[fmt])(src)
        try:
            fr = frames_from_messages(reader, str(path))
        finally:
            reader.stop()
    if fr.damage:
        span = f", {fr.t.min():.6g} .. {fr.t.max():.6g} s" if fr.n else ""
        warns.append(f"{path}: damaged {fmt.upper()} file: {fr.damage}; the {fr.n} complete frames "
                     f"before it are read{span}")
    return fr, warns


def _text_source(path):
    """The path, or (for a text file not ending in a line break) its text up to the last one."""
    p = Path(path)
    with open(p, "rb") as f:
        f.seek(0, 2)
        size = f.tell()
        if size == 0:
            return str(p), False
        f.seek(size - 1)
        if f.read(1) in (b"\n", b"\r"):
            return str(p), False
        f.seek(0)
        data = f.read()
    return io.StringIO(data[:data.rfind(b"\n") + 1].decode("utf-8", "replace")), True


# --- databases ---------------------------------------------------------------------------------
def load_databases(boom) -> list:
    """The boom's ``[can].dbc`` databases parsed by cantools (ConfigError: missing or unparsable,
    with cantools' message and line)."""
    try:
        import cantools
    except ImportError:
        raise ConfigError(f"{boom.source}: [can].dbc needs cantools; install it with "
                          f"{INSTALL}") from None
    dbs = []
    for p in boom.can_databases:
        if not Path(p).is_file():
            raise ConfigError(f"{p}: CAN database not found ([can].dbc of {boom.source}, paths "
                              "relative to the boom file); check the path")
        try:
            dbs.append(cantools.database.load_file(str(p), strict=True))
        except Exception as exc:  # noqa: BLE001 - cantools raises several kinds
            text = " ".join(str(exc).split())
            raise ConfigError(f"{p}: CAN database does not parse: {text}; fix the file or name "
                              f"another in [can].dbc of {boom.source}") from None
    return dbs


def find_signal(name: str, dbs: list, where: str):
    """(message, signal) of ``MESSAGE.SIGNAL`` in the databases; ConfigError naming the
    closest names when it is not there."""
    msg_name, _, sig_name = name.rpartition(".")
    for db in dbs:
        for m in db.messages:
            if m.name == msg_name:
                for s in m.signals:
                    if s.name == sig_name:
                        return m, s
    names = [f"{m.name}.{s.name}" for db in dbs for m in db.messages for s in m.signals]
    close = difflib.get_close_matches(name, names, n=4, cutoff=0.5)
    hint = f"closest: {', '.join(close)}" if close else \
        f"the database has {len(names)} signals, e.g. {', '.join(names[:4]) or 'none'}"
    raise ConfigError(f"{where}: signal {name} is not in the CAN database(s) ({hint}); fix the "
                      "[[imu]] signal names (MESSAGE.SIGNAL) or [can].dbc")


# --- the mapping -------------------------------------------------------------------------------
@dataclass(frozen=True)
class MappedSignal:
    """One ``[[imu]]`` axis that names a signal, resolved: where it goes and how it scales."""

    role: str  # seg1..segN, tcp
    column: str  # canonical column, e.g. imu1_f_xi
    name: str  # MESSAGE.SIGNAL or the MDF channel name
    sign: float  # +1 / -1 from the axis string
    factor: float  # to m/s^2 or rad/s
    unit: str  # the unit it was read in (database / channel, or stated)
    layout: SignalLayout | None = None  # CAN signal; None for a decoded MDF channel
    message: str = ""  # the CAN message name (channel name for MDF)


def kind_of(column: str) -> str:
    """"gyro" for rate columns (``*omega*``), "accel" for specific forces."""
    return "gyro" if "omega" in column else "accel"


def signal_specs(boom) -> list:
    """The [[imu]] entries that name signals; ConfigError unless every segment has one."""
    specs = [s for s in boom.imus if s.signals]
    roles = {s.role for s in specs}
    lack = [f"seg{i}" for i in range(1, boom.n_segments + 1) if f"seg{i}" not in roles]
    if lack:
        raise ConfigError(f"{boom.source}: no [[imu]] entry names CAN/MDF signals for role(s) "
                          f"{', '.join(lack)}; give xi, zeta and omega as signals, e.g. xi = "
                          "\"+IMU1_ACC.AccX\" (docs/boom-file.md#can-and-mdf-signals)")
    return specs


def units_factor(name: str, unit: str, column: str, stated: dict, warns: list) -> tuple[float, str]:
    """(factor to m/s^2 or rad/s, unit used) of a mapped signal: the stated unit (--accel-units
    / --gyro-units) when given (a different own unit appended to ``warns`` as (unit, option,
    stated, name)), else its own unit string; ConfigError for an unknown one."""
    kind = kind_of(column)
    what = "accelerometer" if kind == "accel" else "gyro"
    opt = "--accel-units" if kind == "accel" else "--gyro-units"
    own = unit_factor(unit, kind)
    if stated.get(kind):
        given = stated[kind]
        factor = (ACCEL_UNITS if kind == "accel" else GYRO_UNITS)[given]
        if own is not None and not np.isclose(own, factor, rtol=1e-3):
            warns.append((unit, opt, given, name))
        return factor, given
    if own is None:
        other = unit_kind(unit)
        why = (f"is a {'gyro' if other == 'gyro' else 'accelerometer'} unit, but the signal is "
               f"mapped to {column}" if other else
               "is not in the table of units (docs/formats.md#units-of-signals)")
        raise ConfigError(f"{name}: unit {unit!r} {why}; state the {what} units with {opt} "
                          f"({' or '.join((ACCEL_UNITS if kind == 'accel' else GYRO_UNITS))}) or "
                          "fix the unit in the database")
    return own, unit


def signal_plan(boom, resolve, accel_units=None, gyro_units=None) -> tuple[list, list[str]]:
    """The :class:`MappedSignal` of every signal axis of the boom; ``resolve(name, where)``
    returns (layout or None, unit, message name). Returns (plan, warnings)."""
    stated = {"accel": accel_units, "gyro": gyro_units}
    plan, warns = [], []
    for spec in signal_specs(boom):
        prefix = "tcp_" if spec.role == "tcp" else f"imu{spec.segment}_"
        for kind, name, sign in spec.signal_axes():
            where = f"{boom.source}: [[imu]] {spec.role}"
            layout, unit, message = resolve(name, where)
            column = prefix + kind
            factor, used = units_factor(name, unit, column, stated, warns)
            plan.append(MappedSignal(spec.role, column, name, sign, factor, used, layout, message))
    by_unit = defaultdict(list)
    for unit, opt, given, name in warns:
        by_unit[(unit, opt, given)].append(name)
    return plan, [f"{', '.join(names)}: unit {unit!r} of the database/file differs from {opt} "
                  f"{given}; read as {given} as stated" for (unit, opt, given), names in by_unit.items()]


def frame_channels(path, frames: Frames, plan: list, keys: dict) -> tuple[list, list[str], dict]:
    """Decode the CAN signals of ``plan`` (``keys``: message name -> frame key) into one
    Channel per message; returns (channels, warnings, per-message info)."""
    by_msg = defaultdict(list)
    for ms in plan:
        if ms.layout is not None:
            by_msg[ms.message].append(ms)
    counts = frames.counts()
    warns, chans, info = [], [], {}
    for message, sigs in by_msg.items():
        key = keys[message]
        if frames.fd.get(key):
            raise InputError(f"{path}: {frames.fd[key]} CAN FD frames of {message} "
                             f"({id_text(key)}), mapped in the boom file; tcpest decodes classic "
                             "CAN frames (8 bytes) only; map a classic message or convert the log")
        idx = frames.select(key)
        if idx.size == 0:
            present = ", ".join(id_text(k) for k in sorted(counts)[:_MAX_IDS_LISTED]) or "none"
            raise InputError(f"{path}: message {message} ({id_text(key)}) of the boom file's "
                             f"signals {', '.join(s.name for s in sigs)} is never seen in the log "
                             f"(ids present: {present}); check the recording, the database ids "
                             "or the [[imu]] signal names")
        need = max(s.layout.n_bytes for s in sigs)
        short = frames.length[idx] < need
        if short.any():
            warns.append(f"{path}: {message} ({id_text(key)}): {int(short.sum())} frames shorter "
                         f"than the {need} bytes its mapped signals need: dropped")
            idx = idx[~short]
        cols = {}
        words = {le: payload_words(frames.data[idx], le) for le in {s.layout.little_endian for s in sigs}}
        for s in sigs:
            raw = raw_values(words[s.layout.little_endian], s.layout)
            lo, hi = clipped(raw, s.layout)
            if lo or hi:
                lim = s.layout.raw_limits
                warns.append(f"{path}: {s.name}: {lo + hi} of {idx.size} frames at the raw limits "
                             f"of its {s.layout.length}-bit field ({lim[0]}: {lo}, {lim[1]}: {hi}): "
                             f"the value range clips there ({_phys(lim, s)}); such samples are "
                             "saturated, not measured")
            cols[s.column] = physical(raw, s.layout) * (s.sign * s.factor)
        chans.append(Channel(message, frames.t[idx], cols, True))
        info[message] = {"id": id_text(key), "frames": int(idx.size),
                         "signals": [s.name for s in sigs], **stamp_stats(frames.t[idx])}
    return chans, warns, info


def _phys(lim, s: MappedSignal) -> str:
    lo, hi = sorted(v * s.layout.scale + s.layout.offset for v in lim)
    return f"{lo:.6g} .. {hi:.6g} {s.layout.unit or '(no unit)'}"


def order_channels(chans: list, plan: list) -> list:
    """Channels with the one carrying seg1's f_xi first (the time base takes its period)."""
    first = next((c for c in chans if "imu1_f_xi" in c.columns), None)
    return ([first] if first else []) + [c for c in chans if c is not first]


def bus_report(path, frames: Frames, mapped_keys: set) -> tuple[dict, list[str]]:
    """Counts of the bus beyond the mapped frames (other ids, error, remote and FD frames) for
    ``meta.channel_info`` and the warning about error and remote frames."""
    counts = frames.counts()
    other = {id_text(k): n for k, n in sorted(counts.items()) if k not in mapped_keys}
    rep = {"frames": frames.n, "other_ids": other, "other_frames": int(sum(other.values())),
           "error_frames": frames.errors,
           "remote_frames": {id_text(k): n for k, n in sorted(frames.remote.items())},
           "fd_frames": {id_text(k): n for k, n in sorted(frames.fd.items())},
           "other_objects": frames.other_objects, **frames.info}
    warns = []
    n_rem = sum(frames.remote.values())
    if frames.errors or n_rem:
        ids = ", ".join(rep["remote_frames"])
        warns.append(f"{path}: {frames.errors} error frame(s) and {n_rem} remote frame(s) on the "
                     f"bus{f' (remote: {ids})' if n_rem else ''}; they carry no data and are "
                     "not decoded")
    return rep, warns


def can_plan(path, boom, accel_units, gyro_units):
    """(plan, message name -> frame key, warnings) of a CAN recording's boom mapping."""
    signal_specs(boom)
    if not boom.can_databases:
        raise ConfigError(f"{boom.source}: a CAN recording ({path}) needs [can].dbc, the CAN "
                          "database(s) that decode the [[imu]] signals; add it to the boom file")
    dbs = load_databases(boom)
    keys = {}

    def resolve(name, where):
        m, s = find_signal(name, dbs, where)
        keys[m.name] = int(m.frame_id) | (0x80000000 if m.is_extended_frame else 0)
        return layout_of(m, s), (s.unit or "").strip(), m.name

    plan, warns = signal_plan(boom, resolve, accel_units, gyro_units)
    return plan, keys, [f"{path}: {w}" for w in warns]


def read_can_channels(path, fmt: str, boom, meta, accel_units=None, gyro_units=None) -> list:
    """Time-base channels of a CAN recording (``fmt`` one of :data:`READERS`); fills ``meta``
    (format, roles, bus counts, warnings)."""
    plan, keys, warns = can_plan(path, boom, accel_units, gyro_units)
    frames, w = read_frames(path, fmt)
    warns += w
    chans, w, msg_info = frame_channels(path, frames, plan, keys)
    rep, w2 = bus_report(path, frames, set(keys.values()))
    meta.format = fmt
    meta.channel_info["can"] = {**rep, "messages": msg_info, "signals": plan_info(plan),
                                "databases": [str(p) for p in boom.can_databases]}
    meta.channel_info["roles"] = roles_info(plan)
    meta.warnings += warns + w + w2
    return order_channels(chans, plan)


def plan_info(plan: list) -> list[dict]:
    return [{"column": s.column, "signal": s.name, "sign": s.sign, "unit": s.unit,
             "factor": s.factor} for s in plan]


def roles_info(plan: list) -> dict:
    """role -> ["f_xi = +MESSAGE.SIGNAL", ...] (what `tcpest info` prints per role)."""
    out = defaultdict(list)
    for s in plan:
        out[s.role].append(f"{s.column.split('_', 1)[1]} = {'+' if s.sign > 0 else '-'}{s.name}")
    return dict(out)


# --- `tcpest info` -----------------------------------------------------------------------------
MISSING_FACTOR = 1.5  # an interval longer than this many median periods has lost frames


def stamp_stats(t: np.ndarray) -> dict:
    """Rate, jitter, lost frames and gaps of one id's frame stamps (s): jitter is the largest
    deviation from the median period of the intervals without a lost frame; an interval of k
    periods lost k - 1 frames; a gap is an interval over 3 periods (the time-base rule)."""
    if t.size < 2:
        return {"rate_hz": None, "max_jitter_s": None, "lost_frames": 0, "gaps": 0}
    d = np.diff(np.sort(t))
    per = float(np.median(d))
    if not per > 0:
        return {"rate_hz": None, "max_jitter_s": None, "lost_frames": 0, "gaps": 0}
    lost = d > MISSING_FACTOR * per
    ok = d[~lost]
    return {"rate_hz": 1.0 / per,
            "max_jitter_s": float(np.max(np.abs(ok - per))) if ok.size else 0.0,
            "lost_frames": int(np.sum(np.rint(d[lost] / per) - 1)),
            "gaps": int(np.count_nonzero(d > 3.0 * per))}


def id_table(frames: Frames, dbs: list, mapped: dict) -> list[dict]:
    """One row per id seen (data, remote or FD frames): message and sending node from the
    databases, frames, rate, jitter, lost frames, gaps, payload lengths, and which of its
    signals the boom file maps (``mapped``: MESSAGE.SIGNAL -> "role column")."""
    by_key = {}
    for db in dbs:
        for m in db.messages:
            by_key.setdefault(int(m.frame_id) | (0x80000000 if m.is_extended_frame else 0), m)
    rows = []
    keys = sorted(set(frames.counts()) | set(frames.remote) | set(frames.fd))
    for key in keys:
        idx = frames.select(key)
        m = by_key.get(key)
        sigs = [f"{m.name}.{s.name}" for s in m.signals] if m is not None else []
        rows.append({"id": id_text(key), "message": m.name if m is not None else None,
                     "node": ", ".join(m.senders or []) if m is not None else None,
                     "frames": int(idx.size), "remote": int(frames.remote.get(key, 0)),
                     "fd": int(frames.fd.get(key, 0)),
                     "lengths": sorted(set(frames.length[idx].tolist())),
                     **stamp_stats(frames.t[idx]),
                     "signals": [s.split(".", 1)[1] for s in sigs],
                     "mapped": {s.split(".", 1)[1]: mapped[s] for s in sigs if s in mapped}})
    return rows


def mapped_names(boom) -> dict:
    """MESSAGE.SIGNAL -> "role column" of the boom's signal axes (for the id table)."""
    out = {}
    for spec in boom.imus:
        prefix = "tcp_" if spec.role == "tcp" else f"imu{spec.segment}_"
        for kind, name, sign in spec.signal_axes():
            out[name] = f"{spec.role} {'-' if sign < 0 else ''}{prefix}{kind}"
    return out


def describe_bus(path, fmt: str, boom) -> tuple[dict, list[str]]:
    """What `tcpest info` lists about a CAN recording: counts, and the id table (with the
    boom's databases when it names any and they load). Returns (summary, warnings)."""
    frames, warns = read_frames(path, fmt)
    dbs, db_error = [], None
    if boom is not None and boom.can_databases:
        try:
            dbs = load_databases(boom)
        except ConfigError as exc:
            db_error = str(exc)
    summary = bus_summary(frames, dbs, mapped_names(boom) if boom is not None else {})
    if db_error:
        summary["database_error"] = db_error
    summary["databases"] = [str(p) for p in (boom.can_databases if boom is not None else ())]
    return summary, warns


def bus_summary(frames: Frames, dbs: list, mapped: dict) -> dict:
    """Frame counts and the id table of a recording's frames."""
    span = [float(frames.t.min()), float(frames.t.max())] if frames.n else None
    return {"data_frames": frames.n, "ids": id_table(frames, dbs, mapped),
            "error_frames": frames.errors, "remote_frames": int(sum(frames.remote.values())),
            "fd_frames": int(sum(frames.fd.values())), "other_objects": frames.other_objects,
            "span_s": span, "complete": frames.damage is None, **frames.info}
