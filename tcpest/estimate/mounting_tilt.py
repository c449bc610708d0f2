"""Out-of-plane IMU mounting: the roll (about xi) and yaw (about zeta) of 3-axis IMUs fitted from
still poses and slews, with standard errors (numbers only; docs/calibration.md#roll-and-yaw).

An IMU frame sits in its segment's boom axes as R = R_n(offset) R_xi(roll) R_zeta(yaw)
(:func:`tcpest.conventions.mounting_rotation`), so the boom-plane normal n reads, in the IMU's
axes (the offset turns about n and leaves it alone),

    m = R^T n = (-sin(yaw) cos(roll), sin(roll), cos(yaw) cos(roll))                      (T1)

Gravity and the slewing axis (the vertical) lie in the boom plane, whatever the boom does in it:

* A still pose k: the mean specific force is gravity, F_k = R^T g (sin theta, cos theta, 0), so
  m . F_k = 0, or with phi = theta + offset (the IMU's in-plane inclination)

      f_n = g (sin(yaw) sin(phi) - cos(yaw) sin(roll) cos(phi))                            (T2)

  (to first order f_n / g = yaw sin(phi) - roll cos(phi)). Residual: m . F / |F|, the sine of
  the angle between the measured gravity and the fitted boom plane (F less the normal axis's
  accelerometer bias b_n when that is fitted).
* A slew: the IMU turns at Omega y0 + theta_dot n, so its gyros read w = R^T (Omega sin theta,
  Omega cos theta, theta_dot) and m . w = theta_dot exactly. Between a quiet window A before the
  slew and one B after it,

      m . sum_i c_i (w_i - b) = phi_B - phi_A                                               (T3)

  c_i: trapezoid weights of the kernel that rises from 0 to 1 over A, is 1 in between and falls
  over B (exact for the window means); b: the gyro biases (means over the still poses); phi_A,
  phi_B: the in-plane inclinations of the windows' tilt-corrected mean specific force. A wrong
  (roll, yaw) leaves Omega (m' - m) . vertical, the tilt seen by the gyros while slewing.
  Residual: (T3)'s left minus right side divided by S = sum_i c_i Omega_i (the slew angle, rad).

Both kinds of equation are weighted by their noise; the fit is nonlinear least squares
(``scipy.optimize.least_squares``) per IMU, the standard errors sigma^2 (J^T J)^-1 with sigma^2
the weighted residual variance. Poses at one inclination determine only roll cos(phi) - yaw
sin(phi): :func:`fit_tilt` refuses when the equations' sensitivity to some combination of the
fitted angles is below :data:`MIN_SENSITIVITY`, naming the angle and the poses that would help.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares

from tcpest.conventions import G, mounting_rotation, theta_from_specific_force
from tcpest.errors import InputError
from tcpest.log import mask_runs
from tcpest.slew_rate import MIN_SLEW_ANGLE, white_noise_std

#: least RMS sensitivity (per equation, rad/rad) of the equations to any combination of the fitted
#: angles: sin(2.5 deg), i.e. both angles need poses (or slews) at inclinations 5 deg apart; with
#: the normal axis's bias b_n (in units of g) fitted too, 0.01: inclinations spread over 30 deg
MIN_SENSITIVITY, MIN_SENSITIVITY_BIAS = math.sin(math.radians(2.5)), 0.01
#: the quiet windows before and after a slew: the still samples next to it, at least
#: MIN_WINDOW_S and at most MAX_WINDOW_S (s); a slew turns by at least MIN_SLEW_ANGLE (rad)
MIN_WINDOW_S, MAX_WINDOW_S = 1.0, 5.0
_STEP = 1e-6  # central-difference step of the Jacobian (rad, and b_n / g)


def tilt_names(key: str) -> tuple[str, str, str]:
    """(roll, yaw, normal-axis bias) parameter names of IMU ``key`` ("1".."N" or "tcp")."""
    return (("tcp_roll", "tcp_yaw", "tcp_bias_n") if key == "tcp" else
            (f"roll{key}", f"yaw{key}", f"bias_n{key}"))


def imu_label(key: str) -> str:
    return "the TCP IMU" if key == "tcp" else f"seg{key}"


@dataclass
class TiltEquations:
    """One IMU's equations for its roll and yaw, in its own axes as recorded (xi, zeta, n)."""

    pose_f: np.ndarray  # (K, 3) m/s^2, mean specific force of each still pose
    pose_sigma: np.ndarray  # (K,) standard error of each pose's residual (f_n / |F|)
    slew_w: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # (J, 3) rad, (T3)'s sum
    slew_fa: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # (J, 3) m/s^2, window A
    slew_fb: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # (J, 3) m/s^2, window B
    slew_angle: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (J,) rad, S
    slew_sigma: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (J,) of the residual

    @property
    def n_poses(self) -> int:
        return int(self.pose_f.shape[0])

    @property
    def n_slews(self) -> int:
        return int(self.slew_angle.size)

    def __add__(self, other: TiltEquations) -> TiltEquations:
        return TiltEquations(*(np.concatenate([a, b]) for a, b in
                               zip(self._arrays(), other._arrays())))

    def _arrays(self):
        return (self.pose_f, self.pose_sigma, self.slew_w, self.slew_fa, self.slew_fb,
                self.slew_angle, self.slew_sigma)


