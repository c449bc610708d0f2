"""Re-run stored logs and check their metrics against a baseline (``tcpest regress``).

A baseline records the **settings** it was made with: warm-up, pipelines, the SHA-256 of the
boom file and of the params file (the shipped default boom and the default parameters have
hashes too), and how the logs are read (stated units, time window). Those settings are the defaults of a check; an option given explicitly that
differs from them is an error naming both (exit 2), because metrics made with other settings
are not comparable. ``--update-baseline`` writes the settings it used and refuses to leave a
baseline whose entries were made with different settings (it may replace all entries at once).
The numbers (tolerances, the check of each metric) are :mod:`tcpest.evaluate.regress`.
"""
from __future__ import annotations

import datetime as _dt
import hashlib
import json
from dataclasses import asdict, dataclass
from importlib import resources
from pathlib import Path

from tcpest import __version__
from tcpest.boom import DEFAULT_BOOM_NAME, load_boom
from tcpest.errors import InputError, UsageError
from tcpest.estimate.params import load_params
from tcpest.estimate.pipelines import DEFAULT_PIPELINES
from tcpest.evaluate.compare import flat_metrics
from tcpest.evaluate.regress import (BASELINE_FORMAT, baseline_entry_problem, check_entries,
                                     compare_to_baseline, is_baseline, load_baseline,
                                     load_tolerances, sha256_file)
from tcpest.io import read_log
from tcpest.io.atomic import write_text_atomic
from tcpest.io.reference import read_reference, reference_path
from tcpest.jsonsafe import json_safe
from tcpest.runner import run_pipelines
from tcpest.workflows.batch import error_text
from tcpest.workflows.executor import run_tasks

DEFAULT_WARMUP = 20.0


@dataclass(frozen=True)
class Settings:
    """What a baseline's metrics depend on besides the logs."""

    warmup: float
    pipelines: tuple[str, ...]
    boom: str | None  # boom file as given (None: the shipped default boom)
    boom_sha256: str | None
    params: str | None  # params file (None: the defaults)
    params_sha256: str | None
    read: dict | None = None  # how the logs are read: units, time window (None: not stated)

    def as_json(self) -> dict:
        d = asdict(self)
        d["pipelines"] = list(self.pipelines)
        return d


def default_boom_sha256() -> str:
    """SHA-256 of the shipped default boom file (a baseline made with it records this)."""
    data = resources.files("tcpest.data").joinpath(DEFAULT_BOOM_NAME).read_bytes()
    return hashlib.sha256(data).hexdigest()


def _file_setting(path: str | None) -> tuple[str | None, str | None]:
    return (None, None) if path is None else (str(path), sha256_file(path))


def baseline_settings(doc: dict) -> dict:
    """The settings a baseline records; a baseline written before settings were kept records
    only its warm-up and pipelines ({} for none)."""
    s = doc.get("settings")
    if isinstance(s, dict):
        return s
    return {k: doc[k] for k in ("warmup", "pipelines") if k in doc}


def _differs(bpath, option: str, given: str, base: str) -> UsageError:
    return UsageError(f"{bpath}: {option} {given} differs from the baseline's {base}; a check uses "
                      f"the settings the baseline was made with: drop {option} (or pass the "
                      "baseline's value), or write a new baseline file with --update-baseline")


def _resolve_file(bpath, option: str, given: str | None, base: dict, key: str,
                  default_sha: str | None, update: bool) -> tuple[str | None, str | None]:
    """(path, sha256) of the boom or params file a check uses."""
    g_path, g_sha = _file_setting(given)
    if given is None:
        g_sha = default_sha
    if f"{key}_sha256" not in base:
        return g_path, g_sha  # an old baseline: nothing recorded
    b_sha, b_path = base.get(f"{key}_sha256"), base.get(key)
    if given is not None:
        if g_sha != b_sha and not update:
            raise _differs(bpath, option, f"{given} (sha256 {str(g_sha)[:12]})",
                           f"{b_path or 'default'} (sha256 {str(b_sha)[:12]})")
        return g_path, g_sha
    if b_sha == default_sha or update:
        return None, default_sha
    if b_path and Path(b_path).is_file() and sha256_file(b_path) == b_sha:
        return b_path, b_sha  # the baseline's own file, unchanged
    raise UsageError(f"{bpath}: the baseline was made with {option} {b_path} (sha256 "
                     f"{str(b_sha)[:12]}); pass that file with {option}")


