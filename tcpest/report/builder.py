"""Build the report of one run folder: ``report.html``, ``report.md`` + ``figures/*.png``.

Reads what ``tcpest run`` wrote (estimates.csv, metrics.json, run.json via
:func:`tcpest.runner.load_run`) and, for the raw-sensor panels, the log itself (passed in, or
re-read from the path in run.json). Never re-runs an estimator.
"""
from __future__ import annotations

import datetime as _dt
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tcpest.errors import InputError
from tcpest.io.atomic import atomic_dir, check_writable, write_text_atomic
from tcpest.report import analysis
from tcpest.report.document import Document, Figure, Table
from tcpest.report.thresholds import Thresholds, load_thresholds

#: Key figures of the TCP height error shown in the table, in this order.
KEY_METRICS = ("rmse", "dyn_rmse", "max_abs", "p95_abs", "bias")
#: Reference pipeline for logs without truth: the first of these present in the run.
from tcpest.evaluate.compare import FIELD_REFERENCE as REFERENCE_ORDER  # noqa: E402  (one list)
REPORT_FILES = ("report.html", "report.md", "figures")
#: Readable names of the run.json "log" keys in the header.
LOG_LABELS = {"source": "log file", "sha256": "SHA-256", "format": "format", "n_samples": "samples",
              "duration": "duration / s", "fs": "rate / Hz", "dt": "sample period / s",
              "n_segments": "segment IMUs (N)", "imus": "IMUs", "tcp_omega": "TCP gyro",
              "truth": "ground-truth columns", "time_base": "time base"}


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
    def log_name(self) -> str:
        info = self.run.get("log", {}) if isinstance(self.run.get("log"), dict) else {}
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


def load_run_data(run_dir: str | Path, log=None) -> RunData:
    """Load a run folder; re-read the log from run.json's path when ``log`` is None.

    InputError "damaged run folder" when estimates.csv does not hold run.json's sample count.
    """
    from tcpest.runfolder import load_run_folder
    run_dir = Path(run_dir)
    # not a run folder, or damaged (estimates cut short, ...): refused by the run folder's reader
    loaded = load_run_folder(run_dir)
    est, run = loaded["estimates"], loaded.get("run") or {}
    pipelines = [p for p in (run.get("pipelines") or []) if f"y_tcp_{p}" in est.columns] \
        or _pipelines_from_columns(est.columns)
    data = RunData(run_dir=run_dir, estimates=est, metrics=loaded.get("metrics"), run=run,
                   pipelines=pipelines, warmup=float(run.get("warmup", 20.0) or 0.0))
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
    if not p.is_file():
        return None, f"log {p} not found, so the raw-sensor panels are omitted"
    try:
        from tcpest.boom import load_boom
        from tcpest.io import read_log
        boom_info = run.get("boom") if isinstance(run.get("boom"), dict) else {}
        bsrc = boom_info.get("source") or boom_info.get("path")
        boom = load_boom(bsrc if bsrc and Path(str(bsrc)).is_file() else None)
        return read_log(p, boom), ""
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


