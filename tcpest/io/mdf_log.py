"""ASAM MDF4 recordings through asammdf: decoded channels (CANape/INCA exports) and raw CAN bus
logging (``CAN_DataFrame`` groups, as CANedge-type loggers write it) decoded with the boom file's
CAN database (docs/formats.md#can-and-mdf4-recordings).

An ``[[imu]]`` axis string names an MDF channel (``mdf.channels_db``: channel and display names,
e.g. ``IMU1_ACC.AccX`` of a file asammdf decoded); a name that is no channel is looked up in
``[can].dbc`` and decoded from the bus logging with :mod:`tcpest.io.can_log`, like a BLF. Time
is the header start time (Unix seconds) plus the master channel, as python-can's MF4Reader
gives it, so the BLF and the MF4 of one recording share their stamps.
"""
from __future__ import annotations

import difflib
import gc
import logging
import os
import shutil
import sys
import tempfile
from collections import Counter, defaultdict
from contextlib import contextmanager

import numpy as np

from tcpest.errors import ConfigError, InputError
from tcpest.io import can_log
from tcpest.io.can_decode import FRAME_BYTES, layout_of
from tcpest.io.can_frames import Frames, frame_key, join
from tcpest.io.timebase import Channel

CHUNK = 200_000  # bus-logging records read per asammdf call (bounds the memory of a long log)
_FLAGS = 0x1 | 0x4 | 0x10  # unfinalised: update CG counters, the last DT length, the last DL


def _asammdf(path):
    try:
        import asammdf
    except ImportError:
        raise InputError(f"{path}: reading MDF files needs asammdf; install it with "
                         f"{can_log.INSTALL}") from None
    return asammdf


@contextmanager
def open_mdf(path):
    """The file opened by asammdf, and the warnings about its state.

    A file its writer did not finalise (``UnFinMF``, a logger switched off) is finalised by
    asammdf as far as its data goes. A finalised file that is cut short inside its data is read
    the same way (as an unfinalised copy in a temporary folder); one cut before its channel
    descriptions cannot be read (InputError).
    """
    asammdf = _asammdf(path)
    warns, tmp = [], None
    with open(path, "rb") as f:
        ident = f.read(64)
    if ident.startswith(b"UnFinMF "):
        warns.append(f"{path}: MDF file not finalised by its writer (a logger stopped before "
                     "closing it); asammdf finalised it as far as its data goes")
    try:
        mdf = _load(asammdf, path)
    except _MdfError as exc:
        if not ident.startswith(b"MDF     4"):
            raise InputError(f"{path}: not a readable MDF file ({exc}); pass a complete .mf4 "
                             "recording") from None
        tmp = _unfinalised_copy(path, ident)
        try:
            mdf = _load(asammdf, tmp)
        except _MdfError:
            os.unlink(tmp)
            raise InputError(f"{path}: damaged MDF file ({exc}); its channel descriptions are "
                             "lost (the file was cut short or is corrupt), nothing can be "
                             "recovered") from None
        warns.append(f"{path}: damaged MDF file ({exc}); read as an unfinalised file: the "
                     "complete records before the damage are kept")
    try:
        yield mdf, warns
    finally:
        mdf.close()
        if tmp:
            os.unlink(tmp)


class _MdfError(Exception):
    """asammdf could not open a file (its message, without asammdf's traceback)."""


def _load(asammdf, path):
    """``asammdf.MDF(path)``; _MdfError when it fails. asammdf logs what it raises and its
    half-built object complains when collected: both are silenced, the message is kept."""
    log = logging.getLogger("asammdf")
    level, log.level = log.level, logging.CRITICAL
    hook, sys.unraisablehook = sys.unraisablehook, lambda *_: None
    try:
        try:
            return asammdf.MDF(str(path), process_bus_logging=False)
        except Exception as exc:  # noqa: BLE001 - asammdf raises many kinds on damaged files
            msg = f"{type(exc).__name__}: {exc}"
        raise _MdfError(msg)
    finally:
        gc.collect()
        sys.unraisablehook = hook
        log.level = level


