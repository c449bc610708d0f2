"""The boom file: geometry, mechanical data and IMU mapping of one boom (TOML).

The one place that loads and validates boom files. Keys (see docs/boom-file.md):

``[boom]``: ``base_height`` (m), ``segment_lengths`` (m, joint to joint, N = len), optional
``label``, ``synthetic`` (bool), ``mass_per_length`` (kg/m), ``EI`` (N m^2), ``tip_mass`` (kg),
``joint_offsets`` (the paper's D_i in m, eq. 8; D_1 unused), ``support_x1`` (x_m of beam 1 in m,
eq. 1b), ``imu_positions`` (fraction of each segment length where its IMU sits, default 0.5).
``slew_axis_offset`` (m, horizontal distance of joint 1 from the slewing axis, default 0).
``[[imu]]``: ``role`` (seg1..segN or tcp), ``topic``, ``xi``, ``zeta``, ``omega`` (axis strings
``[+-][xyz]``; for CAN and MDF logs signal names ``[+-]MESSAGE.SIGNAL`` instead, :func:`signal_axis`),
the 3-axis mapping ``normal``, ``omega_xi``, ``omega_zeta`` (defaults: ``omega``, ``xi``, ``zeta``;
:func:`axis_matrix`; signal names for CAN/MDF logs) and the out-of-plane mounting ``roll_deg``
(about xi), ``yaw_deg`` (about zeta). ``[slew]``: where the slew rate comes from
(:class:`SlewTable`, docs/slewing.md). ``[can]``: ``dbc`` (the CAN database(s) that decode the
signals, paths relative to the boom file, :class:`CanTable`). ``[calibration]``: the IMU mounting
calibration written by ``tcpest calibrate``
(:class:`Calibration`, docs/calibration.md), applied to every log read with this boom file
(:func:`tcpest.io.reader.read_log`). The tables ``[sim]`` (tcpest/sim/params.py) and ``[hydraulics]``
(tcpest/sim/hydraulics.py) are kept in ``Boom.tables`` for the module that owns them to validate;
any other top-level table is ignored with a warning (like unknown keys).

Every number must be finite; lengths and heights must be plausible for a boom: each segment
length and |base_height|, |joint_offsets| at most ``MAX_LENGTH`` = 1000 m; mass_per_length at
most 1e6 kg/m, EI at most 1e15 N m^2, tip_mass at most 1e6 kg (far above any machine, low
enough that the kinematics and the simulator cannot overflow).
"""
from __future__ import annotations

import dataclasses
import json
import math
import re
import tomllib
import warnings
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path

import numpy as np

from tcpest.conventions import mounting_rotation
from tcpest.errors import ConfigError
from tcpest.tomlfile import read_table, read_toml, setting, toml_text, toml_value

_AXIS = re.compile(r"^[+-][xyz]$")
#: an axis string naming a signal: a sign and a CAN signal ``MESSAGE.SIGNAL`` or an MDF channel
#: (a single character after the sign is a mistyped message axis, not a signal)
_SIGNAL = re.compile(r"^([+-])\s*(\S.*\S)\s*$")
#: the [[imu]] keys that name an axis and the canonical column kind each fills (tcpest.log:
#: ``imu{i}_<kind>``, ``tcp_<kind>``); signal-name readers decode every key of this list alike
AXIS_KEYS = (("xi", "f_xi"), ("zeta", "f_zeta"), ("omega", "omega"), ("normal", "f_n"),
             ("omega_xi", "omega_xi"), ("omega_zeta", "omega_zeta"))
#: kinematics models of the boom: eq. (22) with the IMU angles, or the elastic beam correction
KINEMATICS = ("rigid", "elastic")
#: top-level tables of a boom file: [boom], [[imu]] and those kept in Boom.tables for their owners
_OWNED_TABLES = ("sim", "hydraulics")  # kept in Boom.tables for the modules that own them
_TABLES = ("boom", "imu", "calibration", "slew", "can") + _OWNED_TABLES
MAX_LENGTH = 1000.0  # m, bound on each segment length, |base_height| and |joint_offsets|
#: upper bounds (plausibility) of the [boom] numbers; lengths in m, see the module docstring
_MAX = {"segment_lengths": (MAX_LENGTH, "m"), "base_height": (MAX_LENGTH, "m"),
        "joint_offsets": (MAX_LENGTH, "m"), "support_x1": (MAX_LENGTH, "m"),
        "mass_per_length": (1e6, "kg/m"), "EI": (1e15, "N m^2"), "tip_mass": (1e6, "kg"),
        "slew_axis_offset": (MAX_LENGTH, "m")}

#: The shipped synthetic 4-segment, 36 m class boom (not a measured machine).
DEFAULT_BOOM_NAME = "default_boom.toml"


