"""Run the pipelines (and reports) over many logs on a process pool (``tcpest batch``).

Layout of the output folder::

    OUT/index.ndjson        one JSON object per log (input order): status, error, run folder
                            (null when no folder was written: a log that failed to read or run), key metrics
    OUT/runs/<log stem>/    the run folder of each log (estimates.csv, metrics.json, run.json, ...)
    OUT/summary.html|.md    summary across the logs: table and box plots per pipeline
    OUT/summary_figures/    the PNGs of summary.md

A log that fails is recorded with its error and does not stop the others.
"""
from __future__ import annotations

import glob
import json
import time
import traceback
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np

from tcpest.jsonsafe import json_safe
from tcpest.errors import OutputExistsError, UsageError

LOG_SUFFIXES = (".csv", ".mcap")
SUMMARY_STATS = ("rmse", "dyn_rmse", "max_abs", "p95_abs", "bias")


def find_logs(spec: str) -> list[Path]:
    """Logs named by a folder (its *.csv and *.mcap files, recursively) or a glob pattern."""
    p = Path(spec)
    if p.is_dir():
        files = sorted(f for f in p.rglob("*") if f.is_file() and f.suffix.lower() in LOG_SUFFIXES)
    elif p.is_file():
        files = [p]
    else:
        files = sorted(Path(f) for f in glob.glob(spec, recursive=True) if Path(f).is_file())
    if not files:
        raise UsageError(f"{spec}: no log files (*.csv, *.mcap) found; pass a folder or a glob pattern")
    return files


def run_names(logs: list[Path]) -> list[str]:
    """Unique run-folder names: the log's stem, its suffix added where stems collide."""
    stems = [f.stem for f in logs]
    names = []
    for f, s in zip(logs, stems):
        n = s if stems.count(s) == 1 else f"{s}_{f.suffix.lstrip('.')}"
        while n in names:
            n += "_"
        names.append(n)
    return names


def process_log(task: dict) -> dict:
    """Worker: read one log, run the pipelines, write its run folder (and report); one record."""
    t0 = time.perf_counter()
    run_dir = f"runs/{task['name']}"
    rec = {"log": task["log"], "name": task["name"], "run_dir": None, "status": "ok", "error": None}
    try:
        from tcpest.boom import load_boom
        from tcpest.io import read_log
        from tcpest.runner import run_pipelines, write_run
        boom = load_boom(task["boom"])
        log = read_log(task["log"], boom)
        run = run_pipelines(log, boom, task["pipelines"], warmup=task["warmup"])
        out = Path(task["out"]) / run_dir
        write_run(run, out, force=task["force"])
        rec["run_dir"] = run_dir  # only once the folder exists (null for a failed log)
        rec.update(samples=int(log.n_samples), duration_s=float(log.duration), rate_hz=float(log.fs),
                   has_truth=bool(log.has_truth), gaps=len(log.meta.gaps),
                   warnings=list(log.meta.warnings), pipelines=list(run.pipelines),
                   metrics=_key_metrics(run.metrics))
        if task["report"]:
            from tcpest.report import build_report
            build_report(out, log=log, thresholds=task.get("thresholds"), force=True)
            rec["report"] = f"{run_dir}/report.html"
    except Exception as exc:  # noqa: BLE001 - recorded, the batch goes on
        rec.update(status="error", error=f"{type(exc).__name__}: {exc}",
                   traceback=traceback.format_exc(limit=4))
    rec["elapsed_s"] = round(time.perf_counter() - t0, 3)
    return rec


def _key_metrics(metrics):
    if not metrics:
        return None
    out = {}
    for p, block in (metrics.get("pipelines") or {}).items():
        y = block.get("y_tcp", {}) if isinstance(block, dict) else {}
        out[p] = {k: y.get(k) for k in SUMMARY_STATS if k in y}
    return out


def run_batch(spec: str, out: str | Path, *, jobs: int = 1, boom: str | None = None,
              pipelines=None, warmup: float = 20.0, report: bool = False, thresholds=None,
              force: bool = False, progress=None) -> list[dict]:
    """Process every log of ``spec`` into ``out``; writes index.ndjson and the summary report.

    ``progress(done)`` is called after each log. Returns the records in input order.
    """
    from tcpest.estimate.pipelines import parse_pipelines
    from tcpest.io.atomic import write_text_atomic
    logs = find_logs(spec)
    out = Path(out)
    if (out / "index.ndjson").exists() and not force:
        raise OutputExistsError(f"{out}: holds a batch already (index.ndjson); use --force to overwrite it")
    if boom is not None:
        from tcpest.boom import load_boom
        load_boom(boom)  # a bad boom file is a usage error before anything runs
    pipelines = list(pipelines) if pipelines else parse_pipelines(None)
    out.mkdir(parents=True, exist_ok=True)
    names = run_names(logs)
    tasks = [{"log": str(f), "name": n, "out": str(out), "boom": boom, "pipelines": pipelines,
              "warmup": warmup, "report": report, "thresholds": thresholds, "force": force}
             for f, n in zip(logs, names)]
    records: dict[int, dict] = {}
    if jobs <= 1 or len(tasks) == 1:
        for i, task in enumerate(tasks):
            records[i] = process_log(task)
            if progress:
                progress(len(records))
    else:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            futs = {pool.submit(process_log, task): i for i, task in enumerate(tasks)}
            for fut in as_completed(futs):
                i = futs[fut]
                try:
                    records[i] = fut.result()
                except Exception as exc:  # noqa: BLE001 - e.g. a worker killed by the OS
                    records[i] = {"log": tasks[i]["log"], "name": tasks[i]["name"], "run_dir": None,
                                  "status": "error", "error": f"{type(exc).__name__}: {exc}"}
                if progress:
                    progress(len(records))
    recs = [records[i] for i in range(len(tasks))]
    write_text_atomic(out / "index.ndjson",
                      "".join(json.dumps(json_safe(r), sort_keys=False) + "\n" for r in recs), force=True)
    write_summary(out, recs, force=True)
    return recs