#: the read options that change a log's numbers (the sensor check does not)
READ_SETTINGS = ("accel_units", "gyro_units", "start", "end")


def _resolve_read(bpath, base: dict, read: dict | None, update: bool) -> dict:
    """The read options of a check: those given, the baseline's for those not given."""
    given = {k: v for k, v in (read or {}).items() if k in READ_SETTINGS and v is not None}
    b_read = base.get("read") if isinstance(base.get("read"), dict) else {}
    if not update:
        for k, v in given.items():
            if k in b_read and b_read[k] is not None and str(b_read[k]) != str(v):
                raise _differs(bpath, f"--{k.replace('_', '-')}", str(v), str(b_read[k]))
    if update:
        return given
    return {**{k: v for k, v in b_read.items() if k in READ_SETTINGS and v is not None}, **given}


def resolve_settings(bpath, base: dict, *, warmup=None, pipelines=None, boom=None, params=None,
                     update: bool = False, read: dict | None = None) -> Settings:
    """The settings of a check: the baseline's, with the options given; a given option that
    differs from the baseline is a UsageError naming both (not with ``update``)."""
    b_warm, b_pipes = base.get("warmup"), base.get("pipelines")
    if warmup is not None and b_warm is not None and float(warmup) != float(b_warm) and not update:
        raise _differs(bpath, "--warmup", f"{float(warmup):g} s", f"{float(b_warm):g} s")
    if pipelines is not None and b_pipes is not None and list(pipelines) != list(b_pipes) and not update:
        raise _differs(bpath, "--pipelines", ",".join(pipelines), ",".join(b_pipes))
    warm = float(warmup if warmup is not None else b_warm if b_warm is not None else DEFAULT_WARMUP)
    pipes = tuple(pipelines if pipelines is not None else b_pipes or DEFAULT_PIPELINES)
    boom_path, boom_sha = _resolve_file(bpath, "--boom", boom, base, "boom", default_boom_sha256(),
                                        update)
    params_path, params_sha = _resolve_file(bpath, "--params", params, base, "params", None, update)
    return Settings(warm, pipes, boom_path, boom_sha, params_path, params_sha,
                    _resolve_read(bpath, base, read, update))


def _check_no_mixing(bpath, baseline: dict | None, settings: Settings, keys) -> None:
    """--update-baseline may not leave entries made with other settings beside the new ones."""
    if not baseline:
        return
    old = baseline_settings(baseline)
    kept = [k for k in baseline["logs"] if k not in keys]
    if not kept:
        return
    mine = settings.as_json()
    for name in ("warmup", "pipelines", "boom_sha256", "params_sha256", "read"):
        if name in old and old[name] != mine[name] and not (
                name == "warmup" and float(old[name]) == float(mine[name])):
            raise UsageError(f"{bpath}: --update-baseline would mix settings: the entries of "
                             f"{', '.join(kept[:3])}{' ...' if len(kept) > 3 else ''} were made "
                             f"with {name} = {old[name]}, these with {mine[name]}; re-run those "
                             "logs too, or write a new baseline file")