@dataclass(frozen=True)
class ImuSpec:
    """One recorded IMU: its role on the boom, MCAP topic and axis mapping.

    With ``signals`` the axis strings name signals (``[+-]MESSAGE.SIGNAL`` of a CAN database or
    an MDF channel name) instead of message axes, and the keys not given are None.
    """

    role: str  # "seg1".."segN" or "tcp"
    topic: str | None = None  # MCAP topic carrying this IMU
    xi: str | None = "+x"  # message axis (with sign) that is the sensor's xi axis
    zeta: str | None = "+z"  # message axis that is zeta (xi rotated +90 deg in the boom plane)
    omega: str | None = "-y"  # gyro axis (with sign) that is d theta/dt
    normal: str | None = "-y"  # accelerometer axis along n = xi x zeta (3-axis IMUs)
    omega_xi: str | None = "+x"  # gyro axis of the rate about xi
    omega_zeta: str | None = "+z"  # gyro axis of the rate about zeta
    axes3: bool = True  # whether the 3-axis mapping is a rotation (else the IMU is read planar)
    axes3_note: str = ""  # why not, in words (a warning when such a log is read)
    roll_deg: float = 0.0  # deg, mounting rotation about xi (applied to 3-axis data)
    yaw_deg: float = 0.0  # deg, mounting rotation about zeta
    signals: bool = False  # the axis strings name CAN/MDF signals

    def signal_axes(self) -> list[tuple[str, str, float]]:
        """(canonical kind, signal name, sign) of every axis key (:data:`AXIS_KEYS`) that names
        a signal; empty for an entry of message axes."""
        if not self.signals:
            return []
        out = []
        for key, kind in AXIS_KEYS:
            val = getattr(self, key, None)
            if val is not None:
                sign, name = signal_axis(val)
                out.append((kind, name, sign))
        return out

    @property
    def segment(self) -> int | None:
        """Segment index 1..N, or None for the TCP IMU."""
        return None if self.role == "tcp" else int(self.role[3:])


def signal_axis(text: str) -> tuple[float, str]:
    """(sign, signal name) of an axis string ``[+-]NAME`` naming a signal."""
    m = _SIGNAL.match(text)
    return (1.0 if m.group(1) == "+" else -1.0), m.group(2)


@dataclass(frozen=True)
class CanTable:
    """The ``[can]`` table: the CAN database(s) (DBC, KCD, SYM, ARXML) decoding the signals that
    ``[[imu]]`` names (docs/boom-file.md#can-and-mdf-signals)."""

    dbc: tuple[str, ...] = setting((), parse=lambda v: _strings([v] if isinstance(v, str) else v))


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
    calibration: Calibration | None = None  # [calibration]: IMU mounting offsets, biases
    slew_axis_offset: float = 0.0  # m, horizontal distance of joint 1 from the slewing axis
    slew: SlewTable = field(default_factory=lambda: SlewTable())  # [slew]: slew-rate source
    can_databases: tuple[Path, ...] = ()  # [can].dbc, resolved against the boom file's folder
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

    def with_default_topics(self) -> Boom:
        """This boom with the shipped default ROS 2 mapping (``/boom/seg{i}/imu``,
        ``/boom/tcp/imu``, xi = +x, zeta = +z, omega = -y) when no [[imu]] entry has a topic
        (a boom file of CAN/MDF signals, for ``convert --to ros2``); else unchanged."""
        if any(s.topic for s in self.imus):
            return self
        roles = [f"seg{i}" for i in range(1, self.n_segments + 1)] + ["tcp"]
        return replace(self, imus=tuple(ImuSpec(role=r, topic=f"/boom/{r}/imu") for r in roles))

    def without_mounting(self) -> Boom:
        """This boom without what reading applies to the data (``[calibration]`` and the
        ``[[imu]]`` roll_deg / yaw_deg): a conversion writes the data as recorded, so that a
        later read with this boom file applies them once."""
        return replace(self, calibration=None,
                       imus=tuple(replace(s, roll_deg=0.0, yaw_deg=0.0) for s in self.imus))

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
    slew_axis_offset: float = setting(0.0, ge=0, **_lengths(0, "slew_axis_offset"))


@dataclass(frozen=True)
class ImuTable:
    """One ``[[imu]]`` entry as declared."""

    role: str = setting(kind=str)
    topic: str | None = setting(None, kind=str)
    xi: str = setting("+x", kind=str)
    zeta: str = setting("+z", kind=str)
    omega: str = setting("-y", kind=str)
    normal: str | None = setting(None, kind=str)  # default: omega
    omega_xi: str | None = setting(None, kind=str)  # default: xi
    omega_zeta: str | None = setting(None, kind=str)  # default: zeta
    roll_deg: float = setting(0.0, plausible=45.0, unit="deg")
    yaw_deg: float = setting(0.0, plausible=45.0, unit="deg")


