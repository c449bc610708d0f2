"""One log to one run folder: boom -> reference -> read_log -> run_pipelines -> write_run ->
build_report. ``tcpest run`` calls it for its log, ``tcpest batch`` for each log (on a process
pool or a Dask worker) and ``tcpest regress`` for each log it measures (without a folder).
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

from tcpest.boom import load_boom
from tcpest.estimate.params import load_params
from tcpest.estimate.pipelines import parse_pipelines
from tcpest.io import read_log
from tcpest.io.reference import read_reference
from tcpest.report import build_report
from tcpest.runfolder import DEFAULT_OUTPUTS, RunResult, write_run
from tcpest.runner import run_pipelines


@dataclass
class LogRun:
    """What :func:`run_log` did: the run, its folder (None: not written), the report's files
    ({"html", "md", "figures"}; None: no report), the exception that stopped the report (the
    run folder is complete: the caller raises it when it has used the run) and why no
    reference was used (a missing file with ``missing_reference="note"``)."""

    run: RunResult
    out: Path | None = None
    report: dict | None = None
    report_error: Exception | None = None
    reference_note: str | None = None


def run_log(path, out=None, *, boom=None, kinematics: str | None = None, pipelines=None,
            params=None, warmup: float = 20.0, reference=None,
            missing_reference: str = "error", read: dict | None = None,
            align: dict | None = None, skip_unavailable: bool = False,
            outputs=DEFAULT_OUTPUTS, force: bool = False, report: bool = False,
            thresholds=None, progress=None, report_progress=None) -> LogRun:
    """Run the pipelines over the log at ``path``; write the run folder ``out`` (None: nothing
    written) and with ``report`` its report.

    ``boom``: the boom file (None: the shipped boom, and the log is read without a boom file,
    so whole-boom sensor-check findings are warnings, docs/sensor-check.md); ``params``: the
    params file; ``reference``: the reference file, which must exist (InputError) unless
    ``missing_reference`` is "note" (then :attr:`LogRun.reference_note` says why there is
    none); ``read``: :func:`tcpest.io.read_log`'s keywords; ``align`` (time_offset,
    max_offset, slew), ``warmup``, ``skip_unavailable``: :func:`tcpest.runner.run_pipelines`'s;
    ``outputs``, ``force``: :func:`tcpest.runfolder.write_run`'s; ``thresholds``: the
    report's. ``progress(what)`` as each step starts, ``report_progress(done, total, what)``
    as the report's end. The params, boom and reference files are refused before the log.
    """
    p = load_params(params)
    b = load_boom(boom)
    if kinematics is not None:
        b = replace(b, kinematics=kinematics)
    ref, note = None, None
    if reference is not None and (missing_reference == "error" or Path(reference).is_file()):
        ref = read_reference(reference, b)
    elif reference is not None:
        note = f"no reference file {reference}"
    if progress:
        progress("reading")
    log = read_log(path, b if boom is not None else None, **(read or {}))
    run = run_pipelines(log, b, list(pipelines) if pipelines else parse_pipelines(None), p,
                        warmup=warmup, skip_unavailable=skip_unavailable, progress=progress,
                        reference=ref, **(align or {}))
    done = LogRun(run, reference_note=note)
    if out is not None:
        done.out = write_run(run, out, force=force, outputs=outputs, progress=progress)
        if report:  # the folder was just written: its report files are ours to replace
            try:
                done.report = build_report(out, log=log, thresholds=thresholds, force=True,
                                           progress=report_progress, reference=ref)
            except Exception as exc:  # noqa: BLE001 - given to the caller with the run
                done.report_error = exc
    return done
