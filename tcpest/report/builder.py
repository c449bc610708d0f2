"""Build the report of one run folder: ``report.html``, ``report.md`` + ``figures/*.png``.

Reads what ``tcpest run`` wrote (estimates, metrics.json, run.json via
:func:`tcpest.runfolder.load_run_folder`) and, for the raw-sensor panels, the log itself
(passed in, or re-read from the path in run.json). Never re-runs an estimator.

Results come first: the summary (verdict, summary table), the key figures, the figures, data
quality, then an appendix with the log details, boom, versions and every parameter.
:func:`report_steps` lists the steps (one per section or figure, each a short function below
reading the shared :class:`ReportContext`); :func:`assemble` runs them, reporting progress.
"""
from __future__ import annotations

import datetime as _dt
import math
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path

import numpy as np

from tcpest.boom import load_boom
from tcpest.conventions import theta_from_specific_force
from tcpest.evaluate.compare import FIELD_REFERENCE as REFERENCE_ORDER  # one list
from tcpest.evaluate.metrics import movement_amplitude, statistics_warmup, warmup_mask
from tcpest.io import read_log
from tcpest.io.atomic import atomic_dir, check_writable, write_text_atomic
from tcpest.report import analysis
from tcpest.report import figures as F
from tcpest.report.document import Document, Figure, Table, Verdict
from tcpest.report.html import render_html
from tcpest.report.markdown import figure_path, render_markdown
from tcpest.report.palette import pipeline_color
from tcpest.report.reference_view import ReferenceView, reference_block, reference_view
from tcpest.report.thresholds import Thresholds, load_thresholds
from tcpest.runfolder import load_run_folder

#: Key figures of the TCP height error in the key-figures table, in this order.
KEY_METRICS = ("rmse", "dyn_rmse", "max_abs", "p95_abs", "bias")
#: The shorter set of the summary table (the same statistics as the compare page's summary).
SUMMARY_METRICS = ("rmse", "dyn_rmse", "max_abs")
#: The pipeline the verdict leads with when it ran: the paper's observer of eq. (27).
HEADLINE_PIPELINE = "observer"
REPORT_FILES = ("report.html", "report.md", "figures")
#: Readable names of the run.json "log" keys in the appendix.
LOG_LABELS = {"source": "log file", "sha256": "SHA-256", "format": "format", "n_samples": "samples",
              "duration": "duration / s", "fs": "rate / Hz", "dt": "sample period / s",
              "n_segments": "segment IMUs (N)", "imus": "IMUs", "tcp_omega": "TCP gyro",
              "truth": "ground-truth columns", "time_base": "time base", "window": "time window / s"}
#: Readable names of the run.json "boom" keys.
BOOM_LABELS = {"source": "boom file", "label": "label", "synthetic": "synthetic (not a measured machine)",
               "base_height": "base height / m", "segment_lengths": "segment lengths / m",
               "imu_positions": "IMU positions (fraction of the segment)"}
#: Verdict of a sensor-configuration check -> colour band.
CHECK_BANDS = {"ok": "green", "warning": "orange", "error": "red"}

Progress = Callable[[int, int, str], None]


@dataclass
class RunData:
    """What the report needs from a run folder (and optionally the log)."""

    run_dir: Path
    estimates: object  # pandas.DataFrame
    metrics: dict | None
    run: dict
    pipelines: list[str]
    log: object = None  # SensorLog | None
    log_note: str = ""
    warmup: float = 20.0
    notes: list[str] = field(default_factory=list)
    reference: object = None  # the run's Reference, when the caller has it (else re-read)

    @property
    def t(self) -> np.ndarray:
        return self.estimates["t"].to_numpy(float)

    @property
    def fs(self) -> float:
        d = np.diff(self.t)
        return 1.0 / float(np.median(d)) if d.size else 1.0

    def col(self, name: str) -> np.ndarray | None:
        return self.estimates[name].to_numpy(float) if name in self.estimates.columns else None

    @property
    def truth_y(self) -> np.ndarray | None:
        return self.col("true_y_tcp")

    @property
    def n_segments(self) -> int:
        idx = [int(m.group(1)) for c in self.estimates.columns if (m := re.match(r"^(?:true_)?theta(\d+)", c))]
        if self.log is not None:
            idx.append(self.log.n_segments)
        return max(idx) if idx else 0

    @property
    def log_info(self) -> dict:
        """run.json's "log" block ({} when missing)."""
        return self.run.get("log") if isinstance(self.run.get("log"), dict) else {}

    @property
    def log_name(self) -> str:
        info = self.log_info
        path = info.get("source") or info.get("path") or (self.log.meta.source if self.log is not None else "")
        return Path(str(path)).name if path else self.run_dir.name

    def channels_matching(self, pattern: str) -> dict[str, np.ndarray]:
        """Columns whose name matches ``pattern`` followed by ``_<pipeline>`` for a run pipeline."""
        out = {}
        for c in self.estimates.columns:
            for p in sorted(self.pipelines, key=len, reverse=True):
                if c.endswith("_" + p) and re.fullmatch(pattern, c[: -len(p) - 1]):
                    out[c] = self.col(c)
                    break
        return out


def _pipelines_from_columns(columns) -> list[str]:
    return [c[len("y_tcp_"):] for c in columns if c.startswith("y_tcp_")]


def load_run_data(run_dir: str | Path, log=None, reference=None) -> RunData:
    """Load a run folder; re-read the log from run.json's path when ``log`` is None
    (``reference``: the run's Reference; None re-reads metrics.json's reference file).

    Not a run folder, or a damaged one (estimates cut short, ...): the run folder reader's
    UsageError/InputError.
    """
    run_dir = Path(run_dir)
    # not a run folder, or damaged (estimates cut short, ...): refused by the run folder's reader
    loaded = load_run_folder(run_dir)
    est, run = loaded["estimates"], loaded.get("run") or {}
    pipelines = [p for p in (run.get("pipelines") or []) if f"y_tcp_{p}" in est.columns] \
        or _pipelines_from_columns(est.columns)
    warmup, note = statistics_warmup(run, loaded.get("metrics"))
    data = RunData(run_dir=run_dir, estimates=est, metrics=loaded.get("metrics"), run=run,
                   pipelines=pipelines, warmup=warmup, notes=[note] if note else [],
                   reference=reference)
    if log is None:
        log, note = _reread_log(run)
        data.log_note = note
    data.log = log
    return data


def _reread_log(run: dict):
    info = run.get("log") if isinstance(run.get("log"), dict) else {}
    path = info.get("source") or info.get("path")
    if not path:
        return None, "the run records no log path, so the raw-sensor panels are omitted"
    p = Path(path)
    if not p.exists():  # a file, or a rosbag2 folder
        return None, f"log {p} not found, so the raw-sensor panels are omitted"
    try:
        boom_info = run.get("boom") if isinstance(run.get("boom"), dict) else {}
        bsrc = boom_info.get("source") or boom_info.get("path")
        boom = load_boom(bsrc if bsrc and Path(str(bsrc)).is_file() else None)
        opts = dict(((info.get("attrs") or {}).get("read_options")) or {})  # units, window
        opts["sensor_check"] = "warn"  # the run already passed it; the report only re-reads
        return read_log(p, boom, **opts), ""
    except Exception as exc:  # noqa: BLE001 - the report still works from the estimates
        return None, f"log {p} could not be re-read ({exc}), so the raw-sensor panels are omitted"


