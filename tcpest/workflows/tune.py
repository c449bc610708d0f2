"""Fit pipeline parameters on stored logs and check them on others (``tcpest tune``).

For each named pipeline, the search of :mod:`tcpest.estimate.tuning` minimises one error
statistic of the TCP height (``dyn_rmse``, ``rmse``, ``p99_abs`` or ``max_abs`` of
:func:`tcpest.evaluate.metrics.signal_stats`, the numbers ``tcpest run`` writes to
metrics.json) summed over the training logs (or their worst, ``worst=True``), from the start
parameters (a params file or the defaults). With ``reference`` a log that has a reference file
(``<log stem>.ref.csv``, beside it or in a folder) is scored against it instead of its truth
columns, with the statistics of :mod:`tcpest.evaluate.reference` at the reference's sample
times (same names); its clock is aligned once, when the log is read, against the lag-free
height, so the alignment does not depend on the candidate parameters.

An evaluation is one task per training log (:func:`tcpest.workflows.tune_logs.tune_task`),
run by :func:`tcpest.workflows.executor.run_tasks`: here with ``jobs`` 1, on a process pool of
``jobs`` workers kept for the whole tuning, or on a Dask cluster (``executor``). Each process
reads a log once and keeps it for the tasks that follow. Validation logs are evaluated only
with the start and the written parameters, never during the search.

The result (:mod:`tcpest.workflows.tune_results`) is written as a params file ``tcpest run
--params`` reads (:mod:`tcpest.report.tune_text`): the start file's tables with the tuned keys
replaced, and a header of TOML comments (objective, logs with their SHA-256, before/after per
log, date, version). Pipelines and keys that were not tuned keep what they ran with: when
``[observer]`` gains change and ``[cf]``/``[cf3]`` inherited them (or ``[ekf_rts]`` inherited a
tuned ``[ekf]`` key), their old values are written into their own tables. "After" is measured
by running the pipelines with the file as written, and a pipeline whose written values do not
beat its start keeps the start values, so the training objective is never worse than before.
"""
from __future__ import annotations

import contextlib
import datetime as _dt
import math
import tomllib
import uuid
from dataclasses import dataclass, replace
from pathlib import Path

from tcpest.boom import load_boom
from tcpest.errors import ConfigError, UsageError
from tcpest.estimate.params import Params, params_from_tables
from tcpest.estimate.pipelines import get_pipeline, parse_pipelines
from tcpest.estimate.tuning import GAIN_KEYS, effective_value, minimize, parameter_space
from tcpest.evaluate.align import MAX_OFFSET
from tcpest.evaluate.metrics import check_warmup
from tcpest.evaluate.reference import check_max_offset, parse_time_offset
from tcpest.hashing import sha256_of
from tcpest.io.atomic import write_text_atomic
from tcpest.io.reader import sniff_format
from tcpest.io.reference import reference_path
from tcpest.report.tune_text import DIGITS, params_text, show_value
from tcpest.tomlfile import read_toml
from tcpest.workflows.executor import ProcessPool, run_tasks
from tcpest.workflows.tune_logs import TASK_PATHS, forget, tune_task
from tcpest.workflows.tune_results import (LogInfo, PipelineTuning, TuneResult, aggregate,
                                           log_notes, overfit_message, tradeoff_message)

#: the statistics of the TCP height error a tuning can minimise (keys of signal_stats)
OBJECTIVES = ("dyn_rmse", "rmse", "p99_abs", "max_abs")
#: evaluations per tuned number when no budget is given (plus BUDGET_BASE)
BUDGET_PER_DIMENSION, BUDGET_BASE = 30, 20


def default_budget(n_dims: int) -> int:
    """Evaluations of one pipeline's search when ``--budget`` is not given."""
    return BUDGET_BASE + BUDGET_PER_DIMENSION * n_dims


class TuneLogs:
    """The logs of one tuning (tasks of :func:`tune_logs.tune_task`), evaluated where
    ``executor`` runs tasks (None: in this process)."""

    def __init__(self, tasks: list[dict], executor=None):
        self.tasks, self.executor = tasks, executor
        self.train = [t for t in tasks if t["role"] == "train"]

    def _run(self, tasks: list[dict], cmd: str, **kw) -> dict:
        out = run_tasks(tune_task, [{**t, "cmd": cmd, **kw} for t in tasks],
                        executor=self.executor, paths=TASK_PATHS)
        for r in out:
            if "error" in r:
                raise r["error"]
        return {t["index"]: r["ok"] for t, r in zip(tasks, out)}

    def facts(self) -> dict[int, dict]:
        return self._run(self.tasks, "facts")

    def values(self, space, params, objective: str) -> dict[int, float | None]:
        """The objective of a candidate on every training log."""
        return self._run(self.train, "value", space=space, params=params, objective=objective)

    def stats(self, pipeline: str, params) -> dict[int, dict]:
        """Full statistics of the pipeline's own run (not the prepared shortcut) on every log."""
        return self._run(self.tasks, "stats", pipeline=pipeline, params=params)


