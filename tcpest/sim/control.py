"""Active damping, eq. (19), and PD control of the TCP height, eq. (20)-(21), sampled.

Both run at the sensor rate fs with zero-order hold; continuous filters are discretised with the
bilinear (Tustin) transform. The command u (N,) is the desired joint angular velocity in rad/s.

- Damping, eq. (19): u_i = k1_i HP_i(kappa_i) - k2_i (phi_i - phi_i^d), kappa_i the strain-gauge
  signal (root curvature of beam i in 1/m; beam 1 at its support x_m), HP_i = s / (s + w_s).
  k1 > 0 dissipates: the root curvature is proportional to minus the joint torque.
- A pose trajectory (``trajectory(t) -> (phi_d, d phi_d/dt)``, e.g.
  :class:`tcpest.sim.scenarios.PoseTrajectory`): its rate is fed forward in every mode and the
  damping's position term follows phi_d(t).
- PD, eq. (20)-(21), on the last joint: u_T = -sgn(dy_T/dphi_N) R_PD(s) G_HP(s) y_meas, with
  R_PD = k_P + k_D s / (1 + s T_R) and G_HP = s / (s + w_HP); the sign makes the feedback
  negative whatever the orientation of the last segment.
"""
from __future__ import annotations

from enum import Enum

import numpy as np

from tcpest.errors import UsageError
from tcpest.sim.params import ControlParams


class ControlMode(str, Enum):
    """Closed control choices of ``tcpest simulate --control``."""

    NONE = "none"
    DAMPING = "damping"
    DAMPING_PD = "damping+pd"
    FIG15 = "fig15"  # none, damping from t_damping, + PD from t_pd (paper Fig. 15)

    @classmethod
    def parse(cls, text: str) -> ControlMode:
        try:
            return cls(text)
        except ValueError:
            raise UsageError(f"unknown control mode {text!r}; use one of "
                             f"{', '.join(m.value for m in cls)}") from None


class TustinFilter:
    """First-order filter (b0 s + b1) / (a0 s + a1) in Tustin form, vectorised over channels."""

    def __init__(self, b0, b1, a0, a1, dt, n=1):
        k = 2.0 / dt
        den = a0 * k + a1
        self.nb0, self.nb1 = (b0 * k + b1) / den, (b1 - b0 * k) / den
        self.na1 = (a1 - a0 * k) / den
        self.x_prev = None
        self.y = np.zeros(n)

    def reset(self, x0, y0=0.0):
        self.x_prev = np.array(x0, dtype=float, copy=True)
        self.y = np.broadcast_to(np.asarray(y0, float), self.x_prev.shape).copy()

    def step(self, x):
        x = np.asarray(x, dtype=float)
        if self.x_prev is None:
            self.reset(x)
        self.y = self.nb0 * x + self.nb1 * self.x_prev - self.na1 * self.y
        self.x_prev = x.copy()
        return self.y


def highpass(omega, dt, n=1) -> TustinFilter:
    """s / (s + omega), output 0 for a constant input from the start."""
    return TustinFilter(1.0, 0.0, 1.0, omega, dt, n)


def per_joint(val, n, name) -> np.ndarray:
    """A control gain (scalar or one value per joint) as an (n,) array; UsageError otherwise."""
    arr = (np.broadcast_to(np.asarray(val, dtype=float), (n,)) if np.ndim(val) == 0
           else np.asarray(val, float))
    if arr.shape != (n,):
        raise UsageError(f"control parameter {name} has {arr.size} entries, the boom has {n} joints")
    return arr.copy()


def pd_feedback_sign(model, q, eps: float = 1e-6) -> float:
    """sgn(dy_T/dphi_N) at the state q (central difference of the TCP height, ``model.tcp``):
    the sign in eq. (20) that makes the PD feedback negative (+1 where the slope is 0)."""
    e_n = np.zeros(model.n_q)
    e_n[model.n - 1] = eps
    return float(np.sign(model.tcp(q + e_n)[1] - model.tcp(q - e_n)[1]) or 1.0)


class BoomController:
    """Damping (19) on every joint and PD (20)-(21) on the last one, with the mode timeline."""

    def __init__(self, n: int, phi_d, params: ControlParams, mode: ControlMode, fs: float,
                 pd_sign: float = 1.0, trajectory=None):
        self.n, self.params, self.mode, self.dt = n, params, ControlMode(mode), 1.0 / fs
        self.phi_d = np.asarray(phi_d, dtype=float).copy()
        self.trajectory = trajectory  # t -> (phi_d, d phi_d/dt), None: phi_d held
        self.k1 = per_joint(params.k1, n, "k1")
        self.k2 = per_joint(params.k2, n, "k2")
        self.pd_sign = float(np.sign(pd_sign) or 1.0)
        self.hp_strain = highpass(params.omega_hp_strain, self.dt, n)
        self.hp_y = highpass(params.omega_hp, self.dt)
        # k_D s / (1 + s T_R)
        self.deriv = TustinFilter(params.k_d, 0.0, params.T_R, 1.0, self.dt)

    def active(self, t: float) -> tuple[bool, bool]:
        """(damping on, PD on) at time t."""
        m, p = self.mode, self.params
        if m is ControlMode.NONE:
            return False, False
        if m is ControlMode.DAMPING:
            return True, False
        if m is ControlMode.DAMPING_PD:
            return True, True
        return t >= p.t_damping, t >= p.t_pd

    def step(self, t: float, strain, phi, y_meas: float | None) -> np.ndarray:
        """Command u (N,) in rad/s at sample time t (filters run in every mode)."""
        hp = self.hp_strain.step(strain)
        damp_on, pd_on = self.active(t)
        u = np.zeros(self.n)
        if self.trajectory is not None:
            self.phi_d, rate = self.trajectory(t)
            u += rate
        if damp_on:
            u += self.k1 * hp - self.k2 * (np.asarray(phi) - self.phi_d)
        if y_meas is not None:
            e = self.hp_y.step([y_meas])
            ud = self.deriv.step(e)
            if pd_on:
                u[-1] -= self.pd_sign * float(self.params.k_p * e[0] + ud[0])
        return u
