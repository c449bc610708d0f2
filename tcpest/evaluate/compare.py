"""Comparison of the metrics of two or more runs, as data (``tcpest compare``).

Metrics are compared as flat ``"<pipeline>.<quantity>.<statistic>"`` keys (e.g.
``observer.y_tcp.rmse``). A run has one of two kinds of statistics:

- **error statistics** (``kind`` "truth", or "reference" when the errors were taken against a
  separate reference instrument): rmse, mae, max_abs, ..., std of the *error*;
- **signal statistics** (``kind`` "field", a run without truth or reference): of the estimated
  *height* itself, under their own names ``signal_mean``, ``signal_std``, ``signal_p2p``, and
  ``rms_diff_ref`` (rms difference to the reference pipeline), see :func:`field_metrics`.

The two are never paired: differences and ratios against the first run are taken only between
runs whose statistics are of the same class. Every statistic uses the run's warm-up window.
Runs are ranked (the best value of a pipeline marked) only against runs of the same log and the
same reference file (their SHA-256s, ``RunRecord.group``): an error on another recording is
no measure of the same thing. Numbers only: the caller loads the run folders
(:func:`tcpest.runfolder.load_run_folder`, one :class:`~tcpest.runfolder.RunRecord` each) and
renders pages.
"""
from __future__ import annotations

import fnmatch
import json
import math
from pathlib import Path

import numpy as np

from tcpest.errors import UsageError
from tcpest.estimate.pipelines import PIPELINES
from tcpest.evaluate.metrics import warmup_mask
from tcpest.evaluate.reference_view import reference_view
from tcpest.jsonsafe import json_safe

#: signal statistics of a run without truth (per pipeline, TCP height in m, after the warm-up)
FIELD_STATS = ("signal_mean", "signal_std", "signal_p2p", "rms_diff_ref")
#: the pipelines rms_diff_ref is taken against, most trusted first (``Pipeline.reference_rank``)
FIELD_REFERENCE = tuple(sorted((n for n, p in PIPELINES.items() if p.reference_rank),
                               key=lambda n: PIPELINES[n].reference_rank))
#: the statistics of the short summary (error statistics), and of field runs
SUMMARY_STATS = ("rmse", "dyn_rmse", "max_abs")
FIELD_SUMMARY_STATS = ("signal_mean", "signal_std", "signal_p2p")
#: statistics that count samples or cycles (printed as integers)
COUNT_STATS = ("n", "n_missing", "dyn_n", "dyn_n_missing", "n_cycles")
ERROR_KINDS = ("truth", "reference")


def flat_statistics(pipelines: dict | None) -> dict[str, float]:
    """Per-pipeline statistics {P: {quantity: {stat: v}}} flattened to ``{"P.quantity.stat":
    value}`` (numbers only)."""
    out: dict[str, float] = {}

    def walk(d, prefix):
        for k, v in d.items():
            key = f"{prefix}.{k}" if prefix else str(k)
            if isinstance(v, dict):
                walk(v, key)
            elif isinstance(v, (int, float)) and not isinstance(v, bool):
                out[key] = float(v)

    walk(pipelines or {}, "")
    return out


def flat_metrics(metrics: dict | None) -> dict[str, float]:
    """``metrics.json["pipelines"]`` of a metrics dict flattened (:func:`flat_statistics`)."""
    return flat_statistics((metrics or {}).get("pipelines"))


def reference_pipeline(names) -> str | None:
    """The pipeline the others are compared with without truth: the first of FIELD_REFERENCE
    among ``names`` (None when none is)."""
    return next((p for p in FIELD_REFERENCE if p in names), None)


def field_metrics(t: np.ndarray, heights: dict[str, np.ndarray], warmup: float) -> dict[str, float]:
    """Signal statistics of a run without truth, after the warm-up: per pipeline the mean, std
    and peak-to-peak of the estimated height y_T (``P.y_tcp.signal_mean`` ...) and the rms
    difference to the reference pipeline (the first of FIELD_REFERENCE present,
    ``P.y_tcp.rms_diff_ref``), in m."""
    after, ref = warmup_mask(t, warmup), reference_pipeline(heights)
    out = {}
    for p, y in heights.items():
        y = np.asarray(y, float)[after]
        y = y[np.isfinite(y)]
        if not y.size:
            continue
        out[f"{p}.y_tcp.signal_mean"] = float(y.mean())
        out[f"{p}.y_tcp.signal_std"] = float(y.std())
        out[f"{p}.y_tcp.signal_p2p"] = float(y.max() - y.min())
        if ref is not None and p != ref:
            d = (np.asarray(heights[p], float) - np.asarray(heights[ref], float))[after]
            d = d[np.isfinite(d)]
            out[f"{p}.y_tcp.rms_diff_ref"] = float(np.sqrt(np.mean(d ** 2))) if d.size else math.nan
    return out