#: the 3-axis keys of [[imu]] (the accelerometer's normal axis, the gyro's in-plane axes)
AXES3_KEYS = ("normal", "omega_xi", "omega_zeta")


def axis_matrix(axes) -> np.ndarray:
    """(3, 3) matrix M of three axis strings ``[+-][xyz]`` (one per boom axis xi, zeta, n):
    boom = M @ message vector. A mapping is a rotation when M is a proper one (det +1)."""
    m = np.zeros((3, 3))
    for row, a in enumerate(axes):
        m[row, "xyz".index(a[1])] = 1.0 if a[0] == "+" else -1.0
    return m


def _rotation_problem(axes) -> str | None:
    """Why three axis strings (xi, zeta, n) are not a right-handed rotation, or None."""
    if len({a[1] for a in axes}) < 3:
        return "uses a message axis twice"
    if np.linalg.det(axis_matrix(axes)) < 0:
        return "is left-handed (a mirror, not a rotation)"
    return None


def _axes3(source: str, role: str, spec: ImuTable, entry: dict) -> dict:
    """The resolved 3-axis mapping of one [[imu]] entry (ImuSpec keywords).

    Explicitly given 3-axis keys must make both the accelerometer triad (xi, zeta, normal) and
    the gyro triad (omega_xi, omega_zeta, omega) right-handed rotations (ConfigError). A planar
    entry whose default completion is not a rotation is read planar (``axes3`` False, the
    reason in ``axes3_note``)."""
    got = {k: getattr(spec, k) for k in AXES3_KEYS}
    for key, val in got.items():
        if val is not None and not _AXIS.match(val):
            raise _err(source, f"[[imu]] {role}: {key} = {val!r} is not an axis of the form "
                               "[+-][xyz]; write a sign and an axis, e.g. \"+x\" or \"-y\"")
    res = {"normal": got["normal"] or spec.omega, "omega_xi": got["omega_xi"] or spec.xi,
           "omega_zeta": got["omega_zeta"] or spec.zeta}
    triads = {"accelerometer (xi, zeta, normal)": (spec.xi, spec.zeta, res["normal"]),
              "gyro (omega_xi, omega_zeta, omega)": (res["omega_xi"], res["omega_zeta"],
                                                     spec.omega)}
    explicit = any(k in entry for k in AXES3_KEYS)
    for what, axes in triads.items():
        problem = _rotation_problem(axes)
        if problem is None:
            continue
        text = f"[[imu]] {role}: the {what} mapping {', '.join(axes)} {problem}"
        if explicit:
            raise _err(source, f"{text}; give normal, omega_xi and omega_zeta so that each "
                               "triad is a right-handed rotation (docs/boom-file.md#3-axis-imus)")
        return {**res, "axes3": False,
                "axes3_note": f"{source}: {text} with the default normal = omega, omega_xi = xi, "
                              "omega_zeta = zeta; the IMU is read planar (its out-of-plane axes "
                              "ignored); give normal, omega_xi and omega_zeta to use all three "
                              "axes (docs/boom-file.md#3-axis-imus)"}
    return {**res, "axes3": True, "axes3_note": ""}


def _imu_specs(source: str, raw_imus, n: int) -> tuple[ImuSpec, ...]:
    if not isinstance(raw_imus, list):
        raise _err(source, "[[imu]] must be an array of tables; write each IMU as an [[imu]] "
                           "section with its role, topic and axes")
    roles = {f"seg{i}" for i in range(1, n + 1)} | {"tcp"}
    imus: list[ImuSpec] = []
    for k, entry in enumerate(raw_imus, 1):
        if not isinstance(entry, dict) or "role" not in entry:
            raise _err(source, f"[[imu]] entry {k} has no role; add role = \"seg1\" .. "
                               f"\"seg{n}\" or \"tcp\"")
        role = entry["role"]
        if role not in roles:
            raise _err(source, f"[[imu]] entry {k}: unknown role {role!r}; use seg1..seg{n} or tcp")
        if any(s.role == role for s in imus):
            raise _err(source, f"[[imu]] role {role!r} appears twice; keep one [[imu]] entry "
                               "per role")
        spec = read_table(ImuTable, entry, source=source, table="imu", unknown="warn",
                          label=f"[[imu]] {role}: " + "{key}", title=f"[[imu]] {role!r}")
        if _names_signals(entry):
            imus.append(_signal_spec(source, role, spec, entry))
            continue
        for key in ("xi", "zeta", "omega"):
            val = getattr(spec, key)
            if not _AXIS.match(val):
                raise _err(source, f"[[imu]] {role}: {key} = {val!r} is not an axis of the form "
                                   "[+-][xyz] nor a signal with a sign; write a sign and an axis, e.g. "
                                   "\"+x\" or \"-y\" (or, for CAN/MDF logs, a sign and a signal, e.g. "
                                   "\"+IMU1_ACC.AccX\")")
        if spec.xi[1] == spec.zeta[1]:
            raise _err(source, f"[[imu]] {role}: xi and zeta use the same axis {spec.xi[1]}; "
                               "give zeta the axis of xi rotated +90 deg in the boom plane")
        imus.append(ImuSpec(role=role, topic=spec.topic, xi=spec.xi, zeta=spec.zeta,
                            omega=spec.omega, roll_deg=spec.roll_deg, yaw_deg=spec.yaw_deg,
                            **_axes3(source, role, spec, entry)))
    return tuple(imus)


