"""Numerics behind the report figures (no matplotlib, no file I/O).

Everything here takes arrays and returns arrays or plain dicts: spectra, the pumping frequency,
the TCP movement amplitude per pumping cycle, sample-interval statistics and the consistency of
EKF innovations (running means and chi-square bands; the NIS
summary itself is the EKF's own, ``tcpest.estimate.nis.nis_summary``).
"""
from __future__ import annotations

import math

import numpy as np
from scipy import signal, stats

#: Band in which the pumping frequency is searched when no run parameter states it (Hz).
PUMP_SEARCH_BAND = (0.1, 2.0)


def welch_psd(x: np.ndarray, fs: float, seconds: float = 40.0) -> tuple[np.ndarray, np.ndarray]:
    """One-sided PSD of ``x`` (unit^2/Hz) by Welch's method, Hann segments of ``seconds``.

    NaNs are dropped; the mean is removed (``detrend='constant'``).
    """
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    if x.size < 8:
        return np.zeros(0), np.zeros(0)
    nper = int(min(x.size, max(8, round(seconds * fs))))
    f, p = signal.welch(x, fs=fs, nperseg=nper, detrend="constant")
    return f, p


def find_pump_frequency(params: dict | None, x: np.ndarray | None, fs: float) -> tuple[float | None, str]:
    """The pumping frequency (Hz) and where it came from.

    First any numeric key naming it in ``params`` (nested dicts searched: ``pump_frequency``,
    ``pumping_frequency``, ``f_pump``, ``pump_hz``; or a ``pump_period`` in s), else the
    strongest PSD peak of ``x`` (the TCP height) inside :data:`PUMP_SEARCH_BAND`.
    """
    found = _search_params(params or {})
    if found is not None:
        return found
    if x is None:
        return None, "unknown"
    f, p = welch_psd(x, fs, seconds=60.0)
    band = (f >= PUMP_SEARCH_BAND[0]) & (f <= PUMP_SEARCH_BAND[1])
    if not band.any() or not np.any(p[band] > 0):
        return None, "unknown"
    k = np.flatnonzero(band)[np.argmax(p[band])]
    return float(f[k]), f"strongest spectral peak in {PUMP_SEARCH_BAND[0]}-{PUMP_SEARCH_BAND[1]} Hz"


def _search_params(d, path=""):
    freq_keys = ("pump_frequency", "pumping_frequency", "f_pump", "pump_hz", "pump_freq")
    period_keys = ("pump_period", "pumping_period")
    if not isinstance(d, dict):
        return None
    for k, v in d.items():
        if isinstance(v, (int, float)) and not isinstance(v, bool) and v > 0:
            if k in freq_keys:
                return float(v), f"stated in {path}{k}"
            if k in period_keys:
                return 1.0 / float(v), f"stated in {path}{k}"
    for k, v in d.items():
        if isinstance(v, dict):
            r = _search_params(v, f"{path}{k}.")
            if r is not None:
                return r
    return None


def cycle_amplitudes(t: np.ndarray, y: np.ndarray, f_pump: float, t_start: float = 0.0):
    """Peak-to-peak of ``y`` in each complete pumping cycle of period 1/f_pump after ``t_start``.

    Returns (t_mid, amplitude) arrays in s and the unit of y; cycles with NaN are skipped.
    """
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    period = 1.0 / f_pump
    t0 = max(t_start, t[0])
    n_cyc = int(math.floor((t[-1] - t0) / period + 1e-9))
    if n_cyc < 1:
        return np.zeros(0), np.zeros(0)
    idx = np.floor((t - t0) / period).astype(int)
    ok = (t >= t0) & (idx < n_cyc) & np.isfinite(y)
    idx_ok, y_ok = idx[ok], y[ok]
    if idx_ok.size == 0:
        return np.zeros(0), np.zeros(0)
    hi = np.full(n_cyc, -np.inf)
    lo = np.full(n_cyc, np.inf)
    np.maximum.at(hi, idx_ok, y_ok)
    np.minimum.at(lo, idx_ok, y_ok)
    counts = np.bincount(idx_ok, minlength=n_cyc)
    full = counts >= 0.9 * counts.max()
    mids = t0 + (np.arange(n_cyc) + 0.5) * period
    return mids[full], (hi - lo)[full]


#: Relative deviation from the nominal interval that is float round-off of the time stamps
#: (1e-13 s at 100 Hz), not jitter: such intervals count as exactly nominal.
ROUND_OFF = 1e-6
#: Smallest half-width of the interval histogram's range, as a fraction of the nominal period.
MIN_INTERVAL_HALF_WIDTH = 0.05
#: Bins of the interval histogram; odd, so the nominal period is the centre of the middle bin.
INTERVAL_BINS = 41


