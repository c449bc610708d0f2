"""JSON-safe copies of result data: numpy scalars/arrays to Python, NaN/inf to null."""
from __future__ import annotations

import math

import numpy as np


def json_safe(obj):
    """Recursively convert ``obj`` so that ``json.dumps(..., allow_nan=False)`` accepts it.

    numpy arrays and scalars become lists/floats/ints/bools, tuples become lists, non-finite
    floats become None, complex numbers [re, im], dict keys strings.
    """
    if isinstance(obj, dict):
        return {str(k): json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return json_safe(obj.tolist())
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, complex):
        return [json_safe(obj.real), json_safe(obj.imag)]
    return obj