def _unfinalised_copy(path, ident: bytes) -> str:
    """A temporary copy of ``path`` marked unfinalised (asammdf then repairs the data blocks
    and record counts from the data present); the input is never modified."""
    fd, tmp = tempfile.mkstemp(suffix=".mf4", prefix=".tcpest-mdf-")
    with os.fdopen(fd, "wb") as out, open(path, "rb") as f:
        shutil.copyfileobj(f, out)
        out.seek(0)
        out.write(b"UnFinMF ")
        out.seek(60)
        out.write(int(_FLAGS).to_bytes(2, "little"))
    return tmp


def _start(mdf) -> float:
    """Unix seconds of the measurement start (0 for a file without one)."""
    try:
        return float(mdf.header.start_time.timestamp())
    except (AttributeError, OverflowError, OSError, ValueError):
        return 0.0


def bus_groups(mdf) -> dict[str, list[int]]:
    """Group indices of the bus-logging groups: CAN_DataFrame, CAN_ErrorFrame, CAN_RemoteFrame."""
    out = defaultdict(list)
    for i, g in enumerate(mdf.groups):
        names = {c.name for c in g.channels}
        for kind in ("CAN_DataFrame", "CAN_ErrorFrame", "CAN_RemoteFrame"):
            if f"{kind}.ID" in names or (kind == "CAN_ErrorFrame" and kind in names):
                out[kind].append(i)
    return dict(out)


def _get(mdf, name, group, offset, count):
    return mdf.get(name, group=group, raw=True, record_offset=offset, record_count=count,
                   ignore_invalidation_bits=True)


def _has(mdf, group, name) -> bool:
    return any(c.name == name for c in mdf.groups[group].channels)


def bus_frames(mdf, t0: float) -> Frames:
    """The CAN frames of the bus-logging groups (classic data frames; error, remote and FD
    frames counted), read :data:`CHUNK` records at a time into arrays allocated once."""
    groups = bus_groups(mdf)
    parts, fd, remote, errors = [], Counter(), Counter(), 0
    for g in groups.get("CAN_DataFrame", []):
        parts.append(_group_frames(mdf, g, t0, fd))
    for g in groups.get("CAN_RemoteFrame", []):
        ident = mdf.get("CAN_RemoteFrame.ID", group=g, raw=True)
        for k, c in zip(*np.unique(ident.samples.astype(np.uint32) & np.uint32(0x1FFFFFFF),
                                   return_counts=True)):
            remote[frame_key(int(k), False)] += int(c)
    for g in groups.get("CAN_ErrorFrame", []):
        errors += int(mdf.groups[g].channel_group.cycles_nr)
    if len(parts) > 1:  # several groups: one time order
        fr = join(parts)
        order = np.argsort(fr.t, kind="stable")
        parts = [(fr.t[order], fr.key[order], fr.data[order], fr.length[order])]
    return join(parts, errors=errors, remote=remote, fd=fd) if len(parts) != 1 else \
        Frames(*parts[0], errors=errors, remote=remote, fd=fd)


