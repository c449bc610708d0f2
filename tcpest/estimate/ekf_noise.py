"""Noise model of the Kalman pipelines: per-sample figures at the log's sample period.

White noise of density D gives the per-sample std D / sqrt(dt); a random walk of density D
adds D^2 dt per sample. The 2-axis accelerometer row of a segment has the covariance
R = r_f I + q_par u u^T, u = (sin theta, cos theta) the direction of gravity in the sensor
frame: r_f (sensor noise + translational acceleration as white noise) across u, where the row
carries theta, and along u the running mean square of |f| - g (the translational acceleration
along gravity, coloured on a pumping boom), which carries no information on theta and only
sets how the NIS normalises that component (:func:`running_mean_square`,
``along_gravity_window``). The rows can also get an adaptive variance (``adaptive_gain``, off by
default because a variance that follows the motion biases the mean inclination,
docs/kalman.md); the kinematic pseudo-measurement gets the variance that puts the height loop's
crossover at ``height_crossover``. The consider terms are variances the
filters cannot reduce and that are added to the reported sigmas only.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from math import exp

import numpy as np
from scipy import signal

from tcpest.conventions import G
from tcpest.errors import ConfigError
from tcpest.estimate.ekf_params import EkfParams


@dataclass(frozen=True)
class FilterNoise:
    """Per-sample noise figures of the filters at sample period dt (from :class:`EkfParams`)."""

    dt: float  # s
    q_theta: np.ndarray  # (N,) rad^2, gyro white noise integrated over one sample
    q_bias: np.ndarray  # (N,) (rad/s)^2 per sample, gyro bias random walk
    r_f: np.ndarray  # (N,) (m/s^2)^2 per axis: accelerometer noise + translational acceleration
    r_white: np.ndarray  # (N,) (m/s^2)^2 per axis: accelerometer white noise alone
    along_gravity_window: float  # s, of the rows' variance along gravity; 0: isotropic R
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
        """Per-axis measurement variance of segment i with the adaptive inflation
        R = r_f + adaptive_gain * max(0, ||f| - g| - adaptive_deadband)^2."""
        dev = np.maximum(np.abs(np.hypot(f_xi, f_zeta) - G) - self.adaptive_deadband, 0.0)
        return self.r_f[i] + self.adaptive_gain * dev * dev

    def r_along(self, f_xi, f_zeta, i):
        """Variance (n,) of segment i's row along gravity, r_f + q_par of R = r_f I + q_par u u^T:
        the causal running mean square of |f| - g (:func:`running_mean_square`, prior r_f worth
        PRIOR_S seconds), at least FLOOR r_white; without a window the isotropic
        :meth:`r_accel`."""
        if not self.along_gravity_window > 0:
            return self.r_accel(f_xi, f_zeta, i)
        ms = running_mean_square(np.hypot(f_xi, f_zeta) - G, self.dt, self.along_gravity_window,
                                 self.r_f[i], PRIOR_S)
        return np.maximum(ms, FLOOR * self.r_white[i])

    def crossover(self) -> float:
        """Crossover (rad/s) of height-from-acceleration vs kinematics: (q_c / r_c)^(1/4)."""
        q_c = self.var_acc * self.dt
        r_c = self.r_kin * self.dt
        return float((q_c / r_c) ** 0.25)

    def segment(self, i: int) -> "FilterNoise":
        """The figures of segment i alone (a one-segment filter, as ``ekf_attitude`` runs)."""
        sl = slice(i, i + 1)
        return replace(self, q_theta=self.q_theta[sl], q_bias=self.q_bias[sl], r_f=self.r_f[sl],
                       r_white=self.r_white[sl])


#: s, weight of the prior r_f in :meth:`FilterNoise.r_along` (as that many seconds of samples)
PRIOR_S = 1.0
#: lower bound of the variance along gravity, in units of the sensor's white noise r_white: a
#: guard for noise-free data only, low enough never to bind on a sensor that has that noise
#: (the running mean square of white noise scatters by a few percent over a 10 s window; a
#: floor at r_white itself would cut that scatter on one side and bias the NIS low)
FLOOR = 0.01


def running_mean_square(e, dt: float, window: float, prior: float, prior_s: float):
    """Causal exponentially weighted mean of e^2 before each sample (n,): at sample k

        (w0 l^k prior + sum_{j<k} l^(k-1-j) e_j^2) / (w0 l^k + sum_{j<k} l^(k-1-j)),

    l = exp(-dt / window), w0 = prior_s / dt samples (at least 1) of ``prior``, NaN samples left
    out. It uses no sample at or after k: a row normalised by it is predicted, not fitted.
    """
    e = np.asarray(e, float)
    ok = np.isfinite(e)
    w0 = max(prior_s / dt, 1.0)
    a = [1.0, -exp(-dt / window)]
    num = signal.lfilter([1.0], a, np.concatenate([[w0 * prior], np.where(ok, e * e, 0.0)]))
    den = signal.lfilter([1.0], a, np.concatenate([[w0], ok.astype(float)]))
    return num[:-1] / den[:-1]


def per_segment(val, n: int, name: str) -> np.ndarray:
    """A scalar or one value per segment as an (n,) array; ConfigError on a wrong count."""
    arr = np.asarray(val, dtype=float)
    if arr.ndim == 0:
        return np.full(n, float(arr))
    if arr.shape != (n,):
        raise ConfigError(f"ekf: {name} has {arr.shape[0]} values but the log has {n} segments; "
                          "give one value or one per segment")
    return np.array(arr, dtype=float)


def tcp_noise_density(p: EkfParams, n_segments: int) -> float:
    """TCP accelerometer noise density: its own figure, else the mean of the segments'."""
    if p.tcp_accel_noise_density is not None:
        return float(p.tcp_accel_noise_density)
    return float(np.mean(per_segment(p.accel_noise_density, n_segments, "accel_noise_density")))