# ---------------------------------------------------------------------------------------------
def _fmt(v, digits=3) -> str:
    if v is None:
        return "–"
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        if not math.isfinite(v):
            return "–"
        if v == 0 or 1e-3 <= abs(v) < 1e5:
            return f"{v:.{digits}f}".rstrip("0").rstrip(".") or "0"
        return f"{v:.{digits}g}"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_fmt(x, digits) for x in v) + "]" if len(v) <= 12 else f"[{len(v)} values]"
    return str(v)


def readable_rows(d, labels: dict | None = None, prefix: str = "") -> list[tuple[str, object]]:
    """(label, value) rows of a nested dict: nested keys joined with " › ", list items of dicts
    numbered (by their "segment" when they have one); ``labels`` renames top-level keys."""
    out = []
    if not isinstance(d, dict):
        return [(prefix, d)]
    for k, v in d.items():
        name = (labels or {}).get(k, str(k)) if not prefix else str(k)
        key = f"{prefix} › {name}" if prefix else name
        if isinstance(v, dict) and v:
            out += readable_rows(v, None, key)
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            for i, x in enumerate(v, 1):
                out += readable_rows({kk: vv for kk, vv in x.items() if kk != "segment"}, None,
                                     f"{key} #{x.get('segment', i)}")
        else:
            out.append((key, v))
    return out


def _kv_table(pairs, title="item", digits=6, collapsed=False) -> Table:
    return Table([title, "value"], [[k, _fmt(v, digits)] for k, v in pairs], collapsed=collapsed)


def _cm(v) -> str:
    return "–" if v is None or not math.isfinite(v) else f"{100 * v:.2f}"


def _stat(metrics, p, metric):
    try:
        v = metrics["pipelines"][p]["y_tcp"][metric]
        return float(v) if v is not None else None
    except (KeyError, TypeError, ValueError):
        return None


# ---------------------------------------------------------------------------------------------
@dataclass
class ReportContext:
    """Everything the sections share: the run, the thresholds and the arrays derived once."""

    data: RunData
    thresholds: Thresholds
    dpi: int
    t: np.ndarray
    truth: np.ndarray | None
    after: np.ndarray  # samples after the warm-up: the window of metrics.json's statistics
    heights: dict[str, np.ndarray]
    ref: str | None  # reference pipeline of a log without truth
    yref: np.ndarray | None
    f_pump: float | None
    pump_src: str
    log: object = None  # the SensorLog when it matches estimates.csv sample for sample
    segments: list[int] = field(default_factory=list)  # segments with an inclination figure
    nis: dict = field(default_factory=dict)  # NIS columns of the EKFs
    amps: dict = field(default_factory=dict)  # name -> (t_mid, amplitude) per pumping cycle
    mean_amp: dict = field(default_factory=dict)  # name -> mean peak-to-peak (m)
    instrument: ReferenceView | None = None  # the reference instrument with its errors
    instrument_note: str = ""  # why the reference-time figures are missing

    @property
    def has_truth(self) -> bool:
        return self.truth is not None

    @property
    def against_reference(self) -> bool:
        """metrics.json holds the errors against a reference instrument (at its times)."""
        return reference_block(self.data.metrics) is not None

    @property
    def has_errors(self) -> bool:
        """Error statistics exist: against truth columns or a reference instrument."""
        return self.has_truth or self.against_reference

    @property
    def error_what(self) -> str:
        """What the errors are taken against, for captions."""
        if self.against_reference:
            n = ((self.data.metrics or {}).get("evaluation") or {}).get("n_samples")
            return f"estimate minus reference instrument, at its {n} sample times"
        return "estimate minus truth"

    @property
    def truth_label(self) -> str:
        return "reference" if self.against_reference else "truth"

    @property
    def window_s(self) -> float:
        """Length of the statistics' window (s)."""
        ta = self.t[self.after]
        return float(ta[-1] - ta[0]) if ta.size else 0.0

    def png(self, fig) -> bytes:
        return F.to_png(fig, self.dpi)


def report_context(data: RunData, thresholds: Thresholds, dpi: int = 100) -> ReportContext:
    """The arrays every section reads: heights, warm-up mask, reference, pumping frequency."""
    t = data.t
    truth = data.truth_y
    heights = {p: data.col(f"y_tcp_{p}") for p in data.pipelines}
    ref, yref = _reference_height(heights)
    params = {"run.json parameters": data.run.get("parameters", {}),
              "log attrs": (data.log.meta.attrs if data.log is not None else data.log_info.get("attrs", {})),
              "metrics.json evaluation": (data.metrics or {}).get("evaluation", {})}
    f_pump, pump_src = analysis.find_pump_frequency(params, truth if truth is not None else yref, data.fs)
    c = ReportContext(data=data, thresholds=thresholds, dpi=dpi, t=t, truth=truth,
                      after=warmup_mask(t, data.warmup, data.log_name), heights=heights, ref=ref,
                      yref=yref, f_pump=f_pump, pump_src=pump_src, log=data.log,
                      nis=data.channels_matching(r"nis\d*"))
    if c.log is not None and c.log.n_samples != t.size:
        c.log = None
        data.log_note = "the log has a different number of samples than estimates.csv; raw panels omitted"
    c.segments = [i for i in range(1, data.n_segments + 1) if _inclination_inputs(c, i) is not None]
    if f_pump:
        t_start = t[0] + data.warmup
        if truth is not None:
            c.amps["truth"] = analysis.cycle_amplitudes(t, truth, f_pump, t_start)
        for p, y in heights.items():
            c.amps[p] = analysis.cycle_amplitudes(t, y, f_pump, t_start)
    c.mean_amp = _mean_amplitudes(c)
    c.instrument, c.instrument_note = reference_view(data.estimates, data.metrics, data.run,
                                                     data.reference, data.warmup)
    return c


def _reference_height(heights):
    for p in REFERENCE_ORDER:
        if p in heights:
            return p, heights[p]
    if heights:
        p = next(iter(heights))
        return p, heights[p]
    return None, None


def _mean_amplitudes(c: ReportContext) -> dict:
    """Movement amplitude per pipeline (and truth): metrics.json amp_est/amp_true, else computed."""
    t, after, metrics = c.t, c.after, c.data.metrics
    out = {}
    for p, y in c.heights.items():
        v = _stat(metrics, p, "amp_est")
        if v is None and c.f_pump:
            v = movement_amplitude(y[after], t[after], c.f_pump)["mean"]
        out[p] = math.nan if v is None else v
    if c.truth is not None or c.against_reference:
        v = next((x for p in c.heights if (x := _stat(metrics, p, "amp_true")) is not None), None)
        if v is None and c.f_pump and c.truth is not None:
            v = movement_amplitude(c.truth[after], t[after], c.f_pump)["mean"]
        out[c.truth_label] = math.nan if v is None else v
    return out