# --- the equations of a log ----------------------------------------------------------------------
def _imu_channels(log) -> dict[str, tuple]:
    """key -> (f (n, 3), w (n, 3) or None) of every IMU with a normal accelerometer axis."""
    out = {}
    if log.f_n is not None:
        for i in range(log.n_segments):
            f = np.column_stack([log.f_xi[:, i], log.f_zeta[:, i], log.f_n[:, i]])
            w = (None if log.omega_xi is None or log.omega_zeta is None else
                 np.column_stack([log.omega_xi[:, i], log.omega_zeta[:, i], log.omega[:, i]]))
            out[str(i + 1)] = (f, w)
    if log.has_tcp and log.tcp_f_n is not None:
        f = np.column_stack([log.tcp_f_xi, log.tcp_f_zeta, log.tcp_f_n])
        w = (None if log.tcp_omega is None or log.tcp_omega_xi is None
             or log.tcp_omega_zeta is None else
             np.column_stack([log.tcp_omega_xi, log.tcp_omega_zeta, log.tcp_omega]))
        out["tcp"] = (f, w)
    return out


def tilt_equations(log, stretches, rate=None, slewing=None) -> dict[str, TiltEquations]:
    """The tilt equations of one log for every IMU with 3-axis data (key "1".."N", "tcp"):
    (T2) for each still stretch (``stretches``: objects with ``start``, ``stop``), (T3) for each
    run of ``slewing`` (bool (n,), where the boom slews at ``rate`` rad/s) that turns the boom by
    at least MIN_SLEW_ANGLE, between the quiet windows (still samples outside the slews) nearest
    to it before and after; none for slews without them."""
    out = {}
    for key, (f, w) in _imu_channels(log).items():
        pf, ps = [], []
        for s in stretches:
            x = f[s.start:s.stop]
            mean = x.mean(axis=0)
            ps.append(max(float(np.std(x[:, 2])) / (np.linalg.norm(mean) * math.sqrt(len(x))),
                          1e-12))
            pf.append(mean)
        eq = TiltEquations(np.reshape(pf, (-1, 3)), np.array(ps, float))
        if w is not None and slewing is not None and rate is not None and np.any(slewing):
            eq = eq + _slew_equations(log, f, w, stretches, rate, slewing)
        out[key] = eq
    return out


