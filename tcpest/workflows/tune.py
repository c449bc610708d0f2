"""Fit pipeline parameters on stored logs and check them on others (``tcpest tune``).

For each named pipeline, the search of :mod:`tcpest.estimate.tuning` minimises one error
statistic of the TCP height (``dyn_rmse``, ``rmse``, ``p99_abs`` or ``max_abs`` of
:func:`tcpest.evaluate.metrics.signal_stats`, the numbers ``tcpest run`` writes to
metrics.json) summed over the training logs (or their worst, ``worst=True``), from the start
parameters (a params file or the defaults). With ``reference`` a log that has a reference file
(``<log stem>.ref.csv``, beside it or in a folder) is scored against it instead of its truth
columns, with the statistics of :mod:`tcpest.evaluate.reference` at the reference's sample
times (same names); its clock is aligned once, when the log is read, against the lag-free
height, so the alignment does not depend on the candidate parameters. Logs are read once and kept in memory; with
``jobs > 1`` they are spread over worker processes that live for the whole tuning (one message
per worker and evaluation). Validation logs are evaluated only with the start and the written
parameters, never during the search.

The result is a params file ``tcpest run --params`` reads: the start file's tables with the
tuned keys replaced, and a header of TOML comments (objective, logs with their SHA-256,
before/after per log, date, version). Pipelines and keys that were not tuned keep what they
ran with: when ``[observer]`` gains change and ``[cf]``/``[cf3]`` inherited them (or
``[ekf_rts]`` inherited a tuned ``[ekf]`` key), their old values are written into their own
tables. "After" is measured by running the pipelines with the file as written, and a pipeline
whose written values do not beat its start keeps the start values, so the training objective
is never worse than before.
"""
from __future__ import annotations

import datetime as _dt
import json
import math
import multiprocessing as mp
import tomllib
import traceback
from dataclasses import dataclass, field, replace
from pathlib import Path

from tcpest import __version__, errors
from tcpest.boom import load_boom
from tcpest.errors import ConfigError, TcpestError, UsageError
from tcpest.estimate.params import Params, params_from_tables
from tcpest.estimate.pipelines import PIPELINES, get_pipeline, parse_pipelines
from tcpest.estimate.slew import compensate_slew
from tcpest.estimate.tuning import (GAIN_KEYS, effective_value, height_function, minimize,
                                    parameter_space)
from tcpest.evaluate.align import MAX_OFFSET
from tcpest.evaluate.metrics import check_warmup, signal_stats, warmup_mask
from tcpest.evaluate.reference import (align_log, check_max_offset, log_reference_window,
                                       parse_time_offset, reference_metrics)
from tcpest.io import read_log
from tcpest.io.reference import read_reference, reference_path
from tcpest.io.reader import sniff_format
from tcpest.io.atomic import write_text_atomic
from tcpest.jsonsafe import json_safe
from tcpest.hashing import sha256_of
from tcpest.tomlfile import read_toml

#: the statistics of the TCP height error a tuning can minimise (keys of signal_stats)
OBJECTIVES = ("dyn_rmse", "rmse", "p99_abs", "max_abs")
#: evaluations per tuned number when no budget is given (plus BUDGET_BASE)
BUDGET_PER_DIMENSION, BUDGET_BASE = 30, 20
#: significant digits of the values written into the params file
DIGITS = 6


def default_budget(n_dims: int) -> int:
    """Evaluations of one pipeline's search when ``--budget`` is not given."""
    return BUDGET_BASE + BUDGET_PER_DIMENSION * n_dims


# -- the logs, in this process or in workers ----------------------------------------------------

@dataclass
class _Entry:
    """One log in memory with what its objective needs."""

    index: int
    role: str  # "train" or "validate"
    path: str
    log: object
    boom: object
    mask: object
    truth: object
    height: object = None  # height(params) -> y_T of the prepared pipeline
    warmup: float = 20.0
    reference: object = None  # a tcpest.io.reference.Reference: it decides the objective
    alignment: object = None  # its Alignment with the log, found once when the log is read
    note: str | None = None  # why a log tuned against its truth has no reference

    def facts(self) -> dict:
        out = {"index": self.index, "n_samples": self.log.n_samples,
               "duration": self.log.duration, "fs": self.log.fs,
               "n_segments": self.log.n_segments,
               "against": "truth" if self.reference is None else "reference",
               "reference": None, "reference_note": self.note}
        if self.reference is not None:
            al = self.alignment.summary()
            al.pop("curve", None)
            out.update(reference=self.reference.source, alignment=al)
        return out