# ---------------------------------------------------------------------------------------------
def report_steps(c: ReportContext) -> list[tuple[str, Callable[[Document, ReportContext], None]]]:
    """The report's steps in document order: (what, step(doc, context)), one per section or figure."""
    steps = [("summary", _summary), ("key figures", _key_figures), ("figures", _figures_heading),
             ("figure: TCP height", _tcp_height_figure)]
    steps += [(f"figure: segment {i} inclination", partial(_inclination_figure, i=i)) for i in c.segments]
    if c.has_errors:
        steps += [("figure: error over time", _error_time_figure),
                  ("figure: error distribution", _error_box_figure)]
    steps += [("figure: spectra", _psd_figure), ("figure: gyro bias", _bias_figure)]
    if c.has_truth and c.nis:
        steps.append(("figure: EKF innovations", _nis_blocks))
    steps.append(("data quality", _data_quality))
    if c.against_reference:
        steps.append(("reference and clock alignment", _reference_quality))
    if not c.has_errors:
        steps += [("without truth", _no_truth_heading),
                  ("figures: pipelines against the reference", _reference_figures),
                  ("figure: amplitude per cycle", _cycle_amplitude_figure),
                  ("figure: EKF innovations", _nis_or_none)]
    steps.append(("appendix", _appendix))
    return steps


def _new_document(data: RunData) -> Document:
    return Document(title=f"tcpest report: {data.log_name}",
                    subtitle=f"run folder {data.run_dir.name} · report generated "
                             f"{_dt.datetime.now(_dt.timezone.utc).strftime('%Y-%m-%d %H:%M UTC')}")


def _run_steps(doc, c, steps, progress: Progress | None, done: int = 0, total: int | None = None):
    total = len(steps) if total is None else total
    for what, step in steps:
        step(doc, c)
        done += 1
        if progress is not None:
            progress(done, total, what)
    return done


def assemble(data: RunData, thresholds: Thresholds, dpi: int = 100,
             progress: Progress | None = None) -> Document:
    """The report document of a run; ``progress(done, total, what)`` after each step."""
    c = report_context(data, thresholds, dpi)
    doc = _new_document(data)
    _run_steps(doc, c, report_steps(c), progress)
    return doc


def _fig(doc, fid, title, png, caption=""):
    doc.sections[-1].add(Figure(fid, title, png, caption))


def _colors(names) -> list[str | None]:
    return [None if n in ("truth", "reference") else pipeline_color(n) for n in names]


# --- 1 summary --------------------------------------------------------------------------------
def _summary(doc: Document, c: ReportContext) -> None:
    """Verdict, what was recorded in one line, the summary table and the run's notes."""
    s = doc.section("header", "1 Summary")
    s.add(_verdict(c))
    s.add(_identity_line(c))
    if c.has_errors and c.data.metrics:
        s.add(_summary_table(c))
    elif len(c.heights) > 1 or not c.has_truth:
        s.add(_field_summary_table(c))
    for n in list(c.data.notes) + list(c.data.run.get("notes", []) or []):
        s.add(f"!{n}")


def _verdict(c: ReportContext) -> Verdict:
    """One line: the headline pipeline's TCP height RMSE with its band, the window, the best."""
    window = f"over {c.window_s:.0f} s after a {c.data.warmup:g} s warm-up"
    if not c.has_errors:
        return _field_verdict(c, window)
    if c.against_reference:
        window = f"against the reference instrument {window}"
    rmse = {p: v for p in c.data.pipelines if (v := _stat(c.data.metrics, p, "rmse")) is not None}
    if not rmse:
        return Verdict("The log has ground truth but the run folder holds no error statistics "
                       "(metrics.json missing or empty); rerun tcpest run to get them.")
    best = min(rmse, key=rmse.get)
    head = HEADLINE_PIPELINE if HEADLINE_PIPELINE in rmse else best
    band = c.thresholds.band("rmse", rmse[head]) or ""
    text = f"{head}: TCP height RMSE {_cm(rmse[head])} cm{_band_note(c, rmse[head])} {window}"
    if best != head:
        text += f"; best pipeline {best} {_cm(rmse[best])} cm{_band_note(c, rmse[best])}"
    elif len(rmse) > 1:
        text += f"; the best of the {len(rmse)} pipelines"
    return Verdict(text + ".", band)


def _band_note(c: ReportContext, rmse: float) -> str:
    band = c.thresholds.band("rmse", rmse)
    return f" ({band})" if band else ""


def _field_verdict(c: ReportContext, window: str) -> Verdict:
    text = "No ground truth in this log, so no error statistics"
    if c.ref and len(c.heights) > 1:
        rms = {p: analysis.abs_error_quantiles((y - c.yref)[c.after])["rms"]
               for p, y in c.heights.items() if p != c.ref}
        lo, hi = min(rms, key=rms.get), max(rms, key=rms.get)
        text += (f". {window[0].upper() + window[1:]} the pipelines differ from {c.ref} by "
                 f"{_cm(rms[lo])} cm ({lo}) to {_cm(rms[hi])} cm ({hi}) rms")
    amp = c.mean_amp.get(c.ref)
    if amp is not None and math.isfinite(amp):
        text += f"; TCP movement amplitude {_cm(amp)} cm peak-to-peak ({c.ref})"
    return Verdict(text + ".")


def _identity_line(c: ReportContext) -> str:
    """Log, duration, rate, sensors, truth, boom and run date in one line."""
    info, data = c.data.log_info, c.data
    n = info.get("n_samples", c.t.size)
    dur = info.get("duration", float(c.t[-1] - c.t[0]))
    fs = info.get("fs", data.fs)
    imus = info.get("imus") or []
    n_seg = info.get("n_segments", data.n_segments)
    parts = [data.log_name, f"{_fmt(float(dur), 1)} s at {_fmt(float(fs), 4)} Hz ({n} samples)",
             f"{n_seg} segment IMUs" + (" + TCP IMU" if "tcp" in imus else ""),
             "ground truth" if c.has_truth else "no ground truth"]
    blk = reference_block(c.data.metrics)
    if blk is not None:
        parts.append(f"reference {Path(str(blk.get('file', ''))).name} at "
                     f"{_fmt(blk.get('rate_hz'), 3)} Hz, offset {_fmt(blk['time_offset_s'], 4)} s "
                     f"({blk.get('method', 'auto')})")
    win = info.get("window")
    if isinstance(win, dict) and {"start", "end"} <= set(win):
        parts.append(f"window {_fmt(win['start'])}-{_fmt(win['end'])} s of the recording")
    boom = data.run.get("boom") if isinstance(data.run.get("boom"), dict) else {}
    if boom.get("label"):
        parts.append(f"boom: {boom['label']}")
    if data.run.get("date"):
        parts.append(f"run {data.run['date']}")
    return " · ".join(parts)


def _summary_table(c: ReportContext) -> Table:
    names, rows, classes = c.data.pipelines, [], []
    vals = {p: [_stat(c.data.metrics, p, m) for m in SUMMARY_METRICS] for p in names}
    best = _column_best(vals, names, len(SUMMARY_METRICS))
    for p in names:
        rows.append([p + (" ★" if best[0] == p else "")] + [_cm(v) for v in vals[p]])
        classes.append(["best" if best[0] == p else ""] + [
            ((c.thresholds.band(m, vals[p][j]) or "") + (" best" if best[j] == p else "")).strip()
            for j, m in enumerate(SUMMARY_METRICS)])
    return Table(["pipeline"] + [f"{m} / cm" for m in SUMMARY_METRICS], rows, classes,
                 caption=f"TCP height error ({c.error_what}) over the {c.window_s:.0f} s after "
                         f"the {c.data.warmup:g} s warm-up; colour bands from the thresholds "
                         f"({c.thresholds.source}); ★ lowest rmse, bold: best in its column; "
                         "every statistic in section 2",
                 colors=_colors(names))


