"""Clock alignment of a reference instrument with a log (numbers only, no file I/O).

A reference instrument (total station, laser tracker, RTK GNSS at the TCP) records on its own
clock. The clocks are related by

    t_log = t_ref + offset_s + drift_ppm * 1e-6 * (t_ref - pivot_s)

(:meth:`Alignment.to_log_time`; ``drift_ppm`` is 0 unless a drift was estimated and found
significant). :func:`align_reference` estimates the offset by cross-correlating the reference
height with a *lag-free* height estimate of the log (:func:`zero_phase_height`): every causal
estimator lags during joint moves, and a correlation against such an estimate finds its lag, not
the clocks' offset. The steps:

1. **coarse**: the normalised (Pearson) cross-correlation of both signals resampled on a common
   uniform grid of :data:`GRID_FS` Hz, for every lag within ``center +- max_offset`` (FFT, with
   masks for gaps, O(n log n)); lags whose overlap is shorter than half the longest overlap (or
   than ``min_overlap`` s) are not used.
2. **sub-sample refinement**: the peak is refined by maximising the same correlation, now of the
   reference's own samples against the estimate interpolated at their shifted times (bounded
   Brent search around the coarse peak).
3. **checks**, each refused with an :class:`~tcpest.errors.InputError` ("<ref>: cannot align
   ...; pass --time-offset"): a reference or estimate too flat (standard deviation below
   :data:`MIN_STD` or below :data:`FLAT_NOISE_FACTOR` times the reference's noise), a weak peak
   (correlation below ``min_corr``), a peak at the edge of the search range, and a peak that is
   not unique: the runner-up peak must leave at least ``min_margin`` times the residual variance
   ``1 - r^2`` of the chosen one (pumping alone is periodic: its side peaks one stroke apart
   explain the reference as well as the true one; slow joint moves disambiguate).
4. **drift**: when the overlap is longer than :data:`DRIFT_AFTER_S`, the offset is refined again
   in windows of ``window_s`` s and a straight line fitted to the window offsets gives the drift.
   It is applied when it is *significant*: its slope differs from 0 by more than
   t(0.995, K - 2) standard errors (from the K windows' scatter about the line) and it moves the
   offset by at least :data:`DRIFT_MIN_EFFECT_S` across the overlap.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import fft as sfft
from scipy import optimize, signal, stats

from tcpest.conventions import specific_force
from tcpest.errors import InputError
from tcpest.estimate.inclination import accel_inclination
from tcpest.estimate.kinematics import boom_tcp

#: default search range (s) around the nominal offset
MAX_OFFSET = 30.0
#: a given offset further than this (s) from the one the correlation finds is warned about
GIVEN_TOLERANCE_S = 0.05
#: rate (Hz) of the common grid of the coarse correlation (the lag resolution before refinement)
GRID_FS = 20.0
#: weakest peak correlation that aligns
MIN_CORR = 0.5
#: the runner-up peak must leave at least this many times the residual variance of the peak
MIN_MARGIN = 2.0
#: local maxima of the correlation with less prominence are ripple, not peaks
PEAK_PROMINENCE = 0.01
#: a reference (or estimate) varying less than this (std, m) is too flat to align
MIN_STD = 1e-3
#: ... or less than this many times the reference's noise
FLAT_NOISE_FACTOR = 3.0
#: shortest overlap (s) a lag may have
MIN_OVERLAP = 10.0
#: overlaps longer than this (s) are aligned in windows and checked for drift
DRIFT_AFTER_S = 600.0
#: a drift smaller than this across the overlap (s) is not applied
DRIFT_MIN_EFFECT_S = 1e-3
#: the window offsets are searched within this distance (s) of the global offset
WINDOW_SEARCH_S = 0.5
#: cross-over of the zero-phase complementary filter of :func:`zero_phase_height` (Hz, order)
ZERO_PHASE_CUTOFF_HZ = 0.1
ZERO_PHASE_ORDER = 2
#: zero-phase low-pass of the gyro rates before they are differentiated (Hz)
RATE_CUTOFF_HZ = 2.0


@dataclass
class Alignment:
    """How the reference's clock maps onto the log's: t_log = t_ref + offset_s (+ drift)."""

    offset_s: float  # t_log - t_ref at pivot_s
    drift_ppm: float = 0.0  # 0 unless estimated and significant
    method: str = "auto"  # "auto" | "given"
    quality: dict = field(default_factory=dict)  # peak, margin, windows, residual lag std, ...
    lags_s: np.ndarray | None = None  # the coarse correlation curve (for the report)
    corr: np.ndarray | None = None
    pivot_s: float = 0.0  # reference time (s) at which offset_s holds

    def to_log_time(self, t_ref) -> np.ndarray:
        """Reference time stamps (s, its clock) on the log's clock."""
        t_ref = np.asarray(t_ref, float)
        return t_ref + self.offset_s + self.drift_ppm * 1e-6 * (t_ref - self.pivot_s)

    def summary(self) -> dict:
        """JSON-ready facts (the curve under "curve": lags_s, corr)."""
        out = {"time_offset_s": self.offset_s, "drift_ppm": self.drift_ppm,
               "pivot_s": self.pivot_s, "method": self.method, "quality": self.quality}
        if self.lags_s is not None and self.corr is not None:
            out["curve"] = {"lags_s": self.lags_s.tolist(), "corr": self.corr.tolist()}
        return out

    @classmethod
    def from_summary(cls, d: dict) -> Alignment:
        """The alignment recorded by :meth:`summary` (e.g. metrics.json's reference block)."""
        curve = d.get("curve") or {}
        arr = lambda k: np.asarray(curve[k], float) if k in curve else None
        return cls(offset_s=float(d["time_offset_s"]), drift_ppm=float(d.get("drift_ppm") or 0.0),
                   method=str(d.get("method", "auto")), quality=dict(d.get("quality") or {}),
                   lags_s=arr("lags_s"), corr=arr("corr"), pivot_s=float(d.get("pivot_s") or 0.0))


