"""Error statistics of the estimates against ground truth (the content of metrics.json).

Definitions (err = estimate - truth, after the warm-up):
``rmse`` sqrt(mean err^2); ``mae`` mean |err|; ``max_abs`` max |err|; ``p95_abs``/``p99_abs``
percentiles of |err|; ``bias`` mean err; ``std`` standard deviation of err (ddof 0); ``n``
number of finite samples used, ``n_missing`` samples skipped because estimate or truth is
NaN/inf. ``dyn_*``: the same for the *dynamic error*, err after the high-pass s/(s + w_HP) of
eq. (21) (w_HP = 1 rad/s, bilinear), i.e. the error of the height *variations* the paper's
controller uses; computed on every contiguous finite stretch of err (within a gap-free piece)
separately, each started in steady state with its first 5/w_HP s excluded (start-up). Movement amplitude: the
peak-to-peak of a signal in consecutive windows of one pumping period 1/f_pump (0.3 Hz).
Heights in m, inclinations in rad. Pure numerics: no file I/O.
"""
from __future__ import annotations

import numpy as np

from tcpest.errors import UsageError
from tcpest.estimate.filters import Section, run_section

STAT_KEYS = ("rmse", "mae", "max_abs", "p95_abs", "p99_abs", "bias", "std", "n")
W_HP = 1.0  # rad/s, eq. (21)
F_PUMP = 0.3  # Hz, pumping cycle of the paper
SETTLE_TIME_CONSTANTS = 5.0  # start-up of each stretch excluded from dyn_*, in units of 1/w_HP
MIN_SAMPLES = 2  # fewest samples after the warm-up that give statistics


def error_stats(err) -> dict:
    """rmse, mae, max_abs, p95_abs, p99_abs, bias, std and n of an error signal (NaN skipped)."""
    e = np.asarray(err, float).ravel()
    e = e[np.isfinite(e)]
    if e.size == 0:
        return {k: (0 if k == "n" else None) for k in STAT_KEYS}
    a = np.abs(e)
    p95, p99 = np.percentile(a, [95, 99])
    return {"rmse": float(np.sqrt(np.mean(e * e))), "mae": float(a.mean()),
            "max_abs": float(a.max()), "p95_abs": float(p95), "p99_abs": float(p99),
            "bias": float(e.mean()), "std": float(e.std()), "n": int(e.size)}


def highpass_section(fs: float, w_hp: float = W_HP) -> Section:
    """Bilinear s/(s + w_HP) at fs Hz, eq. (21)."""
    return Section.bilinear([1.0, 0.0], [1.0, w_hp], fs)


def dynamic_error(err, fs: float, w_hp: float = W_HP) -> np.ndarray:
    """err through the high-pass s/(s + w_HP) of eq. (21), bilinear, started in steady state."""
    return run_section(highpass_section(fs, w_hp), np.asarray(err, float))


def movement_amplitude(y, t, f_pump: float = F_PUMP) -> dict:
    """Peak-to-peak of y in consecutive full windows of 1/f_pump s: mean, median, max, n_cycles.

    Window k holds the samples with floor((t - t[0]) f_pump) = k, k < the number of full
    periods; non-finite samples are ignored and windows without finite samples skipped. Any
    window of one period contains one full cycle of a periodic motion, so windows need not be
    aligned with the pumping strokes. O(n): window bounds by searchsorted, extrema by reduceat.
    """
    y, t = np.asarray(y, float), np.asarray(t, float)
    none = {"mean": None, "median": None, "max": None, "n_cycles": 0}
    period = 1.0 / f_pump
    if t.size == 0 or t[-1] - t[0] < period:
        return none
    idx = np.floor((t - t[0]) / period).astype(int)
    n_full = int((t[-1] - t[0]) // period)
    if np.any(idx[1:] < idx[:-1]):  # unsorted time stamps: windows by index, order irrelevant
        order = np.argsort(idx, kind="stable")
        idx, y = idx[order], y[order]
    lo = np.searchsorted(idx, np.arange(n_full), side="left")
    hi = np.searchsorted(idx, np.arange(n_full), side="right")
    used = hi > lo
    if not used.any():
        return none
    yy = np.where(np.isfinite(y), y, np.nan)[:hi[used][-1]]
    starts = lo[used]  # consecutive non-empty windows: each ends where the next starts
    mx, mn = np.fmax.reduceat(yy, starts), np.fmin.reduceat(yy, starts)
    keep = ~np.isnan(mx)  # windows without a finite sample
    pp = mx[keep] - mn[keep]
    if pp.size == 0:
        return none
    return {"mean": float(pp.mean()), "median": float(np.median(pp)), "max": float(pp.max()),
            "n_cycles": int(pp.size)}


def finite_stretches(ok) -> list[tuple[int, int]]:
    """(start, stop) index pairs of the runs of True in the boolean array ``ok``."""
    ok = np.asarray(ok, bool)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], ok.astype(np.int8), [0]])))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist()))