# --- [slew]: where the slew rate comes from ------------------------------------------------------
#: slew-rate sources: a slew channel in the log if it has one, else the gyros ("auto"); the
#: segment IMUs' in-plane gyro axes; a turret IMU's gyro; a JointState; a slew_rate/slew_angle column
SLEW_SOURCES = ("auto", "gyros", "imu", "joint", "column")
#: the [slew] keys each source uses (besides source, signal and smoothing_s)
_SLEW_KEYS = {"imu": ("topic", "axis"), "joint": ("topic", "joint"), "column": (),
              "gyros": (), "auto": ()}


@dataclass(frozen=True)
class SlewTable:
    """The ``[slew]`` table (docs/slewing.md#the-slew-rate): the slew-rate source and its channel.

    ``imu``: a ``sensor_msgs/msg/Imu`` on ``topic`` whose gyro ``axis`` (``[+-][xyz]``) is the
    rate about the vertical, positive counter-clockwise seen from above; ``joint``: the joint
    ``joint`` of a ``sensor_msgs/msg/JointState`` on ``topic`` (position -> ``slew_angle``,
    velocity -> ``slew_rate``, both times ``sign``); ``column``: the log's ``slew_rate`` or
    ``slew_angle`` column. ``signal``: "rate" or "angle" (default: the rate when the log has it).
    ``smoothing_s``: window of the smoothed derivative of a slew angle (s).
    """

    source: str = "auto"  # one of SLEW_SOURCES (checked by _slew)
    topic: str | None = setting(None, kind=str)
    axis: str | None = setting(None, kind=str)
    joint: str | None = setting(None, kind=str)
    sign: float = setting(1.0, choices=(1.0, -1.0))
    signal: str | None = setting(None, kind=str, choices=("rate", "angle"))
    smoothing_s: float = setting(0.5, gt=0, le=10.0, unit="s")

    @property
    def channel(self) -> bool:
        """Whether this table names an explicit slew channel (imu, joint or column)."""
        return self.source in ("imu", "joint", "column")


def _slew(source: str, raw) -> SlewTable:
    """The [slew] table read and checked (the defaults when absent)."""
    if raw is None:
        return SlewTable()
    if not isinstance(raw, dict):
        raise _err(source, "[slew] must be a table")
    raw = dict(raw)
    kind = raw.pop("source", "auto")  # (read_table keeps "source" for the file's name)
    if kind not in SLEW_SOURCES:
        raise _err(source, f"[slew].source = {kind!r}; choose one of {', '.join(SLEW_SOURCES)}")
    s = read_table(SlewTable, raw, source=source, table="slew", unknown="warn",
                   extra={"source": kind})
    need = _SLEW_KEYS[s.source]
    for key in ("topic", "axis", "joint"):
        given = getattr(s, key) is not None
        if key in need and not given:
            raise _err(source, f"[slew] source = \"{s.source}\" needs [slew].{key} "
                               f"({' and '.join(need)}); see docs/slewing.md#the-slew-rate")
        if given and key not in need:
            users = [k for k, v in _SLEW_KEYS.items() if key in v]
            raise _err(source, f"[slew].{key} is used with source = {' or '.join(users)} only, "
                               f"not with source = \"{s.source}\"; remove it or change the source")
    if s.axis is not None and not _AXIS.match(s.axis):
        raise _err(source, f"[slew].axis = {s.axis!r} is not an axis of the form [+-][xyz]; "
                           "write the turret gyro's axis about the vertical with its sign, "
                           "e.g. \"+z\"")
    if s.signal is not None and s.source == "gyros":
        raise _err(source, "[slew].signal chooses between a slew_rate and a slew_angle channel; "
                           "source = \"gyros\" has neither: remove it or change the source")
    return s


def _names_signals(entry: dict) -> bool:
    """Whether an [[imu]] entry's axis strings name signals (anything but ``[+-][xyz]``)."""
    return any(isinstance(entry.get(k), str) and not _AXIS.match(entry[k])
               and _SIGNAL.match(entry[k]) for k, _ in AXIS_KEYS)


