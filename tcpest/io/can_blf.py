"""Vector BLF files read into :class:`tcpest.io.can_frames.Frames`, vectorised.

python-can's ``BLFReader`` parses the file header (start time, sizes) and defines the object
layouts used here; its iteration builds one ``can.Message`` per frame, 4.6 us each, and
collecting the messages into arrays took 1.7x that iteration alone (measured on 360 k frames),
above the 1.5x budget of a read. So the object stream of each log container is parsed with
numpy instead: the same objects, the same time stamps bit for bit (``int / 1e9`` is the
correctly rounded quotient, as python-can's ``Decimal``), checked frame by frame against
``BLFReader`` in tests/io/test_can_blf.py. Object types: CAN_MESSAGE/CAN_MESSAGE2 (data and
remote frames), CAN_FD_MESSAGE/CAN_FD_MESSAGE_64 (FD frames counted; classic frames in them
kept), CAN_ERROR_EXT (error frames counted); any other object is counted and skipped.

A damaged file (cut short, a corrupt container) keeps every complete object before the damage;
``Frames.damage`` says where reading stopped.
"""
from __future__ import annotations

import struct
import zlib
from collections import Counter

import numpy as np
from can.io import blf

from tcpest.errors import InputError
from tcpest.io.can_frames import FRAME_BYTES, Frames, join

_SIG = np.frombuffer(b"LOBJ", "<u4")[0]
_BASE = blf.OBJ_HEADER_BASE_STRUCT.size  # 16
_HEAD = {1: _BASE + blf.OBJ_HEADER_V1_STRUCT.size, 2: _BASE + blf.OBJ_HEADER_V2_STRUCT.size}
BATCH = 8 << 20  # bytes of decompressed objects parsed at once


def _u(buf: np.ndarray, pos: np.ndarray, dtype: str) -> np.ndarray:
    """Little-endian numbers of ``dtype`` at byte offsets ``pos`` of a uint8 buffer."""
    size = np.dtype(dtype).itemsize
    return buf[pos[:, None] + np.arange(size)].copy().view("<" + dtype).reshape(-1)


