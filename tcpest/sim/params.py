"""Simulator parameters (dataclasses with units and defaults) and the ``[sim]`` boom-file table.

``[sim]`` may hold any field of :class:`SimParams` at top level and sub-tables ``[sim.sensors]``,
``[sim.control]``, ``[sim.disturbance]`` with the fields of :class:`SensorParams`,
:class:`ControlParams` and :class:`DisturbanceParams`. Every field declares what it accepts with
:func:`tcpest.tomlfile.setting` (unit, bounds, scalar or list, one entry per joint), and the one
typed reader :func:`tcpest.tomlfile.read_table` applies the declarations: unknown keys, values of
the wrong type, non-finite numbers and values outside the bounds are a one-line ConfigError
naming the file and the key. The cross-field rules sit beside the dataclasses
(:func:`check_sim_params`): f_rayleigh1 < f_rayleigh2, and an accelerometer low pass (0 = off)
below the Nyquist frequency fs/2. Parameters built in code are checked by the same declarations.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from tcpest.errors import ConfigError, UsageError
from tcpest.sim.scenarios import TOUR_K2
from tcpest.tomlfile import read_table, setting


@dataclass(frozen=True)
class DisturbanceParams:
    """Pumping force F_d at the TCP (vertical, + up), eq. (13); :mod:`tcpest.sim.disturbance`."""

    amplitude: float = setting(700.0, unit="N")  # the paper's 700 N
    frequency: float = setting(0.3, unit="Hz", gt=0)  # pumping cycle (one piston stroke per period)
    t_start: float = setting(0.0, unit="s")  # pumping starts (F_d = 0 before)
    stroke_fraction: float = setting(0.85, gt=0, le=1)  # fraction of the period concrete flows


@dataclass(frozen=True)
class ControlParams:
    """Active damping, eq. (19), and PD control of the TCP height, eq. (20)-(21).

    k_p, k_d are half the Ziegler-Nichols gains, see docs/simulator.md#disturbance-control-tuning.
    """

    k1: tuple[float, ...] | float = setting(20.0, shape="either", length="n",
                                            unit="(rad/s)/(1/m)")  # gain on the HP root curvature
    k2: tuple[float, ...] | float = setting(0.1, shape="either", length="n",
                                            unit="1/s")  # joint position gain
    omega_hp_strain: float = setting(0.5, unit="rad/s", gt=0)  # high pass of the strain gauges
    k_p: float = setting(0.43, unit="(rad/s)/m")  # PD proportional gain k_TP
    k_d: float = setting(0.041, unit="rad/m")  # PD derivative gain k_TD
    T_R: float = setting(0.05, unit="s", gt=0)  # derivative roll-off time constant of eq. (20)
    omega_hp: float = setting(1.0, unit="rad/s", gt=0)  # high pass of the measured height, eq. (21)
    t_damping: float = setting(20.0, unit="s")  # fig15 timeline: damping switched on
    t_pd: float = setting(40.0, unit="s")  # fig15 timeline: PD added


@dataclass(frozen=True)
class SensorParams:
    """IMU model: white noise, constant biases, sample rate, optional accelerometer low pass."""

    fs: float = setting(100.0, unit="Hz", gt=0)  # output sample rate (also the control rate)
    noise_f: float = setting(0.0, unit="m/s^2", ge=0)  # accelerometer white noise, std per sample
    noise_omega: float = setting(0.0, unit="rad/s", ge=0)  # gyro white noise, std per sample
    gyro_bias: float = setting(0.0, unit="rad/s", ge=0)  # std of the constant gyro bias per IMU
    accel_bias: float = setting(0.0, unit="m/s^2", ge=0)  # std of the accel bias per axis and IMU
    tcp_accel_bias: float = setting(0.0, unit="m/s^2", ge=0)  # same, TCP accelerometer
    accel_lowpass: float | None = setting(None, unit="Hz", ge=0)  # 1st-order, 0/None = off (paper 5)
    noise_strain: float = setting(0.0, unit="1/m", ge=0)  # strain-gauge (curvature) noise std
    #: IMU frames rotated by these angles from their segments' tangents (tcpest.sim.sensors)
    mounting_offsets_deg: tuple[float, ...] | None = setting(None, shape="list", length="n",
                                                             plausible=45.0, unit="deg")
    tcp_mounting_offset_deg: float = setting(0.0, plausible=45.0, unit="deg")
    #: out of the boom plane: roll about xi, then yaw about zeta, after the offset
    #: (tcpest.conventions.mounting_rotation), per segment IMU and for the TCP IMU
    mounting_roll_deg: tuple[float, ...] | None = setting(None, shape="list", length="n",
                                                          plausible=45.0, unit="deg")
    mounting_yaw_deg: tuple[float, ...] | None = setting(None, shape="list", length="n",
                                                         plausible=45.0, unit="deg")
    tcp_mounting_roll_deg: float = setting(0.0, plausible=45.0, unit="deg")
    tcp_mounting_yaw_deg: float = setting(0.0, plausible=45.0, unit="deg")


#: "realistic" sensors of the sample logs and of the Fig. 15 runs (MEMS IMU class values).
REALISTIC_SENSORS = SensorParams(noise_f=0.02, noise_omega=0.002, gyro_bias=0.005,
                                 accel_bias=0.03, tcp_accel_bias=0.03, noise_strain=2e-6)


@dataclass(frozen=True)
class SimParams:
    """Mechanical model and integration parameters."""

    damping_ratio: float = setting(0.015, ge=0)  # Rayleigh damping ratio at f_rayleigh1 and 2
    f_rayleigh1: float = setting(0.5, unit="Hz", gt=0)
    f_rayleigh2: float = setting(3.0, unit="Hz", gt=0)
    servo_tau: float = setting(0.03, unit="s", gt=0)  # first-order lag of the joint velocity servo
    joint_stiffness: tuple[float, ...] | None = setting(
        None, shape="list", gt=0, length="n", unit="N m/rad")  # compliant joints (None: oil columns)
    joint_damping_ratio: float = setting(0.0, ge=0)  # "compliant" joints: joint damper
    substeps: int = setting(0, kind=int, ge=0)  # RK4 steps per sample (0 = automatic)
    rtol: float = setting(1e-6, gt=0)  # solve_ivp tolerances (other integrators)
    atol: float = setting(1e-8, gt=0)
    sensors: SensorParams = setting(SensorParams, kind=SensorParams)
    control: ControlParams = setting(ControlParams, kind=ControlParams)
    disturbance: DisturbanceParams = setting(DisturbanceParams, kind=DisturbanceParams)


def with_sensors(params: SimParams, sensors: str, boom=None) -> SimParams:
    """``params`` with the sensors of ``tcpest simulate --sensors``: "realistic" =
    :data:`REALISTIC_SENSORS` (rate and accelerometer low pass kept; a boom file with its own
    ``[sim.sensors]`` keeps those), "ideal" = no noise and no biases."""
    sens = params.sensors
    if sensors == "realistic":
        if boom is not None and "sensors" in boom.tables.get("sim", {}):
            return params
        sens = dataclasses.replace(REALISTIC_SENSORS, fs=sens.fs, accel_lowpass=sens.accel_lowpass)
    elif sensors == "ideal":
        sens = dataclasses.replace(sens, noise_f=0.0, noise_omega=0.0, gyro_bias=0.0,
                                   accel_bias=0.0, tcp_accel_bias=0.0, noise_strain=0.0)
    else:
        raise UsageError(f"sensors {sensors!r}: choose realistic or ideal")
    return dataclasses.replace(params, sensors=sens)


def check_sim_params(params: SimParams, source: str = "<SimParams>",
                     n: int | None = None) -> SimParams:
    """Check parameters built in code against the same declarations as a ``[sim]`` table, plus
    the cross-field rules; ConfigError "<source>: [sim...].key ..." on the first bad value.
    ``n``: the boom's joint count (per-joint lists must match it). Returns ``params``."""
    context = {} if n is None else {"n": n, "n_what": "the boom"}
    read_table(SimParams, as_table(params, source, "sim"), source=source, table="sim",
               context=context)
    check_rayleigh_band(params, source)
    check_accel_lowpass(params.sensors, f"{source}: [sim.sensors].accel_lowpass =")
    return params


