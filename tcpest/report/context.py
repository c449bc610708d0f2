"""What every section of a run's report reads: the run folder as read back
(:class:`tcpest.runfolder.RunRecord`), the log, and :class:`ReportContext`, the arrays derived
from them once (heights, the statistics window, the reference pipeline of a log without truth,
the pumping frequency, the reference instrument's errors). Never re-runs an estimator.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tcpest.boom import load_boom
from tcpest.conventions import theta_from_specific_force
from tcpest.evaluate.compare import reference_pipeline
from tcpest.evaluate.metrics import error_stats, movement_amplitude, warmup_mask
from tcpest.evaluate.reference_view import ReferenceView, reference_view
from tcpest.io import read_log
from tcpest.report import analysis
from tcpest.report import figures as F
from tcpest.report.thresholds import Thresholds
from tcpest.runfolder import RunRecord, load_run_folder


def load_run_data(run_dir: str | Path, log=None) -> tuple[RunRecord, object, str]:
    """The run folder read back and its log: ``log`` when given, else re-read from run.json's
    path (None, with the reason, when that fails). Not a run folder, or a damaged one: the
    run folder reader's UsageError/InputError."""
    run = load_run_folder(run_dir)
    if log is not None:
        return run, log, ""
    path = run.info.log.source
    if not path:
        return run, None, "the run records no log path, so the raw-sensor panels are omitted"
    p = Path(path)
    if not p.exists():  # a file, or a rosbag2 folder
        return run, None, f"log {p} not found, so the raw-sensor panels are omitted"
    try:
        bsrc = run.info.boom.source
        boom = load_boom(bsrc if bsrc and Path(bsrc).is_file() else None)
        # units, window; the run already passed the sensor check: the report only re-reads
        return run, read_log(p, boom, **{**run.info.log.read_options, "sensor_check": "warn"}), ""
    except Exception as exc:  # noqa: BLE001 - the report still works from the estimates
        return run, None, f"log {p} could not be re-read ({exc}), so the raw-sensor panels are omitted"


@dataclass
class ReportContext:
    """Everything the sections share: the run, the thresholds and the arrays derived once."""

    run: RunRecord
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
    meta: object = None  # LogMeta of the log as passed or re-read (None without)
    log: object = None  # the SensorLog when it matches estimates.csv sample for sample
    log_note: str = ""  # why the raw-sensor panels are missing
    segments: list[int] = field(default_factory=list)  # segments with an inclination figure
    nis: dict = field(default_factory=dict)  # (quantity, pipeline) -> NIS of the EKFs
    amps: dict = field(default_factory=dict)  # name -> (t_mid, amplitude) per pumping cycle
    mean_amp: dict = field(default_factory=dict)  # name -> mean peak-to-peak (m)
    diffs: dict = field(default_factory=dict)  # pipeline -> error_stats of y - yref (m)
    instrument: ReferenceView | None = None  # the reference instrument with its errors
    instrument_note: str = ""  # why the reference-time figures are missing

    @property
    def warmup(self) -> float:
        return self.run.warmup

    @property
    def fs(self) -> float:
        d = np.diff(self.t)
        return 1.0 / float(np.median(d)) if d.size else 1.0

    @property
    def log_name(self) -> str:
        path = self.run.info.log.source or (self.meta.source if self.meta is not None else "")
        return Path(str(path)).name if path else self.run.path.name

    @property
    def n_segments(self) -> int:
        return max(self.run.estimates.n_segments, self.log.n_segments if self.log else 0)

    def diff(self, pipeline: str, quantity: str) -> float | None:
        """rmse, p95_abs or max_abs of a pipeline's height minus the reference pipeline's (m)."""
        return self.diffs[pipeline][quantity] if pipeline in self.diffs else None

    def stat(self, pipeline: str, statistic: str) -> float | None:
        """metrics.json's TCP height statistic of a pipeline (None when missing)."""
        return self.run.metrics.stat(pipeline, statistic) if self.run.metrics else None

    @property
    def has_truth(self) -> bool:
        return self.truth is not None

    @property
    def against_reference(self) -> bool:
        """metrics.json holds the errors against a reference instrument (at its times)."""
        return self.run.reference is not None

    @property
    def has_errors(self) -> bool:
        """Error statistics exist: against truth columns or a reference instrument."""
        return self.has_truth or self.against_reference

    @property
    def error_what(self) -> str:
        """What the errors are taken against, for captions."""
        if self.against_reference:
            n = self.run.metrics.evaluation.n_samples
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