# ---------------------------------------------------------------------------------- samples
def sample_at(t, y, tq, max_step: float | None = None) -> np.ndarray:
    """y(t) linearly interpolated at ``tq``; NaN outside [t[0], t[-1]] (never extrapolated) and
    strictly between two samples more than ``max_step`` s apart (a gap). A query at a sample's
    own time returns that sample exactly, whatever its neighbours hold."""
    t, y, tq = np.asarray(t, float), np.asarray(y, float), np.asarray(tq, float)
    if t.size < 2:
        return np.where(tq == t[0], y[0], np.nan) if t.size else np.full(tq.shape, np.nan)
    j = np.clip(np.searchsorted(t, tq, side="right") - 1, 0, t.size - 2)
    h = t[j + 1] - t[j]
    u = (tq - t[j]) / h
    with np.errstate(invalid="ignore"):
        out = (1.0 - u) * y[j] + u * y[j + 1]
    out = np.where(u == 0.0, y[j], np.where(u == 1.0, y[j + 1], out))
    bad = (tq < t[0]) | (tq > t[-1]) | ~np.isfinite(tq)
    if max_step is not None:
        bad |= (h > max_step) & (u > 0.0) & (u < 1.0)
    out[bad] = np.nan
    return out


def three_point_noise(t, y) -> float:
    """Noise std (m) of irregular samples: the robust (MAD) spread of each sample's deviation
    from the straight line through its neighbours, normalised for white noise. An upper bound:
    the curvature of the motion between samples counts as noise (much so at 1-5 Hz)."""
    t, y = np.asarray(t, float), np.asarray(y, float)
    if t.size < 5:
        return float("nan")
    h1, h2 = t[1:-1] - t[:-2], t[2:] - t[1:-1]
    a, b = h2 / (h1 + h2), h1 / (h1 + h2)  # weights of the left and right neighbour
    r = (y[1:-1] - a * y[:-2] - b * y[2:]) / np.sqrt(1.0 + a * a + b * b)
    r = r[np.isfinite(r)]
    return float(1.4826 * np.median(np.abs(r - np.median(r)))) if r.size else float("nan")


