"""Run the pipelines (and reports) over many logs (``tcpest batch``).

Layout of the output folder::

    OUT/index.ndjson        one JSON object per log (input order): status, error, run folder
                            (null when no folder was written: a log that failed to read or run), key metrics,
                            the reference file used (null without), or why none was
    OUT/runs/<rel. path>/   the run folder of each log, named after its path relative to the
                            input folder without the suffix (runs/sub/a for DIR/sub/a.csv)
    OUT/summary.html|.md    summary across the logs: table and box plots per pipeline
    OUT/summary_figures/    the PNGs of summary.md

A log that fails is recorded with its error and does not stop the others. With ``reference``
("" = beside each log, or a folder) each log is evaluated against its ``<log stem>.ref.csv``
(:func:`tcpest.io.reference.reference_path`); a log without one runs without it, and its record
says so (``reference_note``). Reference files (``*.ref.csv``, or a CSV of only t, y_tcp, x_tcp)
are never taken for logs: the index lists them with status "skipped" after the logs.
"""
from __future__ import annotations

import glob
import json
import os
import re
import shutil
import time
import traceback
from pathlib import Path

from tcpest.boom import load_boom
from tcpest.errors import OutputExistsError, TcpestError, UsageError
from tcpest.estimate.params import load_params
from tcpest.estimate.pipelines import parse_pipelines
from tcpest.io import find_logs as io_find_logs
from tcpest.io import is_log_path
from tcpest.io.atomic import write_text_atomic
from tcpest.io.reference import SUFFIX, is_reference_file, reference_path
from tcpest.jsonsafe import json_safe
from tcpest.report.batch_summary import SUMMARY_STATS, write_summary
from tcpest.report.thresholds import load_thresholds
from tcpest.runfolder import DEFAULT_OUTPUTS
from tcpest.workflows.executor import run_tasks
from tcpest.workflows.run_log import run_log

#: the task fields that name files (a cluster's workers get them absolute)
TASK_PATHS = ("log", "out", "boom", "params", "thresholds", "reference")


def discover(spec: str) -> tuple[list[Path], list[Path]]:
    """(logs, reference files) named by a folder (its *.csv and *.mcap files and rosbag2
    folders, recursively), one file, or a glob pattern (:func:`tcpest.io.find_logs`,
    :func:`tcpest.io.is_log_path`). Reference files (``*.ref.csv``, or a CSV of only t, y_tcp
    and x_tcp: :func:`tcpest.io.reference.is_reference_file`) are never taken for logs."""
    p = Path(spec)
    if p.is_dir():
        found = io_find_logs(p)
    elif p.is_file():
        found = [p]
    else:
        found = sorted(Path(f) for f in glob.glob(spec, recursive=True) if is_log_path(f))
    refs = [f for f in found if is_reference_file(f, by_content=True)]
    skipped = set(refs)
    return [f for f in found if f not in skipped], refs


def find_logs(spec: str, found: tuple[list[Path], list[Path]] | None = None) -> list[Path]:
    """The logs of :func:`discover` (or of its result ``found``); UsageError when there are
    none."""
    logs, refs = discover(spec) if found is None else found
    if not logs:
        also = (f" (only {len(refs)} reference file(s), e.g. {refs[0]}, which are read with "
                "--reference, not as logs)") if refs else ""
        raise UsageError(f"{spec}: no logs (*.csv, *.mcap files or rosbag2 folders) found{also}; "
                         "pass a folder or a glob pattern")
    return logs


def skipped_record(path: Path) -> dict:
    """The index record of a reference file the batch did not take for a log."""
    how = (f"its name ends in {SUFFIX}" if path.name.lower().endswith(SUFFIX)
           else "its only columns are t, y_tcp[, x_tcp]; name it <log stem>.ref.csv")
    return {"log": str(path), "name": None, "run_dir": None, "status": "skipped", "error": None,
            "reason": f"reference file ({how}): read with --reference, not as a log"}


def _common_root(logs: list[Path]) -> Path:
    parents = [str(Path(os.path.abspath(f)).parent) for f in logs]
    return Path(os.path.commonpath(parents)) if parents else Path(".")


