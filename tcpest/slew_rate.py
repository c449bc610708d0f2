"""The slew rate of a log and the centripetal specific force it puts on the IMUs: the pure
formulas of slewing, below the estimators and the readers (docs/slewing.md).

While the boom slews at Omega (rad/s about +y0, counter-clockwise seen from above), the boom
frame turns at Omega y0 + theta_dot n, so an IMU at inclination theta reads, in its boom axes,
(omega_xi, omega_zeta, omega) = (Omega sin theta, Omega cos theta, theta_dot) and

    Omega = omega_xi sin(theta) + omega_zeta cos(theta)                          (S1)

for every IMU (:func:`imu_slew_rate`). An IMU at horizontal distance r from the slewing axis
feels the centripetal acceleration -Omega^2 r x0, in the boom plane, so its accelerometer reads

    f_xi  = f_xi,0  - Omega^2 r cos(theta),   f_zeta = f_zeta,0 + Omega^2 r sin(theta)   (S2)

(:func:`centripetal_specific_force`) and its inclination atan2(f_xi, f_zeta) (eq. 25) is
theta - atan(Omega^2 r / g) at rest.

:func:`slew_rate` estimates Omega (from the gyros' in-plane axes, combined by their noise, biases
removed; or from a slew channel of the log), :func:`slewing_mask` finds where the boom slews and
:func:`remove_centripetal` removes (S2) from every IMU at the radii a caller gives, iterated with
the inclinations until they stop changing (:data:`TOLERANCE`). The run's compensation
(:func:`tcpest.estimate.slew.compensate_slew`, radii from the boom's kinematics) and the sensor
check (:mod:`tcpest.io.slew_check`, radii on the rigid chain) both use them.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from scipy.ndimage import uniform_filter1d
from scipy.signal import savgol_filter

from tcpest.conventions import theta_from_specific_force
from tcpest.errors import InputError
from tcpest.log import SensorLog, mask_runs

#: the fixed-point iteration stops when no inclination changes by more than this (rad)
TOLERANCE = 1e-8
MAX_ITERATIONS = 30
#: "above its noise": the mean over WINDOW_S of the slew rate exceeds K_NOISE standard
#: deviations of that mean (white noise), and at least RATE_FLOOR, for at least MIN_SLEW_S
WINDOW_S, K_NOISE, RATE_FLOOR, MIN_SLEW_S = 1.0, 5.0, 2e-3, 1.0
#: each slewing interval is widened by this on both sides (the start and end of the ramps)
MARGIN_S = 1.0
#: rad, the least a slew turns the boom (3 deg): below, the "slew" is the rate a luffing boom's
#: tilted in-plane gyros show, and its centripetal force is negligible (Omega^2 r < 3e-3 m/s^2)
MIN_SLEW_ANGLE = 0.05
#: gyro biases are estimated from the samples whose slew rate stays below this before any bias
#: is known (rad/s: above MEMS gyro biases, below the slews that matter), then from the samples
#: outside the slewing intervals; at least STILL_MIN_S of them are needed
STILL_RATE, STILL_MIN_S = 0.02, 5.0


@dataclass
class SlewRate:
    """The slew rate of a log and how it was found."""

    rate: np.ndarray  # (n,) rad/s about +y0, biases removed
    source: str  # "gyros", "imu", "joint" or "column"
    noise: float  # rad/s, standard deviation of the rate's white noise per sample
    info: dict = field(default_factory=dict)  # JSON-ready: channel, weights, biases, ...
    #: gyros: per IMU (prefix, omega_xi, omega_zeta, bias_xi, bias_zeta, weight) to re-evaluate
    #: (S1) with new inclinations
    gyros: list = field(default_factory=list)




def imu_slew_rate(omega_xi, omega_zeta, theta) -> np.ndarray:
    """Slew rate (rad/s) seen by one IMU at inclination theta, (S1): omega_xi sin(theta) +
    omega_zeta cos(theta) (rates about its xi and zeta axes, rad/s)."""
    return np.asarray(omega_xi) * np.sin(theta) + np.asarray(omega_zeta) * np.cos(theta)


def centripetal_specific_force(omega, radius, theta):
    """(f_xi, f_zeta) in m/s^2 that the centripetal acceleration -Omega^2 r x0 adds to an IMU at
    inclination theta (rad) and horizontal radius r (m) while slewing at Omega (rad/s), (S2):
    (-Omega^2 r cos(theta), +Omega^2 r sin(theta))."""
    a = np.square(omega) * radius
    return -a * np.cos(theta), a * np.sin(theta)



# ------------------------------------------------------------------------- noise and detection
def white_noise_std(x: np.ndarray) -> float:
    """Standard deviation (same unit as x) of the white noise on a slowly varying signal, from
    the median absolute first difference (robust to steps and ramps): median|dx| / (0.6745 sqrt 2)."""
    d = np.diff(x[np.isfinite(x)])
    return float(np.median(np.abs(d)) / (0.6745 * np.sqrt(2))) if d.size else 0.0


def moving_mean(x: np.ndarray, m: int, pieces) -> np.ndarray:
    out = np.empty_like(x)
    for sl in pieces:
        out[sl] = uniform_filter1d(x[sl], max(1, min(m, x[sl].size)), mode="nearest")
    return out


def slewing_mask(rate: np.ndarray, noise: float, fs: float, pieces) -> tuple[np.ndarray, float]:
    """Where the boom slews, and the threshold used (rad/s): the mean of ``rate`` over WINDOW_S
    exceeds max(K_NOISE noise / sqrt(WINDOW_S fs), RATE_FLOOR) for at least MIN_SLEW_S and the
    boom turns by at least MIN_SLEW_ANGLE meanwhile (the small rates a luffing boom's tilted
    in-plane gyros fake are no slew), each such run widened by MARGIN_S on both sides (within
    its gap-free piece)."""
    m = int(round(WINDOW_S * fs))
    threshold = max(K_NOISE * noise / np.sqrt(max(m, 1)), RATE_FLOOR)
    above = np.abs(moving_mean(rate, m, pieces)) > threshold
    mask = np.zeros(rate.shape, bool)
    grow = int(round(MARGIN_S * fs))
    for sl in pieces:
        r = rate[sl]
        for a, b in mask_runs(above[sl]):
            if (b - a) >= MIN_SLEW_S * fs and abs(np.sum(r[a:b])) / fs >= MIN_SLEW_ANGLE:
                mask[sl][max(a - grow, 0):b + grow] = True
    return mask, float(threshold)


def intervals(t: np.ndarray, mask: np.ndarray, rate: np.ndarray) -> list[dict]:
    """The runs of ``mask`` as {t_start, t_end (s), max_abs_rate (rad/s)}."""
    return [{"t_start": float(t[a]), "t_end": float(t[b - 1]),
             "max_abs_rate": float(np.max(np.abs(rate[a:b])))} for a, b in mask_runs(mask)]


# ------------------------------------------------------------------------------ the slew rate
def gyro_slew_rate(log: SensorLog, theta: np.ndarray, theta_tcp=None) -> SlewRate | None:
    """Slew rate from the in-plane gyro axes of the segment IMUs (and of the TCP IMU if it has
    them), (S1) per IMU at the inclinations theta (n, N) and theta_tcp (n,), their biases
    removed and combined by their noise (None without omega_xi/omega_zeta).

    Biases: each in-plane axis's mean over the samples without slewing (:func:`still_biases`).
    Weights: the inverse variance of each IMU's (S1) white noise (:func:`white_noise_std`).
    """
    if log.omega_xi is None or log.omega_zeta is None:
        return None
    imus = [(f"imu{i + 1}", log.omega_xi[:, i], log.omega_zeta[:, i], theta[:, i])
            for i in range(log.n_segments)]
    if log.tcp_omega_xi is not None and log.tcp_omega_zeta is not None and theta_tcp is not None:
        imus.append(("tcp", log.tcp_omega_xi, log.tcp_omega_zeta, theta_tcp))
    s = [np.sin(th) for *_, th in imus]
    c = [np.cos(th) for *_, th in imus]
    raw = [wx * si + wz * ci for (_, wx, wz, _), si, ci in zip(imus, s, c)]
    sigma = np.array([white_noise_std(r) for r in raw])
    weight = 1.0 / np.maximum(sigma, max(float(sigma.max()) * 1e-6, 1e-15)) ** 2
    weight /= weight.sum()
    noise = float(np.sqrt(np.sum((weight * sigma) ** 2)))

    def rate_of(bias):  # (S1) combined, with biases (b_xi, b_zeta) per IMU
        return sum(w * (r - bx * si - bz * ci)
                   for w, r, si, ci, bx, bz in zip(weight, raw, s, c, bias[0::2], bias[1::2]))

    axes = [a for _, wx, wz, _ in imus for a in (wx, wz)]
    bias, info = still_biases(axes, rate_of, noise, log.fs, log.pieces())
    gyros = [(p, wx, wz, bx, bz, w) for (p, wx, wz, _), bx, bz, w
             in zip(imus, bias[0::2], bias[1::2], weight)]
    info = {"imus": [p for p, *_ in imus], "weights": weight.tolist(),
            "noise_per_imu": sigma.tolist(), "bias_xi": bias[0::2].tolist(),
            "bias_zeta": bias[1::2].tolist(), **info}
    return SlewRate(rate_of(bias), "gyros", noise, info, gyros)


def still_biases(channels, rate_of, noise: float, fs: float, pieces) -> tuple[np.ndarray, dict]:
    """Biases of gyro ``channels`` (list of (n,) arrays): each one's mean over the samples
    without slewing; ``rate_of(biases)`` gives the slew rate they leave. The still samples are
    first those where ``rate_of(0)`` stays below STILL_RATE (over WINDOW_S), then, twice, those
    outside :func:`slewing_mask` of the corrected rate. Fewer than STILL_MIN_S of them: no
    bias is removed (zeros). Returns (biases, {bias_method, still_s})."""
    bias = np.zeros(len(channels))
    m = int(round(WINDOW_S * fs))
    still = np.abs(moving_mean(rate_of(bias), m, pieces)) < STILL_RATE
    for _ in range(3):
        if still.sum() < STILL_MIN_S * fs:
            return np.zeros(len(channels)), {
                "bias_method": f"none: less than {STILL_MIN_S:g} s without slewing",
                "still_s": float(still.sum() / fs)}
        bias = np.array([np.mean(x[still]) for x in channels])
        still = ~slewing_mask(rate_of(bias), noise, fs, pieces)[0]
    return bias, {"bias_method": "mean outside the slewing intervals",
                  "still_s": float(still.sum() / fs)}


def regyro(sr: SlewRate, theta: np.ndarray, theta_tcp, sel) -> np.ndarray:
    """The gyro slew rate of :func:`gyro_slew_rate` re-evaluated at new inclinations theta
    (n_sel, N) / theta_tcp on the samples ``sel`` (its biases and weights kept)."""
    out = 0.0
    for p, wx, wz, bx, bz, w in sr.gyros:
        out = out + w * imu_slew_rate(wx[sel] - bx, wz[sel] - bz, imu_theta(p, theta, theta_tcp))
    return out


def imu_theta(prefix: str, theta: np.ndarray, theta_tcp):
    """The inclinations of the IMU ``prefix`` ("imu{i}" or "tcp") among theta (..., N) and
    theta_tcp (...)."""
    return theta_tcp if prefix == "tcp" else theta[..., int(prefix[3:]) - 1]


def channel_slew_rate(log: SensorLog, table) -> SlewRate | None:
    """Slew rate from the log's ``slew_rate`` or ``slew_angle`` channel (``table``: the boom's
    [slew]; its ``signal`` chooses, default the rate when present). A slew angle (rad) is
    unwrapped and differentiated by a quadratic Savitzky-Golay filter over ``smoothing_s``
    (zero phase), piece by piece. None when the log has neither channel."""
    want = table.signal
    name = ("slew_rate" if want == "rate" else "slew_angle" if want == "angle" else
            "slew_rate" if "slew_rate" in log.extra else "slew_angle")
    if name not in log.extra:
        return None
    x = _bridged(log.extra[name], log.meta.source, name)
    if name == "slew_rate":
        rate = x
    else:
        rate = np.zeros_like(x)
        win = int(round(table.smoothing_s * log.fs)) // 2 * 2 + 1
        for sl in log.pieces():
            a = np.unwrap(x[sl])
            if a.size >= 5:
                rate[sl] = savgol_filter(a, min(max(win, 5), a.size // 2 * 2 - 1), 2, deriv=1,
                                         delta=log.dt)
    source = table.source if table.source in ("imu", "joint") else "column"
    info = {"channel": name}
    if name == "slew_angle":
        info["smoothing_s"] = table.smoothing_s
    noise = white_noise_std(rate)
    if source == "imu":  # a turret gyro: its bias removed like the segment gyros'
        bias, more = still_biases([rate], lambda b: rate - b[0], noise, log.fs, log.pieces())
        rate = rate - bias[0]
        info.update(bias=float(bias[0]), **more)
    return SlewRate(rate, source, noise, info)


def _bridged(x: np.ndarray, source: str, name: str) -> np.ndarray:
    """x with NaN/inf samples linearly interpolated (ends: the nearest value)."""
    ok = np.isfinite(x)
    if ok.all():
        return np.asarray(x, float)
    if not ok.any():
        raise InputError(f"{source}: the slew channel {name} has no finite value; check the "
                         "recording or use [slew] source = \"gyros\" (docs/slewing.md)")
    idx = np.arange(x.size)
    return np.interp(idx, idx[ok], x[ok])


# ---------------------------------------------------------------------------- the compensation
def slew_rate(log: SensorLog, table, theta, theta_tcp=None) -> SlewRate | None:
    """The log's slew rate from the source the boom's ``[slew]`` table names (``table``):
    "auto" a slew channel if the log has one, else the gyros; "gyros" the gyros only; "imu",
    "joint", "column" the channel, an InputError naming it when the log lacks it. None when
    there is no source. ``theta`` (n, N), ``theta_tcp``: the IMUs' inclinations for (S1)."""
    if table.source == "gyros":
        return gyro_slew_rate(log, theta, theta_tcp)
    sr = channel_slew_rate(log, table)
    if sr is not None:
        return sr
    if table.source == "auto":
        return gyro_slew_rate(log, theta, theta_tcp)
    raise InputError(_missing_channel(log, table))


