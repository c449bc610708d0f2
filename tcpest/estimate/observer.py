"""Discrete Luenberger observer with gyro bias, eq. (27), and its error dynamics, eq. (29).

State x_k = (theta_hat_k, b_hat_k), inputs u_k = (omega_k, theta_a_k), T_a = 1/fs:

    x_{k+1} = A x_k + B u_k,  A = [[1 + k_theta, -T_a], [k_b, 1]],  B = [[T_a, -k_theta], [0, -k_b]]

exactly (27a)/(27b). The estimate reported at sample k is theta_hat_k (it uses inputs up to
k - 1). The gains are validated where the observer is built (:meth:`ObserverSystem.build`,
:func:`check_gains`): once, for the log's sample rate.

Start (batch pipelines, ``start = "fit"``): b_hat_0 = the gyro bias fitted over the first 30 s
(:func:`tcpest.estimate.gyro_bias.fit_gyro_bias`, eq. 26 integrated) and theta_hat_0 = the median
over the observer's fast time constant (eq. 29) of the accelerometer inclinations carried back
to t = 0 with the bias-corrected gyro, theta_a,k - T_a sum_{j<k} (omega_j - b_hat_0)
(:func:`start_inclination`), so neither the slow bias mode (48 s with the paper's gains) nor a
spiked or moving first sample starts a transient. ``start = "robust"``: the same with
b_hat_0 = 0 (the rule of the previous release); ``start = "first"`` (the causal streaming
estimator): b_hat_0 = 0, theta_hat_0 = theta_a,0. The observer is linear with unit DC gain from
theta_a, so it runs on theta_a - theta_hat_0 and omega - b_hat_0 from a zero state with lfilter
(see :class:`ObserverSystem`), never as a per-sample Python loop.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
from scipy import signal

from tcpest.errors import ConfigError
from tcpest.estimate.filters import MisoStepper, miso_lfilter, start_info
from tcpest.estimate.gyro_bias import fit_gyro_bias
from tcpest.estimate.inclination import accel_inclination
from tcpest.estimate.kinematics import StreamingEstimator, boom_tcp
from tcpest.estimate.result import Pipeline, PipelineResult, run_piecewise, to_jsonable
from tcpest.tomlfile import setting

Gain = float | tuple[float, ...]
#: the observer gains of eq. (27), in [observer] and in the observer stage of cf and cf3
GAIN_KEYS = ("k_theta", "k_b")
#: how filters and observers start (docs/estimators.md#gaps-and-start-up): "fit" (batch: the
#: observers' gyro bias fitted over the first seconds, theta and the filters from the first
#: seconds), "robust" (the same with the gyro bias started at 0) or "first" (in the steady state
#: of the first sample, as the causal streaming estimators)
START_RULES = ("fit", "robust", "first")


@dataclass(frozen=True)
class ObserverParams:
    """Gains of the discrete Luenberger observer, eq. (27); scalar or one per segment."""

    # 1, feedback of (theta_hat - theta_a); k_b in 1/s as printed in the paper
    k_theta: Gain = setting(-5e-3, shape="either", tune=(-0.5, -1e-4))
    k_b: Gain = setting(1e-4, shape="either", unit="1/s", tune=(1e-7, 0.05))
    start: str = setting("fit", kind=str, choices=START_RULES)  # see START_RULES
    source: str | None = field(default=None, compare=False)

    #: tuned gains must leave the error dynamics (eq. 29) stable with margin: every mode decays
    #: with a time constant of at most this many seconds (``tcpest tune``; the run accepts any
    #: stable gains)
    TUNE_MAX_TIME_CONSTANT: ClassVar[float] = 600.0

    def gains(self, n_segments: int) -> list[tuple[float, float]]:
        """(k_theta, k_b) for each of n_segments segments."""
        out = []
        for name in GAIN_KEYS:
            v = getattr(self, name)
            if isinstance(v, tuple):
                if len(v) != n_segments:
                    where = f"{self.source}: " if self.source else ""
                    raise ConfigError(f"{where}[observer].{name} has {len(v)} values but the log has "
                                      f"{n_segments} segments; give one value or one per segment")
                out.append(list(v))
            else:
                out.append([v] * n_segments)
        return list(zip(*out))


def observer_params_of(p) -> ObserverParams:
    """The observer gains a pipeline uses (cf/cf3 fall back to the paper's defaults)."""
    if isinstance(p, ObserverParams):
        return p
    d = ObserverParams()
    return ObserverParams(k_theta=d.k_theta if p.k_theta is None else p.k_theta,
                          k_b=d.k_b if p.k_b is None else p.k_b, source=p.source)


def observer_matrices(fs: float, k_theta: float, k_b: float):
    """(A, B, C) of eq. (27) at sample rate fs (Hz); C stacks the outputs theta_hat and b_hat."""
    T = 1.0 / fs
    A = np.array([[1.0 + k_theta, -T], [k_b, 1.0]])
    B = np.array([[T, -k_theta], [0.0, -k_b]])
    return A, B, np.eye(2)


def error_dynamics(fs: float, k_theta: float, k_b: float):
    """Eigenvalues of Phi_e (eq. 29) and the equivalent continuous poles fs log(z) (1/s)."""
    phi_e = observer_matrices(fs, k_theta, k_b)[0]
    eig = np.linalg.eigvals(phi_e)
    eig = eig[np.argsort(-np.abs(eig))]
    return eig, np.log(eig.astype(complex)) * fs


def check_gains(fs: float, k_theta: float, k_b: float, *, table: str = "observer",
                segment: int | None = None, source: str | None = None,
                max_time_constant: float | None = None) -> np.ndarray:
    """Eigenvalues of Phi_e (eq. 29); ConfigError unless all lie inside the unit circle.

    The one stability check of the observer gains, for the log's sample rate fs (Hz). The
    message names ``source`` (the params file, when the caller knows it), the table and keys
    and the segment. Stable exactly when k_b > 0 and -2 < k_theta + T k_b < 0 and
    2 k_theta + T k_b > -4 (Jury's conditions for det(zI - Phi_e), T = 1/fs).
    ``max_time_constant`` (s): also require this margin, every mode decaying at least as fast
    (-1/Re of the continuous poles fs log(z), as reported in run.json).
    """
    eig, poles = error_dynamics(fs, k_theta, k_b)
    where = f"{source}: " if source else ""
    seg = f" of segment {segment}" if segment is not None else ""
    if not np.all(np.abs(eig) < 1.0):
        raise ConfigError(
            f"{where}[{table}].k_theta = {k_theta:g}, [{table}].k_b = {k_b:g}{seg} give unstable "
            f"observer error dynamics at fs = {fs:g} Hz (eq. 29, |eigenvalues| = "
            f"{', '.join(f'{abs(z):.6g}' for z in eig)}); stability needs k_b > 0 and "
            f"-2 < k_theta + k_b/fs < 0, e.g. the paper's k_theta = -5e-3, k_b = 1e-4")
    if max_time_constant is not None:
        tau = float(np.max(-1.0 / poles.real))
        if tau > max_time_constant:
            raise ConfigError(
                f"{where}[{table}].k_theta = {k_theta:g}, [{table}].k_b = {k_b:g}{seg} leave a "
                f"slowest error mode of {tau:.4g} s at fs = {fs:g} Hz (eq. 29), more than the "
                f"margin of {max_time_constant:g} s; raise k_b or |k_theta|")
    return eig


def observer_coefficients(fs: float, k_theta: float, k_b: float):
    """Transfer functions of eq. (27) in z^-1, closed form (adj(zI - A) B / det(zI - A)).

    Returns (a, theta_nums, bias_nums); nums = [from omega, from theta_a].
    """
    T = 1.0 / fs
    a = np.array([1.0, -(2.0 + k_theta), 1.0 + k_theta + T * k_b])
    theta_nums = [np.array([0.0, T, -T]), np.array([0.0, -k_theta, k_theta + T * k_b])]
    bias_nums = [np.array([0.0, 0.0, k_b * T]), np.array([0.0, -k_b, k_b])]
    return a, theta_nums, bias_nums


def fast_time_constant(fs: float, k_theta: float, k_b: float) -> float:
    """Shortest time constant -1/Re(s) of the continuous poles of eq. (29), in s."""
    return float(np.min(-1.0 / error_dynamics(fs, k_theta, k_b)[1].real))


def start_inclination(theta_a, omega_g, fs: float, window_s: float) -> float:
    """Robust theta_hat_0: median of theta_a,k - T sum_{j<k} omega_j over the first window_s s.

    Each accelerometer inclination of the window is carried back to t = 0 with the gyro (rad;
    omega_g in rad/s, bias-corrected by the "fit" start); the median ignores spikes and the
    motion's own accelerations. A gyro bias b left in omega_g shifts it by about
    b window_s / 2, hence the short window (the observer's fast time constant).
    """
    m = int(min(theta_a.shape[0] - 1, max(0, round(window_s * fs))))
    back = np.concatenate([[0.0], np.cumsum(omega_g[:m])]) / fs
    return float(np.median(theta_a[:m + 1] - back))


@dataclass(frozen=True)
class ObserverSystem:
    """Eq. (27) for one segment, in the form used by the batch and the streaming estimator.

    Inputs are taken relative to the initial estimate (theta_hat_0, b_hat_0) (the observer is
    linear with unit DC gain from theta_a and from omega to b_hat, so theta_hat = theta_hat_0 +
    observer(theta_a - theta_hat_0, omega - b_hat_0) from a zero state, and b_hat_0 is added
    to its bias, which starts it at (theta_hat_0, b_hat_0)). Normally the modal form of Phi_e
    (two first-order recursions q <- lam q + G u, possibly complex; x = V q), which keeps the
    round-off of the slow poles near z = 1 at the 1e-15 level; for (nearly) repeated
    eigenvalues the closed-form transfer functions.
    """

    fs: float
    k_theta: float
    k_b: float
    lam: np.ndarray | None  # (2,) eigenvalues of Phi_e (real or complex pair)
    V: np.ndarray | None  # (2, 2) eigenvectors, first row scaled to 1
    G: np.ndarray | None  # (2, 2) V^-1 B

    @classmethod
    def build(cls, fs: float, k_theta: float, k_b: float, *, table: str = "observer",
              segment: int | None = None, source: str | None = None) -> ObserverSystem:
        """The observer at fs Hz; gains checked by :func:`check_gains` (arguments as there)."""
        check_gains(fs, k_theta, k_b, table=table, segment=segment, source=source)
        A, B, _ = observer_matrices(fs, k_theta, k_b)
        mu, V = np.linalg.eig(A - np.eye(2))
        if np.linalg.cond(V) > 1e6:  # (nearly) defective: use the transfer functions
            return cls(fs, k_theta, k_b, None, None, None)
        if np.all(np.isreal(mu)):  # two real modes: real arithmetic (4x faster than complex)
            mu, V = mu.real, V.real
        V = V / V[0]  # eigenvectors (T, k_theta - mu) scaled so that theta_hat = q_0 + q_1
        return cls(fs, k_theta, k_b, 1.0 + mu, V, np.linalg.solve(V, B.astype(V.dtype)))

    def start_window_s(self) -> float:
        """Window of the robust start (s): the fast time constant of eq. (29)."""
        return fast_time_constant(self.fs, self.k_theta, self.k_b)

    def start(self, theta_a, omega_g, rule: str = "fit") -> tuple[float, float]:
        """(theta_hat_0, b_hat_0) by ``rule``: "fit" (b_hat_0 by :func:`fit_gyro_bias`,
        theta_hat_0 by :func:`start_inclination` with the corrected gyro), "robust" (the same
        with b_hat_0 = 0) or "first" (theta_a,0 and 0)."""
        if rule not in START_RULES:
            raise ValueError(f"observer start rule {rule!r}; use one of {', '.join(START_RULES)}")
        if rule == "first":
            return float(theta_a[0]), 0.0
        b0 = fit_gyro_bias(theta_a, omega_g, self.fs).bias if rule == "fit" else 0.0
        om = omega_g - b0 if b0 else omega_g
        return start_inclination(theta_a, om, self.fs, self.start_window_s()), b0

    def run(self, theta_a, omega_g, theta0: float | None = None, b0: float = 0.0):
        """(theta_hat, b_hat) for inputs of shape (n,) from (theta0, b0), vectorised with lfilter.

        theta0: theta_hat_0 (default theta_a[0]); b0: b_hat_0 in rad/s.
        """
        ref = theta_a[0] if theta0 is None else theta0
        d = theta_a - ref
        if b0:
            omega_g = omega_g - b0
        if self.lam is None:
            a, th_nums, b_nums = observer_coefficients(self.fs, self.k_theta, self.k_b)
            zi = [np.zeros(2), np.zeros(2)]
            return (ref + miso_lfilter(th_nums, a, [omega_g, d], zi),
                    b0 + miso_lfilter(b_nums, a, [omega_g, d], zi))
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
        if b0:
            b += b0
        return theta, b

    def stepper(self, theta_a0: float) -> ObserverStepper:
        """Per-sample version of :meth:`run` started at theta_a0 (for stream.py)."""
        return ObserverStepper(self, float(theta_a0))


class ObserverStepper:
    """One sample of :meth:`ObserverSystem.run`: step(theta_a_k, omega_k) -> (theta_hat_k, b_hat_k)."""

    def __init__(self, sys: ObserverSystem, ref: float):
        self.sys, self.ref = sys, ref
        if sys.lam is None:
            a, th_nums, b_nums = observer_coefficients(sys.fs, sys.k_theta, sys.k_b)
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


def luenberger_observer(theta_a, omega_g, fs: float, k_theta: float = -5e-3, k_b: float = 1e-4,
                        start: str = "fit"):
    """Discrete Luenberger observer with gyro bias, eq. (27), vectorised with lfilter.

    theta_a: accelerometer inclination (n,) in rad; omega_g: gyro rate (n,) in rad/s; fs:
    sample rate 1/T_a in Hz. (theta_hat_0, b_hat_0) by ``start`` (:meth:`ObserverSystem.start`:
    "fit", "robust" or "first"). Returns (theta_hat, b_hat) (rad, rad/s).
    """
    theta_a = np.asarray(theta_a, float)
    omega_g = np.asarray(omega_g, float)
    if theta_a.shape != omega_g.shape or theta_a.ndim != 1:
        raise ValueError(f"theta_a {theta_a.shape} and omega_g {omega_g.shape} must be equal (n,)")
    sys = ObserverSystem.build(fs, k_theta, k_b)
    if theta_a.shape[0] == 0:
        return theta_a.copy(), theta_a.copy()
    return sys.run(theta_a, omega_g, *sys.start(theta_a, omega_g, start))


def observer_systems(fs: float, p: ObserverParams, n_segments: int, *, table: str = "observer",
                     source: str | None = None) -> list[ObserverSystem]:
    """One validated :class:`ObserverSystem` per segment with the gains of ``p`` (eq. 27)."""
    return [ObserverSystem.build(fs, kt, kb, table=table, segment=i + 1, source=source)
            for i, (kt, kb) in enumerate(p.gains(n_segments))]


def observe_segments(theta_a, omega, systems, start: str = "fit"):
    """Observer (27) on every column of theta_a/omega (n, N), one system per segment."""
    n, N = theta_a.shape
    theta_a_rows, omega_rows = np.ascontiguousarray(theta_a.T), np.ascontiguousarray(omega.T)
    theta_hat = np.empty((N, n))
    b_hat = np.empty((N, n))
    for i, sys in enumerate(systems):
        ta, om = theta_a_rows[i], omega_rows[i]
        theta_hat[i], b_hat[i] = sys.run(ta, om, *sys.start(ta, om, start))
    return theta_hat.T, b_hat.T  # (n, N) views


def observer_info(fs: float, p: ObserverParams, n_segments: int) -> dict:
    """Parameters and eq. (29) error dynamics per segment, JSON-serialisable."""
    segs = []
    for i, (kt, kb) in enumerate(p.gains(n_segments)):
        eig, poles = error_dynamics(fs, kt, kb)
        segs.append({"segment": i + 1, "k_theta": kt, "k_b": kb,
                     "eigenvalues": [[float(z.real), float(z.imag)] for z in eig],
                     "poles_continuous": [[float(s.real), float(s.imag)] for s in poles],
                     "time_constants_s": [float(-1.0 / s.real) for s in poles]})
    return {"T_a": 1.0 / fs, "error_dynamics": segs}


def _observer_piece(log, boom, p, systems):
    theta_a = accel_inclination(log.f_xi, log.f_zeta)
    theta_hat, b_hat = observe_segments(theta_a, log.omega, systems, p.start)
    x, y = boom_tcp(theta_hat, boom)
    channels = {f"bias{i + 1}": b_hat[:, i] for i in range(log.n_segments)}
    info = {"parameters": to_jsonable(p), **observer_info(log.fs, p, log.n_segments),
            "start": start_info(p.start, None, systems)}
    return PipelineResult(name="observer", t=log.t, y_tcp=y, x_tcp=x, theta=theta_hat,
                          channels=channels, info=info)


def run_observer(log, boom, params=None) -> PipelineResult:
    """Pipeline ``observer``: eq. (27) per segment, then the boom's kinematics (eq. 22)."""
    boom.check_segments(log.n_segments, log.meta.source)
    p = observer_params_of(OBSERVER.resolve(params))
    systems = observer_systems(log.fs, p, log.n_segments, source=getattr(p, "source", None))
    return run_piecewise(log, _observer_piece, boom, p, systems)


class ObserverEstimator(StreamingEstimator):
    """Streaming ``observer``: eq. (27) per segment (ObserverSystem steppers), then kinematics."""

    def __init__(self, boom, fs, params, name):
        super().__init__(boom, fs, params, name)
        self.obs = observer_params_of(params)
        self.systems = observer_systems(self.fs, self.obs, self.n, table=name)
        self.bias = None

    def _observe(self, f_xi, f_zeta, omega):
        self._check(f_xi)
        theta_a = accel_inclination(f_xi, f_zeta)
        if not self._started:
            self._steppers = [s.stepper(theta_a[i]) for i, s in enumerate(self.systems)]
            self._started = True
        out = [st.step(theta_a[i], float(omega[i])) for i, st in enumerate(self._steppers)]
        self.bias = np.array([o[1] for o in out])
        return np.array([o[0] for o in out])

    def update(self, f_xi, f_zeta, omega, tcp_f_xi=None, tcp_f_zeta=None, tcp_omega=None) -> float:
        return self._tcp(self._observe(f_xi, f_zeta, omega))


OBSERVER = Pipeline("observer", run_observer, "discrete Luenberger observer with gyro bias, "
                    "eq. (27)", causal=True, default=True, params=ObserverParams, tune=GAIN_KEYS,
                    stream=ObserverEstimator, color="#E69F00", reference_rank=5)  # orange
