"""The project's TOML files (boom, params, thresholds, tolerances): read with one-line errors,
written with :func:`toml_text`.

:func:`read_toml` parses a file. :func:`read_table` turns one parsed table into a frozen
dataclass whose fields declare what they accept, with :func:`setting`::

    @dataclass(frozen=True)
    class FilterParams:
        corner: float = setting(0.5, unit="rad/s", gt=0)
        kind: str = setting("butter", kind=str, choices=("butter", "bessel"))

    p = read_table(FilterParams, {"corner": 0.4}, source="params.toml", table="filter")

Every message is one line ``<source>: [<table>].<key> <problem>, got <value>; <what to do>``;
the same checks (a number and not a bool, finite, within bounds, one of the choices, a list of
the right length) are written once, here. :func:`toml_text` is the one writer: a parsed document
(or parameter tables) back to TOML text that ``tomllib`` reads to the same values.
"""
from __future__ import annotations

import dataclasses
import json
import math
import re
import tomllib
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tcpest.errors import ConfigError

REQUIRED = dataclasses.MISSING


def read_toml(path: str | Path, kind: str, option: str | None = None) -> dict:
    """Parse a TOML file; ConfigError naming the file when it is missing or not valid TOML.

    ``kind`` names the file in messages ("boom", "params", ...); ``option`` the command-line
    option that passes it (e.g. "--boom").
    """
    p = Path(path)
    how = f" with {option}" if option else ""
    if p.is_dir():
        raise ConfigError(f"{p}: is a directory, not a {kind} file; pass a TOML file{how}")
    if not p.is_file():
        raise ConfigError(f"{p}: {kind} file not found; pass an existing TOML file{how}")
    try:
        return tomllib.loads(p.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{p}: not a valid TOML {kind} file ({exc}); fix the TOML syntax "
                          "there") from None


@dataclass(frozen=True)
class Spec:
    """What one field of a TOML table accepts.

    ``kind``: float (any number, stored as float), int (a whole number), str, bool, or a
    dataclass (a sub-table read with :func:`read_table`). ``shape``: "scalar", "list" (stored as
    a tuple) or "either". Bounds apply to every number: ``gt``/``ge`` below, ``lt``/``le``
    above; ``plausible`` bounds |value| ("implausible ...; check the units"). ``length``: the
    name of a context entry (e.g. "n" = the segment count) a list must match. ``parse``: a
    custom converter for values no declaration covers; it returns the value or raises
    ValueError with the problem ("must be ..."). ``tune``: (low, high) bounds of a tunable
    parameter, searched in log space.
    """

    kind: Any = float
    shape: str = "scalar"
    unit: str = ""
    gt: float | None = None
    ge: float | None = None
    lt: float | None = None
    le: float | None = None
    plausible: float | None = None
    choices: tuple | None = None
    length: str | None = None
    nonempty: bool = True
    parse: Callable[[Any], Any] | None = None
    tune: tuple[float, float] | None = None
    doc: str = ""
    context_name: str = ""  # what "implausible" refers to ("a boom")