def median_step(t) -> float:
    d = np.diff(np.asarray(t, float))
    return float(np.median(d)) if d.size else float("nan")


# ------------------------------------------------------------------------ lag-free estimate
def zero_phase_height(log, boom, cutoff_hz: float = ZERO_PHASE_CUTOFF_HZ,
                      order: int = ZERO_PHASE_ORDER) -> np.ndarray:
    """Lag-free TCP height (m) of ``log`` for aligning a reference: a zero-phase complementary
    filter of gyros and motion-compensated accelerometers, then the boom's kinematics (eq. 22,
    :func:`tcpest.estimate.kinematics.boom_tcp`).

    theta = theta_g + LP(theta_a - theta_g) per segment: theta_g the trapezoidal integral of
    the gyro rate, theta_a = atan2(f_xi, f_zeta) (eq. 25) and LP a Butterworth low-pass
    (``order``, ``cutoff_hz``) run forwards and backwards (``scipy.signal.sosfiltfilt``, zero
    phase, odd padding): the slow part (and the gyro bias, a ramp in theta_g) comes from the
    accelerometers, the fast part from the gyros, neither delayed. This fuses what the observer
    of eq. (27) fuses causally (and lags by about 0.1 s during joint moves). The
    accelerometers are first cleared of the IMUs' own acceleration (:func:`imu_accelerations`
    of a first pass), whose centripetal part, always of one sign during a move, would
    otherwise shift the estimate like a lag of several ms. Piece by piece (gaps); NaN samples
    are bridged for the filters and NaN again in the result.
    """
    f_xi, f_zeta, omega = log.f_xi.copy(), log.f_zeta.copy(), log.omega.copy()
    bad = ~(np.isfinite(f_xi) & np.isfinite(f_zeta) & np.isfinite(omega)).all(axis=1)
    theta = np.empty_like(f_xi)
    lp = signal.butter(order, cutoff_hz, btype="low", fs=log.fs, output="sos")
    rate_lp = signal.butter(2, min(RATE_CUTOFF_HZ, 0.4 * log.fs), btype="low", fs=log.fs,
                            output="sos")
    for sl in log.pieces():
        for arr in (f_xi[sl], f_zeta[sl], omega[sl]):
            _bridge_nan(arr)
        t, n = log.t[sl], log.t[sl].size
        theta[sl] = accel_inclination(f_xi[sl], f_zeta[sl])
        if n < 3 * (2 * order + 1):
            continue  # too short to filter: the accelerometer inclination as it is
        pad = min(n - 1, int(round(2.0 * log.fs / cutoff_hz)))  # two periods of the cut-off
        th_g = np.concatenate([np.zeros((1, omega.shape[1])), np.cumsum(
            0.5 * (omega[sl][1:] + omega[sl][:-1]) * np.diff(t)[:, None], axis=0)])
        th = th_g + signal.sosfiltfilt(lp, theta[sl] - th_g, axis=0, padlen=pad)
        w = signal.sosfiltfilt(rate_lp, omega[sl], axis=0, padlen=min(n - 1, 3 * 5))
        ax, ay = imu_accelerations(boom, th, w, np.gradient(w, t, axis=0))
        gx, gz = specific_force(th, np.zeros_like(ax), np.zeros_like(ay))
        fx, fz = specific_force(th, ax, ay)
        th_a = accel_inclination(f_xi[sl] - (fx - gx), f_zeta[sl] - (fz - gz))
        theta[sl] = th_g + signal.sosfiltfilt(lp, th_a - th_g, axis=0, padlen=pad)
    y = boom_tcp(theta, boom)[1]
    y[bad] = np.nan
    return y