def measure_log(task: dict) -> dict:
    """Worker: run the pipelines on one log; {"metrics", "kind", "sha256", "notes"} or
    {"error": message} (a log that cannot be processed) or {"usage_error": message}."""
    path = task["log"]
    try:
        boom = load_boom(task["boom"])
        ref_path = task.get("reference")
        reference = read_reference(ref_path, boom) if ref_path and Path(ref_path).is_file() else None
        log = read_log(path, boom, **task.get("read", {}))
        run = run_pipelines(log, boom, task["pipelines"], load_params(task["params"]),
                            warmup=task["warmup"], reference=reference, **task.get("align", {}))
    except UsageError as exc:  # e.g. --warmup not shorter than the log: the caller's mistake
        return {"usage_error": str(exc)}
    except Exception as exc:  # noqa: BLE001 - one failing log is a processing error, not a crash
        return {"error": error_text(exc)}
    flat = flat_metrics(run.metrics)
    kind = "reference" if (run.metrics or {}).get("reference") else "truth"
    if not flat:
        flat, kind = dict(run.signal or {}), "field"
    if not flat:  # never baselined: an empty entry would make every later check vacuous
        return {"error": str(InputError(
            f"{path}: no metric could be computed (no finite TCP height after the "
            f"{task['warmup']:g} s warm-up); check the log and --warmup"))}
    out = {"metrics": flat, "kind": kind, "sha256": sha256_file(path), "notes": list(run.notes)}
    if reference is not None:
        out["reference"] = {"file": reference.source, "sha256": reference.sha256,
                            "time_offset_s": run.alignment.offset_s,
                            "method": run.alignment.method}
    elif ref_path:
        out["reference_note"] = f"no reference file {ref_path}: checked without a reference"
    return out


def log_key(path) -> str:
    """Baseline key of a log: its file name (so a baseline works from any checkout)."""
    return Path(path).name


def regress(logs, baseline_path, *, boom=None, params=None, pipelines=None, warmup=None,
            tolerances=None, update=False, read: dict | None = None, jobs: int = 1,
            progress=None, reference: str | None = None, align: dict | None = None,
            executor=None) -> dict:
    """Re-run and check every log; returns the JSON summary (``exit_code`` 0, 1 or 3).

    ``boom``/``params``: file paths (None: the baseline's, else the defaults); ``pipelines``,
    ``warmup``: None for the baseline's. With ``update`` a new baseline is written (atomically)
    from the current metrics, keeping the entries of logs not re-run here; the check against an
    existing baseline is still reported. ``reference``: None, "" (each log's
    ``<stem>.ref.csv`` beside it), a folder of them, or (one log) a file; ``align``: the
    time_offset / max_offset keywords of :func:`tcpest.runner.run_pipelines`. An entry made
    against a reference records the reference file's SHA-256; a changed file is a warning.
    ``executor``: a Dask cluster (:func:`tcpest.workflows.distributed.connect`) instead of the
    local pool.
    """
    rules = load_tolerances(tolerances)
    keys = [log_key(p) for p in logs]
    dup = {k for k in keys if keys.count(k) > 1}
    if dup:
        raise UsageError(f"logs with the same file name cannot share a baseline: {', '.join(sorted(dup))}")
    bpath = Path(baseline_path)
    baseline = load_baseline(bpath) if (bpath.exists() or not update) else None
    settings = resolve_settings(bpath, baseline_settings(baseline or {}), warmup=warmup,
                                pipelines=pipelines, boom=boom, params=params, update=update,
                                read=read)
    damaged = _check_baseline(bpath, baseline, keys, update)
    if update:
        _check_no_mixing(bpath, baseline, settings, keys)
    read_kw = {**dict(read or {}), **(settings.read or {})}
    tasks = [{"log": str(p), "boom": settings.boom, "params": settings.params,
              "pipelines": list(settings.pipelines), "warmup": settings.warmup,
              "read": read_kw, "align": dict(align or {}),
              "reference": None if reference is None else str(reference_path(p, reference))}
             for p in logs]
    measured = run_tasks(measure_log, tasks, jobs=jobs, progress=progress,
                         on_lost=lambda task, exc: {"error": f"worker lost: {error_text(exc)}"},
                         executor=executor, paths=("log", "boom", "params", "reference"))
    usage = next((m["usage_error"] for m in measured if "usage_error" in m), None)
    if usage:
        raise UsageError(usage)
    results, new_entries = [], {}
    for path, key, m in zip(logs, keys, measured):
        entry = _check_log(path, key, m, baseline, damaged, rules)
        if "error" not in m:
            new_entries[key] = {"sha256": m["sha256"], "kind": m["kind"], "metrics": m["metrics"]}
            if m.get("reference"):
                new_entries[key]["reference"] = m["reference"]
        results.append(entry)
    return _summary(bpath, baseline, settings, rules, results, new_entries, update)