def run_names(logs: list[Path], root: str | Path | None = None) -> list[str]:
    """Unique run-folder names: each log's path relative to ``root`` (default: the folder all
    logs share) without the suffix, POSIX-style (``sub/a`` for ROOT/sub/a.csv); where two logs
    differ only in their suffix the suffix is appended (``a_csv``, ``a_mcap``)."""
    root = Path(os.path.abspath(root)) if root is not None else _common_root(logs)
    rel = []
    for f in logs:
        r = Path(os.path.relpath(os.path.abspath(f), root))
        rel.append((r.parent / r.stem).as_posix() if r.parent != Path(".") else r.stem)
    names = []
    for f, r in zip(logs, rel):
        n = r if rel.count(r) == 1 else f"{r}_{f.suffix.lstrip('.')}"
        while n in names:
            n += "_"
        names.append(n)
    return names


def error_text(exc: BaseException) -> str:
    """How a failed log's error is shown: the message of a tcpest error (no class name), else
    "internal error: <Class>: <message>"."""
    if isinstance(exc, TcpestError):
        return str(exc)
    return f"internal error: {type(exc).__name__}: {exc}"


def process_log(task: dict) -> dict:
    """Worker: one log to its run folder (and report) with :func:`run_log`; one record."""
    t0 = time.perf_counter()
    run_dir = f"runs/{task['name']}"
    rec = {"log": task["log"], "name": task["name"], "run_dir": None, "status": "ok", "error": None,
           **_reference_fields(task.get("reference"))}
    try:
        did = run_log(task["log"], Path(task["out"]) / run_dir, boom=task["boom"],
                      pipelines=task["pipelines"], params=task.get("params"),
                      warmup=task["warmup"], reference=task.get("reference"),
                      missing_reference="note", read=task.get("read"), align=task.get("align"),
                      outputs=task.get("outputs", DEFAULT_OUTPUTS), force=task["force"],
                      report=task["report"], thresholds=task.get("thresholds"))
        run, log = did.run, did.run.log
        rec["run_dir"] = run_dir  # only once the folder exists (null for a failed log)
        rec.update(samples=int(log.n_samples), duration_s=float(log.duration), rate_hz=float(log.fs),
                   has_truth=bool(log.has_truth), gaps=len(log.meta.gaps),
                   warnings=list(log.meta.warnings), pipelines=list(run.pipelines),
                   metrics=_key_metrics(run.metrics))
        if run.alignment is not None:
            rec.update(time_offset_s=run.alignment.offset_s, drift_ppm=run.alignment.drift_ppm,
                       alignment=run.alignment.method)
        if did.report_error is not None:
            raise did.report_error
        if did.report is not None:
            rec["report"] = f"{run_dir}/report.html"
    except Exception as exc:  # noqa: BLE001 - recorded, the batch goes on
        rec.update(status="error", error=error_text(exc), traceback=traceback.format_exc(limit=4))
    rec["elapsed_s"] = round(time.perf_counter() - t0, 3)
    return rec


def _reference_fields(path) -> dict:
    """The record's reference file (None without) or why the log has none."""
    if path is not None and not Path(path).is_file():
        return {"reference": None,
                "reference_note": f"no reference file {path}: evaluated without a reference"}
    return {"reference": path}


def _lost(task: dict, exc: BaseException) -> dict:
    return {"log": task["log"], "name": task["name"], "run_dir": None, "status": "error",
            "error": f"worker lost: {error_text(exc)}"}


def _key_metrics(metrics):
    if not metrics:
        return None
    return {p: {k: block["y_tcp"][k] for k in SUMMARY_STATS if k in block["y_tcp"]}
            for p, block in metrics["pipelines"].items()}


def batch_tasks(spec: str, out, *, boom=None, params=None, pipelines=None, warmup: float = 20.0,
                report: bool = False, thresholds=None, force: bool = False,
                outputs=DEFAULT_OUTPUTS, read: dict | None = None, reference: str | None = None,
                align: dict | None = None, logs: list[Path] | None = None) -> list[dict]:
    """One task per log of ``spec`` (the input of :func:`process_log`); ``reference``: None, ""
    (beside each log) or a folder; ``align``: time_offset / max_offset; ``logs``: the logs of
    ``spec`` when already found (:func:`find_logs`)."""
    logs = find_logs(spec) if logs is None else logs
    root = Path(spec) if Path(spec).is_dir() else None
    pipelines = list(pipelines) if pipelines else parse_pipelines(None)
    refs = [None if reference is None else str(reference_path(f, reference, root)) for f in logs]
    return [{"log": str(f), "name": n, "out": str(out), "boom": boom, "params": params,
             "pipelines": pipelines, "warmup": warmup, "report": report,
             "thresholds": thresholds, "force": force, "outputs": tuple(outputs),
             "read": dict(read or {}), "reference": r, "align": dict(align or {})}
            for f, n, r in zip(logs, run_names(logs, root), refs)]


