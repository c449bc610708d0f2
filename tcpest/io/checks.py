"""Unit conversion on ingest and plausibility checks of IMU data (README "Units")."""
from __future__ import annotations

import math

import numpy as np

from tcpest.conventions import G
from tcpest.errors import InputError, UsageError

ACCEL_UNITS = {"m/s^2": 1.0, "g": G}
GYRO_UNITS = {"rad/s": 1.0, "deg/s": math.pi / 180.0}
OMEGA_MAX = 10.0  # rad/s, p99 |omega| above this cannot be a boom (likely deg/s)
CHECK_SAMPLES = 50_000  # the checks look at an evenly spaced subset of about this many rows


def unit_factors(accel_units: str, gyro_units: str) -> tuple[float, float]:
    """Factors that convert to m/s^2 and rad/s; UsageError for unknown unit names."""
    if accel_units not in ACCEL_UNITS:
        raise UsageError(f"unknown accel units {accel_units!r}; use one of {', '.join(ACCEL_UNITS)}")
    if gyro_units not in GYRO_UNITS:
        raise UsageError(f"unknown gyro units {gyro_units!r}; use one of {', '.join(GYRO_UNITS)}")
    return ACCEL_UNITS[accel_units], GYRO_UNITS[gyro_units]


def convert_columns(cols: dict, accel_units: str, gyro_units: str) -> dict:
    """Scale accelerometer (``*_f_xi``/``*_f_zeta``) and gyro (``*_omega``) columns in place."""
    ka, kg = unit_factors(accel_units, gyro_units)
    for k in list(cols):
        if ka != 1.0 and (k.endswith("_f_xi") or k.endswith("_f_zeta")) and not k.startswith("true_"):
            cols[k] = cols[k] * ka
        elif kg != 1.0 and k.endswith("_omega") and not k.startswith("true_"):
            cols[k] = cols[k] * kg
    return cols


def plausibility(log, accel_units: str = "m/s^2", gyro_units: str = "rad/s") -> list[str]:
    """Check units of a converted log; InputError when the data cannot be meant, else warnings."""
    src = log.meta.source
    warn = []
    step = max(1, -(-log.n_samples // CHECK_SAMPLES))
    f = np.hypot(log.f_xi[::step], log.f_zeta[::step])
    f = f[np.isfinite(f)]
    if f.size:
        med = float(np.median(f))
        if 0.5 < med < 2.0:
            raise InputError(f"{src}: accelerations look like g units (median |f| = {med:.3g} "
                             f"{'m/s^2 after converting from g' if accel_units == 'g' else 'm/s^2'});"
                             " pass --accel-units g")
        if accel_units == "g" and 0.5 * G * G < med < 2 * G * G:
            raise InputError(f"{src}: accelerations are already in m/s^2 (median |f| = "
                             f"{med / G:.3g} m/s^2 as read); drop --accel-units g")
        if not 0.5 * G < med < 2.0 * G:
            warn.append(f"{src}: median |f| of the segment IMUs is {med:.3g} m/s^2, far from "
                        f"g = {G}; check the accelerometer units and axis mapping")
    w = np.abs(log.omega[::step])
    w = w[np.isfinite(w)]
    if w.size:
        p99 = float(np.percentile(w, 99))
        if p99 > OMEGA_MAX:
            if gyro_units == "rad/s" and p99 * math.pi / 180 <= OMEGA_MAX:
                raise InputError(f"{src}: gyro rates look like deg/s (p99 |omega| = {p99:.3g}, "
                                 f"{p99 * math.pi / 180:.3g} if deg/s); pass --gyro-units deg/s")
            warn.append(f"{src}: p99 |omega| = {p99:.3g} rad/s is implausible for a boom; "
                        "check the gyro units and axis mapping")
    slope = gyro_scale(log)
    if slope is not None:
        if gyro_units == "rad/s" and 25.0 < slope < 130.0:
            raise InputError(f"{src}: gyro rates look like deg/s (they are {slope:.3g}x the rate of "
                             "the accelerometer inclination; 57.3 means deg/s); pass --gyro-units deg/s")
        if gyro_units == "deg/s" and slope < 1.0 / 25.0:
            raise InputError(f"{src}: gyro rates are already in rad/s (after converting from deg/s "
                             f"they are {slope:.3g}x the rate of the accelerometer inclination); "
                             "drop --gyro-units deg/s")
    return warn


def gyro_scale(log, max_samples: int = 30000, min_rate: float = 2e-3, min_corr: float = 0.7):
    """Ratio of the gyro rate to d/dt of the accelerometer inclination atan2(f_xi, f_zeta).

    Both are smoothed over 1 s (a moving mean, which suppresses noise and most of the
    translational accelerations), on the first ``max_samples`` samples of the first gap-free
    piece. ~1 for rad/s, ~57.3 for gyros in deg/s read as rad/s. None when the boom moves too
    little (rate std below ``min_rate`` rad/s) or the two do not correlate in any segment.
    """
    piece = log.pieces()[0] if log.n_samples else slice(0, 0)
    n = min(piece.stop - piece.start, max_samples)
    w = max(1, int(round(1.0 / log.dt)))
    if n < 3 * w:
        return None
    sl = slice(piece.start, piece.start + n)
    th = np.unwrap(np.arctan2(log.f_xi[sl], log.f_zeta[sl]), axis=0)
    om = log.omega[sl]
    if not (np.isfinite(th).all() and np.isfinite(om).all()):
        return None

    def smooth(x):
        c = np.cumsum(np.vstack([np.zeros((1, x.shape[1])), x]), axis=0)
        return (c[w:] - c[:-w]) / w

    dth = np.gradient(smooth(th), log.dt, axis=0)
    oms = smooth(om)
    best = None
    for i in range(th.shape[1]):
        d, o = dth[:, i] - dth[:, i].mean(), oms[:, i] - oms[:, i].mean()
        sd, so = d.std(), o.std()
        if sd < min_rate or so == 0:
            continue
        corr = float(np.mean(d * o) / (sd * so))
        if corr >= min_corr and (best is None or corr > best[0]):
            best = (corr, float(np.mean(d * o) / sd ** 2))
    return None if best is None else best[1]