def _flatten(d, prefix="") -> list[tuple[str, object]]:
    out = []
    if isinstance(d, dict):
        for k, v in d.items():
            key = f"{prefix}.{k}" if prefix else str(k)
            if isinstance(v, dict) and v:
                out += _flatten(v, key)
            elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
                for i, x in enumerate(v):
                    out += _flatten(x, f"{key}[{i}]")
            else:
                out.append((key, v))
    else:
        out.append((prefix, d))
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
def assemble(data: RunData, thresholds: Thresholds, dpi: int = 100) -> Document:
    """The report document of a run (sections in the order of issue 7)."""
    from tcpest.report import figures as F

    t = data.t
    truth = data.truth_y
    has_truth = truth is not None
    after = t >= t[0] + data.warmup
    heights = {p: data.col(f"y_tcp_{p}") for p in data.pipelines}
    params = {"run.json parameters": data.run.get("parameters", {}),
              "log attrs": (data.log.meta.attrs if data.log is not None
                            else (data.run.get("log") or {}).get("attrs", {})),
              "metrics.json evaluation": (data.metrics or {}).get("evaluation", {})}
    f_pump, pump_src = analysis.find_pump_frequency(
        params, truth if has_truth else _reference_height(data, heights)[1], data.fs)

    doc = Document(title=f"tcpest report: {data.log_name}",
                   subtitle=f"run folder {data.run_dir.name} · report generated "
                            f"{_dt.datetime.now(_dt.timezone.utc).strftime('%Y-%m-%d %H:%M UTC')}")
    png = lambda fig: F.to_png(fig, dpi)

    # 1 header ----------------------------------------------------------------------------
    s = doc.section("header", "1 Log, boom, versions and parameters")
    log_all = data.run.get("log") or {}
    details = ("channel_info", "attrs", "units")
    log_info = {k: v for k, v in log_all.items()  # gaps, warnings, NaNs: under data quality
                if k not in ("gaps", "warnings", "nan_counts") + details}
    log_pairs = [(LOG_LABELS.get(k, k), v) for k, v in log_info.items()]
    if not log_pairs and data.log is not None:
        log_pairs = [("log file", data.log.meta.source), ("samples", data.log.n_samples),
                     ("duration / s", data.log.duration), ("rate / Hz", data.log.fs),
                     ("segment IMUs (N)", data.log.n_segments), ("TCP IMU", data.log.has_tcp)]
    s.add(_kv_table(log_pairs, "recording"))
    if any(k in log_all for k in details):
        s.add(_kv_table(_flatten({k: log_all[k] for k in details if k in log_all}, "log"),
                        "recording details", collapsed=True))
    s.add(_kv_table(_flatten(data.run.get("boom", {}), "boom"), "boom"))
    vers = data.run.get("versions") or {k: v for k, v in data.run.items() if "version" in k}
    s.add(_kv_table(_flatten(vers, "versions") or [("versions", "not recorded in run.json")], "versions"))
    skip = ("log", "boom", "parameters", "info", "versions", "notes", "files", "tcpest_run")
    other = [(k, " ".join(map(str, v)) if k == "command" and isinstance(v, list) else v)
             for k, v in data.run.items() if k not in skip and "version" not in k]
    s.add(_kv_table(_flatten(dict(other)), "run"))
    prm = data.run.get("parameters") or (data.metrics or {}).get("parameters") or {}
    s.add(f"Pipelines: {', '.join(data.pipelines)}.")
    s.add(_kv_table(_flatten(prm) or [("parameters", "none recorded")], "every parameter used", digits=8))
    if data.run.get("info"):
        info = {p: {k: v for k, v in i.items() if k != "parameters"} if isinstance(i, dict) else i
                for p, i in data.run["info"].items()}
        s.add(_kv_table(_flatten(info), "pipeline info (error dynamics etc.)", digits=6, collapsed=True))
    for n in data.run.get("notes", []) or []:
        s.add(f"Note: {n}")

    # 2 key figures ---------------------------------------------------------------------------
    s = doc.section("key-figures", "2 Key figures")
    amps = {}
    if f_pump:
        t_start = t[0] + data.warmup
        if has_truth:
            amps["truth"] = analysis.cycle_amplitudes(t, truth, f_pump, t_start)
        for p, y in heights.items():
            amps[p] = analysis.cycle_amplitudes(t, y, f_pump, t_start)
    mean_amp = _mean_amplitudes(data, heights, truth, after, f_pump)
    if has_truth and data.metrics:
        s.add(_key_table(data, thresholds, mean_amp))
        s.add(f"Bands ({thresholds.source}): green up to the first value, orange up to the second, "
              f"red above (m): " + "; ".join(f"{k} {v[0]:g}/{v[1]:g}" for k, v in thresholds.as_dict().items())
              + ". Statistics skip the first "
              f"{data.warmup:g} s (warm-up). dyn_*: error after the high-pass s/(s + w_HP) of eq. (21).")
    else:
        why = ("!No ground truth: the log has no true_y_tcp column (a field recording), so no error "
               "statistics can be computed; the sections below compare the pipelines with each other "
               "instead (section 5).") if not has_truth else "!metrics.json is missing from the run folder."
        s.add(why)
        ref, yref = _reference_height(data, heights)
        rows = []
        for p, y in heights.items():
            q = analysis.abs_error_quantiles((y - yref)[after]) if ref and p != ref else {}
            rows.append([p, _cm(mean_amp.get(p)), _cm(q.get("rms")), _cm(q.get("p95_abs")), _cm(q.get("max_abs"))])
        s.add(Table(["pipeline", "amplitude / cm", f"rms diff. to {ref} / cm", "p95 |diff| / cm",
                     "max |diff| / cm"], rows,
                    caption="amplitude: mean peak-to-peak TCP height per pumping window "
                            "(tcpest.evaluate.metrics.movement_amplitude), after the warm-up"))
    if f_pump:
        s.add(f"Pumping frequency {f_pump:.4g} Hz ({pump_src}); movement amplitude = mean "
              f"peak-to-peak of y_T over the complete pumping windows after the warm-up.")
    else:
        s.add("Pumping frequency unknown (no run parameter and no spectral peak), so no amplitudes.")

    # 3 figures ------------------------------------------------------------------------------
    doc.section("figures", "3 Figures")
    title = "TCP height, truth against the pipelines" if has_truth else "TCP height of the pipelines"
    _fig(doc, "fig-tcp-height", title, png(F.tcp_height(t, heights, truth, data.warmup)),
         "Paper Fig. 8, 12, 14: rigid-body kinematics (eq. 22-24) of each pipeline's inclinations; "
         "shaded: warm-up.")
    _inclination_figures(doc, data, png)
    if has_truth:
        errors = {p: y - truth for p, y in heights.items()}
        _fig(doc, "fig-error-time", "TCP height error over time",
             png(F.error_over_time(t, errors, data.warmup)), "estimate minus truth")
        _fig(doc, "fig-error-box", "TCP height error distribution per pipeline",
             png(F.error_boxplot({p: e[after] for p, e in errors.items()})),
             f"after the {data.warmup:g} s warm-up")
        spectra = {f"{p} error": analysis.welch_psd(e[after], data.fs) for p, e in errors.items()}
        movement = analysis.welch_psd(truth[after], data.fs)
    else:
        spectra = {f"{p} height": analysis.welch_psd(y[after], data.fs) for p, y in heights.items()}
        movement = None
    note = "" if pump_src.startswith("stated") else " (estimated)"
    _fig(doc, "fig-psd", "Power spectral density of the TCP movement and the errors" if has_truth
         else "Power spectral density of the TCP movement per pipeline",
         png(F.psd(spectra, f_pump, note, movement, fmax=min(10.0, data.fs / 2))),
         "after the warm-up, mean removed")
    biases = data.channels_matching(r"bias\d+")
    if biases:
        per_seg: dict[int, dict[str, np.ndarray]] = {}
        for c, v in biases.items():
            m = re.match(r"bias(\d+)_(.+)", c)
            per_seg.setdefault(int(m.group(1)), {})[m.group(2)] = v
        _fig(doc, "fig-gyro-bias", "Gyro bias estimates over time",
             png(F.bias_over_time(t, dict(sorted(per_seg.items())), data.warmup)),
             "observer state b_g (eq. 27b) per segment and any EKF bias states")
    else:
        doc.sections[-1].add("No pipeline in this run estimates a gyro bias (run observer or an EKF).")
    nis = data.channels_matching(r"nis\d*")
    if has_truth and nis:
        _nis_blocks(doc, data, nis, png)

    # 4 data quality -------------------------------------------------------------------------
    _data_quality(doc, data, png)

    # 5 without truth ------------------------------------------------------------------------
    if not has_truth:
        s = doc.section("no-truth", "5 Without ground truth")
        s.add("!This log carries no ground truth (no true_y_tcp), so there are no error sections; "
              "instead the pipelines are compared with each other, the TCP movement amplitude is "
              "shown per pumping cycle, and the EKF innovations are checked for consistency.")
        ref, yref = _reference_height(data, heights)
        if ref and len(heights) > 1:
            diffs = {p: y - yref for p, y in heights.items() if p != ref}
            doc.section("pipelines-vs-reference", f"Pipelines against {ref}", 3)
            _fig(doc, "fig-pipelines-vs-reference", f"TCP height of each pipeline minus {ref}",
                 png(F.error_over_time(t, diffs, data.warmup, ylabel=f"difference to {ref} in m",
                                       title=f"TCP height minus {ref}")),
                 f"reference {ref}: the first of {', '.join(REFERENCE_ORDER)} present in the run")
            _fig(doc, "fig-pipelines-vs-reference-box", f"Distribution of the differences to {ref}",
                 png(F.error_boxplot({p: d[after] for p, d in diffs.items()},
                                     ylabel=f"difference to {ref} in m",
                                     title=f"TCP height minus {ref}")))
        else:
            doc.sections[-1].add("Only one pipeline in this run, so nothing to compare it with.")
        doc.section("cycle-amplitude", "TCP movement amplitude per pumping cycle", 3)
        if f_pump and any(a.size for _, a in amps.values()):
            _fig(doc, "fig-cycle-amplitude", "TCP movement amplitude per pumping cycle",
                 png(F.cycle_amplitude(amps, f_pump)), f"pumping frequency {f_pump:.4g} Hz ({pump_src})")
        else:
            doc.sections[-1].add("No pumping frequency found, so no per-cycle amplitude.")
        if nis:
            _nis_blocks(doc, data, nis, png)
        else:
            doc.section("ekf-innovation", "EKF innovation statistics", 3).add(
                "No EKF pipeline (ekf_attitude, ekf, ekf_rts) in this run, so no innovation "
                "statistics; run with --pipelines including an EKF to get them.")
    return doc


