"""Simulator parameters (dataclasses with units and defaults) and the ``[sim]`` boom-file table.

``[sim]`` may hold any field of :class:`SimParams` at top level and sub-tables ``[sim.sensors]``,
``[sim.control]``, ``[sim.disturbance]`` with the fields of :class:`SensorParams`,
:class:`ControlParams` and :class:`DisturbanceParams`. Unknown keys are a ConfigError, and so
are values outside the ranges of :func:`check_sim_params` (every number finite; rates, time
constants, filter corners and Rayleigh frequencies positive; noise, bias and damping ratios
non-negative; f_rayleigh1 < f_rayleigh2; accel_lowpass 0 = off, else below the Nyquist frequency
fs/2).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

from tcpest.errors import ConfigError


@dataclass(frozen=True)
class DisturbanceParams:
    """Pumping force F_d at the TCP (vertical, + up), see :mod:`tcpest.sim.disturbance`."""

    amplitude: float = 700.0  # N, the paper's 700 N
    frequency: float = 0.3  # Hz, pumping cycle (one piston stroke per period)
    t_start: float = 0.0  # s, pumping starts (F_d = 0 before)
    stroke_fraction: float = 0.85  # fraction of the period during which concrete flows


@dataclass(frozen=True)
class ControlParams:
    """Active damping, eq. (19), and PD control of the TCP height, eq. (20)-(21)."""

    k1: tuple[float, ...] | float = 20.0  # (rad/s)/(1/m), gain on high-passed root curvature
    k2: tuple[float, ...] | float = 0.1  # 1/s, joint position gain
    omega_hp_strain: float = 0.5  # rad/s, high pass of the strain-gauge signal
    k_p: float = 0.43  # (rad/s)/m, PD proportional gain k_TP (half Ziegler-Nichols, see docs/simulator.md#disturbance-control-tuning)
    k_d: float = 0.041  # rad/m, PD derivative gain k_TD (half Ziegler-Nichols)
    T_R: float = 0.05  # s, derivative roll-off time constant of eq. (20)
    omega_hp: float = 1.0  # rad/s, high pass of the measured height, eq. (21)
    t_damping: float = 20.0  # s, fig15 timeline: damping switched on
    t_pd: float = 40.0  # s, fig15 timeline: PD added


@dataclass(frozen=True)
class SensorParams:
    """IMU model: white noise, constant biases, sample rate, optional accelerometer low pass."""

    fs: float = 100.0  # Hz, output sample rate (also the control rate)
    noise_f: float = 0.0  # m/s^2, accelerometer white-noise std per sample
    noise_omega: float = 0.0  # rad/s, gyro white-noise std per sample
    gyro_bias: float = 0.0  # rad/s, std of the constant gyro bias drawn per IMU (0 = none)
    accel_bias: float = 0.0  # m/s^2, std of the constant accelerometer bias per axis and IMU
    tcp_accel_bias: float = 0.0  # m/s^2, std of the constant TCP accelerometer bias per axis
    accel_lowpass: float | None = None  # Hz, first-order accelerometer low pass (paper: 5 Hz)
    noise_strain: float = 0.0  # 1/m, strain-gauge (curvature) noise std


#: "realistic" sensors of the sample logs and of the Fig. 15 runs (MEMS IMU class values).
REALISTIC_SENSORS = SensorParams(noise_f=0.02, noise_omega=0.002, gyro_bias=0.005,
                                 accel_bias=0.03, tcp_accel_bias=0.03, noise_strain=2e-6)


@dataclass(frozen=True)
class SimParams:
    """Mechanical model and integration parameters."""

    damping_ratio: float = 0.015  # -, Rayleigh damping ratio at f_rayleigh1 and f_rayleigh2
    f_rayleigh1: float = 0.5  # Hz
    f_rayleigh2: float = 3.0  # Hz
    servo_tau: float = 0.03  # s, first-order lag of the ideal joint velocity servo
    joint_stiffness: tuple[float, ...] | None = None  # N m/rad, "compliant" actuators (None: hydraulic)
    joint_damping_ratio: float = 0.0  # -, "compliant" actuators: joint damper (stiff if > 0)
    substeps: int = 0  # RK4 steps per sample (0 = automatic from the highest mode)
    rtol: float = 1e-6  # solve_ivp tolerances (other integrators)
    atol: float = 1e-8
    sensors: SensorParams = field(default_factory=SensorParams)
    control: ControlParams = field(default_factory=ControlParams)
    disturbance: DisturbanceParams = field(default_factory=DisturbanceParams)


_SUB = {"sensors": SensorParams, "control": ControlParams, "disturbance": DisturbanceParams}


def _coerce(source, where, cls, table):
    names = {f.name: f for f in fields(cls)}
    out = {}
    for key, val in table.items():
        if key not in names:
            raise ConfigError(f"{source}: unknown key [{where}].{key}; known: {', '.join(names)}")
        if isinstance(val, list):
            if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in val):
                raise ConfigError(f"{source}: [{where}].{key} must be a list of numbers, "
                                  f"got {val!r}")
            val = tuple(float(v) for v in val)
        elif isinstance(val, bool) or not isinstance(val, (int, float)):
            raise ConfigError(f"{source}: [{where}].{key} must be a number, got {val!r}")
        if key == "substeps":
            if not (math.isfinite(val) and float(val).is_integer()):
                raise ConfigError(f"{source}: [{where}].substeps must be a whole number "
                                  f"(0 = automatic), got {val!r}")
            val = int(val)
        out[key] = val
    return out


#: field -> (rule, what it is); rules: "pos" > 0, "nonneg" >= 0, "finite", "frac" in (0, 1],
#: "nonneg_off" >= 0 with 0 meaning off. Every number must be finite in any case.
_RULES = {
    SimParams: {"damping_ratio": "nonneg", "f_rayleigh1": "pos", "f_rayleigh2": "pos",
                "servo_tau": "pos", "joint_stiffness": "pos", "joint_damping_ratio": "nonneg",
                "substeps": "nonneg", "rtol": "pos", "atol": "pos"},
    SensorParams: {"fs": "pos", "noise_f": "nonneg", "noise_omega": "nonneg",
                   "gyro_bias": "nonneg", "accel_bias": "nonneg", "tcp_accel_bias": "nonneg",
                   "accel_lowpass": "nonneg_off", "noise_strain": "nonneg"},
    ControlParams: {"k1": "finite", "k2": "finite", "omega_hp_strain": "pos", "k_p": "finite",
                    "k_d": "finite", "T_R": "pos", "omega_hp": "pos", "t_damping": "finite",
                    "t_pd": "finite"},
    DisturbanceParams: {"amplitude": "finite", "frequency": "pos", "t_start": "finite",
                        "stroke_fraction": "frac"},
}
_FIX = {"pos": "must be positive", "nonneg": "must not be negative",
        "nonneg_off": "must not be negative (0 = off)", "frac": "must be in (0, 1]",
        "finite": "must be a finite number"}


def _bad(rule: str, v: float) -> bool:
    if not math.isfinite(v):
        return True
    return {"pos": v <= 0, "nonneg": v < 0, "nonneg_off": v < 0, "frac": not 0 < v <= 1,
            "finite": False}[rule]


def check_sim_params(params: SimParams, source: str = "<SimParams>") -> SimParams:
    """Range check of every simulator parameter; ConfigError "<source>: [sim...].key = v must
    be ...; fix it" on the first bad one. Returns ``params``."""
    parts = (("sim", params), ("sim.sensors", params.sensors), ("sim.control", params.control),
             ("sim.disturbance", params.disturbance))
    for where, obj in parts:
        for name, rule in _RULES[type(obj)].items():
            val = getattr(obj, name)
            if val is None:
                continue
            vals = val if isinstance(val, (tuple, list)) else (val,)
            for v in vals:
                try:
                    v = float(v)
                except (TypeError, ValueError):
                    raise ConfigError(f"{source}: [{where}].{name} must be a number, got "
                                      f"{val!r}") from None
                if _bad(rule, v):
                    what = _FIX[rule] if math.isfinite(v) else "must be finite"
                    raise ConfigError(f"{source}: [{where}].{name} = {_fmt(val)} {what}; "
                                      f"set a valid value (default: {_default(type(obj), name)})")
    if not params.f_rayleigh1 < params.f_rayleigh2:
        raise ConfigError(f"{source}: [sim] f_rayleigh1 = {params.f_rayleigh1:g} Hz must be "
                          f"below f_rayleigh2 = {params.f_rayleigh2:g} Hz (Rayleigh damping "
                          f"band); swap or change them")
    check_accel_lowpass(params.sensors, f"{source}: [sim.sensors].accel_lowpass =")
    return params


