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

Deterministic for a seed (the noise generator is seeded, the integration is fixed).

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
from importlib import import_module
from typing import Callable, Protocol

import numpy as np

from tcpest.boom import Boom
from tcpest.errors import ConfigError, TcpestError, UsageError
from tcpest.log import LogMeta, SensorLog
from tcpest.sim.control import BoomController, ControlMode
from tcpest.sim.disturbance import pumping_force
from tcpest.sim.mechanics import BoomModel
from tcpest.sim.params import SimParams, check_sim_params, sim_params_for_boom
from tcpest.sim.sensors import SensorGeometry, SensorNoise


_EMPTY = np.zeros(0)

#: plausible range of a held pose: larger deviations mean an unstable closed loop (warning)
JOINT_LIMIT_DEG = 30.0  # deg, |phi_i - phi_i^d|
TCP_LIMIT_M = 5.0  # m, |TCP - initial TCP|


class SimulationError(TcpestError):
    """The simulated state became non-finite or the integrator failed (CLI exit 2)."""


class Actuators(Protocol):
    """Joint actuators: turn the commanded joint velocities u_cmd (N,) in rad/s into joint torques."""

    n_states: int

    def initial_state(self, model, q0, tau_static) -> np.ndarray: ...

    def derivatives(self, x_act, q, qd, u_cmd) -> tuple[np.ndarray, np.ndarray]: ...

    def energy(self, x_act, q) -> float: ...

    def outputs(self, x_act, q, qd) -> dict[str, float]: ...


class IdealServo:
    """Ideal velocity servo (paper section 3): joints prescribed, phi_dd = (u - phi_dot) / tau.

    A first-order lag with time constant ``servo_tau`` (s, default 30 ms) keeps phi_dd a
    function of the state. ``prescribed = True`` tells the driver to integrate only the elastic
    coordinates' dynamics with the joint accelerations of :meth:`joint_accelerations`.
    """

    n_states = 0
    prescribed = True
    method = "rk4"

    def __init__(self, boom: Boom, servo_tau: float = 0.03):
        self.n = boom.n_segments
        self.tau = float(servo_tau)

    def initial_state(self, model, q0, tau_static) -> np.ndarray:
        return np.zeros(0)

    def joint_accelerations(self, phi_dot, u_cmd) -> np.ndarray:
        return (u_cmd - phi_dot) / self.tau

    def linear_maps(self, n_q: int):
        """(A, B, None): phi_dd = A [q; qd] + B u, the lag as a map (:class:`LinearDrive`)."""
        N = self.n
        A = np.zeros((N, 2 * n_q))
        A[:, n_q:n_q + N] = -np.eye(N) / self.tau
        return A, np.eye(N) / self.tau, None

    def derivatives(self, x_act, q, qd, u_cmd):
        """Not used for prescribed joints (torques follow from inverse dynamics)."""
        return np.zeros(0), np.full(self.n, np.nan)

    def energy(self, x_act, q=None) -> float:
        return 0.0

    def outputs(self, x_act, q, qd) -> dict[str, float]:
        return {}


