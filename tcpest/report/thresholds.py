"""Colour bands of the key-figures table: green / orange / red by user thresholds (TOML).

File format (all keys optional, values in metres, ``[green_max, orange_max]``)::

    [thresholds]
    rmse = [0.05, 0.15]
    dyn_rmse = [0.02, 0.05]
    max_abs = [0.15, 0.40]
    p95_abs = [0.10, 0.25]
    bias = [0.03, 0.10]      # compared on |bias|

A value <= green_max is green, <= orange_max orange, above it red. The defaults follow the
paper: a few cm of dynamic TCP error are acceptable (section 5), ~5 cm is "considerable"
(section 4.2).
"""
from __future__ import annotations

import math

from dataclasses import dataclass, field, fields
from pathlib import Path

from tcpest.errors import ConfigError
from tcpest.tomlfile import read_toml


@dataclass(frozen=True)
class Thresholds:
    """(green_max, orange_max) per key figure of the TCP height error, in m."""

    rmse: tuple[float, float] = (0.05, 0.15)  # m
    dyn_rmse: tuple[float, float] = (0.02, 0.05)  # m, after the eq. (21) high-pass
    max_abs: tuple[float, float] = (0.15, 0.40)  # m
    p95_abs: tuple[float, float] = (0.10, 0.25)  # m
    bias: tuple[float, float] = (0.03, 0.10)  # m, on |bias|
    source: str = field(default="defaults", compare=False)

    def band(self, metric: str, value: float) -> str | None:
        """'green', 'orange', 'red' for a metric value; None if the metric has no band."""
        lim = getattr(self, metric, None)
        if not isinstance(lim, tuple) or value is None or not math.isfinite(value):
            return None
        v = abs(value)
        return "green" if v <= lim[0] else "orange" if v <= lim[1] else "red"

    def as_dict(self) -> dict:
        return {f.name: list(getattr(self, f.name)) for f in fields(self) if f.name != "source"}


def load_thresholds(path: str | Path | None) -> Thresholds:
    """Thresholds from a TOML file (``None`` -> defaults), validated with clear messages."""
    if path is None:
        return Thresholds()
    p = Path(path)
    data = read_toml(p, "thresholds")
    table = data.get("thresholds", data)
    if not isinstance(table, dict):
        raise ConfigError(f"{p}: [thresholds] must be a table")
    known = {f.name for f in fields(Thresholds) if f.name != "source"}
    kw = {}
    for key, val in table.items():
        if key not in known:
            raise ConfigError(f"{p}: unknown threshold {key!r}; use one of {', '.join(sorted(known))}")
        if (not isinstance(val, list) or len(val) != 2
                or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in val)
                or not 0 <= val[0] <= val[1]):
            raise ConfigError(f"{p}: threshold {key} must be [green_max, orange_max] with "
                              f"0 <= green_max <= orange_max (metres), got {val!r}")
        kw[key] = (float(val[0]), float(val[1]))
    return Thresholds(**kw, source=str(p))