def _column_best(vals: dict, names, n: int) -> list[str | None]:
    """Per column the pipeline with the smallest |value| (None when the column is empty)."""
    out = []
    for j in range(n):
        cand = [(abs(vals[p][j]), p) for p in names if vals[p][j] is not None]
        out.append(min(cand)[1] if cand else None)
    return out


def _field_summary_table(c: ReportContext) -> Table:
    rows = []
    for p, y in c.heights.items():
        q = analysis.abs_error_quantiles((y - c.yref)[c.after]) if c.ref and p != c.ref else {}
        rows.append([p + (" (reference)" if p == c.ref else ""), _cm(c.mean_amp.get(p)),
                     _cm(q.get("rms")), _cm(q.get("max_abs"))])
    return Table(["pipeline", "amplitude / cm", f"rms diff. to {c.ref} / cm", f"max |diff| to {c.ref} / cm"],
                 rows, caption=f"over the {c.window_s:.0f} s after the {c.data.warmup:g} s warm-up; "
                               "amplitude: mean peak-to-peak TCP height per pumping window",
                 colors=_colors(c.heights))


# --- 2 key figures ----------------------------------------------------------------------------
def _key_figures(doc: Document, c: ReportContext) -> None:
    """Every error statistic with colour bands (truth) or the pipelines against the reference."""
    s = doc.section("key-figures", "2 Key figures")
    data, th = c.data, c.thresholds
    if c.has_errors and data.metrics:
        s.add(_key_table(c))
        if c.against_reference and (data.metrics.get("truth_columns") or {}).get("pipelines"):
            s.add(_truth_columns_table(c))
        s.add(f"Bands ({th.source}): green up to the first value, orange up to the second, "
              f"red above (m): " + "; ".join(f"{k} {v[0]:g}/{v[1]:g}" for k, v in th.as_dict().items())
              + ". Statistics skip the first "
              f"{data.warmup:g} s (warm-up). dyn_*: error after the high-pass s/(s + w_HP) of eq. (21).")
    else:
        why = ("!No ground truth: the log has no true_y_tcp column (a field recording), so no error "
               "statistics can be computed; the sections below compare the pipelines with each other "
               "instead (section 5).") if not c.has_truth else "!metrics.json is missing from the run folder."
        s.add(why)
        s.add(_reference_table(c))
    if c.f_pump:
        s.add(f"Pumping frequency {c.f_pump:.4g} Hz ({c.pump_src}); movement amplitude = mean "
              f"peak-to-peak of y_T over the complete pumping windows after the warm-up.")
    else:
        s.add("Pumping frequency unknown (no run parameter and no spectral peak), so no amplitudes.")


def _reference_table(c: ReportContext) -> Table:
    rows = []
    for p, y in c.heights.items():
        q = analysis.abs_error_quantiles((y - c.yref)[c.after]) if c.ref and p != c.ref else {}
        rows.append([p, _cm(c.mean_amp.get(p)), _cm(q.get("rms")), _cm(q.get("p95_abs")), _cm(q.get("max_abs"))])
    return Table(["pipeline", "amplitude / cm", f"rms diff. to {c.ref} / cm", "p95 |diff| / cm",
                  "max |diff| / cm"], rows,
                 caption="amplitude: mean peak-to-peak TCP height per pumping window "
                         "(tcpest.evaluate.metrics.movement_amplitude), after the warm-up",
                 colors=_colors(c.heights))


def _key_table(c: ReportContext) -> Table:
    names, rows, classes = c.data.pipelines, [], []
    vals = {p: [_stat(c.data.metrics, p, m) for m in KEY_METRICS] for p in names}
    col_best = _column_best(vals, names, len(KEY_METRICS))
    best = col_best[0]
    for p in names:
        rows.append([p + (" ★ best" if p == best else "")] + [_cm(v) for v in vals[p]]
                    + [_cm(c.mean_amp.get(p))])
        classes.append(["best" if p == best else ""] + [
            ((c.thresholds.band(m, vals[p][j]) or "") + (" best" if col_best[j] == p else "")).strip()
            for j, m in enumerate(KEY_METRICS)] + [""])
    lbl = c.truth_label
    if lbl in c.mean_amp:
        rows.append([lbl] + ["–"] * len(KEY_METRICS) + [_cm(c.mean_amp[lbl])])
        classes.append([""] * (len(KEY_METRICS) + 2))
    return Table(["pipeline"] + [f"{m} / cm" for m in KEY_METRICS] + ["amplitude / cm"], rows, classes,
                 caption=f"TCP height error y_T ({c.error_what}); ★ lowest rmse, bold: best in "
                         "its column (|bias| for bias); amplitude: mean peak-to-peak per pumping "
                         "window (metrics.json amp_est / amp_true)",
                 colors=_colors(names) + ([None] if lbl in c.mean_amp else []))


def _truth_columns_table(c: ReportContext) -> Table:
    """The statistics against the log's own truth columns, kept beside the reference's."""
    tc = c.data.metrics["truth_columns"]
    names = [p for p in c.data.pipelines if p in tc["pipelines"]]
    rows = [[p] + [_cm(_stat(tc, p, m)) for m in SUMMARY_METRICS] for p in names]
    return Table(["pipeline"] + [f"{m} / cm" for m in SUMMARY_METRICS], rows,
                 caption="the same run against the log's own truth columns (true_y_tcp, every "
                         "log sample after the warm-up; metrics.json truth_columns); the tables "
                         "above are against the reference instrument", colors=_colors(names))


# --- 3 figures --------------------------------------------------------------------------------
def _figures_heading(doc: Document, c: ReportContext) -> None:
    doc.section("figures", "3 Figures")
    if c.data.log_note:
        doc.sections[-1].add(f"Inclination figures: {c.data.log_note}.")


def _tcp_height_figure(doc, c: ReportContext) -> None:
    title = "TCP height, truth against the pipelines" if c.has_truth else "TCP height of the pipelines"
    inst = c.instrument
    ref = (inst.t, inst.y) if inst is not None else None
    if inst is not None:
        title = title.replace("TCP height", "TCP height, reference instrument (points)", 1)
    _fig(doc, "fig-tcp-height", title,
         c.png(F.tcp_height(c.t, c.heights, c.truth, c.data.warmup, reference=ref)),
         "Paper Fig. 8, 12, 14: rigid-body kinematics (eq. 22-24) of each pipeline's inclinations; "
         "shaded: warm-up" + ("; points: the reference instrument on the log's clock" if ref else "")
         + ".")


def _error_time_figure(doc, c: ReportContext) -> None:
    if c.against_reference:
        inst = c.instrument
        if inst is None:
            doc.sections[-1].add(f"Error figures: {c.instrument_note}.")
            return
        t, errors = inst.error_lines()
        # the warm-up starts at the log's first sample, the errors at the first reference time
        warm = max(c.t[0] + c.data.warmup - t[0], 0.0)
        _fig(doc, "fig-error-time", "TCP height error over time at the reference's times",
             c.png(F.error_over_time(t, errors, warm,
                                     title="TCP height error $\\hat y_T - y_{ref}$ per pipeline")),
             f"{c.error_what}; every reference sample inside the log, lines broken at dropouts "
             "and gaps; shaded: warm-up")
        return
    errors = {p: y - c.truth for p, y in c.heights.items()}
    _fig(doc, "fig-error-time", "TCP height error over time",
         c.png(F.error_over_time(c.t, errors, c.data.warmup)), "estimate minus truth; shaded: warm-up")