# -- tuning ---------------------------------------------------------------------------------------

def check_objective(objective: str) -> str:
    if objective not in OBJECTIVES:
        raise UsageError(f"unknown objective {objective!r}; choose one of {', '.join(OBJECTIVES)}")
    return objective


def parse_parameters(spec, pipelines) -> dict[str, list[str]]:
    """``--parameters`` "observer.k_theta,cf3.w" -> {pipeline: [keys]} (pipelines must be tuned)."""
    if spec is None:
        return {}
    items = [s.strip() for s in (spec.split(",") if isinstance(spec, str) else spec) if s.strip()]
    out: dict[str, list[str]] = {}
    for item in items:
        pipe, dot, key = item.partition(".")
        if not dot or not key:
            raise UsageError(f"--parameters {item!r}: name each as PIPELINE.KEY, e.g. "
                             "observer.k_theta,cf3.w")
        if pipe not in pipelines:
            raise UsageError(f"--parameters names {item} but --pipelines does not include "
                             f"{pipe}; add it to --pipelines ({','.join(pipelines)})")
        out.setdefault(pipe, []).append(key)
    return out


def _log_tasks(logs, validate, boom, vboom, read, reference=None, align=None) -> list[dict]:
    """One task per log (the fields :func:`tune_logs.read_entry` reads it with), training
    logs first; ``boom``/``vboom``: boom file paths (None: the shipped boom)."""
    train = list(dict.fromkeys(str(p) for p in logs))
    val = list(dict.fromkeys(str(p) for p in validate or ()))
    if not train:
        raise UsageError("no training log given; name at least one LOG")
    both = [p for p in val if p in train or Path(p).resolve() in {Path(t).resolve() for t in train}]
    if both:
        raise UsageError(f"{both[0]}: given as a training log and with --validate; a validation "
                         "log must not be used for fitting, name it once")
    tasks = []
    for role, paths, b in (("train", train, boom), ("validate", val, vboom)):
        for path in paths:
            sniff_format(path)  # a missing, empty or unknown file: before any log is read
            ref = None if reference is None else str(reference_path(path, reference))
            tasks.append({"index": len(tasks), "path": path, "role": role, "boom": b,
                          "read": dict(read or {}), "reference": ref,
                          "align": dict(align or {})})
    return tasks


def _align_options(reference, time_offset, max_offset) -> dict:
    """The keywords of align_log; UsageError for a --reference that is not a folder or for
    --time-offset / --max-offset without --reference."""
    if reference is None:
        for opt, v in (("time-offset", time_offset), ("max-offset", max_offset)):
            if v is not None:
                raise UsageError(f"--{opt} needs --reference (it sets how the reference file's "
                                 "clock is aligned)")
        return {}
    if reference and not Path(reference).is_dir():
        raise UsageError(f"{reference}: --reference of tune names a folder of <log stem>.ref.csv "
                         "files (or, alone, means the file beside each log), not a file or a "
                         "missing folder")
    given = parse_time_offset(time_offset)
    return {"time_offset": "auto" if given is None else given,
            "max_offset": MAX_OFFSET if max_offset is None else check_max_offset(max_offset)}


def _start_params(path) -> tuple[dict, Params]:
    if path is None:
        return {}, Params()
    raw = read_toml(path, "params", "--params")
    return raw, params_from_tables(raw, str(Path(path)))


def _spaces(pipelines, start: Params, keys: dict, per_segment: bool, boom, vboom) -> dict:
    spaces = {}
    for name in pipelines:
        space = parameter_space(name, start.of(name), boom.n_segments, keys.get(name), per_segment)
        if vboom.n_segments != boom.n_segments and any(d.segment is not None for d in space.dims):
            raise UsageError(f"{name}: per-segment values for {boom.n_segments} segments cannot "
                             f"run on the validation logs' boom of {vboom.n_segments} segments; "
                             "tune shared values (no --per-segment, scalars in --params)")
        spaces[name] = space
    return spaces