class CompliantServo:
    """Velocity servo in series with the oil-column stiffness of each joint.

    The servo angle phi_s follows the command with the lag of :class:`IdealServo`
    (phi_s'' = (u - phi_s') / tau); the joint is a free coordinate driven by the spring torque
    tau_i = k_i (phi_s,i - phi_i) + c_i (phi_s,i' - phi_i'). k_i is the linearised hydraulic
    joint stiffness beta (A1^2/V1 + A2^2/V2) f'(phi)^2 of the pose
    (:func:`tcpest.sim.hydraulics.joint_stiffness`) or ``[sim] joint_stiffness``; c_i gives the
    joint mode ``joint_damping_ratio`` about the locked inertia. The cheap stand-in for the
    hydraulics: lowers the first eigenfrequency to the pumping frequency as the cylinders do.
    State x_act = [phi_s (N), phi_s' (N)].
    """

    method = "rk4"

    def __init__(self, boom: Boom, servo_tau: float = 0.03, stiffness=None, damping_ratio: float = 0.0):
        self.n = boom.n_segments
        self.n_states = 2 * self.n
        self.tau = float(servo_tau)
        self.boom = boom
        self.k = None if stiffness is None else np.asarray(stiffness, float)
        self.zeta = damping_ratio
        self.c = np.zeros(self.n)
        self._names = [f"phi_s{i + 1}" for i in range(self.n)]

    def initial_state(self, model, q0, tau_static) -> np.ndarray:
        N = self.n
        phi = np.asarray(q0[:N], float)
        if self.k is None:
            try:
                from tcpest.sim.hydraulics import hydraulic_params_for, joint_stiffness
                ok = hydraulic_params_for(self.boom).n_joints == N
            except (ImportError, ConfigError):
                ok = False
            if not ok:
                raise ConfigError(f"{self.boom.source}: compliant actuators need [sim] "
                                  f"joint_stiffness (N m/rad, {N} values) or a [hydraulics] table "
                                  f"for {N} joints; add one or use --actuators ideal")
            self.k = np.asarray(joint_stiffness(self.boom, phi, tau=tau_static), float)
        if self.k.shape != (N,):
            raise ConfigError(f"{self.boom.source}: [sim] joint_stiffness has {self.k.size} "
                              f"values, the boom has {N} joints")
        M = model.mass_matrix(np.asarray(q0, float))
        inertia = np.diag(M)[:N]
        self.c = 2 * self.zeta * np.sqrt(self.k * inertia)
        self._maps = self.linear_maps(model.n_q)
        return np.concatenate([phi + np.asarray(tau_static) / self.k, np.zeros(N)])

    def linear_maps(self, n_q: int):
        """(A, B, T): x_a' = A x + B u and the joint torques T x, x = [q, qd, x_a]
        (k and c as set by :meth:`initial_state`)."""
        N = self.n
        I = np.eye(N)
        A = np.zeros((2 * N, 2 * n_q + 2 * N))
        A[:N, 2 * n_q + N:] = I
        A[N:, 2 * n_q + N:] = -I / self.tau
        B = np.zeros((2 * N, N))
        B[N:] = I / self.tau
        T = np.zeros((N, 2 * n_q + 2 * N))  # tau = k (phi_s - phi) + c (phi_s' - phi')
        T[:, :N] = -np.diag(self.k)
        T[:, n_q:n_q + N] = -np.diag(self.c)
        T[:, 2 * n_q:2 * n_q + N] = np.diag(self.k)
        T[:, 2 * n_q + N:] = np.diag(self.c)
        return A, B, T

    def joint_torque(self, x_act, q, qd):
        return self._maps[2] @ np.concatenate((q, qd, x_act))

    def derivatives(self, x_act, q, qd, u_cmd):
        A, B, T = self._maps
        x = np.concatenate((q, qd, x_act))
        return A @ x + B @ u_cmd, T @ x

    def energy(self, x_act, q=None) -> float:
        d = x_act[:self.n] - np.asarray(q, float)[:self.n]
        return float(0.5 * np.sum(self.k * d * d))

    def outputs(self, x_act, q, qd) -> dict[str, float]:
        return dict(zip(self._names, x_act[:self.n].tolist()))


#: actuator name -> "module:Class" (lazily imported)
ACTUATORS = {
    "ideal": "tcpest.sim.simulate:IdealServo",
    "compliant": "tcpest.sim.simulate:CompliantServo",
    "hydraulic": "tcpest.sim.hydraulics:HydraulicActuators",
}


def make_actuators(name: str, boom: Boom, params: SimParams):
    """Instantiate actuators by registry name."""
    if name not in ACTUATORS:
        raise UsageError(f"unknown actuators {name!r}; use one of {', '.join(ACTUATORS)}")
    mod_name, cls_name = ACTUATORS[name].split(":")
    try:
        cls = getattr(import_module(mod_name), cls_name)
    except (ImportError, AttributeError):
        raise UsageError(f"actuators {name!r} are not available in this build ({ACTUATORS[name]})") from None
    if cls is IdealServo:
        return IdealServo(boom, params.servo_tau)
    if cls is CompliantServo:
        return CompliantServo(boom, params.servo_tau, params.joint_stiffness,
                              params.joint_damping_ratio)
    return cls(boom)


def state_accelerations(model: BoomModel, act, q, qd, x_act, u, F_d=0.0, torques=True):
    """(qdd, d x_act/dt, joint torques) of the boom driven by actuators ``act`` with command u
    (prescribed joints: torques by inverse dynamics, None unless ``torques``)."""
    if getattr(act, "prescribed", False):
        qdd, tau = model._prescribed(q, qd, act.joint_accelerations(qd[:model.n], u), F_d, torques)
        return qdd, _EMPTY, tau
    dxa, tau = act.derivatives(x_act, q, qd, u)
    return model.accelerations_torque(q, qd, tau, F_d), dxa, tau


