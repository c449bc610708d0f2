"""Decimal text of float arrays, vectorised, exactly as Python prints each number.

Writing a run folder formats millions of floats; one ``'%.10g' % x`` or ``repr(x)`` per value
costs 0.3-0.7 us each. Here whole arrays are formatted at once into fixed-width character
matrices:

* :func:`g10_text`: ``'%.10g' % x`` (estimates.csv), digits from a scaled float64 product
  whose error bound is far below the rounding decision; the few values near a rounding tie,
  zeros, non-finite and extreme magnitudes go through Python's own formatting;
* :func:`repr_text`: ``repr(x)``, the shortest round-trip decimal (the time stamps of
  estimates.csv, every number of estimates.mcap), from orjson's shortest-digit output, which
  has the same digits as ``repr`` and the same layout for 1e-4 <= |x| < 1e16; below 1e-4 its
  digits are laid out again as ``repr`` does (``0.000015`` and ``1.5e-7`` become ``1.5e-05``
  and ``1.5e-07``: a gyro bias near zero is a whole column of them), and from 1e16 on the
  values go through ``repr``.

A :class:`Text` is ``chars`` (n, w) uint8 with ``keep`` (n, w) bool marking the characters
that belong to each row's text. :func:`join` lays texts and literal separators out side by
side, row by row (several layouts interleave their rows: one MCAP message per topic and
sample), and compacts them into one byte buffer.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import orjson


@dataclass
class Text:
    """Texts of n values: ``chars`` (n, w) uint8, ``keep`` (n, w) bool (the real characters)."""

    chars: np.ndarray
    keep: np.ndarray

    @property
    def lengths(self) -> np.ndarray:
        return self.keep.sum(axis=1)

    def strings(self) -> list[bytes]:
        """The texts as bytes objects (for tests and small outputs)."""
        return [bytes(c[k]) for c, k in zip(self.chars, self.keep)]


def _override(text: Text, idx: np.ndarray, strings) -> None:
    """Put ``strings`` (bytes) into rows ``idx`` of ``text``."""
    if idx.size == 0:
        return
    if idx.size < 32:
        for i, b in zip(idx.tolist(), strings):
            text.chars[i, :len(b)] = np.frombuffer(b, np.uint8)
            text.keep[i] = False
            text.keep[i, :len(b)] = True
        return
    lengths = np.fromiter(map(len, strings), np.int64, idx.size)
    w = text.chars.shape[1]
    if lengths.max() > w:
        raise ValueError(f"number text longer than the column width {w}")
    rows = np.repeat(idx, lengths)
    cols = np.arange(rows.size) - np.repeat(np.cumsum(lengths) - lengths, lengths)
    text.keep[idx] = False
    text.chars[rows, cols] = np.frombuffer(b"".join(strings), np.uint8)
    text.keep[rows, cols] = True


def _windows(buf: np.ndarray, starts: np.ndarray, w: int) -> np.ndarray:
    """(n, w) uint8: the w bytes of ``buf`` from each start (zeros past the end), copied as one
    w-byte element per row (a strided view of the buffer at every byte offset)."""
    padded = np.concatenate([buf, np.zeros(w, np.uint8)])
    view = np.ndarray(shape=(padded.size - w + 1,), dtype=f"V{w}", buffer=padded, strides=(1,))
    return view[starts].view(np.uint8).reshape(-1, w)


# ----------------------------------------------------------------------------------- %.10g
_W10 = 17  # "-1.234567891e-100"
# fl(10**k) for k = -330..330, correctly rounded (Python's float() of the decimal literal)
_P10 = np.array([float(f"1e{k}") for k in range(-330, 331)])
# a number's source bytes (24 per value, three uint64): digits 0-3, 4-6 and 7-9 of the
# 10-digit mantissa (bytes 0-3, 4-6, 8-10), then the literals '.', '0', 'e', the exponent's
# sign and three digits, and the minus sign (bytes 16-23)
_DIGIT = np.array([0, 1, 2, 3, 4, 5, 6, 8, 9, 10])
_POINT, _ZERO, _E, _ESIGN, _E100, _E10, _E1, _MINUS = range(16, 24)


def _ascii(width: int) -> tuple[np.ndarray, np.ndarray]:
    """All ``width``-digit groups as ASCII in a uint64 (10**width,), and their trailing zeros."""
    k = np.arange(10 ** width)
    digits = np.zeros((k.size, 8), np.uint8)
    digits[:, :width] = (k[:, None] // 10 ** np.arange(width - 1, -1, -1)) % 10 + 48
    tz = np.zeros(k.size, np.int8)
    for j in range(1, width + 1):
        tz[k % 10 ** j == 0] = j
    return digits.view(np.uint64).reshape(-1), tz


def _literals() -> np.ndarray:
    """The literal bytes for each decimal exponent -400..399 as uint64 (800,)."""
    e = np.arange(-400, 400)
    ae = np.abs(e)
    lit = np.zeros((800, 8), np.uint8)
    lit[:, :3] = np.frombuffer(b".0e", np.uint8)
    lit[:, 3] = np.where(e < 0, ord("-"), ord("+"))
    lit[:, 4], lit[:, 5], lit[:, 6] = ae // 100 % 10 + 48, ae // 10 % 10 + 48, ae % 10 + 48
    lit[:, 7] = ord("-")
    return lit.view(np.uint64).reshape(-1)


(_D4, _TZ4), (_D3, _TZ3), _LIT = _ascii(4), _ascii(3), _literals()


def _layouts():
    """Per layout class: the source byte of every output position and its rank: a position is
    kept when its rank is below the row's kept length L (rank 0: always; 127: never). Class
    X + 4 is fixed notation with decimal exponent X (-4..9), 14 and 15 scientific notation
    with a two- and a three-digit exponent. Position 0 is the sign (set per row)."""
    src = np.full((16, _W10), _ZERO, np.intp)
    rank = np.full((16, _W10), 127, np.int8)
    npoint = np.zeros(16, np.int8)  # digits before the decimal point (L = sig + 1 beyond)
    for c in range(16):
        if c < 14 and c >= 4:  # d.dd: digits 0..X always, the point and digit j from rank j+1
            x = c - 4
            seq = [(j, 0) for j in range(x + 1)] + [(-_POINT, x + 1)]
            seq += [(j, j + 1) for j in range(x + 1, 10)]
            npoint[c] = x + 1
        elif c < 4:  # 0.000dd
            seq = [(-_ZERO, 0), (-_POINT, 0)] + [(-_ZERO, 0)] * (3 - c)
            seq += [(j, j + 1) for j in range(10)]
        else:  # d.ddde+XX
            seq = [(0, 0), (-_POINT, 1)] + [(j, j + 1) for j in range(1, 10)]
            seq += [(-_E, 0), (-_ESIGN, 0)] + ([(-_E100, 0)] if c == 15 else [])
            seq += [(-_E10, 0), (-_E1, 0)]
            npoint[c] = 1
        for p, (d, r) in enumerate(seq, start=1):
            src[c, p] = _DIGIT[d] if d >= 0 else -d
            rank[c, p] = r
    src[:, 0] = _MINUS
    return src, rank, npoint


_SRC, _RANK, _NPOINT = _layouts()


def g10_text(values, nan: bytes = b"") -> Text:
    """``'%.10g' % x`` for every value (NaN as ``nan``, infinities as 'inf'/'-inf').

    Ten significant digits, trailing zeros removed, scientific notation below 1e-4 and from
    1e10 on, exactly as C's printf (round half to even on the binary value)."""
    x = np.ascontiguousarray(values, dtype=float).reshape(-1)
    n = x.size
    if n == 0:
        return Text(np.zeros((0, _W10), np.uint8), np.zeros((0, _W10), bool))
    ax = np.abs(x)
    regular = (ax >= 1e-280) & (ax <= 1e280)  # excludes 0, subnormals, inf, NaN
    safe = np.where(regular, ax, 1.0)
    e = np.floor((np.frexp(safe)[1] - 1) * 0.3010299956639812).astype(np.int64)  # or one low
    e += safe >= _P10[e + 331]
    s = safe * _P10[339 - e]  # ax * 10**(9 - e), relative error < 3e-16
    # s is within 3e-6 of the exact product: its nearest integer is the correctly rounded
    # 10-digit mantissa unless s is within 1e-3 of a tie or off the range (Python decides)
    frac = s - np.floor(s)
    ok = regular & (np.abs(frac - 0.5) > 1e-3) & (s >= 1e9) & (s < 1e10)
    m = np.where(ok, np.floor(s + 0.5), 1e9).astype(np.int64)
    carry = m == 10_000_000_000  # 9999999999.5.. rounds up to the next power of ten
    m[carry] = 1_000_000_000
    e = np.where(ok, e + carry, 0)
    d4 = m // 1_000_000
    r = m - d4 * 1_000_000
    d3a = r // 1000
    d3b = r - d3a * 1000
    src = np.empty((n, 3), np.uint64)
    src[:, 0] = _D4[d4] | (_D3[d3a] << np.uint64(32))
    src[:, 1], src[:, 2] = _D3[d3b], _LIT[e + 400]
    src = src.view(np.uint8)
    tz = np.where(d3b != 0, _TZ3[d3b], np.where(d3a != 0, 3 + _TZ3[d3a], 6 + _TZ4[d4]))
    sig = 10 - tz  # significant digits
    cls = np.where((e >= -4) & (e < 10), e + 4, np.where(np.abs(e) < 100, 14, 15))
    npoint = _NPOINT[cls]
    length = np.where(sig > npoint, sig + 1, npoint).astype(np.int8)  # kept ranks
    counts = np.bincount(cls, minlength=16)
    order = np.argsort(-counts, kind="stable")[:np.count_nonzero(counts)].tolist()
    c = order[0]  # the most common layout for every row, then the others' rows
    chars = src[:, _SRC[c]]
    keep = _RANK[c] < length[:, None]
    rowwise = src.view("V24").reshape(-1)  # one 24-byte element per row: fast row gathers
    for c in order[1:]:
        rows = np.flatnonzero(cls == c)
        chars[rows] = rowwise[rows].view(np.uint8).reshape(-1, 24)[:, _SRC[c]]
        keep[rows] = _RANK[c] < length[rows, None]
    keep[:, 0] = x < 0
    text = Text(chars, keep)
    rest = np.flatnonzero(~ok)
    if rest.size:
        vals = x[rest].tolist()
        _override(text, rest, [nan if v != v else ("%.10g" % v).encode() for v in vals])
    return text


