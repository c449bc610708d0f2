"""IMU mounting calibration from still poses: still stretches, the measurement model, the
least-squares fit, its separability check and the standard errors (numbers only; the workflow
that reads logs and references is :mod:`tcpest.workflows.calibrate`, the boom file's table
:class:`tcpest.boom.Calibration`; docs/calibration.md).

Model. An IMU mounted at offset delta (rad, about the boom-plane normal) from its segment's
tangent, with accelerometer biases b, measures f_m = R(delta)^T f + b, so its accelerometer
inclination (eq. 25) is the tangent's inclination theta plus delta. Over a still stretch the
boom does not accelerate and the mean specific force F of each IMU gives
theta = atan2 of :func:`tcpest.boom.mounting_correction` (F, delta, b); the boom's kinematics
(:func:`tcpest.estimate.kinematics.boom_tcp`: eq. 22 on the rigid or the elastic chords) with the
base height h_0 give the TCP. Residuals (all in m): the model TCP minus the reference averaged
over the same stretch, y always, x where the reference has it, and with ``tcp_offset`` the TCP
IMU's inclination minus its offset minus the model's tip slope, times L_N. Two parameters
describe the reference's frame, not the boom (reported, never applied): ``base_x``, the
horizontal position of joint 1 in the reference's x, and ``base_tilt``, a rotation of the
reference's frame about joint 1 (positive: its x axis above the horizontal).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.optimize import least_squares
from scipy.stats import norm

from tcpest.boom import mounting_correction, mounting_correction3
from tcpest.conventions import theta_from_specific_force
from tcpest.errors import EstimatorError, InputError, UsageError
from tcpest.estimate.kinematics import boom_shape, boom_tcp
from tcpest.estimate.mounting_tilt import TiltFit, fit_tilt

#: the --fit names: groups of parameters (offsets, accel_bias, roll, yaw) or single ones
FIT_GROUPS = ("offsets", "base_height", "base_x", "tcp_offset", "base_tilt", "accel_bias", "roll",
              "yaw")
DEFAULT_FIT = ("offsets", "base_height")
#: refused above this condition number of the column-normalised Jacobian (see docs)
MAX_CONDITION = 1e3
#: two still stretches whose inclinations differ by less than this (deg) are the same pose
SAME_POSE_DEG = 0.5
#: a fit leaving a residual RMS above this many times the reference's noise is refused ...
RESIDUAL_NOISE_FACTOR = 5.0
#: ... or above this floor (m), whichever is larger: the model's own misfit is millimetres
RESIDUAL_FLOOR_M = 0.01
#: central-difference steps of the Jacobian per unit (deg, m, m/s^2)
_STEP = {"deg": 1e-4, "m": 1e-4, "m/s^2": 1e-4}


# --- still stretches ---------------------------------------------------------------------------
@dataclass(frozen=True)
class StillRules:
    """How still stretches are found (docs/calibration.md#still-stretches).

    Statistics over a moving window of ``window_s``; the noise sigma of each channel is the
    ``noise_quantile`` of its window standard deviations over the log (the quietest windows are
    sensor noise), divided by that quantile's expected value for white noise,
    1 + z_q / sqrt(2 (w - 1)) for w samples; a window is still when, for every IMU, the
    standard deviation of each accelerometer axis and of the gyro stays below ``k_noise``
    sigma and the gyro's window mean stays within ``k_rate`` standard errors sigma / sqrt(w)
    of its bias (the median of the quiet windows' means); floors keep noise-free logs usable,
    caps keep a log that never rests from calling its quietest windows noise. A sample is still
    when every window holding it is; stretches shorter than ``min_duration_s`` are dropped.
    """

    window_s: float = 1.0  # s
    min_duration_s: float = 3.0  # s
    k_noise: float = 4.0
    k_rate: float = 5.0
    noise_quantile: float = 0.1
    floor_f: float = 0.003  # m/s^2, least accelerometer threshold (std over a window)
    floor_omega: float = 3e-4  # rad/s, least gyro threshold (std over a window)
    floor_rate: float = 3.5e-4  # rad/s (0.02 deg/s), least |window mean - bias| of a gyro
    cap_f: float = 0.05  # m/s^2, noise above this is motion
    cap_omega: float = 0.01  # rad/s


@dataclass
class StillStretch:
    """A still stretch of a log: samples ``start:stop`` and the mean of every IMU over them."""

    start: int
    stop: int
    t_start: float  # s, log time of the first sample
    t_end: float  # s, of the last
    f_xi: np.ndarray  # (N,) m/s^2, mean specific force of the segment IMUs
    f_zeta: np.ndarray  # (N,)
    tcp_f: np.ndarray | None  # (2,) m/s^2 (xi, zeta) of the TCP IMU, None without one
    f_n: np.ndarray | None = None  # (N,) m/s^2 along the normal axis (3-axis logs)
    tcp_f_n: float | None = None  # m/s^2, of the TCP IMU

    @property
    def theta_a(self) -> np.ndarray:
        """(N,) rad, the raw accelerometer inclination of the mean specific force, eq. (25)."""
        return theta_from_specific_force(self.f_xi, self.f_zeta)


def _window_stats(X: np.ndarray, w: int) -> tuple[np.ndarray, np.ndarray]:
    """Mean and standard deviation of every column over each window of w samples (n - w + 1)."""
    x0 = X[:1]
    X = X - x0  # cumulative sums of deviations from the first sample: fewer digits lost
    c1 = np.concatenate([np.zeros((1, X.shape[1])), np.cumsum(X, axis=0)])
    c2 = np.concatenate([np.zeros((1, X.shape[1])), np.cumsum(X * X, axis=0)])
    s1, s2 = c1[w:] - c1[:-w], c2[w:] - c2[:-w]
    mean = s1 / w
    return mean + x0, np.sqrt(np.maximum(s2 / w - mean * mean, 0.0) * w / (w - 1))


def _channels(log) -> tuple[np.ndarray, np.ndarray, int]:
    """(accelerometer axes (n, A), gyros (n, G), how many of the gyros are the planar omega) of
    every IMU of the log: f_xi, f_zeta and omega of each, then the 3-axis channels f_n and
    omega_xi, omega_zeta where the log has them."""
    acc, gyr = [], []
    for _, _, f_xi, f_zeta, omega in log.imus():
        acc += [f_xi, f_zeta]
        if omega is not None:
            gyr.append(omega)
    n_rate = len(gyr)
    for a in (log.f_n, log.tcp_f_n if log.has_tcp else None):
        if a is not None:
            acc.append(a)
    for a in (log.omega_xi, log.omega_zeta, log.tcp_omega_xi if log.has_tcp else None,
              log.tcp_omega_zeta if log.has_tcp else None):
        if a is not None:
            gyr.append(a)
    return np.column_stack(acc), np.column_stack(gyr), n_rate


def still_stretches(log, rules: StillRules = StillRules(),
                    exclude: np.ndarray | None = None) -> tuple[list[StillStretch], dict]:
    """The still stretches of a log (gap-free, at least ``rules.min_duration_s`` long, none of
    their samples in ``exclude`` (bool (n,), e.g. where the boom slews)) and the thresholds
    used (JSON-ready: the noise measured per channel, thresholds, gyro biases). A 3-axis log's
    normal accelerometer axis and in-plane gyro axes must be quiet too (their standard
    deviations; the mean-rate test is on the planar gyros: a slew at a constant rate is told by
    the slew rate, pass it in ``exclude``)."""
    acc, gyr, n_rate = _channels(log)
    w = max(3, int(round(rules.window_s * log.fs)))
    stats = [(p, _window_stats(acc[p], w), _window_stats(gyr[p], w))
             for p in log.pieces() if p.stop - p.start >= w]
    if not stats:
        return [], {"window_samples": w, "reason": "no gap-free piece as long as the window"}
    q = rules.noise_quantile
    unbias = 1.0 + norm.ppf(q) / math.sqrt(2.0 * (w - 1))  # E quantile / sigma, white noise
    sd_f = np.concatenate([a[1] for _, a, _ in stats])
    sd_w = np.concatenate([g[1] for _, _, g in stats])
    noise_f = np.minimum(np.quantile(sd_f, q, axis=0) / unbias, rules.cap_f)
    noise_w = np.minimum(np.quantile(sd_w, q, axis=0) / unbias, rules.cap_omega)
    thr_f = np.maximum(rules.k_noise * noise_f, rules.floor_f)
    thr_w = np.maximum(rules.k_noise * noise_w, rules.floor_omega)
    thr_rate = np.maximum(rules.k_rate * noise_w / math.sqrt(w), rules.floor_rate)
    quiet = [(np.all(a[1] <= thr_f, axis=1) & np.all(g[1] <= thr_w, axis=1)) for _, a, g in stats]
    means = np.concatenate([g[0][k] for (_, _, g), k in zip(stats, quiet)])
    bias = (np.median(means, axis=0) if means.size else
            np.median(np.concatenate([g[0] for _, _, g in stats]), axis=0))
    found = []
    for (piece, _, g), ok in zip(stats, quiet):
        ok = ok & np.all(np.abs(g[0] - bias)[:, :n_rate] <= thr_rate[:n_rate], axis=1)
        if exclude is not None:  # window j holds samples j .. j + w - 1
            ok &= np.convolve(exclude[piece].astype(np.int64), np.ones(w, np.int64), "valid") == 0
        found += _runs(log, piece, ok, w, rules.min_duration_s)
    info = {"window_samples": w, "window_s": w * log.dt, "min_duration_s": rules.min_duration_s,
            "k_noise": rules.k_noise, "k_rate": rules.k_rate, "noise_accel": noise_f.tolist(),
            "noise_gyro": noise_w.tolist(), "threshold_accel": thr_f.tolist(),
            "threshold_gyro": thr_w.tolist(), "threshold_rate": thr_rate.tolist(),
            "gyro_bias": bias.tolist()}
    return found, info


def _runs(log, piece: slice, ok: np.ndarray, w: int, min_duration: float) -> list[StillStretch]:
    """Stretches of samples whose every window is still (window j covers samples j..j+w-1, so
    a run of still windows a..b-1 makes samples a+w-1..b-1 still)."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], ok.astype(np.int8), [0]])))
    out = []
    for a, b in zip(edges[::2], edges[1::2]):
        start, stop = piece.start + int(a) + w - 1, piece.start + int(b)
        if (stop - 1 - start) * log.dt < min_duration:
            continue
        sl = slice(start, stop)
        tcp = (np.array([log.tcp_f_xi[sl].mean(), log.tcp_f_zeta[sl].mean()]) if log.has_tcp
               else None)
        tcp_n = log.tcp_f_n if log.has_tcp else None
        out.append(StillStretch(start, stop, float(log.t[start]), float(log.t[stop - 1]),
                                log.f_xi[sl].mean(axis=0), log.f_zeta[sl].mean(axis=0), tcp,
                                None if log.f_n is None else log.f_n[sl].mean(axis=0),
                                None if tcp_n is None else float(tcp_n[sl].mean())))
    return out


def distinct_poses(theta, tol_deg: float = SAME_POSE_DEG) -> int:
    """Number of distinct poses among inclination vectors theta (K, N) rad: two are the same
    when every inclination differs by less than ``tol_deg``."""
    reps: list[np.ndarray] = []
    for th in np.atleast_2d(np.asarray(theta, float)):
        if not any(np.all(np.abs(th - r) < math.radians(tol_deg)) for r in reps):
            reps.append(th)
    return len(reps)


def reference_means(t_ref, y_ref, x_ref, stretches, min_samples: int = 3):
    """The reference averaged over each still stretch (reference times already on the log's
    clock): (y (K,), x (K,) or None, samples (K,)); NaN where fewer than ``min_samples`` fall
    inside the stretch (a dropout)."""
    t_ref, y_ref = np.asarray(t_ref, float), np.asarray(y_ref, float)
    x_ref = None if x_ref is None else np.asarray(x_ref, float)
    K = len(stretches)
    y, x, n = np.full(K, np.nan), np.full(K, np.nan), np.zeros(K, int)
    for k, s in enumerate(stretches):
        m = (t_ref >= s.t_start) & (t_ref <= s.t_end)
        n[k] = int(m.sum())
        if n[k] >= min_samples:
            y[k] = float(np.mean(y_ref[m]))
            if x_ref is not None and np.isfinite(x_ref[m]).sum() >= min_samples:
                x[k] = float(np.nanmean(x_ref[m]))
    return y, x if x_ref is not None else None, n


# --- the parameters ----------------------------------------------------------------------------
def parameter_names(n: int) -> dict[str, str]:
    """Every parameter of the model with its unit, in vector order."""
    out = {f"offset{i}": "deg" for i in range(1, n + 1)}
    out.update({"base_height": "m", "base_x": "m", "tcp_offset": "deg", "base_tilt": "deg"})
    out.update({f"bias_xi{i}": "m/s^2" for i in range(1, n + 1)})
    out.update({f"bias_zeta{i}": "m/s^2" for i in range(1, n + 1)})
    out.update({"tcp_bias_xi": "m/s^2", "tcp_bias_zeta": "m/s^2"})
    for kind, unit in (("roll", "deg"), ("yaw", "deg"), ("bias_n", "m/s^2")):
        out.update({f"{kind}{i}": unit for i in range(1, n + 1)})
        out[f"tcp_{kind}"] = unit
    return out


def is_tilt(name: str) -> bool:
    """Whether a parameter is one of the out-of-plane mounting (roll, yaw, bias_n) of an IMU,
    fitted by :func:`tcpest.estimate.mounting_tilt.fit_tilt`."""
    return name.removeprefix("tcp_").startswith(("roll", "yaw", "bias_n"))


def parse_fit(spec, n: int, has_tcp: bool, has_x: bool = False, *, axes3: bool = False,
              tcp_axes3: bool = False) -> tuple[str, ...]:
    """``--fit`` ("offsets,base_height", a list, or None for the default) -> parameter names.

    Default: the offsets and base_height, base_x when the references have x_tcp (``has_x``),
    roll and yaw when the logs have 3-axis data (``axes3``: the segment IMUs' normal axis f_n;
    ``tcp_axes3``: the TCP IMU's). Groups: offsets (offset1..offsetN), base_height, base_x,
    tcp_offset, base_tilt, accel_bias (bias_xi{i}, bias_zeta{i} of every segment IMU, of the TCP
    IMU with tcp_offset, and bias_n of every IMU whose roll or yaw is fitted), roll (roll1..rollN,
    tcp_roll with a 3-axis TCP IMU), yaw (likewise); single names of :func:`parameter_names`
    work too. UsageError for an unknown name, a TCP parameter without a TCP IMU or a roll, yaw
    or bias_n without 3-axis data.
    """
    items = (DEFAULT_FIT + (("base_x",) if has_x else ()) + (("roll", "yaw") if axes3 else ())
             if spec is None else
             [s.strip() for s in spec.split(",") if s.strip()] if isinstance(spec, str) else
             list(spec))
    known = parameter_names(n)
    bad = [s for s in items if s not in FIT_GROUPS and s not in known]
    if bad or not items:
        given = ",".join(items) if items else repr(spec)
        raise UsageError(f"--fit {given}: unknown parameter(s) "
                         f"{', '.join(bad) or '(none given)'}; choose from "
                         f"{', '.join(FIT_GROUPS)} or single names offset1..offset{n}, "
                         f"bias_xi1.., bias_zeta1.., tcp_bias_xi, tcp_bias_zeta, roll1.., yaw1.., "
                         "bias_n1.., tcp_roll, tcp_yaw, tcp_bias_n")
    names = set()
    for s in items:
        if s == "offsets":
            names |= {f"offset{i}" for i in range(1, n + 1)}
        elif s in ("roll", "yaw"):
            names |= {f"{s}{i}" for i in range(1, n + 1)} | ({f"tcp_{s}"} if tcp_axes3 else set())
        elif s != "accel_bias":
            names.add(s)
    if "accel_bias" in items:
        names |= {f"bias_{a}{i}" for a in ("xi", "zeta") for i in range(1, n + 1)}
        if "tcp_offset" in items:
            names |= {"tcp_bias_xi", "tcp_bias_zeta"}
        names |= {f"bias_n{i}" for i in range(1, n + 1) if {f"roll{i}", f"yaw{i}"} & names}
        names |= {"tcp_bias_n"} if {"tcp_roll", "tcp_yaw"} & names else set()
    tcp = sorted(v for v in names if v.startswith("tcp_"))
    if tcp and not has_tcp:
        raise UsageError(f"--fit {', '.join(tcp)}: the log has no TCP IMU (tcp_f_xi, tcp_f_zeta)")
    tilt = sorted(v for v in names if is_tilt(v) and (not axes3 if not v.startswith("tcp_")
                                                      else not tcp_axes3))
    if tilt:
        whose = "the TCP IMU" if all(v.startswith("tcp_") for v in tilt) else "the segment IMUs"
        raise UsageError(f"--fit {', '.join(tilt)}: the log has no 3-axis data for {whose} "
                         "(the accelerometer's normal axis f_n); roll and yaw are fitted from "
                         "3-axis IMUs only (docs/calibration.md#roll-and-yaw)")
    return tuple(v for v in known if v in names)


# --- the measurement model ---------------------------------------------------------------------
@dataclass
class PoseData:
    """The still poses a calibration is fitted on (K poses of an N-segment boom)."""

    f_xi: np.ndarray  # (K, N) m/s^2, mean specific force of each segment IMU
    f_zeta: np.ndarray  # (K, N)
    y_ref: np.ndarray  # (K,) m, reference height averaged over the pose
    x_ref: np.ndarray | None = None  # (K,) m, NaN where not measured; None: no x_tcp at all
    tcp_f: np.ndarray | None = None  # (K, 2) m/s^2 of the TCP IMU
    f_n: np.ndarray | None = None  # (K, N) m/s^2 along the normal axis (3-axis logs)
    tcp_f_n: np.ndarray | None = None  # (K,) m/s^2

    @property
    def n_poses(self) -> int:
        return int(self.y_ref.size)

    @classmethod
    def from_stretches(cls, stretches, y_ref, x_ref=None) -> PoseData:
        tcp = [s.tcp_f for s in stretches]
        f_n, tcp_n = [s.f_n for s in stretches], [s.tcp_f_n for s in stretches]
        return cls(np.array([s.f_xi for s in stretches]), np.array([s.f_zeta for s in stretches]),
                   np.asarray(y_ref, float), None if x_ref is None else np.asarray(x_ref, float),
                   None if any(t is None for t in tcp) else np.array(tcp),
                   None if any(v is None for v in f_n) else np.array(f_n),
                   None if any(v is None for v in tcp_n) else np.array(tcp_n))


def _tangent_force(values: dict, f_xi, f_zeta, f_n, imu: str):
    """(f_xi, f_zeta) of IMU ``imu`` ("1".."N" or "tcp") in its segment's tangent frame with
    ``values``' offset, biases and, for 3-axis data (f_n not None), roll, yaw and bias_n
    (:func:`tcpest.boom.mounting_correction3`; the planar correction when they are 0)."""
    pre = "tcp_" if imu == "tcp" else ""
    suf = "" if imu == "tcp" else imu
    off = math.radians(values["tcp_offset" if imu == "tcp" else f"offset{imu}"])
    bias = (values[f"{pre}bias_xi{suf}"], values[f"{pre}bias_zeta{suf}"])
    roll, yaw, b_n = (values[f"{pre}{k}{suf}"] for k in ("roll", "yaw", "bias_n"))
    if f_n is None or not (roll or yaw or b_n):
        return mounting_correction(f_xi, f_zeta, off, *bias)
    return mounting_correction3(f_xi, f_zeta, f_n, off, math.radians(roll), math.radians(yaw),
                                bias + (b_n,))[:2]


def segment_inclinations(values: dict, data: PoseData) -> np.ndarray:
    """(K, N) rad: each pose's tangent inclinations with ``values``' offsets and biases (and
    roll, yaw with 3-axis data)."""
    K, N = data.f_xi.shape
    theta = np.empty((K, N))
    for i in range(N):
        fx, fz = _tangent_force(values, data.f_xi[:, i], data.f_zeta[:, i],
                                None if data.f_n is None else data.f_n[:, i], str(i + 1))
        theta[:, i] = theta_from_specific_force(fx, fz)
    return theta


def model_residuals(values: dict, data: PoseData, boom, tcp_residual: bool = False):
    """Residuals (K, 3) in m of the model with parameter ``values`` (every name of
    :func:`parameter_names`): y, x (NaN without a reference x) and the TCP IMU's inclination
    residual times L_N (NaN unless ``tcp_residual``)."""
    theta = segment_inclinations(values, data)
    shape = boom_shape(theta, boom)
    x, y = boom_tcp(theta, replace(boom, base_height=0.0), shape)
    tau = math.radians(values["base_tilt"])  # reference frame rotated by tau about joint 1
    c, s = math.cos(tau), math.sin(tau)
    x_r = c * x + s * y + values["base_x"]  # base_x: the reference's x of joint 1
    y_r = -s * x + c * y + values["base_height"]
    out = np.full((data.n_poses, 3), np.nan)
    out[:, 0] = y_r - data.y_ref
    if data.x_ref is not None:
        out[:, 1] = x_r - data.x_ref
    if tcp_residual:
        fx, fz = _tangent_force(values, data.tcp_f[:, 0], data.tcp_f[:, 1], data.tcp_f_n, "tcp")
        d = theta_from_specific_force(fx, fz) - shape.tip_slope[:, -1]
        out[:, 2] = boom.segment_lengths[-1] * d
    return out


# --- the fit -----------------------------------------------------------------------------------
@dataclass
class CalibrationFit:
    """The fitted parameters with their standard errors, residuals and the fit's condition."""

    names: tuple[str, ...]  # fitted parameters, in vector order
    values: dict  # every parameter (fitted or held at its start value)
    se: dict  # standard error of each fitted parameter (NaN without redundancy)
    units: dict
    residuals: np.ndarray  # (K, 3) m after the fit: y, x, TCP IMU (NaN where not used)
    residuals_before: np.ndarray  # (K, 3) m with the start values
    rank: int
    condition: float
    n_equations: int
    sigma: float  # m, residual standard deviation sqrt(RSS / (m - p)), NaN when m == p
    nfev: int = 0
    notes: list[str] = field(default_factory=list)
    tilt: dict = field(default_factory=dict)  # roll/yaw fit per IMU (mounting_tilt.fit_tilt)

    @property
    def rms_before(self) -> float:
        return _rms(self.residuals_before)

    @property
    def rms_after(self) -> float:
        return _rms(self.residuals)


def _rms(r) -> float:
    v = np.asarray(r)[np.isfinite(r)]
    return float(np.sqrt(np.mean(v * v))) if v.size else float("nan")


class _Problem:
    """Residual vector and Jacobian of the fitted parameters (the equations in use)."""

    def __init__(self, data: PoseData, boom, names, start: dict):
        self.data, self.boom, self.names, self.start = data, boom, tuple(names), dict(start)
        units = parameter_names(data.f_xi.shape[1])
        self.steps = np.array([_STEP[units[n]] for n in self.names])
        self.tcp = any(n.startswith("tcp_") for n in self.names)
        self.used = np.isfinite(model_residuals(self.start, data, boom, self.tcp))

    def values(self, x) -> dict:
        return {**self.start, **dict(zip(self.names, map(float, x)))}

    def table(self, x) -> np.ndarray:
        return model_residuals(self.values(x), self.data, self.boom, self.tcp)

    def __call__(self, x) -> np.ndarray:
        return self.table(x)[self.used]

    def jacobian(self, x) -> np.ndarray:
        x = np.asarray(x, float)
        J = np.empty((int(self.used.sum()), x.size))
        for j, h in enumerate(self.steps):
            e = np.zeros(x.size)
            e[j] = h
            J[:, j] = (self(x + e) - self(x - e)) / (2 * h)
        return J


def condition_of(J: np.ndarray) -> tuple[int, float, np.ndarray]:
    """(rank, condition number, the right singular vector of the least singular value) of the
    Jacobian with unit-norm columns (a zero column: rank deficient, condition inf)."""
    norms = np.linalg.norm(J, axis=0)
    if J.shape[0] < J.shape[1] or np.any(norms == 0):
        v = (norms == 0).astype(float) if np.any(norms == 0) else np.ones(J.shape[1])
        return min(J.shape[0], int(np.sum(norms > 0))), math.inf, v / np.linalg.norm(v)
    s, V = np.linalg.svd(J / norms, full_matrices=False)[1:]
    rank = int(np.sum(s > s[0] * 1e-10))
    return rank, float(s[0] / s[-1]) if s[-1] > 0 else math.inf, V[-1]


def fit_calibration(data: PoseData, boom, names, *, n_distinct: int | None = None,
                    source: str = "calibration", tilt: dict | None = None,
                    fixed: dict | None = None) -> CalibrationFit:
    """Least-squares fit (``scipy.optimize.least_squares``) of the parameters ``names`` to the
    still poses ``data``, starting from no offsets, no biases, no tilt and ``boom.base_height``
    (``fixed``: other start values, held where not fitted, e.g. the boom file's roll and yaw).

    The out-of-plane mounting (roll, yaw, bias_n; :func:`is_tilt`) is fitted first, IMU by IMU,
    on its own equations ``tilt`` (:func:`tcpest.estimate.mounting_tilt.fit_tilt`); the other
    parameters then on the reference with those values. Refused (InputError, naming ``source``)
    when the poses cannot separate the parameters: fewer equations than parameters, or a
    rank-deficient or badly conditioned Jacobian (column-normalised condition number above
    :data:`MAX_CONDITION`), at the start and at the solution. Standard errors from
    sigma^2 (J^T J)^-1 with sigma^2 = RSS / (m - p).
    """
    N = data.f_xi.shape[1]
    units = parameter_names(N)
    start = {k: (boom.base_height if k == "base_height" else 0.0) for k in units}
    start.update(fixed or {})
    before = model_residuals(start, data, boom, any(n.startswith("tcp_") and not is_tilt(n)
                                                    for n in names))
    tilt_fit = TiltFit({}, {}, {})
    if any(is_tilt(n) for n in names):
        tilt_fit = fit_tilt(tilt or {}, [n for n in names if is_tilt(n)], start, source)
    prob = _Problem(data, boom, [n for n in names if not is_tilt(n)], {**start, **tilt_fit.values})
    x0 = np.array([prob.start[n] for n in prob.names], float)
    if prob.names:
        x, rank, cond, sigma, se, nfev, notes = _fit_plane(prob, x0, data, n_distinct, source)
    else:  # roll and yaw only: the reference residuals with the values held
        x, rank, cond, sigma, se, nfev, notes = x0, 0, float("nan"), float("nan"), {}, 0, []
    fitted = tuple(n for n in units if n in set(names))
    return CalibrationFit(fitted, prob.values(x), {**se, **tilt_fit.se},
                          {n: units[n] for n in fitted}, prob.table(x), before, rank, cond,
                          int(prob.used.sum()), sigma, nfev, notes + tilt_fit.notes, tilt_fit.imus)


def _fit_plane(prob: _Problem, x0, data: PoseData, n_distinct, source):
    """(solution, rank, condition, sigma, standard errors, evaluations, notes) of the fit of the
    in-plane parameters ``prob.names`` to the reference."""
    n_distinct = data.n_poses if n_distinct is None else n_distinct
    check_separable(prob.jacobian(x0), prob, n_distinct, source)
    res = least_squares(prob, x0, jac=prob.jacobian, method="lm", xtol=1e-12, ftol=1e-12)
    if not res.success:
        raise EstimatorError(f"{source}: the calibration fit did not converge ({res.message})")
    J = prob.jacobian(res.x)
    rank, cond = check_separable(J, prob, n_distinct, source)
    m, p = J.shape
    rss = float(res.fun @ res.fun)
    sigma = math.sqrt(rss / (m - p)) if m > p else float("nan")
    cov = np.linalg.inv(J.T @ J) * (sigma ** 2 if m > p else np.nan)
    notes = [] if m > p else [f"{m} equations for {p} parameters: the fit is exact and has no "
                              "residual to estimate standard errors from; record more poses"]
    se = {n: float(math.sqrt(cov[k, k])) for k, n in enumerate(prob.names)}
    return res.x, rank, cond, sigma, se, int(res.nfev), notes


def residual_limit(noise_m: float) -> float:
    """The largest residual RMS (m) a calibration may leave: max(RESIDUAL_NOISE_FACTOR x the
    reference's noise ``noise_m`` (m, per sample), RESIDUAL_FLOOR_M); the floor alone for an
    unknown (NaN) noise. A good fit leaves the model's misfit plus the noise averaged over a
    pose, far below one sample's noise; a wrong clock offset or boom file leaves centimetres."""
    k = RESIDUAL_NOISE_FACTOR * noise_m
    return max(k, RESIDUAL_FLOOR_M) if math.isfinite(k) else RESIDUAL_FLOOR_M


def check_separable(J: np.ndarray, prob: _Problem, n_distinct: int, source: str):
    """(rank, condition); InputError saying how many distinct poses are needed when the poses
    cannot separate the parameters."""
    m, p = J.shape
    rank, cond, v = condition_of(J)
    if rank == p and cond <= MAX_CONDITION:
        return rank, cond
    dead = [n for n, c in zip(prob.names, np.linalg.norm(J, axis=0)) if c == 0]
    if dead:
        why = " (the references have no x_tcp)" if "base_x" in dead else ""
        raise InputError(f"{source}: {', '.join(dead)} change(s) no residual of these poses{why}; "
                         "drop it from --fit")
    per_pose = int(prob.used.any(axis=0).sum())
    need = math.ceil(p / per_pose)
    what = ", ".join(prob.names)
    eqs = "y" + (", x" if prob.used[:, 1].any() else "") + (", TCP IMU" if prob.tcp else "")
    head = (f"{source}: {n_distinct} distinct still pose(s) ({m} equations) cannot separate "
            f"the {p} parameters asked for ({what}): ")
    cond_txt = f"Jacobian rank {rank} of {p}" + (f", condition {cond:.3g}"
                                                 if math.isfinite(cond) else "")
    if n_distinct < need or m < p:
        raise InputError(head + f"{cond_txt}; record at least {need} distinct poses (each gives "
                                f"{per_pose} equation(s): {eqs}) that differ in every joint, "
                                "8 or more for small standard errors")
    tied = [n for n, c in zip(prob.names, v) if abs(c) >= 0.2]
    raise InputError(head + f"{cond_txt} (limit {MAX_CONDITION:g}): {', '.join(tied)} change "
                            f"the residuals together in these poses; record poses that differ more "
                            f"in every joint (at least {need}, 8 or more recommended) or fit "
                            "fewer parameters (--fit)")
