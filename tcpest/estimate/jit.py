"""The compiler of the Kalman kernels: numba's ``njit`` with an on-disk cache when one can be had.

Compiled code is cached next to the sources (``__pycache__``) or in the user's cache folder
(numba's rules; ``NUMBA_CACHE_DIR`` overrides). numba checks a cached function only against its
own source file; the kernels call model functions of other modules (and read constants such as
``tcpest.conventions.G``), so here a function's cache entry is tied to the contents of every
module with compiled functions imported before it, and of ``tcpest/conventions.py``: editing
any of them recompiles. When no writable cache location exists (a read-only install and no
writable home) the kernels are compiled in memory once per process instead.
``NUMBA_DISABLE_JIT=1`` runs the same functions as plain Python (slow; used by the tests).
"""
from __future__ import annotations

import hashlib
import inspect
from pathlib import Path

import numba

#: False once a kernel could not get an on-disk cache (compiled per process instead)
CACHING = True

_SOURCES: dict[str, bytes] = {}  # source file -> sha256 of its contents
_CONVENTIONS = Path(__file__).resolve().parents[1] / "conventions.py"


def _digest(path) -> bytes:
    return hashlib.sha256(Path(path).read_bytes()).digest()


def source_stamp(fn) -> bytes:
    """The stamp of ``fn``'s cache entry: its own source file, every file of compiled functions
    registered before it, and tcpest/conventions.py."""
    _SOURCES.setdefault(str(_CONVENTIONS), _digest(_CONVENTIONS))
    path = inspect.getsourcefile(fn)
    if path not in _SOURCES:
        _SOURCES[path] = _digest(path)
    return hashlib.sha256(b"".join(_SOURCES[p] for p in sorted(_SOURCES))).digest()


def _cached(fn, opts):
    """njit(cache=True) with the stamp of :func:`source_stamp`; None without a cache location."""
    try:
        disp = numba.njit(cache=True, **opts)(fn)
    except RuntimeError:  # numba: "cannot cache function ...: no locator available"
        return None
    cache = getattr(disp, "_cache", None)
    index = getattr(cache, "_cache_file", None)
    if not hasattr(index, "_source_stamp"):
        if numba.config.DISABLE_JIT:
            return disp  # plain Python function
        return None  # another numba layout: do not trust its per-file stamp
    index._source_stamp = (index._source_stamp, source_stamp(fn))
    return disp


def jit(fn=None, *, inline: bool = False):
    """``numba.njit(cache=True)`` of ``fn``; without a writable cache location, uncached.

    ``inline``: inlined into the compiled caller (numba's ``inline="always"``): the small model
    functions of the filter step, whose calls would otherwise pass (and reference-count) every
    array of the model and the inputs once per sample.
    """
    global CACHING
    if fn is None:
        return lambda f: jit(f, inline=inline)
    opts = {"inline": "always"} if inline else {}
    if CACHING:
        disp = _cached(fn, opts)
        if disp is not None:
            return disp
        CACHING = False
    return numba.njit(cache=False, **opts)(fn)