def _fig(doc, fid, title, png, caption=""):
    doc.sections[-1].add(Figure(fid, title, png, caption))


def _reference_height(data, heights):
    for p in REFERENCE_ORDER:
        if p in heights:
            return p, heights[p]
    if heights:
        p = next(iter(heights))
        return p, heights[p]
    return None, None


def _mean_amplitudes(data, heights, truth, after, f_pump) -> dict:
    """Movement amplitude per pipeline (and truth): metrics.json amp_est/amp_true, else computed."""
    from tcpest.evaluate.metrics import movement_amplitude
    t = data.t
    out = {}
    for p, y in heights.items():
        v = _stat(data.metrics, p, "amp_est")
        if v is None and f_pump:
            v = movement_amplitude(y[after], t[after], f_pump)["mean"]
        out[p] = math.nan if v is None else v
    if truth is not None:
        v = next((x for p in heights if (x := _stat(data.metrics, p, "amp_true")) is not None), None)
        if v is None and f_pump:
            v = movement_amplitude(truth[after], t[after], f_pump)["mean"]
        out["truth"] = math.nan if v is None else v
    return out


def _key_table(data, thresholds, mean_amp) -> Table:
    rows, classes = [], []
    vals = {p: [_stat(data.metrics, p, m) for m in KEY_METRICS] for p in data.pipelines}
    ranked = [p for p in data.pipelines if vals[p][0] is not None]
    best = min(ranked, key=lambda p: vals[p][0]) if ranked else None
    col_best = []
    for j, m in enumerate(KEY_METRICS):
        cand = [(abs(vals[p][j]), p) for p in data.pipelines if vals[p][j] is not None]
        col_best.append(min(cand)[1] if cand else None)
    for p in data.pipelines:
        row = [p + (" ★ best" if p == best else "")]
        cls = ["best" if p == best else ""]
        for j, m in enumerate(KEY_METRICS):
            row.append(_cm(vals[p][j]))
            band = thresholds.band(m, vals[p][j]) or ""
            cls.append((band + (" best" if col_best[j] == p else "")).strip())
        row.append(_cm(mean_amp.get(p)))
        cls.append("")
        rows.append(row)
        classes.append(cls)
    if "truth" in mean_amp:
        rows.append(["truth"] + ["–"] * len(KEY_METRICS) + [_cm(mean_amp["truth"])])
        classes.append([""] * (len(KEY_METRICS) + 2))
    return Table(["pipeline"] + [f"{m} / cm" for m in KEY_METRICS] + ["amplitude / cm"], rows, classes,
                 caption="TCP height error y_T (estimate minus truth); ★ lowest rmse, bold: best in "
                         "its column (|bias| for bias); amplitude: mean peak-to-peak per pumping "
                         "window (metrics.json amp_est / amp_true)")