@dataclass
class TunePlan:
    """A checked tuning, ready to run: the pipelines' search spaces, one task per log and the
    settings (:func:`plan_tune`)."""

    names: list[str]
    spaces: dict  # pipeline -> tcpest.estimate.tuning.ParameterSpace
    tasks: list[dict]  # one per log, training logs first (tune_logs.read_entry reads them)
    raw: dict  # the start params file's tables as parsed
    start: Params
    objective: str
    worst: bool
    budget: int | None
    seed: int
    warmup: float
    jobs: int
    params: str | None  # the start params file
    boom: str | None  # the training logs' boom file

    def budget_of(self, name: str) -> int:
        return self.budget or default_budget(len(self.spaces[name].dims))


def plan_tune(logs, pipelines, *, objective: str = "dyn_rmse", boom=None, params=None,
              validate=(), validate_boom=None, parameters=None, per_segment: bool = False,
              budget=None, seed: int = 0, jobs: int = 1, warmup: float = 20.0,
              worst: bool = False, read=None, kinematics: str | None = None, reference=None,
              time_offset=None, max_offset=None, slew: str = "auto") -> TunePlan:
    """Check the options of :func:`tune` (UsageError/ConfigError/InputError on bad input, no
    log read yet) and plan the tuning."""
    objective, warmup = check_objective(objective), check_warmup(warmup)
    names = parse_pipelines(pipelines) if isinstance(pipelines, str) else list(
        dict.fromkeys(pipelines))
    if budget is not None and (not isinstance(budget, int) or budget < 1):
        raise UsageError(f"--budget {budget}: give a whole number of evaluations >= 1")
    if jobs < 1:
        raise UsageError(f"--jobs {jobs}: give at least 1")
    for n in names:
        get_pipeline(n)
    keys = parse_parameters(parameters, names)
    b_train = _boom(boom, kinematics)
    b_val = _boom(validate_boom, kinematics) if validate_boom is not None else b_train
    raw, start = _start_params(params)
    spaces = _spaces(names, start, keys, per_segment, b_train, b_val)
    align = _align_options(reference, time_offset, max_offset)
    session = uuid.uuid4().hex
    tasks = [{**t, "session": session, "kinematics": kinematics, "warmup": warmup, "slew": slew}
             for t in _log_tasks(logs, validate, boom, validate_boom or boom, read, reference,
                                 align)]
    return TunePlan(names, spaces, tasks, raw, start, objective, worst, budget, seed, warmup,
                    jobs, None if params is None else str(params),
                    None if boom is None else str(boom))


def tune(logs, pipelines, *, progress=None, executor=None, **options) -> TuneResult:
    """Fit ``pipelines`` (names or a comma-separated string) on the training ``logs``.

    ``options`` (of :func:`plan_tune`): ``boom``/``params``/``validate_boom``: file paths
    (None: the shipped boom, the defaults, the training boom); ``validate``: validation logs;
    ``parameters``: "pipeline.key" names to fit (default: each pipeline's ``Pipeline.tune``);
    ``budget``: evaluations per pipeline (default :func:`default_budget`); ``read``: keywords
    of ``read_log``; ``reference``: None (the truth columns), "" (each log's
    ``<stem>.ref.csv`` beside it) or a folder of them (a log with one is tuned against it,
    aligned once with ``time_offset`` "auto"/seconds within ``max_offset`` s; one without
    falls back to its truth); ``slew``: auto/on/off (docs/slewing.md); ``jobs``: worker
    processes (1: this one); also ``objective``, ``worst``, ``per_segment``, ``seed``,
    ``warmup``, ``kinematics``. ``executor``: a Dask cluster
    (:func:`tcpest.workflows.distributed.connect`) instead; ``progress(done, total, what)``
    after each evaluation. Bad input is refused before the search starts.
    """
    return run_tune(plan_tune(logs, pipelines, **options), executor=executor, progress=progress)


