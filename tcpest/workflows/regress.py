"""Re-run stored logs and check their metrics against a baseline (``tcpest regress``).

A baseline records the **settings** it was made with (:mod:`tcpest.workflows.regress_settings`):
they are the defaults of a check. A given boom or params file (or kinematics, sensor check,
clock alignment) that differs from the baseline's is checked like a code change and stated in
the summary; a setting that changes what the statistics mean (warm-up, pipelines, time window,
units, a reference or none) is an error naming both values (exit 2). ``--update-baseline``
writes the settings it used and refuses to leave a baseline whose entries were made with
different settings (it may replace all entries at once). The numbers (tolerances, the check of
each metric) are :mod:`tcpest.evaluate.regress`.
"""
from __future__ import annotations

import datetime as _dt
import json
from pathlib import Path

from tcpest import __version__
from tcpest.boom import DEFAULT_BOOM_NAME, load_boom
from tcpest.errors import InputError, UsageError
from tcpest.estimate.elastic import ElasticBeams
from tcpest.estimate.params import load_params
from tcpest.evaluate.compare import flat_metrics
from tcpest.evaluate.regress import (BASELINE_FORMAT, baseline_entry_problem, check_entries,
                                     compare_to_baseline, is_baseline, load_baseline,
                                     load_tolerances, log_key, sha256_file)
from tcpest.io.atomic import write_text_atomic
from tcpest.io.reference import reference_path
from tcpest.jsonsafe import json_safe
from tcpest.workflows.batch import error_text
from tcpest.workflows.executor import run_tasks
from tcpest.workflows.regress_settings import (Resolved, Settings, baseline_settings,
                                               check_no_mixing, resolve_settings)
from tcpest.workflows.run_log import run_log


def measure_log(task: dict) -> dict:
    """Worker: run the pipelines on one log (:func:`run_log`, no folder); {"metrics", "kind",
    "sha256", "notes"} or {"error": message} (a log that cannot be processed) or
    {"usage_error": message}."""
    path = task["log"]
    try:
        did = run_log(path, boom=task["boom"], kinematics=task.get("kinematics") or None,
                      pipelines=task["pipelines"], params=task["params"],
                      warmup=task["warmup"], reference=task.get("reference"),
                      missing_reference="note", read=task.get("read"), align=task.get("align"))
    except UsageError as exc:  # e.g. --warmup not shorter than the log: the caller's mistake
        return {"usage_error": str(exc)}
    except Exception as exc:  # noqa: BLE001 - one failing log is a processing error, not a crash
        return {"error": error_text(exc)}
    run, reference = did.run, did.run.reference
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
    elif did.reference_note:
        out["reference_note"] = f"{did.reference_note}: checked without a reference"
    return out


