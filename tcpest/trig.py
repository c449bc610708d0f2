"""sin and cos of inclination arrays, the trigonometry of eq. (22) and (32).

Large arrays go through the half-angle tangent (the Weierstrass substitution)

    t = tan(theta / 2),  w = 2 / (1 + t^2),  sin(theta) = t w,  cos(theta) = w - 1,

exact identities for every finite theta (at odd multiples of pi, t is about 1.6e16 in floating
point and the formulas still give sin = 1.2e-16, cos = -1). The reason is speed: numpy's float64
``tan`` is SIMD-vectorised on x86-64 (X86_V4 dispatch) while its float64 ``sin`` and ``cos`` run
at about 10-17 ns per element each; here both cost about 8 ns together (outputs included), and
the arrays are processed in cache-sized chunks. Measured against ``np.sin``/``np.cos`` (and ``math``) the result differs
by at most 3.4e-16 absolute for any argument (tests/test_trig.py). Arrays with fewer than
``SMALL`` elements (the per-sample streaming estimators, the simulator) use ``np.sin``/``np.cos``
directly, which is cheaper there; the two paths agree to the same 3.4e-16.
"""
from __future__ import annotations

import numpy as np

#: Below this many elements sin_cos calls np.sin / np.cos (per-call overhead dominates).
SMALL = 64
#: Elements per chunk of the half-angle path (keeps the temporaries in the CPU cache).
CHUNK = 32768


def _half_angle(theta, s, c):
    """sin and cos of theta (1-D or 2-D, any layout) written into s and c (same shape)."""
    np.multiply(theta, 0.5, out=s)
    np.tan(s, out=s)  # t
    np.multiply(s, s, out=c)
    c += 1.0
    np.divide(2.0, c, out=c)  # w = 2 / (1 + t^2)
    s *= c  # sin = t w
    c -= 1.0  # cos = w - 1


def rows_per_chunk(row_size: int) -> int:
    """Leading-axis rows that make one chunk of about CHUNK elements."""
    return max(1, CHUNK // max(1, row_size))


def _chunks(theta):
    """Slices of the leading axis of theta, about CHUNK elements each."""
    step = rows_per_chunk(theta[0].size if theta.ndim > 1 and theta.shape[0] else 1)
    return [slice(a, a + step) for a in range(0, theta.shape[0], step)]


def sin_cos_chunks(theta):
    """Yield (rows, sin, cos) over chunks of the leading axis of theta (1-D or 2-D float array).

    sin and cos are scratch buffers reused between chunks: consume them before the next one.
    """
    rows = _chunks(theta)
    size = (min(rows[0].stop, theta.shape[0]),) + theta.shape[1:] if rows else (0,)
    s, c = np.empty(size), np.empty(size)
    for sl in rows:
        k = theta[sl].shape[0]
        _half_angle(theta[sl], s[:k], c[:k])
        yield slice(sl.start, sl.start + k), s[:k], c[:k]


def sin_cos(theta):
    """(sin(theta), cos(theta)) as new float arrays of theta's shape."""
    theta = np.asarray(theta, dtype=float)
    if theta.size < SMALL:
        return np.sin(theta), np.cos(theta)
    flat = theta.reshape(theta.shape[0], -1) if theta.ndim > 1 else theta
    s, c = np.empty(flat.shape), np.empty(flat.shape)
    for sl in _chunks(flat):
        _half_angle(flat[sl], s[sl], c[sl])
    return s.reshape(theta.shape), c.reshape(theta.shape)
