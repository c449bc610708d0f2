"""Discrete Luenberger observer with gyro bias, eq. (27), and its error dynamics, eq. (29).

State x_k = (theta_hat_k, b_hat_k), inputs u_k = (omega_k, theta_a_k):

    x_{k+1} = A x_k + B u_k,  A = [[1 + k_theta, -T_a], [k_b, 1]],  B = [[T_a, -k_theta], [0, -k_b]]

exactly (27a)/(27b). The estimate reported at sample k is theta_hat_k (it uses inputs up to
k - 1). Initial state theta_hat_0 = theta_a,0, b_hat_0 = 0, which is the steady state of the
observer for the constant past inputs omega = 0, theta_a = theta_a,0; the filter is therefore
run with lfilter (see :class:`ObserverSystem`), never as a per-sample Python loop.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import signal

from tcpest.errors import EstimatorError
from tcpest.estimate.filters import MisoStepper, miso_lfilter
from tcpest.estimate.kinematics import rigid_body_tcp
from tcpest.estimate.params import ObserverParams, observer_params_of, resolve, to_jsonable
from tcpest.estimate.result import PipelineResult, run_piecewise
from tcpest.estimate.inclination import accel_inclination


def observer_matrices(dt: float, k_theta: float, k_b: float):
    """(A, B, C) of eq. (27); C stacks the outputs theta_hat and b_hat."""
    A = np.array([[1.0 + k_theta, -dt], [k_b, 1.0]])
    B = np.array([[dt, -k_theta], [0.0, -k_b]])
    return A, B, np.eye(2)


def error_dynamics(dt: float, k_theta: float, k_b: float):
    """Eigenvalues of Phi_e (eq. 29) and the equivalent continuous poles log(z)/T_a (1/s)."""
    phi_e = observer_matrices(dt, k_theta, k_b)[0]
    eig = np.linalg.eigvals(phi_e)
    eig = eig[np.argsort(-np.abs(eig))]
    return eig, np.log(eig.astype(complex)) / dt


def check_stable(dt: float, k_theta: float, k_b: float, what: str = "observer") -> np.ndarray:
    """Raise EstimatorError unless all eigenvalues of Phi_e lie inside the unit circle."""
    eig, _ = error_dynamics(dt, k_theta, k_b)
    if not np.all(np.abs(eig) < 1.0):
        raise EstimatorError(
            f"{what}: gains k_theta = {k_theta:g}, k_b = {k_b:g} at T_a = {dt:g} s give unstable "
            f"error dynamics (eq. 29, |eigenvalues| = {', '.join(f'{abs(z):.6g}' for z in eig)}); "
            "use -2 < k_theta < 0 and a small k_b > 0, e.g. the paper's -5e-3 and 1e-4")
    return eig


def observer_coefficients(dt: float, k_theta: float, k_b: float):
    """Transfer functions of eq. (27) in z^-1, closed form (adj(zI - A) B / det(zI - A)).

    Returns (a, theta_nums, bias_nums); nums = [from omega, from theta_a].
    """
    a = np.array([1.0, -(2.0 + k_theta), 1.0 + k_theta + dt * k_b])
    theta_nums = [np.array([0.0, dt, -dt]), np.array([0.0, -k_theta, k_theta + dt * k_b])]
    bias_nums = [np.array([0.0, 0.0, k_b * dt]), np.array([0.0, -k_b, k_b])]
    return a, theta_nums, bias_nums


@dataclass(frozen=True)
class ObserverSystem:
    """Eq. (27) for one segment, in the form used by the batch and the streaming estimator.

    Inputs are taken relative to ``theta_a,0`` (the observer is linear with unit DC gain from
    theta_a, so theta_hat = theta_a,0 + observer(theta_a - theta_a,0) and the initial state
    becomes zero). Normally the modal form of Phi_e (two first-order recursions q <- lam q + G u,
    possibly complex; x = V q), which keeps the round-off of the slow poles near z = 1 at the
    1e-15 level; for (nearly) repeated eigenvalues the closed-form transfer functions.
    """

    dt: float
    k_theta: float
    k_b: float
    lam: np.ndarray | None  # (2,) eigenvalues of Phi_e (real or complex pair)
    V: np.ndarray | None  # (2, 2) eigenvectors, first row scaled to 1
    G: np.ndarray | None  # (2, 2) V^-1 B

    @classmethod
    def build(cls, dt: float, k_theta: float, k_b: float, what: str = "observer") -> ObserverSystem:
        check_stable(dt, k_theta, k_b, what)
        A, B, _ = observer_matrices(dt, k_theta, k_b)
        mu, V = np.linalg.eig(A - np.eye(2))
        if np.linalg.cond(V) > 1e6:  # (nearly) defective: use the transfer functions
            return cls(dt, k_theta, k_b, None, None, None)
        if np.all(np.isreal(mu)):  # two real modes: real arithmetic (4x faster than complex)
            mu, V = mu.real, V.real
        V = V / V[0]  # eigenvectors (T, k_theta - mu) scaled so that theta_hat = q_0 + q_1
        return cls(dt, k_theta, k_b, 1.0 + mu, V, np.linalg.solve(V, B.astype(V.dtype)))

    def run(self, theta_a, omega_g):
        """(theta_hat, b_hat) for inputs of shape (n,), vectorised with lfilter."""
        ref = theta_a[0]
        d = theta_a - ref
        if self.lam is None:
            a, th_nums, b_nums = observer_coefficients(self.dt, self.k_theta, self.k_b)
            zi = [np.zeros(2), np.zeros(2)]
            return (ref + miso_lfilter(th_nums, a, [omega_g, d], zi),
                    miso_lfilter(b_nums, a, [omega_g, d], zi))
        G, V, lam = self.G, self.V, self.lam
        tmp = np.multiply(d, G[0, 1])
        u = np.multiply(omega_g, G[0, 0])
        u += tmp
        q0 = signal.lfilter([0.0, 1.0], [1.0, -lam[0]], u)
        u = np.multiply(omega_g, G[1, 0], out=u)
        u += np.multiply(d, G[1, 1], out=tmp)
        q1 = signal.lfilter([0.0, 1.0], [1.0, -lam[1]], u)
        theta = q0 + q1  # V[0] = (1, 1)
        b = np.multiply(q0, V[1, 0], out=q0)
        b += np.multiply(q1, V[1, 1], out=q1)
        if np.iscomplexobj(theta):
            theta, b = theta.real, b.real
        theta += ref
        return theta, b

    def stepper(self, theta_a0: float) -> ObserverStepper:
        """Per-sample version of :meth:`run` with the same coefficients (for stream.py)."""
        return ObserverStepper(self, float(theta_a0))


class ObserverStepper:
    """One sample of :meth:`ObserverSystem.run`: step(theta_a_k, omega_k) -> (theta_hat_k, b_hat_k)."""

    def __init__(self, sys: ObserverSystem, ref: float):
        self.sys, self.ref = sys, ref
        if sys.lam is None:
            a, th_nums, b_nums = observer_coefficients(sys.dt, sys.k_theta, sys.k_b)
            self._th = MisoStepper(th_nums, a, np.zeros(2))
            self._b = MisoStepper(b_nums, a, np.zeros(2))
        else:
            self.q = np.zeros(2, dtype=sys.lam.dtype)

    def step(self, theta_a: float, omega: float):
        d = theta_a - self.ref
        s = self.sys
        if s.lam is None:
            return self.ref + self._th.step(omega, d), self._b.step(omega, d)
        q0, q1 = self.q
        x0 = q0 + q1  # V[0] = (1, 1)
        x1 = s.V[1, 0] * q0 + s.V[1, 1] * q1
        self.q = np.array([s.G[0, 0] * omega + s.G[0, 1] * d + s.lam[0] * q0,
                           s.G[1, 0] * omega + s.G[1, 1] * d + s.lam[1] * q1])
        return self.ref + x0.real, x1.real


def luenberger_observer(theta_a, omega_g, dt: float, k_theta: float = -5e-3, k_b: float = 1e-4):
    """Discrete Luenberger observer with gyro bias, eq. (27), vectorised with lfilter.

    theta_a: accelerometer inclination (n,) in rad; omega_g: gyro rate (n,) in rad/s; dt: T_a
    in s. theta_hat_0 = theta_a[0], b_hat_0 = 0. Returns (theta_hat, b_hat) (rad, rad/s).
    """
    theta_a = np.asarray(theta_a, float)
    omega_g = np.asarray(omega_g, float)
    if theta_a.shape != omega_g.shape or theta_a.ndim != 1:
        raise ValueError(f"theta_a {theta_a.shape} and omega_g {omega_g.shape} must be equal (n,)")
    sys = ObserverSystem.build(dt, k_theta, k_b)
    if theta_a.shape[0] == 0:
        return theta_a.copy(), theta_a.copy()
    return sys.run(theta_a, omega_g)


def observe_segments(theta_a, omega, dt: float, p: ObserverParams):
    """Observer (27) on every column of theta_a/omega (n, N) with per-segment gains."""
    n, N = theta_a.shape
    theta_a_rows, omega_rows = np.ascontiguousarray(theta_a.T), np.ascontiguousarray(omega.T)
    theta_hat = np.empty((N, n))
    b_hat = np.empty((N, n))
    for i, (kt, kb) in enumerate(p.gains(N)):
        check_stable(dt, kt, kb, f"observer segment {i + 1}")
        theta_hat[i], b_hat[i] = luenberger_observer(theta_a_rows[i], omega_rows[i], dt, kt, kb)
    return theta_hat.T, b_hat.T  # (n, N) views


def observer_info(dt: float, p: ObserverParams, n_segments: int) -> dict:
    """Parameters and eq. (29) error dynamics per segment, JSON-serialisable."""
    segs = []
    for i, (kt, kb) in enumerate(p.gains(n_segments)):
        eig, poles = error_dynamics(dt, kt, kb)
        segs.append({"segment": i + 1, "k_theta": kt, "k_b": kb,
                     "eigenvalues": [[float(z.real), float(z.imag)] for z in eig],
                     "poles_continuous": [[float(s.real), float(s.imag)] for s in poles],
                     "time_constants_s": [float(-1.0 / s.real) for s in poles]})
    return {"T_a": dt, "error_dynamics": segs}


def _observer_piece(log, boom, p):
    theta_a = accel_inclination(log.f_xi, log.f_zeta)
    theta_hat, b_hat = observe_segments(theta_a, log.omega, log.dt, p)
    x, y = rigid_body_tcp(theta_hat, boom.segment_lengths, boom.base_height)
    channels = {f"bias{i + 1}": b_hat[:, i] for i in range(log.n_segments)}
    info = {"parameters": to_jsonable(p), **observer_info(log.dt, p, log.n_segments)}
    return PipelineResult(name="observer", t=log.t, y_tcp=y, x_tcp=x, theta=theta_hat,
                          channels=channels, info=info)


def run_observer(log, boom, params=None) -> PipelineResult:
    """Pipeline ``observer``: eq. (27) per segment, then the rigid-body kinematics (22)."""
    boom.check_segments(log.n_segments, log.meta.source)
    p = observer_params_of(resolve("observer", params))
    for i, (kt, kb) in enumerate(p.gains(log.n_segments)):
        check_stable(log.dt, kt, kb, f"observer segment {i + 1}")
    return run_piecewise(log, _observer_piece, boom, p)
