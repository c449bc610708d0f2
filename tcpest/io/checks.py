"""Unit conversion on ingest and plausibility checks of IMU data (docs/formats.md#units-and-plausibility-checks)."""
from __future__ import annotations

import math

import numpy as np

from tcpest.conventions import G
from tcpest.errors import InputError, UsageError

ACCEL_UNITS = {"m/s^2": 1.0, "g": G}
GYRO_UNITS = {"rad/s": 1.0, "deg/s": math.pi / 180.0}
OMEGA_MAX = 10.0  # rad/s, p99 |omega| above this cannot be a boom (likely deg/s)
CHECK_SAMPLES = 50_000  # the checks look at an evenly spaced subset of about this many rows
F_MIN_G, F_MAX_G = 0.5, 1.5  # g, per-IMU median |f| outside this: dead, wrong axis or units
ZETA_MIN_G = 0.05  # g, per-IMU median f_zeta below -this: upside down or zeta flipped
STUCK_SAMPLES = 10  # a channel constant over at least this many checked samples is stuck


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
        pooled_off = not 0.5 * G < med < 2.0 * G
        if pooled_off:
            warn.append(f"{src}: median |f| of the segment IMUs is {med:.3g} m/s^2, far from "
                        f"g = {G}; check the accelerometer units and axis mapping")
        warn += imu_checks(log, step, magnitude=not pooled_off)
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


def _imus(log):
    """(role, column prefix, f_xi, f_zeta) of every accelerometer of the log (segments, TCP)."""
    out = [(f"seg{i + 1}", f"imu{i + 1}", log.f_xi[:, i], log.f_zeta[:, i])
           for i in range(log.n_segments)]
    if log.tcp_f_xi is not None and log.tcp_f_zeta is not None:
        out.append(("tcp", "tcp", log.tcp_f_xi, log.tcp_f_zeta))
    return out


def imu_checks(log, step: int = 1, magnitude: bool = True) -> list[str]:
    """Per-IMU plausibility of the accelerometers (segment IMUs and TCP IMU): warnings.

    A boom moves slowly, so each accelerometer measures about g: a median |f| = sqrt(f_xi^2 +
    f_zeta^2) outside ``F_MIN_G`` .. ``F_MAX_G`` g means a dead sensor, a wrong axis or wrong
    units (skipped with ``magnitude=False``, when the pooled check already warned); a median
    f_zeta below ``-ZETA_MIN_G`` g (inclination beyond about 93 deg most of the time) an IMU
    mounted upside down or a flipped zeta axis; a channel with one value throughout a stuck
    sensor. Evaluated on every ``step``-th sample.
    """
    src = log.meta.source
    roles = log.meta.channel_info.get("roles") or {}
    out = []
    for role, prefix, fx, fz in _imus(log):
        fx, fz = np.asarray(fx)[::step], np.asarray(fz)[::step]
        ok = np.isfinite(fx) & np.isfinite(fz)
        if ok.sum() < 2:
            continue
        fx, fz = fx[ok], fz[ok]
        topic = roles.get(role)
        what = (f"IMU {role} ({prefix}_f_xi, {prefix}_f_zeta"
                + (f", topic {topic}" if isinstance(topic, str) else "") + ")")
        mapping = (f" and the xi/zeta mapping of [[imu]] {role} in the boom file"
                   if log.meta.format == "mcap-ros2" else " and the column wiring")
        stuck = [f"{prefix}_{c} = {float(x[0]):.4g} m/s^2" for c, x in (("f_xi", fx), ("f_zeta", fz))
                 if x.size >= STUCK_SAMPLES and np.ptp(x) == 0]
        if stuck:
            out.append(f"{src}: {what}: constant {' and '.join(stuck)} in all {fx.size} samples "
                       "checked: a stuck or disconnected accelerometer; check the sensor and its "
                       "wiring")
        med = float(np.median(np.hypot(fx, fz)))
        if magnitude and not F_MIN_G * G <= med <= F_MAX_G * G:
            out.append(f"{src}: {what}: median |f| = {med:.3g} m/s^2 = {med / G:.3g} g, outside "
                       f"{F_MIN_G:g} g .. {F_MAX_G:g} g: a dead accelerometer, a wrong axis or "
                       f"wrong units; check the sensor, its units{mapping}")
        mz = float(np.median(fz))
        if mz < -ZETA_MIN_G * G:
            out.append(f"{src}: {what}: median f_zeta = {mz:.3g} m/s^2 is negative (f_zeta = +g "
                       "at rest, horizontal): the IMU is mounted upside down or its zeta axis is "
                       f"flipped (unless the segment points beyond vertical); check the mounting"
                       f", the signs of f_xi/f_zeta{mapping}")
    return out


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
