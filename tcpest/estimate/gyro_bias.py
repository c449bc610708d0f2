"""The gyro bias of a segment from the first seconds of a log: eq. (26) integrated, least squares.

The gyro model of eq. (26), omega = d theta/dt + b with a constant bias b, integrated from
t = 0 and compared with the accelerometer inclination theta_a of eq. (25):

    theta_a,k - T sum_{j<k} omega_j = theta_0 - b t_k + e_k,   t_k = k T,

a straight line in t whose slope is -b (e_k: the accelerometer's translational acceleration
and noise, and the integrated gyro noise). The batch pipelines start their bias states from
this fit (``start = "fit"``, docs/estimators.md#gaps-and-start-up); it needs the samples after
t_k, so the causal streaming estimators cannot use it.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: length of the fit window in s (the first seconds of each gap-free piece, at most the piece)
BIAS_FIT_WINDOW_S = 30.0


@dataclass(frozen=True)
class GyroBiasFit:
    """The least-squares line of :func:`fit_gyro_bias`."""

    bias: float  # rad/s, b of eq. (26) (0 when the window holds fewer than 3 usable samples)
    theta0: float  # rad, theta_0: the inclination at t = 0 (NaN without a fit)
    se: float  # rad/s, standard error of b for white residuals e_k (NaN without a fit)
    samples: int  # usable samples of the window (finite theta_a)


def fit_gyro_bias(theta_a, omega_g, fs: float,
                  window_s: float = BIAS_FIT_WINDOW_S) -> GyroBiasFit:
    """Least-squares gyro bias b and theta_0 over the first ``window_s`` s of one segment.

    Fits theta_a,k - T sum_{j<k} omega_j = theta_0 - b t_k (eq. 26 integrated; theta_a of
    eq. 25, rad; omega_g the gyro rate, rad/s; fs = 1/T in Hz). Samples with a non-finite
    theta_a are left out; a missing gyro rate is bridged linearly in time. The standard error
    assumes white residuals: motion at the pumping frequency and the integrated gyro noise are
    coloured, so it is a lower bound of the actual error.
    """
    theta_a = np.asarray(theta_a, float)
    omega_g = np.asarray(omega_g, float)
    m = int(min(theta_a.shape[0], max(0, round(window_s * fs))))
    k = np.arange(m)
    ta, om = theta_a[:m], omega_g[:m]
    ok_om = np.isfinite(om)
    ok = np.isfinite(ta)
    if ok.sum() < 3 or not ok_om.any():
        return GyroBiasFit(0.0, float("nan"), float("nan"), int(ok.sum()))
    if not ok_om.all():
        om = np.interp(k, k[ok_om], om[ok_om])
    carried = np.concatenate([[0.0], np.cumsum(om[:-1])]) / fs
    t = k[ok] / fs
    z = ta[ok] - carried[ok]
    tc = t - t.mean()
    sxx = float(tc @ tc)
    slope = float(tc @ (z - z.mean())) / sxx
    theta0 = float(z.mean() - slope * t.mean())
    resid = z - theta0 - slope * t
    dof = t.size - 2
    se = float(np.sqrt(resid @ resid / dof / sxx)) if dof > 0 else float("nan")
    return GyroBiasFit(-slope, theta0, se, int(t.size))
