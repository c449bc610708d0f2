"""Simulation driver: boom mechanics + actuators + disturbance + controllers + sensors -> SensorLog.

Timing: the controller and the sensors run at fs (default 100 Hz). At each sample t_k the
sensors are read (accelerations from the equations of motion at t_k with the previous command),
the controller computes u_k, and the state is integrated over [t_k, t_k+1] with u_k and the
pumping force F_d(t_k) held (zero-order hold). Integration:

- "ideal" (prescribed joints) and "compliant" actuators: classical fixed-step RK4 with
  ``SimParams.substeps`` steps per sample (0 = automatic: the smallest count with
  h * omega_max <= 2 for the highest mode, locked or with the compliant joint springs, inside
  RK4's stability bound 2.78). Both are linear in the state and the command
  (``linear_maps``), so the right-hand side is :class:`tcpest.sim.mechanics.LinearDrive`;
- torque actuators ("hydraulic"): scipy ``solve_ivp`` per sample interval with the actuator's
  method (e.g. "LSODA", stiff pressure dynamics) and ``SimParams.rtol/atol``; a fixed-step
  method class with an ``integrate`` classmethod (:class:`tcpest.sim.hydraulics.Ros2`, the
  hydraulic default) runs its own steps instead, the same steps without solve_ivp's per-call
  setup.

Slewing: with a :class:`tcpest.sim.scenarios.SlewProfile` the boom plane turns about the vertical
at Omega(t); the centrifugal load Omega(t)^2 (``BoomModel.slew_rate_sq``) follows the profile
inside each sample interval too (:class:`SlewLoad`: exact at the RK4 stage times), and the
sensors see the turning frame (:func:`tcpest.sim.sensors.slewing_specific_force`).
``imu_axes`` (:data:`IMU_AXES`) says whether the log carries the IMUs' out-of-plane axes: "auto"
does when the run slews or an IMU is mounted out of the boom plane.

Height measurement for the PD (eq. 20-21): the true y_T (the paper's "ideal measurement") or a
causal estimator running in the loop on the simulated sensors. The simulator knows no
estimator: its caller passes a factory ``estimator(boom, fs) -> HeightEstimator`` (e.g.
``tcpest.estimate.stream.LoopEstimator(name)``), called once per run.

The run is three named steps: :func:`prepare_simulation` (model, actuators, sensors,
controller, estimator, integrator: a :class:`SimSetup`), the sample loop (:func:`sample_step`,
:func:`advance`) and :func:`to_output` (the SensorLog with truth). :func:`run_simulation` chains
them. Deterministic for a seed (the noise generator is seeded, the integration is fixed).

Failure handling: the parameters are range-checked (:func:`tcpest.sim.params.check_sim_params`,
ConfigError); a state that becomes non-finite stops the run with :class:`SimulationError`
("simulation diverged at t = ... s; ..."), never a NaN log. A run that stays finite but leaves
the plausible range (a joint more than ``JOINT_LIMIT_DEG`` from its pose or the TCP more than
``TCP_LIMIT_M`` from its initial position, e.g. the PD loop on the accelerometer-only height,
which the paper's section 4.1 calls impossible) is kept, since it is a legitimate result, but a
warning is issued (``warnings.warn``; the CLI prints ``tcpest: warning: ...``) and recorded in
``log.meta.warnings`` and ``log.meta.attrs["out_of_range"]``.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Callable, Protocol

import numpy as np
from scipy.integrate import solve_ivp

from tcpest.boom import Boom
from tcpest.errors import TcpestError, UsageError
from tcpest.log import AXES3, LogMeta, SensorLog
from tcpest.sim.actuators import Actuators, make_actuators, state_accelerations
from tcpest.sim.control import BoomController, ControlMode, pd_feedback_sign
from tcpest.sim.disturbance import pumping_force
from tcpest.sim.mechanics import BoomModel, LinearDrive
from tcpest.sim.params import SensorParams, SimParams, check_sim_params, sim_params_for_boom
from tcpest.sim.scenarios import SlewProfile, check_slews
from tcpest.sim.sensors import SensorFrame, SensorGeometry, SensorNoise, mounting_angles

#: plausible range of a held pose: larger deviations mean an unstable closed loop (warning)
JOINT_LIMIT_DEG = 30.0  # deg, |phi_i - phi_i^d|
TCP_LIMIT_M = 5.0  # m, |TCP - initial TCP|
#: imu_axes choices: out-of-plane IMU axes when the run slews or an IMU is mounted out of the
#: boom plane (auto), never (planar), always (3)
IMU_AXES = ("auto", "planar", "3")

__all__ = ["JOINT_LIMIT_DEG", "TCP_LIMIT_M", "IMU_AXES", "EstimatorFactory", "HeightEstimator",
           "SimOutput", "SimSetup", "SimulationError", "advance", "prepare_simulation",
           "run_simulation", "sample_step", "sim_params_for_boom", "simulate", "to_output",
           "uses_axes3"]


class SimulationError(TcpestError):
    """The simulated state became non-finite or the integrator failed (CLI exit 2)."""


class HeightEstimator(Protocol):
    """Causal per-sample TCP height y_T (m) from one sample of every IMU: segment IMUs (N,) and
    the TCP IMU (scalars), specific force in m/s^2, rates in rad/s."""

    def __call__(self, f_xi, f_zeta, omega, tcp_f_xi, tcp_f_zeta, tcp_omega) -> float: ...


#: builds a fresh :class:`HeightEstimator` for one run from the boom and the sample rate fs (Hz)
EstimatorFactory = Callable[[Boom, float], HeightEstimator]


def estimator_label(factory) -> str:
    """Name of an estimator factory for the log and the messages: its ``name`` attribute, else
    its ``__name__``."""
    return str(getattr(factory, "name", None) or getattr(factory, "__name__", None)
               or type(factory).__name__)


@dataclass
class SimOutput:
    """Everything a run produced: the log plus the sampled states (for tests and analysis)."""

    log: SensorLog
    model: BoomModel
    t: np.ndarray  # (n,) s
    q: np.ndarray  # (n, n_q)
    qd: np.ndarray  # (n, n_q)
    qdd: np.ndarray  # (n, n_q), at t_k with the previous command held
    x_act: np.ndarray  # (n, n_states)
    u: np.ndarray  # (n, N), command computed at t_k and held to t_k+1
    F_d: np.ndarray  # (n,) N, held from t_k to t_k+1
    tau: np.ndarray  # (n, N) N m, joint torques at t_k
    substeps: int = 0
    info: dict = field(default_factory=dict)


@dataclass
class SlewLoad:
    """Omega(t)^2 (1/s^2) of the centrifugal load on a grid of ``nodes`` steps per sample
    interval (2 per RK4 step: the stage times t, t + h/2, t + h), exact values of the profile;
    between the nodes (other integrators) linear interpolation."""

    t: np.ndarray  # s
    w2: np.ndarray  # 1/s^2
    nodes: int

    @classmethod
    def of(cls, slew: SlewProfile, n: int, dt: float, rk4_steps: int) -> SlewLoad:
        """The load of an n-sample run at period dt (s), ``rk4_steps`` RK4 steps per sample (0:
        another integrator, 8 nodes per interval)."""
        nodes = 2 * rk4_steps if rk4_steps else 8
        t = dt / nodes * np.arange((n - 1) * nodes + 1)
        return cls(t, slew(t)[1] ** 2, nodes)

    def interval(self, k: int) -> np.ndarray:
        """The nodes of sample interval k, both ends included."""
        return self.w2[k * self.nodes:(k + 1) * self.nodes + 1]

    def __call__(self, t: float) -> float:
        return float(np.interp(t, self.t, self.w2))


@dataclass
class SimSetup:
    """Everything one run needs, built once by :func:`prepare_simulation`."""

    boom: Boom
    params: SimParams
    model: BoomModel
    phi: np.ndarray  # (N,) rad, the held pose
    duration: float  # s
    n: int  # number of samples
    dt: float  # s, sample period 1/fs
    mode: ControlMode
    actuators: str  # name in ACTUATORS
    act: Actuators
    geo: SensorGeometry
    noise: SensorNoise
    ctrl: BoomController
    estimate: HeightEstimator | None  # None: the PD measures the true y_T
    estimator: str | None  # its name for the log and the messages
    seed: int
    x0: np.ndarray  # initial [q, qd, x_act]
    trajectory: Callable | None  # t -> (phi_d, d phi_d/dt) of a tour of poses, None: phi held
    method: object  # "rk4", a solve_ivp method name or an OdeSolver class
    substeps: int  # RK4 steps per sample (0 unless "rk4")
    drive: LinearDrive | None  # fused right-hand side (linear actuators under RK4)
    f_ivp: Callable  # x' = f_ivp(t, x, u, F_d)
    integrate: Callable | None  # a method's own fixed-step loop (hydraulics.Ros2.integrate)
    slew: SlewProfile | None = None  # the turret's slews, None: at rest
    slew_motion: np.ndarray | None = None  # (n, 3) psi, Omega, dOmega/dt at the samples
    load: SlewLoad | None = None  # Omega^2 of the centrifugal load between the samples
    axes3: bool = False  # the log carries the out-of-plane IMU axes


@dataclass
class Sample:
    """One sample of the loop (:func:`sample_step`): states' accelerations, sensors, command."""

    qdd: np.ndarray
    tau: np.ndarray
    frame: SensorFrame  # ideal sensor values
    f_xi: np.ndarray  # (N+1,) measured, the last one the TCP IMU
    f_zeta: np.ndarray
    omega: np.ndarray
    strain: np.ndarray  # (N,)
    y_meas: float | None  # height the PD measured
    u: np.ndarray  # (N,) command, held to the next sample
    F: float  # N, pumping force, held to the next sample
    axes3: tuple | None = None  # measured (f_n, omega_xi, omega_zeta), each (N+1,)