def setting(default=REQUIRED, **spec) -> Any:
    """A dataclass field with a default and a :class:`Spec` (see the module docstring)."""
    meta = {"spec": Spec(**spec)}
    if isinstance(default, (list, dict)):
        raise TypeError("use a tuple default, not a mutable list/dict")
    if dataclasses.is_dataclass(default) and isinstance(default, type):
        return dataclasses.field(default_factory=default, metadata=meta)
    if dataclasses.is_dataclass(default):
        return dataclasses.field(default_factory=lambda: default, metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def spec_of(f: dataclasses.Field) -> Spec:
    return f.metadata.get("spec") or Spec(kind=_kind_of_default(f.default))


def _kind_of_default(v):
    return type(v) if isinstance(v, (bool, int, str)) else float


def is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _fmt(v) -> str:
    return repr(list(v)) if isinstance(v, tuple) else repr(v)


class _Where:
    """How a key is named in messages: "<source>: [<table>].<key>" by default."""

    def __init__(self, source: str, table: str, label: str | None):
        self.source, self.table = source, table
        self.label = label if label is not None else f"[{table}]." + "{key}"

    def key(self, key: str) -> str:
        return self.label.format(key=key, table=self.table)

    def error(self, key: str, problem: str) -> ConfigError:
        return ConfigError(f"{self.source}: {self.key(key)} {problem}")


def _bound_problem(s: Spec, v: float) -> tuple[str, str] | None:
    """(problem, the bound a value must keep) when ``v`` is out of the declared bounds."""
    if s.gt is not None and not v > s.gt:
        return ("must be positive" if s.gt == 0 else f"must be > {s.gt:g}"), f"> {s.gt:g}"
    if s.ge is not None and not v >= s.ge:
        return ("must not be negative" if s.ge == 0 else f"must be >= {s.ge:g}"), f">= {s.ge:g}"
    if s.lt is not None and not v < s.lt:
        return f"must be < {s.lt:g}", f"< {s.lt:g}"
    if s.le is not None and not v <= s.le:
        return f"must be <= {s.le:g}", f"<= {s.le:g}"
    return None


def _unit(s: Spec) -> str:
    return f" {s.unit}" if s.unit else ""


def _number(w: _Where, key: str, s: Spec, v, shown) -> float | int:
    """One number of field ``key`` (``shown``: the whole value, for the message)."""
    if not math.isfinite(v):
        raise w.error(key, f"must be finite, got {_fmt(shown)}; give a finite number")
    if s.plausible is not None and abs(v) > s.plausible:
        what = f" for {s.context_name}" if s.context_name else ""
        raise w.error(key, f"= {_fmt(shown)} is implausible{what} (|value| at most "
                           f"{s.plausible:g}{_unit(s)}); check the units and the value")
    bound = _bound_problem(s, v)
    if bound:
        values = "values" if isinstance(shown, (list, tuple)) else "a value"
        raise w.error(key, f"{bound[0]}, got {_fmt(shown)}; give {values} {bound[1]}{_unit(s)}")
    if s.kind is int:
        if not float(v).is_integer():
            raise w.error(key, f"must be an integer, got {_fmt(shown)}; give a whole number")
        return int(v)
    return float(v)


def _noun(s: Spec) -> str:
    return {float: "a number", int: "an integer", str: "a string", bool: "true or false"}.get(
        s.kind, "a table")


#: how to write a value of each kind in TOML (the what-to-do part of a wrong type)
_WRITE = {float: "write a number such as 4.0 (no quotes)",
          int: "write a whole number such as 3 (no quotes)",
          str: 'write it in double quotes, e.g. "text"', bool: "write true or false (no quotes)"}


def _expected(s: Spec) -> str:
    """What a field holds, for a missing key: "a list of numbers in m", ..."""
    what = {"list": "a list of numbers", "either": "a number or a list of numbers"}.get(
        s.shape, _noun(s))
    return what + (f" in {s.unit}" if s.unit else "")


def _todo(problem: str) -> str:
    """A what-to-do part for a problem of a custom parser that has none: "must be X" -> "give
    X"."""
    if "; " in problem:
        return ""
    if problem.startswith("must be "):
        return "; give " + problem[len("must be "):]
    return "; correct the value"


def _value(w: _Where, key: str, s: Spec, val, context: dict):
    if s.parse is not None:
        try:
            return s.parse(val)
        except ValueError as exc:
            raise w.error(key, f"{exc}, got {_fmt(val)}{_todo(str(exc))}") from None
    if dataclasses.is_dataclass(s.kind):
        if not isinstance(val, dict):
            raise ConfigError(f"{w.source}: [{w.table}.{key}] must be a table; write it as a "
                              f"[{w.table}.{key}] section of key = value lines")
        return read_table(s.kind, val, source=w.source, table=f"{w.table}.{key}", context=context)
    if s.kind in (str, bool):
        ok = isinstance(val, s.kind)
        if not ok:
            raise w.error(key, f"must be {_noun(s)}, got {_fmt(val)}; {_WRITE[s.kind]}")
        if s.choices is not None and val not in s.choices:
            raise w.error(key, f"= {val!r}; choose one of {', '.join(map(str, s.choices))}")
        return val
    is_list = isinstance(val, list)
    if s.shape == "scalar" and (is_list or not is_number(val)):
        raise w.error(key, f"must be {_noun(s)}, got {_fmt(val)}; {_WRITE[s.kind]}")
    if s.shape == "list" and (not is_list or not all(is_number(v) for v in val)):
        raise w.error(key, f"must be a list of numbers, got {_fmt(val)}; write a list such as "
                           "[9.0, 8.0] (numbers, no quotes)")
    if s.shape == "either" and not (is_number(val) or (is_list and all(is_number(v) for v in val))):
        raise w.error(key, f"must be a number or a list of numbers, got {_fmt(val)}; write a "
                           "number such as 0.5 or a list such as [0.5, 0.4] (no quotes)")
    if not is_list:
        out = _number(w, key, s, val, val)
        if s.choices is not None and out not in s.choices:
            raise w.error(key, f"= {val!r}; choose one of {', '.join(map(str, s.choices))}")
        return out
    if s.nonempty and not val:
        raise w.error(key, "is empty; give at least one value")
    if s.length is not None and s.length in context and len(val) != context[s.length]:
        what = context.get(f"{s.length}_what", f"{context[s.length]} expected")
        raise w.error(key, f"has {len(val)} entries but {what} has {context[s.length]}; give "
                           f"{context[s.length]} values")
    return tuple(_number(w, key, s, v, val) for v in val)


def read_table(cls, data: dict | None, *, source: str = "<memory>", table: str = "table",
               unknown: str = "error", label: str | None = None, context: dict | None = None,
               extra: dict | None = None, title: str | None = None):
    """Build dataclass ``cls`` from a parsed TOML table ``data`` (None -> the defaults).

    ``table``: the table's name in messages ("accel_lp", "sim.sensors"); ``unknown``: "error"
    (a ConfigError listing the known keys) or "warn" (a warning; the keys are ignored);
    ``label``: how a key is named, a format string with ``{key}`` (default
    ``[<table>].{key}``); ``context``: values declarations refer to (e.g.
    ``{"n": 4, "n_what": "segment_lengths"}``); ``title``: how the table is named in messages
    about unknown keys (default ``[<table>]``); ``extra``: further constructor arguments that
    do not come from the table (e.g. ``{"source": path}``). Required fields (no default) missing
    from ``data`` are a ConfigError "missing key [<table>].<key>".
    """
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: [{table}] must be a table of parameters; write it as a "
                          f"[{table}] section of key = value lines")
    context = context or {}
    w = _Where(source, table, label)
    flds = {f.name: f for f in dataclasses.fields(cls) if f.init and f.name != "source"}
    strange = sorted(set(data) - set(flds))
    title = title or f"[{table}]"
    if strange and unknown == "error":
        raise ConfigError(f"{source}: unknown key(s) {', '.join(strange)} in {title}; "
                          f"known keys: {', '.join(flds)}; correct or remove it")
    if strange:
        warnings.warn(f"{source}: unknown key(s) in {title}: {', '.join(strange)} (ignored; "
                      f"known keys: {', '.join(sorted(flds))})", stacklevel=3)
    values = {}
    for name, f in flds.items():
        if name in data:
            values[name] = _value(w, name, spec_of(f), data[name], context)
        elif f.default is REQUIRED and f.default_factory is REQUIRED:
            raise ConfigError(f"{source}: missing key {w.key(name)}; add it: "
                              f"{_expected(spec_of(f))}")
    return cls(**values, **(extra or {}))


