"""Side-by-side comparison of the metrics of two or more runs (``tcpest compare``).

Metrics are compared as flat ``"<pipeline>.<quantity>.<statistic>"`` keys (e.g.
``observer.y_tcp.rmse``). Runs without ground truth are compared on :func:`field_metrics`.
Differences and ratios are taken against the first run.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from tcpest.jsonsafe import json_safe
from tcpest.errors import InputError, UsageError

#: Field metrics of a run without truth (per pipeline, TCP height in m, after the warm-up).
FIELD_STATS = ("mean", "std", "p2p", "rms_diff_ref")
FIELD_REFERENCE = ("ekf_rts", "ekf", "cf3", "cf", "observer", "accel_lp", "accel")


def load_run_folder(run_dir, need_estimates: bool = True) -> dict:
    """Read a run folder like :func:`tcpest.runner.load_run`, checked for damage.

    Returns {"estimates": DataFrame | None, "metrics": dict | None, "run": dict}. estimates.csv
    must hold exactly the sample count recorded in run.json (``log.n_samples``) and end with a
    newline; otherwise the folder is damaged (e.g. a copy cut short) and an InputError says so.
    Without ``need_estimates`` a folder with metrics.json but no estimates.csv (the committed
    example reports) loads metrics-only, with ``estimates`` None.
    """
    import json

    import pandas as pd
    d = Path(run_dir)
    est_file, run_file, met_file = d / "estimates.csv", d / "run.json", d / "metrics.json"
    if not est_file.is_file():
        if need_estimates or not met_file.is_file():
            raise UsageError(f"{d}: not a run folder (no estimates.csv); create one with tcpest run")
    elif not run_file.is_file():
        raise InputError(f"{d}: damaged run folder (estimates.csv without run.json); "
                         "rerun `tcpest run` with --force")
    try:
        run = json.loads(run_file.read_text()) if run_file.is_file() else {}
        metrics = json.loads(met_file.read_text()) if met_file.is_file() else None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"{d}: damaged run folder ({exc}); rerun `tcpest run` with --force") from None
    est = None
    if est_file.is_file():
        try:
            est = pd.read_csv(est_file)
        except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
            raise InputError(f"{d}: damaged run folder (estimates.csv: {str(exc).strip()}); "
                             "rerun `tcpest run` with --force") from None
        _check_estimates(d, est_file, est, run)
    return {"estimates": est, "metrics": metrics, "run": run}


def _check_estimates(d: Path, est_file: Path, est, run: dict) -> None:
    """estimates.csv complete: ends with a newline, has a t column, one row per logged sample."""
    with open(est_file, "rb") as fh:
        fh.seek(0, 2)
        size = fh.tell()
        fh.seek(max(0, size - 1))
        last = fh.read(1)
    if size == 0 or last not in (b"\n", b"\r"):
        raise InputError(f"{d}: damaged run folder (estimates.csv ends mid-line, the file was cut "
                         "short); rerun `tcpest run` with --force")
    if "t" not in est.columns:
        raise InputError(f"{d}: damaged run folder (estimates.csv has no t column); "
                         "rerun `tcpest run` with --force")
    log = run.get("log") if isinstance(run.get("log"), dict) else {}
    n = log.get("n_samples")
    if isinstance(n, (int, float)) and not isinstance(n, bool) and len(est) != int(n):
        raise InputError(f"{d}: damaged run folder (estimates.csv has {len(est)} rows, run.json "
                         f"records {int(n)} samples); rerun `tcpest run` with --force")
    from tcpest.runner import check_estimates_frame  # columns of run.json's pipelines, numbers
    check_estimates_frame(d, est, run)


def flat_metrics(metrics: dict | None) -> dict[str, float]:
    """``metrics.json["pipelines"]`` flattened to ``{"P.quantity.stat": value}`` (numbers only)."""
    out: dict[str, float] = {}

    def walk(d, prefix):
        for k, v in d.items():
            key = f"{prefix}.{k}" if prefix else str(k)
            if isinstance(v, dict):
                walk(v, key)
            elif isinstance(v, (int, float)) and not isinstance(v, bool):
                out[key] = float(v)

    if metrics and isinstance(metrics.get("pipelines"), dict):
        walk(metrics["pipelines"], "")
    return out


def field_metrics(t: np.ndarray, heights: dict[str, np.ndarray], warmup: float) -> dict[str, float]:
    """Metrics of a run without truth: per pipeline mean, std and peak-to-peak of y_T and the rms
    difference to the reference pipeline (the first of FIELD_REFERENCE present), in m."""
    t = np.asarray(t, float)
    after = t >= t[0] + warmup if t.size else np.zeros(0, bool)
    ref = next((p for p in FIELD_REFERENCE if p in heights), None)
    out = {}
    for p, y in heights.items():
        y = np.asarray(y, float)[after]
        y = y[np.isfinite(y)]
        if not y.size:
            continue
        out[f"{p}.y_tcp.mean"] = float(y.mean())
        out[f"{p}.y_tcp.std"] = float(y.std())
        out[f"{p}.y_tcp.p2p"] = float(y.max() - y.min())
        if ref is not None and p != ref:
            d = (np.asarray(heights[p], float) - np.asarray(heights[ref], float))[after]
            d = d[np.isfinite(d)]
            out[f"{p}.y_tcp.rms_diff_ref"] = float(np.sqrt(np.mean(d ** 2))) if d.size else math.nan
    return out


def run_metrics(loaded: dict) -> tuple[dict[str, float], str]:
    """Flat metrics of a loaded run folder (truth metrics, else field metrics) and their kind."""
    flat = flat_metrics(loaded.get("metrics"))
    if flat:
        return flat, "truth"
    est = loaded.get("estimates")
    if est is None:
        raise UsageError("a run folder without estimates.csv has no truth metrics to compare "
                         "(metrics.json holds none); rerun `tcpest run` on its log")
    heights = {c[len("y_tcp_"):]: est[c].to_numpy(float) for c in est.columns if c.startswith("y_tcp_")}
    warm = float((loaded.get("run") or {}).get("warmup", 20.0) or 0.0)
    return field_metrics(est["t"].to_numpy(float), heights, warm), "field"


def run_errors(loaded: dict) -> dict[str, np.ndarray]:
    """Per pipeline the TCP height error after the warm-up (empty without truth)."""
    est = loaded.get("estimates")
    if est is None or "true_y_tcp" not in est.columns:
        return {}
    t = est["t"].to_numpy(float)
    warm = float((loaded.get("run") or {}).get("warmup", 20.0) or 0.0)
    after = t >= t[0] + warm
    truth = est["true_y_tcp"].to_numpy(float)
    return {c[len("y_tcp_"):]: (est[c].to_numpy(float) - truth)[after]
            for c in est.columns if c.startswith("y_tcp_")}


def _labels(dirs) -> list[str]:
    names = [Path(d).resolve().name or str(d) for d in dirs]
    out = []
    for i, n in enumerate(names):
        out.append(n if names.count(n) == 1 else f"{n}#{i + 1}")
    return out


def compare_runs(run_dirs: list, loaded: list[dict] | None = None) -> dict:
    """Comparison of runs: {"runs", "kinds", "metrics": {key: [v per run]}, "diff", "ratio"}.

    ``diff[key][i] = v_i - v_0`` and ``ratio[key][i] = v_i / v_0`` (None where undefined).
    """
    if len(run_dirs) < 2:
        raise UsageError("compare needs at least two run folders")
    if loaded is None:
        loaded = [load_run_folder(d, need_estimates=False) for d in run_dirs]
    flats, kinds = [], []
    for d, r in zip(run_dirs, loaded):
        try:
            f, k = run_metrics(r)
        except UsageError as exc:
            raise UsageError(f"{d}: {exc}") from None
        flats.append(f)
        kinds.append(k)
    labels = _labels(run_dirs)
    metrics_only = [lab for lab, r in zip(labels, loaded) if r.get("estimates") is None]
    notes = []
    if metrics_only:
        notes.append(f"{', '.join(metrics_only)}: no estimates.csv (metrics only, e.g. a committed "
                     "example report), so not in the error box plot")
    keys = []
    for f in flats:
        keys += [k for k in f if k not in keys]
    metrics = {k: [f.get(k) for f in flats] for k in keys}
    diff, ratio = {}, {}
    for k, vals in metrics.items():
        v0 = vals[0]
        diff[k] = [None if (v is None or v0 is None) else v - v0 for v in vals]
        ratio[k] = [None if (v is None or v0 is None or v0 == 0) else v / v0 for v in vals]
    return {"runs": labels, "paths": [str(d) for d in run_dirs], "kinds": list(kinds),
            "metrics": metrics, "diff": diff, "ratio": ratio, "metrics_only": metrics_only,
            "notes": notes}


def _f(v, fmt="{:.4g}"):
    return "–" if v is None or (isinstance(v, float) and not math.isfinite(v)) else fmt.format(v)


def table_rows(cmp: dict) -> tuple[list[str], list[list[str]]]:
    """Header and rows: metric, value per run, then diff and ratio of each later run to the first."""
    runs = cmp["runs"]
    head = ["metric"] + runs + [f"{r} - {runs[0]}" for r in runs[1:]] + [f"{r} / {runs[0]}" for r in runs[1:]]
    rows = []
    for k, vals in cmp["metrics"].items():
        rows.append([k] + [_f(v) for v in vals] + [_f(d, "{:+.3g}") for d in cmp["diff"][k][1:]]
                    + [_f(r, "{:.3f}") for r in cmp["ratio"][k][1:]])
    return head, rows


def to_text(cmp: dict) -> str:
    """Plain-text side-by-side table."""
    head, rows = table_rows(cmp)
    widths = [max(len(str(x)) for x in col) for col in zip(head, *rows)]
    line = lambda r: "  ".join(str(x).ljust(w) if i == 0 else str(x).rjust(w) for i, (x, w) in enumerate(zip(r, widths)))
    kinds = ", ".join(f"{r}: {k}" for r, k in zip(cmp["runs"], cmp["kinds"]))
    out = [f"runs ({kinds} metrics; diff and ratio against {cmp['runs'][0]})", line(head),
           line(["-" * w for w in widths])]
    out += [line(r) for r in rows]
    out += [f"note: {n}" for n in cmp.get("notes", [])]
    return "\n".join(out) + "\n"


def to_json(cmp: dict) -> str:
    """JSON text of a comparison (NaN/inf as null)."""
    return json.dumps(json_safe(cmp), indent=2, allow_nan=False, default=str) + "\n"


def boxplot_png(run_dirs, loaded, labels) -> bytes | None:
    """Box plot of the TCP height errors of all runs, one panel per pipeline (None without truth)."""
    groups: dict[str, dict[str, np.ndarray]] = {}
    for lab, r in zip(labels, loaded):
        for p, e in run_errors(r).items():
            groups.setdefault(p, {})[lab] = e
    if not groups:
        return None
    from tcpest.report import figures as F
    fig = F.per_pipeline_boxes(groups, "TCP height error in m",
                               "TCP height error per pipeline and run (after the warm-up)")
    return F.to_png(fig)


def to_html(cmp: dict, box_png: bytes | None) -> str:
    """A self-contained HTML page: table with diffs/ratios and the error box plot."""
    from tcpest.report.document import Document, Figure, Table
    from tcpest.report.html import render_html
    doc = Document(title="tcpest compare: " + " vs ".join(cmp["runs"]),
                   subtitle=f"differences and ratios against {cmp['runs'][0]}")
    s = doc.section("runs", "Runs")
    s.add(Table(["run", "folder", "metrics"], [[r, p, k] for r, p, k in zip(cmp["runs"], cmp["paths"], cmp["kinds"])]))
    s = doc.section("errors", "Error distributions")
    if box_png:
        s.add(Figure("fig-compare-box", "TCP height error per pipeline and run", box_png))
    elif len(cmp.get("metrics_only", [])) == len(cmp["runs"]):
        s.add("No run folder holds estimates.csv (metrics only), so there is no error box plot.")
    else:
        s.add("No run has ground truth, so there are no errors to plot.")
    for n in cmp.get("notes", []):
        s.add(f"Note: {n}.")
    head, rows = table_rows(cmp)
    doc.section("metrics", "Metrics side by side").add(Table(head, rows))
    return render_html(doc)