def _chain(buf: np.ndarray, n: int) -> tuple[np.ndarray, int]:
    """Start offsets of the complete objects in ``buf[:n]`` (a stream whose first object starts
    within 8 bytes), and the offset where the incomplete rest begins. An object's successor is the
    next signature within 8 bytes after its end, as python-can finds it."""
    cand = np.sort(np.concatenate([
        4 * np.flatnonzero(buf[a:a + (n - a) // 4 * 4].view("<u4") == _SIG) + a
        for a in range(4)])).astype(np.int64)
    cand = cand[cand + _BASE <= n]
    if cand.size == 0:
        return cand, 0
    ends = cand + _u(buf, cand + 8, "u4").astype(np.int64)
    d = cand[1:] - ends[:-1]
    if cand[0] >= 8:
        raise _Corrupt("no object where the next one should start")
    if np.all((d >= 0) & (d < 8)):
        starts = cand
    else:  # a signature inside a payload, or an irregular stream: walk the chain
        starts, pos, k = [], int(cand[0]), 0
        while k < cand.size and cand[k] == pos:
            starts.append(pos)
            e = int(ends[k])
            k = int(np.searchsorted(cand, e))
            if k >= cand.size or not cand[k] - e < 8:
                break
            pos = int(cand[k])
        starts = np.asarray(starts, np.int64)
    done = ends[np.searchsorted(cand, starts)] <= n
    complete = starts[done]
    rest = int(starts[~done][0]) if (~done).any() else int(ends[np.searchsorted(cand, starts[-1])])
    return complete, min(rest, n)


class _Corrupt(Exception):
    pass


def _objects(buf: np.ndarray, starts: np.ndarray, start_ts: float, out: dict) -> None:
    """Frames of the objects at ``starts`` appended to ``out`` (parts, counters)."""
    version = _u(buf, starts + 6, "u2")
    otype = _u(buf, starts + 12, "u4")
    known = (version == 1) | (version == 2)
    out["other"] += int(np.count_nonzero(~known))
    starts, version, otype = starts[known], version[known], otype[known]
    flags = _u(buf, starts + 16, "u4")
    stamp = _u(buf, starts + 24, "u8")
    t = np.where(flags == blf.TIME_TEN_MICS, stamp / 1e5, stamp / 1e9) + start_ts
    body = starts + np.where(version == 1, _HEAD[1], _HEAD[2])
    msg = (otype == blf.CAN_MESSAGE) | (otype == blf.CAN_MESSAGE2)
    fd = otype == blf.CAN_FD_MESSAGE
    fd64 = otype == blf.CAN_FD_MESSAGE_64
    err = otype == blf.CAN_ERROR_EXT
    out["errors"] += int(np.count_nonzero(err))
    out["other"] += int(np.count_nonzero(~(msg | fd | fd64 | err)))
    for sel, kind in ((msg, "msg"), (fd, "fd"), (fd64, "fd64")):
        if sel.any():
            _frames(buf, body[sel], t[sel], kind, out)


def _frames(buf, p, t, kind, out):
    """Data, remote and FD frames of one object type at body offsets ``p``."""
    if kind == "fd64":  # channel u1, dlc u1, valid bytes u1, tx u1, id u4, length u4, flags u4
        can_id, fl = _u(buf, p + 4, "u4"), _u(buf, p + 12, "u4")
        remote, is_fd = (fl & 0x0010) != 0, (fl & 0x1000) != 0
        n_valid, data_at = buf[p + 2].astype(np.int64), p + blf.CAN_FD_MSG_64_STRUCT.size
    else:  # channel u2, flags u1, dlc u1, id u4 (+ FD: length u4, bit count u1, fd flags, valid)
        can_id, remote = _u(buf, p + 4, "u4"), (buf[p + 2] & blf.REMOTE_FLAG) != 0
        if kind == "fd":
            is_fd, n_valid, data_at = (buf[p + 13] & blf.EDL) != 0, buf[p + 14].astype(np.int64), p + 20
        else:
            is_fd, n_valid, data_at = np.zeros(p.size, bool), buf[p + 3].astype(np.int64), p + 8
    key = (can_id & np.uint32(0x1FFFFFFF)) | (can_id & np.uint32(0x80000000))
    for k, n in zip(*np.unique(key[remote], return_counts=True)):
        out["remote"][int(k)] += int(n)
    for k, n in zip(*np.unique(key[is_fd & ~remote], return_counts=True)):
        out["fd"][int(k)] += int(n)
    data = ~remote & ~is_fd
    if not data.any():
        return
    length = np.minimum(n_valid[data], FRAME_BYTES).astype(np.uint8)
    payload = buf[data_at[data][:, None] + np.arange(FRAME_BYTES)]
    payload[np.arange(FRAME_BYTES)[None, :] >= length[:, None]] = 0
    out["parts"].append((t[data], key[data].astype(np.uint32), payload, length))


def read_blf_frames(path) -> Frames:
    """All frames of a BLF file (python-can's time stamps: header start time + object time)."""
    try:
        reader = blf.BLFReader(str(path))
    except (blf.BLFParseError, struct.error) as exc:
        raise InputError(f"{path}: not a readable BLF file ({type(exc).__name__}: "
                         f"{exc or 'header too short'}); pass a complete .blf recording") from None
    out = {"parts": [], "remote": Counter(), "fd": Counter(), "errors": 0, "other": 0}
    f, start_ts = reader.file, reader.start_timestamp
    damage, pending, size_pending = None, [], 0
    try:
        while True:
            pos = f.tell()
            head = f.read(_BASE)
            if not head:
                break
            if len(head) < _BASE:
                damage = f"cut short inside an object header at byte {pos}"
                break
            sig, _, _, size, otype = blf.OBJ_HEADER_BASE_STRUCT.unpack(head)
            if sig != b"LOBJ":
                damage = f"no object signature at byte {pos}"
                break
            body = f.read(size - _BASE)
            f.read(size % 4)
            if otype != blf.LOG_CONTAINER:
                out["other"] += 1
                continue
            method, _ = blf.LOG_CONTAINER_STRUCT.unpack_from(body)
            raw = body[blf.LOG_CONTAINER_STRUCT.size:]
            if method == blf.ZLIB_DEFLATE:
                try:
                    raw = zlib.decompressobj().decompress(raw)
                except zlib.error as exc:
                    damage = f"corrupt container at byte {pos} ({exc})"
                    break
            elif method != blf.NO_COMPRESSION:
                damage = f"container at byte {pos} has unknown compression {method}"
                break
            if len(body) < size - _BASE:
                damage = f"cut short inside a container at byte {pos}"
            pending.append(raw)
            size_pending += len(raw)
            if size_pending >= BATCH or damage:
                pending = [_parse(b"".join(pending), start_ts, out)]
                size_pending = len(pending[0])
            if damage:
                break
        if size_pending and not damage:
            rest = _parse(b"".join(pending), start_ts, out)
            if b"LOBJ" in rest:
                damage = f"the last object ({len(rest)} bytes) is incomplete"
    except _Corrupt as exc:
        damage = str(exc)
    finally:
        reader.stop()
    fr = join(out["parts"], errors=out["errors"], remote=out["remote"], fd=out["fd"],
              other_objects=out["other"], damage=damage)
    fr.info = {"start_time": start_ts, "header_objects": reader.object_count,
               "header_bytes": reader.file_size}
    return fr


def _parse(pending: bytes, start_ts: float, out: dict) -> bytes:
    """Parse the complete objects of ``pending``; returns the incomplete rest."""
    buf = np.frombuffer(pending, np.uint8)
    starts, rest = _chain(buf, buf.size)
    if starts.size:
        _objects(buf, starts, start_ts, out)
    return pending[rest:]