def report_context(run: RunRecord, log, log_note: str, thresholds: Thresholds, dpi: int = 100,
                   reference=None) -> ReportContext:
    """The arrays every section reads: heights, warm-up mask, reference, pumping frequency
    (``log``: the SensorLog or None; ``reference``: the run's Reference, None to re-read it)."""
    est = run.estimates
    t, truth, heights = est.t, est.truth(), est.heights()
    ref = reference_pipeline(heights) or next(iter(heights), None)  # else: the run's first
    yref = heights[ref] if ref else None
    attrs = log.meta.attrs if log is not None else run.info.log.attrs
    params = {"run.json parameters": run.settings.parameters, "log attrs": attrs,
              "metrics.json evaluation": {"f_pump": run.metrics.evaluation.f_pump}
              if run.metrics else {}}
    c = ReportContext(run=run, thresholds=thresholds, dpi=dpi, t=t, truth=truth,
                      after=np.zeros(0, bool), heights=heights, ref=ref, yref=yref,
                      f_pump=None, pump_src="", meta=log.meta if log is not None else None,
                      log=log, log_note=log_note, nis=est.channels(r"nis\d*"))
    c.after = warmup_mask(t, run.warmup, c.log_name)
    c.f_pump, c.pump_src = analysis.find_pump_frequency(params, truth if truth is not None else yref,
                                                        c.fs)
    if log is not None and log.n_samples != t.size:
        c.log = None
        c.log_note = "the log has a different number of samples than estimates.csv; raw panels omitted"
    c.segments = [i for i in range(1, c.n_segments + 1) if inclination_inputs(c, i) is not None]
    if c.f_pump:
        t_start = t[0] + run.warmup
        if truth is not None:
            c.amps["truth"] = analysis.cycle_amplitudes(t, truth, c.f_pump, t_start)
        for p, y in heights.items():
            c.amps[p] = analysis.cycle_amplitudes(t, y, c.f_pump, t_start)
    c.mean_amp = _mean_amplitudes(c)
    c.diffs = {p: error_stats((y - yref)[c.after]) for p, y in heights.items() if p != ref}
    c.instrument, c.instrument_note = reference_view(run, reference)
    return c


def _mean_amplitudes(c: ReportContext) -> dict:
    """Movement amplitude per pipeline (and truth): metrics.json amp_est/amp_true, else computed."""
    t, after = c.t, c.after
    out = {}
    for p, y in c.heights.items():
        v = c.stat(p, "amp_est")
        if v is None and c.f_pump:
            v = movement_amplitude(y[after], t[after], c.f_pump)["mean"]
        out[p] = math.nan if v is None else v
    if c.truth is not None or c.against_reference:
        v = next((x for p in c.heights if (x := c.stat(p, "amp_true")) is not None), None)
        if v is None and c.f_pump and c.truth is not None:
            v = movement_amplitude(c.truth[after], t[after], c.f_pump)["mean"]
        out[c.truth_label] = math.nan if v is None else v
    return out


#: the inclination figure's estimates, in drawing order: pipeline, legend label, caption text,
#: line width, alpha, and whether it sets the y range (an EKF pipeline of the run: drawn, named)
INCLINATION_CURVES = (("accel", r"accel: accelerometer only $\vartheta_{a}$ (eq. 25)",
                       "accelerometer-only inclination (eq. 25)", 0.8, 0.8, True),
                      ("ekf*", None, None, 1.0, 1.0, False),
                      ("observer", r"observer $\hat\vartheta$ (eq. 27)", "observer (eq. 27)", 1.3,
                       1.0, True))


def inclination_inputs(c: ReportContext, i: int) -> dict | None:
    """The arrays of segment i's inclination figure (None when there is nothing to draw):
    ``curves`` (pipeline, label, line width, alpha, theta, sets the y range) in drawing order,
    their caption texts ``drawn``, the truth and the raw sensors."""
    est, log = c.run.estimates, c.log
    curves, drawn = [], []
    for name, label, text, lw, alpha, sets_range in INCLINATION_CURVES:
        names = ([p for p in c.run.pipelines if p.startswith(name[:-1])] if name.endswith("*")
                 else [name])
        for p in names:
            th = est.theta(p, i)
            if th is None and p == "accel" and log is not None:  # the raw sensors' own
                th = theta_from_specific_force(log.f_xi[:, i - 1], log.f_zeta[:, i - 1])
            if th is not None:
                curves.append((p, label or p, lw, alpha, th, sets_range))
                drawn.append(text or p)
    out = {"curves": curves, "drawn": drawn, "theta_true": est.truth(f"theta{i}"),
           "f_xi": log.f_xi[:, i - 1] if log is not None else None,
           "f_zeta": log.f_zeta[:, i - 1] if log is not None else None,
           "omega": log.omega[:, i - 1] if log is not None else None}
    if not curves and out["theta_true"] is None:
        return None
    return out
