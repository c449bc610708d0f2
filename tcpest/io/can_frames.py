"""CAN frames of a bus recording as arrays, and what else was on the bus (docs/formats.md#can-and-mdf4-recordings).

:class:`Frames` holds the classic data frames (time, id, payload, length) and counts error
frames, remote frames, CAN FD frames and other objects. :func:`frames_from_messages` collects
them from any python-can reader (ASC, candump, TRC, BLF); ``tcpest.io.can_blf`` reads BLF
faster, into the same arrays.
"""
from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from tcpest.io.can_decode import FRAME_BYTES

EXT_FLAG = np.uint32(0x80000000)  # a frame's key: 29-bit id | EXT_FLAG for extended ids
ID_MASK = 0x1FFFFFFF


def frame_key(frame_id: int, extended: bool) -> int:
    """The key :class:`Frames` stores for an arbitration id (EXT_FLAG set for extended ids)."""
    return int(frame_id) | (0x80000000 if extended else 0)


def id_text(key: int) -> str:
    """0x181 for a standard id, 0x18FF0102x for an extended one (as ASC writes them)."""
    return f"0x{key & ID_MASK:X}" + ("x" if key & 0x80000000 else "")


@dataclass
class Frames:
    """Classic CAN data frames in file order, and counts of everything else on the bus."""

    t: np.ndarray  # (n,) s, as the reading library gives them
    key: np.ndarray  # (n,) uint32, id | EXT_FLAG (frame_key)
    data: np.ndarray  # (n, 8) uint8 payload, zero-padded
    length: np.ndarray  # (n,) uint8, payload bytes the frame carried (DLC of a classic frame)
    errors: int = 0  # error frames
    remote: Counter = field(default_factory=Counter)  # remote frames by key
    fd: Counter = field(default_factory=Counter)  # CAN FD frames by key (not decoded)
    other_objects: int = 0  # objects of the file that are no CAN frame (markers, events, ...)
    damage: str | None = None  # what stopped the reading early, in words, else None
    info: dict = field(default_factory=dict)  # format details for `tcpest info`

    @property
    def n(self) -> int:
        return int(self.t.shape[0])

    def counts(self) -> dict[int, int]:
        """Data frames per key."""
        keys, n = np.unique(self.key, return_counts=True)
        return dict(zip(keys.tolist(), n.tolist()))

    def select(self, key: int) -> np.ndarray:
        """Indices of the data frames of one key, in file order."""
        return np.flatnonzero(self.key == np.uint32(key))


def empty_frames() -> Frames:
    return Frames(np.empty(0), np.empty(0, np.uint32), np.empty((0, FRAME_BYTES), np.uint8),
                  np.empty(0, np.uint8))


def join(parts: list[tuple], **counts) -> Frames:
    """Frames from (t, key, data, length) array parts (concatenated in order)."""
    if not parts:
        return Frames(**{**empty_frames().__dict__, **counts})
    t, key, data, length = (np.concatenate([p[k] for p in parts]) for k in range(4))
    return Frames(t=t, key=key, data=data, length=length, **counts)


def frames_from_messages(messages, source: str) -> Frames:
    """Collect the frames of an iterable of ``can.Message`` (any python-can reader).

    An exception of the reader (a damaged line or object) stops the collection: the frames
    before it are kept and ``damage`` says what happened.
    """
    ts, keys, payload, lengths = [], [], [], []
    remote, fd = Counter(), Counter()
    errors = 0
    damage = None
    it = iter(messages)
    while True:
        try:
            m = next(it)
        except StopIteration:
            break
        except Exception as exc:  # noqa: BLE001 - the reader's own error on a damaged file
            damage = f"reading stopped after {len(ts)} frames: {type(exc).__name__}: {exc}"
            break
        key = frame_key(m.arbitration_id, m.is_extended_id)
        if m.is_error_frame:
            errors += 1
        elif m.is_remote_frame:
            remote[key] += 1
        elif m.is_fd:
            fd[key] += 1
        else:
            d = bytes(m.data)[:FRAME_BYTES]
            ts.append(m.timestamp)
            keys.append(key)
            lengths.append(len(d))
            payload.append(d.ljust(FRAME_BYTES, b"\0"))
    n = len(ts)
    data = np.frombuffer(b"".join(payload), np.uint8).reshape(n, FRAME_BYTES) if n else \
        np.empty((0, FRAME_BYTES), np.uint8)
    return Frames(t=np.asarray(ts, float), key=np.asarray(keys, np.uint32), data=data,
                  length=np.asarray(lengths, np.uint8), errors=errors, remote=remote, fd=fd,
                  damage=damage)