def _missing_channel(log: SensorLog, table) -> str:
    what = {"imu": f"the turret IMU on topic {table.topic} (gyro axis {table.axis})",
            "joint": f"the joint {table.joint!r} of the JointState on topic {table.topic}",
            "column": "a slew_rate or slew_angle column"}[table.source]
    if table.signal:
        what += f" ({'slew_rate' if table.signal == 'rate' else 'slew_angle'})"
    seen = log.meta.channel_info.get("slew", {}).get("found")
    have = f"; the log has {seen}" if seen else ""
    return (f"{log.meta.source}: the boom file's [slew] source = \"{table.source}\" names {what}, "
            f"which the log does not have{have}; record it, or set [slew] source = \"gyros\" "
            "(or run with --slew off) (docs/slewing.md#the-slew-rate)")


def slew_statistics(log: SensorLog, rate: np.ndarray, mask: np.ndarray) -> dict:
    """run.json's slew statistics: max_abs_rate_rad_s, fraction_slewing, slewing_s and the
    ``intervals`` of ``mask`` (docs/slewing.md#what-a-run-records)."""
    return {"max_abs_rate_rad_s": float(np.max(np.abs(rate))) if rate.size else 0.0,
            "fraction_slewing": float(mask.mean()) if mask.size else 0.0,
            "slewing_s": float(mask.sum() * log.dt), "intervals": intervals(log.t, mask, rate)}