def kinematic_variance(p: EkfParams, dt: float, n_segments: int) -> float:
    """Per-sample variance R_kin of the kinematic pseudo-measurement giving the crossover w_c.

    For white acceleration noise q_c and position noise r_c the height loop's natural frequency
    is (q_c / r_c)^(1/4), so r_c = q_c / w_c^4 and R_kin = r_c / dt.
    """
    return tcp_noise_density(p, n_segments) ** 2 / p.height_crossover ** 4 / dt


def filter_noise(p: EkfParams, dt: float, n_segments: int) -> FilterNoise:
    """Per-sample figures: white noise of density D gives std D/sqrt(dt) per sample."""
    gyro_d = per_segment(p.gyro_noise_density, n_segments, "gyro_noise_density")
    acc_d = per_segment(p.accel_noise_density, n_segments, "accel_noise_density")
    tcp_d = tcp_noise_density(p, n_segments)
    return FilterNoise(
        dt=dt,
        q_theta=gyro_d ** 2 * dt,
        q_bias=np.full(n_segments, p.gyro_bias_rw ** 2 * dt),
        r_f=acc_d ** 2 / dt + p.trans_accel_std ** 2,
        r_white=acc_d ** 2 / dt,
        along_gravity_window=p.along_gravity_window,
        adaptive_gain=p.adaptive_gain,
        adaptive_deadband=p.adaptive_deadband,
        r_kin=kinematic_variance(p, dt, n_segments),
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


def consider_variances(p: EkfParams, dy_dtheta):
    """Variances the filters cannot reduce, added to the reported sigmas (consider terms).

    A constant segment accelerometer offset b reads as the angle offset b/g (DC gain 1 to the
    estimate; unobservable without large rotations); the rigid-body model error of y_kin passes
    to y_T with DC gain 1. ``dy_dtheta`` (n, N): sensitivity of y_kin to each theta_i. Returns
    (var_theta (scalar), var_y (n,)).
    """
    var_th = (p.accel_bias_std / G) ** 2
    var_y = np.sum(np.square(dy_dtheta), axis=1) * var_th + p.kin_model_std ** 2
    return var_th, var_y