@dataclass
class Held:
    """What the loop carries from one sample to the next: the state and the held inputs."""

    x: np.ndarray
    u_prev: np.ndarray
    F_prev: float
    c_prev: np.ndarray | None = None  # LinearDrive input term of u_prev
    xd: np.ndarray | None = None  # x' at the current sample (LinearDrive)


def _rk4_substeps(model: BoomModel, q0, dt: float, joint_stiffness=None) -> int:
    phi = model.split(q0)[0]
    f_max = float(np.max(model.modes(phi)))
    if joint_stiffness is not None:
        f_max = max(f_max, float(np.max(model.modes(phi, joint_stiffness))))
    return max(1, math.ceil(dt * 2 * np.pi * f_max / 2.0))


def _check_duration(duration) -> float:
    try:
        duration = float(duration)
    except (TypeError, ValueError):
        raise UsageError(f"simulation duration must be a number, got {duration!r}") from None
    if not (math.isfinite(duration) and duration > 0):
        raise UsageError(f"simulation duration must be a positive finite number of seconds, "
                         f"got {duration:g}")
    return duration


def _right_hand_side(model: BoomModel, act) -> Callable:
    """x' = f(t, x, u, F_d) of x = [q, qd, x_act], eq. (15) with the actuators' dynamics."""
    n_q = model.n_q
    if getattr(act, "prescribed", False):
        def f_ivp(_t, x, u, F):
            qdd, dxa, _ = state_accelerations(model, act, x[:n_q], x[n_q:2 * n_q], x[2 * n_q:],
                                              u, F, False)
            return np.concatenate((x[n_q:2 * n_q], qdd, dxa))
    else:
        def f_ivp(_t, x, u, F):  # state_accelerations for torque actuators, fewer calls
            qd = x[n_q:2 * n_q]
            dxa, tau = act.derivatives(x[2 * n_q:], x[:n_q], qd, u)
            return np.concatenate((qd, model.accelerations_torque_qq(x[:2 * n_q], tau, F), dxa))
    return f_ivp