def check_rayleigh_band(params: SimParams, source: str) -> None:
    """ConfigError unless f_rayleigh1 < f_rayleigh2 (the Rayleigh damping band, Hz)."""
    if not params.f_rayleigh1 < params.f_rayleigh2:
        raise ConfigError(f"{source}: [sim] f_rayleigh1 = {params.f_rayleigh1:g} Hz must be "
                          f"below f_rayleigh2 = {params.f_rayleigh2:g} Hz (Rayleigh damping "
                          f"band); swap or change them")


def check_accel_lowpass(sensors: SensorParams, what: str) -> None:
    """ConfigError "<what> 80 Hz is at or above the Nyquist frequency ..." when the
    accelerometer low pass (Hz; None/0 = off) is not below fs/2 of the sample rate fs."""
    lp, fs = sensors.accel_lowpass, sensors.fs
    if lp and lp >= 0.5 * fs:
        raise ConfigError(f"{what} {lp:g} Hz is at or above the Nyquist frequency {0.5 * fs:g} Hz "
                          f"of the {fs:g} Hz sample rate; give a low pass below {0.5 * fs:g} Hz "
                          f"(the paper's sensors: 5 Hz) or a higher sample rate")


def as_table(obj, source: str, table: str) -> dict:
    """A parameter dataclass as the TOML table it would come from (tuples as lists, sub-tables
    as dicts; None only where the default is None), for :func:`read_table`."""
    out = {}
    for f in dataclasses.fields(obj):
        val = getattr(obj, f.name)
        if dataclasses.is_dataclass(val):
            out[f.name] = as_table(val, source, f"{table}.{f.name}")
        elif val is None:
            if f.default is not None:
                raise ConfigError(f"{source}: [{table}].{f.name} must be a number, got None")
        elif isinstance(val, (tuple, list, np.ndarray)):
            out[f.name] = [v.item() if isinstance(v, np.generic) else v for v in val]
        else:
            out[f.name] = val.item() if isinstance(val, np.generic) else val
    return out