def _error_box_figure(doc, c: ReportContext) -> None:
    if c.against_reference:
        if c.instrument is None:
            return
        _fig(doc, "fig-error-box", "TCP height error distribution per pipeline",
             c.png(F.error_boxplot(c.instrument.errors)),
             f"{c.error_what}, after the {c.data.warmup:g} s warm-up")
        return
    errors = {p: (y - c.truth)[c.after] for p, y in c.heights.items()}
    _fig(doc, "fig-error-box", "TCP height error distribution per pipeline",
         c.png(F.error_boxplot(errors)), f"after the {c.data.warmup:g} s warm-up")


def _psd_figure(doc, c: ReportContext) -> None:
    after, fs = c.after, c.data.fs
    if c.has_truth:
        spectra = {f"{p} error": analysis.welch_psd((y - c.truth)[after], fs) for p, y in c.heights.items()}
        movement = analysis.welch_psd(c.truth[after], fs)
    else:
        spectra = {f"{p} height": analysis.welch_psd(y[after], fs) for p, y in c.heights.items()}
        movement = None
    note = "" if c.pump_src.startswith("stated") else " (estimated)"
    _fig(doc, "fig-psd", "Power spectral density of the TCP movement and the errors" if c.has_truth
         else "Power spectral density of the TCP movement per pipeline",
         c.png(F.psd(spectra, c.f_pump, note, movement, fmax=min(10.0, fs / 2))),
         "after the warm-up, mean removed")


def _bias_figure(doc, c: ReportContext) -> None:
    biases = c.data.channels_matching(r"bias\d+")
    if not biases:
        doc.sections[-1].add("No pipeline in this run estimates a gyro bias (run observer or an EKF).")
        return
    per_seg: dict[int, dict[str, np.ndarray]] = {}
    for col, v in biases.items():
        m = re.match(r"bias(\d+)_(.+)", col)
        per_seg.setdefault(int(m.group(1)), {})[m.group(2)] = v
    _fig(doc, "fig-gyro-bias", "Gyro bias estimates over time",
         c.png(F.bias_over_time(c.t, dict(sorted(per_seg.items())), c.data.warmup)),
         "observer state b_g (eq. 27b) per segment and any EKF bias states")


def _inclination_inputs(c: ReportContext, i: int) -> dict | None:
    """The arrays of segment i's inclination figure (None when there is nothing to draw)."""
    data, log = c.data, c.log
    th_acc = data.col(f"theta{i}_accel")
    if th_acc is None and log is not None:
        th_acc = theta_from_specific_force(log.f_xi[:, i - 1], log.f_zeta[:, i - 1])
    extra = {p: data.col(f"theta{i}_{p}") for p in data.pipelines
             if p.startswith("ekf") and data.col(f"theta{i}_{p}") is not None}
    out = {"theta_accel": th_acc, "theta_obs": data.col(f"theta{i}_observer"),
           "theta_true": data.col(f"true_theta{i}"), "extra": extra,
           "f_xi": log.f_xi[:, i - 1] if log is not None else None,
           "f_zeta": log.f_zeta[:, i - 1] if log is not None else None,
           "omega": log.omega[:, i - 1] if log is not None else None}
    if all(out[k] is None for k in ("theta_accel", "theta_obs", "theta_true")) and not extra:
        return None
    return out


def _inclination_figure(doc, c: ReportContext, i: int) -> None:
    a = _inclination_inputs(c, i)
    _fig(doc, f"fig-inclination-seg{i}", f"Segment {i}: inclination, accelerations and angular rate",
         c.png(F.segment_inclination(c.t, i, a["theta_accel"], a["theta_obs"], a["theta_true"], a["f_xi"],
                                     a["f_zeta"], a["omega"], c.data.warmup, a["extra"])),
         "paper Fig. 10/11: accelerometer-only inclination (eq. 25), observer (eq. 27), truth; "
         "beneath the measured specific forces and gyro rate")


def _nis_blocks(doc, c: ReportContext) -> None:
    """EKF innovation statistics: the EKF's own NIS summary (run.json info) and running means."""
    data = c.data
    s = doc.section("ekf-innovation", "EKF innovation statistics", 3)
    info = data.run.get("info") or {}
    rows, norm, dofs = [], {}, []
    w = max(1, int(round(10.0 * data.fs)))
    for col, v in c.nis.items():
        p = next(q for q in sorted(data.pipelines, key=len, reverse=True) if col.endswith("_" + q))
        st = (info.get(p) or {}).get("nis") or {}
        dof = st.get("expected_mean") or st.get("dof") or 1.0
        dofs.append(dof)
        mb = st.get("mean_bounds_95") or [None, None]
        verdict = ("–" if st.get("mean") is None or mb[0] is None else
                   "consistent" if mb[0] <= st["mean"] <= mb[1] else
                   "innovations smaller than predicted (filter pessimistic)" if st["mean"] < mb[0] else
                   "innovations larger than predicted (filter optimistic)")
        rows.append([p, _fmt(st.get("samples")), _fmt(dof), _fmt(st.get("mean")),
                     f"{_fmt(mb[0])} – {_fmt(mb[1])}", _fmt(100 * st["fraction_inside_95"], 3)
                     if "fraction_inside_95" in st else "–", verdict])
        norm[p] = analysis.running_mean(v / dof, w)
    s.add(Table(["pipeline", "samples", "dof (mean)", "mean NIS", "95 % band of the mean",
                 "% samples inside 95 %", "verdict"], rows,
                caption="normalised innovation squared over the whole log (tcpest.estimate.nis."
                        "nis_summary); a consistent filter has mean NIS = dof and 95 % of samples "
                        "inside the per-sample chi-square interval", colors=_colors(norm)))
    band = analysis.nis_window_band(w, float(np.mean(dofs))) if dofs else None
    _fig(doc, "fig-nis", "EKF normalised innovation squared over time",
         c.png(F.nis_over_time(c.t, norm, band)), "running mean over 10 s of NIS / dof")