def _slew_equations(log, f, w, stretches, rate, slewing) -> TiltEquations:
    """(T3) of one IMU (f, w: (n, 3) specific force and gyros) for every slew of the log."""
    still = np.zeros(log.n_samples, bool)
    for s in stretches:
        still[s.start:s.stop] = True
    bias = w[still].mean(axis=0) if still.any() else np.zeros(3)
    sigma_w = max(white_noise_std(w[:, 2]), 1e-12)  # rad/s per sample, the gyro about n
    sigma_b = sigma_w / math.sqrt(max(int(still.sum()), 1))
    sigma_phi = white_noise_std(theta_from_specific_force(f[:, 0], f[:, 1]))
    quiet = still & ~slewing
    nw = (max(2, int(round(MIN_WINDOW_S * log.fs))), max(2, int(round(MAX_WINDOW_S * log.fs))))
    rows = []
    for piece in log.pieces():
        turn = np.cumsum(np.concatenate([[0.0], rate[piece] * log.dt]))
        runs = [(a, b) for a, b in mask_runs(slewing[piece]) if abs(turn[b] - turn[a]) >=
                MIN_SLEW_ANGLE]  # not the rates a luffing boom's tilted gyros fake
        q = quiet[piece]
        for k, (a, b) in enumerate(runs):
            lo = runs[k - 1][1] if k else 0
            hi = runs[k + 1][0] if k + 1 < len(runs) else q.size
            wa, wb = _last_window(q, lo, a, nw), _first_window(q, b, hi, nw)
            if wa is None or wb is None:
                continue
            rows.append(_one_slew(log.t[piece], f[piece], w[piece] - bias, rate[piece], wa, wb,
                                  (sigma_w, sigma_b, sigma_phi)))
    rows = [r for r in rows if abs(r[3]) >= MIN_SLEW_ANGLE]
    if not rows:
        return TiltEquations(np.zeros((0, 3)), np.zeros(0))
    W, FA, FB, S, sig = (np.array(v) for v in zip(*rows))
    return TiltEquations(np.zeros((0, 3)), np.zeros(0), W, FA, FB, S, sig)


def _last_window(q, lo, hi, nw):
    """The last run of at least nw[0] True samples of q[lo:hi], its last nw[1] at most, as
    (start, stop); None without."""
    for a, b in reversed(mask_runs(q[lo:hi])):
        if b - a >= nw[0]:
            return lo + max(a, b - nw[1]), lo + b
    return None


def _first_window(q, lo, hi, nw):
    """The first run of at least nw[0] True samples of q[lo:hi], its first nw[1] at most."""
    for a, b in mask_runs(q[lo:hi]):
        if b - a >= nw[0]:
            return lo + a, lo + min(b, a + nw[1])
    return None


def _one_slew(t, f, w, rate, wa, wb, noise):
    """(W (3,), F_A, F_B, S, sigma) of (T3) over windows wa, wb (sample ranges of one piece)."""
    (a0, a1), (b0, b1) = wa, wb
    i = np.arange(a0, b1 - 1)  # increments i -> i + 1
    k = np.where(i < a1, (i - a0 + 1) / (a1 - a0),
                 np.where(i < b0, 1.0, 1.0 - (i - b0 + 1) / (b1 - b0)))
    kdt = k * np.diff(t[a0:b1])
    c = np.zeros(b1 - a0)  # trapezoid: sample s gets (k dt)_(s-1) / 2 + (k dt)_s / 2
    c[:-1] += kdt / 2
    c[1:] += kdt / 2
    S = float(c @ rate[a0:b1])
    sigma_w, sigma_b, sigma_phi = noise
    var = (sigma_w ** 2 * float(c @ c) + (sigma_b * float(c.sum())) ** 2
           + sigma_phi ** 2 * (1.0 / (a1 - a0) + 1.0 / (b1 - b0)))
    sigma = max(math.sqrt(var) / abs(S), 1e-12) if S else math.inf
    return c @ w[a0:b1], f[a0:a1].mean(axis=0), f[b0:b1].mean(axis=0), S, sigma


