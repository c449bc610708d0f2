"""sin and cos of inclination arrays, the trigonometry of eq. (22) and (32).

Large arrays go through the half-angle tangent (the Weierstrass substitution)

    t = tan(theta / 2),  w = 2 / (1 + t^2),  sin(theta) = t w,  cos(theta) = w - 1,

exact identities for every finite theta (at odd multiples of pi, t is about 1.6e16 in floating
point and the formulas still give sin = 1.2e-16, cos = -1). The reason is speed: numpy's float64
``tan`` is SIMD-vectorised on x86-64 (X86_V4 dispatch) while its float64 ``sin`` and ``cos`` run
at about 10-17 ns per element; here both cost about 4 ns together, and the arrays are processed
in cache-sized chunks. Measured against ``np.sin``/``np.cos`` (and ``math``) the result differs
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


def sin_cos_chunks(theta):
    """Yield (rows, sin, cos) over chunks of the leading axis of theta (1-D or 2-D float array).

    sin and cos are scratch buffers reused between chunks: consume them before the next one.
    """
    step = rows_per_chunk(theta[0].size if theta.ndim > 1 and theta.shape[0] else 1)
    s, c = np.empty((step,) + theta.shape[1:]), np.empty((step,) + theta.shape[1:])
    for a in range(0, theta.shape[0], step):
        blk = theta[a:a + step]
        k = blk.shape[0]
        _half_angle(blk, s[:k], c[:k])
        yield slice(a, a + k), s[:k], c[:k]


def sin_cos(theta):
    """(sin(theta), cos(theta)) as new float arrays of theta's shape."""
    theta = np.asarray(theta, dtype=float)
    if theta.size < SMALL:
        return np.sin(theta), np.cos(theta)
    flat = theta.reshape(theta.shape[0], -1) if theta.ndim > 1 else theta
    s, c = np.empty(flat.shape), np.empty(flat.shape)
    step = rows_per_chunk(flat[0].size)
    for a in range(0, flat.shape[0], step):
        _half_angle(flat[a:a + step], s[a:a + step], c[a:a + step])
    return s.reshape(theta.shape), c.reshape(theta.shape)