def uses_axes3(imu_axes: str, slew: SlewProfile | None, sensors: SensorParams, n: int) -> bool:
    """Whether a run's log carries the out-of-plane IMU axes (``imu_axes`` of :data:`IMU_AXES`):
    "auto" when it slews or an IMU is mounted out of the boom plane (roll or yaw)."""
    if imu_axes not in IMU_AXES:
        raise UsageError(f"imu axes {imu_axes!r}: choose one of {', '.join(IMU_AXES)}")
    if imu_axes != "auto":
        return imu_axes == "3"
    tilted = any(np.any(mounting_angles(sensors, n, k)) for k in ("roll", "yaw"))
    return slew is not None or tilted


def _estimator(estimator, boom: Boom, fs: float):
    """(per-sample estimator, its name) from the caller's factory, (None, None) without one."""
    if estimator is None:
        return None, None
    if isinstance(estimator, str):
        raise UsageError(f"estimator {estimator!r}: the simulator takes an estimator factory "
                         f"(boom, fs) -> per-sample height, e.g. "
                         f"tcpest.estimate.stream.LoopEstimator({estimator!r})")
    return estimator(boom, fs), estimator_label(estimator)


def prepare_simulation(boom: Boom, phi, duration: float, *,
                       control: str | ControlMode = "damping+pd",
                       estimator: EstimatorFactory | None = None, seed: int = 0,
                       actuators: str = "ideal", params: SimParams | None = None, q0=None,
                       qd0=None, method: str | None = None, trajectory=None,
                       slew: SlewProfile | None = None, imu_axes: str = "auto") -> SimSetup:
    """Build and check everything a run needs (arguments as :func:`run_simulation`)."""
    N = boom.n_segments
    params = (check_sim_params(params, n=N) if params is not None
              else sim_params_for_boom(boom))
    sp = params.sensors
    duration = _check_duration(duration)
    model = BoomModel(boom, params)
    n_q = model.n_q
    phi = np.asarray(phi, dtype=float)
    if phi.shape != (N,):
        raise UsageError(f"pose has {phi.size} joint angles but the boom has {N} segments")
    mode = ControlMode.parse(control) if isinstance(control, str) else control
    dt = 1.0 / sp.fs
    q = model.static_state(phi) if q0 is None else np.array(q0, dtype=float)
    qd = np.zeros(n_q) if qd0 is None else np.array(qd0, dtype=float)
    act = make_actuators(actuators, boom, params)
    prescribed = getattr(act, "prescribed", False)
    _, tau_static = model.static_equilibrium(q[:N])
    xa = np.asarray(act.initial_state(model, q, tau_static), dtype=float)
    axes3 = uses_axes3(imu_axes, slew, sp, N)
    geo = SensorGeometry(model, axes3=axes3)
    noise = SensorNoise(N + 1, N, sp, seed, axes3=axes3)
    n = int(round(duration * sp.fs)) + 1
    ctrl = BoomController(N, phi, params.control, mode, sp.fs, pd_feedback_sign(model, q),
                          trajectory)
    estimate, label = _estimator(estimator, boom, sp.fs)
    method = method or getattr(act, "method", "LSODA")
    substeps = 0
    if method == "rk4":
        substeps = params.substeps or _rk4_substeps(model, q, dt, getattr(act, "k", None))
    # actuators linear in the state (ideal, compliant) under RK4: the fused right-hand side
    lin = getattr(act, "linear_maps", None)
    drive = (model.linear_drive(xa.size, lin(n_q), prescribed)
             if lin is not None and method == "rk4" else None)
    slew_motion = load = None
    if slew is not None:
        slew_motion = np.column_stack(check_slews(slew, duration)(dt * np.arange(n)))
        load = SlewLoad.of(slew, n, dt, substeps)
    return SimSetup(boom, params, model, phi, duration, n, dt, mode, actuators, act, geo, noise,
                    ctrl, estimate, label, seed, np.concatenate((q, qd, xa)), trajectory, method,
                    substeps, drive, _right_hand_side(model, act),
                    getattr(method, "integrate", None), slew, slew_motion, load, axes3)