class _Height:
    """A height estimate where the reference statistics expect a PipelineResult."""

    def __init__(self, y):
        self.y_tcp, self.x_tcp = y, None


def _read_entry(task: dict, warmup: float) -> _Entry:
    """Read one log; with a reference file, read it too and align it with the log once (the
    lag-free height of :func:`tcpest.evaluate.reference.alignment_height` with the default
    parameters, so the alignment does not depend on the candidate parameters)."""
    log = read_log(task["path"], task["boom"], **task["read"])
    log = compensate_slew(log, task["boom"], task.get("slew", "auto"))[0]  # docs/slewing.md
    ref_path, ref, al, note = task.get("reference"), None, None, None
    if ref_path is not None and Path(ref_path).is_file():
        ref = read_reference(ref_path, task["boom"])
        al = align_log(log, task["boom"], ref, **task["align"])
        log_reference_window(log, ref, al, warmup)  # no overlap, too few samples: now
    elif ref_path is not None:
        note = f"no reference file {ref_path}: tuned against the truth columns"
    if ref is None and "true_y_tcp" not in log.truth:
        where = (f" and no reference file {ref_path}" if ref_path is not None else "")
        raise UsageError(f"{task['path']}: log has no ground truth (true_y_tcp){where}, so the "
                         "objective cannot be computed; tune on logs with truth or give "
                         "--reference with a <log stem>.ref.csv reference file (docs/field.md)")
    mask = warmup_mask(log.t, warmup, log.meta.source)
    return _Entry(task["index"], task["role"], task["path"], log, task["boom"], mask,
                  log.truth.get("true_y_tcp"), warmup=warmup, reference=ref, alignment=al,
                  note=note)


def _log_stats(entry: _Entry, y) -> dict:
    """The error statistics of y_T on one log (as metrics.json's y_tcp block): against the
    reference at its sample times when the log has one (it decides, as in ``tcpest run``),
    else against the truth column."""
    if entry.reference is not None:
        m = reference_metrics(entry.log, {"y": _Height(y)}, entry.reference, entry.alignment,
                              entry.warmup)
        return m["pipelines"]["y"]["y_tcp"]
    return signal_stats(y, entry.truth, entry.log, entry.mask)


def _log_value(entry: _Entry, params, objective: str) -> float | None:
    """The objective of a candidate on one training log (None: infeasible on this log)."""
    try:
        y = entry.height(params)
    except ConfigError:
        return None
    v = _log_stats(entry, y)[objective]
    return float(v) if v is not None and math.isfinite(v) else None


class _Logs:
    """The logs of one process, read once; the commands the tuning sends them."""

    def __init__(self, tasks: list[dict], warmup: float, objective: str):
        self.entries = [_read_entry(t, warmup) for t in tasks]
        self.objective = objective

    def facts(self) -> list[dict]:
        return [e.facts() for e in self.entries]

    def prepare(self, space) -> None:
        for e in self.entries:
            e.height = height_function(space, e.log, e.boom)

    def values(self, params) -> list[tuple[int, float | None]]:
        return [(e.index, _log_value(e, params, self.objective)) for e in self.entries
                if e.role == "train"]

    def stats(self, pipeline: str, params) -> list[tuple[int, dict]]:
        """Full statistics of the pipeline's own run (not the prepared shortcut) on every log."""
        run = get_pipeline(pipeline)
        return [(e.index, _log_stats(e, run(e.log, e.boom, params).y_tcp)) for e in self.entries]

    def call(self, cmd: str, *args):
        return getattr(self, cmd)(*args)


def _error_reply(exc: BaseException):
    if isinstance(exc, TcpestError):
        return ("error", type(exc).__name__, str(exc))
    return ("error", None, f"{type(exc).__name__}: {exc}\n{traceback.format_exc()}")