def run_batch(spec: str, out: str | Path, *, jobs: int = 1, boom: str | None = None,
              params: str | None = None, pipelines=None, warmup: float = 20.0,
              report: bool = False, thresholds=None, force: bool = False,
              outputs=DEFAULT_OUTPUTS, read: dict | None = None, progress=None,
              reference: str | None = None, align: dict | None = None,
              executor=None) -> list[dict]:
    """Process every log of ``spec`` into ``out``; writes index.ndjson and the summary report.

    ``progress(done)`` is called after each log. Returns the records in input order, then one
    record with status "skipped" per reference file found among the logs (:func:`discover`).
    ``reference``: None (no references), "" (each log's ``<stem>.ref.csv`` beside it) or a
    folder of them; ``align``: the time_offset / max_offset keywords of
    :func:`tcpest.runner.run_pipelines`. ``executor``: a Dask cluster
    (:func:`tcpest.workflows.distributed.connect`) instead of the local pool; its workers write
    the run folders, and a record there also has ``attempts``, ``retried`` and ``worker``.
    """
    out = Path(out)
    if (out / "index.ndjson").exists() and not force:
        raise OutputExistsError(f"{out}: holds a batch already (index.ndjson); use --force to overwrite it")
    load_boom(boom)  # a bad boom or params file is a usage error before anything runs
    load_params(params)
    found = discover(spec)
    tasks = batch_tasks(spec, out, boom=boom, params=params, pipelines=pipelines, warmup=warmup,
                        report=report, thresholds=thresholds, force=force, outputs=outputs,
                        read=read, reference=reference, align=align, logs=find_logs(spec, found))
    if executor is not None:
        tasks = _for_retries(out, tasks, force)
    out.mkdir(parents=True, exist_ok=True)
    recs = run_tasks(process_log, tasks, jobs=jobs, progress=progress, on_lost=_lost,
                     executor=executor, paths=TASK_PATHS)
    remove_leftovers(out, [t["name"] for t in tasks])
    recs = list(recs) + [skipped_record(f) for f in found[1]]
    write_index(out, recs, thresholds)
    return recs


def _for_retries(out: Path, tasks: list[dict], force: bool) -> list[dict]:
    """Tasks for a cluster, where a log runs again when its worker died, perhaps after its run
    folder was complete: once no run folder of the batch exists before it starts (or --force
    allows replacing them), every try may replace the folder of an earlier try (atomically)."""
    if not force:
        held = [t["name"] for t in tasks if (out / "runs" / t["name"]).exists()]
        if held:
            raise OutputExistsError(f"{out / 'runs' / held[0]}: run folder exists; use --force "
                                    "to overwrite the batch")
    return [{**t, "force": True} for t in tasks]


#: temporary names of tcpest.io.atomic (mkstemp/mkdtemp: ".<name>.<8 random chars>.tmp|.old")
_TEMP = re.compile(r"^\.(?P<name>.+)\.[a-z0-9_]{8}\.(?:tmp|old)$")


def remove_leftovers(out: Path, names: list[str]) -> list[Path]:
    """Remove what a worker that died while writing left of these run folders: the temporary
    folders beside each ``runs/<name>`` and temporary files inside it (names of
    :mod:`tcpest.io.atomic`, never a file of the user's); returns what was removed. Only called
    once every task has finished, when nothing writes there any more."""
    gone = []
    for name in names:
        run = Path(out) / "runs" / name
        beside = [p for p in run.parent.glob(f".{glob.escape(run.name)}.*")
                  if (m := _TEMP.match(p.name)) and m["name"] == run.name]
        inside = [p for p in run.glob(".*") if _TEMP.match(p.name)] if run.is_dir() else []
        for p in beside + inside:
            if p.is_dir() and not p.is_symlink():
                shutil.rmtree(p, ignore_errors=True)
            else:
                p.unlink(missing_ok=True)
            gone.append(p)
    return gone


def write_index(out: Path, recs: list[dict], thresholds=None) -> None:
    """index.ndjson (every record) and the summary pages (the logs, not the skipped reference
    files) of a finished batch (colour bands from ``thresholds``, a report thresholds file or
    None)."""
    write_text_atomic(out / "index.ndjson",
                      "".join(json.dumps(json_safe(r), sort_keys=False) + "\n" for r in recs), force=True)
    write_summary(out, [r for r in recs if r["status"] != "skipped"], force=True,
                  thresholds=load_thresholds(thresholds))