def _inclination_figures(doc, data, png):
    from tcpest.report import figures as F
    from tcpest.conventions import theta_from_specific_force
    t = data.t
    log = data.log
    if log is not None and log.n_samples != t.size:
        log = None
        data.log_note = "the log has a different number of samples than estimates.csv; raw panels omitted"
    if data.log_note:
        doc.sections[-1].add(f"Inclination figures: {data.log_note}.")
    for i in range(1, data.n_segments + 1):
        th_acc = data.col(f"theta{i}_accel")
        if th_acc is None and log is not None:
            th_acc = theta_from_specific_force(log.f_xi[:, i - 1], log.f_zeta[:, i - 1])
        th_obs = data.col(f"theta{i}_observer")
        extra = {p: data.col(f"theta{i}_{p}") for p in data.pipelines
                 if p.startswith("ekf") and data.col(f"theta{i}_{p}") is not None}
        th_true = data.col(f"true_theta{i}")
        if all(a is None for a in (th_acc, th_obs, th_true)) and not extra:
            continue
        fx = log.f_xi[:, i - 1] if log is not None else None
        fz = log.f_zeta[:, i - 1] if log is not None else None
        om = log.omega[:, i - 1] if log is not None else None
        _fig(doc, f"fig-inclination-seg{i}", f"Segment {i}: inclination, accelerations and angular rate",
             png(F.segment_inclination(t, i, th_acc, th_obs, th_true, fx, fz, om, data.warmup, extra)),
             "paper Fig. 10/11: accelerometer-only inclination (eq. 25), observer (eq. 27), truth; "
             "beneath the measured specific forces and gyro rate")