def _worker(conn, tasks, warmup, objective) -> None:
    """Worker process: hold some logs, answer commands until told to stop."""
    try:
        logs = _Logs(tasks, warmup, objective)
        conn.send(("ok", None))
    except BaseException as exc:  # noqa: BLE001 - reported to the parent, which raises it
        conn.send(_error_reply(exc))
        return
    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):  # the parent is gone (killed, interrupted): stop quietly
            return
        if msg is None:
            return
        try:
            conn.send(("ok", logs.call(*msg)))
        except BaseException as exc:  # noqa: BLE001
            conn.send(_error_reply(exc))


def _raise(reply):
    _, cls, msg = reply
    if cls is not None and isinstance(getattr(errors, cls, None), type):
        raise getattr(errors, cls)(msg)
    raise RuntimeError(f"tune worker failed: {msg}")


class LogPool:
    """The tuning's logs; ``jobs`` > 1: spread over worker processes kept alive across
    evaluations (the training logs balanced by length), else read in this process."""

    def __init__(self, tasks: list[dict], warmup: float, objective: str, jobs: int = 1):
        self.tasks, self.jobs = tasks, max(1, min(jobs, len(tasks)))
        self.local, self.conns, self.procs = None, [], []
        if self.jobs == 1:
            self.local = _Logs(tasks, warmup, objective)
            return
        groups = _partition(tasks, self.jobs)
        ctx = mp.get_context()
        try:
            for group in groups:
                parent, child = ctx.Pipe()
                p = ctx.Process(target=_worker, args=(child, group, warmup, objective),
                                daemon=True)
                p.start()
                child.close()
                self.conns.append(parent)
                self.procs.append(p)
            for c in self.conns:
                self._reply(c)
        except BaseException:
            self.close()
            raise

    def _reply(self, conn):
        try:
            reply = conn.recv()
        except EOFError:
            raise RuntimeError("a tune worker process ended unexpectedly (killed?)") from None
        if reply[0] == "error":
            _raise(reply)
        return reply[1]

    def _all(self, *msg) -> list:
        if self.local is not None:
            return self.local.call(*msg)
        for c in self.conns:
            c.send(msg)
        out = []
        for c in self.conns:
            out += self._reply(c) or []
        return out

    def facts(self) -> dict[int, dict]:
        return {f["index"]: f for f in self._all("facts")}

    def prepare(self, space) -> None:
        self._all("prepare", space)

    def values(self, params) -> dict[int, float | None]:
        """The objective of a candidate on every training log."""
        return dict(self._all("values", params))

    def stats(self, pipeline: str, params) -> dict[int, dict]:
        return dict(self._all("stats", pipeline, params))

    def close(self) -> None:
        for c in self.conns:
            try:
                c.send(None)
                c.close()
            except OSError:
                pass
        for p in self.procs:
            p.join(timeout=5)
            if p.is_alive():
                p.terminate()
        self.conns, self.procs = [], []

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _partition(tasks: list[dict], jobs: int) -> list[list[dict]]:
    """Tasks over ``jobs`` groups: the training logs by size (largest first onto the lightest
    group; they are evaluated at every step), then the validation logs likewise."""
    groups = [[] for _ in range(jobs)]
    for role in ("train", "validate"):
        load = [0.0] * jobs
        for t in sorted((t for t in tasks if t["role"] == role), key=lambda t: -t["size"]):
            i = load.index(min(load))
            groups[i].append(t)
            load[i] += t["size"]
    return [g for g in groups if g]


# -- the result ---------------------------------------------------------------------------------

@dataclass
class LogInfo:
    """A log of the tuning: training ("train") or validation ("validate")."""

    index: int
    path: str
    role: str
    sha256: str | None
    boom: str  # the boom file it was read with ("default": the shipped boom)
    n_samples: int = 0
    duration: float = 0.0
    fs: float = 0.0
    n_segments: int = 0
    against: str = "truth"  # what the objective compares with: "truth" or "reference"
    reference: str | None = None  # the reference file (None: the truth columns)
    reference_sha256: str | None = None
    alignment: dict | None = None  # Alignment.summary() without the curve
    reference_note: str | None = None  # --reference given but this log has no file

    @property
    def name(self) -> str:
        return Path(self.path).name


