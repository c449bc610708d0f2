"""Run estimator pipelines over a log and write/read the run folder (``tcpest run``).

A run folder holds ``estimates.csv`` (t, per pipeline P: y_tcp_P, x_tcp_P, theta{i}_P,
channels {name}_P, e.g. bias{i}_observer; truth columns copied), ``metrics.json`` (only with
ground truth), ``estimates.mcap`` (JSON channels /tcpest/estimate/<P> and /tcpest/truth) and
``run.json`` (everything needed to describe and report the run without re-running it).
"""
from __future__ import annotations

import datetime as _dt
import hashlib
import json
import platform
import sys
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tcpest.jsonsafe import json_safe
from tcpest.boom import Boom
from tcpest.errors import EstimatorError, InputError
from tcpest.estimate.params import check_params, params_from_dict, PARAM_CLASSES
from tcpest.estimate.pipelines import get_pipeline
from tcpest.estimate.result import PipelineResult
from tcpest.io.atomic import atomic_dir
from tcpest.log import SensorLog

NO_TRUTH_NOTE = "log has no ground truth (true_y_tcp): no error statistics, metrics.json not written"


@dataclass
class RunResult:
    """Everything one run produced; written by :func:`write_run`."""

    log: SensorLog
    boom: Boom
    pipelines: list[str]
    results: dict[str, PipelineResult]
    metrics: dict | None  # the metrics.json content (None without truth)
    parameters: dict  # every parameter used, per pipeline
    warmup: float  # s
    notes: list[str] = field(default_factory=list)


def _pipeline_params(name: str, params: dict):
    """What pipeline ``name`` receives: a validated dataclass for ours, the raw table otherwise.

    ``ekf_rts`` smooths ``ekf``: it starts from the ``[ekf]`` table, and keys of its own
    ``[ekf_rts]`` table override those.
    """
    if name in PARAM_CLASSES:
        return params_from_dict(name, params.get(name), observer=params.get("observer"))
    if name == "ekf_rts" and "ekf" in params:
        return {**params["ekf"], **(params.get("ekf_rts") or {})}
    return params.get(name)


def run_pipelines(log: SensorLog, boom: Boom, pipelines, params: dict | None = None,
                  warmup: float = 20.0, skip_unavailable: bool = False) -> RunResult:
    """Run the named pipelines on ``log`` and compute metrics (when the log has truth).

    ``params``: {pipeline: table} as read by :func:`tcpest.estimate.params.load_params`; cf/cf3
    inherit the [observer] gains. With ``skip_unavailable`` a pipeline that cannot run on this
    log (e.g. cf without a TCP accelerometer) is skipped with a note instead of an error.
    """
    from tcpest.errors import UsageError
    from tcpest.evaluate.metrics import check_warmup, compute_metrics, warmup_mask
    warmup = check_warmup(warmup)  # always, with or without truth
    pipelines = list(dict.fromkeys(pipelines))  # duplicates run once, order kept
    if not pipelines:
        raise UsageError("no pipeline selected; name at least one, e.g. --pipelines observer,cf")
    boom.check_segments(log.n_segments, log.meta.source)
    if log.n_samples < 2:
        raise InputError(f"{log.meta.source}: log has {log.n_samples} samples; need at least 2")
    params = check_params(params or {}, "parameters")
    if log.has_truth:
        warmup_mask(log.t, warmup, log.meta.source)  # fail before the estimators run
    results, notes, used = {}, [], []
    for name in pipelines:
        fn = get_pipeline(name)
        try:
            res = fn(log, boom, _pipeline_params(name, params))
        except EstimatorError as exc:
            if not skip_unavailable or not getattr(exc, "missing_input", False):
                raise
            notes.append(f"pipeline {name} skipped: {exc}")
            continue
        results[name] = res
        used.append(name)
        notes += _static_noise_notes(name, res.info)
    if not results:
        raise EstimatorError(f"{log.meta.source}: no pipeline could run on this log "
                             f"({'; '.join(notes)})")
    metrics = compute_metrics(log, results, warmup)
    if metrics is None:
        notes.append(NO_TRUTH_NOTE)
    else:
        notes += metrics.get("notes", [])
    parameters = {n: r.info.get("parameters", {}) for n, r in results.items()}
    if metrics is not None:
        metrics["log"] = log_summary(log)
        metrics["parameters"] = parameters
    return RunResult(log=log, boom=boom, pipelines=used, results=results, metrics=metrics,
                     parameters=parameters, warmup=float(warmup), notes=notes)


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