def sample_step(s: SimSetup, held: Held, t: float, k: int | None = None) -> Sample:
    """The sample at time t (index k, default round(t fs)): accelerations with the held command
    and the centrifugal load at Omega(t), sensors, the height the PD measures (the estimator's
    or the true y_T), the command u (eq. 19-21) and F_d(t)."""
    N, n_q = s.model.n, s.model.n_q
    x = held.x
    q, qd, xa = x[:n_q], x[n_q:2 * n_q], x[2 * n_q:]
    slew = None
    if s.slew_motion is not None:
        k = int(round(t / s.dt)) if k is None else k
        slew = s.slew_motion[k, 1:]
        s.model.slew_rate_sq = float(s.load.w2[k * s.load.nodes])
    if s.drive is not None:
        qdd, tau, held.xd = s.drive.accelerations(x, held.c_prev, held.F_prev)
    else:
        qdd, _, tau = state_accelerations(s.model, s.act, q, qd, xa, held.u_prev, held.F_prev)
    fr = s.geo.frame(q, qd, qdd, slew)
    f_xi, f_zeta, omega, strain = s.noise.apply(fr)
    axes3 = s.noise.apply3(fr) if s.axes3 else None
    y_meas = None
    if s.estimate is not None:
        y_meas = float(s.estimate(f_xi[:N], f_zeta[:N], omega[:N], f_xi[N], f_zeta[N], omega[N]))
    elif s.mode in (ControlMode.DAMPING_PD, ControlMode.FIG15):
        y_meas = float(fr.position[-1, 1])
    u = s.ctrl.step(t, strain, q[:N], y_meas)
    F = float(pumping_force(t, s.params.disturbance))
    return Sample(qdd, tau, fr, f_xi, f_zeta, omega, strain, y_meas, u, F, axes3)


