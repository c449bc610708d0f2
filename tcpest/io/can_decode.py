"""Vectorised decoding of CAN signals from the payloads of one arbitration id (DBC bit layouts).

A signal of a CAN database is a bit field of the frame's payload: ``start`` bit, ``length``
bits, Intel (little endian: ``start`` is the least significant bit, bits numbered from byte 0
bit 0 upwards) or Motorola (big endian: ``start`` is the most significant bit in the DBC's
"sawtooth" numbering, byte 0 bit 7 .. byte 7 bit 0), unsigned or two's complement, or an IEEE
float of 32/64 bits; its physical value is ``raw * scale + offset``. Decoding works on all frames
of one id at once: the (n, 8) payload array is read as n 64-bit words (little or big endian) and
each signal is a shift and a mask of them. Cross-checked against cantools' own decoding on every
layout in tests/io/test_can_decode.py.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tcpest.errors import ConfigError

FRAME_BYTES = 8  # classic CAN payload


@dataclass(frozen=True)
class SignalLayout:
    """Where one signal sits in its frame and how its raw value becomes physical."""

    name: str  # "MESSAGE.SIGNAL"
    frame_id: int  # arbitration id of the message
    start: int  # DBC start bit (Intel: LSB; Motorola: MSB, sawtooth numbering)
    length: int  # bits, 1 .. 64
    little_endian: bool  # Intel byte order
    signed: bool = False  # two's complement
    is_float: bool = False  # IEEE 754 single (32 bits) or double (64 bits)
    scale: float = 1.0
    offset: float = 0.0
    unit: str = ""  # the database's unit string

    @property
    def lsb(self) -> int:
        """Position of the least significant bit in the 64-bit word the payload is read as
        (little-endian word for Intel, big-endian word for Motorola)."""
        if self.little_endian:
            return self.start
        msb = (self.start // 8) * 8 + (7 - self.start % 8)  # big-endian bit index from the MSB
        return 63 - (msb + self.length - 1)

    @property
    def n_bytes(self) -> int:
        """Payload bytes a frame needs to carry the whole signal."""
        if self.little_endian:
            return (self.start + self.length - 1) // 8 + 1
        return (63 - self.lsb) // 8 + 1

    @property
    def raw_limits(self) -> tuple[int, int]:
        """The smallest and the largest raw integer the field can hold (its clipping values)."""
        if self.signed:
            return -(1 << (self.length - 1)), (1 << (self.length - 1)) - 1
        return 0, (1 << self.length) - 1


def layout_of(message, signal) -> SignalLayout:
    """The :class:`SignalLayout` of a cantools signal of ``message``; ConfigError for layouts
    tcpest does not decode (multiplexed signals, floats other than 32/64 bits)."""
    name = f"{message.name}.{signal.name}"
    if signal.multiplexer_ids is not None or signal.is_multiplexer:
        raise ConfigError(f"{name}: multiplexed signal (mux ids {signal.multiplexer_ids}); tcpest "
                          "decodes plain signals only; map a signal without multiplexing")
    if signal.is_float and signal.length not in (32, 64):
        raise ConfigError(f"{name}: float signal of {signal.length} bits; only 32 and 64 bit "
                          "IEEE floats are decoded")
    return SignalLayout(name=name, frame_id=int(message.frame_id), start=int(signal.start),
                        length=int(signal.length),
                        little_endian=signal.byte_order == "little_endian",
                        signed=bool(signal.is_signed), is_float=bool(signal.is_float),
                        scale=float(signal.scale), offset=float(signal.offset),
                        unit=(signal.unit or "").strip())


def payload_words(payload: np.ndarray, little_endian: bool) -> np.ndarray:
    """(n,) uint64 of (n, k) uint8 payloads (k <= 8, zero-padded to 8 bytes) read as one word."""
    p = np.ascontiguousarray(payload, dtype=np.uint8)
    if p.shape[1] < FRAME_BYTES:
        p = np.concatenate([p, np.zeros((p.shape[0], FRAME_BYTES - p.shape[1]), np.uint8)], axis=1)
    return p[:, :FRAME_BYTES].copy().view("<u8" if little_endian else ">u8").reshape(-1).astype(np.uint64)


def raw_values(words: np.ndarray, layout: SignalLayout) -> np.ndarray:
    """The signal's raw field of every word (:func:`payload_words`): uint64 for unsigned,
    int64 (sign-extended) for signed fields."""
    n = layout.length
    mask = np.uint64(0xFFFFFFFFFFFFFFFF) if n == 64 else np.uint64((1 << n) - 1)
    raw = (words >> np.uint64(layout.lsb)) & mask
    if not layout.signed or layout.is_float:
        return raw
    if n == 64:
        return raw.view(np.int64)
    r = raw.astype(np.int64)
    return r - (((r >> (n - 1)) & 1) << n)


def physical(raw: np.ndarray, layout: SignalLayout) -> np.ndarray:
    """Physical values (float64) of raw fields: IEEE bits for float signals, then
    ``raw * scale + offset``."""
    if layout.is_float:
        val = (raw.astype(np.uint32).view(np.float32) if layout.length == 32
               else raw.view(np.float64)).astype(float)
    else:
        val = raw.astype(float)
    return val * layout.scale + layout.offset


def decode(payload: np.ndarray, layout: SignalLayout) -> np.ndarray:
    """Physical values (float64) of one signal in every (n, k) uint8 payload of its id."""
    return physical(raw_values(payload_words(payload, layout.little_endian), layout), layout)


def clipped(raw: np.ndarray, layout: SignalLayout) -> tuple[int, int]:
    """(frames at the smallest, frames at the largest raw value) of an integer signal: a value
    range that clips (a float signal has none: (0, 0))."""
    if layout.is_float:
        return 0, 0
    lo, hi = layout.raw_limits
    if layout.signed:
        return int(np.count_nonzero(raw == lo)), int(np.count_nonzero(raw == hi))
    return int(np.count_nonzero(raw == np.uint64(lo))), int(np.count_nonzero(raw == np.uint64(hi)))