def imu_accelerations(boom, theta, theta_dot, theta_ddot) -> tuple[np.ndarray, np.ndarray]:
    """Acceleration (a_x, a_y) in m/s^2, each (n, N), of every segment IMU of a rigid chain,
    eq. (22) differentiated twice: sum over the segments j up to the IMU's of l_j (theta_dd_j
    e_perp_j - theta_d_j^2 e_j), e_j = (cos, sin) theta_j, e_perp = (-sin, cos), l_j = L_j
    inboard and the IMU's position on its own segment."""
    L = np.asarray(boom.segment_lengths, float)
    c, s = np.cos(theta), np.sin(theta)
    ux = -theta_ddot * s - theta_dot ** 2 * c  # per unit length along each segment
    uy = theta_ddot * c - theta_dot ** 2 * s
    frac = np.array([boom.imu_fraction(i + 1) for i in range(L.size)])
    inner = lambda u: np.cumsum(L * u, axis=1) - L * u  # the segments inboard of each IMU
    return inner(ux) + frac * L * ux, inner(uy) + frac * L * uy


def _bridge_nan(a: np.ndarray) -> None:
    """Replace the NaN/inf samples of each column of ``a`` (in place) by linear interpolation."""
    for k in range(a.shape[1]):
        col = a[:, k]
        ok = np.isfinite(col)
        if not ok.all():
            idx = np.arange(col.size)
            col[~ok] = np.interp(idx[~ok], idx[ok], col[ok]) if ok.any() else 0.0


# ------------------------------------------------------------------------------- alignment
def align_reference(t_log, y_est, t_ref, y_ref, *, max_offset: float = MAX_OFFSET,
                    given: float | None = None, center: float = 0.0,
                    min_corr: float = MIN_CORR, min_margin: float = MIN_MARGIN,
                    min_overlap: float = MIN_OVERLAP, window_s: float | None = None,
                    drift_after: float = DRIFT_AFTER_S, log_max_step: float | None = None,
                    source: str = "reference") -> Alignment:
    """The clock offset (and drift) of a reference against a log, see the module docstring.

    ``t_log``, ``y_est``: the log's time base (s) and its lag-free height estimate
    (:func:`zero_phase_height`); ``t_ref``, ``y_ref``: the reference (its clock, m).
    ``given``: a known offset (s): returned as method "given"; the automatic search still runs
    around it and around 0 as a check (the better-correlating peak): its result, the correlation
    at the given offset and the curve in ``quality["check"]``, a difference of more than
    :data:`GIVEN_TOLERANCE_S` in ``quality["warnings"]``; never refusing. ``center``: the nominal offset the
    search is centred on. ``window_s``: drift window length (default: overlap / 12, 60-300 s).
    ``log_max_step``: longest step of ``t_log`` that is not a gap (default 1.5 median steps).
    ``source`` names the reference in messages. InputError when the search cannot align.
    """
    t_log, y_est = np.asarray(t_log, float), np.asarray(y_est, float)
    t_ref, y_ref = np.asarray(t_ref, float), np.asarray(y_ref, float)
    max_step = log_max_step if log_max_step is not None else 1.5 * median_step(t_log)
    if given is not None:
        return _given(t_log, y_est, t_ref, y_ref, float(given), max_offset, min_corr,
                      min_margin, min_overlap, window_s, drift_after, max_step, source)
    if not (math.isfinite(max_offset) and max_offset > 0):
        raise InputError(f"{source}: --max-offset must be a finite number of seconds > 0, got "
                         f"{max_offset!r}")
    ok = np.isfinite(t_ref) & np.isfinite(y_ref)
    t_ref, y_ref = t_ref[ok], y_ref[ok]
    coarse = _coarse(t_log, y_est, t_ref, y_ref, center, max_offset, min_overlap, max_step,
                     source)
    q = _check_coarse(coarse, t_ref, y_ref, min_corr, min_margin, max_offset, center, source)
    sel = _overlapping(t_log, t_ref, coarse["lag"] - 3 / GRID_FS, coarse["lag"] + 3 / GRID_FS)
    lag, r = _refine(t_log, y_est, t_ref[sel], y_ref[sel], coarse["lag"], 1.5 / GRID_FS,
                     max_step)
    q.update(peak_corr=r, coarse_lag_s=coarse["lag"], n_pairs=int(sel.sum()),
             overlap_s=coarse["overlap_s"], search_s=[center - max_offset, center + max_offset],
             grid_fs=GRID_FS)
    al = Alignment(offset_s=lag, method="auto", quality=q, lags_s=coarse["lags"],
                   corr=coarse["corr"], pivot_s=_pivot(t_ref[sel]))
    span = float(t_ref[sel][-1] - t_ref[sel][0]) if sel.any() else 0.0
    if span > drift_after:
        _drift(al, t_log, y_est, t_ref[sel], y_ref[sel], window_s, min_corr, max_step)
    else:
        q.update(windows=[], drift="not estimated: overlap of "
                 f"{span:.0f} s is not longer than {drift_after:g} s")
    return al