def settle_time(w_hp: float = W_HP) -> float:
    """Start-up excluded at the beginning of every stretch of the dynamic error: 5 / w_HP s."""
    return SETTLE_TIME_CONSTANTS / w_hp


def stretch_dynamic_error(err, t, pieces, fs: float, w_hp: float = W_HP) -> np.ndarray:
    """Dynamic error (eq. 21) over every contiguous finite stretch of ``err``, NaN elsewhere.

    Each gap-free piece (``pieces``: slices) is split at the non-finite samples of err (NaN
    estimate or truth); each finite stretch is high-passed from its own start (steady state of
    its first sample) and its first :func:`settle_time` s (5 time constants) are set to NaN,
    so a stretch no longer than that gives no sample.
    """
    err, t = np.asarray(err, float), np.asarray(t, float)
    out = np.full_like(err, np.nan)
    settle = settle_time(w_hp)
    sec = highpass_section(fs, w_hp)
    for sl in pieces:
        e, tt = err[sl], t[sl]
        seg = out[sl]
        for a, b in finite_stretches(np.isfinite(e)):
            keep = tt[a:b] >= tt[a] + settle
            if keep.any():
                d = run_section(sec, e[a:b])
                seg[a:b] = np.where(keep, d, np.nan)
    return out


def signal_stats(est, truth, log, mask, w_hp: float = W_HP) -> dict:
    """Error statistics and dyn_* statistics of est - truth over mask.

    Non-finite samples of est or truth are skipped: ``n`` counts the samples used,
    ``n_missing`` the samples of the evaluation window skipped for NaN/inf. The dynamic error
    uses only finite stretches (:func:`stretch_dynamic_error`); ``dyn_n`` counts its samples.
    """
    err = np.asarray(est, float) - np.asarray(truth, float)
    out = error_stats(err[mask])
    out["n_missing"] = int(np.count_nonzero(mask) - out["n"])
    dyn = error_stats(stretch_dynamic_error(err, log.t, log.pieces(), log.fs, w_hp)[mask])
    out.update({f"dyn_{k}": v for k, v in dyn.items()})
    return out


def check_warmup(warmup) -> float:
    """The warm-up in s as a float; UsageError unless it is a finite number >= 0."""
    try:
        w = float(warmup)
    except (TypeError, ValueError):
        raise UsageError(f"--warmup must be a number of seconds, got {warmup!r}") from None
    if not np.isfinite(w) or w < 0:
        raise UsageError(f"--warmup must be a finite number >= 0 s, got {w:g}; "
                         "give e.g. --warmup 20")
    return w


def warmup_mask(t, warmup: float, source: str | None = None) -> np.ndarray:
    """Samples at least ``warmup`` s after the first one; UsageError unless the warm-up is
    shorter than the log and leaves at least MIN_SAMPLES samples (``source``: the log's name
    for the message)."""
    t = np.asarray(t, float)
    where = f"{source}: " if source else ""
    warmup = check_warmup(warmup)
    mask = t >= t[0] + warmup
    duration = t[-1] - t[0]
    if warmup >= duration or not mask.any():
        raise UsageError(f"{where}warm-up of {warmup:g} s is not shorter than the log "
                         f"({duration:.3g} s); use a smaller --warmup")
    n = int(np.count_nonzero(mask))
    if n < MIN_SAMPLES:
        raise UsageError(f"{where}warm-up of {warmup:g} s leaves {n} sample(s) of the {duration:.3g} s "
                         f"log; the statistics need at least {MIN_SAMPLES}: use a smaller --warmup")
    return mask


def _n_bad(x, mask) -> int:
    return int(np.count_nonzero(~np.isfinite(np.asarray(x, float)[mask])))