def advance(s: SimSetup, held: Held, t: float, u, F: float) -> None:
    """Integrate ``held.x`` from t to t + dt with u and F held; SimulationError if it diverges."""
    x, dt = held.x, s.dt
    load = None if s.load is None else (s.load.interval(int(round(t / dt))), s.model)
    f_ivp = s.f_ivp
    if s.load is not None and s.method != "rk4":
        def f_ivp(t, x, u, F):  # the centrifugal load at the integrator's own times
            s.model.slew_rate_sq = s.load(t)
            return s.f_ivp(t, x, u, F)
    if s.drive is not None:
        held.c_prev = s.drive.input(u)
        # the first stage is the evaluation of sample_step with the new command, if F_d is unchanged
        k1 = s.drive.with_input(held.xd, held.c_prev) if F == held.F_prev else None
        x = _rk4(s.drive.evaluate, x, (held.c_prev, F), dt / s.substeps, s.substeps, k1, load)
    elif s.method == "rk4":
        def f_rk4(x, u, F, out):
            out[:] = s.f_ivp(0.0, x, u, F)
        x = _rk4(f_rk4, x, (u, F), dt / s.substeps, s.substeps, None, load)
    elif s.integrate is not None:
        x = s.integrate(f_ivp, t, t + dt, x, (u, F))
    else:
        sol = solve_ivp(f_ivp, (t, t + dt), x, method=s.method, rtol=s.params.rtol,
                        atol=s.params.atol, args=(u, F))
        if not sol.success:
            raise SimulationError(f"integration failed at t = {t:.3f} s: {sol.message}; "
                                  f"check the [sim] parameters or shorten the run")
        x = sol.y[:, -1]
    if not np.isfinite(x).all():
        _diverged(t + dt, s.estimator, s.mode)
    held.x, held.u_prev, held.F_prev = x, u, F


