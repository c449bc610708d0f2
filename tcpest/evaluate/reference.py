"""Error statistics against a reference instrument, taken at the reference's own sample times.

The reference (:class:`tcpest.io.reference.Reference`) is put on the log's clock with an
:class:`tcpest.evaluate.align.Alignment` (t_log = t_ref + time_offset_s, plus drift). A
reference sample is *used* when it lies inside the log's span, after the warm-up (the same
window as the statistics against truth columns) and not inside a gap of the log; there the
estimates are interpolated linearly (never extrapolated) and err = estimate - reference.

The metric set is the one of :mod:`tcpest.evaluate.metrics`: rmse, mae, max_abs, p95_abs,
p99_abs, bias, std, n (used samples with a finite estimate), n_missing (used samples whose
estimate is NaN/inf), and dyn_* of the dynamic error. The high-pass of eq. (21) needs a uniform
rate, which the reference does not have. The dynamic error is the continuous-time high-pass of
the error sequence at the reference's times, interpolated linearly between them: the errors at
every reference sample inside the log (warm-up included) are put on the log's uniform grid by
linear interpolation (not across a reference dropout, a step longer than
:data:`REF_GAP_STEPS` median steps, nor a log gap), high-passed there per finite stretch
exactly as against truth (:func:`tcpest.evaluate.metrics.stretch_dynamic_error`, bilinear at
the log's rate, 5 / w_HP s of start-up excluded) and read at the used reference times. Jitter
costs nothing (the real times are used) and at the log's own times this is the truth-based
computation exactly. Measured against the truth-based dyn_rmse on a simulated case
(benchmarks/bench_align.py): within 1 % at 5-50 Hz and within 3 % at 1 Hz for the filtered
pipelines, where treating the reference as uniform at its median rate is off by up to 6 % and
high-passing the estimate on its grid minus the linearly interpolated reference by up to 22 %
(the interpolated reference misses the pumping between 1 Hz samples).
Movement amplitude: ``amp_true`` is the reference's mean peak-to-peak per pumping window at the
used samples, ``amp_est`` the estimate's at the same times.
"""
from __future__ import annotations

import math
import warnings

import numpy as np

from tcpest.errors import InputError, TcpestError, UsageError
from tcpest.estimate.pipelines import get_pipeline
from tcpest.evaluate.align import (MAX_OFFSET, Alignment, align_reference, median_step,
                                   sample_at, three_point_noise, zero_phase_height)
from tcpest.evaluate.metrics import (F_PUMP, MIN_SAMPLES, W_HP, check_warmup, error_stats,
                                     movement_amplitude, settle_time, stretch_dynamic_error)

#: a reference step longer than this many median steps is a dropout (as Reference.gaps)
REF_GAP_STEPS = 3.0
#: a reference covering less than this share of the log after the warm-up is warned about
MIN_COVERAGE = 0.5
#: below this many samples per pumping period the reference's peak-to-peak is under-sampled
AMPLITUDE_SAMPLES_PER_PERIOD = 10.0
DYN_METHOD = ("errors at the reference's times interpolated linearly onto the log's grid, "
              "high-passed per finite stretch (eq. 21), read at the reference's times")


def parse_time_offset(value) -> float | None:
    """``--time-offset``: "auto" (or None) -> None, a number of seconds -> float; UsageError
    for anything else."""
    if value is None or (isinstance(value, str) and value.strip().lower() == "auto"):
        return None
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise UsageError(f"--time-offset {value!r} is neither 'auto' nor a number of seconds; "
                         "give e.g. --time-offset auto or --time-offset -2.35") from None
    if not math.isfinite(v):
        raise UsageError(f"--time-offset {value!r} is not finite; give 'auto' or seconds")
    return v