# --- the fit -------------------------------------------------------------------------------------
def tilt_residuals(roll: float, yaw: float, beta: float, eq: TiltEquations):
    """(pose residuals (K,), slew residuals (J,)) of (T2) and (T3) at roll, yaw (rad) and the
    normal axis's accelerometer bias beta = b_n / g."""
    r = mounting_rotation(0.0, roll, yaw)
    m = r[2]
    b = np.array([0.0, 0.0, beta * G])
    fp = eq.pose_f - b
    pose = fp @ m / np.linalg.norm(fp, axis=1)
    if not eq.n_slews:
        return pose, np.zeros(0)
    fa, fb = (eq.slew_fa - b) @ r.T, (eq.slew_fb - b) @ r.T
    dphi = (theta_from_specific_force(fb[:, 0], fb[:, 1])
            - theta_from_specific_force(fa[:, 0], fa[:, 1]))
    return pose, (eq.slew_w @ m - dphi) / eq.slew_angle


@dataclass
class TiltFit:
    """Fitted roll and yaw (and normal-axis biases) of the 3-axis IMUs."""

    values: dict  # every tilt parameter fitted: deg (roll, yaw), m/s^2 (bias_n)
    se: dict  # their standard errors (NaN without redundancy)
    imus: dict  # key -> JSON-ready record: poses, slews, sensitivity, sigma, residual RMS (deg)
    notes: list[str] = field(default_factory=list)


def fit_tilt(equations: dict, names, start: dict, source: str = "calibration") -> TiltFit:
    """Fit the tilt parameters ``names`` (roll{i}, yaw{i}, bias_n{i}, tcp_roll, tcp_yaw,
    tcp_bias_n) IMU by IMU to ``equations`` (key -> :class:`TiltEquations`); the others are
    held at ``start`` (deg, m/s^2). InputError when an IMU's equations cannot determine what is
    asked (fewer equations than parameters, or a sensitivity below MIN_SENSITIVITY)."""
    names = set(names)
    fit = TiltFit({}, {}, {})
    for key in sorted({k for k in _keys(names)}, key=lambda k: (k == "tcp", k.rjust(4))):
        eq = equations.get(key)
        trio = tilt_names(key)
        free = [j for j, n in enumerate(trio) if n in names]
        if eq is None or eq.n_poses + eq.n_slews == 0:
            raise InputError(f"{source}: {', '.join(trio[j] for j in free)}: no still pose or "
                             f"slew of {imu_label(key)} with 3-axis data (f_n); record its normal "
                             "axis or leave roll and yaw out of --fit")
        x0 = np.array([math.radians(start.get(trio[0], 0.0)), math.radians(start.get(trio[1], 0.0)),
                       start.get(trio[2], 0.0) / G])
        x, se, info = _fit_one(eq, x0, free, key, source)
        note = info.pop("note", None)
        if note:
            fit.notes.append(note)
        scale = (math.degrees(1.0), math.degrees(1.0), G)
        for j in free:
            fit.values[trio[j]] = float(x[j] * scale[j])
            fit.se[trio[j]] = float(se[free.index(j)] * scale[j])
        fit.imus[key] = info
    return fit


def _keys(names):
    for n in names:
        if n in ("tcp_roll", "tcp_yaw", "tcp_bias_n"):
            yield "tcp"
        else:
            yield n.removeprefix("roll").removeprefix("yaw").removeprefix("bias_n")