class SimRecord:
    """The sampled trajectory, preallocated for the run's n samples."""

    def __init__(self, s: SimSetup):
        n, N, n_q = s.n, s.model.n, s.model.n_q
        self.x = np.empty((n, s.x0.size))  # [q, qd, x_act] per sample, split by to_output
        self.qdd, self.u, self.tau = np.empty((n, n_q)), np.empty((n, N)), np.empty((n, N))
        self.F = np.empty(n)
        self.f_xi, self.f_zeta, self.omega, self.theta = (np.empty((n, N + 1)) for _ in range(4))
        #: measured f_n, omega_xi, omega_zeta (n, N+1) each, None without the out-of-plane axes
        self.axes3 = tuple(np.empty((n, N + 1)) for _ in range(3)) if s.axes3 else None
        self.strain = np.empty((n, N))
        self.pos = np.empty((n, 2))  # TCP (x_T, y_T)
        self.y_used = np.full(n, np.nan)
        self.act_out: dict[str, np.ndarray] = {}  # actuator channels

    def store(self, k: int, x, smp: Sample, act_outputs: dict[str, float]) -> None:
        self.x[k], self.qdd[k], self.u[k], self.tau[k] = x, smp.qdd, smp.u, smp.tau
        self.F[k] = smp.F
        self.f_xi[k], self.f_zeta[k], self.omega[k] = smp.f_xi, smp.f_zeta, smp.omega
        if self.axes3 is not None:
            for arr, v in zip(self.axes3, smp.axes3):
                arr[k] = v
        self.theta[k] = smp.frame.theta
        self.strain[k] = smp.strain
        self.pos[k] = smp.frame.position[-1]
        if smp.y_meas is not None:
            self.y_used[k] = smp.y_meas
        for name, val in act_outputs.items():
            col = self.act_out.get(name)
            if col is None:
                col = self.act_out[name] = np.full(self.F.size, np.nan)
            col[k] = val


@np.errstate(over="ignore", invalid="ignore")  # a diverging state is caught and reported
def run_simulation(boom: Boom, phi, duration: float, *, control: str | ControlMode = "damping+pd",
                   estimator: EstimatorFactory | None = None, seed: int = 0,
                   actuators: str = "ideal", params: SimParams | None = None, q0=None, qd0=None,
                   method: str | None = None, progress: Callable[[float], None] | None = None,
                   attrs: dict | None = None, trajectory=None, slew: SlewProfile | None = None,
                   imu_axes: str = "auto") -> SimOutput:
    """Simulate the boom held at pose phi (rad) for ``duration`` s; see the module docstring.

    ``control``: none, damping (eq. 19), damping+pd (eq. 19-21) or fig15; ``estimator``: a
    factory (boom, fs) -> :class:`HeightEstimator` measuring the height for the PD (None: the
    true y_T); ``actuators``: a name of :data:`tcpest.sim.actuators.ACTUATORS`; ``params``:
    default the boom's ``[sim]`` table; q0/qd0 override the initial state (default: static equilibrium at phi, at
    rest); ``method``: integrator (default the actuators'); ``progress(t)`` is called every
    100 samples; ``attrs`` go into ``log.meta.attrs``; ``trajectory(t) -> (phi_d, d phi_d/dt)``
    (rad, rad/s; e.g. :class:`tcpest.sim.scenarios.PoseTrajectory`) drives the joints through
    a tour of poses starting at phi (the plausible range is then checked against phi_d(t));
    ``slew`` (:class:`tcpest.sim.scenarios.SlewProfile`) turns the boom plane about the
    vertical; ``imu_axes`` (:data:`IMU_AXES`) chooses the IMU axes the log carries.
    """
    s = prepare_simulation(boom, phi, duration, control=control, estimator=estimator, seed=seed,
                           actuators=actuators, params=params, q0=q0, qd0=qd0, method=method,
                           trajectory=trajectory, slew=slew, imu_axes=imu_axes)
    rec = SimRecord(s)
    held = Held(s.x0, np.zeros(s.model.n), float(pumping_force(-s.dt, s.params.disturbance)))
    if s.drive is not None:
        held.c_prev = s.drive.input(held.u_prev)
    n_q = s.model.n_q
    for k in range(s.n):
        t = k * s.dt
        smp = sample_step(s, held, t, k)
        x = held.x
        rec.store(k, x, smp, s.act.outputs(x[2 * n_q:], x[:n_q], x[n_q:2 * n_q]))
        if progress is not None and k % 100 == 0:
            progress(t)
        if k == s.n - 1:
            break
        advance(s, held, t, smp.u, smp.F)
    if progress is not None:
        progress(s.duration)
    return to_output(s, rec, attrs)


