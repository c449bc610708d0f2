"""The boom file: geometry, mechanical data and IMU mapping of one boom (TOML).

The one place that loads and validates boom files. Keys (see docs/boom-file.md):

``[boom]``: ``base_height`` (m), ``segment_lengths`` (m, joint to joint, N = len), optional
``label``, ``synthetic`` (bool), ``mass_per_length`` (kg/m), ``EI`` (N m^2), ``tip_mass`` (kg),
``joint_offsets`` (the paper's D_i in m, eq. 8; D_1 unused), ``support_x1`` (x_m of beam 1 in m,
eq. 1b), ``imu_positions`` (fraction of each segment length where its IMU sits, default 0.5).
``[[imu]]``: ``role`` (seg1..segN or tcp), ``topic``, ``xi``, ``zeta``, ``omega`` (axis strings
``[+-][xyz]``). The tables ``[sim]`` (tcpest/sim/params.py) and ``[hydraulics]``
(tcpest/sim/hydraulics.py) are kept in ``Boom.tables`` for the module that owns them to validate;
any other top-level table is ignored with a warning (like unknown keys).

Every number must be finite; lengths and heights must be plausible for a boom: each segment
length and |base_height|, |joint_offsets| at most ``MAX_LENGTH`` = 1000 m; mass_per_length at
most 1e6 kg/m, EI at most 1e15 N m^2, tip_mass at most 1e6 kg (far above any machine, low
enough that the kinematics and the simulator cannot overflow).
"""
from __future__ import annotations

import math
import re
import tomllib
import warnings
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from tcpest.errors import ConfigError

_AXIS = re.compile(r"^[+-][xyz]$")
_BOOM_KEYS = {"base_height", "segment_lengths", "label", "synthetic", "mass_per_length", "EI",
              "tip_mass", "joint_offsets", "support_x1", "imu_positions"}
#: top-level tables of a boom file: [boom], [[imu]] and those kept in Boom.tables for their owners
_TABLES = ("boom", "imu", "sim", "hydraulics")
MAX_LENGTH = 1000.0  # m, bound on each segment length, |base_height| and |joint_offsets|
#: upper bounds (plausibility) of the [boom] numbers; lengths in m, see the module docstring
_MAX = {"segment_lengths": (MAX_LENGTH, "m"), "base_height": (MAX_LENGTH, "m"),
        "joint_offsets": (MAX_LENGTH, "m"), "support_x1": (MAX_LENGTH, "m"),
        "mass_per_length": (1e6, "kg/m"), "EI": (1e15, "N m^2"), "tip_mass": (1e6, "kg")}

#: The shipped synthetic 4-segment, 36 m class boom (not a measured machine).
DEFAULT_BOOM_NAME = "default_boom.toml"


@dataclass(frozen=True)
class ImuSpec:
    """One recorded IMU: its role on the boom, MCAP topic and axis mapping."""

    role: str  # "seg1".."segN" or "tcp"
    topic: str | None = None  # MCAP topic carrying this IMU
    xi: str = "+x"  # message axis (with sign) that is the sensor's xi axis
    zeta: str = "+z"  # message axis that is zeta (xi rotated +90 deg in the boom plane)
    omega: str = "-y"  # gyro axis (with sign) that is d theta/dt

    @property
    def segment(self) -> int | None:
        """Segment index 1..N, or None for the TCP IMU."""
        return None if self.role == "tcp" else int(self.role[3:])