def _pivot(t) -> float:
    return float(0.5 * (t[0] + t[-1])) if t.size else 0.0


def _overlapping(t_log, t_ref, lag_lo, lag_hi) -> np.ndarray:
    """Reference samples whose shifted time lies inside the log for every lag in [lo, hi]."""
    return (t_ref + lag_lo >= t_log[0]) & (t_ref + lag_hi <= t_log[-1])


def _given(t_log, y_est, t_ref, y_ref, given, max_offset, min_corr, min_margin, min_overlap,
           window_s, drift_after, max_step, source) -> Alignment:
    """The given offset, checked by the automatic search around it and around 0 (the range of
    ``--time-offset auto``; the better-correlating peak of the two counts); never refused."""
    if not math.isfinite(given):
        raise InputError(f"{source}: --time-offset must be a finite number of seconds or "
                         f"'auto', got {given!r}")
    al = Alignment(offset_s=given, method="given", quality={"warnings": []})
    sel = np.isfinite(t_ref)
    al.pivot_s = _pivot(t_ref[sel])
    found, reasons = [], []
    for center in dict.fromkeys((given, 0.0)):
        try:
            found.append(align_reference(t_log, y_est, t_ref, y_ref, max_offset=max_offset,
                                         center=center, min_corr=min_corr,
                                         min_margin=min_margin, min_overlap=min_overlap,
                                         window_s=window_s, drift_after=drift_after,
                                         log_max_step=max_step, source=source))
        except InputError as exc:
            reasons.append(str(exc))
    if not found:
        al.quality["check"] = {"status": "failed", "reason": reasons[0]}
        return al
    auto = max(found, key=lambda a: a.quality["peak_corr"])
    al.lags_s, al.corr = auto.lags_s, auto.corr
    ok = np.isfinite(t_ref) & np.isfinite(y_ref)
    r_given = _pearson(y_ref[ok], sample_at(t_log, y_est, t_ref[ok] + given, max_step))
    peak = auto.quality.get("peak_corr")
    al.quality["check"] = {"status": "ok", "auto_offset_s": auto.offset_s,
                           "auto_drift_ppm": auto.drift_ppm, "peak_corr": peak,
                           "margin": auto.quality.get("margin"), "given_corr": r_given,
                           "search_s": auto.quality.get("search_s")}
    if abs(auto.offset_s - given) > GIVEN_TOLERANCE_S:
        al.quality["warnings"].append(given_offset_warning(source, given, auto.offset_s, peak,
                                                           r_given))
    return al


def given_offset_warning(source, given: float, found: float, peak: float,
                         r_given: float) -> str:
    """The warning when the correlation finds another offset than the given one: both offsets
    with the convention, the correlation at each, and a flipped sign named."""
    at_given = f", {r_given:.3f} at the given one" if math.isfinite(r_given) else ""
    flipped = (": the opposite sign (a reference clock ahead of the log's has a negative offset)"
               if abs(found + given) <= GIVEN_TOLERANCE_S else "")
    return (f"{source}: given --time-offset {given:+.3f} s, the correlation finds {found:+.3f} s "
            f"(t_log = t_ref + offset; r = {peak:.3f} there{at_given}){flipped}; the given "
            "offset is used: check it, or use --time-offset auto")


def _grid_values(t, y, t0: float, dt: float, n: int, max_step) -> tuple[np.ndarray, np.ndarray]:
    v = sample_at(t, y, t0 + dt * np.arange(n), max_step)
    m = np.isfinite(v)
    return np.where(m, v, 0.0), m.astype(float)