def check_accel_lowpass(sensors: SensorParams, what: str) -> None:
    """ConfigError "<what> 80 Hz is at or above the Nyquist frequency ..." when the
    accelerometer low pass (Hz; None/0 = off) is not below fs/2 of the sample rate fs."""
    lp, fs = sensors.accel_lowpass, sensors.fs
    if lp and lp >= 0.5 * fs:
        raise ConfigError(f"{what} {lp:g} Hz is at or above the Nyquist frequency {0.5 * fs:g} Hz "
                          f"of the {fs:g} Hz sample rate; give a low pass below {0.5 * fs:g} Hz "
                          f"(the paper's sensors: 5 Hz) or a higher sample rate")


def _fmt(val) -> str:
    if isinstance(val, (tuple, list)):
        return "[" + ", ".join(f"{float(v):g}" for v in val) + "]"
    return f"{float(val):g}"


def _default(cls, name):
    f = next(f for f in fields(cls) if f.name == name)
    return "none" if f.default is None else f"{f.default:g}"


def sim_params_from_table(table: dict | None, source: str = "<memory>") -> SimParams:
    """Build SimParams from a parsed ``[sim]`` table (None -> defaults)."""
    if not table:
        return SimParams()
    if not isinstance(table, dict):
        raise ConfigError(f"{source}: [sim] must be a table")
    top = {k: v for k, v in table.items() if k not in _SUB}
    kw = _coerce(source, "sim", SimParams, top)
    for name, cls in _SUB.items():
        sub = table.get(name)
        if sub is not None:
            if not isinstance(sub, dict):
                raise ConfigError(f"{source}: [sim.{name}] must be a table")
            kw[name] = cls(**_coerce(source, f"sim.{name}", cls, sub))
    return check_sim_params(SimParams(**kw), source)


def sim_params_for_boom(boom) -> SimParams:
    """SimParams from the boom file's ``[sim]`` table, defaults otherwise."""
    return sim_params_from_table(boom.tables.get("sim"), boom.source)


__all__ = ["SimParams", "SensorParams", "ControlParams", "DisturbanceParams", "REALISTIC_SENSORS",
           "check_sim_params", "check_accel_lowpass", "sim_params_from_table",
           "sim_params_for_boom"]
