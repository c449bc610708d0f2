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
    return warn