@dataclass(frozen=True)
class Boom:
    """Geometry and mechanical data of a planar N-segment boom."""

    base_height: float  # m, height of joint 1 above ground
    segment_lengths: tuple[float, ...]  # m, joint to joint
    label: str = ""
    synthetic: bool = False
    mass_per_length: tuple[float, ...] | None = None  # kg/m per segment
    EI: tuple[float, ...] | None = None  # N m^2 per segment
    tip_mass: float = 0.0  # kg at the TCP
    joint_offsets: tuple[float, ...] | None = None  # m, D_i of eq. (8)
    support_x1: float | None = None  # m, x_m of beam 1, eq. (1b)
    imu_positions: tuple[float, ...] | None = None  # fraction of L_i, default 0.5
    imus: tuple[ImuSpec, ...] = ()
    tables: dict = field(default_factory=dict)  # other TOML tables, validated by their owners
    source: str = "<memory>"

    @property
    def n_segments(self) -> int:
        return len(self.segment_lengths)

    @property
    def total_length(self) -> float:
        return float(sum(self.segment_lengths))

    def imu_fraction(self, i: int) -> float:
        """Position of segment i's IMU (1-based) as a fraction of its length."""
        return 0.5 if self.imu_positions is None else self.imu_positions[i - 1]

    def imu_for_role(self, role: str) -> ImuSpec | None:
        for spec in self.imus:
            if spec.role == role:
                return spec
        return None

    def check_segments(self, n: int, what: str) -> None:
        """Raise ConfigError unless this boom has n segments (n taken from `what`)."""
        if n != self.n_segments:
            raise ConfigError(
                f"{self.source}: boom has {self.n_segments} segments but {what} has {n}; "
                "use a boom file with one segment length per segment IMU")


def _err(source, msg):
    return ConfigError(f"{source}: {msg}")


def _check_range(src, key, val, shown):
    """ConfigError unless val is finite and |val| within the plausibility bound of key."""
    if not math.isfinite(val):
        raise _err(src, f"[boom].{key} must be finite, got {shown!r}; give a finite number")
    if key in _MAX and abs(val) > _MAX[key][0]:
        bound, unit = _MAX[key]
        raise _err(src, f"[boom].{key} = {shown!r} is implausible for a boom (|value| at most "
                        f"{bound:g} {unit}); check the units and the value")


def _float_list(src, table, key, n=None, positive=True, required=False):
    if key not in table:
        if required:
            raise _err(src, f"missing key [boom].{key}")
        return None
    val = table[key]
    if not isinstance(val, list) or not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                            for v in val):
        raise _err(src, f"[boom].{key} must be a list of numbers, got {val!r}")
    if n is not None and len(val) != n:
        raise _err(src, f"[boom].{key} has {len(val)} entries but segment_lengths has {n}")
    for v in val:
        _check_range(src, key, v, val)
    if positive and any(v <= 0 for v in val):
        raise _err(src, f"[boom].{key} must be positive, got {val!r}")
    return tuple(float(v) for v in val)


def _number(src, table, key, default=None, required=False, minimum=None):
    if key not in table:
        if required:
            raise _err(src, f"missing key [boom].{key}")
        return default
    val = table[key]
    if not isinstance(val, (int, float)) or isinstance(val, bool):
        raise _err(src, f"[boom].{key} must be a number, got {val!r}")
    _check_range(src, key, val, val)
    if minimum is not None and val < minimum:
        raise _err(src, f"[boom].{key} must be >= {minimum}, got {val!r}")
    return float(val)


