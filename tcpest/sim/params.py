"""Simulator parameters (dataclasses with units and defaults) and the ``[sim]`` boom-file table.

``[sim]`` may hold any field of :class:`SimParams` at top level and sub-tables ``[sim.sensors]``,
``[sim.control]``, ``[sim.disturbance]`` with the fields of :class:`SensorParams`,
:class:`ControlParams` and :class:`DisturbanceParams`. Unknown keys are a ConfigError.
"""
from __future__ import annotations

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
    k_p: float = 0.43  # (rad/s)/m, PD proportional gain k_TP (half Ziegler-Nichols, see README)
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
            val = tuple(float(v) for v in val)
        elif isinstance(val, bool) or not isinstance(val, (int, float)):
            raise ConfigError(f"{source}: [{where}].{key} must be a number, got {val!r}")
        out[key] = int(val) if key == "substeps" else val
    return out


def sim_params_from_table(table: dict | None, source: str = "<memory>") -> SimParams:
    """Build SimParams from a parsed ``[sim]`` table (None -> defaults)."""
    if not table:
        return SimParams()
    top = {k: v for k, v in table.items() if k not in _SUB}
    kw = _coerce(source, "sim", SimParams, top)
    for name, cls in _SUB.items():
        sub = table.get(name)
        if sub is not None:
            if not isinstance(sub, dict):
                raise ConfigError(f"{source}: [sim.{name}] must be a table")
            kw[name] = cls(**_coerce(source, f"sim.{name}", cls, sub))
    return SimParams(**kw)


def sim_params_for_boom(boom) -> SimParams:
    """SimParams from the boom file's ``[sim]`` table, defaults otherwise."""
    return sim_params_from_table(boom.tables.get("sim"), boom.source)


__all__ = ["SimParams", "SensorParams", "ControlParams", "DisturbanceParams", "REALISTIC_SENSORS",
           "sim_params_from_table", "sim_params_for_boom"]