def _height_estimator(name: str, boom: Boom, fs: float):
    try:
        stream = import_module("tcpest.estimate.stream")
    except ImportError:
        raise UsageError("an estimator in the loop needs tcpest.estimate.stream, which this build "
                         "lacks; use the ideal measurement (no --estimator)") from None
    return stream.make_height_estimator(name, boom, fs)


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


def _rk4_substeps(model: BoomModel, q0, dt: float, joint_stiffness=None) -> int:
    phi = model.split(q0)[0]
    f_max = float(np.max(model.modes(phi)))
    if joint_stiffness is not None:
        f_max = max(f_max, float(np.max(model.modes(phi, joint_stiffness))))
    return max(1, math.ceil(dt * 2 * np.pi * f_max / 2.0))


@np.errstate(over="ignore", invalid="ignore")  # a diverging state is caught and reported below
def run_simulation(boom: Boom, phi, duration: float, *, control: str | ControlMode = "damping+pd",
                   estimator: str | None = None, seed: int = 0, actuators: str = "ideal",
                   params: SimParams | None = None, q0=None, qd0=None, method: str | None = None,
                   progress: Callable[[float], None] | None = None,
                   attrs: dict | None = None) -> SimOutput:
    """Simulate the boom held at pose phi (rad) for ``duration`` s; see the module docstring.

    q0/qd0 override the initial state (default: static equilibrium at phi, at rest).
    """
    params = check_sim_params(params) if params is not None else sim_params_for_boom(boom)
    sp = params.sensors
    try:
        duration = float(duration)
    except (TypeError, ValueError):
        raise UsageError(f"simulation duration must be a number, got {duration!r}") from None
    if not (math.isfinite(duration) and duration > 0):
        raise UsageError(f"simulation duration must be a positive finite number of seconds, "
                         f"got {duration:g}")
    model = BoomModel(boom, params)
    N, n_q = model.n, model.n_q
    phi = np.asarray(phi, dtype=float)
    if phi.shape != (N,):
        raise UsageError(f"pose has {phi.size} joint angles but the boom has {N} segments")
    mode = ControlMode.parse(control) if isinstance(control, str) else control
    dt = 1.0 / sp.fs
    n = int(round(duration * sp.fs)) + 1

    q = model.static_state(phi) if q0 is None else np.array(q0, dtype=float)
    qd = np.zeros(n_q) if qd0 is None else np.array(qd0, dtype=float)
    act = make_actuators(actuators, boom, params)
    prescribed = getattr(act, "prescribed", False)
    _, tau_static = model.static_equilibrium(q[:N])
    xa = np.asarray(act.initial_state(model, q, tau_static), dtype=float)
    n_a = xa.size
    geo = SensorGeometry(model)
    noise = SensorNoise(N + 1, N, sp, seed)
    # sign of dy_T/dphi_N at the pose: makes the PD feedback negative
    e_n = np.zeros(n_q)
    e_n[N - 1] = 1e-6
    pd_sign = (model.tcp(q + e_n)[1] - model.tcp(q - e_n)[1])
    ctrl = BoomController(N, phi, params.control, mode, sp.fs, pd_sign)
    est = _height_estimator(estimator, boom, sp.fs) if estimator else None
    dist = params.disturbance
    method = method or getattr(act, "method", "LSODA")
    substeps = 0
    # a fixed-step solver class with its own loop (hydraulics.Ros2) skips solve_ivp's setup
    integrate = getattr(method, "integrate", None)
    if method == "rk4":
        substeps = params.substeps or _rk4_substeps(model, q, dt, getattr(act, "k", None))

    # actuators linear in the state (ideal, compliant) under RK4: the fused right-hand side
    lin = getattr(act, "linear_maps", None)
    drive = (model.linear_drive(n_a, lin(n_q), prescribed) if lin is not None and method == "rk4"
             else None)

    if prescribed:
        def f_ivp(_t, x, u, F):
            qdd, dxa, _ = state_accelerations(model, act, x[:n_q], x[n_q:2 * n_q], x[2 * n_q:],
                                              u, F, False)
            return np.concatenate((x[n_q:2 * n_q], qdd, dxa))
    else:
        def f_ivp(_t, x, u, F):  # state_accelerations for torque actuators, fewer calls
            qd = x[n_q:2 * n_q]
            dxa, tau = act.derivatives(x[2 * n_q:], x[:n_q], qd, u)
            return np.concatenate((qd, model.accelerations_torque_qq(x[:2 * n_q], tau, F), dxa))

    def f_rk4(x, u, F, out):
        out[:] = f_ivp(0.0, x, u, F)

    rec_x = np.empty((n, 2 * n_q + n_a))  # [q, qd, x_act] per sample, split after the loop
    out = {k: np.empty((n, m)) for k, m in (("qdd", n_q), ("u", N), ("tau", N))}
    out["F"] = np.empty(n)
    meas = {k: np.empty((n, N + 1)) for k in ("f_xi", "f_zeta", "omega", "theta")}
    rec_qdd, rec_u, rec_tau, rec_F = out["qdd"], out["u"], out["tau"], out["F"]
    rec_f_xi, rec_f_zeta, rec_omega, rec_theta = (meas[k] for k in ("f_xi", "f_zeta", "omega",
                                                                      "theta"))
    strain_m = np.empty((n, N))
    pos = np.empty((n, 2))
    y_used = np.full(n, np.nan)
    extra_out: dict[str, np.ndarray] = {}
    u_prev = np.zeros(N)
    c_prev = None if drive is None else drive.input(u_prev)
    F_prev = float(pumping_force(-dt, dist))
    t0 = 0.0
    x = np.concatenate((q, qd, xa))
    for k in range(n):
        t = t0 + k * dt
        q, qd, xa = x[:n_q], x[n_q:2 * n_q], x[2 * n_q:]
        if drive is not None:
            qdd, tau, xd = drive.accelerations(x, c_prev, F_prev)
        else:
            qdd, _, tau = state_accelerations(model, act, q, qd, xa, u_prev, F_prev)
        fr = geo.frame(q, qd, qdd)
        f_xi, f_zeta, omega, strain = noise.apply(fr)
        y_meas = None
        if est is not None:
            y_meas = float(est.update(f_xi[:N], f_zeta[:N], omega[:N], f_xi[N], f_zeta[N]))
        elif mode in (ControlMode.DAMPING_PD, ControlMode.FIG15):
            y_meas = float(fr.position[-1, 1])
        u = ctrl.step(t, strain, q[:N], y_meas)
        F = float(pumping_force(t, dist))
        # record
        rec_x[k], rec_qdd[k], rec_u[k], rec_tau[k], rec_F[k] = x, qdd, u, tau, F
        rec_f_xi[k], rec_f_zeta[k], rec_omega[k], rec_theta[k] = f_xi, f_zeta, omega, fr.theta
        strain_m[k] = strain
        pos[k] = fr.position[-1]
        if y_meas is not None:
            y_used[k] = y_meas
        for name, val in act.outputs(xa, q, qd).items():
            col = extra_out.get(name)
            if col is None:
                col = extra_out[name] = np.full(n, np.nan)
            col[k] = val
        if progress is not None and k % 100 == 0:
            progress(t)
        if k == n - 1:
            break
        # integrate to t + dt
        if drive is not None:
            c_prev = drive.input(u)
            # the first stage is the evaluation above with the new command, if F_d is unchanged
            k1 = drive.with_input(xd, c_prev) if F == F_prev else None
            x = _rk4(drive.evaluate, x, (c_prev, F), dt / substeps, substeps, k1)
        elif method == "rk4":
            x = _rk4(f_rk4, x, (u, F), dt / substeps, substeps)
        elif integrate is not None:
            x = integrate(f_ivp, t, t + dt, x, (u, F))
        else:
            from scipy.integrate import solve_ivp
            sol = solve_ivp(f_ivp, (t, t + dt), x, method=method, rtol=params.rtol,
                            atol=params.atol, args=(u, F))
            if not sol.success:
                raise SimulationError(f"integration failed at t = {t:.3f} s: {sol.message}; "
                                      f"check the [sim] parameters or shorten the run")
            x = sol.y[:, -1]
        if not np.isfinite(x).all():
            _diverged(t + dt, estimator, mode)
        u_prev, F_prev = u, F
    if progress is not None:
        progress(duration)

    out["q"], out["qd"], out["xa"] = (np.ascontiguousarray(a)
                                      for a in np.split(rec_x, [n_q, 2 * n_q], axis=1))
    t_arr = t0 + dt * np.arange(n)
    for arr in (out["q"], out["qd"], out["qdd"], out["xa"], out["u"], meas["f_xi"],
                meas["f_zeta"], meas["omega"], strain_m, pos):
        bad = ~np.isfinite(arr.reshape(n, -1)).all(axis=1)
        if bad.any():
            _diverged(t_arr[np.argmax(bad)], estimator, mode)
    note = _range_note(out["q"][:, :N], phi, pos, t_arr, estimator)
    truth = {"true_y_tcp": pos[:, 1], "true_x_tcp": pos[:, 0]}
    for i in range(N):
        truth[f"true_theta{i + 1}"] = meas["theta"][:, i]
    truth["true_theta_tcp"] = meas["theta"][:, N]
    extra = {}
    for i in range(N):
        extra[f"phi{i + 1}"] = out["q"][:, i]
    for i in range(N):
        extra[f"strain{i + 1}"] = strain_m[:, i]
    for i in range(N):
        extra[f"u{i + 1}"] = out["u"][:, i]
    extra["F_d"] = out["F"]
    if est is not None or np.isfinite(y_used).any():
        extra["y_meas"] = y_used
    extra.update(extra_out)
    meta = LogMeta(source=f"<simulate {attrs.get('scenario', '') if attrs else ''}>".replace(" >", ">"),
                   format="sim", dt=dt, time_base="simulated, uniform",
                   attrs={"control": mode.value, "estimator": estimator or "ideal",
                          "actuators": actuators, "seed": seed, "duration": duration,
                          "pose_deg": [float(v) for v in np.degrees(phi)],
                          "integrator": (f"rk4 x{substeps}" if method == "rk4"
                                         else getattr(method, "__name__", str(method))),
                          **(attrs or {})})
    if note is not None:
        msg, info = note
        meta.warnings.append(msg)
        meta.attrs["out_of_range"] = info
        warnings.warn(msg, RuntimeWarning, stacklevel=2)
    log = SensorLog(t=t_arr, f_xi=meas["f_xi"][:, :N], f_zeta=meas["f_zeta"][:, :N],
                    omega=meas["omega"][:, :N], tcp_f_xi=meas["f_xi"][:, N],
                    tcp_f_zeta=meas["f_zeta"][:, N], tcp_omega=meas["omega"][:, N],
                    truth=truth, extra=extra, meta=meta)
    return SimOutput(log, model, t_arr, out["q"], out["qd"], out["qdd"], out["xa"], out["u"],
                     out["F"], out["tau"], substeps)