def _fit_one(eq: TiltEquations, x0, free, key, source):
    """(full parameter vector, standard errors of the free ones, record) of one IMU."""
    sig = np.concatenate([eq.pose_sigma, eq.slew_sigma])

    def full(p):
        x = x0.copy()
        x[free] = p
        return x

    def raw(p):
        return np.concatenate(tilt_residuals(*full(p), eq))

    def jac(p, f=raw):
        cols = []
        for j in range(len(free)):
            e = np.zeros(len(free))
            e[j] = _STEP
            cols.append((f(p + e) - f(p - e)) / (2 * _STEP))
        return np.column_stack(cols)

    m, p = sig.size, len(free)
    _check_determined(jac(x0[free]), eq, free, key, source)
    res = least_squares(lambda q: raw(q) / sig, x0[free], jac=lambda q: jac(q) / sig[:, None],
                        method="lm" if m >= p else "trf", xtol=1e-14, ftol=1e-14)
    _check_determined(jac(res.x), eq, free, key, source)
    Jw = jac(res.x) / sig[:, None]
    chi2 = float(res.fun @ res.fun)
    s2 = chi2 / (m - p) if m > p else math.nan
    cov = np.linalg.inv(Jw.T @ Jw) * s2
    pose_r, slew_r = tilt_residuals(*full(res.x), eq)
    info = {"poses": eq.n_poses, "slews": eq.n_slews, "sensitivity": _sensitivity(jac(res.x))[0],
            "sigma": math.sqrt(s2) if m > p else None,
            "pose_rms_deg": _rms_deg(pose_r), "slew_rms_deg": _rms_deg(slew_r),
            "pose_noise_rms": _rms(pose_r / eq.pose_sigma) if eq.n_poses else None,
            "slew_noise_rms": _rms(slew_r / eq.slew_sigma) if eq.n_slews else None}
    if m == p:
        info["note"] = (f"{imu_label(key)}: {m} tilt equations for {p} parameters: exact, no "
                        "standard error; record more poses")
    return full(res.x), np.sqrt(np.diag(cov)), info


def _rms(v) -> float:
    return float(np.sqrt(np.mean(np.square(v)))) if np.size(v) else math.nan


def _rms_deg(v):
    return math.degrees(_rms(v)) if np.size(v) else None


def _sensitivity(J: np.ndarray) -> tuple[float, np.ndarray]:
    """(RMS sensitivity of the equations to the least determined combination, that combination:
    the right singular vector of J / sqrt(m) of its least singular value)."""
    m, p = J.shape
    if m < p:
        return 0.0, np.eye(p)[-1]
    s, V = np.linalg.svd(J / math.sqrt(m), full_matrices=False)[1:]
    return float(s[-1]), V[-1]


def _check_determined(J, eq, free, key, source):
    """InputError naming the undetermined angle when the equations cannot determine it."""
    m, p = J.shape
    sens, v = _sensitivity(J)
    least = MIN_SENSITIVITY_BIAS if 2 in free else MIN_SENSITIVITY
    if m >= p and sens >= least:
        return
    trio = tilt_names(key)
    phi = np.degrees(theta_from_specific_force(
        np.concatenate([eq.pose_f[:, 0], eq.slew_fa[:, 0]]),
        np.concatenate([eq.pose_f[:, 1], eq.slew_fa[:, 1]])))
    span = (f"an inclination of {phi.mean():.1f} deg" if np.ptp(phi) < 0.05 else
            f"inclinations {phi.min():.1f} to {phi.max():.1f} deg")
    where = f"{eq.n_poses} still pose(s) and {eq.n_slews} slew(s) see {imu_label(key)} at {span}"
    asked = ", ".join(trio[j] for j in free)
    if m < p:
        raise InputError(f"{source}: {where}: {m} equation(s) cannot determine the {p} parameters "
                         f"{asked}; record at least {p + 1} still poses at inclinations at least "
                         f"{'30' if 2 in free else '5'} deg apart, or leave them out of --fit")
    weak = [trio[j] for j, c in zip(free, v) if abs(c) >= 0.5] or [trio[free[int(np.argmax(
        np.abs(v)))]]]
    only = ""
    if free == [0, 1]:
        only = (f", only {trio[0]} cos(phi) - {trio[1]} sin(phi) at phi = "
                f"{np.median(phi):.1f} deg")
    spread = "30 deg apart, as bias_n is fitted" if 2 in free else (
        "5 deg apart (30 deg or more for small standard errors)")
    raise InputError(
        f"{source}: {where}: {' and '.join(weak)} not determined{only} (sensitivity "
        f"{sens:.3g}, at least {least:.3g} needed); record still poses with this segment at "
        f"inclinations at least {spread}, or leave {' and '.join(weak)} out of --fit (held at "
        "the boom file's [[imu]] value)")