def regress(logs, baseline_path, *, boom=None, params=None, pipelines=None, warmup=None,
            kinematics=None, tolerances=None, update=False, read: dict | None = None,
            jobs: int = 1, progress=None, reference: str | None = None,
            align: dict | None = None, executor=None) -> dict:
    """Re-run and check every log; returns the JSON summary (``exit_code`` 0, 1 or 3).

    Every setting left None is the baseline's (else its default): ``boom``/``params`` file
    paths, ``pipelines``, ``warmup`` (s), ``kinematics`` ("rigid"/"elastic"), ``read`` (the
    ``read_log`` keywords: accel_units, gyro_units, start, end, sensor_check), ``reference``
    (None, "" for each log's ``<stem>.ref.csv`` beside it, a folder of them, or for one log a
    file) and ``align`` (time_offset, max_offset of :func:`tcpest.runner.run_pipelines`).
    A given boom/params file, kinematics, sensor check or alignment that differs from the
    baseline's is checked against it and listed in ``changes``; see
    :mod:`tcpest.workflows.regress_settings`. With ``update`` a new baseline is written
    (atomically) from the current metrics, keeping the entries of logs not re-run here; the
    check against an existing baseline is still reported. An entry made against a reference
    records the reference file's SHA-256; a changed file is a warning. ``executor``: a Dask
    cluster (:func:`tcpest.workflows.distributed.connect`) instead of the local pool.
    """
    rules = load_tolerances(tolerances)
    keys = [log_key(p) for p in logs]
    dup = {k for k in keys if keys.count(k) > 1}
    if dup:
        raise UsageError(f"logs with the same file name cannot share a baseline: {', '.join(sorted(dup))}")
    bpath = Path(baseline_path)
    baseline = load_baseline(bpath) if (bpath.exists() or not update) else None
    given = {**dict(read or {}), **dict(align or {}), "boom": boom, "params": params,
             "pipelines": pipelines, "warmup": warmup, "kinematics": kinematics,
             "reference": reference}
    resolved = resolve_settings(bpath, None if baseline is None else baseline_settings(baseline),
                                given, update=update)
    settings = resolved.settings
    _check_usable(settings, logs, given)
    damaged = _check_baseline(bpath, baseline, keys, update)
    if update:
        check_no_mixing(bpath, baseline, settings, keys)
    tasks = [{"log": str(p), "boom": settings.boom, "params": settings.params,
              "pipelines": list(settings.pipelines), "warmup": settings.warmup,
              "kinematics": settings.kinematics,
              "read": {**settings.read, "sensor_check": settings.sensor_check},
              "align": {"time_offset": settings.time_offset, "max_offset": settings.max_offset,
                        "slew": settings.slew},
              "reference": (None if settings.reference is None else
                            str(reference_path(p, settings.reference)))}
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
    return _summary(bpath, baseline, resolved, rules, results, new_entries, update)


def _check_usable(settings: Settings, logs, given: dict) -> None:
    """Settings that cannot work together, refused before any log is run (exit 2)."""
    if settings.reference is None:
        for opt in ("time_offset", "max_offset"):
            if given.get(opt) is not None:
                raise UsageError(f"--{opt.replace('_', '-')} needs --reference (it sets how the "
                                 "reference file's clock is aligned; the baseline has none)")
    elif settings.reference and len(logs) > 1 and not Path(settings.reference).is_dir():
        raise UsageError(f"{settings.reference}: with several logs --reference names a folder of "
                         "<log stem>.ref.csv files (or, alone, the files beside the logs)")
    boom = load_boom(settings.boom)  # a bad boom or params file: exit 2 before any work
    load_params(settings.params)
    if settings.kinematics == "elastic":
        ElasticBeams.from_boom(boom)  # the elastic kinematics need EI and mass_per_length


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
    warnings = []
    if m.get("reference"):
        entry["reference"] = m["reference"]
    if m.get("reference_note"):
        entry["reference_note"] = m["reference_note"]
        warnings.append(m["reference_note"])
    old = (baseline or {}).get("logs", {}).get(key)
    if key in damaged:
        entry.update(status="new", damaged=f"its baseline entry {damaged[key]}")
    elif old is not None:
        if old.get("sha256") and old["sha256"] != m["sha256"]:
            warnings.append("the log file differs from the one the baseline was made from")
        old_ref = (old.get("reference") or {}).get("sha256")
        if old_ref and old_ref != (m.get("reference") or {}).get("sha256"):
            warnings.append("the reference file differs from the one the baseline was made with "
                            "(or is missing)")
        if old.get("kind") and old["kind"] != m["kind"]:
            warnings.append(f"the baseline entry has {old['kind']} statistics, this run "
                            f"{m['kind']} statistics")
        entry["rows"] = compare_to_baseline(old["metrics"], m["metrics"], rules)
        if not any(r["status"] != "new" for r in entry["rows"]) or \
                any(r["status"] in ("regression", "missing") for r in entry["rows"]):
            entry["status"] = "regression"  # (nothing compared is never a pass)
    else:
        entry["status"] = "new"
    if warnings:
        entry["warning"] = "; ".join(warnings)
    return entry


def _summary(bpath, baseline, resolved: Resolved, rules, results, new_entries, update) -> dict:
    settings = resolved.settings
    errors = any(e["status"] == "error" for e in results)
    regressions = any(e["status"] == "regression" for e in results)
    summary = {
        "format": "tcpest-regress-summary", "version": 1, "baseline": str(bpath),
        "date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "tcpest_version": __version__, "pipelines": list(settings.pipelines),
        "warmup": settings.warmup, "settings": settings.as_json(),
        "baseline_settings": None if baseline is None else baseline_settings(baseline),
        "changes": resolved.changes, "notes": resolved.notes,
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