# ------------------------------------------------------------------------------------ repr
_WR = 24  # "-2.2250738585072014e-308"


def repr_text(values, nonfinite: bytes | None = b"null") -> Text:
    """``repr(x)`` for every value, the shortest decimal that reads back as x.

    ``nonfinite``: the text of NaN and infinities (JSON ``null``); None writes them as repr
    does ('nan', 'inf', '-inf')."""
    x = np.ascontiguousarray(values, dtype=float).reshape(-1)
    n = x.size
    if n == 0:
        return Text(np.zeros((0, _WR), np.uint8), np.zeros((0, _WR), bool))
    buf = np.frombuffer(orjson.dumps(x, option=orjson.OPT_SERIALIZE_NUMPY), np.uint8)[1:-1]
    commas = np.flatnonzero(buf == ord(","))
    if commas.size != n - 1:
        raise ValueError(f"orjson wrote {commas.size + 1} numbers for {n} values")
    starts = np.concatenate(([0], commas + 1))
    lengths = np.diff(np.concatenate((starts, [buf.size + 1]))) - 1
    chars = _windows(buf, starts, _WR)
    keep = np.arange(_WR) < lengths[:, None]
    text = Text(chars, keep)
    ax = np.abs(x)
    finite = np.isfinite(x)
    small = np.flatnonzero(finite & (ax != 0) & (ax < 1e-4))
    if small.size:
        _small_layout(text, small, x[small] < 0)
    other = np.flatnonzero(finite & (ax >= 1e16))
    if other.size:
        _override(text, other, [repr(v).encode() for v in x[other].tolist()])
    bad = np.flatnonzero(~finite)
    if bad.size:
        _override(text, bad, [nonfinite if nonfinite is not None else repr(v).encode()
                              for v in x[bad].tolist()])
    return text