# --- 4 data quality ---------------------------------------------------------------------------
def _data_quality(doc: Document, c: ReportContext) -> None:
    """Sample intervals and jitter, time base and window, sensor check, channels, gaps, NaNs, warnings."""
    data = c.data
    s = doc.section("data-quality", "4 Data quality")
    meta = data.log.meta if data.log is not None else None
    st = analysis.sample_interval_stats(c.t, meta.dt if meta is not None else None)
    _fig(doc, "fig-sample-intervals", "Sample-interval histogram",
         c.png(F.sample_intervals(np.diff(c.t), st.get("nominal_s", 0.01))),
         "intervals of the time base the estimators ran on; a uniform time base is one bar, "
         "jitter spreads it, gaps are counted in the legend")
    s.add(_interval_table(st))
    q = _quality_record(data)
    if q["time_base"]:
        s.add(f"Time base: {q['time_base']}")
    win = data.log_info.get("window")
    if isinstance(win, dict) and {"start", "end"} <= set(win):
        s.add(f"Time window: the run used {_fmt(win['start'])} s to {_fmt(win['end'])} s of the recording.")
    s.add(_sensor_check_block(data.log_info.get("sensor_check")))
    attrs = (data.log.meta.attrs if data.log is not None else data.log_info.get("attrs")) or {}
    s.add(_calibration_block(attrs.get("calibration")))
    if q["channels"]:
        s.add(_channel_table(q["channels"]))
    s.add(_gap_table(q["gaps"]) if q["gaps"] else "Gaps: none.")
    nz = {k: v for k, v in (q["nans"] or {}).items() if v}
    if nz:
        s.add(Table(["channel", "NaN/inf samples"], [[k, _fmt(v)] for k, v in nz.items()],
                    caption="NaN counts per channel"))
    else:
        s.add("NaN counts: none in any channel." if q["nans"] is not None else "NaN counts: not recorded.")
    if q["warnings"]:
        s.add(Table(["plausibility / ingest warning"], [[w] for w in q["warnings"]]))
    else:
        s.add("Plausibility warnings from ingest: none.")


def _reference_quality(doc: Document, c: ReportContext) -> None:
    """The reference instrument: its rate, gaps, noise and samples used; the clock alignment
    (correlation against lag with the chosen peak, window offsets and drift)."""
    blk = reference_block(c.data.metrics) or {}
    q = blk.get("quality") or {}
    s = doc.section("reference-quality", "Reference instrument and clock alignment", 3)
    step = blk.get("step_s") or {}
    s.add(_kv_table([
        ("reference file", blk.get("file")), ("SHA-256", blk.get("sha256")),
        ("rows / samples read / skipped (NaN)", f"{_fmt(blk.get('rows'))} / "
         f"{_fmt(blk.get('samples_read'))} / {_fmt(blk.get('skipped'))}"),
        ("median rate / Hz", blk.get("rate_hz")),
        ("median / longest step / s", f"{_fmt(step.get('median'), 4)} / {_fmt(step.get('max'), 4)}"),
        ("dropouts (steps > 3 median steps)", len(blk.get("gaps") or [])),
        ("noise / mm (3-point estimate, an upper bound)", 1e3 * blk["noise_m"]
         if isinstance(blk.get("noise_m"), (int, float)) else None),
        ("samples used / in the warm-up / outside the log / in log gaps",
         " / ".join(_fmt(blk.get(k)) for k in ("samples_used", "samples_in_warmup",
                                                "samples_outside_log", "samples_in_log_gaps"))),
        ("span on the log's clock / s", f"{_fmt(blk.get('t_log_start'), 6)} – "
                                        f"{_fmt(blk.get('t_log_end'), 6)}")], "reference", 6))
    s.add(_alignment_table(blk, q))
    for w in q.get("warnings") or []:
        s.add(f"!{w}")
    curve = blk.get("curve") or {}
    if curve.get("lags_s"):
        runner = (q.get("runner_up_lag_s"), q.get("runner_up_corr"))
        _fig(doc, "fig-alignment", "Clock alignment of the reference",
             c.png(F.alignment_curve(curve["lags_s"], curve["corr"], blk["time_offset_s"],
                                     blk.get("method", "auto"), runner, q.get("windows"),
                                     blk.get("drift_ppm") or 0.0, blk.get("pivot_s") or 0.0)),
             f"correlation of the reference height with the lag-free height estimate "
             f"({q.get('height', 'zero_phase_height')}) against t_log - t_ref; the dashed line is "
             "the offset used" + ("; below: the offset of each window and the clock model"
                                  if any("offset_s" in w for w in q.get("windows") or []) else ""))
    elif (q.get("check") or {}).get("status") == "failed":
        s.add(f"The automatic check of the given offset could not run: {q['check']['reason']}")
    inst = c.instrument
    if inst is not None and inst.t_ref is not None and inst.t_ref.size > 2:
        d = np.diff(inst.t_ref)
        _fig(doc, "fig-reference-intervals", "Sample intervals of the reference",
             c.png(F.sample_intervals(d, float(np.median(d)))),
             "intervals of the reference's own time stamps; dropouts are counted in the legend")
    elif c.instrument_note:
        s.add(f"!{c.instrument_note}")
    gaps = blk.get("gaps") or []
    if gaps:
        s.add(Table(["t before / s", "t after / s", "duration / s"],
                    [[_fmt(g.get("t_before"), 6), _fmt(g.get("t_after"), 6),
                      _fmt(float(g["t_after"]) - float(g["t_before"]), 4)] for g in gaps],
                    caption="dropouts of the reference (its own clock): no statistic "
                            "interpolates across them", collapsed=len(gaps) > 10))


def _alignment_table(blk: dict, q: dict) -> Table:
    used = [w for w in q.get("windows") or [] if w.get("used")]
    rows = [("how the offset was obtained", "automatic (correlation)" if blk.get("method") == "auto"
             else "given (--time-offset)"),
            ("time offset t_log - t_ref / s", _fmt(blk.get("time_offset_s"), 6)),
            ("clock drift / ppm", _fmt(blk.get("drift_ppm"), 4)),
            ("drift", q.get("drift") or "–")]
    if blk.get("method") == "auto":
        rows += [("peak correlation r", _fmt(q.get("peak_corr"), 6)),
                 ("runner-up peak: offset / s, r", f"{_fmt(q.get('runner_up_lag_s'), 3)}, "
                                                   f"{_fmt(q.get('runner_up_corr'), 4)}"),
                 ("uniqueness margin (residual variance ratio, needs >= "
                  f"{_fmt(q.get('min_margin'))})", _fmt(q.get("margin"), 4)),
                 ("overlap / s", _fmt(q.get("overlap_s"), 4)),
                 ("windows used", f"{len(used)} of {len(q.get('windows') or [])}"),
                 ("residual lag std of the windows / ms",
                  _fmt(1e3 * q["residual_lag_std_s"]) if q.get("residual_lag_std_s") is not None
                  else "–")]
    else:
        chk = q.get("check") or {}
        rows += [("automatic check", chk.get("status", "–")),
                 ("offset found by the check / s", _fmt(chk.get("auto_offset_s"), 6))]
    return Table(["alignment", "value"], [[k, str(v)] for k, v in rows],
                 caption="clock alignment t_log = t_ref + offset + drift (t_ref - pivot) "
                         "(docs/field.md)")


def _sensor_check_block(checks) -> Table | str:
    """The per-IMU sensor-configuration check of run.json (imu, verdict, gain, coherence, message)."""
    if not isinstance(checks, list) or not checks:
        return "Sensor-configuration check: not recorded for this run."
    rows, classes = [], []
    for ch in checks:
        ch = ch if isinstance(ch, dict) else {"message": str(ch)}
        verdict = str(ch.get("verdict", "no verdict"))
        rows.append([str(ch.get("imu", "–")), verdict, _fmt(ch.get("gain"), 4), _fmt(ch.get("coherence"), 4),
                     str(ch.get("message", ""))])
        classes.append(["", CHECK_BANDS.get(verdict, ""), "", "", ""])
    return Table(["IMU", "verdict", "gain", "coherence", "message"], rows, classes,
                 caption="sensor-configuration check per IMU: the gyro against the rate of its own "
                         "accelerometer inclination, as recorded by the run")


