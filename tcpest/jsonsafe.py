"""JSON-safe copies of result data (numpy scalars/arrays to Python, NaN/inf to null), and
JSON objects read back into the dataclasses they describe (:func:`from_json`)."""
from __future__ import annotations

import dataclasses
import json
import math
import types
import typing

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


class JsonTypeError(ValueError):
    """A value of a JSON file of the wrong kind for its record (:func:`from_json`)."""


_KINDS = {float: "a number", int: "a whole number", str: "text", bool: "true or false",
          list: "a list", tuple: "a list", dict: "an object"}


def from_json(cls, d, where: str = "", missing: list | None = None):
    """The dataclass ``cls`` from the JSON object ``d``: every field from its key (the field's
    name, or its metadata "key", dotted for a nested one), checked against its annotation;
    an absent key gives the field's default (None without one) and is appended to
    ``missing`` (also within a nested record, unless its field's metadata says "partial").
    JsonTypeError for a value of the wrong kind."""
    if not isinstance(d, dict):
        raise JsonTypeError(f"{where or 'the file'} is {_shown(d)}, not an object")
    hints, kw = typing.get_type_hints(cls), {}
    for f in dataclasses.fields(cls):
        key = f.metadata.get("key", f.name)
        name, v = f"{where}.{key}" if where else key, d
        for k in key.split("."):
            v = v.get(k, f) if isinstance(v, dict) else f  # the field itself: absent
        if v is not f:
            inner = None if f.metadata.get("partial") else missing
            kw[f.name] = _value(hints[f.name], v, name, inner)
        elif missing is not None:
            missing.append(name)
        if v is f and f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            kw[f.name] = None
    return cls(**kw)


def _value(hint, v, name: str, missing: list | None = None):
    """``v`` checked against the annotation ``hint`` (numbers as float, lists of records ...);
    the absent keys of a nested record (not of one in a list) go to ``missing`` too."""
    union = typing.get_origin(hint) in (typing.Union, types.UnionType)
    options = typing.get_args(hint) if union else (hint,)
    if v is None and type(None) in options:
        return None
    for h in options:
        kind, args = typing.get_origin(h) or h, typing.get_args(h)
        if dataclasses.is_dataclass(kind) and isinstance(v, dict):
            return from_json(kind, v, name, missing)
        if kind in (list, tuple) and isinstance(v, list):
            return kind(_value(args[0], x, f"{name}[{i}]") if args else x for i, x in enumerate(v))
        if kind is dict and isinstance(v, dict):
            return {k: _value(args[1], x, f"{name}.{k}") for k, x in v.items()} if args else v
        if kind in (object, typing.Any):
            return v
        if kind is float and type(v) in (int, float):
            return float(v)
        if kind in (int, str, bool) and type(v) is kind:
            return v
    what = " or ".join(_KINDS.get(typing.get_origin(h) or h, "an object") for h in options
                       if h is not type(None))
    raise JsonTypeError(f"{name} is {_shown(v)}, not {what}")


def _shown(v) -> str:
    text = json.dumps(v, default=str)
    return text if len(text) <= 40 else text[:37] + "..."