def _nis_blocks(doc, data, nis, png):
    """EKF innovation statistics: the EKF's own NIS summary (run.json info) and running means."""
    from tcpest.report import figures as F
    s = doc.section("ekf-innovation", "EKF innovation statistics", 3)
    info = data.run.get("info") or {}
    rows, norm, dofs = [], {}, []
    w = max(1, int(round(10.0 * data.fs)))
    for c, v in nis.items():
        p = next(q for q in sorted(data.pipelines, key=len, reverse=True) if c.endswith("_" + q))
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
                caption="normalised innovation squared over the whole log (tcpest.estimate.ekf."
                        "nis_summary); a consistent filter has mean NIS = dof and 95 % of samples "
                        "inside the per-sample chi-square interval"))
    band = analysis.nis_window_band(w, float(np.mean(dofs))) if dofs else None
    _fig(doc, "fig-nis", "EKF normalised innovation squared over time",
         png(F.nis_over_time(data.t, norm, band)), "running mean over 10 s of NIS / dof")


def _data_quality(doc, data, png):
    from tcpest.report import figures as F
    s = doc.section("data-quality", "4 Data quality")
    t = data.t
    meta = data.log.meta if data.log is not None else None
    dt_nom = meta.dt if meta is not None else None
    st = analysis.sample_interval_stats(t, dt_nom)
    _fig(doc, "fig-sample-intervals", "Sample-interval histogram",
         png(F.sample_intervals(np.diff(t), st.get("nominal_s", 0.01))),
         "intervals of the time base the estimators ran on; gaps appear as long intervals")
    s.add(Table(["quantity", "value"],
                [["nominal interval / ms", _fmt(1e3 * st.get("nominal_s", math.nan), 4)],
                 ["median / min / max interval / ms", " / ".join(_fmt(1e3 * st.get(k, math.nan), 4)
                                                                 for k in ("median_s", "min_s", "max_s"))],
                 ["rate jitter (std of interval deviation) / ms", _fmt(1e3 * st.get("jitter_std_s", 0), 4)],
                 ["max |interval deviation| / ms", _fmt(1e3 * st.get("jitter_max_abs_s", 0), 4)],
                 ["intervals >= 1.5 nominal", _fmt(st.get("long_intervals", 0))]],
                caption="rate jitter"))
    if meta is not None:
        gaps = [{"index": g.index, "t_before": g.t_before, "t_after": g.t_after} for g in meta.gaps]
        nans, warns = meta.nan_counts, list(meta.warnings)
        tb = meta.time_base
    else:
        info = data.run.get("log") if isinstance(data.run.get("log"), dict) else {}
        gaps = info.get("gaps") or data.run.get("gaps") or []
        nans = info.get("nan_counts", data.run.get("nan_counts"))
        warns = list(info.get("warnings") or data.run.get("warnings") or [])
        tb = info.get("time_base", "")
    if tb:
        s.add(f"Time base: {tb}")
    chinfo = ((meta.channel_info if meta is not None else (data.run.get("log") or {}).get("channel_info"))
              or {}).get("channels") or {}
    if chinfo:
        keys = [k for k in ("samples", "rate_hz", "max_jitter_s", "gaps", "start", "end")
                if any(isinstance(v, dict) and k in v for v in chinfo.values())]
        s.add(Table(["recorded channel"] + keys,
                    [[name] + [_fmt(v.get(k), 6) for k in keys] for name, v in chinfo.items()
                     if isinstance(v, dict)],
                    caption="per recorded channel as ingested (max_jitter_s: largest deviation of "
                            "a raw stamp interval from the channel's median period)"))
    if gaps:
        rows = []
        for g in gaps:
            g = g if isinstance(g, dict) else {"index": g[0], "t_before": g[1], "t_after": g[2]}
            rows.append([_fmt(g.get("index")), _fmt(g.get("t_before"), 6), _fmt(g.get("t_after"), 6),
                         _fmt(float(g.get("t_after", 0)) - float(g.get("t_before", 0)), 4)])
        s.add(Table(["first sample after", "t before / s", "t after / s", "duration / s"], rows,
                    caption="gaps: every estimator restarts after a gap"))
    else:
        s.add("Gaps: none.")
    nz = {k: v for k, v in (nans or {}).items() if v}
    if nz:
        s.add(Table(["channel", "NaN/inf samples"], [[k, _fmt(v)] for k, v in nz.items()],
                    caption="NaN counts per channel"))
    else:
        s.add("NaN counts: none in any channel." if nans is not None else "NaN counts: not recorded.")
    if warns:
        s.add(Table(["plausibility / ingest warning"], [[w] for w in warns]))
    else:
        s.add("Plausibility warnings from ingest: none.")