def _calibration_block(cal) -> Table | str:
    """The IMU mounting calibration the run applied (run.json log.attrs.calibration, written by
    tcpest calibrate into the boom file): offsets with standard errors, base height, the
    residual of every still pose it was fitted on (docs/calibration.md)."""
    if not isinstance(cal, dict) or "imu_offsets_deg" not in cal:
        return "IMU mounting calibration: none applied (the boom file has no [calibration])."
    se = cal.get("imu_offsets_se_deg") or [None] * len(cal["imu_offsets_deg"])
    rows = [[f"IMU {i} offset / deg", _fmt(v, 4), _fmt(e, 4)]
            for i, (v, e) in enumerate(zip(cal["imu_offsets_deg"], se), 1)]
    rows.append(["TCP IMU offset / deg", _fmt(cal.get("tcp_imu_offset_deg", 0.0), 4),
                 _fmt(cal.get("tcp_imu_offset_se_deg"), 4)])
    for kind in ("roll", "yaw"):  # 3-axis IMUs: out of the boom plane
        vals, errs = cal.get(f"imu_{kind}_deg") or [], cal.get(f"imu_{kind}_se_deg") or []
        rows += [[f"IMU {i} {kind} / deg", _fmt(v, 4), _fmt(errs[i - 1] if errs else None, 4)]
                 for i, v in enumerate(vals, 1)]
        if f"tcp_imu_{kind}_deg" in cal:
            rows.append([f"TCP IMU {kind} / deg", _fmt(cal[f"tcp_imu_{kind}_deg"], 4),
                         _fmt(cal.get(f"tcp_imu_{kind}_se_deg"), 4)])
    rows.append(["base height / m", _fmt(cal.get("base_height_m"), 4),
                 _fmt(cal.get("base_height_se_m"), 4)])
    rows.append(["residual RMS before / after / mm",
                 f"{_fmt(1e3 * cal.get('rms_before_m', math.nan), 3)} / "
                 f"{_fmt(1e3 * cal.get('rms_after_m', math.nan), 3)}", ""])
    for k, p in enumerate(cal.get("pose") or [], 1):
        rows.append([f"pose {k} ({p.get('log', '')} {_fmt(p.get('t_start'), 4)}-"
                     f"{_fmt(p.get('t_end'), 4)} s) residual y / x / mm",
                     f"{_fmt(1e3 * p.get('residual_y_m', math.nan), 3)} / "
                     f"{_fmt(1e3 * p['residual_x_m'], 3) if 'residual_x_m' in p else '–'}", ""])
    files = ", ".join(f.get("name", "") for f in cal.get("file") or [])
    return Table(["IMU mounting calibration", "value", "std. error"], rows,
                 caption=f"applied from {cal.get('source', 'the boom file')} (fitted "
                         f"{cal.get('date', '')} by tcpest {cal.get('version', '')} on "
                         f"{cal.get('poses', '?')} still poses of {files or 'unrecorded files'}); "
                         "every IMU's specific force is rotated by -offset before the pipelines"
                         + (" (3-axis IMUs: by roll and yaw too)" if "imu_roll_deg" in cal
                            or "imu_yaw_deg" in cal else ""))


def _quality_record(data: RunData) -> dict:
    """Gaps, NaN counts, warnings, time base and channel info: from the log, else run.json."""
    meta = data.log.meta if data.log is not None else None
    info = data.log_info
    if meta is not None:
        q = {"gaps": [{"index": g.index, "t_before": g.t_before, "t_after": g.t_after} for g in meta.gaps],
             "nans": meta.nan_counts, "warnings": list(meta.warnings), "time_base": meta.time_base}
    else:
        q = {"gaps": info.get("gaps") or data.run.get("gaps") or [],
             "nans": info.get("nan_counts", data.run.get("nan_counts")),
             "warnings": list(info.get("warnings") or data.run.get("warnings") or []),
             "time_base": info.get("time_base", "")}
    q["channels"] = ((meta.channel_info if meta is not None else info.get("channel_info")) or {}).get("channels") or {}
    return q


def _interval_table(st: dict) -> Table:
    return Table(["quantity", "value"],
                 [["nominal interval / ms", _fmt(1e3 * st.get("nominal_s", math.nan), 4)],
                  ["median / min / max interval / ms", " / ".join(_fmt(1e3 * st.get(k, math.nan), 4)
                                                                  for k in ("median_s", "min_s", "max_s"))],
                  ["rate jitter (std of interval deviation) / ms", _fmt(1e3 * st.get("jitter_std_s", 0), 4)],
                  ["max |interval deviation| / ms", _fmt(1e3 * st.get("jitter_max_abs_s", 0), 4)],
                  ["intervals >= 1.5 nominal", _fmt(st.get("long_intervals", 0))]],
                 caption="rate jitter")


#: Readable column names of the per-channel ingest table.
CHANNEL_COLUMNS = {"samples": "samples", "rate_hz": "rate / Hz", "max_jitter_s": "max jitter / s",
                   "gaps": "gaps", "start": "start / s", "end": "end / s"}


def _channel_table(chinfo: dict) -> Table:
    keys = [k for k in CHANNEL_COLUMNS if any(isinstance(v, dict) and k in v for v in chinfo.values())]
    return Table(["recorded channel"] + [CHANNEL_COLUMNS[k] for k in keys],
                 [[name] + [_fmt(v.get(k), 6) for k in keys] for name, v in chinfo.items()
                  if isinstance(v, dict)],
                 caption="per recorded channel as ingested (max jitter: largest deviation of "
                         "a raw stamp interval from the channel's median period)")


def _gap_table(gaps: list) -> Table:
    rows = []
    for g in gaps:
        g = g if isinstance(g, dict) else {"index": g[0], "t_before": g[1], "t_after": g[2]}
        rows.append([_fmt(g.get("index")), _fmt(g.get("t_before"), 6), _fmt(g.get("t_after"), 6),
                     _fmt(float(g.get("t_after", 0)) - float(g.get("t_before", 0)), 4)])
    return Table(["first sample after", "t before / s", "t after / s", "duration / s"], rows,
                 caption="gaps: every estimator restarts after a gap")


# --- 5 without truth --------------------------------------------------------------------------
def _no_truth_heading(doc: Document, c: ReportContext) -> None:
    s = doc.section("no-truth", "5 Without ground truth")
    s.add("!This log carries no ground truth (no true_y_tcp), so there are no error sections; "
          "instead the pipelines are compared with each other, the TCP movement amplitude is "
          "shown per pumping cycle, and the EKF innovations are checked for consistency.")


def _reference_figures(doc, c: ReportContext) -> None:
    ref = c.ref
    if not (ref and len(c.heights) > 1):
        doc.sections[-1].add("Only one pipeline in this run, so nothing to compare it with.")
        return
    diffs = {p: y - c.yref for p, y in c.heights.items() if p != ref}
    doc.section("pipelines-vs-reference", f"Pipelines against {ref}", 3)
    _fig(doc, "fig-pipelines-vs-reference", f"TCP height of each pipeline minus {ref}",
         c.png(F.error_over_time(c.t, diffs, c.data.warmup, ylabel=f"difference to {ref} / m",
                                 title=f"TCP height minus {ref}")),
         f"reference {ref}: the first of {', '.join(REFERENCE_ORDER)} present in the run")
    _fig(doc, "fig-pipelines-vs-reference-box", f"Distribution of the differences to {ref}",
         c.png(F.error_boxplot({p: d[c.after] for p, d in diffs.items()},
                               ylabel=f"difference to {ref} / m", title=f"TCP height minus {ref}")))


