"""What every section of a run's report reads: the run folder (and the log) as :class:`RunData`,
and :class:`ReportContext`, the arrays derived from it once (heights, the statistics window,
the reference pipeline of a log without truth, the pumping frequency, the reference
instrument's errors). Never re-runs an estimator.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tcpest.boom import load_boom
from tcpest.conventions import theta_from_specific_force
from tcpest.evaluate.compare import FIELD_REFERENCE as REFERENCE_ORDER  # one list
from tcpest.evaluate.metrics import movement_amplitude, statistics_warmup, warmup_mask
from tcpest.evaluate.reference_view import ReferenceView, reference_block, reference_view
from tcpest.io import read_log
from tcpest.report import analysis
from tcpest.report import figures as F
from tcpest.report.blocks import stat
from tcpest.report.thresholds import Thresholds
from tcpest.runfolder import load_run_folder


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
    c.segments = [i for i in range(1, data.n_segments + 1) if inclination_inputs(c, i) is not None]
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
        v = stat(metrics, p, "amp_est")
        if v is None and c.f_pump:
            v = movement_amplitude(y[after], t[after], c.f_pump)["mean"]
        out[p] = math.nan if v is None else v
    if c.truth is not None or c.against_reference:
        v = next((x for p in c.heights if (x := stat(metrics, p, "amp_true")) is not None), None)
        if v is None and c.f_pump and c.truth is not None:
            v = movement_amplitude(c.truth[after], t[after], c.f_pump)["mean"]
        out[c.truth_label] = math.nan if v is None else v
    return out


def inclination_inputs(c: ReportContext, i: int) -> dict | None:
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