def _small_layout(text: Text, idx: np.ndarray, neg: np.ndarray) -> None:
    """Rows ``idx`` of orjson's texts of 0 < |x| < 1e-4, rewritten as ``repr`` writes them:
    ``[-]0.0000DDD`` (orjson's fixed form, exponent -5) becomes ``[-]D.DDe-05`` and
    ``[-]M.MMe-K`` gets a two-digit exponent ``e-0K``; the digits stay orjson's."""
    chars, keep = text.chars[idx], text.keep[idx]
    n_chars = keep.sum(axis=1)
    is_e = chars == ord("e")
    has_e = (is_e & keep).any(axis=1)
    rows = np.arange(idx.size)
    ex = np.flatnonzero(has_e)
    if ex.size:  # [-]M.MMe-K: a '0' before a one-digit exponent
        one = ex[n_chars[ex] - np.argmax(is_e[ex], axis=1) - 2 == 1]
        last = n_chars[one] - 1
        chars[one, last + 1] = chars[one, last]
        chars[one, last] = ord("0")
        keep[one, last + 1] = True
    for sign in (0, 1):  # [-]0.0000DDD -> [-]D.DDe-05
        fx = rows[~has_e & (neg == bool(sign))]
        if not fx.size:
            continue
        k = n_chars[fx] - sign - 6  # significant digits
        c = chars[fx]
        c[:, sign] = c[:, sign + 6]
        c[:, sign + 1] = ord(".")
        c[:, sign + 2:_WR - 5] = chars[fx, sign + 7:_WR].copy()[:, :_WR - 7 - sign]
        end = sign + 1 + np.where(k > 1, k, 0)  # where "e-05" starts
        pos = end[:, None] + np.arange(4)
        c[np.arange(fx.size)[:, None], pos] = np.frombuffer(b"e-05", np.uint8)
        chars[fx] = c
        keep[fx] = np.arange(_WR) < (end + 4)[:, None]
    text.chars[idx] = chars
    text.keep[idx] = keep


# ----------------------------------------------------------------------------------- layout
def join(layouts, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Rows of one or more layouts (each a list of :class:`Text` and literal bytes, all of ``n``
    rows) laid out side by side and compacted: (bytes (uint8), lengths (n * len(layouts),)),
    the rows in the order row 0 of every layout, row 1 of every layout, ..."""
    width = lambda p: p.chars.shape[1] if isinstance(p, Text) else len(p)
    spans = [sum(map(width, parts)) for parts in layouts]
    chars = np.empty((n, sum(spans)), np.uint8)
    keep = np.ones((n, sum(spans)), bool)
    o = 0
    for p in (p for parts in layouts for p in parts):
        w = width(p)
        if isinstance(p, Text):
            chars[:, o:o + w] = p.chars
            keep[:, o:o + w] = p.keep
        else:
            chars[:, o:o + w] = np.frombuffer(bytes(p), np.uint8)
        o += w
    bounds = np.cumsum([0] + spans)
    lengths = np.stack([keep[:, a:b].sum(axis=1) for a, b in zip(bounds[:-1], bounds[1:])],
                       axis=1)
    return chars[keep], lengths.reshape(-1)