def _rk4(f, x, args, h, substeps, k1=None):
    """``substeps`` classical RK4 steps of size h of x' = f(x, *args, out) (args held);
    ``k1``: x' at x if already known."""
    K = np.empty((4, x.size))
    xs = np.empty(x.size)
    w = np.array([h / 6.0, h / 3.0, h / 3.0, h / 6.0])
    for i in range(substeps):
        if i == 0 and k1 is not None:
            K[0] = k1
        else:
            f(x, *args, K[0])
        np.multiply(K[0], 0.5 * h, out=xs)
        xs += x
        f(xs, *args, K[1])
        np.multiply(K[1], 0.5 * h, out=xs)
        xs += x
        f(xs, *args, K[2])
        np.multiply(K[2], h, out=xs)
        xs += x
        f(xs, *args, K[3])
        x = x + w @ K
    return x


def _diverged(t: float, estimator, mode):
    why = (f"the PD loop on the {estimator!r} height is unstable (paper section 4.1)"
           if estimator else "check the [sim] parameters (damping, gains, servo_tau) and fs")
    raise SimulationError(f"simulation diverged at t = {t:.2f} s (non-finite state, control "
                          f"{mode.value}); {why}")


def _range_note(phi_t, phi_d, pos, t, estimator):
    """(warning text, attrs dict) if the run left the plausible range of the held pose."""
    dev = np.degrees(np.abs(phi_t - phi_d))
    dist = np.hypot(pos[:, 0] - pos[0, 0], pos[:, 1] - pos[0, 1])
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
