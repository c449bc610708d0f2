"""The ``tcpest tune --report`` page: results first (verdict, before/after per log), then the
convergence of each search, the parameters, the logs and the settings.

Takes the plain data of a tuning (``TuneResult.to_json()``: objective, logs, per pipeline the
start and tuned values, the statistics of every log before and after, the evaluations); never
reads a log or runs an estimator. :func:`write_tune_report` writes ``tune.json``,
``tune.html`` (self-contained), ``tune.md`` and ``figures/*.png`` into one folder, atomically.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from tcpest.io.atomic import atomic_dir
from tcpest.report import figures as F
from tcpest.report.document import Document, Figure, Table, Verdict
from tcpest.report.html import render_html
from tcpest.report.markdown import figure_path, render_markdown
from tcpest.report.palette import pipeline_color

#: statistics shown before -> after in the per-log tables (keys of metrics.json's y_tcp block)
SHOWN = ("rmse", "dyn_rmse", "p99_abs", "max_abs")
#: the file that marks a tune report folder (``--force`` replaces only such folders)
MARKER = "tune.json"


def _total(res: dict, pt: dict, when: str, role: str):
    vals = [pt[when][str(g["index"])].get(res["objective"]) for g in res["logs"]
            if g["role"] == role]
    if not vals or any(v is None for v in vals):
        return None
    return max(vals) if res["aggregate"] == "worst" else sum(vals)


def _cm(v) -> str:
    return "–" if v is None or not math.isfinite(v) else f"{100.0 * v:.3f}"


def _pct(b, a) -> str:
    if b is None or a is None or b == 0:
        return "–"
    return f"{100.0 * (a - b) / b:+.1f} %"


def _fmt(v) -> str:
    if isinstance(v, list):
        return "[" + ", ".join(_fmt(x) for x in v) + "]"
    return f"{v:.6g}" if isinstance(v, (int, float)) else str(v)


def verdict(res: dict, pt: dict) -> Verdict:
    """One line per pipeline: the change on the training logs (and on the validation logs)."""
    obj = res["objective"]
    tb, ta = _total(res, pt, "before", "train"), _total(res, pt, "after", "train")
    text = f"{pt['pipeline']}: {obj} {_cm(tb)} -> {_cm(ta)} cm on the training logs ({_pct(tb, ta)})"
    band = "green" if ta is not None and tb is not None and ta < tb else ""
    if any(g["role"] == "validate" for g in res["logs"]):
        vb, va = _total(res, pt, "before", "validate"), _total(res, pt, "after", "validate")
        text += f", {_cm(vb)} -> {_cm(va)} cm on the validation logs ({_pct(vb, va)})"
        if vb is not None and va is not None and va > vb:
            band = "orange"
    if pt.get("kept_start"):
        text += "; start values kept (nothing better found)"
    return Verdict(text, band)


def before_after_table(res: dict, pt: dict) -> Table:
    """Per log: role, then every shown statistic before -> after (cm) and the objective's change."""
    obj = res["objective"]
    rows, classes = [], []
    for g in res["logs"]:
        b, a = pt["before"][str(g["index"])], pt["after"][str(g["index"])]
        rows.append([g["name"], g["role"]]
                    + [f"{_cm(b.get(s))} -> {_cm(a.get(s))}" for s in SHOWN]
                    + [_pct(b.get(obj), a.get(obj))])
        better = a.get(obj) is not None and b.get(obj) is not None and a[obj] < b[obj]
        classes.append(["", ""] + ["best" if s == obj else "" for s in SHOWN]
                       + ["green" if better else "orange"])
    agg = "largest" if res["aggregate"] == "worst" else "sum"
    for role in ("train", "validate"):
        if any(g["role"] == role for g in res["logs"]):
            b, a = _total(res, pt, "before", role), _total(res, pt, "after", role)
            rows.append([f"{agg} ({role})", role] + ["" if s != obj else f"{_cm(b)} -> {_cm(a)}"
                                                     for s in SHOWN] + [_pct(b, a)])
            classes.append([""] * (3 + len(SHOWN)))
    return Table(["log", "role"] + [f"{s} / cm" for s in SHOWN] + [f"{obj} change"], rows, classes,
                 caption=f"TCP height error statistics after the {res['warmup']:g} s warm-up, "
                         f"start -> tuned parameters (each from a run of {pt['pipeline']}); "
                         f"bold: the objective {obj}")


