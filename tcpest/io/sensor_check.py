"""Per-IMU sensor-configuration check: each gyro against the rate of its own accelerometer
inclination (docs/sensor-check.md).

Physics. The accelerometer inclination of eq. (25), theta_a = atan2(f_xi, f_zeta), is the
segment inclination plus the tilt of the apparent gravity, theta_a = theta + beta with
beta = atan2(a_x, g + a_y) ~ a_x / g (a_x: horizontal acceleration of the IMU). The gyro measures
d theta / dt. At frequency f a horizontal motion X of the IMU adds (2 pi f)^2 X / g to theta_a,
so the transfer function H(f) from omega to d theta_a / dt is

    H(f) = G (1 + c(f)),   c(f) = -(2 pi f)^2 X(f) / (g Theta(f))   (a lever arm R = X / Theta)

with G = 1 for a correctly configured IMU, 1/57.3 for a gyro in deg/s read as rad/s, -1 for a
flipped gyro sign, a flipped xi or zeta axis, or xi/zeta swapped. Two bands are used:

- *joint moves* (below ``F_MOVES`` = 0.1 Hz): c is small for any boom (|c| < 0.4 for a lever
  arm of 10 m), so gain and sign are measured directly by a band-limited regression.
- *vibration* (``F_VIB`` = 0.15 .. 1.5 Hz, pumping and the boom's modes): c is anything from
  -5 to +100 on the outer segments, so only the order of magnitude (deg/s) is judged there,
  by the largest coherent |H| scaled by 1 / (1 + (f / 0.3 Hz)^2); and the sign of the first
  segment, which turns about a joint fixed to the machine (c >= 0 while it points upwards).
- *whole-boom kinematics* (:mod:`tcpest.io.kinematic_check`, vibration band, needs the boom's
  geometry): the rigid chain predicts every accelerometer from all gyros, so the translation c
  is known; it confirms or refutes the sign (and the axes) of every IMU that vibrates.

Slewing (:mod:`tcpest.io.slew_check`): the slews a slew-rate source shows are removed before
these tests (:func:`check_log`); a planar log's centripetal signature leaves its joint moves
unjudged.

An IMU is "ok" only when one of these confirmed its sign and gain; otherwise it has no verdict.
The verdict is the first test in ``DECIDERS`` that decides. Thresholds and their measured
margins: docs/sensor-check.md#thresholds-and-margins.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from tcpest.conventions import G
from tcpest.io.kinematic_check import D_FIND, D_OK, FIT_MIN, REFLECTIONS, KinematicTest
from tcpest.io.slew_check import CentripetalSignature, SlewCheck, recognise_slew
from tcpest.io.spectra import block_mean, cross_spectra, lowpass
from tcpest.jsonsafe import json_safe
from tcpest.log import Gap, SensorLog

F_MOVES = 0.1  # Hz, upper edge of the joint-move band
F_VIB = (0.15, 1.5)  # Hz, vibration band
F_SCALE = 0.3  # Hz, |H| is scaled by 1 / (1 + (f / F_SCALE)^2) in the vibration band
F_SIGN1 = 0.45  # Hz, seg1 sign: coherent bins up to this frequency
FS_WORK = 20.0  # Hz, the check works on block means at about this rate
SEG_S = 10.0  # s, Welch segment length (0.1 Hz resolution)
MIN_AVERAGES = 8  # Welch segments needed before coherence means anything
COHERENT = 0.9  # coherence^2 of a bin that counts
NO_COHERENCE = 0.5  # below this in every vibration bin: the gyro does not see the same motion
MOVES_R = 0.9  # correlation needed in the joint-move band
MOVES_SNR = 4.0  # band-limited signal std / white-noise std needed in the joint-move band
MOVES_EDGE_S = 10.0  # s dropped at both ends of a piece (filter transients, about 1 / F_MOVES)
MOVES_MIN_S = 20.0  # s of data needed in the joint-move band after the edges
MOVES_BETTER = 1.3  # joint moves: another accelerometer whose gain is this much closer to 1 wins
INCL_MAX_DEG = 93.0  # an accelerometer reading beyond this may be upside down (f_zeta < 0)
ACTIVE_SNR = 10.0  # vibration-band std / white-noise std of "the sensor sees motion"
MAX_SECONDS = 300.0  # s analysed (the most active stretch of a longer log)
NOISE_SAMPLES = 5000  # rows used for the white-noise estimates
DEG = 180.0 / math.pi
SLEWING_SEE = "see the slewing warning and docs/sensor-check.md#slewing"

# verdict thresholds on the gain k = omega / (d theta_a / dt) (1: rad/s, 57.3: deg/s read as rad/s)
K_DEG_ERROR, K_DEG_WARN = 12.0, 4.2  # vibration band: k above these
K_RAD_ERROR, K_RAD_WARN = 1 / 40.0, 1 / 13.7  # vibration band: k below these (rad/s given as deg/s)
K_MOVES_OK = (0.5, 2.0)  # joint moves: |k| inside: consistent
K_MOVES_UNITS = (19.0, 172.0)  # joint moves: |k| inside: a factor 57.3 (deg/s) off
SEG1_SIGN_ERROR, SEG1_LOW = -0.5, 0.8  # seg1, vibration band: H at or below / below these
SEG1_HIGH = 5.0  # seg1: H above this: the gyro reads too little
VIB_MEASURED = "0.15 .. 2.1"  # k of correct IMUs in the vibration band (docs/sensor-check.md)
SEG1_SIN_MIN = -0.17  # seg1 sign rule only where sin(theta_a) >= this (theta_a in -10 .. 190 deg)


@dataclass
class ImuCheck:
    """Result of the check for one IMU (``to_dict`` is what ``LogMeta.sensor_check`` keeps)."""

    imu: str  # role: seg1..segN or tcp
    columns: list  # canonical columns checked
    verdict: str = "no-verdict"  # "ok", "warning", "error", "no-verdict"
    finding: str | None = None  # "deg/s", "rad/s", "sign", "gain", "no-coherence", None
    gain: float | None = None  # k = omega / (d theta_a / dt) in the band that decided
    coherence: float | None = None  # coherence^2 (vibration) or r^2 (joint moves) of that estimate
    band: list | None = None  # [lo, hi] Hz of that estimate
    band_name: str | None = None  # "joint moves", "vibration" or "kinematics"
    message: str = ""
    inclination_deg: float | None = None  # median accelerometer inclination theta_a
    accel_g: float | None = None  # median |f| / g
    moves: dict = field(default_factory=dict)  # gain, r, snr of the joint-move band
    vibration: dict = field(default_factory=dict)  # gain, coherence, f_hz, h_low, bins, ...
    kinematics: dict = field(default_factory=dict)  # gain, margin, closest, fit, found, boom, ...

    def to_dict(self) -> dict:
        """JSON-ready (numbers as floats, non-finite as None)."""
        return json_safe(asdict(self))


def _imus(log):
    """(role, columns, f_xi, f_zeta, omega) of every IMU with a gyro."""
    return [(role, [f"{pre}_f_xi", f"{pre}_f_zeta", f"{pre}_omega"], fx, fz, w)
            for role, pre, fx, fz, w in log.imus() if w is not None]


def analysis_pieces(log, max_seconds: float = MAX_SECONDS) -> list[slice]:
    """Gap-free stretches to analyse, at most ``max_seconds`` in total: the longest pieces; a
    piece longer than that is cut to its most active window (largest gyro variance)."""
    n_max = max(2, int(max_seconds / log.dt))
    pieces = sorted(log.pieces(), key=lambda s: s.start - s.stop)
    out, total = [], 0
    for sl in pieces:
        n = sl.stop - sl.start
        if total >= n_max:
            break
        if n > n_max - total:
            k = n_max - total
            block = max(1, int(10.0 / log.dt))  # 10 s blocks, activity from every 8th sample
            nb = n // block
            w = log.omega[sl.start:sl.start + nb * block].reshape(nb, block, -1)[:, ::8]
            v = np.nansum(w * w, axis=(1, 2))
            kb = max(1, min(nb, k // block))
            c = np.concatenate(([0.0], np.cumsum(v)))
            best = int(np.argmax(c[kb:] - c[:-kb])) if nb >= kb else 0
            a = sl.start + best * block
            sl = slice(a, min(sl.stop, a + k))
        out.append(sl)
        total += sl.stop - sl.start
    return sorted(out, key=lambda s: s.start)


def analysed_log(log, max_seconds: float = MAX_SECONDS):
    """The samples of :func:`analysis_pieces` as one log (its pieces apart by gaps; the log
    itself when that is all of it). Shares the log's meta."""
    pieces = analysis_pieces(log, max_seconds)
    if sum(p.stop - p.start for p in pieces) == log.n_samples:
        return log
    idx = np.concatenate([np.arange(p.start, p.stop) for p in pieces])
    ends = np.cumsum([p.stop - p.start for p in pieces])
    gaps = [Gap(int(k), float(log.t[a.stop - 1]), float(log.t[b.start]))
            for k, a, b in zip(ends[:-1], pieces[:-1], pieces[1:])]
    return SensorLog.from_columns({k: v[idx] for k, v in log.columns().items()},
                                  replace(log.meta, gaps=gaps))