@dataclass
class PipelineTuning:
    """What the tuning of one pipeline found: start and written values, the statistics of every
    log before and after (the pipeline's own runs), and every evaluation of the search."""

    pipeline: str
    dims: list[dict]  # label, key, segment (1-based or None), low, high, unit
    start: dict  # key -> value the search started from
    tuned: dict  # key -> value written into the params file
    before: dict[int, dict] = field(default_factory=dict)  # log index -> statistics
    after: dict[int, dict] = field(default_factory=dict)
    history: list[dict] = field(default_factory=list)  # n, phase, objective, values, per_log
    budget: int = 0
    stop: str = ""
    kept_start: bool = False  # no better values found: the start values are written
    overfit: str | None = None  # validation worse while training improved: the message
    tradeoff: str | None = None  # the objective improved but the absolute error (rmse) did not
    notes: list[str] = field(default_factory=list)

    @property
    def evaluations(self) -> int:
        return len(self.history)

    @property
    def warnings(self) -> list[str]:
        return [m for m in (self.overfit, self.tradeoff) if m]


@dataclass
class TuneResult:
    objective: str
    aggregate: str  # "sum" or "worst"
    warmup: float
    seed: int
    logs: list[LogInfo]
    pipelines: list[PipelineTuning]
    start_params: str | None  # the --params file (None: the defaults)
    start_sha256: str | None
    boom: str
    boom_sha256: str | None
    tables: dict  # the tables of the written params file
    comments: dict  # (table, key) -> the comment written beside it
    date: str = ""
    version: str = __version__
    notes: list[str] = field(default_factory=list)

    def role(self, role: str) -> list[LogInfo]:
        return [g for g in self.logs if g.role == role]

    def total(self, pt: PipelineTuning, when: str, role: str = "train") -> float | None:
        """The objective over the logs of ``role`` ("before"/"after"), summed or worst."""
        vals = [getattr(pt, when)[g.index].get(self.objective) for g in self.role(role)]
        return aggregate(vals, self.aggregate == "worst") if vals else None

    def params_text(self) -> str:
        """The params file: header of comments, then the tables."""
        return "\n".join(header_lines(self)) + "\n\n" + toml_tables(self.tables, self.comments)

    def to_json(self) -> dict:
        d = {k: getattr(self, k) for k in ("objective", "aggregate", "warmup", "seed",
                                            "start_params", "start_sha256", "boom",
                                            "boom_sha256", "tables", "date", "version", "notes")}
        d["format"] = "tcpest-tune"
        d["logs"] = [dict(vars(g), name=g.name) for g in self.logs]
        d["pipelines"] = [vars(pt) for pt in self.pipelines]
        return json_safe(d)