def run_metrics(run) -> tuple[dict[str, float], str]:
    """Flat metrics of a loaded run folder (:class:`tcpest.runfolder.RunRecord`) and their
    kind: error statistics ("truth", or "reference" when metrics.json says the errors are
    against a reference), else signal statistics ("field")."""
    flat = flat_statistics(run.metrics.pipelines) if run.metrics is not None else {}
    if flat:
        return flat, run.metrics.kind
    if run.estimates is None:
        raise UsageError("a run folder without estimates.csv has no truth metrics to compare "
                         "(metrics.json holds none); rerun `tcpest run` on its log")
    return field_metrics(run.estimates.t, run.estimates.heights(), run.warmup), "field"


def run_errors(run) -> tuple[dict[str, np.ndarray], str]:
    """Per pipeline the TCP height errors a loaded run's statistics are taken over, and a note
    when there are none although the run has error statistics: against the reference
    instrument at its sample times after the warm-up (the reference file re-read,
    :mod:`tcpest.evaluate.reference_view`), else against the truth column after the warm-up;
    ({}, "") for a run without either."""
    est = run.estimates
    if est is None:
        return {}, ""
    if run.reference is not None:
        view, note = reference_view(run)
        return (view.errors, "") if view is not None else ({}, note)
    truth = est.truth()
    if truth is None:
        return {}, ""
    after = warmup_mask(est.t, run.warmup, str(run.path))
    return {p: (y - truth)[after] for p, y in est.heights().items()}, ""


def reference_differences(run) -> tuple[dict[str, np.ndarray], str | None]:
    """Without truth: per pipeline of a loaded run the difference of its height to the
    reference pipeline (the first of FIELD_REFERENCE present) after the warm-up, and that
    pipeline's name."""
    heights = run.estimates.heights() if run.estimates is not None else {}
    ref = reference_pipeline(heights)
    if ref is None:
        return {}, None
    after = warmup_mask(run.estimates.t, run.warmup, str(run.path))
    return {p: (y - heights[ref])[after] for p, y in heights.items() if p != ref}, ref


def labels_of(dirs) -> list[str]:
    """Short, unique labels of run folders (their names; #k appended where names repeat)."""
    names = [Path(d).resolve().name or str(d) for d in dirs]
    return [n if names.count(n) == 1 else f"{n}#{i + 1}" for i, n in enumerate(names)]


def _same_class(a: str, b: str) -> bool:
    return (a in ERROR_KINDS) == (b in ERROR_KINDS)


def _groups(labels, loaded) -> tuple[list[int], list[str]]:
    """The ranking group of each run (runs of one log and reference share a number; a run
    without a recorded log SHA-256 is alone) and the notes saying which runs are not ranked."""
    keys = [r.group for r in loaded]
    index: dict = {}
    groups = [index.setdefault(k, len(index)) if k is not None else -1 - i
              for i, k in enumerate(keys)]
    notes = [f"{lab}: the run folder records no log SHA-256, so it is ranked against no other run"
             for lab, k in zip(labels, keys) if k is None]
    if len(set(groups)) > 1:
        members = {g: [lab for lab, gg in zip(labels, groups) if gg == g] for g in dict.fromkeys(groups)}
        notes.append("runs of different logs or references are not ranked against each other "
                     "(* marks the best among runs of the same log and reference): "
                     + " | ".join(", ".join(m) for m in members.values()))
    return groups, notes