def _rk4(f, x, args, h, substeps, k1=None, load=None):
    """``substeps`` classical RK4 steps of size h of x' = f(x, *args, out) (args held);
    ``k1``: x' at x if already known; ``load`` = (Omega^2 at the 2 substeps + 1 stage times,
    model): the centrifugal load set before each stage."""
    K = np.empty((4, x.size))
    xs = np.empty(x.size)
    w = np.array([h / 6.0, h / 3.0, h / 3.0, h / 6.0])
    w2, model = load if load is not None else (None, None)
    for i in range(substeps):
        if w2 is not None:
            model.slew_rate_sq = w2[2 * i]
        if i == 0 and k1 is not None:
            K[0] = k1
        else:
            f(x, *args, K[0])
        if w2 is not None:
            model.slew_rate_sq = w2[2 * i + 1]
        np.multiply(K[0], 0.5 * h, out=xs)
        xs += x
        f(xs, *args, K[1])
        np.multiply(K[1], 0.5 * h, out=xs)
        xs += x
        f(xs, *args, K[2])
        if w2 is not None:
            model.slew_rate_sq = w2[2 * i + 2]
        np.multiply(K[2], h, out=xs)
        xs += x
        f(xs, *args, K[3])
        x = x + w @ K
    return x


def to_output(s: SimSetup, rec: SimRecord, attrs: dict | None = None) -> SimOutput:
    """The SensorLog (measured IMUs, truth, extra channels, meta) and the sampled states of a
    finished loop; SimulationError for a non-finite sample, a warning when the run left the
    plausible range of the pose."""
    N, n_q, n = s.model.n, s.model.n_q, s.n
    q, qd, xa = (np.ascontiguousarray(a) for a in np.split(rec.x, [n_q, 2 * n_q], axis=1))
    t = s.dt * np.arange(n)
    for arr in (q, qd, rec.qdd, xa, rec.u, rec.f_xi, rec.f_zeta, rec.omega, rec.strain, rec.pos,
                *(rec.axes3 or ())):
        bad = ~np.isfinite(arr.reshape(n, -1)).all(axis=1)
        if bad.any():
            _diverged(t[np.argmax(bad)], s.estimator, s.mode)
    truth = {"true_y_tcp": rec.pos[:, 1], "true_x_tcp": rec.pos[:, 0]}
    for i in range(N):
        truth[f"true_theta{i + 1}"] = rec.theta[:, i]
    truth["true_theta_tcp"] = rec.theta[:, N]
    if s.slew_motion is not None:
        truth["true_slew_rate"], truth["true_slew_angle"] = s.slew_motion[:, 1], s.slew_motion[:, 0]
    extra = {f"phi{i + 1}": q[:, i] for i in range(N)}
    extra.update({f"strain{i + 1}": rec.strain[:, i] for i in range(N)})
    extra.update({f"u{i + 1}": rec.u[:, i] for i in range(N)})
    extra["F_d"] = rec.F
    if s.estimate is not None or np.isfinite(rec.y_used).any():
        extra["y_meas"] = rec.y_used
    extra.update(rec.act_out)
    meta = _meta(s, attrs)
    phi_d = s.phi if s.trajectory is None else np.array([s.trajectory(tk)[0] for tk in t])
    note = _range_note(q[:, :N], phi_d, rec.pos, t, s.estimator, s.trajectory is None)
    if note is not None:
        msg, info = note
        meta.warnings.append(msg)
        meta.attrs["out_of_range"] = info
        warnings.warn(msg, RuntimeWarning, stacklevel=3)
    axes3 = {}
    if rec.axes3 is not None:
        for kind, arr in zip(AXES3, rec.axes3):
            axes3[kind], axes3[f"tcp_{kind}"] = arr[:, :N], arr[:, N]
    log = SensorLog(t=t, f_xi=rec.f_xi[:, :N], f_zeta=rec.f_zeta[:, :N], omega=rec.omega[:, :N],
                    tcp_f_xi=rec.f_xi[:, N], tcp_f_zeta=rec.f_zeta[:, N],
                    tcp_omega=rec.omega[:, N], truth=truth, extra=extra, meta=meta, **axes3)
    return SimOutput(log, s.model, t, q, qd, rec.qdd, xa, rec.u, rec.F, rec.tau, s.substeps)


