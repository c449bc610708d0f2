"""Unit strings of CAN database signals and MDF channels, as factors to m/s^2 and rad/s.

The spellings are compared after :func:`normalise` (case, spaces, ``²`` -> ``^2``, ``º`` -> ``°``,
``sec`` -> ``s``); the table is documented in docs/formats.md#units-of-signals. Spellings that
can mean something else as well (``rps``: revolutions or radians per second, ``1/s``) are left
out on purpose: such a unit must be stated with --accel-units / --gyro-units.
"""
from __future__ import annotations

import math

from tcpest.conventions import G

_DEG = math.pi / 180.0
#: normalised spelling -> factor to m/s^2
ACCEL = {
    **dict.fromkeys(("m/s^2", "m/s2", "m/s/s", "m*s^-2", "ms^-2", "m.s^-2", "m.s-2", "ms-2",
                     "m*s-2", "mps2", "mpss", "m/(s^2)", "m/(s*s)", "m/s*s"), 1.0),
    **dict.fromkeys(("g", "g0", "gn", "g_n"), G),
    **dict.fromkeys(("mg", "milli-g", "millig"), G * 1e-3),
    **dict.fromkeys(("cm/s^2", "cm/s2", "gal"), 0.01),
    **dict.fromkeys(("mm/s^2", "mm/s2"), 0.001),
}
#: normalised spelling -> factor to rad/s
GYRO = {
    **dict.fromkeys(("rad/s", "rad*s^-1", "rads^-1", "rad.s^-1", "rad.s-1", "rads-1",
                     "rad*s-1", "radps", "radian/s", "radians/s"), 1.0),
    **dict.fromkeys(("mrad/s",), 1e-3),
    **dict.fromkeys(("deg/s", "°/s", "dps", "degree/s", "degrees/s", "deg*s^-1", "°*s^-1",
                     "degs^-1", "°s^-1", "deg.s^-1", "deg.s-1"), _DEG),
    **dict.fromkeys(("mdeg/s", "mdps", "m°/s"), _DEG * 1e-3),
}
KINDS = {"accel": (ACCEL, "m/s^2"), "gyro": (GYRO, "rad/s")}


def normalise(unit: str) -> str:
    """A unit string in the form the tables use."""
    u = (unit or "").strip().replace("²", "^2").replace("º", "°").replace("˚", "°").lower()
    u = "".join(u.split())
    return u.replace("/sec", "/s").replace("/second", "/s")


def unit_factor(unit: str, kind: str) -> float | None:
    """Factor from ``unit`` to m/s^2 (``kind`` "accel") or rad/s ("gyro"); None when the
    spelling is not in the table."""
    return KINDS[kind][0].get(normalise(unit))


def unit_kind(unit: str) -> str | None:
    """"accel" or "gyro" when ``unit`` is one of either table's spellings, else None."""
    u = normalise(unit)
    return next((k for k, (table, _) in KINDS.items() if u in table), None)