def compare_runs(run_dirs: list, loaded: list) -> dict:
    """Comparison of loaded runs (RunRecords): {"runs", "paths", "kinds", "metrics": {key: [v per run]},
    "diff", "ratio", "summary", "notes"}.

    ``diff[key][i] = v_i - v_0`` and ``ratio[key][i] = v_i / v_0`` (None where undefined or
    where run i and the first run hold different kinds of statistics).
    """
    if len(run_dirs) < 2:
        raise UsageError("compare needs at least two run folders")
    flats, kinds = [], []
    for d, r in zip(run_dirs, loaded):
        try:
            f, k = run_metrics(r)
        except UsageError as exc:
            raise UsageError(f"{d}: {exc}") from None
        flats.append(f)
        kinds.append(k)
    labels = labels_of(run_dirs)
    metrics_only = [lab for lab, r in zip(labels, loaded) if r.estimates is None]
    notes = []
    if metrics_only:
        notes.append(f"{', '.join(metrics_only)}: no estimates.csv (metrics only, e.g. a committed "
                     "example report), so not in the error box plot")
    if len({k in ERROR_KINDS for k in kinds}) > 1:
        notes.append("runs with error statistics and runs with signal statistics (no truth) are "
                     "not compared with each other (different quantities)")
    groups, group_notes = _groups(labels, loaded)
    notes += group_notes
    keys = []
    for f in flats:
        keys += [k for k in f if k not in keys]
    metrics = {k: [f.get(k) for f in flats] for k in keys}
    diff, ratio = {}, {}
    for k, vals in metrics.items():
        v0 = vals[0]
        paired = [_same_class(kinds[0], kd) for kd in kinds]
        diff[k] = [None if (v is None or v0 is None or not ok) else v - v0
                   for v, ok in zip(vals, paired)]
        ratio[k] = [None if (v is None or v0 is None or v0 == 0 or not ok) else v / v0
                    for v, ok in zip(vals, paired)]
    out = {"runs": labels, "paths": [str(d) for d in run_dirs], "kinds": list(kinds),
           "groups": groups, "warmup_s": [r.warmup for r in loaded],
           "metrics": metrics, "diff": diff, "ratio": ratio, "metrics_only": metrics_only,
           "notes": notes}
    out["summary"] = summary(out)
    return out


def summary(cmp: dict) -> dict:
    """The short table: per pipeline and run the key statistics, the best value per pipeline
    and statistic marked among the runs of the same log and reference (lowest error; for
    signal statistics nothing is "best")."""
    rows = []
    pipes = list(dict.fromkeys(k.split(".", 1)[0] for k in cmp["metrics"]))
    groups = cmp.get("groups") or [0] * len(cmp["runs"])
    for p in pipes:
        for i, (run, kind) in enumerate(zip(cmp["runs"], cmp["kinds"])):
            stats = SUMMARY_STATS if kind in ERROR_KINDS else FIELD_SUMMARY_STATS
            vals = {s: cmp["metrics"].get(f"{p}.y_tcp.{s}", [None] * len(cmp["runs"]))[i]
                    for s in stats}
            if all(v is None for v in vals.values()):
                continue
            rows.append({"pipeline": p, "run": run, "kind": kind, "group": groups[i], **vals,
                         "best": {}})
    for p in pipes:
        for g in dict.fromkeys(groups):
            for s in SUMMARY_STATS:
                cand = [r for r in rows if r["pipeline"] == p and r["group"] == g
                        and r["kind"] in ERROR_KINDS and r.get(s) is not None and math.isfinite(r[s])]
                if len(cand) > 1:
                    best = min(abs(r[s]) for r in cand)
                    for r in cand:
                        r["best"][s] = abs(r[s]) == best
    return {"stats": list(SUMMARY_STATS), "field_stats": list(FIELD_SUMMARY_STATS), "units": "m",
            "rows": rows}


def select(cmp: dict, pipelines=None, metrics=None) -> dict:
    """The comparison restricted to ``pipelines`` (names) and ``metrics`` (globs on the flat key,
    e.g. ``*.rmse`` or ``observer.theta1.*``); the summary recomputed."""
    def keep(key):
        if pipelines and key.split(".", 1)[0] not in pipelines:
            return False
        return not metrics or any(fnmatch.fnmatchcase(key, g) for g in metrics)
    out = dict(cmp)
    for part in ("metrics", "diff", "ratio"):
        out[part] = {k: v for k, v in cmp[part].items() if keep(k)}
    out["summary"] = summary(out)
    return out


def _f(v, fmt="{:.4g}"):
    return "–" if v is None or (isinstance(v, float) and not math.isfinite(v)) else fmt.format(v)


def _value(key: str, v) -> str:
    if key.rsplit(".", 1)[-1] in COUNT_STATS and v is not None and math.isfinite(v):
        return f"{int(round(v))}"
    return _f(v)