def _signal_spec(source: str, role: str, spec: ImuTable, entry: dict) -> ImuSpec:
    """An [[imu]] entry whose axis strings name CAN/MDF signals, checked: every given axis key a
    signed signal name, no message axes mixed in, no topic, xi and zeta given and different,
    omega given for a segment IMU (a TCP IMU may have no gyro)."""
    where = f"[[imu]] {role}"
    given = {k: entry[k] for k, _ in AXIS_KEYS if k in entry}
    for key, val in given.items():
        if isinstance(val, str) and _AXIS.match(val):
            raise _err(source, f"{where}: {key} = {val!r} is a message axis among signal names; "
                               "name a signal with its sign for every axis, e.g. "
                               "\"+IMU1_ACC.AccX\"")
        if not isinstance(val, str) or not _SIGNAL.match(val):
            raise _err(source, f"{where}: {key} = {val!r} is not a signal with a sign; write "
                               "\"+MESSAGE.SIGNAL\" or \"-MESSAGE.SIGNAL\"")
    if spec.topic:
        raise _err(source, f"{where}: topic = {spec.topic!r} with signal names; a topic maps ROS 2 "
                           "message axes ([+-][xyz]), a CAN or MDF signal needs no topic: remove it")
    need = ("xi", "zeta") + (("omega",) if role != "tcp" else ())
    lack = [k for k in need if k not in given]
    if lack:
        raise _err(source, f"{where}: {', '.join(lack)} missing; an IMU mapped to signals names "
                           f"a signal for {', '.join(need)}")
    if signal_axis(given["xi"])[1] == signal_axis(given["zeta"])[1]:
        raise _err(source, f"{where}: xi and zeta name the same signal "
                           f"{signal_axis(given['xi'])[1]}")
    return ImuSpec(role=role, topic=None, xi=given["xi"], zeta=given["zeta"],
                   omega=given.get("omega"), normal=given.get("normal"),
                   omega_xi=given.get("omega_xi"), omega_zeta=given.get("omega_zeta"),
                   roll_deg=spec.roll_deg, yaw_deg=spec.yaw_deg, signals=True)


def _can_databases(source: str, raw) -> tuple[Path, ...]:
    """[can].dbc resolved against the boom file's folder (not opened here: the readers do)."""
    if raw is None:
        return ()
    if not isinstance(raw, dict):
        raise _err(source, "[can] must be a table (dbc = \"imu.dbc\")")
    t = read_table(CanTable, raw, source=source, table="can", unknown="warn")
    base = Path(source).parent if not source.startswith("<") else Path(".")
    return tuple(base / p for p in t.dbc)


# --- [calibration]: IMU mounting calibration (written by tcpest calibrate) -----------------------
#: |mounting offset| at most this (deg): more is an IMU mounted on the wrong axis, not an offset
MAX_OFFSET_DEG = 45.0
#: |accelerometer bias| at most this (m/s^2, half a g): more is a broken sensor or wrong units
MAX_ACCEL_BIAS = 5.0
_PAIR = {"pair": 2, "pair_what": "(xi, zeta)"}


def _strings(v) -> tuple[str, ...]:
    if not isinstance(v, list) or not all(isinstance(x, str) for x in v):
        raise ValueError("must be a list of strings")
    return tuple(v)


def _tables(v) -> tuple[dict, ...]:
    if not isinstance(v, list) or not all(isinstance(x, dict) for x in v):
        raise ValueError("must be an array of tables")
    return tuple(v)


def _deg(default=None, shape="scalar", **kw):
    return setting(default, shape=shape, plausible=MAX_OFFSET_DEG, unit="deg", **kw)


def _bias(**kw):
    return setting(None, shape="list", plausible=MAX_ACCEL_BIAS, unit="m/s^2", **kw)


@dataclass(frozen=True)
class CalibrationFile:
    """One ``[[calibration.file]]``: a log or reference file the calibration was fitted on."""

    role: str = setting(kind=str, choices=("log", "reference"))
    name: str = setting(kind=str)
    sha256: str = setting("", kind=str)
    time_offset_s: float | None = setting(None, unit="s")  # reference: t_log = t_ref + offset
    alignment: str = setting("", kind=str)  # reference: "auto" or "given"


@dataclass(frozen=True)
class CalibrationPose:
    """One ``[[calibration.pose]]``: a still pose used by the fit and its residual."""

    t_start: float = setting(unit="s")  # log time
    t_end: float = setting(unit="s")
    log: str = setting("", kind=str)
    theta_deg: tuple[float, ...] | None = setting(None, shape="list", unit="deg")  # calibrated
    y_ref_m: float | None = setting(None, unit="m")  # the reference averaged over the pose
    x_ref_m: float | None = setting(None, unit="m")
    residual_y_m: float | None = setting(None, unit="m")  # model - reference, after the fit
    residual_x_m: float | None = setting(None, unit="m")
    residual_y_before_m: float | None = setting(None, unit="m")  # with the input boom file
    residual_tcp_m: float | None = setting(None, unit="m")  # TCP IMU inclination x L_N