def run_tune(plan: TunePlan, executor=None, progress=None) -> TuneResult:
    """Run a planned tuning: read the logs, search each pipeline, write the tables, measure
    "after" (see :func:`tune`)."""
    total = sum(plan.budget_of(name) for name in plan.names)
    session = plan.tasks[0]["session"]
    try:
        # Local workers: the logs are read here first, so that forked workers start with them
        # (each log decoded once; with 2 workers reading on their own, 2x the decoding and the
        # memory, measured in benchmarks/bench_tune.py); a spawned worker reads them itself.
        facts = None if executor is not None else TuneLogs(plan.tasks).facts()
        pool = (contextlib.nullcontext(executor) if executor is not None or plan.jobs == 1
                else ProcessPool(plan.jobs))  # (None: in this process)
        with pool as ex:
            logs = TuneLogs(plan.tasks, ex)
            infos = _log_infos(plan.tasks, facts or logs.facts())
            done = [0]
            tuned = [_search(logs, plan.spaces[name], plan.objective, plan.worst,
                             plan.budget_of(name), plan.seed, done, total, progress)
                     for name in plan.names]
            result = TuneResult(
                objective=plan.objective, aggregate="worst" if plan.worst else "sum",
                warmup=plan.warmup, seed=plan.seed, logs=infos, pipelines=tuned,
                start_params=plan.params,
                start_sha256=None if plan.params is None else sha256_of(plan.params),
                boom=plan.boom or "default", boom_sha256=_boom_sha(plan.boom),
                tables={}, comments={},
                date=_dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"))
            _finish(result, logs, plan.raw, plan.start, plan.spaces)
            if hasattr(ex, "run_on_workers"):  # a cluster's workers outlive the tuning
                ex.run_on_workers(forget, session)
    finally:
        forget(session)  # the logs read in this process
    result.notes = log_notes(infos) + result.notes
    return result


def _log_infos(tasks, facts) -> list[LogInfo]:
    """The logs as the result records them (paths and reference files as the caller named
    them, hashed here)."""
    out = []
    for t in tasks:
        f, ref = facts[t["index"]], t["reference"]
        on_ref = f["against"] == "reference"
        note = (f"no reference file {ref}: tuned against the truth columns"
                if ref is not None and not on_ref else None)
        out.append(LogInfo(t["index"], t["path"], t["role"], sha256_of(t["path"]),
                           str(t["boom"]) if t["boom"] is not None else "default",
                           f["n_samples"], float(f["duration"]), float(f["fs"]),
                           f["n_segments"], against=f["against"],
                           reference=ref if on_ref else None,
                           reference_sha256=sha256_of(ref) if on_ref else None,
                           alignment=f.get("alignment"), reference_note=note))
    return out


def _search(logs: TuneLogs, space, objective, worst, budget, seed, done, total,
            progress) -> PipelineTuning:
    """One pipeline: its start statistics, then the search over the training logs."""
    name = space.pipeline
    before = logs.stats(name, space.base)

    def fun(u):
        values = space.values(u)
        try:
            cand = space.params(values)
        except ConfigError:
            return math.inf, None
        per_log = logs.values(space, cand, objective)
        return aggregate(per_log.values(), worst), per_log

    def step(n, best):
        done[0] += 1
        if progress:
            progress(done[0], total, f"{name} {n}/{budget}, best {best:.4g}")

    res = minimize(fun, space.start_unit(), budget, seed, progress=step)
    done[0] += budget - len(res.history)
    history = [{"n": e.index + 1, "phase": e.phase,
                "objective": e.value if math.isfinite(e.value) else None,
                "values": [d.value(ui) for d, ui in zip(space.dims, e.u)],
                "per_log": e.detail} for e in res.history]
    dims = [{"label": d.label, "key": d.key, "segment": None if d.segment is None else d.segment + 1,
             "low": d.low, "high": d.high, "unit": d.unit} for d in space.dims]
    start_vals = space.values(space.start_unit())
    tuned = {k: _rounded(v) for k, v in space.values(res.best.u).items()}
    kept = res.best.index == res.start.index
    if kept:
        tuned = dict(start_vals)
    return PipelineTuning(name, dims, start_vals, tuned, before=before, history=history,
                          budget=budget, stop=res.stop, kept_start=kept,
                          notes=[] if kept else bound_notes(space, res.best.u))


#: a tuned value this close to a bound (unit coordinate, i.e. share of the log range) is "at" it
AT_BOUND = 0.01


def bound_notes(space, u) -> list[str]:
    """A note for every tuned number that ended at a bound of its search box: the optimum may
    lie beyond it (a start value outside the bounds, given with --params, widens the box)."""
    out = []
    for d, ui in zip(space.dims, u):
        for bound in (d.low, d.high):
            if abs(ui - d.to_unit(bound)) <= AT_BOUND:
                out.append(f"{d.label} = {d.value(ui):.4g} is at its search bound {bound:g}; "
                           "the best value may lie beyond it (a start value beyond the bound, "
                           "given with --params, widens the search)")
    return out


def _rounded(v):
    if isinstance(v, tuple):
        return tuple(_rounded(x) for x in v)
    return float(f"{v:.{DIGITS}g}")


def _finish(result: TuneResult, logs: TuneLogs, raw: dict, start: Params, spaces: dict) -> None:
    """Write the tables, measure "after" with them, keep the start where it was not beaten."""
    n = next(iter(spaces.values())).n_segments
    for _ in range(len(result.pipelines) + 1):
        tuned = {pt.pipeline: pt.tuned for pt in result.pipelines}
        tables, comments = output_tables(raw, start, tuned, n, kept={
            pt.pipeline for pt in result.pipelines if pt.kept_start})
        final = params_from_tables(tables, "tuned parameters")
        worse = []
        for pt in result.pipelines:
            pt.after = logs.stats(pt.pipeline, final.of(pt.pipeline))
            if not pt.kept_start and result.total(pt, "after") > result.total(pt, "before"):
                worse.append(pt)
        if not worse:
            break
        for pt in worse:  # rounding to DIGITS lost the gain: keep the start
            pt.kept_start, pt.tuned, pt.notes = True, dict(pt.start), []
    result.tables, result.comments = tables, comments
    for pt in result.pipelines:
        if pt.kept_start:
            pt.notes.append(f"no values better than the start found in {pt.evaluations} "
                            "evaluations; the start values are kept")
        pt.overfit = overfit_message(result, pt)
        pt.tradeoff = tradeoff_message(result, pt)
        result.notes += [f"{pt.pipeline}: {m}" for m in pt.notes + pt.warnings]


# -- the params file ------------------------------------------------------------------------------

def output_tables(raw: dict, start: Params, tuned: dict[str, dict], n_segments: int,
                  kept=()) -> tuple[dict, dict]:
    """The tables of the tuned params file and the comments beside their keys.

    ``raw``: the start file's tables (as parsed); ``tuned``: {pipeline: {key: value}}. Every
    pipeline resolves to its start parameters with its tuned values: a key that would change
    through inheritance (cf/cf3 from [observer], ekf_rts from [ekf]) is written with the value
    it had into its own table.
    """
    tables = {name: dict(t) for name, t in raw.items()}
    comments = {}
    for name, values in tuned.items():
        for k, v in values.items():
            tables.setdefault(name, {})[k] = list(v) if isinstance(v, tuple) else v
            comments[(name, k)] = ("start value kept (nothing better found)" if name in kept
                                   else f"tuned; start {show_value(_start_value(start, name, k, n_segments))}")
    intended = {name: replace(p, **tuned.get(name, {})) for name, p in start.by_pipeline.items()}
    for _ in range(3):
        got = params_from_tables(tables, "tuned parameters")
        diff = {name: _differing(name, got.of(name), intended[name], n_segments)
                for name in intended}
        if not any(diff.values()):
            return tables, comments
        for name, ks in diff.items():
            for k in ks:
                v = effective_value(name, k, intended[name], n_segments)
                tables.setdefault(name, {})[k] = list(v) if isinstance(v, tuple) else v
                comments[(name, k)] = "kept as before: the table it inherited from was tuned"
    raise RuntimeError("tuned params tables do not resolve to the intended parameters")


def _start_value(start: Params, name: str, key: str, n: int):
    return effective_value(name, key, start.of(name), n)


def _differing(name: str, got, want, n: int) -> list[str]:
    out = []
    for f in vars(want):
        if f == "source" or getattr(got, f) == getattr(want, f):
            continue
        if f in GAIN_KEYS or f == "tcp_accel_noise_density":
            if effective_value(name, f, got, n) == effective_value(name, f, want, n):
                continue
        out.append(f)
    return out


def write_params(result: TuneResult, path, force: bool = False) -> Path:
    """Write the tuned params file atomically (check it with tcpest.io.atomic.check_output
    against the inputs before tuning)."""
    text = params_text(result)
    tomllib.loads(text)  # never write a file run --params could not read
    return write_text_atomic(path, text, force)


def _boom_sha(boom) -> str | None:
    return sha256_of(boom) if boom is not None else None


def _boom(path, kinematics):
    b = load_boom(path)
    return replace(b, kinematics=kinematics) if kinematics is not None else b