def table_rows(cmp: dict) -> tuple[list[str], list[list[str]]]:
    """Header and rows: metric, value per run, then diff and ratio of each later run to the first."""
    runs = cmp["runs"]
    head = ["metric"] + runs + [f"{r} - {runs[0]}" for r in runs[1:]] + [f"{r} / {runs[0]}" for r in runs[1:]]
    rows = []
    for k, vals in cmp["metrics"].items():
        count = k.rsplit(".", 1)[-1] in COUNT_STATS
        dfmt = "{:+.0f}" if count else "{:+.3g}"
        rows.append([k] + [_value(k, v) for v in vals] + [_f(d, dfmt) for d in cmp["diff"][k][1:]]
                    + [_f(r, "{:.3f}") for r in cmp["ratio"][k][1:]])
    return head, rows


def summary_rows(cmp: dict, mark: str = "*") -> tuple[list[str], list[list[str]], list[list[bool]]]:
    """Header, rows and best flags of the short summary (values in cm, the best marked ``mark``):
    error statistics of truth and reference runs, signal statistics of field runs."""
    summ = cmp["summary"]
    err = any(r["kind"] in ERROR_KINDS for r in summ["rows"])
    fld = any(r["kind"] not in ERROR_KINDS for r in summ["rows"])
    stats = (summ["stats"] if err else []) + (summ["field_stats"] if fld else [])
    rows, best = [], []
    for r in summ["rows"]:
        best.append([bool(r["best"].get(s)) for s in stats])
        rows.append([r["pipeline"], r["run"], r["kind"]]
                    + [_f(None if r.get(s) is None else 100 * r[s], "{:.2f}") + (mark if b else "")
                       for s, b in zip(stats, best[-1])])
    return ["pipeline", "run", "kind"] + [f"{s} / cm" for s in stats], rows, best


def _align(head, rows) -> list[str]:
    widths = [max(len(str(x)) for x in col) for col in zip(head, *rows)]
    line = lambda r: "  ".join(str(x).ljust(w) if i == 0 else str(x).rjust(w)
                               for i, (x, w) in enumerate(zip(r, widths)))
    return [line(head), line(["-" * w for w in widths])] + [line(r) for r in rows]


def to_text(cmp: dict, full: bool = False) -> str:
    """Plain text: the summary (per pipeline and run: rmse, dyn_rmse, max_abs in cm, the best
    marked *), and with ``full`` the whole flat table with differences and ratios."""
    kinds = ", ".join(f"{r}: {k}" for r, k in zip(cmp["runs"], cmp["kinds"]))
    warm = sorted(set(cmp.get("warmup_s", [])))
    window = f"after a {warm[0]:g} s warm-up" if len(warm) == 1 else \
        "after each run's warm-up (" + ", ".join(f"{w:g} s" for w in cmp.get("warmup_s", [])) + ")"
    ranked = ("* = best per pipeline" if len(set(cmp.get("groups") or [0])) == 1 else
              "* = best per pipeline among runs of the same log and reference")
    out = [f"runs ({kinds}); TCP height statistics {window}; {ranked}"]
    out += _align(*summary_rows(cmp)[:2])
    if full:
        out += ["", f"all metrics (diff and ratio against {cmp['runs'][0]})"]
        out += _align(*table_rows(cmp))
    else:
        out.append(f"({len(cmp['metrics'])} metrics in all: --all lists them with differences "
                   "and ratios)")
    out += [f"note: {n}" for n in cmp.get("notes", [])]
    return "\n".join(out) + "\n"


def to_json(cmp: dict) -> str:
    """JSON text of a comparison (NaN/inf as null)."""
    return json.dumps(json_safe(cmp), indent=2, allow_nan=False, default=str) + "\n"


def error_groups(labels, loaded, notes: list | None = None) -> dict[str, dict[str, np.ndarray]]:
    """{pipeline: {run label: TCP height errors}} of the runs with error statistics: against
    truth after the warm-up, or against the reference at its times (:func:`run_errors`); a run
    whose errors cannot be had (its reference file is gone, ...) is left out, with a note in
    ``notes`` when given."""
    groups: dict[str, dict[str, np.ndarray]] = {}
    for lab, r in zip(labels, loaded):
        errors, note = run_errors(r)
        if note and notes is not None:
            notes.append(f"{lab}: not in the error box plot: {note}")
        for p, e in errors.items():
            groups.setdefault(p, {})[lab] = e
    return groups