def _cycle_amplitude_figure(doc, c: ReportContext) -> None:
    doc.section("cycle-amplitude", "TCP movement amplitude per pumping cycle", 3)
    if c.f_pump and any(a.size for _, a in c.amps.values()):
        _fig(doc, "fig-cycle-amplitude", "TCP movement amplitude per pumping cycle",
             c.png(F.cycle_amplitude(c.amps, c.f_pump)), f"pumping frequency {c.f_pump:.4g} Hz ({c.pump_src})")
    else:
        doc.sections[-1].add("No pumping frequency found, so no per-cycle amplitude.")


def _nis_or_none(doc, c: ReportContext) -> None:
    if c.nis:
        _nis_blocks(doc, c)
    else:
        doc.section("ekf-innovation", "EKF innovation statistics", 3).add(
            "No EKF pipeline (ekf_attitude, ekf, ekf_rts) in this run, so no innovation "
            "statistics; run with --pipelines including an EKF to get them.")


# --- appendix ---------------------------------------------------------------------------------
def _appendix(doc: Document, c: ReportContext) -> None:
    """Folded: the recording, boom, versions, the run, every parameter and each pipeline's info."""
    data, run = c.data, c.data.run
    doc.section("appendix", "Appendix: log, boom, versions and parameters", folded=True)
    _recording_tables(doc, data)
    doc.section("appendix-boom", "Boom", 3).add(
        _kv_table(readable_rows(run.get("boom") or {}, BOOM_LABELS) or [("boom", "not recorded")], "boom"))
    vers = run.get("versions") or {k: v for k, v in run.items() if "version" in k}
    doc.section("appendix-versions", "Versions", 3).add(
        Table(["package", "version"], [[k, str(v)] for k, v in vers.items()] or [["versions", "not recorded"]]))
    _run_tables(doc, data)
    _parameter_tables(doc, data)


def _recording_tables(doc, data: RunData) -> None:
    s = doc.section("appendix-recording", "Recording", 3)
    log_all = data.log_info
    skip = ("gaps", "warnings", "nan_counts", "sensor_check", "channel_info", "attrs", "units")
    pairs = [(LOG_LABELS.get(k, k.replace("_", " ")), _window_text(v) if k == "window" else v)
             for k, v in log_all.items() if k not in skip]
    if not pairs and data.log is not None:
        pairs = [("log file", data.log.meta.source), ("samples", data.log.n_samples),
                 ("duration / s", data.log.duration), ("rate / Hz", data.log.fs),
                 ("segment IMUs (N)", data.log.n_segments), ("TCP IMU", data.log.has_tcp)]
    s.add(_kv_table(pairs, "recording"))
    units = log_all.get("units") or {}
    cols = (log_all.get("channel_info") or {}).get("columns") or []
    extra = [(f"unit of {k}", v) for k, v in units.items()]
    extra += [("recorded columns", ", ".join(map(str, cols)))] if cols else []
    extra += readable_rows({f"log attribute {k}": v for k, v in (log_all.get("attrs") or {}).items()})
    if extra:
        s.add(_kv_table(extra, "recording details", collapsed=True))


def _window_text(win) -> str:
    if isinstance(win, dict) and {"start", "end"} <= set(win):
        return f"{_fmt(win['start'])} – {_fmt(win['end'])}"
    return _fmt(win)


def _run_tables(doc, data: RunData) -> None:
    run = data.run
    s = doc.section("appendix-run", "Run", 3)
    cmd = run.get("command")
    pairs = [("date", run.get("date")), ("command", " ".join(map(str, cmd)) if isinstance(cmd, list) else cmd),
             ("pipelines", ", ".join(data.pipelines)), ("warm-up / s", data.warmup),
             ("ground truth", run.get("has_truth", data.truth_y is not None))]
    s.add(_kv_table([(k, v) for k, v in pairs if v is not None], "run"))
    rt = run.get("runtime_s") or {}
    if rt:
        s.add(Table(["pipeline", "run time / s"], [[p, _fmt(v, 6)] for p, v in rt.items()],
                    colors=_colors(rt)))


def _parameter_tables(doc, data: RunData) -> None:
    s = doc.section("appendix-parameters", "Every parameter used", 3)
    prm = data.run.get("parameters") or (data.metrics or {}).get("parameters") or {}
    rows = []
    for p, block in prm.items():
        items = readable_rows(block) if isinstance(block, dict) else [("value", block)]
        rows += [[p, k, _fmt(v, 8)] for k, v in items] or [[p, "(none)", "–"]]
    s.add(Table(["pipeline", "parameter", "value"], rows or [["–", "none recorded", "–"]]))
    if data.run.get("info"):
        rows = []
        for p, i in data.run["info"].items():
            items = readable_rows({k: v for k, v in i.items() if k != "parameters"}) if isinstance(i, dict) else []
            rows += [[p, k, _fmt(v, 6)] for k, v in items]
        if rows:
            s.add(Table(["pipeline", "item", "value"], rows, collapsed=True,
                        caption="what each pipeline derived (error dynamics, NIS summary, final states)"))


# ---------------------------------------------------------------------------------------------
def build_report(run_dir, log=None, thresholds=None, force: bool = False, dpi: int = 100,
                 progress: Progress | None = None, reference=None) -> dict:
    """Write report.html, report.md and figures/*.png into the run folder ``run_dir``.

    ``log``: the run's SensorLog (re-read from run.json's path when None); ``reference``: the
    run's Reference (re-read from metrics.json's reference block when None); ``thresholds``: a
    :class:`Thresholds`, a TOML path, or None for the defaults. Existing report files are kept
    unless ``force``. ``progress(done, total, what)`` is called after reading the run folder,
    after each section and figure, and after writing the files (done == total). Returns
    {"html": path, "md": path, "figures": [paths]}.
    """
    run_dir = Path(run_dir)
    th = thresholds if isinstance(thresholds, Thresholds) else load_thresholds(thresholds)
    for name in REPORT_FILES:
        check_writable(run_dir / name, force)
    data = load_run_data(run_dir, log, reference)
    c = report_context(data, th, dpi)
    steps = report_steps(c)
    total = len(steps) + 2
    if progress is not None:
        progress(1, total, "read the run folder")
    doc = _new_document(data)
    _run_steps(doc, c, steps, progress, done=1, total=total)
    figs = doc.figures()
    with atomic_dir(run_dir / "figures", force=True) as tmp:
        for f in figs:
            (tmp / f"{f.id}.png").write_bytes(f.png)
    write_text_atomic(run_dir / "report.md", render_markdown(doc), force)
    write_text_atomic(run_dir / "report.html", render_html(doc), force)
    if progress is not None:
        progress(total, total, "wrote report.html, report.md and figures/")
    return {"html": run_dir / "report.html", "md": run_dir / "report.md",
            "figures": [run_dir / figure_path(f) for f in figs]}
