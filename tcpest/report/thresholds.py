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
(section 4.2). The table is read with :func:`tcpest.tomlfile.read_table`; green_max <=
orange_max is checked beside the dataclass (:func:`check_bands`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

from tcpest.errors import ConfigError
from tcpest.tomlfile import read_table, read_toml, setting

_BAND = dict(shape="list", ge=0, unit="m", length="bands")
#: read_table context: every threshold is a pair.
_PAIR = {"bands": 2, "bands_what": "[green_max, orange_max]"}


@dataclass(frozen=True)
class Thresholds:
    """(green_max, orange_max) per key figure of the TCP height error, in m."""

    rmse: tuple[float, float] = setting((0.05, 0.15), **_BAND)
    dyn_rmse: tuple[float, float] = setting((0.02, 0.05), **_BAND)  # after the eq. (21) high-pass
    max_abs: tuple[float, float] = setting((0.15, 0.40), **_BAND)
    p95_abs: tuple[float, float] = setting((0.10, 0.25), **_BAND)
    bias: tuple[float, float] = setting((0.03, 0.10), **_BAND)  # compared on |bias|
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


def check_bands(th: Thresholds, source: str) -> Thresholds:
    """ConfigError unless green_max <= orange_max for every threshold."""
    for f in fields(th):
        if f.name == "source":
            continue
        lo, hi = getattr(th, f.name)
        if lo > hi:
            raise ConfigError(f"{source}: [thresholds].{f.name} must be [green_max, orange_max] with "
                              f"0 <= green_max <= orange_max (metres), got {[lo, hi]!r}")
    return th


def load_thresholds(path: str | Path | None) -> Thresholds:
    """Thresholds from a TOML file (``None`` -> defaults), validated with clear messages."""
    if path is None:
        return Thresholds()
    p = Path(path)
    data = read_toml(p, "thresholds", "--thresholds")
    table = data.get("thresholds", data)
    th = read_table(Thresholds, table, source=str(p), table="thresholds", context=_PAIR)
    return check_bands(replace(th, source=str(p)), str(p))