def _coarse(t_log, y_est, t_ref, y_ref, center, max_offset, min_overlap, max_step, source) -> dict:
    """Pearson correlation for lags center + k dt, |k dt| <= max_offset, by FFT on a grid."""
    dt = 1.0 / GRID_FS
    lo, hi = center - max_offset, center + max_offset
    if t_ref.size < 2 or t_ref[-1] + hi < t_log[0] or t_ref[0] + lo > t_log[-1]:
        raise InputError(_no_overlap(source, t_log, t_ref, center, max_offset))
    # the reference on its clock: only the part that can meet the log within the search range
    a0 = max(t_ref[0], t_log[0] - hi)
    a1 = min(t_ref[-1], t_log[-1] - lo)
    ny = int(math.floor((a1 - a0) / dt)) + 1
    K = int(math.ceil(max_offset / dt))
    ref_step = 3.0 * median_step(t_ref)
    yv, ym = _grid_values(t_ref, y_ref, a0, dt, ny, ref_step)
    xv, xm = _grid_values(t_log, y_est, a0 + center - K * dt, dt, ny + 2 * K, max_step)
    if ym.sum() < 2 or xm.sum() < 2:
        raise InputError(_no_overlap(source, t_log, t_ref, center, max_offset))
    yv = np.where(ym > 0, yv - np.sum(yv * ym) / ym.sum(), 0.0)
    xv = np.where(xm > 0, xv - np.sum(xv * xm) / xm.sum(), 0.0)
    L = sfft.next_fast_len(xv.size + yv.size, real=True)
    fa = sfft.rfft(np.stack([ym, yv * ym, yv * yv * ym]), L, axis=1).conj()
    fb = sfft.rfft(np.stack([xm, xv * xm, xv * xv * xm]), L, axis=1)
    corr = lambda i, j: sfft.irfft(fb[i] * fa[j], L)[: 2 * K + 1]
    N, Sx, Sxx = corr(0, 0), corr(1, 0), corr(2, 0)
    Sy, Syy, Sxy = corr(0, 1), corr(0, 2), corr(1, 1)
    N = np.round(N)
    with np.errstate(invalid="ignore", divide="ignore"):
        den = np.sqrt(np.clip(N * Sxx - Sx * Sx, 0, None) * np.clip(N * Syy - Sy * Sy, 0, None))
        r = (N * Sxy - Sx * Sy) / den
    overlap = N * dt
    best = float(overlap.max())
    if best < min_overlap:
        raise InputError(f"{source}: cannot align: the reference overlaps the log by at most "
                         f"{best:.3g} s within the search range {lo:g}..{hi:g} s, at least "
                         f"{min_overlap:g} s are needed; pass --time-offset")
    use = (overlap >= max(min_overlap, 0.5 * best)) & np.isfinite(r) & (den > 0)
    r = np.where(use, np.clip(r, -1.0, 1.0), np.nan)
    lags = center + dt * (np.arange(2 * K + 1) - K)
    keep = np.flatnonzero(use)
    if keep.size == 0:
        raise InputError(f"{source}: cannot align: the reference or the log's height is "
                         "constant over the overlap; pass --time-offset")
    sl = slice(keep[0], keep[-1] + 1)
    k = int(np.nanargmax(r))
    return {"lags": lags[sl], "corr": r[sl], "lag": float(lags[k]), "k": k - keep[0],
            "overlap_s": float(overlap[k]), "y_std": _std(N[k], Sy[k], Syy[k]),
            "x_std": _std(N[k], Sx[k], Sxx[k])}


def _std(n, s, ss) -> float:
    """Standard deviation from the count, sum and sum of squares."""
    n = max(float(n), 1.0)
    return float(math.sqrt(max(ss / n - (s / n) ** 2, 0.0)))