@dataclass(frozen=True)
class Calibration:
    """The ``[calibration]`` table: each IMU's measured inclination is its segment's tangent
    inclination plus its mounting offset (and, when fitted, its accelerometer biases); a 3-axis
    IMU's frame is also turned out of the boom plane by its roll and yaw.

    Only the offsets, biases, roll and yaw are applied (:meth:`segment_force`, :meth:`tilt_deg`,
    :func:`tcpest.io.reader.apply_calibration`); the rest records the fit (standard errors,
    residuals, the files it was fitted on) for the reports.
    """

    imu_offsets_deg: tuple[float, ...] = setting(shape="list", length="n", plausible=MAX_OFFSET_DEG,
                                                 unit="deg")
    tcp_imu_offset_deg: float = _deg(0.0)
    accel_bias_xi: tuple[float, ...] | None = _bias(length="n")  # m/s^2, segment IMUs
    accel_bias_zeta: tuple[float, ...] | None = _bias(length="n")
    tcp_accel_bias: tuple[float, ...] | None = _bias(length="pair")  # (xi, zeta)
    imu_offsets_se_deg: tuple[float, ...] | None = setting(None, shape="list", ge=0, length="n")
    tcp_imu_offset_se_deg: float | None = setting(None, ge=0)
    accel_bias_xi_se: tuple[float, ...] | None = setting(None, shape="list", ge=0, length="n")
    accel_bias_zeta_se: tuple[float, ...] | None = setting(None, shape="list", ge=0, length="n")
    tcp_accel_bias_se: tuple[float, ...] | None = setting(None, shape="list", ge=0, length="pair")
    #: out-of-plane mounting of 3-axis IMUs (deg), fitted; they replace [[imu]] roll_deg, yaw_deg
    imu_roll_deg: tuple[float, ...] | None = _deg(shape="list", length="n")
    imu_roll_se_deg: tuple[float, ...] | None = setting(None, shape="list", ge=0, length="n")
    imu_yaw_deg: tuple[float, ...] | None = _deg(shape="list", length="n")
    imu_yaw_se_deg: tuple[float, ...] | None = setting(None, shape="list", ge=0, length="n")
    tcp_imu_roll_deg: float | None = _deg()
    tcp_imu_roll_se_deg: float | None = setting(None, ge=0)
    tcp_imu_yaw_deg: float | None = _deg()
    tcp_imu_yaw_se_deg: float | None = setting(None, ge=0)
    accel_bias_n: tuple[float, ...] | None = _bias(length="n")  # m/s^2, normal axis (3-axis)
    accel_bias_n_se: tuple[float, ...] | None = setting(None, shape="list", ge=0, length="n")
    tcp_accel_bias_n: float | None = setting(None, plausible=MAX_ACCEL_BIAS, unit="m/s^2")
    tcp_accel_bias_n_se: float | None = setting(None, ge=0)
    tilt_poses: int = setting(0, kind=int, ge=0)  # still poses and slews roll, yaw were fitted on
    tilt_slews: int = setting(0, kind=int, ge=0)
    base_height_m: float | None = setting(None, plausible=MAX_LENGTH, unit="m")  # fitted
    base_height_se_m: float | None = setting(None, ge=0, unit="m")
    base_height_input_m: float | None = setting(None, plausible=MAX_LENGTH, unit="m")
    base_x_m: float | None = setting(None, plausible=MAX_LENGTH, unit="m")  # reference's x of
    base_x_se_m: float | None = setting(None, ge=0, unit="m")  # joint 1 (reported, not applied)
    base_tilt_deg: float | None = _deg()  # reference frame tilt (reported, not applied)
    base_tilt_se_deg: float | None = setting(None, ge=0)
    fitted: tuple[str, ...] = setting((), parse=_strings)
    kinematics: str = setting("", kind=str)
    poses: int = setting(0, kind=int, ge=0)
    equations: int = setting(0, kind=int, ge=0)
    rms_before_m: float | None = setting(None, ge=0, unit="m")
    rms_after_m: float | None = setting(None, ge=0, unit="m")
    condition: float | None = setting(None, ge=0)
    date: str = setting("", kind=str)
    version: str = setting("", kind=str)
    file: tuple = setting((), parse=_tables)
    pose: tuple = setting((), parse=_tables)

    def bias(self, i: int | None) -> tuple[float, float]:
        """(b_xi, b_zeta) in m/s^2 of segment IMU i (0-based) or of the TCP IMU (None)."""
        if i is None:
            return tuple(self.tcp_accel_bias) if self.tcp_accel_bias else (0.0, 0.0)
        return (self.accel_bias_xi[i] if self.accel_bias_xi else 0.0,
                self.accel_bias_zeta[i] if self.accel_bias_zeta else 0.0)

    def tilt_deg(self, i: int | None, given=(0.0, 0.0)) -> tuple[float, float]:
        """(roll, yaw) in deg of IMU i (0-based; None: the TCP IMU): this table's fitted values
        where it has them, else ``given`` (the boom file's [[imu]] roll_deg, yaw_deg)."""
        got = ((self.tcp_imu_roll_deg, self.tcp_imu_yaw_deg) if i is None else
               tuple(None if v is None else v[i] for v in (self.imu_roll_deg, self.imu_yaw_deg)))
        return tuple(g if v is None else v for v, g in zip(got, given))

    def bias_n(self, i: int | None) -> float:
        """b_n in m/s^2 of IMU i (0-based; None: the TCP IMU), the normal axis's bias (3-axis)."""
        if i is None:
            return self.tcp_accel_bias_n or 0.0
        return self.accel_bias_n[i] if self.accel_bias_n else 0.0

    def segment_force(self, f_xi, f_zeta, i: int | None):
        """Specific force of IMU i (0-based; None: the TCP IMU) in its segment's tangent frame,
        :func:`mounting_correction` with this table's offset and biases."""
        off = math.radians(self.tcp_imu_offset_deg if i is None else self.imu_offsets_deg[i])
        return mounting_correction(f_xi, f_zeta, off, *self.bias(i))

    def summary(self, source: str) -> dict:
        """What a run records about the calibration it applied (JSON-ready)."""
        out = {"source": source}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if v is None or v == () or v == "":
                continue
            out[f.name] = [dataclasses.asdict(e) for e in v] if f.name in ("file", "pose") \
                else (list(v) if isinstance(v, tuple) else v)
        return out