def aggregate(values, worst: bool = False) -> float:
    """Sum (or the largest) of per-log objectives; inf when one is missing (infeasible)."""
    vals = list(values)
    if not vals or any(v is None or not math.isfinite(v) for v in vals):
        return math.inf
    return float(max(vals) if worst else sum(vals))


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
            size = Path(path).stat().st_size if Path(path).is_file() else 0
            ref = None if reference is None else str(reference_path(path, reference))
            tasks.append({"index": len(tasks), "path": path, "role": role, "boom": b,
                          "read": dict(read or {}), "size": float(size), "reference": ref,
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


def tune(logs, pipelines, *, objective: str = "dyn_rmse", boom=None, params=None, validate=(),
         validate_boom=None, parameters=None, per_segment: bool = False, budget=None,
         seed: int = 0, jobs: int = 1, warmup: float = 20.0, worst: bool = False, read=None,
         kinematics: str | None = None, reference=None, time_offset=None, max_offset=None,
         progress=None, slew: str = "auto") -> TuneResult:
    """Fit ``pipelines`` (names or a comma-separated string) on the training ``logs``.

    ``boom``/``params``/``validate_boom``: file paths (None: the shipped boom, the defaults,
    the training boom); ``parameters``: "pipeline.key" names to fit (default: each pipeline's
    ``Pipeline.tune``); ``budget``: objective evaluations per pipeline (default
    :func:`default_budget`); ``read``: keywords of ``read_log``; ``reference``: None (the
    truth columns), "" (each log's ``<stem>.ref.csv`` beside it) or a folder of them (a log
    with a reference file is tuned against it at its sample times, aligned once when read with
    ``time_offset`` "auto"/seconds and search range ``max_offset`` s; one without falls back to
    its truth); ``progress(done, total, what)`` after each evaluation; ``slew``: the slewing
    compensation of every log when read (auto, on, off; docs/slewing.md). UsageError/ConfigError/InputError on bad input, before the
    search starts.
    """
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
    tasks = [{**t, "slew": slew} for t in _log_tasks(logs, validate, b_train, b_val, read,
                                                     reference, align)]
    total = sum(budget or default_budget(len(s.dims)) for s in spaces.values())
    with LogPool(tasks, warmup, objective, jobs) as pool:
        infos = _log_infos(tasks, pool.facts(), boom, validate_boom)
        done = [0]
        found = []
        for name in names:
            b = budget or default_budget(len(spaces[name].dims))
            found.append(_search(pool, spaces[name], objective, worst, b, seed, done, total,
                                 progress))
        result = TuneResult(
            objective=objective, aggregate="worst" if worst else "sum", warmup=warmup,
            seed=seed, logs=infos, pipelines=found,
            start_params=None if params is None else str(params),
            start_sha256=None if params is None else sha256_of(params),
            boom=str(boom) if boom is not None else "default", boom_sha256=b_train_sha(boom),
            tables={}, comments={},
            date=_dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"))
        _finish(result, pool, raw, start, spaces)
    result.notes = log_notes(infos) + result.notes
    return result


def log_notes(infos: list[LogInfo]) -> list[str]:
    """Per log: a missing reference file (tuned against the truth instead) and the warnings of
    its alignment."""
    out = []
    for g in infos:
        if g.reference_note:
            out.append(f"{g.name}: {g.reference_note}")
        out += [f"{g.name}: {w}" for w in ((g.alignment or {}).get("quality") or {}).get(
            "warnings") or []]
    return out


def reference_line(g: LogInfo) -> str:
    """What the objective of log ``g`` compared with: "truth columns" or the reference file
    with its alignment."""
    if g.reference is None:
        return "truth columns"
    al = g.alignment or {}
    drift = f", drift {al['drift_ppm']:.3g} ppm" if al.get("drift_ppm") else ""
    return (f"reference {g.reference} (sha256 {g.reference_sha256}), time offset "
            f"{al['time_offset_s']:.6g} s ({al['method']}){drift}")


def b_train_sha(boom) -> str | None:
    return sha256_of(boom) if boom is not None else None


def _boom(path, kinematics):
    b = load_boom(path)
    return replace(b, kinematics=kinematics) if kinematics is not None else b


def _log_infos(tasks, facts, boom, vboom) -> list[LogInfo]:
    out = []
    for t in tasks:
        f = facts[t["index"]]
        b = boom if t["role"] == "train" or vboom is None else vboom
        ref = f.get("reference")
        out.append(LogInfo(t["index"], t["path"], t["role"], sha256_of(t["path"]),
                           str(b) if b is not None else "default", f["n_samples"],
                           float(f["duration"]), float(f["fs"]), f["n_segments"],
                           against=f["against"], reference=ref,
                           reference_sha256=sha256_of(ref) if ref else None,
                           alignment=f.get("alignment"), reference_note=f.get("reference_note")))
    return out


def _search(pool: LogPool, space, objective, worst, budget, seed, done, total,
            progress) -> PipelineTuning:
    """One pipeline: its start statistics, then the search over the training logs."""
    name = space.pipeline
    before = pool.stats(name, space.base)
    pool.prepare(space)

    def fun(u):
        values = space.values(u)
        try:
            cand = space.params(values)
        except ConfigError:
            return math.inf, None
        per_log = pool.values(cand)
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


def _finish(result: TuneResult, pool: LogPool, raw: dict, start: Params, spaces: dict) -> None:
    """Write the tables, measure "after" with them, keep the start where it was not beaten."""
    n = next(iter(spaces.values())).n_segments
    for _ in range(len(result.pipelines) + 1):
        tuned = {pt.pipeline: pt.tuned for pt in result.pipelines}
        tables, comments = output_tables(raw, start, tuned, n, kept={
            pt.pipeline for pt in result.pipelines if pt.kept_start})
        final = params_from_tables(tables, "tuned parameters")
        worse = []
        for pt in result.pipelines:
            pt.after = pool.stats(pt.pipeline, final.of(pt.pipeline))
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


def overfit_message(result: TuneResult, pt: PipelineTuning) -> str | None:
    """The warning when the validation logs got worse while the training logs improved."""
    if not result.role("validate"):
        return None
    tb, ta = result.total(pt, "before"), result.total(pt, "after")
    vb, va = result.total(pt, "before", "validate"), result.total(pt, "after", "validate")
    if ta < tb and va > vb:
        return (f"the validation logs got worse ({result.objective} {vb:.4g} -> {va:.4g} m) "
                f"while the training logs improved ({tb:.4g} -> {ta:.4g} m): the tuned "
                "parameters overfit the training logs")
    return None


#: rmse may grow by this share (summed over the logs of a role) before tune warns about a
#: tuning of another statistic
TRADEOFF_SHARE = 0.1


def tradeoff_message(result: TuneResult, pt: PipelineTuning) -> str | None:
    """The warning when another objective improved but the absolute error (rmse) grew by more
    than TRADEOFF_SHARE, on the training or the validation logs: e.g. dyn_rmse (eq. 21 high-
    passes the error) cannot see a slow offset, so it may favour a slow bias estimate."""
    if result.objective == "rmse" or result.total(pt, "after") >= result.total(pt, "before"):
        return None
    for role, what in (("train", "training"), ("validate", "validation")):
        vals = [(pt.before[g.index].get("rmse"), pt.after[g.index].get("rmse"))
                for g in result.role(role)]
        if not vals or any(b is None or a is None for b, a in vals):
            continue
        b, a = sum(v[0] for v in vals), sum(v[1] for v in vals)
        if a > (1.0 + TRADEOFF_SHARE) * b:
            return (f"{result.objective} improved but the rmse of the {what} logs grew "
                    f"({b:.4g} -> {a:.4g} m summed, {100.0 * (a - b) / b:+.0f} %): the tuned "
                    f"parameters trade absolute accuracy for {result.objective}; tune with "
                    "--objective rmse if the absolute height counts")
    return None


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
                                   else f"tuned; start {_show(_start_value(start, name, k, n_segments))}")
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


def _show(v) -> str:
    if isinstance(v, (tuple, list)):
        return "[" + ", ".join(_show(x) for x in v) + "]"
    return f"{v:.{DIGITS}g}" if isinstance(v, float) else str(v)


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ValueError(f"non-finite value {v} in a params table")
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise ValueError(f"cannot write {type(v).__name__} {v!r} into a params table")


def toml_tables(tables: dict, comments: dict | None = None) -> str:
    """Flat TOML tables {table: {key: value}} with optional comments {(table, key): text}, in
    the order of the pipelines (``tomllib`` reads them back to the same values)."""
    comments = comments or {}
    order = [n for n in PIPELINES if n in tables] + [n for n in tables if n not in PIPELINES]
    out = []
    for name in order:
        out.append(f"[{name}]")
        for k, v in tables[name].items():
            c = comments.get((name, k))
            out.append(f"{k} = {_toml_value(v)}" + (f"  # {c}" if c else ""))
        out.append("")
    return "\n".join(out)


def header_lines(result: TuneResult) -> list[str]:
    """The header of the params file: what was fitted on which logs, and how it went."""
    agg = "the largest over" if result.aggregate == "worst" else "summed over"
    lines = [f"# tcpest tune, {result.date}, tcpest {result.version}: read with "
             "`tcpest run --params FILE`",
             f"# objective: {result.objective} of y_tcp (m) after a {result.warmup:g} s warm-up, "
             f"{agg} the training logs; seed {result.seed}; against "
             + _against(result),
             f"# start: {result.start_params or 'the default parameters'}"
             + (f" (sha256 {result.start_sha256})" if result.start_sha256 else ""),
             f"# boom: {result.boom}" + (f" (sha256 {result.boom_sha256})" if result.boom_sha256 else "")]
    for role, title in (("train", "training logs"),
                        ("validate", "validation logs (never used for fitting)")):
        if result.role(role):
            lines.append(f"# {title}:")
            for g in result.role(role):
                lines.append(f"#   {g.path}  sha256 {g.sha256}")
                if g.reference is not None or g.reference_note:
                    lines.append(f"#     against {reference_line(g)}"
                                 + (f" ({g.reference_note})" if g.reference_note else ""))
    for pt in result.pipelines:
        changes = ", ".join(f"{k} {_show(pt.start[k])} -> {_show(pt.tuned[k])}" for k in pt.tuned)
        lines.append(f"# [{pt.pipeline}] {changes} ({pt.evaluations} evaluations, {pt.stop})")
        for g in result.logs:
            b, a = pt.before[g.index][result.objective], pt.after[g.index][result.objective]
            lines.append(f"#   {g.name} ({g.role}): {result.objective} {_m(b)} -> {_m(a)} m"
                         f"{_change(b, a)}")
        lines += [f"#   note: {m}" for m in pt.notes]
        lines += [f"#   warning: {m}" for m in pt.warnings]
    return lines


def _against(result: TuneResult) -> str:
    kinds = {g.against for g in result.logs}
    if kinds == {"truth"}:
        return "the truth columns"
    if kinds == {"reference"}:
        return "reference files at their sample times"
    return "reference files at their sample times where given, else the truth columns"


def _m(v) -> str:
    return "-" if v is None else f"{v:.6g}"


def _change(b, a) -> str:
    if b is None or a is None or b == 0:
        return ""
    return f" ({100.0 * (a - b) / b:+.1f} %)"


def write_params(result: TuneResult, path, force: bool = False) -> Path:
    """Write the tuned params file atomically (check it with tcpest.io.atomic.check_output
    against the inputs before tuning)."""
    text = result.params_text()
    tomllib.loads(text)  # never write a file run --params could not read
    return write_text_atomic(path, text, force)


def summary_table(result: TuneResult) -> str:
    """The before/after table printed by ``tcpest tune``: one line per pipeline and log."""
    obj = result.objective
    lines = [f"{'pipeline':12s} {'log':28s} {'role':9s} {obj + '_before_m':>16s} "
             f"{obj + '_after_m':>15s} {'change':>8s}"]
    for pt in result.pipelines:
        for g in result.logs:
            b, a = pt.before[g.index][obj], pt.after[g.index][obj]
            lines.append(f"{pt.pipeline:12s} {g.name[:28]:28s} {g.role:9s} {_m(b):>16s} "
                         f"{_m(a):>15s} {_change(b, a).strip(' ()'):>8s}")
        for role in ("train", "validate"):
            if result.role(role):
                b, a = result.total(pt, "before", role), result.total(pt, "after", role)
                what = f"{result.aggregate} ({role})"
                lines.append(f"{pt.pipeline:12s} {what:28s} {'':9s} {_m(b):>16s} {_m(a):>15s} "
                             f"{_change(b, a).strip(' ()'):>8s}")
    lines.append("")
    for pt in result.pipelines:
        for k in pt.tuned:
            unit = next((d["unit"] for d in pt.dims if d["key"] == k), "")
            lines.append(f"{pt.pipeline}.{k}: {_show(pt.start[k])} -> {_show(pt.tuned[k])}"
                         f"{' ' + unit if unit else ''}")
        lines.append(f"{pt.pipeline}: {pt.evaluations} of {pt.budget} evaluations ({pt.stop})")
    for g in result.logs:
        if g.reference is not None:
            lines.append(f"{g.name}: against {reference_line(g)}")
    return "\n".join(lines)
