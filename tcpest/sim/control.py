"""Active damping, eq. (19), and PD control of the TCP height, eq. (20)-(21), sampled.

Both run at the sensor rate fs with zero-order hold; continuous filters are discretised with the
bilinear (Tustin) transform. The command u (N,) is the desired joint angular velocity in rad/s.

- Damping, eq. (19): u_i = k1_i HP_i(kappa_i) - k2_i (phi_i - phi_i^d), kappa_i the strain-gauge
  signal (root curvature of beam i in 1/m; beam 1 at its support x_m), HP_i = s / (s + w_s).
  k1 > 0 dissipates: the root curvature is proportional to minus the joint torque.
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


def _per_joint(val, n, name):
    arr = np.broadcast_to(np.asarray(val, dtype=float), (n,)) if np.ndim(val) == 0 else np.asarray(val, float)
    if arr.shape != (n,):
        raise UsageError(f"control parameter {name} has {arr.size} entries, the boom has {n} joints")
    return arr.copy()


class BoomController:
    """Damping (19) on every joint and PD (20)-(21) on the last one, with the mode timeline."""

    def __init__(self, n: int, phi_d, params: ControlParams, mode: ControlMode, fs: float,
                 pd_sign: float = 1.0):
        self.n, self.params, self.mode, self.dt = n, params, ControlMode(mode), 1.0 / fs
        self.phi_d = np.asarray(phi_d, dtype=float).copy()
        self.k1 = _per_joint(params.k1, n, "k1")
        self.k2 = _per_joint(params.k2, n, "k2")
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
        if damp_on:
            u += self.k1 * hp - self.k2 * (np.asarray(phi) - self.phi_d)
        if y_meas is not None:
            e = self.hp_y.step([y_meas])
            ud = self.deriv.step(e)
            if pd_on:
                u[-1] -= self.pd_sign * float(self.params.k_p * e[0] + ud[0])
        return u


def closed_loop_matrix(model, phi, params: ControlParams, actuators, *, damping: bool = True,
                       pd: bool = False, k_p: float | None = None, k_d: float | None = None,
                       eps: float = 1e-6, io: bool = False):
    """Continuous-time linearisation of boom + actuators + damping (19) [+ PD (20)-(21)].

    State X = [q, qd, x_act, xi_strain (N), xi_y, eta]: HP(kappa) = kappa - w_s xi_strain with
    xi' = kappa - w_s xi; e = y_T - w_HP xi_y; eta' = (e - eta) / T_R (PD derivative state,
    k_D s/(1 + s T_R) e = k_D (e - eta) / T_R). Central differences at the static equilibrium.
    Used to tune the gains; the simulation itself runs the sampled controller. Returns A, or
    with io=True (A, b, c): b the input column of F_d (N), c the row of y_T.
    """
    from tcpest.sim.sensors import SensorGeometry
    from tcpest.sim.simulate import state_accelerations
    N, n_q = model.n, model.n_q
    phi = np.asarray(phi, float)
    q0 = model.static_state(phi)
    _, tau0 = model.static_equilibrium(phi)
    xa0 = np.asarray(actuators.initial_state(model, q0, tau0), float)
    n_a = xa0.size
    k1 = _per_joint(params.k1, N, "k1")
    k2 = _per_joint(params.k2, N, "k2")
    kp = params.k_p if k_p is None else k_p
    kd = params.k_d if k_d is None else k_d
    ws, wh, TR = params.omega_hp_strain, params.omega_hp, params.T_R
    geo = SensorGeometry(model)
    e_n = np.zeros(n_q)
    e_n[N - 1] = 1e-6
    sign = np.sign(model.tcp(q0 + e_n)[1] - model.tcp(q0 - e_n)[1]) or 1.0
    o = 2 * n_q + n_a

    def rhs(X, F=0.0):
        q, qd, xa = X[:n_q], X[n_q:2 * n_q], X[2 * n_q:o]
        xs, xy, eta = X[o:o + N], X[o + N], X[o + N + 1]
        kappa = geo.strain_map @ q
        y = model.tcp(q)[1]
        u = np.zeros(N)
        if damping:
            u += k1 * (kappa - ws * xs) - k2 * (q[:N] - phi)
        e = y - wh * xy
        if pd:
            u[-1] -= sign * (kp * e + kd * (e - eta) / TR)
        qdd, dxa, _ = state_accelerations(model, actuators, q, qd, xa, u, F)
        return np.concatenate([qd, qdd, dxa, kappa - ws * xs, [y - wh * xy, (e - eta) / TR]])

    kappa0 = geo.strain_map @ q0
    y0 = model.tcp(q0)[1]
    X0 = np.concatenate([q0, np.zeros(n_q), xa0, kappa0 / ws, [y0 / wh, 0.0]])
    n_x = X0.size
    A = np.empty((n_x, n_x))
    for j in range(n_x):
        d = np.zeros(n_x)
        d[j] = eps * max(1.0, abs(X0[j]))
        A[:, j] = (rhs(X0 + d) - rhs(X0 - d)) / (2 * d[j])
    if not io:
        return A
    b = (rhs(X0, 1.0) - rhs(X0, -1.0)) / 2.0
    c = np.zeros(n_x)
    for j in range(n_q):
        d = np.zeros(n_q)
        d[j] = eps
        c[j] = (model.tcp(q0 + d)[1] - model.tcp(q0 - d)[1]) / (2 * eps)
    return A, b, c


def modal_damping(A, f_min: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    """(frequencies Hz, damping ratios) of the oscillatory eigenvalues of A above f_min, sorted."""
    lam = np.linalg.eigvals(A)
    lam = lam[lam.imag > 2 * np.pi * f_min]
    order = np.argsort(np.abs(lam))
    lam = lam[order]
    return np.abs(lam) / (2 * np.pi), -lam.real / np.abs(lam)


def ziegler_nichols_pd(model, phi, params: ControlParams, actuators,
                       k_max: float = 100.0) -> dict:
    """Ziegler-Nichols PD gains for eq. (20) on the linearised loop with damping (19) active.

    Ultimate gain k_u: the smallest P gain (k_D = 0) at which an eigenvalue of the closed loop
    crosses the imaginary axis (bisection); ultimate period T_u = 2 pi / Im(lambda) there. ZN PD
    rule: k_P = 0.8 k_u, k_D = k_P T_u / 8. Structural zero eigenvalues (|lambda| < 1e-6 1/s,
    e.g. one per joint of hydraulic actuators with the valve shut: the piston position is an
    integrator of the flow) do not decide stability and are ignored.
    """
    def max_re(k):
        A = closed_loop_matrix(model, phi, params, actuators, pd=True, k_p=k, k_d=0.0)
        lam = np.linalg.eigvals(A)
        lam = lam[np.abs(lam) >= 1e-6]
        i = int(np.argmax(lam.real))
        return lam[i].real, abs(lam[i].imag)

    lo, hi = 0.0, 1.0
    while max_re(hi)[0] < 0:
        lo, hi = hi, 2 * hi
        if hi > k_max:
            raise RuntimeError("no ultimate gain below k_max: the P loop stays stable")
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if max_re(mid)[0] < 0:
            lo = mid
        else:
            hi = mid
    k_u = 0.5 * (lo + hi)
    w_u = max_re(hi)[1]
    T_u = 2 * np.pi / w_u
    k_p = 0.8 * k_u
    return {"k_u": k_u, "T_u": T_u, "k_p": k_p, "k_d": k_p * T_u / 8.0}


def periodic_response(A, b, c, force, fs: float) -> np.ndarray:
    """Steady periodic output y(t) - mean of dx/dt = A x + b F(t), y = c x, over one period of
    the sampled periodic force ``force`` (harmonic superposition; the loop must be stable)."""
    force = np.asarray(force, float)
    n = force.size
    Fk = np.fft.rfft(force)
    w = 2 * np.pi * np.fft.rfftfreq(n, 1.0 / fs)
    I = np.eye(A.shape[0])
    H = np.array([0.0] + [c @ np.linalg.solve(1j * wk * I - A, b) for wk in w[1:]])
    return np.fft.irfft(H * Fk, n)