def boom_from_dict(data: dict, source: str = "<memory>") -> Boom:
    """Validate a parsed boom file and build a :class:`Boom`."""
    if "boom" not in data or not isinstance(data["boom"], dict):
        raise _err(source, "missing table [boom] (needs base_height and segment_lengths)")
    b = data["boom"]
    tables = sorted(set(data) - set(_TABLES))
    if tables:
        known = "[boom], [[imu]], " + ", ".join(f"[{t}]" for t in _TABLES[2:])
        warnings.warn(f"{source}: unknown top-level table(s) or key(s): "
                      f"{', '.join(f'[{t}]' for t in tables)} (ignored; a boom file has the "
                      f"tables {known})", stacklevel=2)
    unknown = sorted(set(b) - _BOOM_KEYS)
    if unknown:
        warnings.warn(f"{source}: unknown key(s) in [boom]: {', '.join(unknown)} (ignored; "
                      f"known keys: {', '.join(sorted(_BOOM_KEYS))})", stacklevel=2)
    lengths = _float_list(source, b, "segment_lengths", required=True)
    if len(lengths) < 1:
        raise _err(source, "[boom].segment_lengths is empty")
    n = len(lengths)
    base = _number(source, b, "base_height", required=True)
    imu_pos = _float_list(source, b, "imu_positions", n)
    if imu_pos is not None and any(p > 1 for p in imu_pos):
        raise _err(source, f"[boom].imu_positions are fractions of the segment length (0..1], got {imu_pos}")
    offsets = _float_list(source, b, "joint_offsets", n, positive=False)
    xm = _number(source, b, "support_x1")
    if xm is not None and not 0 < xm < lengths[0]:
        raise _err(source, f"[boom].support_x1 must lie inside segment 1 (0, {lengths[0]}), got {xm}")
    label = b.get("label", "")
    if not isinstance(label, str):
        raise _err(source, "[boom].label must be a string")
    synthetic = b.get("synthetic", False)
    if not isinstance(synthetic, bool):
        raise _err(source, "[boom].synthetic must be true or false")

    imus = []
    raw_imus = data.get("imu", [])
    if not isinstance(raw_imus, list):
        raise _err(source, "[[imu]] must be an array of tables")
    roles = {f"seg{i}" for i in range(1, n + 1)} | {"tcp"}
    for k, entry in enumerate(raw_imus, 1):
        if not isinstance(entry, dict) or "role" not in entry:
            raise _err(source, f"[[imu]] entry {k} has no role")
        unknown = sorted(set(entry) - {"role", "topic", "xi", "zeta", "omega"})
        if unknown:
            warnings.warn(f"{source}: unknown key(s) in [[imu]] {entry['role']!r}: "
                          f"{', '.join(unknown)} (ignored; known: role, topic, xi, zeta, omega)",
                          stacklevel=2)
        role = entry["role"]
        if role not in roles:
            raise _err(source, f"[[imu]] entry {k}: unknown role {role!r}; use seg1..seg{n} or tcp")
        if any(s.role == role for s in imus):
            raise _err(source, f"[[imu]] role {role!r} appears twice")
        axes = {}
        for key, default in (("xi", "+x"), ("zeta", "+z"), ("omega", "-y")):
            val = entry.get(key, default)
            if not isinstance(val, str) or not _AXIS.match(val):
                raise _err(source, f"[[imu]] {role}: {key} = {val!r} is not an axis of the form "
                                   "[+-][xyz], e.g. \"+x\" or \"-y\"")
            axes[key] = val
        if axes["xi"][1] == axes["zeta"][1]:
            raise _err(source, f"[[imu]] {role}: xi and zeta use the same axis {axes['xi'][1]}")
        topic = entry.get("topic")
        if topic is not None and not isinstance(topic, str):
            raise _err(source, f"[[imu]] {role}: topic must be a string")
        imus.append(ImuSpec(role=role, topic=topic, **axes))

    return Boom(
        base_height=base,
        segment_lengths=lengths,
        label=label,
        synthetic=synthetic,
        mass_per_length=_float_list(source, b, "mass_per_length", n),
        EI=_float_list(source, b, "EI", n),
        tip_mass=_number(source, b, "tip_mass", default=0.0, minimum=0.0),
        joint_offsets=offsets,
        support_x1=xm,
        imu_positions=imu_pos,
        imus=tuple(imus),
        tables={k: v for k, v in data.items() if k in _TABLES and k not in ("boom", "imu")},
        source=source,
    )


def load_boom(path: str | Path | None = None) -> Boom:
    """Load and validate a boom file; ``None`` loads the shipped synthetic default boom."""
    if path is None:
        text = resources.files("tcpest.data").joinpath(DEFAULT_BOOM_NAME).read_text()
        return boom_from_dict(tomllib.loads(text), source=f"<default boom {DEFAULT_BOOM_NAME}>")
    from tcpest.tomlfile import read_toml
    return boom_from_dict(read_toml(path, "boom", "--boom"), source=str(Path(path)))