def mounting_correction(f_xi, f_zeta, offset, bias_xi=0.0, bias_zeta=0.0):
    """(f_xi, f_zeta) of an IMU in its segment's tangent frame from what it measures.

    An IMU whose frame is rotated by ``offset`` (rad, about the boom-plane normal) from its
    segment's tangent, with accelerometer biases (m/s^2), measures f_m = R(offset)^T f + b; this
    returns f = R(offset) (f_m - b), so theta_a = atan2(f_xi, f_zeta) (eq. 25) is the measured
    inclination minus ``offset``. Gyros (d theta/dt) are unchanged by a constant rotation.
    """
    fx = np.asarray(f_xi, float) - bias_xi
    fz = np.asarray(f_zeta, float) - bias_zeta
    c, s = np.cos(offset), np.sin(offset)
    return c * fx - s * fz, s * fx + c * fz


def mounting_correction3(f_xi, f_zeta, f_n, offset, roll=0.0, yaw=0.0, bias=(0.0, 0.0, 0.0)):
    """(f_xi, f_zeta, f_n) of a 3-axis IMU in its segment's boom axes from what it measures
    (m/s^2): f = R (f_m - b) with R = :func:`tcpest.conventions.mounting_rotation` (offset, roll,
    yaw) (rad) and the accelerometer biases b = (b_xi, b_zeta, b_n) on the IMU's own axes; the
    3-axis form of :func:`mounting_correction`."""
    r = mounting_rotation(offset, roll, yaw)
    f = r @ np.array([np.asarray(f_xi, float) - bias[0], np.asarray(f_zeta, float) - bias[1],
                      np.asarray(f_n, float) - bias[2]])
    return f[0], f[1], f[2]


def _calibration(source: str, raw, n: int, base_height: float) -> Calibration | None:
    """The [calibration] table read and checked (None when absent)."""
    if raw is None:
        return None
    if not isinstance(raw, dict):
        raise _err(source, "[calibration] must be a table; rerun tcpest calibrate or remove "
                           "it")
    if "imu_offsets_deg" not in raw:
        raise _err(source, "missing key [calibration].imu_offsets_deg (one mounting offset in "
                           f"deg per segment IMU, {n} here); rerun tcpest calibrate or remove "
                           "the table")
    cal = read_table(Calibration, raw, source=source, table="calibration", unknown="warn",
                     context={"n": n, "n_what": "segment_lengths", **_PAIR})
    files = tuple(read_table(CalibrationFile, e, source=source, table="calibration.file",
                             unknown="warn", label=f"[[calibration.file]] {k}: " + "{key}")
                  for k, e in enumerate(cal.file, 1))
    poses = tuple(read_table(CalibrationPose, e, source=source, table="calibration.pose",
                             unknown="warn", label=f"[[calibration.pose]] {k}: " + "{key}")
                  for k, e in enumerate(cal.pose, 1))
    if cal.base_height_m is not None and abs(cal.base_height_m - base_height) > 1e-9:
        warnings.warn(f"{source}: [boom].base_height = {base_height:g} m differs from the "
                      f"calibrated [calibration].base_height_m = {cal.base_height_m:g} m; "
                      "[boom].base_height is used", stacklevel=3)
    return replace(cal, file=files, pose=poses)


