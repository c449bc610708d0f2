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

import re
import tomllib
import warnings
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from tcpest.errors import ConfigError
from tcpest.tomlfile import read_table, read_toml, setting

_AXIS = re.compile(r"^[+-][xyz]$")
#: kinematics models of the boom: eq. (22) with the IMU angles, or the elastic beam correction
KINEMATICS = ("rigid", "elastic")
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
    kinematics: str = "rigid"  # "rigid" (eq. 22) or "elastic"; see load_boom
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


def _lengths(v, name):
    return dict(plausible=_MAX[name][0], unit=_MAX[name][1], context_name="a boom")


@dataclass(frozen=True)
class BoomTable:
    """The ``[boom]`` table as declared (read by :func:`tcpest.tomlfile.read_table`)."""

    segment_lengths: tuple[float, ...] = setting(shape="list", gt=0, **_lengths(0, "segment_lengths"))
    base_height: float = setting(**_lengths(0, "base_height"))
    label: str = setting("", kind=str)
    synthetic: bool = setting(False, kind=bool)
    mass_per_length: tuple[float, ...] | None = setting(None, shape="list", gt=0, length="n",
                                                        **_lengths(0, "mass_per_length"))
    EI: tuple[float, ...] | None = setting(None, shape="list", gt=0, length="n", **_lengths(0, "EI"))
    tip_mass: float = setting(0.0, ge=0, **_lengths(0, "tip_mass"))
    joint_offsets: tuple[float, ...] | None = setting(None, shape="list", length="n",
                                                      **_lengths(0, "joint_offsets"))
    support_x1: float | None = setting(None, **_lengths(0, "support_x1"))
    imu_positions: tuple[float, ...] | None = setting(None, shape="list", gt=0, le=1, length="n")
    kinematics: str | None = setting(None, kind=str, choices=KINEMATICS)


@dataclass(frozen=True)
class ImuTable:
    """One ``[[imu]]`` entry as declared."""

    role: str = setting(kind=str)
    topic: str | None = setting(None, kind=str)
    xi: str = setting("+x", kind=str)
    zeta: str = setting("+z", kind=str)
    omega: str = setting("-y", kind=str)


def _imu_specs(source: str, raw_imus, n: int) -> tuple[ImuSpec, ...]:
    if not isinstance(raw_imus, list):
        raise _err(source, "[[imu]] must be an array of tables")
    roles = {f"seg{i}" for i in range(1, n + 1)} | {"tcp"}
    imus: list[ImuSpec] = []
    for k, entry in enumerate(raw_imus, 1):
        if not isinstance(entry, dict) or "role" not in entry:
            raise _err(source, f"[[imu]] entry {k} has no role")
        role = entry["role"]
        if role not in roles:
            raise _err(source, f"[[imu]] entry {k}: unknown role {role!r}; use seg1..seg{n} or tcp")
        if any(s.role == role for s in imus):
            raise _err(source, f"[[imu]] role {role!r} appears twice")
        spec = read_table(ImuTable, entry, source=source, table="imu", unknown="warn",
                          label=f"[[imu]] {role}: " + "{key}", title=f"[[imu]] {role!r}")
        for key in ("xi", "zeta", "omega"):
            val = getattr(spec, key)
            if not _AXIS.match(val):
                raise _err(source, f"[[imu]] {role}: {key} = {val!r} is not an axis of the form "
                                   "[+-][xyz], e.g. \"+x\" or \"-y\"")
        if spec.xi[1] == spec.zeta[1]:
            raise _err(source, f"[[imu]] {role}: xi and zeta use the same axis {spec.xi[1]}")
        imus.append(ImuSpec(role=role, topic=spec.topic, xi=spec.xi, zeta=spec.zeta,
                            omega=spec.omega))
    return tuple(imus)


def default_kinematics(b: BoomTable) -> str:
    """elastic when the boom file gives EI and mass_per_length (the beam model needs them),
    rigid (eq. 22) otherwise."""
    return "elastic" if b.EI is not None and b.mass_per_length is not None else "rigid"


def boom_from_dict(data: dict, source: str = "<memory>") -> Boom:
    """Validate a parsed boom file and build a :class:`Boom`."""
    if "boom" not in data or not isinstance(data["boom"], dict):
        raise _err(source, "missing table [boom] (needs base_height and segment_lengths)")
    raw = data["boom"]
    tables = sorted(set(data) - set(_TABLES))
    if tables:
        known = "[boom], [[imu]], " + ", ".join(f"[{t}]" for t in _TABLES[2:])
        warnings.warn(f"{source}: unknown top-level table(s) or key(s): "
                      f"{', '.join(f'[{t}]' for t in tables)} (ignored; a boom file has the "
                      f"tables {known})", stacklevel=2)
    lengths = raw.get("segment_lengths")
    n = len(lengths) if isinstance(lengths, list) else 0
    b = read_table(BoomTable, raw, source=source, table="boom", unknown="warn",
                   context={"n": n, "n_what": "segment_lengths"})
    if b.kinematics == "elastic" and (b.EI is None or b.mass_per_length is None):
        raise _err(source, "[boom].kinematics = \"elastic\" needs [boom].EI and mass_per_length "
                           "(the beams' stiffness and weight); add them or use \"rigid\"")
    if b.support_x1 is not None and not 0 < b.support_x1 < b.segment_lengths[0]:
        raise _err(source, f"[boom].support_x1 must lie inside segment 1 (0, "
                           f"{b.segment_lengths[0]}), got {b.support_x1}")
    return Boom(
        base_height=b.base_height, segment_lengths=b.segment_lengths, label=b.label,
        synthetic=b.synthetic, mass_per_length=b.mass_per_length, EI=b.EI, tip_mass=b.tip_mass,
        joint_offsets=b.joint_offsets, support_x1=b.support_x1, imu_positions=b.imu_positions,
        imus=_imu_specs(source, data.get("imu", []), n),
        tables={k: v for k, v in data.items() if k in _TABLES and k not in ("boom", "imu")},
        kinematics=b.kinematics or default_kinematics(b), source=source)


def load_boom(path: str | Path | None = None) -> Boom:
    """Load and validate a boom file; ``None`` loads the shipped synthetic default boom."""
    if path is None:
        text = resources.files("tcpest.data").joinpath(DEFAULT_BOOM_NAME).read_text()
        return boom_from_dict(tomllib.loads(text), source=f"<default boom {DEFAULT_BOOM_NAME}>")
    return boom_from_dict(read_toml(path, "boom", "--boom"), source=str(Path(path)))