# ---------------------------------------------------------------------------------------------
def build_report(run_dir, log=None, thresholds=None, force: bool = False, dpi: int = 100) -> dict:
    """Write report.html, report.md and figures/*.png into the run folder ``run_dir``.

    ``log``: the run's SensorLog (re-read from run.json's path when None); ``thresholds``: a
    :class:`Thresholds`, a TOML path, or None for the defaults. Existing report files are kept
    unless ``force``. Returns {"html": path, "md": path, "figures": [paths]}.
    """
    run_dir = Path(run_dir)
    th = thresholds if isinstance(thresholds, Thresholds) else load_thresholds(thresholds)
    for name in REPORT_FILES:
        check_writable(run_dir / name, force)
    data = load_run_data(run_dir, log)
    doc = assemble(data, th, dpi)
    from tcpest.report.html import render_html
    from tcpest.report.markdown import figure_path, render_markdown
    figs = doc.figures()
    with atomic_dir(run_dir / "figures", force=True) as tmp:
        for f in figs:
            (tmp / f"{f.id}.png").write_bytes(f.png)
    write_text_atomic(run_dir / "report.md", render_markdown(doc), force)
    write_text_atomic(run_dir / "report.html", render_html(doc), force)
    return {"html": run_dir / "report.html", "md": run_dir / "report.md",
            "figures": [run_dir / figure_path(f) for f in figs]}