def _group_frames(mdf, g: int, t0: float, fd: Counter) -> tuple:
    """(t, key, payload, length) of the classic frames of one CAN_DataFrame group; its FD
    frames counted into ``fd``."""
    n = int(mdf.groups[g].channel_group.cycles_nr)
    t, key = np.empty(n), np.empty(n, np.uint32)
    payload, length = np.zeros((n, FRAME_BYTES), np.uint8), np.empty(n, np.int64)
    is_fd = np.zeros(n, bool)
    ide, edl = _has(mdf, g, "CAN_DataFrame.IDE"), _has(mdf, g, "CAN_DataFrame.EDL")
    len_name = "CAN_DataFrame.DataLength" if _has(mdf, g, "CAN_DataFrame.DataLength") \
        else "CAN_DataFrame.DLC"
    for off in range(0, n, CHUNK):
        sl = slice(off, min(n, off + CHUNK))
        ident = _get(mdf, "CAN_DataFrame.ID", g, off, CHUNK)
        raw_id = ident.samples.astype(np.uint32)
        ext = (raw_id & np.uint32(0x80000000)) != 0
        if ide:
            ext |= _get(mdf, "CAN_DataFrame.IDE", g, off, CHUNK).samples.astype(bool)
        key[sl] = (raw_id & np.uint32(0x1FFFFFFF)) | np.where(ext, np.uint32(0x80000000),
                                                               np.uint32(0))
        t[sl] = ident.timestamps + t0
        data = np.asarray(_get(mdf, "CAN_DataFrame.DataBytes", g, off, CHUNK).samples,
                          np.uint8).reshape(raw_id.size, -1)
        w = min(FRAME_BYTES, data.shape[1])
        payload[sl, :w] = data[:, :w]
        length[sl] = _get(mdf, len_name, g, off, CHUNK).samples
        if edl:
            is_fd[sl] = _get(mdf, "CAN_DataFrame.EDL", g, off, CHUNK).samples.astype(bool)
    is_fd |= length > FRAME_BYTES
    for k, c in zip(*np.unique(key[is_fd], return_counts=True)):
        fd[int(k)] += int(c)
    ln = np.minimum(length, FRAME_BYTES).astype(np.uint8)
    payload[np.arange(FRAME_BYTES)[None, :] >= ln[:, None]] = 0
    if is_fd.any():
        keep = ~is_fd
        return t[keep], key[keep], payload[keep], ln[keep]
    return t, key, payload, ln


def channel_names(mdf) -> list[str]:
    """The names a channel can be asked for by (channel and display names), without the
    bus-logging and master channels."""
    return [n for n in mdf.channels_db
            if not n.startswith(("CAN_DataFrame", "CAN_ErrorFrame", "CAN_RemoteFrame"))
            and n not in ("time", "t")]


def _channel(mdf, name: str, path):
    """(group, index) of a mapped channel; InputError when it is in several groups."""
    where = mdf.whereis(name)
    groups = sorted({g for g, _ in where})
    if len(groups) > 1:
        raise InputError(f"{path}: channel {name} appears in {len(groups)} channel groups "
                         f"({', '.join(map(str, groups[:6]))}); map it by a unique name (e.g. "
                         "MESSAGE.SIGNAL)")
    return where[0]


def mdf_plan(path, mdf, boom, accel_units, gyro_units):
    """(plan, message -> frame key, warnings): MDF channels by name, else CAN signals of the
    boom's [can].dbc decoded from the bus logging."""
    names = set(mdf.channels_db)
    dbs = can_log.load_databases(boom) if boom.can_databases else []
    frames_there = bool(bus_groups(mdf).get("CAN_DataFrame"))
    keys = {}

    def resolve(name, where):
        if name in names:
            g, c = _channel(mdf, name, path)
            ch = mdf.groups[g].channels[c]
            return None, (getattr(ch, "unit", "") or "").strip(), f"group {g}"
        if dbs and frames_there:
            try:
                m, s = can_log.find_signal(name, dbs, where)
            except ConfigError:
                pass
            else:
                keys[m.name] = frame_key(m.frame_id, m.is_extended_frame)
                return layout_of(m, s), (s.unit or "").strip(), m.name
        cand = channel_names(mdf) + [f"{m.name}.{s.name}" for db in dbs for m in db.messages
                                     for s in m.signals]
        close = difflib.get_close_matches(name, cand, n=4, cutoff=0.5)
        what = ("its channels" + (" and the bus logging decoded with [can].dbc" if dbs else
                                  (" (it has CAN bus logging: add [can].dbc to decode it)"
                                   if frames_there else "")))
        raise ConfigError(f"{where}: {name} is not in {path}: not among {what} "
                          f"({'closest: ' + ', '.join(close) if close else 'channels: ' + ', '.join(channel_names(mdf)[:6])}); "
                          "fix the [[imu]] names")

    plan, warns = can_log.signal_plan(boom, resolve, accel_units, gyro_units)
    return plan, keys, [f"{path}: {w}" for w in warns]