def check_max_offset(value) -> float:
    """``--max-offset`` in s: a finite number > 0 (UsageError otherwise)."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise UsageError(f"--max-offset {value!r} is not a number of seconds; give e.g. "
                         "--max-offset 30") from None
    if not (math.isfinite(v) and v > 0):
        raise UsageError(f"--max-offset must be a finite number of seconds > 0, got {value!r}")
    return v


def alignment_height(log, boom) -> tuple[np.ndarray, str]:
    """The lag-free TCP height (m) a reference is aligned against, and its name: the offline
    RTS smoother ``ekf_rts`` (the TCP accelerometer fused with the kinematics without lag) when
    the log has a TCP accelerometer, else :func:`zero_phase_height` (segment IMUs only).

    Why the smoother first: on a flexible boom with realistic sensors the zero-phase height
    follows the reference less closely (correlation 0.97 against 0.998 on the field-like
    sample's pumping log) and its correlation peak sits tens of ms off; see docs/field.md."""
    if log.tcp_f_xi is not None and log.tcp_f_zeta is not None:
        try:
            with warnings.catch_warnings():  # the run reports the pipelines' own warnings
                warnings.simplefilter("ignore")
                return get_pipeline("ekf_rts")(log, boom).y_tcp, "ekf_rts"
        except TcpestError:
            pass
    return zero_phase_height(log, boom), "zero_phase_height"


def align_log(log, boom, reference, *, time_offset="auto",
              max_offset: float = MAX_OFFSET) -> Alignment:
    """The alignment of ``reference`` with ``log``: searched automatically (``time_offset``
    "auto"/None) against :func:`alignment_height`, or the given offset in s (checked by the
    same search); InputError naming the reference file when it cannot be aligned. The
    height used is recorded in ``quality["height"]``."""
    given = parse_time_offset(time_offset)
    max_offset = check_max_offset(max_offset)
    y, height = alignment_height(log, boom)
    al = align_reference(log.t, y, reference.t, reference.y_tcp, max_offset=max_offset,
                         given=given, log_max_step=1.5 * log.dt, source=reference.source)
    al.quality["height"] = height
    return al


def in_gaps(gaps, t) -> np.ndarray:
    """True for the times ``t`` strictly inside one of the ``gaps`` ((t_before, t_after) pairs)."""
    t = np.asarray(t, float)
    if not len(gaps):
        return np.zeros(t.shape, bool)
    g = np.asarray(sorted(gaps), float).reshape(-1, 2)
    k = np.searchsorted(g[:, 0], t, side="left") - 1
    kk = np.clip(k, 0, g.shape[0] - 1)
    return (k >= 0) & (t > g[kk, 0]) & (t < g[kk, 1])


def log_gaps(log) -> list[tuple[float, float]]:
    """(t_before, t_after) of every gap of a SensorLog."""
    return [(g.t_before, g.t_after) for g in log.meta.gaps]


def reference_window(t_log, gaps, t, warmup: float = 20.0, source: str = "reference",
                     offset_note: str = "") -> dict:
    """Which reference samples the statistics use, for a log with time base ``t_log`` and
    ``gaps`` ((t_before, t_after) pairs) and the reference times ``t`` on the log's clock.

    {"t": t, "used": mask, "outside": outside the log, "warmup": in the warm-up, "gap": inside
    a log gap, "coverage": :func:`reference_coverage`}; InputError when no reference sample
    lies inside the log, UsageError when fewer than MIN_SAMPLES are left after the warm-up.
    ``offset_note`` (e.g. "with time offset 2 s") goes into the no-overlap message.
    """
    warmup = check_warmup(warmup)
    t_log, t = np.asarray(t_log, float), np.asarray(t, float)
    inside = (t >= t_log[0]) & (t <= t_log[-1])
    if not inside.any():
        raise InputError(
            f"{source}: no overlap with the log: {offset_note + ' ' if offset_note else ''}the "
            f"reference spans {t[0]:.6g}..{t[-1]:.6g} s on the log's clock, the log "
            f"{t_log[0]:.6g}..{t_log[-1]:.6g} s; check the files and --time-offset")
    gap = inside & in_gaps(gaps, t)
    early = inside & ~gap & (t < t_log[0] + warmup)
    used = inside & ~gap & ~early
    if int(used.sum()) < MIN_SAMPLES:
        raise UsageError(f"{source}: {int(used.sum())} reference sample(s) lie inside the log "
                         f"after the {warmup:g} s warm-up, at least {MIN_SAMPLES} are needed; use "
                         "a smaller --warmup or check --time-offset")
    return {"t": t, "used": used, "outside": ~inside, "warmup": early, "gap": gap,
            "coverage": reference_coverage(t_log, gaps, t[used], median_step(t), warmup)}


def reference_coverage(t_log, gaps, t_used, step: float, warmup: float) -> dict:
    """How much of the log the used reference samples ``t_used`` (log clock) cover:
    {"fraction", "covered_s", "log_s"}. ``log_s``: the log after the warm-up less its
    ``gaps``; ``covered_s``: the time between consecutive used samples at most
    :data:`REF_GAP_STEPS` median steps ``step`` apart (a dropout covers nothing)."""
    a, b = float(t_log[0]) + warmup, float(t_log[-1])
    log_s = b - a - sum(max(0.0, min(g1, b) - max(g0, a)) for g0, g1 in gaps)
    d = np.diff(np.asarray(t_used, float))
    covered = float(d[d <= REF_GAP_STEPS * step].sum()) if d.size else 0.0
    return {"fraction": min(covered / log_s, 1.0) if log_s > 0 else 0.0,
            "covered_s": covered, "log_s": log_s}


def coverage_warning(win: dict, source: str, warmup: float, offset_note: str) -> str | None:
    """The warning of a reference that covers less than :data:`MIN_COVERAGE` of the log after
    the warm-up (window ``win`` of :func:`reference_window`), else None."""
    frac = win["coverage"]["fraction"]
    if frac >= MIN_COVERAGE:
        return None
    after = f" after the {warmup:g} s warm-up" if warmup > 0 else ""
    return (f"{source}: the reference covers {100 * frac:.0f} % of the log{after} "
            f"({int(win['used'].sum())} of {win['t'].size} reference "
            f"samples used, {offset_note}); the statistics describe that part only: check "
            "--time-offset (t_log = t_ref + offset) and that the files belong together")


def log_reference_window(log, reference, alignment: Alignment, warmup: float = 20.0) -> dict:
    """:func:`reference_window` of a SensorLog and a Reference put on its clock by
    ``alignment``; a :func:`coverage_warning` joins ``alignment.quality["warnings"]`` (once),
    which run, batch, tune and calibrate report with the alignment's own warnings."""
    note = f"with time offset {alignment.offset_s:.6g} s ({alignment.method})"
    win = reference_window(log.t, log_gaps(log), alignment.to_log_time(reference.t), warmup,
                           reference.source, note)
    msg = coverage_warning(win, reference.source, warmup, note)
    found = alignment.quality.setdefault("warnings", [])
    if msg is not None and msg not in found:
        found.append(msg)
    return win


def errors_at(t_log, est, t_used, y_used, dt: float) -> np.ndarray:
    """est (on the log's uniform time base ``t_log``, period ``dt``) interpolated at the used
    reference times minus the reference values there."""
    return sample_at(t_log, np.asarray(est, float), t_used, 1.5 * dt) - np.asarray(y_used, float)


def error_at_reference(log, est, t_ref_log, values, used, shown=None,
                       w_hp: float = W_HP) -> tuple[np.ndarray, np.ndarray]:
    """(err, dyn) at the used reference samples (mask ``used`` of ``t_ref_log``): the estimate
    interpolated there minus the reference, and the dynamic error of eq. (21) of that error
    sequence (module docstring). ``shown``: the samples whose errors feed the high-pass
    (default: every sample inside the log and not in one of its gaps, so the warm-up's samples
    carry the filter's start-up)."""
    t_ref_log, values = np.asarray(t_ref_log, float), np.asarray(values, float)
    if shown is None:
        shown = (t_ref_log >= log.t[0]) & (t_ref_log <= log.t[-1]) & \
            ~in_gaps(log_gaps(log), t_ref_log)
    t_s = t_ref_log[shown]
    err_s = errors_at(log.t, est, t_s, values[shown], log.dt)
    grid = sample_at(t_s, err_s, log.t, REF_GAP_STEPS * median_step(t_ref_log))
    dyn_grid = stretch_dynamic_error(grid, log.t, log.pieces(), log.fs, w_hp)
    at_used = used[shown]
    return err_s[at_used], sample_at(log.t, dyn_grid, t_s[at_used], 1.5 * log.dt)


def _stats(err, dyn, n_used: int) -> dict:
    out = error_stats(err)
    out["n_missing"] = int(n_used - out["n"])
    out.update({f"dyn_{k}": v for k, v in error_stats(dyn).items()})
    return out


def reference_metrics(log, results: dict, reference, alignment: Alignment,
                      warmup: float = 20.0, w_hp: float = W_HP, f_pump: float = F_PUMP) -> dict:
    """metrics.json content against a reference: {"pipelines": {P: {"y_tcp": {...}, "x_tcp":
    {...}}}, "evaluation", "reference", "notes"} with the statistics of the module docstring
    (x_tcp only when the reference has it). ``results``: pipeline -> PipelineResult (or
    anything with y_tcp and x_tcp on the log's time base)."""
    win = log_reference_window(log, reference, alignment, warmup)
    t, used = win["t"], win["used"]
    shown = ~win["outside"] & ~win["gap"]
    n_used = int(used.sum())
    amp_ref = movement_amplitude(reference.y_tcp[used], t[used], f_pump)
    out = {}
    for name, res in results.items():
        err, dyn = error_at_reference(log, res.y_tcp, t, reference.y_tcp, used, shown, w_hp)
        block = {"y_tcp": _stats(err, dyn, n_used)}
        est_at = sample_at(log.t, res.y_tcp, t[used], 1.5 * log.dt)
        amp_est = movement_amplitude(est_at, t[used], f_pump)
        ratio = (amp_est["mean"] / amp_ref["mean"]
                 if amp_ref["mean"] and amp_est["mean"] is not None else None)
        block["y_tcp"].update({"amp_true": amp_ref["mean"], "amp_est": amp_est["mean"],
                               "amp_ratio": ratio, "n_cycles": amp_ref["n_cycles"]})
        if reference.x_tcp is not None and res.x_tcp is not None:
            ex, dx = error_at_reference(log, res.x_tcp, t, reference.x_tcp, used, shown, w_hp)
            block["x_tcp"] = _stats(ex, dx, n_used)
        out[name] = block
    metrics = {"pipelines": out,
               "evaluation": {"against": "reference", "warmup_s": float(warmup),
                              "w_hp": float(w_hp), "f_pump": float(f_pump),
                              "n_samples": n_used, "dyn_settle_s": settle_time(w_hp),
                              "dyn_method": DYN_METHOD,
                              "units": {"y_tcp": "m", "x_tcp": "m"}},
               "reference": reference_block(reference, alignment, win)}
    metrics["notes"] = reference_notes(metrics, reference, alignment, win, f_pump, w_hp)
    return metrics


def reference_block(reference, alignment: Alignment, win: dict) -> dict:
    """The "reference" block of metrics.json: the file's facts, which samples were used, and
    the alignment (time_offset_s, drift_ppm, method, quality, the correlation curve)."""
    t = win["t"]
    return {**reference.summary(), "noise_m": three_point_noise(reference.t, reference.y_tcp),
            "samples_used": int(win["used"].sum()),
            "samples_outside_log": int(win["outside"].sum()),
            "samples_in_warmup": int(win["warmup"].sum()),
            "samples_in_log_gaps": int(win["gap"].sum()),
            "coverage": win["coverage"]["fraction"],
            "covered_s": win["coverage"]["covered_s"],
            "evaluated_log_s": win["coverage"]["log_s"],
            "t_log_start": float(t[0]), "t_log_end": float(t[-1]), **alignment.summary()}


def reference_notes(metrics: dict, reference, alignment: Alignment, win: dict, f_pump: float,
                    w_hp: float = W_HP) -> list[str]:
    """One-line notes: skipped samples, under-sampled amplitudes, null dyn_*, alignment warnings."""
    src, notes = reference.source, list(alignment.quality.get("warnings") or [])
    notes += unchecked_offset_note(alignment, src)
    n_gap, n_out = int(win["gap"].sum()), int(win["outside"].sum())
    if n_out:
        notes.append(f"{src}: {n_out} of {reference.n} reference samples lie outside the log "
                     "(on its clock) and are not used")
    if n_gap:
        notes.append(f"{src}: {n_gap} reference samples lie inside gaps of the log and are "
                     "skipped (the estimates are never interpolated across a gap)")
    rate = reference.rate_hz
    if math.isfinite(rate) and rate < AMPLITUDE_SAMPLES_PER_PERIOD * f_pump:
        notes.append(f"{src}: at {rate:.3g} Hz the reference has fewer than "
                     f"{AMPLITUDE_SAMPLES_PER_PERIOD:g} samples per pumping period; the movement "
                     "amplitudes (both read at the reference times) under-estimate the peaks")
    dyn_null = []
    for p, block in metrics["pipelines"].items():
        st = block["y_tcp"]
        if st["n_missing"]:
            notes.append(f"pipeline {p}: estimate NaN/inf at {st['n_missing']} of "
                         f"{metrics['evaluation']['n_samples']} reference samples (n_missing)")
        if st["n"] and not st["dyn_n"]:
            dyn_null.append(p)
    if dyn_null:
        notes.append(f"dyn_* of y_tcp null for {', '.join(dyn_null)}: no stretch of the "
                     f"reference inside the log reaches past its first {settle_time(w_hp):g} s "
                     "(filter start-up) after the warm-up")
    return notes


def unchecked_offset_note(alignment: Alignment, source: str) -> list[str]:
    """[the note] when a given offset could not be checked by the correlation (a flat or
    purely periodic reference, say), else []."""
    check = alignment.quality.get("check") or {}
    if alignment.method != "given" or check.get("status") != "failed":
        return []
    why = str(check.get("reason", "")).removeprefix(f"{source}: ").split("; pass --time-off")[0]
    return [f"{source}: the given --time-offset {alignment.offset_s:+.3f} s is used unchecked: "
            f"the correlation cannot confirm it ({why})"]


def evaluate_reference(log, boom, results: dict, reference, *, time_offset="auto",
                       max_offset: float = MAX_OFFSET, warmup: float = 20.0,
                       alignment: Alignment | None = None) -> tuple[dict, Alignment]:
    """Align (unless ``alignment`` is given) and compute the reference metrics in one call:
    (metrics dict of :func:`reference_metrics`, alignment). For tools that evaluate many
    parameter sets on one log: align once with :func:`align_log`, pass ``alignment``."""
    al = alignment or align_log(log, boom, reference, time_offset=time_offset,
                                max_offset=max_offset)
    return reference_metrics(log, results, reference, al, warmup), al