def _no_overlap(source, t_log, t_ref, center, max_offset) -> str:
    start = t_log[0] - t_ref[0] if t_ref.size else float("nan")
    return (f"{source}: no overlap with the log: the reference spans "
            f"{t_ref[0]:.6g}..{t_ref[-1]:.6g} s on its clock, the log {t_log[0]:.6g}.."
            f"{t_log[-1]:.6g} s, and the search allows offsets {center - max_offset:g}.."
            f"{center + max_offset:g} s; check that the files belong together, or pass "
            f"--time-offset (start to start: {start:.6g} s) or a larger --max-offset")


def _check_coarse(c: dict, t_ref, y_ref, min_corr, min_margin, max_offset, center,
                  source) -> dict:
    """Refuse a flat, weak, edge or ambiguous peak; the quality numbers otherwise."""
    noise = three_point_noise(t_ref, y_ref)
    q = {"ref_std_m": c["y_std"], "ref_noise_m": noise, "est_std_m": c["x_std"],
         "min_corr": min_corr, "min_margin": min_margin, "warnings": []}
    pas = "; pass --time-offset SECONDS"
    limit = max(MIN_STD, FLAT_NOISE_FACTOR * (noise if math.isfinite(noise) else 0.0))
    if c["y_std"] < limit:
        raise InputError(f"{source}: cannot align: the reference is too flat (std "
                         f"{1e3 * c['y_std']:.3g} mm over the overlap, noise {1e3 * noise:.3g} mm;"
                         f" at least {1e3 * limit:.3g} mm of motion needed){pas}")
    if c["x_std"] < MIN_STD:
        raise InputError(f"{source}: cannot align: the log's height estimate is too flat (std "
                         f"{1e3 * c['x_std']:.3g} mm over the overlap){pas}")
    r, k = c["corr"], c["k"]
    r1 = float(r[k])
    q.update(coarse_corr=r1)
    if r1 < min_corr:
        raise InputError(f"{source}: cannot align: the reference and the log's height correlate "
                         f"by at most {r1:.2f} (below {min_corr:g}) at offsets {c['lags'][0]:g}.."
                         f"{c['lags'][-1]:g} s: another motion, or no motion{pas}")
    if k == 0 or k == r.size - 1:
        raise InputError(f"{source}: cannot align: the best correlation ({r1:.3f}) lies at the edge"
                         f" of the search range, offset {c['lags'][k]:g} s; the offset may be "
                         f"larger: pass a larger --max-offset than {max_offset:g}{pas}")
    peaks, _ = signal.find_peaks(np.nan_to_num(r, nan=-1.0), prominence=PEAK_PROMINENCE)
    cand = [p for p in peaks if p != k]
    cand += [e for e, nb in ((0, 1), (r.size - 1, r.size - 2)) if r[e] > r[nb]]
    if cand:
        k2 = max(cand, key=lambda p: r[p])
        r2 = float(r[k2])
        res = lambda v: 1.0 - max(v, 0.0) ** 2
        margin = res(r2) / max(res(r1), 1e-12)
        q.update(runner_up_corr=r2, runner_up_lag_s=float(c["lags"][k2]), margin=margin)
        if margin < min_margin:
            raise InputError(
                f"{source}: cannot align: the correlation has no unique peak: offsets "
                f"{c['lags'][k]:.2f} s (r = {r1:.4f}) and {c['lags'][k2]:.2f} s (r = {r2:.4f}) "
                f"explain the reference about equally (residual ratio {margin:.2f} < "
                f"{min_margin:g}); periodic motion such as pumping alone cannot fix the clocks, "
                f"slow joint moves can{pas}")
    else:
        q.update(runner_up_corr=None, runner_up_lag_s=None, margin=None)
    return q


def _pearson(a, b) -> float:
    ok = np.isfinite(a) & np.isfinite(b)
    if not ok.all():
        if ok.sum() < 3:
            return float("nan")
        a, b = a[ok], b[ok]
    a, b = a - a.mean(), b - b.mean()
    den = math.sqrt(float(np.dot(a, a)) * float(np.dot(b, b)))
    return float(np.dot(a, b) / den) if den > 0 else float("nan")