def file_sha256(path) -> str | None:
    """SHA-256 of a file, or None when ``path`` is not a readable file (e.g. an in-memory log)."""
    try:
        p = Path(path)
        if not p.is_file():
            return None
        h = hashlib.sha256()
        with p.open("rb") as fh:
            for chunk in iter(lambda: fh.read(1 << 20), b""):
                h.update(chunk)
        return h.hexdigest()
    except (OSError, ValueError):
        return None


def log_summary(log: SensorLog) -> dict:
    """The "log" block of metrics.json / run.json."""
    return {"source": log.meta.source, "sha256": file_sha256(log.meta.source),
            "format": log.meta.format, "n_samples": log.n_samples, "duration": log.duration,
            "fs": log.fs, "dt": log.dt, "n_segments": log.n_segments,
            "imus": [f"imu{i}" for i in range(1, log.n_segments + 1)]
            + (["tcp"] if log.has_tcp else []),
            "tcp_omega": log.tcp_omega is not None, "truth": sorted(log.truth),
            "gaps": [{"index": g.index, "t_before": g.t_before, "t_after": g.t_after}
                     for g in log.meta.gaps]}


def estimate_columns(run: RunResult) -> dict[str, np.ndarray]:
    """The columns of estimates.csv, in order."""
    cols = {"t": run.log.t}
    for name, r in run.results.items():
        cols[f"y_tcp_{name}"] = r.y_tcp
        cols[f"x_tcp_{name}"] = r.x_tcp
        if r.theta is not None:
            for i in range(r.theta.shape[1]):
                cols[f"theta{i + 1}_{name}"] = r.theta[:, i]
        for ch, arr in r.channels.items():
            cols[f"{ch}_{name}"] = arr
    cols.update(run.log.truth)
    return cols




def _versions() -> dict:
    from importlib.metadata import PackageNotFoundError, version
    out = {"python": platform.python_version()}
    for pkg in ("tcpest", "numpy", "scipy", "pandas", "filterpy", "mcap"):
        try:
            out[pkg] = version(pkg)
        except PackageNotFoundError:
            out[pkg] = None
    return out


def run_info(run: RunResult) -> dict:
    """The run.json content."""
    log, boom = run.log, run.boom
    return json_safe({
        "tcpest_run": 1,
        "versions": _versions(),
        "date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "command": sys.argv,
        "log": {**log_summary(log), "time_base": log.meta.time_base, "units": log.meta.units,
                "warnings": log.meta.warnings, "nan_counts": log.meta.nan_counts,
                "channel_info": log.meta.channel_info, "attrs": log.meta.attrs},
        "boom": {"source": boom.source, "label": boom.label, "synthetic": boom.synthetic,
                 "base_height": boom.base_height, "segment_lengths": list(boom.segment_lengths),
                 "imu_positions": [boom.imu_fraction(i) for i in range(1, boom.n_segments + 1)]},
        "pipelines": run.pipelines,
        "parameters": run.parameters,
        "info": {n: r.info for n, r in run.results.items()},
        "runtime_s": {n: r.runtime_s for n, r in run.results.items()},
        "warmup": run.warmup,
        "notes": run.notes,
        "has_truth": run.metrics is not None,
        "files": ["estimates.csv", "estimates.mcap", "run.json"]
        + (["metrics.json"] if run.metrics is not None else []),
    })


def mcap_skip_reason(log: SensorLog) -> str | None:
    """Why estimates.mcap cannot be written for this log (None if it can): MCAP log times are
    unsigned nanoseconds, so time stamps before 0 s have no MCAP representation."""
    t = np.asarray(log.t, float)
    if t.size and np.nanmin(t) < 0:
        return (f"{log.meta.source}: estimates.mcap not written: the log's time stamps start at "
                f"{np.nanmin(t):g} s and MCAP log times cannot be negative; shift the log's time "
                "column to t >= 0 to get it (estimates.csv holds the same data)")
    return None


