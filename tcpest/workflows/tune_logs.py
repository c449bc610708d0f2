"""The logs of a tuning where they are evaluated (``tcpest tune``): the task function
:func:`tune_task` that :func:`tcpest.workflows.executor.run_tasks` sends to this process, to a
worker of a :class:`~tcpest.workflows.executor.ProcessPool` or of a Dask cluster.

A task is one command on one log: ``facts`` (read it), ``value`` (the objective of a candidate)
or ``stats`` (the statistics of a pipeline's own run). The log is read, slew-compensated and
aligned with its reference once per process and tuning (its ``session``), and kept in memory for
the next tasks of that log: an evaluation of a candidate then costs the pipeline, not the
decoding. A process keeps the logs of one tuning: the first task of another session drops them.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

from tcpest.boom import load_boom
from tcpest.errors import ConfigError, TcpestError, UsageError
from tcpest.estimate.pipelines import get_pipeline
from tcpest.estimate.slew import compensate_slew
from tcpest.estimate.tuning import height_function
from tcpest.evaluate.metrics import signal_stats, warmup_mask
from tcpest.evaluate.reference import align_log, log_reference_window, reference_metrics
from tcpest.io import read_log
from tcpest.io.reference import read_reference

#: the task fields that name files (a cluster's workers get them absolute)
TASK_PATHS = ("path", "boom", "reference")


@dataclass
class Entry:
    """One log in memory with what its objective needs."""

    index: int
    role: str  # "train" or "validate"
    path: str
    log: object
    boom: object
    mask: object
    truth: object
    warmup: float = 20.0
    reference: object = None  # a tcpest.io.reference.Reference: it decides the objective
    alignment: object = None  # its Alignment with the log, found once when the log is read
    prepared: tuple = (None, None)  # (pipeline, height(params) -> y_T) of the running search

    def facts(self) -> dict:
        out = {"index": self.index, "n_samples": self.log.n_samples,
               "duration": self.log.duration, "fs": self.log.fs,
               "n_segments": self.log.n_segments,
               "against": "truth" if self.reference is None else "reference"}
        if self.reference is not None:
            al = self.alignment.summary()
            al.pop("curve", None)
            out["alignment"] = al
        return out


class _Height:
    """A height estimate where the reference statistics expect a PipelineResult."""

    def __init__(self, y):
        self.y_tcp, self.x_tcp = y, None


def read_entry(task: dict) -> Entry:
    """Read one log; with a reference file, read it too and align it with the log once (the
    lag-free height of :func:`tcpest.evaluate.reference.alignment_height` with the default
    parameters, so the alignment does not depend on the candidate parameters)."""
    boom = load_boom(task["boom"])
    if task.get("kinematics"):
        boom = replace(boom, kinematics=task["kinematics"])
    warmup = task["warmup"]
    log = read_log(task["path"], boom, **task["read"])
    log = compensate_slew(log, boom, task.get("slew", "auto"))[0]  # docs/slewing.md
    ref_path, ref, al = task.get("reference"), None, None
    if ref_path is not None and Path(ref_path).is_file():
        ref = read_reference(ref_path, boom)
        al = align_log(log, boom, ref, **task["align"])
        log_reference_window(log, ref, al, warmup)  # no overlap, too few samples: now
    if ref is None and "true_y_tcp" not in log.truth:
        where = (f" and no reference file {ref_path}" if ref_path is not None else "")
        raise UsageError(f"{task['path']}: log has no ground truth (true_y_tcp){where}, so the "
                         "objective cannot be computed; tune on logs with truth or give "
                         "--reference with a <log stem>.ref.csv reference file (docs/field.md)")
    mask = warmup_mask(log.t, warmup, log.meta.source)
    return Entry(task["index"], task["role"], task["path"], log, boom, mask,
                 log.truth.get("true_y_tcp"), warmup=warmup, reference=ref, alignment=al)


def log_stats(entry: Entry, y) -> dict:
    """The error statistics of y_T on one log (as metrics.json's y_tcp block): against the
    reference at its sample times when the log has one (it decides, as in ``tcpest run``),
    else against the truth column."""
    if entry.reference is not None:
        m = reference_metrics(entry.log, {"y": _Height(y)}, entry.reference, entry.alignment,
                              entry.warmup)
        return m["pipelines"]["y"]["y_tcp"]
    return signal_stats(y, entry.truth, entry.log, entry.mask)


def _log_value(entry: Entry, params, objective: str) -> float | None:
    """The objective of a candidate on one training log (None: infeasible on this log)."""
    try:
        y = entry.prepared[1](params)
    except ConfigError:
        return None
    v = log_stats(entry, y)[objective]
    return float(v) if v is not None and math.isfinite(v) else None


#: the logs this process holds: (session, log index) -> Entry, of one session at a time
_HELD: dict[tuple[str, int], Entry] = {}


def _entry(task: dict) -> Entry:
    key = (task["session"], task["index"])
    if key not in _HELD:
        for k in [k for k in _HELD if k[0] != key[0]]:  # another tuning's logs
            del _HELD[k]
        _HELD[key] = read_entry(task)
    return _HELD[key]


def forget(session: str) -> None:
    """Drop the logs of ``session`` held in this process (at the end of a tuning run here)."""
    for k in [k for k in _HELD if k[0] == session]:
        del _HELD[k]


def tune_task(task: dict) -> dict:
    """Worker: ``{"ok": result}`` of the task's command on its log, or ``{"error": exception}``
    for a tcpest error (raised by the tuning as it is; any other exception propagates)."""
    try:
        entry = _entry(task)
        cmd = task["cmd"]
        if cmd == "facts":
            return {"ok": entry.facts()}
        if cmd == "value":
            space = task["space"]
            if entry.prepared[0] != space.pipeline:
                entry.prepared = (space.pipeline, height_function(space, entry.log, entry.boom))
            return {"ok": _log_value(entry, task["params"], task["objective"])}
        if cmd == "stats":
            run = get_pipeline(task["pipeline"])
            return {"ok": log_stats(entry, run(entry.log, entry.boom, task["params"]).y_tcp)}
        raise ValueError(f"unknown tune command {cmd!r}")
    except TcpestError as exc:  # bad input: the user's one-line error, from any worker
        return {"error": exc}
