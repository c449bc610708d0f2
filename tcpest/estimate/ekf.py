"""Kalman filters of the boom's inertial sensors and the offline RTS smoother.

Beyond the paper's observer (section 4.2) and complementary filter (4.3): the paper names the
extended Kalman filter as the usual alternative; these EKFs are kinematic (no boom dynamics).

* ``ekf_attitude``: per segment an EKF on filterpy's ``ExtendedKalmanFilter`` with state
  (theta, b_g): the gyro model eq. (26) is the process (gyro as input), the 2-axis specific force
  ``f = g (sin theta, cos theta)`` (the nonlinear form of eq. 25) the measurement. y_T from the
  rigid-body kinematics eq. (22).
* ``ekf``: one EKF over the whole boom, state (theta_1..N, b_1..N, y_T, v_T, b_a). The segment
  gyros (eq. 26) and the TCP vertical acceleration of eq. (32) minus the bias b_a drive the
  process; the segment accelerometers and the kinematic height as the pseudo-measurement
  ``0 = y_T - y_kin(theta)`` (eq. 22) update it. It is the Kalman counterpart of eq. (33), with
  b_a estimated instead of high-passed away (observable only through the pseudo-measurement).
  R_kin is set from the wanted crossover w_c (accelerometer above, kinematics below):
  R_kin = q_a / (w_c^4 dt), q_a the TCP accelerometer noise density squared.
  Default update (``coupled = false``): Schmidt-Kalman blocks. The accelerometer rows correct
  (theta, b) only and the kinematic row (y, v, b_a) only; the Joseph form keeps P the true
  covariance of this estimate, cross-covariances included. Why: the translational
  accelerations of the mid-segment IMUs are coloured (pumping at 0.3 Hz), not white; in the
  joint update the gyro-integrated y_kin(theta) then looks as good as the accelerometer path at
  the pumping frequency and drags y_T along with its leak error (the joint filter's y_T equals
  y_kin at 0.3 Hz); with the blocks y_T follows the TCP accelerometer above w_c.
  ``coupled = true``: the textbook joint EKF update of all rows.
* ``ekf_rts``: the Rauch-Tung-Striebel smoother over the whole-boom EKF (offline, non-causal),
  by default over the joint (``coupled = true``) EKF: the RTS recursion is the smoother of the
  optimal filter of the model, which the Schmidt blocks are not.

Sample k: the update with the accelerometers of sample k gives the reported estimate, then the
gyro and TCP acceleration predict sample k + 1 with a first-order hold of the inputs (gyro: the
trapezoid (omega_k + omega_k+1) / 2; acceleration: exact double integral of the linear a_y
between samples k and k + 1). The Euler rule of eq. (27a) lags by half a sample, which the RTS
smoother turns into a visible phase error (0.9 % at 0.3 Hz and 100 Hz).
Reported sigmas add consider terms the filters cannot reduce: an unobservable segment
accelerometer offset (``accel_bias_std``, angle offset b/g) and the rigid-body model error of
y_kin (``kin_model_std``). Missing samples (NaN): accelerometer rows are skipped, a missing gyro
rate holds theta with extra process noise, a missing TCP sample integrates a_y = 0 with a large
acceleration variance. Log gaps restart the filters (``run_piecewise``).
The filterpy classes here are the reference; :mod:`tcpest.estimate.ekf_fast` runs the same
equations without per-step object overhead and is the default (tests: equal to 1e-9).
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter

from tcpest.jsonsafe import json_safe
from tcpest.conventions import G, theta_from_specific_force
from tcpest.errors import ConfigError, EstimatorError, InputError
from tcpest.estimate.kinematics import rigid_body_tcp
from tcpest.estimate.result import PipelineResult, run_piecewise

Figure = float | tuple[float, ...]


@dataclass(frozen=True)
class EkfParams:
    """Noise model and options of the three EKF pipelines (per-sample figures follow from dt).

    Sensor defaults are datasheet figures of a current automotive/industrial MEMS IMU class
    (Bosch BMI088: gyro 0.014 deg/s/sqrt(Hz), zero-rate offset +-1 deg/s; accelerometer
    175 ug/sqrt(Hz), offset +-20 mg); the paper gives no figures for its NGS1 sensors.
    """

    gyro_noise_density: Figure = 2.44e-4  # rad/s/sqrt(Hz) (0.014 deg/s/sqrt(Hz)); or per segment
    gyro_bias_rw: float = 1e-5  # rad/s/sqrt(s), random walk of the gyro bias
    gyro_bias_init_std: float = 0.0175  # rad/s (1 deg/s), prior std of the gyro bias
    accel_noise_density: Figure = 1.72e-3  # m/s^2/sqrt(Hz) (175 ug/sqrt(Hz)); or per segment
    tcp_accel_noise_density: float | None = None  # m/s^2/sqrt(Hz); None: accel_noise_density
    trans_accel_std: float = 0.1  # m/s^2, segment IMU translational acceleration as white noise
    adaptive_gain: float = 1.0  # 1, R += adaptive_gain * max(0, ||f| - g| - deadband)^2 per axis
    adaptive_deadband: float = 0.05  # m/s^2, |f| - g tolerated without inflation (offsets, noise)
    height_crossover: float = 0.5  # rad/s, ekf: accelerometer above, kinematics below (sets R_kin)
    coupled: bool | None = None  # joint update (True) or Schmidt blocks (False); None: ekf False, ekf_rts True
    accel_bias_std: float = 0.03  # m/s^2, unobservable segment accel offset (reported sigma only)
    kin_model_std: float = 0.03  # m, unknown offset of y_kin vs the flexible boom (reported sigma)
    tcp_accel_bias_rw: float = 1e-4  # m/s^2/sqrt(s), random walk of the TCP accel bias
    tcp_accel_bias_init_std: float = 0.2  # m/s^2 (20 mg), prior std of the TCP accel bias
    theta_init_std: float = 0.2  # rad, prior std of theta (initial value: eq. 25 at sample 0)
    height_init_std: float = 1.0  # m, prior std of y_T (initial value: y_kin)
    velocity_init_std: float = 0.1  # m/s, prior std of v_T (initial value 0)
    missing_rate_std: float = 0.1  # rad/s, a NaN gyro sample: theta held, this much process noise
    missing_accel_std: float = 1.0  # m/s^2, a NaN TCP accel sample: a_y = 0, this much noise
    static_noise: str | tuple[float, float] | None = None  # None, "auto" or (t0, t1) in s
    static_window: float = 5.0  # s, window length of the automatic static-stretch search
    implementation: str = "fast"  # "fast" (tcpest.estimate.ekf_fast) or "filterpy" (reference)


def ekf_params(params: dict | EkfParams | None, where: str = "ekf") -> EkfParams:
    """Validate a params table (dict from the params file) into :class:`EkfParams`."""
    if isinstance(params, EkfParams):
        return params
    params = dict(params or {})
    names = {f.name for f in fields(EkfParams)}
    unknown = sorted(set(params) - names)
    if unknown:
        raise ConfigError(f"[{where}]: unknown key(s) {', '.join(unknown)}; "
                          f"allowed: {', '.join(sorted(names))}")
    out = {}
    for key, val in params.items():
        if key == "implementation":
            if val not in ("fast", "filterpy"):
                raise ConfigError(f"[{where}].implementation must be \"fast\" or \"filterpy\", got {val!r}")
        elif key == "static_noise":
            if val is None or val == "auto":
                pass
            elif (isinstance(val, (list, tuple)) and len(val) == 2
                  and all(isinstance(v, (int, float)) for v in val) and val[1] > val[0]):
                val = (float(val[0]), float(val[1]))
            else:
                raise ConfigError(f"[{where}].static_noise must be \"auto\" or [t0, t1] with "
                                  f"t1 > t0 in s, got {val!r}")
        elif key in ("gyro_noise_density", "accel_noise_density") and isinstance(val, (list, tuple)):
            if not val or not all(isinstance(v, (int, float)) and v > 0 for v in val):
                raise ConfigError(f"[{where}].{key} must be a positive number or a list of them, got {val!r}")
            val = tuple(float(v) for v in val)
        elif key == "tcp_accel_noise_density" and val is None:
            pass
        elif key == "coupled":
            if val is not None and not isinstance(val, bool):
                raise ConfigError(f"[{where}].coupled must be true or false, got {val!r}")
        else:
            if not isinstance(val, (int, float)) or isinstance(val, bool) or not math.isfinite(val):
                raise ConfigError(f"[{where}].{key} must be a number, got {val!r}")
            if val < 0 or (val == 0 and key in ("static_window", "height_crossover", "theta_init_std",
                                                "gyro_noise_density", "accel_noise_density",
                                                "gyro_bias_init_std", "height_init_std",
                                                "velocity_init_std", "tcp_accel_bias_init_std",
                                                "tcp_accel_noise_density")):
                raise ConfigError(f"[{where}].{key} must be positive, got {val!r}")
            val = float(val)
        out[key] = val
    return EkfParams(**out)


# ---------------------------------------------------------------------------------------------
# Per-sample noise figures


@dataclass(frozen=True)
class FilterNoise:
    """Per-sample noise figures of the filters at sample period dt (from :class:`EkfParams`)."""

    dt: float  # s
    q_theta: np.ndarray  # (N,) rad^2, gyro white noise integrated over one sample
    q_bias: np.ndarray  # (N,) (rad/s)^2 per sample, gyro bias random walk
    r_f: np.ndarray  # (N,) (m/s^2)^2 per axis: accelerometer noise + translational acceleration
    adaptive_gain: float  # 1
    adaptive_deadband: float  # m/s^2
    r_kin: float  # m^2, kinematic height pseudo-measurement
    var_acc: float  # (m/s^2)^2, TCP vertical acceleration noise per sample
    q_ba: float  # (m/s^2)^2 per sample, TCP accel bias random walk
    p0_theta: float  # rad^2
    p0_bias: float  # (rad/s)^2
    p0_y: float  # m^2
    p0_v: float  # (m/s)^2
    p0_ba: float  # (m/s^2)^2
    q_missing_theta: float  # rad^2 added when a gyro sample is missing
    var_acc_missing: float  # (m/s^2)^2 used when a TCP accel sample is missing
    coupled: bool = False  # joint EKF update; False: Schmidt blocks (theta, b) / (y, v, b_a)

    def r_accel(self, f_xi, f_zeta, i):
        """Per-axis measurement variance of segment i with the adaptive inflation."""
        dev = np.maximum(np.abs(np.hypot(f_xi, f_zeta) - G) - self.adaptive_deadband, 0.0)
        return self.r_f[i] + self.adaptive_gain * dev * dev

    def crossover(self) -> float:
        """Crossover (rad/s) of height-from-acceleration vs kinematics: (q_c / r_c)^(1/4)."""
        q_c = self.var_acc * self.dt
        r_c = self.r_kin * self.dt
        return float((q_c / r_c) ** 0.25)


def _per_segment(val, n, name):
    arr = np.broadcast_to(np.asarray(val, dtype=float), (n,)) if np.ndim(val) == 0 else np.asarray(val, float)
    if arr.shape != (n,):
        raise ConfigError(f"ekf: {name} has {arr.shape[0]} values but the log has {n} segments; "
                          "give one value or one per segment")
    return np.array(arr, dtype=float)


def filter_noise(p: EkfParams, dt: float, n_segments: int) -> FilterNoise:
    """Per-sample figures: white noise of density D gives std D/sqrt(dt) per sample."""
    gyro_d = _per_segment(p.gyro_noise_density, n_segments, "gyro_noise_density")
    acc_d = _per_segment(p.accel_noise_density, n_segments, "accel_noise_density")
    tcp_d = float(np.mean(acc_d)) if p.tcp_accel_noise_density is None else p.tcp_accel_noise_density
    return FilterNoise(
        dt=dt,
        q_theta=gyro_d ** 2 * dt,
        q_bias=np.full(n_segments, p.gyro_bias_rw ** 2 * dt),
        r_f=acc_d ** 2 / dt + p.trans_accel_std ** 2,
        adaptive_gain=p.adaptive_gain,
        adaptive_deadband=p.adaptive_deadband,
        r_kin=_r_kin(p, dt, n_segments),
        var_acc=tcp_d ** 2 / dt,
        q_ba=p.tcp_accel_bias_rw ** 2 * dt,
        p0_theta=p.theta_init_std ** 2,
        p0_bias=p.gyro_bias_init_std ** 2,
        p0_y=p.height_init_std ** 2,
        p0_v=p.velocity_init_std ** 2,
        p0_ba=p.tcp_accel_bias_init_std ** 2,
        q_missing_theta=(p.missing_rate_std * dt) ** 2,
        var_acc_missing=p.missing_accel_std ** 2,
        coupled=bool(p.coupled),
    )


def _r_kin(p: EkfParams, dt: float, n_segments: int) -> float:
    """Per-sample variance of the kinematic pseudo-measurement giving the crossover w_c:
    for white acceleration noise q_c and position noise r_c the filter's natural frequency is
    (q_c / r_c)^(1/4), so r_c = q_c / w_c^4 and R_kin = r_c / dt."""
    acc_d = _per_segment(p.accel_noise_density, n_segments, "accel_noise_density")
    tcp_d = float(np.mean(acc_d)) if p.tcp_accel_noise_density is None else p.tcp_accel_noise_density
    return tcp_d ** 2 / p.height_crossover ** 4 / dt


# ---------------------------------------------------------------------------------------------
# Static-stretch noise estimation


def estimate_static_noise(log, window: float = 5.0, time_range=None) -> dict:
    """Noise of gyros and accelerometers from a static stretch of the log.

    ``time_range`` (t0, t1) in s, or None: the gap-free window of ``window`` s (step window/2)
    whose summed variance of every gyro and every |f| (normalised by the default figures) is
    smallest. Returns per-sample stds, the equivalent densities (std * sqrt(dt)), the mean gyro
    rate in the window (the gyro bias if the boom stood still) and whether it looks static:
    every std within 3x the default sensor figures of :class:`EkfParams` at the log's rate.
    """
    dt = log.dt
    N = log.n_segments
    ref = EkfParams()
    gyro_ref = float(np.max(ref.gyro_noise_density)) / math.sqrt(dt)  # rad/s per sample
    acc_ref = float(np.max(ref.accel_noise_density)) / math.sqrt(dt)  # m/s^2 per sample
    if time_range is not None:
        t0, t1 = time_range
        idx = np.flatnonzero((log.t >= t0) & (log.t <= t1))
        if idx.size < 10:
            raise ConfigError(f"{log.meta.source}: static_noise range [{t0}, {t1}] s holds "
                              f"{idx.size} samples; give a range inside the log "
                              f"({log.t[0]:.3f}..{log.t[-1]:.3f} s) with at least 10 samples")
        for g in log.meta.gaps:
            if idx[0] < g.index <= idx[-1]:
                raise ConfigError(f"{log.meta.source}: static_noise range [{t0}, {t1}] s spans the "
                                  f"gap at {g.t_before:.3f} s; choose a gap-free range")
        sl = slice(int(idx[0]), int(idx[-1]) + 1)
        detected = False
    else:
        w = max(10, int(round(window / dt)))
        chans = [log.omega[:, i] / gyro_ref for i in range(N)]
        chans += [np.hypot(log.f_xi[:, i], log.f_zeta[:, i]) / acc_ref for i in range(N)]
        if log.has_tcp:
            chans.append(np.hypot(log.tcp_f_xi, log.tcp_f_zeta) / acc_ref)
        X = np.column_stack(chans)
        best = None
        for piece in log.pieces():
            Xp = X[piece]
            if Xp.shape[0] < w:
                continue
            Xp = Xp - np.nanmean(Xp, axis=0)
            c1 = np.concatenate([np.zeros((1, Xp.shape[1])), np.cumsum(Xp, axis=0)])
            c2 = np.concatenate([np.zeros((1, Xp.shape[1])), np.cumsum(Xp * Xp, axis=0)])
            starts = np.arange(0, Xp.shape[0] - w + 1, max(1, w // 2))
            s1 = c1[starts + w] - c1[starts]
            s2 = c2[starts + w] - c2[starts]
            score = np.sum(s2 / w - (s1 / w) ** 2, axis=1)
            score[~np.isfinite(score)] = np.inf
            j = int(np.argmin(score))
            if np.isfinite(score[j]) and (best is None or score[j] < best[0]):
                best = (score[j], piece.start + starts[j])
        if best is None:
            raise InputError(f"{log.meta.source}: no gap-free, NaN-free stretch of {window} s for the "
                             "static noise estimate; give static_noise = [t0, t1] or a shorter window")
        sl = slice(best[1], best[1] + w)
        detected = True
    om = log.omega[sl]
    gyro_std = np.nanstd(om, axis=0)
    acc_std = np.sqrt(0.5 * (np.nanvar(log.f_xi[sl], axis=0) + np.nanvar(log.f_zeta[sl], axis=0)))
    out = {
        "window_s": [float(log.t[sl][0]), float(log.t[sl][-1])],
        "detected": detected,
        "samples": int(om.shape[0]),
        "gyro_std": gyro_std.tolist(),  # rad/s per sample
        "accel_std": acc_std.tolist(),  # m/s^2 per sample and axis
        "gyro_noise_density": (gyro_std * math.sqrt(dt)).tolist(),  # rad/s/sqrt(Hz)
        "accel_noise_density": (acc_std * math.sqrt(dt)).tolist(),  # m/s^2/sqrt(Hz)
        "gyro_mean": np.nanmean(om, axis=0).tolist(),  # rad/s
    }
    if log.has_tcp:
        tstd = math.sqrt(0.5 * (np.nanvar(log.tcp_f_xi[sl]) + np.nanvar(log.tcp_f_zeta[sl])))
        out["tcp_accel_std"] = tstd
        out["tcp_accel_noise_density"] = tstd * math.sqrt(dt)
    # "static" if the quietest window is within 3x the default sensor figures
    out["static"] = bool(np.all(gyro_std < 3 * gyro_ref) and np.all(acc_std < 3 * acc_ref))
    if not out["static"]:
        out["warning"] = (f"the static-noise window {out['window_s'][0]:.1f}-{out['window_s'][1]:.1f} s "
                          "still moves (std > 3x the default sensor figures): the estimated noise "
                          "figures are upper bounds; give a static time range with static_noise = [t0, t1]")
    return out


def apply_static_noise(p: EkfParams, log) -> tuple[EkfParams, dict | None]:
    """Replace the noise densities by the static-stretch estimate if ``p.static_noise`` asks."""
    if p.static_noise is None:
        return p, None
    est = estimate_static_noise(log, p.static_window,
                                None if p.static_noise == "auto" else p.static_noise)
    floor = 1e-9  # a perfectly noise-free stretch (synthetic data) must not give zero variance
    upd = {"gyro_noise_density": tuple(max(v, floor) for v in est["gyro_noise_density"]),
           "accel_noise_density": tuple(max(v, floor) for v in est["accel_noise_density"])}
    if "tcp_accel_noise_density" in est:
        upd["tcp_accel_noise_density"] = max(est["tcp_accel_noise_density"], floor)
    return EkfParams(**{**asdict(p), **upd}), est


# ---------------------------------------------------------------------------------------------
# Normalised innovation squared


def nis_summary(nis, dof) -> dict:
    """Mean NIS and the fraction of samples inside the two-sided chi-square 95 % interval.

    ``dof`` scalar or per sample (measurements used). Also the 95 % interval of the mean NIS
    over all samples (n * mean ~ chi2(sum dof)) for a consistency test of the whole run.
    """
    from scipy.stats import chi2

    nis = np.asarray(nis, float)
    dof = np.broadcast_to(np.asarray(dof, float), nis.shape)
    ok = np.isfinite(nis) & (dof > 0)
    if not ok.any():
        return {"samples": 0}
    nis, dof = nis[ok], dof[ok]
    levels, inverse = np.unique(dof, return_inverse=True)  # few distinct row counts
    lo = chi2.ppf(0.025, levels)[inverse]
    hi = chi2.ppf(0.975, levels)[inverse]
    total = float(dof.sum())
    return {
        "samples": int(nis.size),
        "dof": float(dof.mean()),
        "mean": float(nis.mean()),
        "expected_mean": float(dof.mean()),
        "fraction_inside_95": float(np.mean((nis >= lo) & (nis <= hi))),
        "fraction_above_95": float(np.mean(nis > hi)),
        "per_sample_bounds_95": [float(lo.mean()), float(hi.mean())],
        "mean_bounds_95": [float(chi2.ppf(0.025, total) / nis.size),
                           float(chi2.ppf(0.975, total) / nis.size)],
    }


# ---------------------------------------------------------------------------------------------
# filterpy reference implementations


def _finite(*vals) -> bool:
    return all(math.isfinite(v) for v in vals)


def _first_theta(f_xi, f_zeta) -> float:
    ok = np.flatnonzero(np.isfinite(f_xi) & np.isfinite(f_zeta))
    return 0.0 if ok.size == 0 else float(theta_from_specific_force(f_xi[ok[0]], f_zeta[ok[0]]))


class AttitudeEKF(ExtendedKalmanFilter):
    """EKF on x = (theta, b_g) of one IMU: eq. (26) as process, f = g (sin, cos) as measurement."""

    def __init__(self, dt: float, q_theta: float, q_bias: float):
        super().__init__(dim_x=2, dim_z=2)
        self.dt = dt
        self.F = np.array([[1.0, -dt], [0.0, 1.0]])
        self.Q = np.diag([q_theta, q_bias])

    def predict_x(self, u=0):
        """theta_{k+1} = theta_k + T (u - b_k), b_{k+1} = b_k (eq. 26); u the step rate."""
        theta, b = self.x[0, 0], self.x[1, 0]
        self.x = np.array([[theta + self.dt * (u - b)], [b]])

    @staticmethod
    def hx(x):
        """Specific force of a sensor at rest at inclination theta: g (sin theta, cos theta)."""
        return np.array([[G * math.sin(x[0, 0])], [G * math.cos(x[0, 0])]])

    @staticmethod
    def jacobian(x):
        return np.array([[G * math.cos(x[0, 0]), 0.0], [-G * math.sin(x[0, 0]), 0.0]])


def attitude_ekf_filterpy(f_xi, f_zeta, omega, noise: FilterNoise, i: int) -> dict:
    """Run :class:`AttitudeEKF` on segment i (0-based) sample by sample (reference).

    omega: gyro samples; the step rates of :func:`step_rates` drive the prediction.
    """
    n = f_xi.shape[0]
    omega = step_rates(omega)
    ekf = AttitudeEKF(noise.dt, noise.q_theta[i], noise.q_bias[i])
    ekf.x = np.array([[_first_theta(f_xi, f_zeta)], [0.0]])
    ekf.P = np.diag([noise.p0_theta, noise.p0_bias])
    out = {k: np.empty(n) for k in ("theta", "bias", "var_theta", "var_bias", "nis")}
    dof = np.zeros(n)
    Q = ekf.Q.copy()
    Q_missing = Q + np.diag([noise.q_missing_theta, 0.0])
    for k in range(n):
        fx, fz = float(f_xi[k]), float(f_zeta[k])
        if _finite(fx, fz):
            r = float(noise.r_accel(fx, fz, i))
            ekf.update(np.array([[fx], [fz]]), AttitudeEKF.jacobian, AttitudeEKF.hx, R=np.eye(2) * r)
            out["nis"][k] = (ekf.y.T @ ekf.SI @ ekf.y).item()
            dof[k] = 2
        else:
            out["nis"][k] = np.nan
        out["theta"][k], out["bias"][k] = ekf.x[0, 0], ekf.x[1, 0]
        out["var_theta"][k], out["var_bias"][k] = ekf.P[0, 0], ekf.P[1, 1]
        if k < n - 1:
            w = float(omega[k])
            if math.isfinite(w):
                ekf.Q = Q
                ekf.predict(u=w)
            else:
                ekf.Q = Q_missing
                ekf.predict(u=ekf.x[1, 0])
    out["dof"] = dof
    return out


def step_rates(omega):
    """Gyro rate over [t_k, t_k+1]: (omega_k + omega_k+1) / 2; one end NaN: the other; both: NaN.

    omega (n, ...) rad/s; row n - 1 (no step after it) repeats omega_{n-1}.
    """
    om = np.asarray(omega, float)
    nxt = np.concatenate([om[1:], om[-1:]], axis=0)
    out = 0.5 * (om + nxt)
    out = np.where(np.isfinite(om) & ~np.isfinite(nxt), om, out)
    return np.where(~np.isfinite(om) & np.isfinite(nxt), nxt, out)


def step_tcp(tcp_f_xi, tcp_f_zeta):
    """TCP specific force at both ends of each step, (fx0, fz0, fx1, fz1, ok) arrays (n,).

    A missing end takes the other end's value; ok is False when both are missing.
    """
    fx0, fz0 = np.asarray(tcp_f_xi, float), np.asarray(tcp_f_zeta, float)
    fx1, fz1 = np.append(fx0[1:], fx0[-1]), np.append(fz0[1:], fz0[-1])
    ok0 = np.isfinite(fx0) & np.isfinite(fz0)
    ok1 = np.isfinite(fx1) & np.isfinite(fz1)
    fx0, fz0 = np.where(ok0, fx0, fx1), np.where(ok0, fz0, fz1)
    fx1, fz1 = np.where(ok1, fx1, fx0), np.where(ok1, fz1, fz0)
    return fx0, fz0, fx1, fz1, ok0 | ok1


def accel_step(thN, fx0, fz0, fx1, fz1):
    """a_y of eq. (32) at both ends of a step, rotated by theta_N, and their theta_N derivatives."""
    s, c = math.sin(thN), math.cos(thN)
    return (fx0 * s + fz0 * c - G, fx1 * s + fz1 * c - G, fx0 * c - fz0 * s, fx1 * c - fz1 * s)


class BoomEKF(ExtendedKalmanFilter):
    """Whole-boom EKF, x = (theta_1..N, b_1..N, y_T, v_T, b_a),
    u = (rate_1..N, f_T,xi(k), f_T,zeta(k), f_T,xi(k+1), f_T,zeta(k+1)).

    Process: eq. (26) per segment; y_T, v_T integrate a_y - b_a with a_y of eq. (32) taken at
    theta_N (the TCP IMU sits on the last segment), linear between the samples. Measurements: g (sin theta_i, cos theta_i) per
    segment and the pseudo-measurement y_T - y_kin(theta) = 0 (eq. 22).
    """

    def __init__(self, lengths, base_height: float, noise: FilterNoise):
        L = np.asarray(lengths, float)
        N = L.size
        super().__init__(dim_x=2 * N + 3, dim_z=2 * N + 1)
        self.N, self.L, self.h0, self.dt = N, L, base_height, noise.dt
        self.iy, self.iv, self.iba = 2 * N, 2 * N + 1, 2 * N + 2
        self.Q = process_noise_boom(noise, N)

    def accel_input(self, u):
        """(a_0, a_1, da_0, da_1): a_y at both ends of the step at the current theta_N."""
        N = self.N
        return accel_step(self.x[N - 1, 0], u[N], u[N + 1], u[N + 2], u[N + 3])

    def theta_sensitivity(self, u):
        """(d y_k+1 / d theta_N, d v_k+1 / d theta_N) of the step."""
        _, _, d0, d1 = self.accel_input(u)
        return self.dt * self.dt * (2 * d0 + d1) / 6, 0.5 * self.dt * (d0 + d1)

    def set_jacobian(self, u):
        """F = d f / d x at the current estimate and input u (call before predict)."""
        self.F = transition_jacobian(self.N, self.dt, *self.theta_sensitivity(u))

    def predict_x(self, u=0):
        """theta += T (rate - b); y += T v + T^2 (2 a_0 + a_1) / 6 - T^2 b_a / 2;
        v += T (a_0 + a_1) / 2 - T b_a (exact for a_y linear over the step)."""
        N, dt = self.N, self.dt
        x = self.x[:, 0].copy()
        a0, a1, _, _ = self.accel_input(u)
        ba = x[self.iba]
        x[:N] = x[:N] + dt * (u[:N] - x[N:2 * N])
        y, v = x[self.iy], x[self.iv]
        x[self.iy] = y + dt * v + dt * dt * (2 * a0 + a1) / 6 - 0.5 * dt * dt * ba
        x[self.iv] = v + 0.5 * dt * (a0 + a1) - dt * ba
        self.x = x[:, None]

    def hx(self, x, seg, kin=True):
        th = x[:self.N, 0]
        z = [v for i in seg for v in (G * math.sin(th[i]), G * math.cos(th[i]))]
        if kin:
            z.append(x[self.iy, 0] - self.h0 - float(self.L @ np.sin(th)))
        return np.array(z)[:, None]

    def update_schmidt(self, z, seg, kin: bool, R, updated) -> float:
        """Schmidt-Kalman update: only the states ``updated`` (bool mask) are corrected, the
        others are consider states (gain rows zero); the Joseph form keeps P the covariance of
        this suboptimal estimate. Returns the normalised innovation squared."""
        H = self.jacobian(self.x, seg, kin)
        y = np.asarray(z, float)[:, None] - self.hx(self.x, seg, kin)
        PHt = self.P @ H.T
        S = H @ PHt + R
        SI = np.linalg.inv(S)
        K = PHt @ SI
        K[~updated] = 0.0
        I_KH = np.eye(self.dim_x) - K @ H
        self.x = self.x + K @ y
        self.P = I_KH @ self.P @ I_KH.T + K @ R @ K.T
        return (y.T @ SI @ y).item()

    def jacobian(self, x, seg, kin=True):
        th = x[:self.N, 0]
        H = np.zeros((2 * len(seg) + int(kin), self.dim_x))
        for j, i in enumerate(seg):
            H[2 * j, i] = G * math.cos(th[i])
            H[2 * j + 1, i] = -G * math.sin(th[i])
        if kin:
            H[-1, :self.N] = -self.L * np.cos(th)
            H[-1, self.iy] = 1.0
        return H


def transition_jacobian(N: int, dt: float, fy: float, fv: float) -> np.ndarray:
    """F_k of the whole-boom EKF; fy, fv = d y_k+1 / d theta_N, d v_k+1 / d theta_N."""
    d = 2 * N + 3
    iy, iv, iba = 2 * N, 2 * N + 1, 2 * N + 2
    F = np.eye(d)
    F[np.arange(N), N + np.arange(N)] = -dt
    F[iy, iv] = dt
    F[iy, iba] = -0.5 * dt * dt
    F[iv, iba] = -dt
    F[iy, N - 1] = fy
    F[iv, N - 1] = fv
    return F


def process_noise_boom(noise: FilterNoise, N: int, acc_var: float | None = None) -> np.ndarray:
    """Q of the whole-boom EKF: gyro noise, bias walks, white TCP acceleration noise on (y, v)."""
    d = 2 * N + 3
    iy, iv, iba = 2 * N, 2 * N + 1, 2 * N + 2
    dt = noise.dt
    va = noise.var_acc if acc_var is None else acc_var
    Q = np.zeros((d, d))
    Q[np.arange(N), np.arange(N)] = noise.q_theta
    Q[N + np.arange(N), N + np.arange(N)] = noise.q_bias
    Q[iy, iy] = va * dt ** 4 / 4
    Q[iy, iv] = Q[iv, iy] = va * dt ** 3 / 2
    Q[iv, iv] = va * dt ** 2
    Q[iba, iba] = noise.q_ba
    return Q


def boom_initial_state(f_xi, f_zeta, lengths, base_height, noise: FilterNoise):
    """x0 (theta from eq. 25 at the first valid sample, y = y_kin, rest 0) and diagonal P0."""
    N = f_xi.shape[1]
    th0 = np.array([_first_theta(f_xi[:, i], f_zeta[:, i]) for i in range(N)])
    x0 = np.zeros(2 * N + 3)
    x0[:N] = th0
    x0[2 * N] = rigid_body_tcp(th0, lengths, base_height)[1]
    P0 = np.diag(np.concatenate([np.full(N, noise.p0_theta), np.full(N, noise.p0_bias),
                                 [noise.p0_y, noise.p0_v, noise.p0_ba]]))
    return x0, P0


def boom_ekf_filterpy(f_xi, f_zeta, omega, tcp_f_xi, tcp_f_zeta, lengths, base_height,
                      noise: FilterNoise, store: bool = False) -> dict:
    """Run :class:`BoomEKF` sample by sample (reference).

    Returns x (n, d) filtered, var (n, d) filtered variances, nis (n,), dof (n,) and with
    ``store`` also P (n, d, d), x_prior, P_prior (prediction of sample k from k - 1; entry 0 is
    the prior) and fy, fv (n,) for the Jacobians F_k (k -> k + 1). omega are the gyro samples
    (the step rates of :func:`step_rates` are formed here).
    """
    n, N = f_xi.shape
    ekf = BoomEKF(lengths, base_height, noise)
    x0, P0 = boom_initial_state(f_xi, f_zeta, lengths, base_height, noise)
    ekf.x, ekf.P = x0[:, None].copy(), P0.copy()
    d = ekf.dim_x
    Q = ekf.Q.copy()
    out = {"x": np.empty((n, d)), "var": np.empty((n, d)), "nis": np.empty(n), "dof": np.zeros(n)}
    if store:
        out.update(P=np.empty((n, d, d)), x_prior=np.empty((n, d)), P_prior=np.empty((n, d, d)),
                   fy=np.zeros(n), fv=np.zeros(n))
        out["x_prior"][0], out["P_prior"][0] = x0, P0
    rates = step_rates(omega)
    fx0, fz0, fx1, fz1, tcp_ok = step_tcp(tcp_f_xi, tcp_f_zeta)
    attitude_states = np.arange(d) < 2 * N
    for k in range(n):
        seg = [i for i in range(N) if _finite(f_xi[k, i], f_zeta[k, i])]
        z = [v for i in seg for v in (f_xi[k, i], f_zeta[k, i])]
        r = [float(noise.r_accel(f_xi[k, i], f_zeta[k, i], i)) for i in seg for _ in (0, 1)]
        if not noise.coupled:  # segment accelerometers -> (theta, b); then y_kin -> (y, v, b_a)
            nis = 0.0
            if seg:
                nis = ekf.update_schmidt(z, seg, False, np.diag(r), attitude_states)
            nis += ekf.update_schmidt([0.0], [], True, np.array([[noise.r_kin]]), ~attitude_states)
        else:  # one joint EKF update of all rows (filterpy)
            ekf.update(np.array(z + [0.0])[:, None], ekf.jacobian, ekf.hx, R=np.diag(r + [noise.r_kin]),
                       args=(seg,), hx_args=(seg,))
            nis = (ekf.y.T @ ekf.SI @ ekf.y).item()
        out["nis"][k] = nis
        out["dof"][k] = len(z) + 1
        out["x"][k] = ekf.x[:, 0]
        out["var"][k] = np.diag(ekf.P)
        if store:
            out["P"][k] = ekf.P
        if k == n - 1:
            break
        w = rates[k].copy()
        q_extra = np.zeros(d)
        bad = ~np.isfinite(w)
        w[bad] = ekf.x[N:2 * N, 0][bad]
        q_extra[:N][bad] = noise.q_missing_theta
        if tcp_ok[k]:
            f = [fx0[k], fz0[k], fx1[k], fz1[k]]
            ekf.Q = Q + np.diag(q_extra)
        else:  # no TCP sample: integrate a_y = 0 with a large acceleration uncertainty
            th = ekf.x[N - 1, 0]
            f = [G * math.sin(th), G * math.cos(th)] * 2
            ekf.Q = process_noise_boom(noise, N, noise.var_acc_missing) + np.diag(q_extra)
        u = np.concatenate([w, f])
        ekf.set_jacobian(u)
        if store:
            out["fy"][k], out["fv"][k] = ekf.theta_sensitivity(u)
        ekf.predict(u=u)
        if store:
            out["x_prior"][k + 1], out["P_prior"][k + 1] = ekf.x[:, 0], ekf.P
    return out


# ---------------------------------------------------------------------------------------------
# Rauch-Tung-Striebel smoother


def rts_smoother(x_post, P_post, x_prior, P_prior, F):
    """Backward pass of the Rauch-Tung-Striebel smoother over a (linearised) Kalman filter.

    x_post, P_post: filtered (n, d), (n, d, d); x_prior, P_prior: predictions of sample k from
    k - 1 (index 0 unused); F: (n, d, d) array or callable k -> F_k, the Jacobian of the
    transition k -> k + 1 at x_post[k]. C_k = P_k F_k^T P_{k+1|k}^-1,
    x_s,k = x_k + C_k (x_s,k+1 - x_{k+1|k}), P_s,k = P_k + C_k (P_s,k+1 - P_{k+1|k}) C_k^T.
    """
    n = x_post.shape[0]
    xs = np.array(x_post, dtype=float, copy=True)
    Ps = np.array(P_post, dtype=float, copy=True)
    Fk = F if callable(F) else (lambda k: F[k])
    solve = np.linalg.solve
    for k in range(n - 2, -1, -1):
        # C^T = P_prior^-1 F P_post (P symmetric)
        C = solve(P_prior[k + 1], Fk(k) @ P_post[k]).T
        xs[k] = x_post[k] + C @ (xs[k + 1] - x_prior[k + 1])
        Ps[k] = P_post[k] + C @ (Ps[k + 1] - P_prior[k + 1]) @ C.T
    return xs, Ps


# ---------------------------------------------------------------------------------------------
# Pipelines


def _setup(log, boom, params, where):
    boom.check_segments(log.n_segments, f"log {log.meta.source}")
    p = ekf_params(params, where)
    p_used, static = apply_static_noise(p, log)
    return p, p_used, static


def _info(p, p_used, static, noise: FilterNoise, extra: dict) -> dict:
    info = {"parameters": json_safe(asdict(p)),
            "noise_used": {"gyro_noise_density": json_safe(p_used.gyro_noise_density),
                           "accel_noise_density": json_safe(p_used.accel_noise_density),
                           "tcp_accel_noise_density": p_used.tcp_accel_noise_density,
                           "per_sample_gyro_std": np.sqrt(noise.q_theta / noise.dt ** 2).tolist(),
                           "per_sample_accel_meas_std": np.sqrt(noise.r_f).tolist()},
            "noise_source": "static stretch of the log" if static else "defaults / params file"}
    if static:
        info["static_noise_estimate"] = static
    info.update(extra)
    return info


def _consider_var(p: EkfParams, theta, L):
    """Variances the filters cannot reduce, added to the reported sigmas (consider terms).

    A constant segment accelerometer offset b reads as the angle offset b/g (DC gain 1 to the
    estimate; unobservable without large rotations); the rigid-body model error of y_kin passes
    to y_T with DC gain 1. Returns (var_theta (scalar), var_y (n,)).
    """
    var_th = (p.accel_bias_std / G) ** 2
    var_y = np.sum((L * np.cos(theta)) ** 2, axis=1) * var_th + p.kin_model_std ** 2
    return var_th, var_y


def _attitude_piece(log, boom, p, noise):
    N = log.n_segments
    if p.implementation == "fast":
        from tcpest.estimate.ekf_fast import attitude_ekf_fast as run
    else:
        run = attitude_ekf_filterpy
    outs = [run(log.f_xi[:, i], log.f_zeta[:, i], log.omega[:, i], noise, i) for i in range(N)]
    theta = np.column_stack([o["theta"] for o in outs])
    var_th = np.column_stack([o["var_theta"] for o in outs])
    L = np.asarray(boom.segment_lengths)
    x_tcp, y_tcp = rigid_body_tcp(theta, L, boom.base_height)
    c_th, c_y = _consider_var(p, theta, L)
    sig_y = np.sqrt(np.sum((L * np.cos(theta)) ** 2 * var_th, axis=1) + c_y)
    nis = np.sum([np.nan_to_num(o["nis"]) for o in outs], axis=0)
    dof = np.sum([o["dof"] for o in outs], axis=0)
    nis[dof == 0] = np.nan
    ch = {}
    for i, o in enumerate(outs, 1):
        ch[f"bias{i}"] = o["bias"]
    for i, o in enumerate(outs, 1):
        ch[f"sigma_theta{i}"] = np.sqrt(o["var_theta"] + c_th)
    ch["sigma_y_tcp"] = sig_y
    ch["nis"] = nis
    ch["nis_dof"] = dof
    for i, o in enumerate(outs, 1):
        ch[f"nis{i}"] = o["nis"]
    return PipelineResult(name="ekf_attitude", t=log.t, y_tcp=y_tcp, x_tcp=x_tcp, theta=theta,
                          channels=ch, info={})


def _finish(res, N, info, per_segment_nis=False):
    ch = res.channels
    info = dict(info)
    info["nis"] = nis_summary(ch["nis"], ch.pop("nis_dof"))
    if per_segment_nis:
        info["nis_per_segment"] = {f"seg{i}": nis_summary(ch.pop(f"nis{i}"), 2) for i in range(1, N + 1)}
    info["final_gyro_bias"] = [float(ch[f"bias{i}"][-1]) for i in range(1, N + 1)]
    if "tcp_accel_bias" in ch:
        info["final_tcp_accel_bias"] = float(ch["tcp_accel_bias"][-1])
    info["pieces"] = res.info.get("pieces", 1)
    res.info = info
    return res


def run_ekf_attitude(log, boom, params: dict | None = None) -> PipelineResult:
    """Per-segment EKF (theta, b_g) on filterpy, eq. (25)-(26); y_T by eq. (22)."""
    p, p_used, static = _setup(log, boom, params, "ekf_attitude")
    noise = filter_noise(p_used, log.dt, log.n_segments)
    res = run_piecewise(log, _attitude_piece, boom, p_used, noise)
    extra = {"states": ["theta", "gyro_bias"], "measurement": "g (sin theta, cos theta)",
             "implementation": p.implementation}
    return _finish(res, log.n_segments, _info(p, p_used, static, noise, extra), per_segment_nis=True)


def _boom_piece(log, boom, p, noise, smooth: bool, name: str):
    if not log.has_tcp:
        exc = EstimatorError(f"{log.meta.source}: pipeline {name} needs the TCP accelerometer "
                             "(columns tcp_f_xi, tcp_f_zeta), which this log lacks; use ekf_attitude")
        exc.missing_input = True  # the runner may skip the pipeline, as for cf
        raise exc
    N = log.n_segments
    L = np.asarray(boom.segment_lengths)
    args = (log.f_xi, log.f_zeta, log.omega, log.tcp_f_xi, log.tcp_f_zeta, L, boom.base_height, noise)
    fast = p.implementation == "fast"
    if fast:
        from tcpest.estimate.ekf_fast import boom_ekf_fast, rts_smoother_fast
        out = boom_ekf_fast(*args, store=smooth)
    else:
        out = boom_ekf_filterpy(*args, store=smooth)
    nis, dof = out["nis"], out["dof"]
    if smooth and fast:
        x, var = rts_smoother_fast(out, noise, N)
    elif smooth:
        x, P = rts_smoother(out["x"], out["P"], out["x_prior"], out["P_prior"],
                            lambda k: transition_jacobian(N, noise.dt, out["fy"][k], out["fv"][k]))
        var = np.diagonal(P, axis1=1, axis2=2)
    else:
        x, var = out["x"], out["var"]
    theta = x[:, :N]
    x_tcp, y_kin = rigid_body_tcp(theta, L, boom.base_height)
    iy, iv, iba = 2 * N, 2 * N + 1, 2 * N + 2
    ch = {f"bias{i + 1}": x[:, N + i] for i in range(N)}
    c_th, c_y = _consider_var(p, theta, L)
    ch.update({f"sigma_theta{i + 1}": np.sqrt(var[:, i] + c_th) for i in range(N)})
    ch.update(sigma_y_tcp=np.sqrt(var[:, iy] + c_y), y_kin=y_kin, v_tcp=x[:, iv],
              tcp_accel_bias=x[:, iba], sigma_tcp_accel_bias=np.sqrt(var[:, iba]),
              nis=nis, nis_dof=dof)
    return PipelineResult(name=name, t=log.t, y_tcp=x[:, iy].copy(), x_tcp=x_tcp, theta=theta,
                          channels=ch, info={})


def _run_boom(log, boom, params, smooth):
    name = "ekf_rts" if smooth else "ekf"
    p, p_used, static = _setup(log, boom, params, name)
    if p_used.coupled is None:  # the RTS needs the (optimal) joint EKF, see module doc
        p_used = replace(p_used, coupled=smooth)
    noise = filter_noise(p_used, log.dt, log.n_segments)
    res = run_piecewise(log, _boom_piece, boom, p_used, noise, smooth, name)
    N = log.n_segments
    extra = {"states": [f"theta{i}" for i in range(1, N + 1)] + [f"gyro_bias{i}" for i in range(1, N + 1)]
             + ["y_tcp", "v_tcp", "tcp_accel_bias"],
             "measurements": ["g (sin theta_i, cos theta_i) per segment",
                              "0 = y_tcp - y_kin(theta) (eq. 22)"],
             "height_crossover_rad_s": noise.crossover(),
             "update": "joint EKF update" if noise.coupled else
                       "Schmidt blocks: accelerometers -> (theta, b), y_kin -> (y, v, b_a)",
             "implementation": p.implementation}
    if smooth:
        extra["smoother"] = "Rauch-Tung-Striebel backward pass over the ekf (non-causal)"
        extra["nis_note"] = "innovations of the forward ekf pass"
    return _finish(res, N, _info(p, p_used, static, noise, extra))


def run_ekf(log, boom, params: dict | None = None) -> PipelineResult:
    """Whole-boom EKF fusing the TCP accelerometer with the kinematic height of eq. (22)."""
    return _run_boom(log, boom, params, smooth=False)


def run_ekf_rts(log, boom, params: dict | None = None) -> PipelineResult:
    """Offline Rauch-Tung-Striebel smoother over :func:`run_ekf` (same parameters)."""
    return _run_boom(log, boom, params, smooth=True)