def sample_interval_stats(t: np.ndarray, dt_nominal: float | None = None, *,
                          gap: np.ndarray) -> dict:
    """Statistics of the sample intervals diff(t) in s: nominal, median, min, max, and the jitter
    of the intervals that are not gaps; ``gap``: the mask of the intervals that are gaps, as
    the time base or the reference recorded them (the one definition of a gap)."""
    t = np.asarray(t, float)
    d = np.diff(t)
    if d.size == 0:
        return {"n": 0}
    nominal = float(dt_nominal) if dt_nominal else float(np.median(d))
    regular = d[~np.asarray(gap, bool)]
    dev = regular - nominal
    dev[np.abs(dev) <= ROUND_OFF * nominal] = 0.0  # time-stamp round-off, as the histogram
    return {
        "n": int(d.size),
        "nominal_s": nominal,
        "median_s": float(np.median(d)),
        "min_s": float(d.min()),
        "max_s": float(d.max()),
        "jitter_std_s": float(np.std(dev)) if dev.size else 0.0,
        "jitter_max_abs_s": float(np.max(np.abs(dev))) if dev.size else 0.0,
        "jitter_rel": float(np.std(dev) / nominal) if dev.size else 0.0,
        "gaps": int(d.size - regular.size),
    }


def gap_mask(n_intervals: int, first_after) -> np.ndarray:
    """The mask over ``n_intervals`` sample intervals of the gaps whose first sample after the
    gap has the indices ``first_after`` (``Gap.index``; interval index - 1)."""
    m = np.zeros(max(int(n_intervals), 0), bool)
    idx = np.asarray([int(i) - 1 for i in first_after], int)
    m[idx[(idx >= 0) & (idx < m.size)]] = True
    return m


def interval_histogram(dt: np.ndarray, nominal: float, *, gap: np.ndarray,
                       bins: int = INTERVAL_BINS) -> dict:
    """Histogram of the sample intervals ``dt`` (s) that are not gaps, centred on ``nominal``.

    ``gap``: the mask of the intervals that are gaps (as the time base or the reference
    recorded them, :func:`gap_mask`): counted, not binned. Deviations within
    ``ROUND_OFF * nominal`` count as none, so a uniform time base is one bar at the nominal
    period; the range covers 1.1 x the largest deviation, at least +-``MIN_INTERVAL_HALF_WIDTH``
    of the period, in ``bins`` (odd) equal bins. Returns {"counts", "edges" (s), "n_regular",
    "n_long" (gaps), "max_long" (longest gap, s, or nan)}.
    """
    if bins < 1 or bins % 2 == 0:
        raise ValueError(f"bins must be a positive odd number, got {bins}")
    d = np.asarray(dt, float)
    g = np.asarray(gap, bool)
    if g.shape != d.shape:
        raise ValueError(f"gap mask of shape {g.shape} for {d.shape} intervals")
    ok = np.isfinite(d)
    long_ = d[ok & g]
    dev = d[ok & ~g] - nominal
    dev[np.abs(dev) <= ROUND_OFF * nominal] = 0.0
    half = max(1.1 * float(np.max(np.abs(dev))) if dev.size else 0.0, MIN_INTERVAL_HALF_WIDTH * nominal)
    edges = nominal + np.linspace(-half, half, bins + 1)
    counts = np.histogram(np.clip(nominal + dev, edges[0], edges[-1]), bins=edges)[0]
    return {"counts": counts, "edges": edges, "n_regular": int(dev.size), "n_long": int(long_.size),
            "max_long": float(long_.max()) if long_.size else math.nan}


def running_mean(x: np.ndarray, n: int) -> np.ndarray:
    """Centred running mean over ``n`` samples ignoring NaNs (same length as ``x``)."""
    x = np.asarray(x, float)
    ok = np.isfinite(x)
    k = np.ones(max(int(n), 1))
    cnt = np.convolve(ok.astype(float), k, "same")
    s = np.convolve(np.where(ok, x, 0.0), k, "same")
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(cnt > 0, s / np.maximum(cnt, 1), np.nan)


def nis_window_band(window: int, dof: float, p: float = 0.95) -> tuple[float, float]:
    """Two-sided ``p`` band of the mean of ``window`` NIS samples divided by dof (chi-square)."""
    total = max(window * dof, 1e-9)
    lo, hi = stats.chi2.ppf([(1 - p) / 2, (1 + p) / 2], total)
    return float(lo / total), float(hi / total)