def _meta(s: SimSetup, attrs: dict | None) -> LogMeta:
    scenario = attrs.get("scenario", "") if attrs else ""
    integrator = (f"rk4 x{s.substeps}" if s.method == "rk4"
                  else getattr(s.method, "__name__", str(s.method)))
    return LogMeta(source=f"<simulate {scenario}>".replace(" >", ">"), format="sim", dt=s.dt,
                   time_base="simulated, uniform",
                   attrs={"control": s.mode.value, "estimator": s.estimator or "ideal",
                          "actuators": s.actuators, "seed": s.seed, "duration": s.duration,
                          "pose_deg": [float(v) for v in np.degrees(s.phi)],
                          "integrator": integrator, **_slew_attrs(s), **(attrs or {})})


def _slew_attrs(s: SimSetup) -> dict:
    """meta.attrs of a run with out-of-plane axes (imu_axes "3") or slews (its slews
    [[t_start, rate, hold_s, ramp_s], ...] and the slewing axis offset in m); none otherwise."""
    out = {"imu_axes": "3"} if s.axes3 else {}
    if s.slew is not None:
        out.update(slews=s.slew.as_list(), slew_axis_offset=s.model.slew_axis_offset)
    return out


def _diverged(t: float, estimator, mode):
    why = (f"the PD loop on the {estimator!r} height is unstable (paper section 4.1)"
           if estimator else "check the [sim] parameters (damping, gains, servo_tau) and fs")
    raise SimulationError(f"simulation diverged at t = {t:.2f} s (non-finite state, control "
                          f"{mode.value}); {why}")


def _range_note(phi_t, phi_d, pos, t, estimator, held: bool = True):
    """(warning text, attrs dict) if the run left the plausible range of the held pose (or of
    the trajectory phi_d (n, N): then the joints only, the TCP travels)."""
    dev = np.degrees(np.abs(phi_t - phi_d))
    dist = np.hypot(pos[:, 0] - pos[0, 0], pos[:, 1] - pos[0, 1]) if held else np.zeros(len(t))
    bad = (dev.max(axis=1) > JOINT_LIMIT_DEG) | (dist > TCP_LIMIT_M)
    if not bad.any():
        return None
    k = int(np.argmax(bad))
    j = int(np.argmax(dev.max(axis=0)))
    info = {"t": float(t[k]), "max_joint_deviation_deg": float(dev.max()), "joint": j + 1,
            "max_tcp_distance_m": float(dist.max()), "joint_limit_deg": JOINT_LIMIT_DEG,
            "tcp_limit_m": TCP_LIMIT_M}
    why = (f"the PD loop on the {estimator!r} height estimate is unstable (the paper, section "
           f"4.1: PD control with accelerometer-only inclinations is not possible)"
           if estimator else "the closed loop is unstable")
    msg = (f"simulation left the plausible range at t = {t[k]:.2f} s: joint {j + 1} up to "
           f"{dev.max():.0f} deg from its pose (limit {JOINT_LIMIT_DEG:g}), TCP up to "
           f"{dist.max():.1f} m from its start (limit {TCP_LIMIT_M:g}); {why}; the motion is "
           f"not a usable result")
    return msg, info


def simulate(boom: Boom, phi, duration: float, **kw) -> SensorLog:
    """Simulated SensorLog (meta.format "sim"); keywords as :func:`run_simulation`."""
    return run_simulation(boom, phi, duration, **kw).log
