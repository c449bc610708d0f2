"""Run estimator pipelines over a log (``tcpest run``): parameters resolved once, every pipeline
run, metrics computed; the result is a :class:`tcpest.runfolder.RunResult` (written and read by
:mod:`tcpest.runfolder`).
"""
from __future__ import annotations

import warnings

import numpy as np

from tcpest.boom import Boom
from tcpest.errors import EstimatorError, InputError, UsageError
from tcpest.estimate.params import as_params
from tcpest.estimate.pipelines import get_pipeline
from tcpest.estimate.slew import compensate_slew
from tcpest.evaluate.align import MAX_OFFSET
from tcpest.evaluate.compare import field_metrics
from tcpest.evaluate.metrics import check_warmup, compute_metrics, warmup_mask
from tcpest.evaluate.reference import align_log, log_reference_window, reference_metrics
from tcpest.log import SensorLog
from tcpest.runfolder import RunResult, log_summary

NO_TRUTH_NOTE = "log has no ground truth (true_y_tcp): no error statistics, metrics.json not written"


def run_pipelines(log: SensorLog, boom: Boom, pipelines, params=None,
                  warmup: float = 20.0, skip_unavailable: bool = False,
                  progress=None, reference=None, time_offset="auto",
                  max_offset: float = MAX_OFFSET, slew: str = "auto") -> RunResult:
    """Run the named pipelines on ``log`` and compute metrics (when the log has truth or a
    reference is given).

    ``params``: :class:`tcpest.estimate.params.Params` (from ``load_params``), a
    {pipeline: table} dict, or None for the defaults; resolved once here. With
    ``skip_unavailable`` a pipeline that cannot run on this log (e.g. cf without a TCP
    accelerometer) is skipped with a note instead of an error. ``progress(what)`` is called
    as each step starts ("alignment" with a reference, a pipeline's name, then "metrics").
    ``reference``: a :class:`tcpest.io.reference.Reference`; it is aligned first
    (``time_offset`` "auto" or seconds, search range ``max_offset`` s; an unalignable
    reference, or one without overlap, fails before any estimator runs; the alignment's
    warnings, a given offset the correlation contradicts or a reference covering less than
    half of the log after the warm-up, are warned at once) and decides the metrics: the statistics at
    the reference's times (:mod:`tcpest.evaluate.reference`), with the truth columns'
    statistics, if the log has them, kept under ``metrics["truth_columns"]``. ``slew`` ("auto",
    "on", "off"): the slewing compensation applied once to the log every pipeline (and the
    alignment) gets (:func:`tcpest.estimate.slew.compensate_slew`, docs/slewing.md);
    ``RunResult.log`` stays the log as read, ``RunResult.slew`` records what was done.
    """
    warmup = check_warmup(warmup)  # always, with or without truth
    pipelines = list(dict.fromkeys(pipelines))  # duplicates run once, order kept
    if not pipelines:
        raise UsageError("no pipeline selected; name at least one, e.g. --pipelines observer,cf")
    boom.check_segments(log.n_segments, log.meta.source)
    if log.n_samples < 2:
        raise InputError(f"{log.meta.source}: log has {log.n_samples} samples; need at least 2")
    params = as_params(params)
    warmup_mask(log.t, warmup, log.meta.source)  # fail before the estimators run
    read = log
    log, slewing = compensate_slew(log, boom, slew)
    for w in filter(None, [slewing.info.get("warning")]):
        warnings.warn(w, stacklevel=2)
    alignment = None
    if reference is not None:
        if progress:
            progress("alignment")
        alignment = align_log(log, boom, reference, time_offset=time_offset,
                              max_offset=max_offset)
        log_reference_window(log, reference, alignment, warmup)  # no overlap: now; coverage
        for w in alignment.quality.get("warnings") or []:
            warnings.warn(w, stacklevel=2)
    results, notes = {}, [n for n in [slewing.note(), slewing.info.get("warning")] if n]
    for name in pipelines:
        if progress:
            progress(name)
        fn = get_pipeline(name)
        try:
            res = fn(log, boom, params.of(name))
        except EstimatorError as exc:
            if not skip_unavailable or not getattr(exc, "missing_input", False):
                raise
            notes.append(f"pipeline {name} skipped: {exc}")
            continue
        results[name] = res
        notes += _static_noise_notes(name, res.info)
    if not results:
        raise EstimatorError(f"{log.meta.source}: no pipeline could run on this log "
                             f"({'; '.join(notes)})")
    if progress:
        progress("metrics")
    metrics = compute_metrics(log, results, warmup)
    if reference is not None:
        metrics = _with_reference(log, results, reference, alignment, warmup, metrics)
    signal = None
    if metrics is None:
        notes.append(NO_TRUTH_NOTE)
        signal = field_metrics(log.t, {p: r.y_tcp for p, r in results.items()}, warmup)
    else:
        notes += metrics.get("notes", [])
    parameters = {n: r.info.get("parameters", {}) for n, r in results.items()}
    if metrics is not None:
        metrics["log"] = log_summary(read)
        metrics["parameters"] = parameters
    return RunResult(log=read, boom=boom, pipelines=list(results), results=results,
                     metrics=metrics, parameters=parameters, warmup=float(warmup), notes=notes,
                     signal=signal, reference=reference, alignment=alignment, slew=slewing)


def _with_reference(log, results, reference, alignment, warmup, truth_metrics) -> dict:
    """The reference decides the metrics; truth-column statistics are kept beside them."""
    metrics = reference_metrics(log, results, reference, alignment, warmup)
    if truth_metrics is not None:
        metrics["truth_columns"] = {k: truth_metrics[k] for k in ("pipelines", "evaluation",
                                                                   "notes") if k in truth_metrics}
    return metrics


def _static_noise_notes(name: str, info: dict) -> list[str]:
    """What a pipeline estimated from a static stretch (EKF ``static_noise``), as run notes;
    a window that still moves is also a warning on stderr."""
    est = info.get("static_noise_estimate")
    if not est:
        return []
    w = est.get("window_s", [float("nan")] * 2)
    dens = lambda key: ", ".join(f"{v:.3g}" for v in np.atleast_1d(est.get(key, [])))
    note = (f"{name}: noise estimated from {w[0]:.1f}-{w[1]:.1f} s "
            f"({'found automatically' if est.get('detected') else 'given range'}): gyro "
            f"{dens('gyro_noise_density')} rad/s/sqrt(Hz), accel {dens('accel_noise_density')} "
            "m/s^2/sqrt(Hz)")
    out = [note]
    if est.get("warning"):
        warnings.warn(f"{name}: {est['warning']}", stacklevel=2)
        out.append(f"{name}: {est['warning']}")
    return out