def table_fields(cls) -> list[tuple[str, Any, Spec]]:
    """(name, default, spec) of every declared field of ``cls`` (for docs, tuning, checks)."""
    out = []
    for f in dataclasses.fields(cls):
        default = f.default if f.default is not REQUIRED else (
            f.default_factory() if f.default_factory is not REQUIRED else REQUIRED)
        out.append((f.name, default, spec_of(f)))
    return out


# -- writing ----------------------------------------------------------------------------------

_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")


def _toml_string(v: str) -> str:
    """A TOML basic string (JSON's escapes, plus DEL, which TOML does not allow unescaped)."""
    return json.dumps(v, ensure_ascii=False).replace("\x7f", "\\u007f")


def toml_key(k: str) -> str:
    """A key as TOML writes it: bare when it can be, else quoted."""
    return k if _BARE_KEY.match(k) else _toml_string(k)


def toml_value(v) -> str:
    """One TOML value: bool, int, float (shortest round-trip text), string, or an array of
    them (lists, tuples, numpy arrays and scalars too); ValueError for a non-finite number,
    TypeError for anything else."""
    if isinstance(v, (bool, np.bool_)):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        v = float(v)
        if not math.isfinite(v):
            raise ValueError(f"TOML value {v!r} is not finite")
        return repr(v)
    if isinstance(v, str):
        return _toml_string(v)
    if isinstance(v, (list, tuple, np.ndarray)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    raise TypeError(f"no TOML form for {type(v).__name__} {v!r}")


def _is_table_array(v) -> bool:
    return isinstance(v, (list, tuple)) and bool(v) and all(isinstance(e, dict) for e in v)


def toml_text(data: dict, comments: dict | None = None, prefix: str = "") -> str:
    """A TOML document of ``data``, in its order: plain keys first, then nested dicts as
    ``[tables]`` and lists of dicts as ``[[arrays of tables]]``; None values are left out.
    ``comments``: {(table, key): text} written after a value (table "" at the top level,
    "sim.sensors" for a sub-table). ``tomllib.loads`` of the text gives ``data`` back (without
    the None values; tuples and arrays as lists)."""
    comments = comments or {}
    table = prefix.rstrip(".")
    lines = []
    for k, v in data.items():
        if v is None or isinstance(v, dict) or _is_table_array(v):
            continue
        c = comments.get((table, k))
        lines.append(f"{toml_key(k)} = {toml_value(v)}" + (f"  # {c}" if c else ""))
    for k, v in data.items():
        name = f"{prefix}{toml_key(k)}"
        if isinstance(v, dict):
            lines += ["", f"[{name}]", toml_text(v, comments, f"{name}.").strip("\n")]
        elif _is_table_array(v):
            for e in v:
                lines += ["", f"[[{name}]]", toml_text(e, comments, f"{name}.").strip("\n")]
    return "\n".join(lines).lstrip("\n") + "\n"