def _check_baseline(bpath, baseline, keys, update) -> dict:
    """Validate the entries a run uses; the damaged entries of logs re-run with ``update``."""
    if baseline is None:
        return {}
    if not update:
        missing = [k for k in keys if k not in baseline["logs"]]
        if missing:
            raise UsageError(f"{bpath}: no baseline for {', '.join(missing)}; add it with --update-baseline")
        check_entries(bpath, baseline["logs"], baseline["logs"])
        return {}
    check_entries(bpath, baseline["logs"], [k for k in baseline["logs"] if k not in keys])
    damaged = {k: baseline_entry_problem(baseline["logs"][k]) for k in keys if k in baseline["logs"]}
    return {k: v for k, v in damaged.items() if v}


def _check_log(path, key, m: dict, baseline, damaged: dict, rules) -> dict:
    entry = {"log": str(path), "key": key, "status": "ok", "error": None, "rows": []}
    if "error" in m:
        entry.update(status="error", error=m["error"])
        return entry
    entry["kind"] = m["kind"]
    if m.get("reference"):
        entry["reference"] = m["reference"]
    if m.get("reference_note"):
        entry["reference_note"] = entry["warning"] = m["reference_note"]
    old = (baseline or {}).get("logs", {}).get(key)
    if key in damaged:
        entry.update(status="new", damaged=f"its baseline entry {damaged[key]}")
    elif old is not None:
        if old.get("sha256") and old["sha256"] != m["sha256"]:
            entry["warning"] = ((entry.get("warning", "") + "; ") if entry.get("warning") else "") \
                + "the log file differs from the one the baseline was made from"
        old_ref = (old.get("reference") or {}).get("sha256")
        if old_ref and old_ref != (m.get("reference") or {}).get("sha256"):
            entry["warning"] = ((entry.get("warning", "") + "; ") if entry.get("warning") else "") \
                + "the reference file differs from the one the baseline was made with (or is missing)"
        entry["rows"] = compare_to_baseline(old["metrics"], m["metrics"], rules)
        if not any(r["status"] != "new" for r in entry["rows"]) or \
                any(r["status"] in ("regression", "missing") for r in entry["rows"]):
            entry["status"] = "regression"  # (nothing compared is never a pass)
    else:
        entry["status"] = "new"
    return entry


def _summary(bpath, baseline, settings: Settings, rules, results, new_entries, update) -> dict:
    errors = any(e["status"] == "error" for e in results)
    regressions = any(e["status"] == "regression" for e in results)
    summary = {
        "format": "tcpest-regress-summary", "version": 1, "baseline": str(bpath),
        "date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "tcpest_version": __version__, "pipelines": list(settings.pipelines),
        "warmup": settings.warmup, "settings": settings.as_json(),
        "tolerances": [{"match": p, "abs": t.abs, "rel": t.rel} for p, t in rules],
        "logs": results, "updated_baseline": False,
    }
    if update and not errors:
        logs_out = dict((baseline or {}).get("logs", {}))
        logs_out.update(new_entries)
        doc = {"format": BASELINE_FORMAT, "version": 2, "created": summary["date"],
               "tcpest_version": __version__, "settings": settings.as_json(),
               "pipelines": list(settings.pipelines), "warmup": settings.warmup,
               "boom": settings.boom or f"<default boom {DEFAULT_BOOM_NAME}>", "logs": logs_out}
        write_text_atomic(bpath, json.dumps(json_safe(doc), indent=1) + "\n", force=True,
                          ours=is_baseline)
        summary["updated_baseline"] = True
    summary["exit_code"] = 1 if errors else (3 if regressions and not update else 0)
    summary["status"] = {0: "ok", 1: "error", 3: "regression"}[summary["exit_code"]]
    return json_safe(summary)