def decoded_channels(mdf, plan, t0: float, path) -> list[Channel]:
    """One Channel per MDF channel group of the decoded signals of ``plan``."""
    by_group = defaultdict(list)
    for s in plan:
        if s.layout is None:
            by_group[s.message].append(s)
    chans = []
    for group, sigs in by_group.items():
        cols, t = {}, None
        for s in sigs:
            g, c = _channel(mdf, s.name, path)
            sig = mdf.get(group=g, index=c, raw=False)
            vals = np.asarray(sig.samples)
            if vals.dtype.kind not in "fiub":
                raise InputError(f"{path}: channel {s.name} holds {vals.dtype} values, not "
                                 "numbers; map a numeric channel")
            cols[s.column] = vals.astype(float) * (s.sign * s.factor)
            t = np.asarray(sig.timestamps, float) + t0
        chans.append(Channel(f"{sigs[0].name} ({group})", t, cols, True))
    return chans


def read_mdf_channels(path, boom, meta, accel_units=None, gyro_units=None) -> list[Channel]:
    """Time-base channels of an MDF file; fills ``meta`` like :func:`can_log.read_can_channels`."""
    with open_mdf(path) as (mdf, warns):
        plan, keys, w = mdf_plan(path, mdf, boom, accel_units, gyro_units)
        warns += w
        t0 = _start(mdf)
        chans = decoded_channels(mdf, plan, t0, path)
        info = {"version": mdf.version, "start_time": t0, "groups": len(mdf.groups)}
        frames = bus_frames(mdf, t0) if keys else None
    if frames is not None:  # decoded after the file is closed (its mapped pages released)
        c2, w2, msg_info = can_log.frame_channels(path, frames, plan, keys)
        rep, w3 = can_log.bus_report(path, frames, set(keys.values()))
        del frames
        chans += c2
        warns += w2 + w3
        info.update(rep, messages=msg_info, databases=[str(p) for p in boom.can_databases])
    meta.format = "mf4"
    meta.channel_info["mdf"] = {**info, "signals": can_log.plan_info(plan)}
    meta.channel_info["roles"] = can_log.roles_info(plan)
    meta.warnings += warns
    return can_log.order_channels(chans, plan)


MAX_CHANNELS_LISTED = 12


def describe_mdf(path, boom) -> tuple[dict, list[str]]:
    """What `tcpest info` lists about an MDF file: version, start time, its channel groups
    (records, rate, channels with units) and, for CAN bus logging, the id table."""
    with open_mdf(path) as (mdf, warns):
        t0 = _start(mdf)
        bus = bus_groups(mdf)
        in_bus = {g for gs in bus.values() for g in gs}
        groups = []
        for i, g in enumerate(mdf.groups):
            if i in in_bus:
                continue
            n = int(g.channel_group.cycles_nr)
            chans = [c for c in g.channels if c.channel_type != 2 and c.name not in ("time", "t")]
            rate = None
            if n > 1 and chans:
                ts = mdf.get_master(i)
                span = float(ts[-1] - ts[0]) if ts.size > 1 else 0.0
                rate = (n - 1) / span if span > 0 else None
            groups.append({"group": i, "records": n, "rate_hz": rate,
                           "name": str(getattr(g.channel_group, "acq_name", "") or ""),
                           "channels": [{"name": min([*c.display_names, c.name], key=len),
                                         "unit": c.unit} for c in chans[:MAX_CHANNELS_LISTED]],
                           "channel_count": len(chans)})
        out = {"version": mdf.version, "start_time": t0, "groups": groups,
               "bus_groups": {k: len(v) for k, v in bus.items()}}
        if bus.get("CAN_DataFrame"):
            dbs, db_error = [], None
            if boom is not None and boom.can_databases:
                try:
                    dbs = can_log.load_databases(boom)
                except ConfigError as exc:
                    db_error = str(exc)
            out["bus"] = can_log.bus_summary(bus_frames(mdf, t0), dbs, can_log.mapped_names(boom)
                                             if boom is not None else {})
            if db_error:
                out["bus"]["database_error"] = db_error
    return out, warns
