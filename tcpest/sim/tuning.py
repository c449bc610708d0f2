"""Gain tuning of the damping (19) and PD (20)-(21) controllers on the linearised closed loop.

Used to choose the default gains (``python benchmarks/tune_control.py``,
docs/simulator.md#disturbance-control-tuning) and by the tests; the simulation itself runs the
sampled controller of :mod:`tcpest.sim.control`.

- :func:`closed_loop_matrix`: boom + actuators + damping [+ PD] linearised at the static
  equilibrium (continuous time, central differences);
- :func:`modal_damping`: frequencies and damping ratios of its oscillatory eigenvalues;
- :func:`ziegler_nichols_pd`: ultimate gain and period of a P loop on the last joint, ZN PD gains;
- :func:`periodic_response`: steady periodic TCP height under the periodic pumping force.
"""
from __future__ import annotations

import numpy as np

from tcpest.sim.actuators import state_accelerations
from tcpest.sim.control import pd_feedback_sign, per_joint
from tcpest.sim.params import ControlParams
from tcpest.sim.sensors import SensorGeometry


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
    N, n_q = model.n, model.n_q
    phi = np.asarray(phi, float)
    q0 = model.static_state(phi)
    _, tau0 = model.static_equilibrium(phi)
    xa0 = np.asarray(actuators.initial_state(model, q0, tau0), float)
    n_a = xa0.size
    k1 = per_joint(params.k1, N, "k1")
    k2 = per_joint(params.k2, N, "k2")
    kp = params.k_p if k_p is None else k_p
    kd = params.k_d if k_d is None else k_d
    ws, wh, TR = params.omega_hp_strain, params.omega_hp, params.T_R
    geo = SensorGeometry(model)
    sign = pd_feedback_sign(model, q0)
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
