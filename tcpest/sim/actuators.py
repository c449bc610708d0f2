"""Joint actuators of the simulated boom: the controller's joint-velocity command u (rad/s) in,
joint torques (or prescribed joint accelerations) out.

- ``ideal`` (:class:`IdealServo`): the paper's servo-compensation assumption (section 3), joints
  prescribed by a first-order velocity servo;
- ``compliant`` (:class:`CompliantServo`): the same servo in series with the oil-column joint
  stiffness (eq. 16 linearised);
- ``hydraulic`` (:class:`tcpest.sim.hydraulics.HydraulicActuators`): cylinders, valves and servo
  compensation, eq. (11)-(18).

:data:`ACTUATORS` maps each name to its factory ``(boom, SimParams) -> actuators``;
:func:`state_accelerations` gives the boom's accelerations, eq. (15), under any of them.
"""
from __future__ import annotations

from typing import Callable, Protocol

import numpy as np

from tcpest.boom import Boom
from tcpest.errors import ConfigError, UsageError
from tcpest.sim.hydraulics import HydraulicActuators, joint_stiffness
from tcpest.sim.mechanics import BoomModel
from tcpest.sim.params import SimParams

_EMPTY = np.zeros(0)


class Actuators(Protocol):
    """Joint actuators: the commanded joint velocities u_cmd (N,) in rad/s -> joint torques."""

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

    @classmethod
    def for_simulation(cls, boom: Boom, params: SimParams) -> IdealServo:
        return cls(boom, params.servo_tau)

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
    tau_i = k_i (phi_s,i - phi_i) + c_i (phi_s,i' - phi_i'). k_i is ``[sim] joint_stiffness`` or
    the linearised hydraulic joint stiffness beta (A1^2/V1 + A2^2/V2) f'(phi)^2 of the pose
    (:meth:`stiffness_at`); c_i gives the joint mode ``joint_damping_ratio`` about the locked
    inertia. The cheap stand-in for the hydraulics: lowers the first eigenfrequency to the
    pumping frequency as the cylinders do. State x_act = [phi_s (N), phi_s' (N)].
    """

    method = "rk4"

    def __init__(self, boom: Boom, servo_tau: float = 0.03, stiffness=None,
                 damping_ratio: float = 0.0):
        self.n = boom.n_segments
        self.n_states = 2 * self.n
        self.tau = float(servo_tau)
        self.boom = boom
        self.k = None if stiffness is None else np.asarray(stiffness, float)
        self.zeta = damping_ratio
        self.c = np.zeros(self.n)
        self._names = [f"phi_s{i + 1}" for i in range(self.n)]

    @classmethod
    def for_simulation(cls, boom: Boom, params: SimParams) -> CompliantServo:
        return cls(boom, params.servo_tau, params.joint_stiffness, params.joint_damping_ratio)

    def stiffness_at(self, phi, tau_static) -> np.ndarray:
        """Joint stiffness k_i (N m/rad, (N,)) at the pose phi (rad) holding the static torques
        ``tau_static`` (N m): the given stiffness, else the oil columns of ``[hydraulics]``
        (:func:`tcpest.sim.hydraulics.joint_stiffness`)."""
        N = self.n
        if self.k is not None:
            k = self.k
        else:
            if "hydraulics" not in self.boom.tables and N != 4:
                raise ConfigError(f"{self.boom.source}: compliant actuators need [sim] "
                                  f"joint_stiffness (N m/rad, {N} values) or a [hydraulics] table "
                                  f"for {N} joints; add one or use --actuators ideal")
            k = np.asarray(joint_stiffness(self.boom, phi, tau=tau_static), float)
        if k.shape != (N,):
            raise ConfigError(f"{self.boom.source}: [sim] joint_stiffness has {k.size} "
                              f"values, the boom has {N} joints")
        return k

    def initial_state(self, model, q0, tau_static) -> np.ndarray:
        N = self.n
        phi = np.asarray(q0[:N], float)
        self.k = self.stiffness_at(phi, tau_static)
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

    def derivatives(self, x_act, q, qd, u_cmd):
        A, B, T = self._maps
        x = np.concatenate((q, qd, x_act))
        return A @ x + B @ u_cmd, T @ x

    def energy(self, x_act, q=None) -> float:
        d = x_act[:self.n] - np.asarray(q, float)[:self.n]
        return float(0.5 * np.sum(self.k * d * d))

    def outputs(self, x_act, q, qd) -> dict[str, float]:
        return dict(zip(self._names, x_act[:self.n].tolist()))


#: actuator name -> factory (boom, SimParams) -> actuators
ACTUATORS: dict[str, Callable[[Boom, SimParams], Actuators]] = {
    "ideal": IdealServo.for_simulation,
    "compliant": CompliantServo.for_simulation,
    "hydraulic": HydraulicActuators.for_simulation,
}


def make_actuators(name: str, boom: Boom, params: SimParams) -> Actuators:
    """The actuators ``name`` of :data:`ACTUATORS` for one simulation run."""
    if name not in ACTUATORS:
        raise UsageError(f"unknown actuators {name!r}; use one of {', '.join(ACTUATORS)}")
    return ACTUATORS[name](boom, params)


def joint_stiffness_of(actuators: str, boom: Boom, params: SimParams, phi,
                       tau_static) -> np.ndarray:
    """Joint stiffness k_i (N m/rad) the actuators ``actuators`` give the joints at the pose phi
    (rad) under the static torques ``tau_static``: the oil columns for ``hydraulic`` (eq. 16
    linearised), the compliant servo's choice otherwise (``[sim] joint_stiffness`` or the oil
    columns, :meth:`CompliantServo.stiffness_at`)."""
    if actuators == "hydraulic":
        return np.asarray(joint_stiffness(boom, phi, tau=tau_static), float)
    return CompliantServo.for_simulation(boom, params).stiffness_at(phi, tau_static)


def state_accelerations(model: BoomModel, act, q, qd, x_act, u, F_d=0.0, torques=True):
    """(qdd, d x_act/dt, joint torques) of the boom, eq. (15), driven by actuators ``act`` with
    command u (prescribed joints: torques by inverse dynamics, None unless ``torques``)."""
    if getattr(act, "prescribed", False):
        qdd, tau = model._prescribed(q, qd, act.joint_accelerations(qd[:model.n], u), F_d, torques)
        return qdd, _EMPTY, tau
    dxa, tau = act.derivatives(x_act, q, qd, u)
    return model.accelerations_torque(q, qd, tau, F_d), dxa, tau