def measure(log, max_seconds: float = MAX_SECONDS, boom=None) -> dict:
    """Spectra and joint-move regressions of every IMU with a gyro, and the whole-boom
    kinematic test when ``boom`` gives the geometry (the numbers behind the verdicts). Works on
    block means at about ``FS_WORK`` Hz of :func:`analysis_pieces`."""
    imus, every = _imus(log), log.imus()
    k = len(imus)
    q = max(1, int(log.fs // FS_WORK))
    fs_d = log.fs / q
    nper = int(round(SEG_S * fs_d))
    acc = {"Pxx": 0.0, "Pyy": 0.0, "Pxy": 0.0, "avg": 0, "f": None,
           "L": np.zeros((4, k)), "L_c": np.zeros((k, k)), "L_s": 0.0, "noise_w": [], "noise_th": [], "theta": [],
           "fmag": [], "imus": imus, "fs_d": fs_d, "fs": log.fs, "kinematic": None,
           "signature": None}
    if not imus or log.n_samples < 4 or not fs_d > 4 * F_MOVES:
        return acc  # (a sample rate below 0.4 Hz: nothing to judge)
    acc["kinematic"] = kin = _kinematic_test(log, boom, every, imus, fs_d)
    acc["signature"] = sig = _signature(log, boom, imus)
    with_gyro = [j for j, m in enumerate(every) if m[4] is not None]
    edge = int(MOVES_EDGE_S * fs_d)
    for sl in analysis_pieces(log, max_seconds):
        if sl.stop - sl.start < 2 * q + 1:
            continue
        # block means of the specific force (a vector average) give theta_a at the work rate
        fa, fb = (np.column_stack([block_mean(m[c][sl], q) for m in every]) for c in (2, 3))
        w = np.column_stack([block_mean(m[4][sl], q) for m in imus])
        if not (np.isfinite(fa).all() and np.isfinite(fb).all() and np.isfinite(w).all()):
            continue  # (the time base leaves IMU channels finite; never guess around NaN)
        if kin is not None:
            kin.add_piece(fa, fb, w, fs_d)
        a, b = fa[:, with_gyro], fb[:, with_gyro]
        # white-noise levels from sample-to-sample differences of the first NOISE_SAMPLES rows
        sub = slice(sl.start, min(sl.stop, sl.start + NOISE_SAMPLES))
        acc["noise_w"].append(np.array([np.std(np.diff(m[4][sub])) for m in imus]) / math.sqrt(2))
        fmag = np.median(np.hypot(a, b), axis=0)
        acc["fmag"].append(fmag)
        acc["noise_th"].append(np.array([np.std(np.diff(m[2][sub])) for m in imus]) / math.sqrt(2)
                               / np.maximum(fmag, 1e-12))
        th = np.unwrap(np.arctan2(a, b), axis=0)
        acc["theta"].append(th)
        y = np.gradient(th, 1.0 / fs_d, axis=0)
        if th.shape[0] >= 2 * nper:
            f, pxx, pyy, pxy, n_avg = cross_spectra(w, y, fs_d, nper)
            acc["Pxx"] = acc["Pxx"] + pxx
            acc["Pyy"] = acc["Pyy"] + pyy
            acc["Pxy"] = acc["Pxy"] + pxy
            acc["avg"] += n_avg
            acc["f"] = f
        if th.shape[0] - 2 * edge >= MOVES_MIN_S * fs_d / 2 and th.shape[0] > 15:  # >= 10 s left
            w_lp, th_lp = lowpass(w, fs_d, F_MOVES), lowpass(th, fs_d, F_MOVES)
            if sig is not None:
                noise = _band_noise(acc["noise_w"][-1], acc["noise_th"][-1], log.fs)
                sig.add_piece(th_lp, w_lp, fs_d, edge, np.hypot(*noise))
            x = w_lp[edge:th.shape[0] - edge]
            yl = np.gradient(th_lp, 1.0 / fs_d, axis=0)[edge:th.shape[0] - edge]
            x, yl = x - x.mean(axis=0), yl - yl.mean(axis=0)
            acc["L"] += np.array([(x * x).sum(0), (yl * yl).sum(0), (x * yl).sum(0),
                                  np.full(k, x.shape[0])])
            acc["L_c"] += x.T @ yl  # every gyro against every accelerometer
            acc["L_s"] += x.shape[0] / fs_d
    return acc


def _kinematic_test(log, boom, every, imus, fs_d) -> KinematicTest | None:
    """The whole-boom test of this log (None without a geometry of its segment count)."""
    if boom is None or boom.n_segments != log.n_segments:
        return None
    return KinematicTest([m[0] for m in every], [m[0] for m in imus], boom.segment_lengths,
                         [boom.imu_fraction(i + 1) for i in range(log.n_segments)],
                         (F_VIB[0], min(F_VIB[1], fs_d / 4)))


def _signature(log, boom, imus) -> CentripetalSignature | None:
    """The centripetal signature of this log (None without a geometry of its segment count)."""
    if boom is None or boom.n_segments != log.n_segments:
        return None
    return CentripetalSignature([m[0] for m in imus], boom.segment_lengths,
                                [boom.imu_fraction(i + 1) for i in range(log.n_segments)],
                                boom.slew_axis_offset)


def _band_noise(nw, nt, fs):
    """White noise in the joint-move band (below F_MOVES) of a gyro whose samples have the noise
    ``nw`` (rad/s) and of the derivative of an accelerometer inclination with ``nt`` (rad), at
    the log rate ``fs``: (gyro, d theta_a / dt), rad/s."""
    return (nw * np.sqrt(2 * F_MOVES / fs),
            nt * np.sqrt(2 / fs * (2 * math.pi) ** 2 * F_MOVES ** 3 / 3))


def _moves(acc, j) -> dict:
    """Joint-move band of IMU j: gain k, correlation r, signal-to-noise of both signals."""
    sxx, syy, sxy, n = acc["L"][:, j]
    if n < 2 or acc["L_s"] < MOVES_MIN_S or sxx <= 0 or syy <= 0:
        return {}
    sx, sy = math.sqrt(sxx / n), math.sqrt(syy / n)
    nw = float(np.mean([v[j] for v in acc["noise_w"]]))
    nt = float(np.mean([v[j] for v in acc["noise_th"]]))
    band_w, band_t = (float(v) for v in _band_noise(nw, nt, acc["fs"]))
    r = sxy / math.sqrt(sxx * syy)
    g = sxy / sxx
    # the other accelerometer that follows this gyro best
    syy_all = acc["L"][1]
    r_all = acc["L_c"][j] / np.sqrt(sxx * np.maximum(syy_all, 1e-300))
    r_all[j] = 0.0
    i = int(np.argmax(np.abs(r_all)))
    other = ({"imu": acc["imus"][i][0], "r": float(r_all[i]),
              "gain": sxx / acc["L_c"][j, i] if acc["L_c"][j, i] else math.inf}
             if len(r_all) > 1 else {})
    return {"gain": (1.0 / g) if g != 0 else math.inf, "r": r, "seconds": acc["L_s"],
            "snr": min(sx / band_w if band_w > 0 else math.inf, sy / band_t if band_t > 0 else math.inf),
            "band": [0.0, F_MOVES], "other": other}


def _vibration(acc, j) -> dict:
    """Vibration band of IMU j: coherent bins, scaled gain, seg1 sign value, activity."""
    if acc["f"] is None or acc["avg"] < MIN_AVERAGES:
        return {}
    f = acc["f"]
    pxx, pyy, pxy = acc["Pxx"][:, j], acc["Pyy"][:, j], acc["Pxy"][:, j]
    band = (f >= F_VIB[0]) & (f <= min(F_VIB[1], acc["fs_d"] / 4))
    with np.errstate(divide="ignore", invalid="ignore"):
        coh = np.abs(pxy) ** 2 / (pxx * pyy)
        h = (pxy / pxx).real
    coh = np.where(np.isfinite(coh), coh, 0.0)
    df = f[1] - f[0]
    nw = float(np.mean([v[j] for v in acc["noise_w"]]))
    nt = float(np.mean([v[j] for v in acc["noise_th"]]))
    fs, width = acc["fs"], F_VIB[1] - F_VIB[0]
    act_w = math.sqrt(max(pxx[band].sum() * df, 0.0)) / max(nw * math.sqrt(2 * width / fs), 1e-300)
    act_t = math.sqrt(max(pyy[band].sum() * df, 0.0)) / max(
        nt * math.sqrt(2 / fs * (2 * math.pi) ** 2 * (F_VIB[1] ** 3 - F_VIB[0] ** 3) / 3), 1e-300)
    out = {"averages": int(acc["avg"]), "max_coherence": float(coh[band].max()) if band.any() else 0.0,
           "activity_gyro": act_w, "activity_accel": act_t, "band": [F_VIB[0], F_VIB[1]]}
    sel = band & (coh >= COHERENT)
    if not sel.any():
        return out
    fk, hk, ck = f[sel], h[sel], coh[sel]
    scaled = np.abs(hk) / (1 + (fk / F_SCALE) ** 2)
    b = int(np.argmax(scaled))
    fsort = np.sort(fk)
    low = fk <= F_SIGN1
    out.update(gain=1.0 / scaled[b] if scaled[b] > 0 else math.inf, coherence=float(ck[b]),
               f_hz=float(fk[b]), bins=int(sel.sum()),
               clusters=1 + int(np.sum(np.diff(fsort) > 1.5 * df)),
               h_low=float(np.median(hk[low])) if low.any() else None,
               h_low_coherence=float(np.median(ck[low])) if low.any() else None)
    return out


def check_imus(log, max_seconds: float = MAX_SECONDS, boom=None, *,
               boom_stated: bool = True) -> list[ImuCheck]:
    """Measure and judge every IMU with a gyro (see the module docstring); no exceptions.

    ``boom``: the geometry of the whole-boom kinematic test (None: no such test);
    ``boom_stated``: False when it is only the default boom (its findings are then warnings)."""
    return check_log(log, max_seconds, boom, boom_stated=boom_stated)[0]


def check_log(log, max_seconds: float = MAX_SECONDS, boom=None, *,
              boom_stated: bool = True) -> tuple[list[ImuCheck], SlewCheck]:
    """:func:`check_imus` and the slewing part (:mod:`tcpest.io.slew_check`): the IMUs are
    judged on the log with the slews it recognises compensated; its ``info`` gets the
    centripetal signature of that log."""
    part = analysed_log(log, max_seconds)
    slew = recognise_slew(part, boom)
    slew.info.update(analysed_s=part.n_samples * part.dt, log_s=log.n_samples * log.dt)
    acc = measure(slew.log, max_seconds, boom)
    kin = acc["kinematic"].evaluate() if acc["kinematic"] is not None else {}
    out = []
    thetas = np.concatenate(acc["theta"]) if acc.get("theta") else None
    for j, (role, cols, *_) in enumerate(acc["imus"]):
        c = ImuCheck(imu=role, columns=cols)
        if thetas is not None and thetas.shape[0]:
            c.accel_g = float(np.mean([v[j] for v in acc["fmag"]]) / G)
            c.inclination_deg = float(np.degrees(np.median(np.angle(np.exp(1j * thetas[:, j])))))
        c.moves, c.vibration = _moves(acc, j), _vibration(acc, j)
        if role in kin:
            c.kinematics = {**kin[role], "boom": boom.source, "boom_stated": boom_stated}
        out.append(c)
    if acc["signature"] is not None:
        slew.info["signature"] = _signature_result(acc["signature"].evaluate(), out)
    # a planar log that slews, or an IMU left out of the compensation: its joint-move band holds
    # the centripetal tilt, not the wiring
    planar = slew.info["source"] is None and slew.info.get("signature", {}).get("slewing", False)
    for c in out:
        if (planar or c.imu in slew.info.get("left_out", ())) and c.moves:
            c.moves["slewing"] = True
        judge(c)
    return out, slew


def _signature_result(sig: dict, checks) -> dict:
    """The centripetal signature, slewing only when no test says the gyros read a factor 57
    off (the median k of the vibration band outside K_RAD_WARN .. K_DEG_WARN, or of the joint
    moves inside K_MOVES_UNITS or its inverse): such gyros leave a residual of the boom's own
    motion, which grows with the radius as well."""
    vib = [c.vibration["gain"] for c in checks if "gain" in c.vibration]
    mv = [abs(c.moves["gain"]) for c in checks if c.moves and abs(c.moves["r"]) >= MOVES_R]
    k_vib = float(np.median(vib)) if vib else None
    k_mv = float(np.median(mv)) if mv else None
    units = ((k_vib is not None and not K_RAD_WARN < k_vib < K_DEG_WARN)
             or (k_mv is not None and any(K_MOVES_UNITS[0] <= x <= K_MOVES_UNITS[1]
                                          for x in (k_mv, 1 / max(k_mv, 1e-300)))))
    return {**sig, "gyro_scale_vibration": k_vib, "gyro_scale_moves": k_mv,
            "slewing": bool(sig.get("slewing")) and not units}


def judge(c: ImuCheck) -> None:
    """Verdict, finding, gain and message of one IMU from its measurements: the first of
    ``DECIDERS`` that decides; no verdict when none does."""
    for decide in DECIDERS:
        if decide(c):
            return
    _no_verdict(c)


def _moves_result(c: ImuCheck):
    """Joint moves: gain and sign measured directly; (verdict, finding, message) or None."""
    mv = c.moves
    if not (mv and not mv.get("slewing") and abs(mv["r"]) >= MOVES_R and mv["snr"] >= MOVES_SNR):
        return None
    k = mv["gain"]
    where = (f"in the joint moves (below {F_MOVES:g} Hz, r = {mv['r']:.2f}) the gyro reads "
             f"{k:.3g} x the rate of the accelerometer inclination")
    if K_MOVES_OK[0] <= k <= K_MOVES_OK[1]:
        return "ok", None, where + " (1 expected)"
    if -K_MOVES_OK[1] <= k <= -K_MOVES_OK[0]:
        return "error", "sign", where + "; gyro and accelerometer disagree in sign"
    if K_MOVES_UNITS[0] <= abs(k) <= K_MOVES_UNITS[1]:
        return "error", "deg/s", where + "; 57.3 means deg/s read as rad/s"
    if K_MOVES_UNITS[0] <= abs(1 / k) <= K_MOVES_UNITS[1]:
        return "error", "rad/s", where + "; 1/57.3 means rad/s converted as deg/s"
    return "warning", "gain", where + " (1 expected): a scale error, or the gyro of another IMU"


def _moves_say_ok(c: ImuCheck) -> bool:
    res = _moves_result(c)
    return res is not None and res[0] == "ok"


def _decide_moves_finding(c: ImuCheck) -> bool:
    """Joint moves that find a mistake."""
    res = _moves_result(c)
    if res is None or res[0] == "ok":
        return False
    c.gain, c.coherence, c.band, c.band_name = (c.moves["gain"], c.moves["r"] ** 2,
                                                c.moves["band"], "joint moves")
    _set(c, *res)
    return True


def _decide_moves_ok(c: ImuCheck) -> bool:
    """Joint moves that confirm the IMU, unless another IMU's accelerometer follows this gyro
    clearly better, or the whole-boom kinematics prefers another wiring, or the accelerometer
    may be upside down."""
    res = _moves_result(c)
    if (res is None or res[0] != "ok" or _follows_other(c) or _kinematics_disagree(c)
            or not _axes_plausible(c)):
        return False
    c.gain, c.coherence, c.band, c.band_name = (c.moves["gain"], c.moves["r"] ** 2,
                                                c.moves["band"], "joint moves")
    _set(c, *res)
    return True


def _follows_other(c: ImuCheck) -> dict | None:
    """Another IMU's accelerometer whose joint moves follow this gyro with a gain clearly closer
    to 1 (by a factor MOVES_BETTER) than its own: the gyro of that IMU?"""
    mv, o = c.moves, c.moves.get("other") or {}
    if not (o and abs(o["r"]) >= MOVES_R and o["gain"] > 0 and mv["gain"] > 0):
        return None
    closer = abs(math.log(o["gain"])) < abs(math.log(mv["gain"])) - math.log(MOVES_BETTER)
    return o if closer else None


def _axes_plausible(c: ImuCheck) -> bool:
    """An accelerometer reading beyond vertical (f_zeta < 0) may be upside down, which keeps
    gyro and accelerometer consistent: only the whole-boom kinematics can tell (by D_OK)."""
    if c.inclination_deg is None or abs(c.inclination_deg) <= INCL_MAX_DEG:
        return True
    return c.kinematics.get("upside_down", -math.inf) >= D_OK


def _kinematics_disagree(c: ImuCheck) -> bool:
    """The whole-boom kinematics explains this IMU and fits better with another wiring of its
    sign by at least D_OK: no other test may call it ok."""
    kn = c.kinematics
    return bool(kn) and kn["fit"] >= FIT_MIN and kn["margin"] <= -D_OK


def _decide_moves_incoherent(c: ImuCheck) -> bool:
    """Joint moves seen by both sensors that do not follow each other."""
    mv = c.moves
    if not (mv and not mv.get("slewing") and abs(mv["r"]) < NO_COHERENCE
            and mv["snr"] >= ACTIVE_SNR and "gain" not in c.vibration):
        return False
    c.coherence, c.band, c.band_name = mv["r"] ** 2, mv["band"], "joint moves"
    _set(c, "warning", "no-coherence",
         f"gyro and accelerometer both see joint moves (below {F_MOVES:g} Hz, "
         f"{mv['snr']:.0f}x the noise) but do not follow each other (r = {mv['r']:.2f}): the "
         "gyro of another IMU, or a gyro axis outside the boom plane")
    return True


def _decide_units(c: ImuCheck) -> bool:
    """Vibration band: the gyro's order of magnitude (deg/s, rad/s converted as deg/s), unless
    the joint moves measured the gain directly. A magnitude that fits rad/s decides nothing (the
    sign is left to the next tests)."""
    vb = c.vibration
    if "gain" not in vb or _moves_say_ok(c):
        return False
    k = vb["gain"]
    c.gain, c.coherence, c.band, c.band_name = k, vb["coherence"], vb["band"], "vibration"
    where = (f"in the vibration band ({vb['f_hz']:.2g} Hz, coherence^2 {vb['coherence']:.2f}) the "
             f"gyro reads {k:.3g} x the scaled rate of the accelerometer inclination "
             f"({VIB_MEASURED} measured for rad/s")
    single = vb["clusters"] < 2  # one frequency: its translation term could cancel the rotation
    if k >= K_DEG_ERROR and not single:
        _set(c, "error", "deg/s", where + ", about 57 for deg/s)")
    elif k >= K_DEG_WARN:
        _set(c, "warning", "deg/s", where + "): deg/s?")
    elif k <= K_RAD_ERROR and not single:
        _set(c, "error", "rad/s", where + ", about 1/57 for rad/s converted as deg/s)")
    elif k <= K_RAD_WARN:
        _set(c, "warning", "rad/s", where + "): rad/s converted as deg/s?")
    else:
        return False
    return True


def _kinematic_where(kn: dict) -> str:
    geometry = kn["boom"] if kn["boom_stated"] else "the default boom (pass --boom)"
    return (f"the whole-boom kinematics ({kn['band'][0]:g}..{kn['band'][1]:g} Hz, "
            f"{kn['seconds']:.0f} s, geometry of {geometry})")


def _decide_kinematic_finding(c: ImuCheck) -> bool:
    """The whole-boom kinematic test: a wiring change that fits far better is a finding (an
    error; a warning when the geometry is only the default boom's)."""
    kn = c.kinematics
    if not kn or not kn["found"]:
        return False
    f = kn["found"][0]
    kind = f["kind"]
    finding = ("sign" if kind == "gyro sign" or kind in REFLECTIONS else
               "swap" if kind == "gyro swap" else "axes")
    c.gain, c.coherence, c.band, c.band_name = kn["gain"], kn["fit"], kn["band"], "kinematics"
    _set(c, "error" if kn["boom_stated"] else "warning", finding,
         f"{_kinematic_where(kn)} fits the accelerometers far better with {f['change']} (fit "
         f"margin {f['margin']:.1f}, a finding from {D_FIND:g})"
         + ("; gyro and accelerometer disagree in sign" if finding == "sign" else ""))
    return True


def _decide_kinematic_ok(c: ImuCheck) -> bool:
    """The whole-boom kinematic test confirms the wiring as recorded: every alternative of its
    sign fits worse by D_OK, the wiring explains at least FIT_MIN of the IMU's accelerometer
    and the fitted gain is about 1."""
    kn = c.kinematics
    if not (kn and kn["margin"] >= D_OK and kn["fit"] >= FIT_MIN
            and K_MOVES_OK[0] <= kn["gain"] <= K_MOVES_OK[1] and _axes_plausible(c)):
        return False
    c.gain, c.coherence, c.band, c.band_name = kn["gain"], kn["fit"], kn["band"], "kinematics"
    _set(c, "ok", None, f"{_kinematic_where(kn)} confirms the wiring: it fits the accelerometers "
                        f"better than {kn['closest']} by a margin of {kn['margin']:.1f} ({D_OK:g} "
                        f"needed), with the gyro reading {kn['gain']:.3g} x the rate (1 expected)")
    return True


def _seg1_sign(c: ImuCheck):
    """Segment 1 turns about a joint fixed to the machine: its IMU's translation adds to the
    rotation in theta_a (c >= 0 while sin theta >= 0), so H below F_SIGN1 is >= 1 when correct.
    Returns (verdict, finding, message) or None."""
    vb = c.vibration
    h1 = vb.get("h_low")
    if c.imu != "seg1" or "gain" not in vb or h1 is None or c.inclination_deg is None:
        return None
    up = math.sin(math.radians(c.inclination_deg)) >= SEG1_SIN_MIN
    what = (f"segment 1 turns about a joint fixed to the machine, so below {F_SIGN1:g} Hz its "
            "accelerometer inclination moves with its gyro, d theta_a/dt = H omega with H >= 1: "
            f"measured H = {h1:.2f} (coherence^2 {vb['h_low_coherence']:.2f}) at an inclination "
            f"of {c.inclination_deg:.0f} deg")
    if up and h1 <= SEG1_SIGN_ERROR:
        return "error", "sign", what + ": gyro and accelerometer disagree in sign"
    if up and h1 < SEG1_LOW:
        return "warning", "gain", what + ": the gyro reads too much (a scale error, or the gyro of another IMU)"
    if up and h1 > SEG1_HIGH:
        return "warning", "gain", what + ": the gyro reads too little"
    if up:
        return "ok", None, what
    if h1 <= SEG1_SIGN_ERROR:
        return ("warning", "sign", what + ": segment 1 pointing down and a sign disagreement: "
                                          "probably a flipped xi axis")
    return None


def _decide_seg1_error(c: ImuCheck) -> bool:
    """Segment 1's sign rule, when it finds an error (before the other vibration tests; the
    joint moves measure directly)."""
    res = _seg1_sign(c)
    if res is None or res[0] != "error" or _moves_say_ok(c):
        return False
    _set(c, *res)
    return True


def _decide_seg1(c: ImuCheck) -> bool:
    """Segment 1's sign rule: ok (unless the whole-boom kinematics prefers another wiring of
    it), or a warning."""
    res = _seg1_sign(c)
    if res is None or (res[0] == "ok" and (_kinematics_disagree(c) or not _axes_plausible(c))):
        return False
    _set(c, *res)
    return True


def _decide_vibration_incoherent(c: ImuCheck) -> bool:
    """Vibration seen by both sensors without coherence."""
    vb = c.vibration
    if "gain" in vb or not (vb.get("activity_gyro", 0) >= ACTIVE_SNR
                            and vb.get("activity_accel", 0) >= ACTIVE_SNR
                            and vb.get("max_coherence", 1) < NO_COHERENCE):
        return False
    c.coherence, c.band, c.band_name = vb["max_coherence"], vb["band"], "vibration"
    _set(c, "warning", "no-coherence",
         f"gyro and accelerometer both see motion in the vibration band "
         f"({F_VIB[0]:g}..{F_VIB[1]:g} Hz) but are not coherent (coherence^2 <= "
         f"{vb['max_coherence']:.2f}): the gyro of another IMU, or a gyro axis outside "
         "the boom plane")
    return True


#: the tests in the order they decide an IMU's verdict (each returns True when it decided)
DECIDERS = (_decide_moves_finding, _decide_moves_incoherent, _decide_units, _decide_seg1_error,
            _decide_kinematic_finding, _decide_moves_ok, _decide_seg1, _decide_kinematic_ok,
            _decide_vibration_incoherent)


def _no_verdict(c: ImuCheck) -> None:
    """No test decided: say what was measured and why that does not settle the sign."""
    c.verdict, c.finding = "no-verdict", None
    kn = c.kinematics
    if _kinematics_disagree(c):
        other = _moves_result(c) or _seg1_sign(c)
        c.message = ("no verdict: " + (f"{other[2]}, but " if other else "")
                     + f"{_kinematic_where(kn)} fits the accelerometers better with "
                     f"{kn['closest']} (by {-kn['margin']:.1f}; a finding from {D_FIND:g})")
        return
    res = _moves_result(c) or _seg1_sign(c)
    if res and res[0] == "ok" and _follows_other(c):
        o = _follows_other(c)
        c.message = (f"no verdict: {res[2]}, but {o['imu']}'s accelerometer follows this gyro "
                     f"more closely ({o['gain']:.3g} x, r = {o['r']:.2f}): the gyro of {o['imu']}?")
        return
    if res and res[0] == "ok" and not _axes_plausible(c):
        c.message = (f"no verdict: {res[2]}, but the accelerometer reads {c.inclination_deg:.0f} "
                     "deg, beyond vertical: a segment pointing beyond vertical, or an "
                     "accelerometer mounted upside down (which keeps gyro and accelerometer "
                     "consistent; the whole-boom kinematics tells them apart when the boom vibrates)")
        return
    slews = c.moves.get("slewing")
    if "gain" not in c.vibration:
        c.message = ("no verdict: " + (f"the joint moves are not judged while the boom slews "
                                       f"({SLEWING_SEE}), and " if slews else "")
                     + "too little motion (a static log, or no stretch of "
                     f"{MIN_AVERAGES // 2 * SEG_S:g} s with motion above the sensor noise)")
        return
    why = ("the whole-boom kinematics needs the boom's geometry (a boom file with this segment "
           "count)" if not kn else
           f"the whole-boom kinematics could not tell: margin {kn['margin']:.1f} over "
           f"{kn['closest']} ({D_OK:g} needed), {kn['fit']:.0%} of the accelerometer explained "
           f"({FIT_MIN:.0%} needed), gain {kn['gain']:.3g}")
    c.message = (f"no verdict on the sign: in the vibration band the gyro's magnitude fits rad/s "
                 f"(k = {c.gain:.3g}), but there the accelerometer inclination of a segment also "
                 f"moves with its translation, so its phase does not tell the gyro's sign; {why}; "
                 + (f"the joint moves are not judged while the boom slews ({SLEWING_SEE}); a slow "
                    "joint move without slewing settles it" if slews else
                    "a slow joint move of a few degrees settles it"))


def _set(c: ImuCheck, verdict: str, finding, message: str) -> None:
    c.verdict, c.finding, c.message = verdict, finding, message