def metrics_notes(metrics: dict, log, mask, w_hp: float = W_HP) -> list[str]:
    """One-line notes on samples skipped for NaN/inf and on null statistics."""
    notes, n = [], int(np.count_nonzero(mask))
    settle = settle_time(w_hp)
    cols = ["true_y_tcp", "true_x_tcp"] + sorted(
        (k for k in log.truth if k.startswith("true_theta")), key=lambda k: (len(k), k))
    for c in (c for c in cols if c in log.truth):
        bad = _n_bad(log.truth[c], mask)
        if bad == n:
            notes.append(f"{c} is NaN/inf in all {n} samples after the warm-up: its error "
                         "statistics are null")
        elif bad:
            notes.append(f"{c} is NaN/inf in {bad} of {n} samples after the warm-up: statistics "
                         f"skip them (n, n_missing); dyn_* use only the finite stretches, each "
                         f"without its first {settle:g} s of filter start-up (dyn_n)")
    dyn_null: dict[str, list[str]] = {}
    for p, block in metrics["pipelines"].items():
        est_nan = []
        for q, st in block.items():
            truth_bad = _n_bad(log.truth[f"true_{q}"], mask) if f"true_{q}" in log.truth else 0
            if st.get("n_missing", 0) > truth_bad:
                est_nan.append(q)
            if st.get("n") and not st.get("dyn_n"):
                dyn_null.setdefault(q, []).append(p)
        if est_nan:
            notes.append(f"pipeline {p}: estimate NaN/inf after the warm-up in "
                         f"{', '.join(est_nan)}: those samples are skipped (n_missing)")
    for q, pipes in dyn_null.items():
        notes.append(f"dyn_* of {q} null for {', '.join(pipes)}: no stretch of finite estimate "
                     f"and truth reaches past its first {settle:g} s (filter start-up) after the "
                     "warm-up")
    return notes


def compute_metrics(log, results: dict, warmup: float = 20.0, w_hp: float = W_HP,
                    f_pump: float = F_PUMP) -> dict | None:
    """metrics.json content {"pipelines": {P: {"y_tcp": {...}, "theta1": {...}}}, "evaluation": ...}.

    None when the log has no ``true_y_tcp``. Each y_tcp block: the statistics above, dyn_*,
    and the movement amplitude (``amp_true``, ``amp_est``: mean peak-to-peak per pumping
    window, m; ``amp_ratio`` = amp_est / amp_true; ``n_cycles``). theta{i} blocks only for
    per-segment pipelines when true_theta{i} is present. "notes": one-line notes on samples
    skipped for NaN/inf and on null statistics. The runner adds "log" and "parameters".
    """
    if not log.has_truth:
        return None
    mask = warmup_mask(log.t, warmup, log.meta.source)
    y_true = log.truth["true_y_tcp"]
    theta_true = log.true_theta()
    amp_true = movement_amplitude(y_true[mask], log.t[mask], f_pump)
    out = {}
    for name, res in results.items():
        block = {"y_tcp": signal_stats(res.y_tcp, y_true, log, mask, w_hp)}
        amp_est = movement_amplitude(res.y_tcp[mask], log.t[mask], f_pump)
        ratio = (amp_est["mean"] / amp_true["mean"]
                 if amp_true["mean"] and amp_est["mean"] is not None else None)
        block["y_tcp"].update({"amp_true": amp_true["mean"], "amp_est": amp_est["mean"],
                               "amp_ratio": ratio, "n_cycles": amp_true["n_cycles"]})
        if "true_x_tcp" in log.truth:
            block["x_tcp"] = signal_stats(res.x_tcp, log.truth["true_x_tcp"], log, mask, w_hp)
        if res.theta is not None and theta_true is not None:
            for i in range(theta_true.shape[1]):
                block[f"theta{i + 1}"] = signal_stats(res.theta[:, i], theta_true[:, i], log,
                                                      mask, w_hp)
        out[name] = block
    metrics = {"pipelines": out,
               "evaluation": {"warmup_s": float(warmup), "w_hp": float(w_hp),
                              "f_pump": float(f_pump), "n_samples": int(mask.sum()),
                              "dyn_settle_s": settle_time(w_hp),
                              "units": {"y_tcp": "m", "x_tcp": "m", "theta": "rad"}}}
    metrics["notes"] = metrics_notes(metrics, log, mask, w_hp)
    return metrics


def statistics_warmup(run_warmup: float | None, metrics_warmup: float | None) -> tuple[float, str]:
    """The warm-up (s) of a stored run's statistics: metrics.json's ``evaluation.warmup_s``
    (``metrics_warmup``), else run.json's ``warmup`` (``run_warmup``), else 20 s.

    One window everywhere: the report's own statistics and figures use the window of
    metrics.json. Returns (warm-up, note); the note says when run.json records another one.
    """
    if metrics_warmup is None:
        return (20.0 if run_warmup is None else run_warmup), ""
    note = "" if run_warmup is None or run_warmup == metrics_warmup else (
        f"run.json records a warm-up of {run_warmup:g} s but metrics.json was computed after "
        f"{metrics_warmup:g} s; the report uses metrics.json's {metrics_warmup:g} s")
    return metrics_warmup, note