def _errors_of(run_dir: Path) -> tuple[dict[str, np.ndarray], str]:
    """Per pipeline the TCP height error (or difference to the reference without truth)."""
    from tcpest.evaluate.compare import FIELD_REFERENCE, run_errors
    from tcpest.evaluate.compare import load_run_folder
    loaded = load_run_folder(run_dir)
    errs = run_errors(loaded)
    if errs:
        return errs, "error"
    est = loaded["estimates"]
    heights = {c[6:]: est[c].to_numpy(float) for c in est.columns if c.startswith("y_tcp_")}
    ref = next((p for p in FIELD_REFERENCE if p in heights), None)
    t = est["t"].to_numpy(float)
    warm = float((loaded.get("run") or {}).get("warmup", 20.0) or 0.0)
    after = t >= t[0] + warm
    return {p: (y - heights[ref])[after] for p, y in heights.items() if p != ref}, f"difference to {ref}"


def write_summary(out: Path, recs: list[dict], force: bool = True) -> dict:
    """summary.html (self-contained) and summary.md + summary_figures/ across the logs."""
    from tcpest.io.atomic import atomic_dir, write_text_atomic
    from tcpest.report import figures as F
    from tcpest.report.document import Document, Figure, Table
    from tcpest.report.html import render_html
    from tcpest.report.markdown import render_markdown

    ok = [r for r in recs if r["status"] == "ok"]
    bad = [r for r in recs if r["status"] != "ok"]
    doc = Document(title=f"tcpest batch summary: {len(recs)} logs",
                   subtitle=f"{len(ok)} processed, {len(bad)} failed")
    s = doc.section("logs", "Logs")
    s.add(Table(["log", "status", "run folder", "duration / s", "truth", "report", "error"],
                [[Path(r["log"]).name, r["status"], r.get("run_dir") or "",
                  f"{r['duration_s']:.1f}" if "duration_s" in r else "–",
                  {True: "yes", False: "no"}.get(r.get("has_truth"), "–"),
                  r.get("report", "–"), r.get("error") or ""] for r in recs],
                [["", "red" if r["status"] != "ok" else "green"] + [""] * 5 for r in recs]))
    if bad:
        s.add(f"!{len(bad)} log(s) failed; see the error column (the others were processed).")
    s = doc.section("metrics", "TCP height error per log and pipeline")
    pipes = []
    for r in ok:
        pipes += [p for p in (r.get("pipelines") or []) if p not in pipes]
    rows = []
    for r in ok:
        for p in pipes:
            m = (r.get("metrics") or {}).get(p)
            if m:
                rows.append([Path(r["log"]).name, p] + [("–" if m.get(k) is None else f"{100 * m[k]:.2f}")
                                                         for k in SUMMARY_STATS])
    if rows:
        s.add(Table(["log", "pipeline"] + [f"{k} / cm" for k in SUMMARY_STATS], rows))
    else:
        s.add("No processed log has ground truth, so there are no error statistics.")
    err_groups: dict[str, dict[str, np.ndarray]] = {}
    diff_groups: dict[str, dict[str, np.ndarray]] = {}
    refs = set()
    for r in ok:
        try:
            errs, kind = _errors_of(out / r["run_dir"])
        except Exception:  # noqa: BLE001 - a summary must not fail on one odd folder
            continue
        target = err_groups if kind == "error" else diff_groups
        if kind != "error":
            refs.add(kind)
        for p, e in errs.items():
            target.setdefault(p, {})[r["name"]] = e
    s = doc.section("boxes", "Distributions per pipeline")
    if err_groups:
        png = F.to_png(F.per_pipeline_boxes(err_groups, "TCP height error in m",
                                            "TCP height error (estimate - truth) per pipeline, one box "
                                            "per log with ground truth (after the warm-up)"))
        s.add(Figure("fig-batch-box", "TCP height error per pipeline across the logs", png))
    if diff_groups:
        png = F.to_png(F.per_pipeline_boxes(diff_groups, "difference in m",
                                            f"Logs without ground truth: TCP height {' / '.join(sorted(refs))}"
                                            " per pipeline, one box per log (after the warm-up)"))
        s.add(Figure("fig-batch-box-field", "Logs without truth: pipelines against the reference", png))
    if not err_groups and not diff_groups:
        s.add("Nothing to plot (no processed logs).")
    with atomic_dir(out / "summary_figures", force=True) as tmp:
        for f in doc.figures():
            (tmp / f"{f.id}.png").write_bytes(f.png)
    write_text_atomic(out / "summary.md", render_markdown(doc, "summary_figures"), force=force)
    write_text_atomic(out / "summary.html", render_html(doc), force=force)
    return {"html": out / "summary.html", "md": out / "summary.md"}
