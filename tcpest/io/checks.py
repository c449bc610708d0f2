"""Unit conversion on ingest and plausibility checks of IMU data (docs/formats.md#units-and-plausibility-checks)."""
from __future__ import annotations

import math

import numpy as np

from tcpest.boom import load_boom
from tcpest.conventions import G
from tcpest.errors import InputError, UsageError
from tcpest.io.sensor_check import K_DEG_ERROR, K_DEG_WARN, K_RAD_ERROR, K_RAD_WARN, check_log
from tcpest.io.slew_check import slew_findings
from tcpest.jsonsafe import json_safe

ACCEL_UNITS = {"m/s^2": 1.0, "g": G}
GYRO_UNITS = {"rad/s": 1.0, "deg/s": math.pi / 180.0}
OMEGA_MAX = 10.0  # rad/s, p99 |omega| above this cannot be a boom (likely deg/s)
CHECK_SAMPLES = 20_000  # the checks look at an evenly spaced subset of about this many rows
F_MIN_G, F_MAX_G = 0.5, 1.5  # g, per-IMU median |f| outside this: dead, wrong axis or units
ZETA_MIN_G = 0.05  # g, per-IMU median f_zeta below -this: upside down or zeta flipped
STUCK_SAMPLES = 10  # a channel constant over at least this many checked samples is stuck
ROS2_FORMATS = ("mcap-ros2", "rosbag2")  # mapped to the boom plane by the boom file's [[imu]]


def unit_factors(accel_units: str | None, gyro_units: str | None) -> tuple[float, float]:
    """Factors that convert to m/s^2 and rad/s (None: not stated, read as m/s^2 / rad/s);
    UsageError for unknown unit names."""
    accel_units = accel_units or "m/s^2"
    gyro_units = gyro_units or "rad/s"
    if accel_units not in ACCEL_UNITS:
        raise UsageError(f"unknown accel units {accel_units!r}; use one of {', '.join(ACCEL_UNITS)}")
    if gyro_units not in GYRO_UNITS:
        raise UsageError(f"unknown gyro units {gyro_units!r}; use one of {', '.join(GYRO_UNITS)}")
    return ACCEL_UNITS[accel_units], GYRO_UNITS[gyro_units]


def convert_columns(cols: dict, accel_units: str | None, gyro_units: str | None) -> dict:
    """Scale accelerometer (``*_f_xi``/``*_f_zeta``/``*_f_n``) and gyro (``*_omega``,
    ``*_omega_xi``/``*_omega_zeta``) columns in place."""
    ka, kg = unit_factors(accel_units, gyro_units)
    for k in list(cols):
        if ka != 1.0 and k.endswith(("_f_xi", "_f_zeta", "_f_n")) and not k.startswith("true_"):
            cols[k] = cols[k] * ka
        elif (kg != 1.0 and k.endswith(("_omega", "_omega_xi", "_omega_zeta"))
              and not k.startswith("true_")):
            cols[k] = cols[k] * kg
    return cols