def default_kinematics(b: BoomTable) -> str:
    """elastic when the boom file gives EI and mass_per_length (the beam model needs them),
    rigid (eq. 22) otherwise."""
    return "elastic" if b.EI is not None and b.mass_per_length is not None else "rigid"


def boom_from_dict(data: dict, source: str = "<memory>") -> Boom:
    """Validate a parsed boom file and build a :class:`Boom`."""
    if "boom" not in data or not isinstance(data["boom"], dict):
        raise _err(source, "missing table [boom]; add a [boom] table with base_height (m) and "
                           "segment_lengths (m)")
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
                           f"{b.segment_lengths[0]}), got {b.support_x1}; give the distance of "
                           "the cylinder attachment from joint 1 in m")
    return Boom(
        base_height=b.base_height, segment_lengths=b.segment_lengths, label=b.label,
        synthetic=b.synthetic, mass_per_length=b.mass_per_length, EI=b.EI, tip_mass=b.tip_mass,
        joint_offsets=b.joint_offsets, support_x1=b.support_x1, imu_positions=b.imu_positions,
        imus=_imu_specs(source, data.get("imu", []), n),
        calibration=_calibration(source, data.get("calibration"), n, b.base_height),
        slew_axis_offset=b.slew_axis_offset, slew=_slew(source, data.get("slew")),
        can_databases=_can_databases(source, data.get("can")),
        tables={k: v for k, v in data.items() if k in _OWNED_TABLES},
        kinematics=b.kinematics or default_kinematics(b), source=source)


def load_boom(path: str | Path | None = None) -> Boom:
    """Load and validate a boom file; ``None`` loads the shipped synthetic default boom."""
    if path is None:
        text = resources.files("tcpest.data").joinpath(DEFAULT_BOOM_NAME).read_text()
        return boom_from_dict(tomllib.loads(text), source=f"<default boom {DEFAULT_BOOM_NAME}>")
    return boom_from_dict(read_toml(path, "boom", "--boom"), source=str(Path(path)))


# --- writing boom files ------------------------------------------------------------------------
_HEADER = re.compile(r"^\s*(\[\[?)\s*([A-Za-z0-9_.\-\s\"']+?)\s*(\]\]?)\s*(#.*)?$")
_BASE_HEIGHT = re.compile(r"^(\s*base_height\s*=\s*)([^#\n]*?)(\s*#.*)?$")


def _table_name(line: str) -> str | None:
    m = _HEADER.match(line)
    return None if m is None else re.sub(r"\s|[\"']", "", m.group(2))


#: comment lines written above [calibration] start with this (replaced with the table)
CALIBRATION_MARK = "# tcpest calibrate"


def calibrated_boom_text(text: str, base_height: float, calibration: dict,
                         header: str = "") -> str:
    """The boom file ``text`` with ``[boom].base_height`` replaced by ``base_height`` and its
    ``[calibration]`` table (and sub-tables) replaced by ``calibration``, appended at the end
    after the comment lines ``header`` (each should start with :data:`CALIBRATION_MARK`, so a
    later calibration replaces them too); every other line (tables, comments) is kept as it was.

    The result is checked by parsing it; where the line edits cannot be made safely (dotted or
    quoted keys, an unusual layout) the whole file is written anew from its parsed content,
    without its comments.
    """
    data = tomllib.loads(text)
    expected = {k: v for k, v in data.items() if k != "calibration"}
    expected["boom"] = {**data["boom"], "base_height": float(base_height)}
    expected["calibration"] = json.loads(json.dumps(calibration))
    out, table, done = [], None, False
    for line in text.splitlines():
        name = _table_name(line)
        if name is not None:
            table = name
        if table is not None and (table == "calibration" or table.startswith("calibration.")):
            while out and (not out[-1].strip() or out[-1].startswith(CALIBRATION_MARK)):
                out.pop()  # the header comments an earlier calibration wrote
            continue
        m = _BASE_HEIGHT.match(line) if table == "boom" and not done else None
        if m is not None:
            line, done = f"{m.group(1)}{toml_value(float(base_height))}{m.group(3) or ''}", True
        out.append(line)
    while out and not out[-1].strip():
        out.pop()
    body = "\n".join(header.rstrip("\n").splitlines()) + "\n" if header else ""
    new = "\n".join(out) + "\n\n" + body + "\n" + toml_text({"calibration": calibration})
    try:
        ok = tomllib.loads(new) == expected
    except tomllib.TOMLDecodeError:
        ok = False
    if not ok:
        new = body + ("\n" if body else "") + toml_text(expected)
    return new