def parameter_table(pt: dict) -> Table:
    rows = []
    for d in pt["dims"]:
        start, tuned = pt["start"][d["key"]], pt["tuned"][d["key"]]
        if d["segment"] is not None:
            start, tuned = start[d["segment"] - 1], tuned[d["segment"] - 1]
        rows.append([d["label"], _fmt(start), _fmt(tuned), f"{_fmt(d['low'])} .. {_fmt(d['high'])}",
                     d["unit"] or "1"])
    return Table(["parameter", "start", "tuned", "search bounds (log space)", "unit"], rows,
                 caption="values written into the params file (6 significant digits)",
                 colors=[pipeline_color(pt["pipeline"])] * len(rows))


def convergence_png(res: dict, dpi: int = F.DPI) -> bytes | None:
    """The objective of every evaluation per pipeline, with the best so far and the start."""
    hist = {}
    for pt in res["pipelines"]:
        h = pt["history"]
        if not h:
            continue
        v = [np.nan if e["objective"] is None else e["objective"] for e in h]
        hist[pt["pipeline"]] = ([e["n"] for e in h], v, [e["phase"] for e in h], h[0]["objective"])
    if not hist:
        return None
    agg = "largest over" if res["aggregate"] == "worst" else "sum over"
    fig = F.objective_convergence(hist, f"{res['objective']} / m",
                                  f"Search: {res['objective']} of y_T, {agg} the training logs")
    return F.to_png(fig, dpi)


def tune_document(res: dict, convergence: bytes | None) -> Document:
    """The page of one tuning (``res``: ``TuneResult.to_json()``)."""
    train = [g for g in res["logs"] if g["role"] == "train"]
    val = [g for g in res["logs"] if g["role"] == "validate"]
    doc = Document(title="tcpest tune: " + ", ".join(pt["pipeline"] for pt in res["pipelines"]),
                   subtitle=f"objective {res['objective']} of the TCP height, "
                            f"{'largest' if res['aggregate'] == 'worst' else 'sum'} over "
                            f"{len(train)} training log(s); {len(val)} validation log(s) never "
                            f"used for fitting; {res['date']}, tcpest {res['version']}")
    s = doc.section("summary", "Summary")
    for pt in res["pipelines"]:
        s.add(verdict(res, pt))
    for note in res.get("notes", []):
        s.add("!" + note)
    for pt in res["pipelines"]:
        p = doc.section(f"pipeline-{pt['pipeline']}", f"{pt['pipeline']}: before and after")
        p.add(before_after_table(res, pt))
        p.add(parameter_table(pt))
        p.add(f"{len(pt['history'])} of {pt['budget']} evaluations ({pt['stop']}).")
    c = doc.section("convergence", "Convergence of the search")
    if convergence:
        c.add(Figure("fig-tune-convergence", "Objective per evaluation", convergence,
                     "start (square), Sobol sample of the search box (circles), Powell's method "
                     "from the best point (dots); line: best so far; dashed: the start"))
    else:
        c.add("No evaluation to show.")
    logs = doc.section("logs", "Logs")
    logs.add(Table(["log", "role", "duration / s", "rate / Hz", "segments", "boom", "sha256"],
                   [[g["path"], g["role"], f"{g['duration']:.1f}", f"{g['fs']:.4g}",
                     str(g["n_segments"]), g["boom"], str(g["sha256"])] for g in res["logs"]]))
    st = doc.section("settings", "Settings")
    st.add(Table(["setting", "value"], [
        ["objective", f"{res['objective']} ({res['aggregate']})"],
        ["warm-up", f"{res['warmup']:g} s"], ["seed", str(res["seed"])],
        ["start parameters", res["start_params"] or "defaults"],
        ["boom", res["boom"]]]))
    return doc


def write_tune_report(res: dict, out_dir, force: bool = False, dpi: int = F.DPI) -> dict:
    """Write tune.json, tune.html, tune.md and figures/ into the folder ``out_dir`` (atomic:
    complete or not at all). Returns {"html", "md", "json"} paths."""
    out = Path(out_dir)
    png = convergence_png(res, dpi)
    doc = tune_document(res, png)
    with atomic_dir(out, force=force) as tmp:
        (tmp / MARKER).write_text(json.dumps(res, indent=1) + "\n")
        (tmp / "tune.html").write_text(render_html(doc))
        (tmp / "tune.md").write_text(render_markdown(doc))
        figs = doc.figures()
        if figs:
            (tmp / "figures").mkdir()
        for f in figs:
            (tmp / figure_path(f)).write_bytes(f.png)
    return {"html": out / "tune.html", "md": out / "tune.md", "json": out / MARKER}