def sim_params_from_table(table: dict | None, source: str = "<memory>",
                          n: int | None = None) -> SimParams:
    """SimParams from a parsed ``[sim]`` table (None -> defaults); ``n`` the boom's joint count."""
    context = {} if n is None else {"n": n, "n_what": "the boom"}
    params = read_table(SimParams, table, source=source, table="sim", context=context)
    check_rayleigh_band(params, source)
    check_accel_lowpass(params.sensors, f"{source}: [sim.sensors].accel_lowpass =")
    return params


def sim_params_for_boom(boom) -> SimParams:
    """SimParams from the boom file's ``[sim]`` table, defaults otherwise."""
    return sim_params_from_table(boom.tables.get("sim"), boom.source, boom.n_segments)


def simulation_params(boom, scenario, duration: float, *, sensors: str = "realistic",
                      fs: float | None = None, lowpass: float | None = None,
                      pumping_start: float | None = None, no_pumping: bool = False,
                      mounting: dict | None = None) -> SimParams:
    """The parameters of ``tcpest simulate``: the boom's ``[sim]`` table with the sensors
    (:func:`with_sensors`), the sample rate ``fs`` (Hz), the accelerometer low pass ``lowpass``
    (Hz), the pumping start (s) or none, and the ``mounting`` fields of :class:`SensorParams`
    (deg; None: the boom file's) applied where given. A scenario with a tour of poses
    (still-poses) gets the joint position gain :data:`tcpest.sim.scenarios.TOUR_K2` unless the
    boom file's ``[sim.control]`` gives k2, and no pumping force unless ``pumping_start`` is
    given (the pump stands still while the boom is calibrated). Checked: at least 2 samples in
    ``duration`` s, the low pass below fs/2 (naming --lowpass or the boom file's key), then
    every value (:func:`check_sim_params`)."""
    params = with_sensors(sim_params_for_boom(boom), sensors, boom)
    tour = scenario.trajectory is not None
    if tour and "k2" not in boom.tables.get("sim", {}).get("control", {}):
        params = dataclasses.replace(params, control=dataclasses.replace(params.control, k2=TOUR_K2))
    given = {"fs": fs, "accel_lowpass": lowpass, **(mounting or {})}
    sens = dataclasses.replace(params.sensors, **{k: v for k, v in given.items() if v is not None})
    dist = params.disturbance
    if pumping_start is not None:
        dist = dataclasses.replace(dist, t_start=pumping_start)
    if no_pumping or (tour and pumping_start is None):  # a calibration tour: no pump
        dist = dataclasses.replace(dist, amplitude=0.0)
    params = dataclasses.replace(params, sensors=sens, disturbance=dist)
    check_sampling(params.sensors, duration, "--lowpass" if lowpass is not None
                   else f"{boom.source}: [sim.sensors].accel_lowpass =")
    return check_sim_params(params, boom.source, boom.n_segments)


def check_sampling(sensors: SensorParams, duration: float, what: str) -> None:
    """UsageError/ConfigError (one line) when the sample rate fs gives fewer than 2 samples in
    ``duration`` s or puts the accelerometer low pass at or above fs/2 (``what`` names where
    the low pass was set, e.g. "--lowpass")."""
    fs = sensors.fs
    # run_simulation writes round(duration fs) + 1 samples: >= 2 needs one sample interval
    if duration * fs < 1.0 - 1e-9:
        raise UsageError(f"--duration {duration:g} is too short at {fs:g} Hz: a log needs "
                         f"at least 2 samples; give --duration {1.0 / fs:g} or more (1/fs)")
    check_accel_lowpass(sensors, what)


__all__ = ["SimParams", "SensorParams", "ControlParams", "DisturbanceParams", "REALISTIC_SENSORS",
           "with_sensors", "check_sim_params", "check_accel_lowpass", "check_rayleigh_band",
           "sim_params_from_table", "sim_params_for_boom", "as_table", "simulation_params",
           "check_sampling"]