def plausibility(log, accel_units: str | None = None, gyro_units: str | None = None, *,
                 sensor_check: str = "error", boom=None) -> list[str]:
    """Units and sensor configuration of a converted log: warnings; InputError for clear findings.

    ``accel_units`` / ``gyro_units`` as given by the user (None: not stated). Stated units are
    used as they are: data that disagree give a warning only. Unstated units are judged by the
    magnitude heuristics, which the gyro-accelerometer consistency check
    (:mod:`tcpest.io.sensor_check`) settles when it has a verdict. Sign, axis and mapping errors
    found by the sensor check are InputErrors unless ``sensor_check="warn"``. ``boom``: the
    boom the log was recorded on (its geometry serves the whole-boom kinematic test; None: the
    default boom, whose findings are warnings only). Fills ``log.meta.sensor_check`` and
    ``log.meta.attrs["slew_check"]`` (the slews the check recognised and compensated, or the
    centripetal signature of a planar log, :mod:`tcpest.io.slew_check`).
    """
    src = log.meta.source
    found = []  # (level, message): level "error" raises (unless downgraded), "warning" warns
    step = max(1, -(-log.n_samples // CHECK_SAMPLES))
    found += _accel_units(log, step, accel_units)
    pooled_off = bool(found)  # a units finding already says the magnitudes are off
    checks, slew = check_log(log, boom=boom if boom is not None else load_boom(None),
                             boom_stated=boom is not None)
    slews = [(i["t_start"], i["t_end"]) for i in slew.info.get("intervals", [])
             if slew.info.get("slewing")]
    found += [("warning", m) for m in imu_checks(log, step, magnitude=not pooled_off,
                                                 exclude=slews)]
    found += _gyro_units(log, step, gyro_units, checks)
    found += _mapping_findings(log, checks)
    slewing = slew_findings(slew.info, src, log.meta.format in ROS2_FORMATS)
    found += [(lvl, m) for lvl, m in slewing if lvl != "note"]
    log.meta.sensor_check = [c.to_dict() for c in checks]
    log.meta.attrs["slew_check"] = json_safe({**slew.info, "findings": [
        {"level": lvl, "message": m} for lvl, m in slewing]})
    errors = [m for lvl, m in found if lvl == "error"]
    if errors and sensor_check != "warn":
        more = (f" ({len(errors) - 1} more finding(s): `tcpest info {src} --sensor-check warn` "
                "lists them)") if len(errors) > 1 else ""
        raise InputError(errors[0] + more)
    return [m for _, m in found]


def _accel_units(log, step, accel_units) -> list[tuple[str, str]]:
    src = log.meta.source
    f = np.hypot(log.f_xi[::step], log.f_zeta[::step])
    f = f[np.isfinite(f)]
    if not f.size:
        return []
    med = float(np.median(f))
    if 0.5 < med < 2.0 and accel_units != "g":
        msg = f"{src}: accelerations look like g units (median |f| = {med:.3g} m/s^2)"
        if accel_units is None:
            return [("error", msg + "; pass --accel-units g")]
        return [("warning", msg + f"; read as {accel_units} as stated (--accel-units g if they "
                                  "are in g)")]
    if accel_units == "g" and 0.5 * G * G < med < 2 * G * G:
        return [("warning", f"{src}: accelerations look like m/s^2 already (median |f| = "
                            f"{med / G:.3g} m/s^2 as read); converted from g as stated (drop "
                            "--accel-units g if they are in m/s^2)")]
    if not 0.5 * G < med < 2.0 * G:
        return [("warning", f"{src}: median |f| of the segment IMUs is {med:.3g} m/s^2, far from "
                            f"g = {G}; check the accelerometer units and axis mapping")]
    return []


def _gyro_units(log, step, gyro_units, checks) -> list[tuple[str, str]]:
    """Gyro units: the consistency check first, the p99 magnitude when it has no verdict."""
    src = log.meta.source
    ev = unit_evidence(checks)
    gains = ", ".join(f"{c.imu} {c.gain:.3g}" for c in checks if c.gain is not None)
    k = _median_gain(checks)
    out = []
    if ev in ("deg/s", "deg/s?"):
        what = (f"{src}: gyro rates look like deg/s: the gyros read {k:.3g}x the rate of their "
                f"accelerometer inclinations (median; per IMU: {gains}; 1 for rad/s, 57.3 for "
                "deg/s, see docs/sensor-check.md#findings)")
        if gyro_units is None:
            out.append(("error" if ev == "deg/s" else "warning",
                        what + ("; pass --gyro-units deg/s" if ev == "deg/s" else
                                "; pass --gyro-units deg/s if they are, --gyro-units rad/s if not")))
        elif gyro_units == "rad/s":
            out.append(("warning", what + "; read as rad/s as stated"))
    elif ev in ("rad/s", "rad/s?") and gyro_units != "deg/s":
        out.append(("warning", f"{src}: gyro rates look too small: they read {k:.3g}x the rate "
                               f"of their accelerometer inclinations (median; per IMU: {gains}; "
                               "1 for rad/s); check the gyro units"))
    elif ev in ("rad/s", "rad/s?") and gyro_units == "deg/s":
        out.append(("warning", f"{src}: gyro rates look like rad/s already: after converting from "
                               f"deg/s they read {k:.3g}x the rate of their accelerometer "
                               f"inclinations (median; per IMU: {gains}; 1/57.3 for rad/s "
                               "converted as deg/s); converted as stated (drop --gyro-units "
                               "deg/s if they are in rad/s)"))
    w = np.abs(log.omega[::step])
    w = w[np.isfinite(w)]
    if w.size:
        p99 = float(np.percentile(w, 99))
        if p99 > OMEGA_MAX:
            consistent = ev == "ok"
            if gyro_units is None and p99 * math.pi / 180 <= OMEGA_MAX and not consistent \
                    and ev not in ("deg/s", "deg/s?"):
                out.append(("error", f"{src}: gyro rates look like deg/s (p99 |omega| = {p99:.3g}, "
                                     f"{p99 * math.pi / 180:.3g} if deg/s); pass --gyro-units "
                                     "deg/s (or --gyro-units rad/s if they really are rad/s)"))
            elif consistent:
                out.append(("warning", f"{src}: p99 |omega| = {p99:.3g} rad/s is fast for a boom, "
                                       "but the gyros agree with the accelerometers (gain per "
                                       f"IMU: {gains}); read as rad/s"))
            else:
                out.append(("warning", f"{src}: p99 |omega| = {p99:.3g} rad/s is implausible for a "
                                       "boom; check the gyro units and axis mapping"))
    if gyro_units is not None:
        for c in checks:
            if c.finding in ("deg/s", "rad/s") and c.verdict == "error":
                c.verdict = "warning"
                c.message += f" (units stated: --gyro-units {gyro_units})"
    return out


def _median_gain(checks) -> float | None:
    """Median |gain| of the IMUs that have one (None if none has)."""
    gains = [abs(c.gain) for c in checks if c.gain is not None and math.isfinite(c.gain)]
    return float(np.median(gains)) if gains else None


def unit_evidence(checks) -> str | None:
    """The log's gyro units as the consistency check sees them: "deg/s" (clear), "deg/s?"
    (uncertain), "rad/s" / "rad/s?" (rad/s converted as deg/s), "ok" (consistent with rad/s) or
    None (no verdict). Decided by the median gain of the IMUs that have one."""
    k = _median_gain(checks)
    if k is None:
        return None
    clear = [c for c in checks if c.verdict == "error"]
    if k >= K_DEG_WARN:
        return "deg/s" if k >= K_DEG_ERROR and any(c.finding == "deg/s" for c in clear) else "deg/s?"
    if k <= K_RAD_WARN:
        return "rad/s" if k <= K_RAD_ERROR and any(c.finding == "rad/s" for c in clear) else "rad/s?"
    return "ok"


def _mapping_findings(log, checks) -> list[tuple[str, str]]:
    """Sign, axes, swap, gain and coherence findings per IMU, with the fix for this log's format."""
    src, ros2 = log.meta.source, _boom_mapped(log)
    roles = log.meta.channel_info.get("roles") or {}
    out = []
    for c in checks:
        if c.finding not in ("sign", "axes", "swap", "gain", "no-coherence"):
            continue
        topic = roles.get(c.imu)
        what = f"IMU {c.imu} ({', '.join(c.columns)}" + (f", topic {topic}" if isinstance(topic, str) else "") + ")"
        if c.finding in ("sign", "axes"):
            fix = (f"fix the omega/xi/zeta signs of [[imu]] {c.imu} in the boom file" if ros2 else
                   f"fix the column wiring ({c.columns[2]} sign, {c.columns[0]}/{c.columns[1]})")
            hint = _sign_hint(c)
            out.append((c.verdict, f"{src}: {what}: {c.message}{': ' + hint if hint else ''}; "
                                   f"{fix} (see docs/sensor-check.md#findings)"))
        elif c.finding == "swap":
            fix = ("check the topics and omega axes of the [[imu]] entries in the boom file" if ros2
                   else "check which gyro feeds which *_omega column")
            out.append((c.verdict, f"{src}: {what}: {c.message}; {fix} (see "
                                   "docs/sensor-check.md#findings)"))
        else:
            fix = (f"check the omega axis of [[imu]] {c.imu} in the boom file" if ros2 else
                   f"check which gyro feeds {c.columns[2]}")
            out.append(("warning", f"{src}: {what}: {c.message}; {fix}"))
    return out


def _sign_hint(c) -> str:
    """Which mistake fits, guessed from the accelerometer inclination ("" when the whole-boom
    kinematics found it: its message names it)."""
    if c.band_name == "kinematics":
        return ""
    incl = c.inclination_deg if c.inclination_deg is not None else 0.0
    if abs(incl) > 93:
        return f"probably the zeta axis is flipped (f_zeta < 0: the accelerometer reads {incl:.0f} deg)"
    if incl < -10:
        return f"probably the xi axis is flipped (the accelerometer reads {incl:.0f} deg)"
    return ("the gyro sign is flipped, or xi/zeta are swapped or one of them is flipped (the "
            f"accelerometer reads {incl:.0f} deg: check it against the segment)")


def _boom_mapped(log) -> bool:
    """Whether the boom file's [[imu]] entries mapped this log's axes (ROS 2 topics or CAN/MDF
    signals), so a fix belongs there rather than in the column wiring."""
    ci = log.meta.channel_info
    return log.meta.format in ROS2_FORMATS or "can" in ci or "mdf" in ci


def imu_checks(log, step: int = 1, magnitude: bool = True, exclude=()) -> list[str]:
    """Per-IMU plausibility of the accelerometers (segment IMUs and TCP IMU): warnings.

    A boom moves slowly, so each accelerometer measures about g: a median |f| = sqrt(f_xi^2 +
    f_zeta^2) outside ``F_MIN_G`` .. ``F_MAX_G`` g means a dead sensor, a wrong axis or wrong
    units (skipped with ``magnitude=False``, when the pooled check already warned); a median
    f_zeta below ``-ZETA_MIN_G`` g (inclination beyond about 93 deg most of the time) an IMU
    mounted upside down or a flipped zeta axis; a channel with one value throughout a stuck
    sensor. Evaluated on every ``step``-th sample; the medians leave out the samples inside the
    ``exclude`` intervals ((t_start, t_end) in s: the slews the sensor check recognised, whose
    centripetal acceleration shifts them).
    """
    src = log.meta.source
    roles = log.meta.channel_info.get("roles") or {}
    t = log.t[::step]
    slewing = np.zeros(t.shape, bool)
    for a, b in exclude:
        slewing |= (t >= a) & (t <= b)
    out = []
    for role, prefix, fx, fz, _ in log.imus():
        fx, fz = np.asarray(fx)[::step], np.asarray(fz)[::step]
        ok = np.isfinite(fx) & np.isfinite(fz)
        if ok.sum() < 2:
            continue
        still = ~slewing[ok]
        fx, fz = fx[ok], fz[ok]
        topic = roles.get(role)
        what = (f"IMU {role} ({prefix}_f_xi, {prefix}_f_zeta"
                + (f", topic {topic}" if isinstance(topic, str) else "") + ")")
        mapping = (f" and the xi/zeta mapping of [[imu]] {role} in the boom file"
                   if _boom_mapped(log) else " and the column wiring")
        stuck = [f"{prefix}_{c} = {float(x[0]):.4g} m/s^2" for c, x in (("f_xi", fx), ("f_zeta", fz))
                 if x.size >= STUCK_SAMPLES and np.ptp(x) == 0]
        if stuck:
            out.append(f"{src}: {what}: constant {' and '.join(stuck)} in all {fx.size} samples "
                       "checked: a stuck or disconnected accelerometer; check the sensor and its "
                       "wiring")
        if still.sum() >= 2:  # the medians: without the slews
            fx, fz = fx[still], fz[still]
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