def _refine(t_log, y_est, t_ref, y_ref, lag0, half, max_step) -> tuple[float, float]:
    """Sub-sample lag: maximise Pearson(y_ref, y_est(t_ref + lag)) within lag0 +- half."""
    def cost(lag):
        r = _pearson(y_ref, sample_at(t_log, y_est, t_ref + lag, max_step))
        return 2.0 if not math.isfinite(r) else -r

    res = optimize.minimize_scalar(cost, bounds=(lag0 - half, lag0 + half), method="bounded",
                                   options={"xatol": 1e-6})
    return float(res.x), float(-res.fun)


def _drift(al: Alignment, t_log, y_est, t_ref, y_ref, window_s, min_corr, max_step) -> None:
    """Offsets in windows, a line through them; the drift applied when significant."""
    q = al.quality
    span = float(t_ref[-1] - t_ref[0])
    w = float(window_s) if window_s else float(np.clip(span / 12.0, 60.0, 300.0))
    noise = q.get("ref_noise_m", 0.0) or 0.0
    wins, edges = [], np.arange(t_ref[0], t_ref[-1] + 1e-9, w)
    for a in edges:
        s = (t_ref >= a) & (t_ref < a + w)
        rec = {"t_ref_start": float(a), "t_ref_end": float(a + w), "samples": int(s.sum())}
        if s.sum() < 20 or (a + w > t_ref[-1] + 1e-9 and t_ref[s][-1] - a < 0.5 * w):
            rec["used"] = False
            rec["why"] = "too short"
        elif np.std(y_ref[s]) < max(MIN_STD, FLAT_NOISE_FACTOR * noise):
            rec.update(used=False, why="too flat")
        else:
            lag, r = _refine(t_log, y_est, t_ref[s], y_ref[s], al.offset_s, WINDOW_SEARCH_S,
                             max_step)
            rec.update(t_ref_mid=float(np.mean(t_ref[s])), offset_s=lag, corr=r)
            edge = abs(abs(lag - al.offset_s) - WINDOW_SEARCH_S) < 1e-3
            rec["used"] = bool(r >= min_corr and not edge)
            if not rec["used"]:
                rec["why"] = "weak correlation" if r < min_corr else "offset at the search edge"
        wins.append(rec)
    used = [x for x in wins if x["used"]]
    q.update(windows=wins, window_s=w)
    if len(used) < 3:
        q["drift"] = f"not estimated: {len(used)} usable window(s) of {w:.0f} s, 3 needed"
        return
    tk = np.array([x["t_ref_mid"] for x in used])
    ok = np.array([x["offset_s"] for x in used])
    tc = tk - al.pivot_s
    b, a = np.polyfit(tc, ok, 1)
    res = ok - (a + b * tc)
    dof = len(used) - 2
    s = float(np.sqrt(np.sum(res ** 2) / dof)) if dof > 0 else float("nan")
    se_b = s / math.sqrt(float(np.sum((tc - tc.mean()) ** 2)))
    t_crit = float(stats.t.ppf(0.995, dof)) if dof > 0 else float("inf")
    effect = abs(b) * span
    significant = bool(abs(b) > t_crit * se_b and effect >= DRIFT_MIN_EFFECT_S)
    q.update(drift_ppm_estimate=float(b * 1e6), drift_ppm_std=float(se_b * 1e6),
             drift_t_crit=t_crit, drift_significant=significant,
             drift_effect_s=float(effect))
    if significant:
        al.offset_s, al.drift_ppm = float(a), float(b * 1e6)
        q["residual_lag_std_s"] = s
        q["drift"] = (f"applied: {b * 1e6:.3g} +- {se_b * 1e6:.2g} ppm from {len(used)} windows "
                      f"({effect * 1e3:.3g} ms across the overlap)")
    else:
        q["residual_lag_std_s"] = float(np.std(ok - al.offset_s, ddof=1))
        q["drift"] = (f"not significant: {b * 1e6:.3g} +- {se_b * 1e6:.2g} ppm from "
                      f"{len(used)} windows ({effect * 1e3:.3g} ms across the overlap); "
                      "not applied")