def inclinations(log: SensorLog):
    """(theta (n, N), theta_tcp (n,) or None): the IMUs' accelerometer inclinations (eq. 25)."""
    th = theta_from_specific_force(log.f_xi, log.f_zeta)
    tcp = theta_from_specific_force(log.tcp_f_xi, log.tcp_f_zeta) if log.has_tcp else None
    return th, tcp


def remove_centripetal(log: SensorLog, sr: SlewRate, mask, theta, theta_tcp, radii):
    """(log, slew rate, iteration record): (S2) removed from every IMU on the samples ``mask``,
    iterated: the inclinations theta (n, N) / theta_tcp (n,) (eq. 25, at first as read), the
    slew rate at them (S1, or the channel's), the radii ``radii(theta_sel)`` -> (r (k, N), r_tcp
    (k,)) in m, the corrected accelerometers, until no inclination changes by more than
    TOLERANCE (at most MAX_ITERATIONS; a ``warning`` in the record otherwise). New arrays; the
    input log is not changed."""
    sel = np.flatnonzero(mask)
    fx, fz, th = log.f_xi[sel], log.f_zeta[sel], theta[sel]
    tcp, tth = log.has_tcp, None
    if tcp:
        tfx, tfz, tth = log.tcp_f_xi[sel], log.tcp_f_zeta[sel], theta_tcp[sel]
    change, k = np.inf, 0
    th0 = th
    while change > TOLERANCE and k < MAX_ITERATIONS:
        k += 1
        om = regyro(sr, th, tth, sel) if sr.gyros else sr.rate[sel]
        r, r_tcp = radii(th)
        dx, dz = centripetal_specific_force(om[:, None], r, th)
        gx, gz = fx - dx, fz - dz
        new = theta_from_specific_force(gx, gz)
        change = float(np.max(np.abs(new - th)))
        th = new
        if tcp:
            tdx, tdz = centripetal_specific_force(om, r_tcp, tth)
            tgx, tgz = tfx - tdx, tfz - tdz
            tnew = theta_from_specific_force(tgx, tgz)
            change = max(change, float(np.max(np.abs(tnew - tth))))
            tth = tnew
    arrays = {"f_xi": (log.f_xi, gx), "f_zeta": (log.f_zeta, gz)}
    if tcp:
        arrays.update(tcp_f_xi=(log.tcp_f_xi, tgx), tcp_f_zeta=(log.tcp_f_zeta, tgz))
    new_arrays = {}
    for name, (a, v) in arrays.items():
        new_arrays[name] = a.copy(order="K")
        new_arrays[name][sel] = v
    rate = sr.rate.copy()
    rate[sel] = om
    record = {"iterations": k, "converged": change <= TOLERANCE, "last_change_rad": change,
              "tolerance_rad": TOLERANCE,
              "max_correction_deg": float(np.degrees(np.max(np.abs(th - th0))))}
    if change > TOLERANCE:
        record["warning"] = (f"the slew compensation did not converge in {MAX_ITERATIONS} "
                             f"iterations (last change {change:.2g} rad); the slew rate or the "
                             "radius may be implausible")
    return replace(log, **new_arrays), rate, record