def write_run(run: RunResult, out_dir, force: bool = False) -> Path:
    """Write the run folder atomically (either complete or not at all); returns its path.

    A log with time stamps before 0 s gets no estimates.mcap (one warning, also in run.json's
    notes); everything else is written as usual.
    """
    import pandas as pd
    out = Path(out_dir)
    from tcpest.io.mcap_json import write_series
    info = run_info(run)
    skip_mcap = mcap_skip_reason(run.log)
    if skip_mcap:
        warnings.warn(skip_mcap, stacklevel=2)
        info["notes"] = list(info.get("notes", [])) + [skip_mcap]
        info["files"] = [f for f in info["files"] if f != "estimates.mcap"]
    cols = estimate_columns(run)
    with atomic_dir(out, force) as tmp:
        df = pd.DataFrame(cols)
        # t exactly (shortest round-trip repr: epoch time stamps need more than 10 digits);
        # the estimates to 10 significant digits
        df["t"] = [repr(v) for v in np.asarray(cols["t"], float).tolist()]
        df.to_csv(tmp / "estimates.csv", index=False, float_format="%.10g")
        if run.metrics is not None:
            (tmp / "metrics.json").write_text(json.dumps(json_safe(run.metrics), indent=1) + "\n")
        topics = {}
        for name, r in run.results.items():
            fields = {"y_tcp": r.y_tcp, "x_tcp": r.x_tcp}
            if r.theta is not None:
                fields.update({f"theta{i + 1}": r.theta[:, i] for i in range(r.theta.shape[1])})
            fields.update(r.channels)
            topics[f"/tcpest/estimate/{name}"] = fields
        if run.log.truth:
            topics["/tcpest/truth"] = dict(run.log.truth)
        if not skip_mcap:
            write_series(tmp / "estimates.mcap", run.log.t, topics, force=True,
                         metadata={"source": str(run.log.meta.source),
                                   "pipelines": ",".join(run.pipelines)})
        (tmp / "run.json").write_text(json.dumps(info, indent=1) + "\n")
    return out


def _damaged(d: Path, what: str) -> InputError:
    return InputError(f"{d}: damaged run folder ({what}); rerun `tcpest run` with --force")


def expected_estimate_columns(run: dict) -> list[str] | None:
    """The y_tcp_P / x_tcp_P columns estimates.csv must hold for run.json's pipelines
    (None when run.json records no pipeline list)."""
    pipes = run.get("pipelines") if isinstance(run, dict) else None
    if not isinstance(pipes, list) or not all(isinstance(p, str) for p in pipes):
        return None
    return ["t"] + [f"{q}_{p}" for p in pipes for q in ("y_tcp", "x_tcp")]


def check_estimates_frame(d, est, run: dict) -> None:
    """InputError "damaged run folder" unless estimates.csv (DataFrame ``est``) has the columns
    run.json's pipelines need and only numeric content (NaN allowed).

    One line naming the file and the first bad column (and row, for a non-numeric value).
    """
    import pandas as pd
    d = Path(d)
    need = expected_estimate_columns(run)
    if need is not None:
        missing = [c for c in need if c not in est.columns]
        if missing:
            raise _damaged(d, f"estimates.csv lacks column(s) {', '.join(missing)} "
                              f"that run.json's pipelines {', '.join(run['pipelines'])} need")
    for c in est.columns:
        col = est[c]
        if pd.api.types.is_numeric_dtype(col) and not pd.api.types.is_bool_dtype(col):
            continue
        num = pd.to_numeric(col, errors="coerce")
        bad = num.isna() & col.notna()
        if pd.api.types.is_bool_dtype(col):
            bad = col.notna()
        if bad.any():
            i = int(np.flatnonzero(bad.to_numpy())[0])
            raise _damaged(d, f"estimates.csv: non-numeric value {str(col.iloc[i])!r} "
                              f"in column {c}, data row {i + 1}")


def load_run(out_dir) -> dict:
    """Read a run folder: {"estimates": DataFrame, "metrics": dict | None, "run": dict}.

    The one run-folder reader, :func:`tcpest.evaluate.compare.load_run_folder` (what report,
    compare and batch use): refuses unreadable JSON, an estimates.csv cut short or with another
    sample count than run.json, without the columns of run.json's pipelines or with non-numeric
    cells (:func:`check_estimates_frame`), as a "damaged run folder" InputError.
    """
    from tcpest.evaluate.compare import load_run_folder
    return load_run_folder(out_dir, need_estimates=True)
