"""The run folder: its result type, its writer, its reader and every damage check (one owner).

A run folder holds ``estimates.csv`` (t, per pipeline P: y_tcp_P, x_tcp_P, theta{i}_P,
channels {name}_P, e.g. bias{i}_observer; the slew rate ``slew_rate`` and ``slewing`` when the
log has a slew-rate source; truth columns copied), ``metrics.json`` (only with
ground truth), ``estimates.mcap`` (JSON channels /tcpest/estimate/<P>, /tcpest/slew and
/tcpest/truth) and
``run.json`` (everything needed to describe and report the run without re-running it), and
with ``--outputs parquet`` ``estimates.parquet`` (the columns of estimates.csv as float64).
``outputs`` chooses which estimate files are written (at least one); the reader takes
estimates.csv, else estimates.parquet, else estimates.mcap. The writers format whole blocks
of samples at once (:mod:`tcpest.io.numtext`, :mod:`tcpest.io.mcap_bulk`), so memory stays
bounded by a block whatever the log's length.
"""
from __future__ import annotations

import csv
import dataclasses
import datetime as _dt
import io
import json
import platform
import re
import sys
import warnings
from dataclasses import dataclass, field
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import numpy as np
import pandas as pd

from tcpest.boom import Boom, Calibration, CalibrationFile, CalibrationPose
from tcpest.errors import InputError, UsageError
from tcpest.estimate.result import PipelineResult
from tcpest.evaluate.align import Alignment
from tcpest.evaluate.metrics import statistics_warmup
from tcpest.hashing import sha256_of
from tcpest.io.atomic import atomic_dir
from tcpest.io.sensor_check import ImuCheck
from tcpest.io.mcap_bulk import write_json_samples
from tcpest.io.mcap_json import read_series
from tcpest.io.numtext import Text, g10_text, join, repr_text
from tcpest.jsonsafe import JsonTypeError, from_json, json_safe
from tcpest.log import Gap, SensorLog

#: the estimate files a run can write (``--outputs``), and their file names
OUTPUTS = {"csv": "estimates.csv", "mcap": "estimates.mcap", "parquet": "estimates.parquet"}
DEFAULT_OUTPUTS = ("csv", "mcap")
#: samples formatted at a time by the estimate writers (their memory is bounded by a block)
BLOCK = 8192
#: the estimates.mcap topic of the slew channels (slew_rate, slewing)
SLEW_TOPIC = "/tcpest/slew"


@dataclass
class RunResult:
    """Everything one run produced; written by :func:`write_run`."""

    log: SensorLog
    boom: Boom
    pipelines: list[str]
    results: dict[str, PipelineResult]
    metrics: dict | None  # the metrics.json content (None without truth)
    parameters: dict  # every parameter used, per pipeline
    warmup: float  # s
    notes: list[str] = field(default_factory=list)
    signal: dict | None = None  # without truth: signal statistics after the warm-up (flat keys)
    reference: object = None  # tcpest.io.reference.Reference the metrics were taken against
    alignment: object = None  # tcpest.evaluate.align.Alignment of that reference
    slew: object = None  # tcpest.estimate.slew.SlewCompensation applied before the pipelines


def parse_outputs(spec: str | None) -> tuple[str, ...]:
    """``--outputs csv,mcap`` -> ("csv", "mcap"); None -> both. UsageError for unknown names."""
    if spec is None:
        return DEFAULT_OUTPUTS
    names = tuple(dict.fromkeys(s.strip() for s in spec.split(",") if s.strip()))
    bad = [n for n in names if n not in OUTPUTS]
    if bad or not names:
        raise UsageError(f"--outputs {spec!r}: choose one or more of {', '.join(OUTPUTS)} "
                         "(comma-separated)")
    if "parquet" in names and not has_pyarrow():
        raise UsageError("--outputs parquet needs the optional package pyarrow; install it with "
                         "pip install 'tcpest[parquet]' or leave parquet out of --outputs")
    return names


def has_pyarrow() -> bool:
    """Whether the optional parquet writer/reader (pyarrow) is installed."""
    try:
        import pyarrow.parquet  # noqa: F401 - optional extra
    except ImportError:
        return False
    return True


def log_summary(log: SensorLog) -> dict:
    """The "log" block of metrics.json / run.json."""
    return {"source": log.meta.source, "sha256": sha256_of(log.meta.source),
            "format": log.meta.format, "n_samples": log.n_samples, "duration": log.duration,
            "fs": log.fs, "dt": log.dt, "n_segments": log.n_segments,
            "imus": [f"imu{i}" for i in range(1, log.n_segments + 1)]
            + (["tcp"] if log.has_tcp else []),
            "tcp_omega": log.tcp_omega is not None, "truth": sorted(log.truth),
            "gaps": [{"index": g.index, "t_before": g.t_before, "t_after": g.t_after}
                     for g in log.meta.gaps]}


def estimate_columns(run: RunResult) -> dict[str, np.ndarray]:
    """The columns of estimates.csv, in order."""
    cols = {"t": run.log.t}
    for name, r in run.results.items():
        for field_name, arr in result_fields(r).items():
            cols[column_name(field_name, name)] = arr
    cols.update(slew_channels(run))
    cols.update(run.log.truth)
    return cols


def slew_channels(run: RunResult) -> dict[str, np.ndarray]:
    """The run's slew channels (``slew_rate``, ``slewing``; none without a slew rate)."""
    return run.slew.channels() if run.slew is not None else {}


def result_fields(r: PipelineResult) -> dict[str, np.ndarray]:
    """A pipeline's per-sample fields: y_tcp, x_tcp, theta{i}, then its channels."""
    fields = {"y_tcp": r.y_tcp, "x_tcp": r.x_tcp}
    if r.theta is not None:
        fields.update({f"theta{i + 1}": r.theta[:, i] for i in range(r.theta.shape[1])})
    fields.update(r.channels)
    return fields


def _versions() -> dict:
    out = {"python": platform.python_version()}
    for pkg in ("tcpest", "numpy", "scipy", "pandas", "filterpy", "mcap"):
        try:
            out[pkg] = version(pkg)
        except PackageNotFoundError:
            out[pkg] = None
    return out


def run_info(run: RunResult, outputs=DEFAULT_OUTPUTS) -> dict:
    """The run.json content."""
    log, boom = run.log, run.boom
    files = [OUTPUTS[o] for o in OUTPUTS if o in outputs] + ["run.json"]
    return json_safe({
        "tcpest_run": 1,
        "versions": _versions(),
        "date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "command": sys.argv,
        "log": {**log_summary(log), "time_base": log.meta.time_base, "units": log.meta.units,
                "warnings": log.meta.warnings, "nan_counts": log.meta.nan_counts,
                "channel_info": log.meta.channel_info, "attrs": log.meta.attrs,
                "sensor_check": log.meta.sensor_check, "window": log.meta.window},
        "boom": {"source": boom.source, "label": boom.label, "synthetic": boom.synthetic,
                 "base_height": boom.base_height, "segment_lengths": list(boom.segment_lengths),
                 "imu_positions": [boom.imu_fraction(i) for i in range(1, boom.n_segments + 1)],
                 "kinematics": boom.kinematics},
        "pipelines": run.pipelines,
        "parameters": run.parameters,
        "info": {n: r.info for n, r in run.results.items()},
        "runtime_s": {n: r.runtime_s for n, r in run.results.items()},
        "warmup": run.warmup,
        "notes": run.notes,
        "slew": run.slew.info if run.slew is not None else None,
        "has_truth": run.log.has_truth,
        "has_reference": run.reference is not None,
        "reference": reference_info(run),
        "outputs": list(outputs),
        "files": files + (["metrics.json"] if run.metrics is not None else []),
    })


def reference_info(run: RunResult) -> dict | None:
    """run.json's "reference" block: the file, its hash and the alignment (None without)."""
    ref, al = run.reference, run.alignment
    if ref is None:
        return None
    out = {"file": ref.source, "sha256": ref.sha256, "samples_read": ref.n,
           "rate_hz": ref.rate_hz}
    if al is not None:
        out.update(time_offset_s=al.offset_s, drift_ppm=al.drift_ppm, pivot_s=al.pivot_s,
                   method=al.method)
    return out


def mcap_skip_reason(log: SensorLog) -> str | None:
    """Why estimates.mcap cannot be written for this log (None if it can): MCAP log times are
    unsigned nanoseconds, so time stamps before 0 s have no MCAP representation."""
    t = np.asarray(log.t, float)
    if t.size and np.nanmin(t) < 0:
        return (f"{log.meta.source}: estimates.mcap not written: the log's time stamps start at "
                f"{np.nanmin(t):g} s and MCAP log times cannot be negative; shift the log's time "
                "column to t >= 0 to get it (estimates.csv holds the same data)")
    return None


def files_written(run_or_outputs=DEFAULT_OUTPUTS, report: bool = False) -> list[str]:
    """The file names a run folder written with these outputs holds (for output checks)."""
    outputs = run_or_outputs
    names = [OUTPUTS[o] for o in OUTPUTS if o in outputs] + ["run.json", "metrics.json"]
    if report:
        names += ["report.html", "report.md"]
    return names


def _csv_text(v: np.ndarray) -> Text:
    """A column's cells as pandas' ``to_csv(float_format="%.10g")`` writes them: floats with
    10 significant digits, NaN empty; integers and booleans as Python prints them."""
    if v.dtype.kind == "f":
        return g10_text(v, nan=b"")
    cells = [str(x).encode() for x in v.tolist()]
    w = max(map(len, cells), default=0)
    text = Text(np.zeros((len(cells), w), np.uint8), np.zeros((len(cells), w), bool))
    for i, c in enumerate(cells):
        text.chars[i, :len(c)] = np.frombuffer(c, np.uint8)
        text.keep[i, :len(c)] = True
    return text


def write_estimates_csv(path: Path, cols: dict[str, np.ndarray], block: int = BLOCK) -> None:
    """estimates.csv: t exactly (shortest round-trip repr: epoch time stamps need more than 10
    digits), the estimates to 10 significant digits (``%.10g``), NaN as an empty cell; the
    bytes pandas' ``DataFrame.to_csv(index=False, float_format="%.10g")`` writes, formatted
    a block of rows at a time."""
    names = list(cols)
    arrays = [np.asarray(cols[k]) for k in names]
    n = len(arrays[0]) if arrays else 0
    head = io.StringIO()
    csv.writer(head, lineterminator="\n").writerow(names)
    with open(path, "wb") as f:
        f.write(head.getvalue().encode())
        for a in range(0, n, block):
            b = min(a + block, n)
            parts = []
            for name, v in zip(names, arrays):
                parts += [repr_text(v[a:b].astype(float), nonfinite=None) if name == "t"
                          else _csv_text(v[a:b]), b","]
            parts[-1] = b"\n"
            data, _ = join([parts], b - a)
            f.write(data)


def write_estimates_parquet(path: Path, cols: dict[str, np.ndarray]) -> None:
    """estimates.parquet: the columns of estimates.csv at full precision (float64; t exact),
    zstd-compressed, in row groups of 65536 rows (needs the optional pyarrow)."""
    import pyarrow as pa  # optional extra: tcpest[parquet]
    import pyarrow.parquet as pq
    pq.write_table(pa.table({k: np.asarray(v) for k, v in cols.items()}), str(path),
                   compression="zstd", row_group_size=1 << 16)


def estimate_topics(run: RunResult) -> dict[str, dict[str, np.ndarray]]:
    """The topics of estimates.mcap: /tcpest/estimate/<P> (result fields), /tcpest/truth."""
    topics = {f"/tcpest/estimate/{name}": result_fields(r) for name, r in run.results.items()}
    if slew_channels(run):
        topics[SLEW_TOPIC] = slew_channels(run)
    if run.log.truth:
        topics["/tcpest/truth"] = dict(run.log.truth)  # the true_* columns
    return topics


def write_run(run: RunResult, out_dir, force: bool = False, outputs=DEFAULT_OUTPUTS,
              progress=None) -> Path:
    """Write the run folder atomically (either complete or not at all); returns its path.

    ``outputs``: which estimate files ("csv", "mcap", "parquet"). A log with time stamps before
    0 s gets no estimates.mcap (one warning, also in run.json's notes); when that leaves no
    estimate file, estimates.csv is written anyway. ``progress(what)`` is called as each file
    starts.
    """
    out = Path(out_dir)
    outputs = tuple(outputs)
    skip_mcap = mcap_skip_reason(run.log) if "mcap" in outputs else None
    if skip_mcap:
        warnings.warn(skip_mcap, stacklevel=2)
        outputs = tuple(o for o in outputs if o != "mcap") or ("csv",)
    info = run_info(run, outputs)
    if skip_mcap:
        info["notes"] = list(info.get("notes", [])) + [skip_mcap]
    step = progress or (lambda what: None)
    with atomic_dir(out, force) as tmp:
        if "csv" in outputs:
            step("estimates.csv")
            write_estimates_csv(tmp / "estimates.csv", estimate_columns(run))
        if "parquet" in outputs:
            step("estimates.parquet")
            write_estimates_parquet(tmp / "estimates.parquet", estimate_columns(run))
        if run.metrics is not None:
            (tmp / "metrics.json").write_text(json.dumps(json_safe(run.metrics), indent=1) + "\n")
        if "mcap" in outputs:
            step("estimates.mcap")
            write_json_samples(tmp / "estimates.mcap", run.log.t, estimate_topics(run),
                               force=True, metadata={"source": str(run.log.meta.source),
                                                     "pipelines": ",".join(run.pipelines)})
        (tmp / "run.json").write_text(json.dumps(info, indent=1) + "\n")
    return out


# ------------------------------------------------------------------------------ the read model
def column_name(quantity: str, pipeline: str) -> str:
    """The estimates column of a pipeline's per-sample quantity: ``{quantity}_{pipeline}``
    (y_tcp_observer, theta2_ekf, bias1_observer); the one encoding, read and written here."""
    return f"{quantity}_{pipeline}"


@dataclass(frozen=True)
class Estimates:
    """The per-sample columns of a run folder, decoded: per pipeline its quantities, the truth
    columns ``true_*`` and the slew channels (heights in m, angles in rad, rates in rad/s)."""

    frame: pd.DataFrame
    pipelines: tuple[str, ...]  # pipelines with a height column, in run.json's order

    @property
    def t(self) -> np.ndarray:
        return self.column("t")

    def column(self, name: str) -> np.ndarray | None:
        """A column as float64 (None when the folder has none of that name)."""
        return self.frame[name].to_numpy(float) if name in self.frame.columns else None

    def channel(self, quantity: str, pipeline: str) -> np.ndarray | None:
        """Pipeline ``pipeline``'s per-sample ``quantity`` (y_tcp, theta1, bias1, nis, ...)."""
        return self.column(column_name(quantity, pipeline))

    def heights(self) -> dict[str, np.ndarray]:
        """TCP height y_T (m) of every pipeline, in the run's order."""
        return {p: self.channel("y_tcp", p) for p in self.pipelines}

    def theta(self, pipeline: str, i: int) -> np.ndarray | None:
        """Inclination theta_i (rad) of segment i (1-based) by a pipeline."""
        return self.channel(f"theta{i}", pipeline)

    def truth(self, quantity: str = "y_tcp") -> np.ndarray | None:
        """The log's truth column ``true_{quantity}`` (None without it)."""
        return self.column(f"true_{quantity}")

    def channels(self, pattern: str) -> dict[tuple[str, str], np.ndarray]:
        """{(quantity, pipeline): values} of the columns whose quantity matches ``pattern``."""
        out = {}
        for c in self.frame.columns:
            p = next((p for p in sorted(self.pipelines, key=len, reverse=True)
                      if c.endswith("_" + p)), None)
            if p is not None and re.fullmatch(pattern, c[:-len(p) - 1]):
                out[(c[:-len(p) - 1], p)] = self.column(c)
        return out

    @property
    def slewing(self) -> np.ndarray | None:
        """Where the slewing compensation was applied (bool; None without a slew-rate source)."""
        s = self.column("slewing")
        return None if s is None else s > 0.5

    @property
    def n_segments(self) -> int:
        """Segments with an inclination column (of a pipeline or the truth)."""
        found = [int(m.group(1)) for c in self.frame.columns
                 if (m := re.match(r"^(?:true_)?theta(\d+)", c))]
        return max(found, default=0)


def _key(name: str, **kw):
    """A field read from the JSON key ``name`` (dotted: nested) instead of its own name."""
    return field(metadata={"key": name}, **kw)


@dataclass(frozen=True)
class Window:
    """The time window (s) a run cut from the recording."""

    start: float | None = None
    end: float | None = None


@dataclass(frozen=True)
class LogRecord:
    """run.json's "log": the recording the run read and what ingest did (the first twelve
    keys are also metrics.json's "log")."""

    source: str | None = None
    sha256: str | None = None
    format: str | None = None
    n_samples: int | None = None
    duration: float | None = None  # s
    fs: float | None = None  # Hz
    dt: float | None = None  # s
    n_segments: int | None = None
    imus: list[str] = field(default_factory=list)
    tcp_omega: bool | None = None
    truth: list[str] = field(default_factory=list)
    gaps: list[Gap] = field(default_factory=list)
    time_base: str = ""
    units: dict = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    nan_counts: dict[str, int] | None = None  # None: not recorded
    channel_info: dict = field(default_factory=dict)
    attrs: dict = field(default_factory=dict)  # free-form: read_options, calibration, ...
    sensor_check: list[ImuCheck] = field(default_factory=list)
    window: Window | None = None

    @property
    def read_options(self) -> dict:
        """The reader's keywords of the run (units, window, ...), to read the log again."""
        return dict(self.attrs.get("read_options") or {})


@dataclass(frozen=True)
class BoomRecord:
    """run.json's "boom": the boom file of the run."""

    source: str | None = None
    label: str | None = None
    synthetic: bool | None = None
    base_height: float | None = None  # m
    segment_lengths: list[float] = field(default_factory=list)  # m
    imu_positions: list[float] = field(default_factory=list)  # fraction of the segment
    kinematics: str | None = None  # "rigid" | "elastic"


@dataclass(frozen=True)
class RunInfo:
    """What run.json says about the run: versions, date, command, log, boom, notes, files,
    per pipeline what it derived (``pipeline_info``) and its run time."""

    versions: dict[str, str | None] = field(default_factory=dict)
    date: str | None = None
    command: list[str] = field(default_factory=list)
    log: LogRecord = field(default_factory=LogRecord)
    boom: BoomRecord = field(default_factory=BoomRecord)
    pipeline_info: dict[str, dict] = _key("info", default_factory=dict)
    runtime_s: dict[str, float | None] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    has_truth: bool | None = None
    files: list[str] = field(default_factory=list)


@dataclass(frozen=True)
class SlewInterval:
    """One slewing interval: where the compensation was applied (s) and its largest rate."""

    t_start: float
    t_end: float
    max_abs_rate: float | None = None  # rad/s


@dataclass(frozen=True)
class SlewRecord:
    """run.json's "slew": the slewing compensation applied before the pipelines
    (tcpest.estimate.slew, docs/slewing.md#what-a-run-records)."""

    mode: str = "auto"  # --slew auto | on | off
    applied: bool = False
    reason: str | None = None  # why not applied
    source: str | None = None  # gyros, imu, joint, column
    radius_model: str | None = None  # rigid | elastic
    slew_axis_offset_m: float | None = None
    iterations: int | None = None
    converged: bool | None = None
    max_correction_deg: float | None = None  # the largest change of an inclination
    threshold_rad_s: float | None = None  # of the 1-s mean slew rate
    max_abs_rate_rad_s: float | None = None
    fraction_slewing: float | None = None
    slewing_s: float | None = None
    intervals: list[SlewInterval] = field(default_factory=list)


@dataclass(frozen=True)
class RunSettings:
    """How the run was made: pipelines, their parameters, warm-up, kinematics, outputs."""

    pipelines: list[str] = field(default_factory=list)
    parameters: dict[str, dict] = field(default_factory=dict)
    warmup: float | None = None  # s
    kinematics: str | None = _key("boom.kinematics", default=None)
    outputs: list[str] = field(default_factory=list)
    slew: SlewRecord | None = field(default=None, metadata={"partial": True})  # keys vary


@dataclass(frozen=True)
class Evaluation:
    """metrics.json's "evaluation": the window of the statistics."""

    warmup_s: float | None = None
    f_pump: float | None = None  # Hz
    n_samples: int | None = None


@dataclass(frozen=True)
class Dropout:
    """A step of the reference's own clock longer than 3 median steps (s)."""

    t_before: float
    t_after: float


@dataclass(frozen=True)
class AlignmentWindow:
    """One window of the drift fit (offset_s None: not analysed)."""

    t_ref_mid: float | None = None
    offset_s: float | None = None
    used: bool = False


@dataclass(frozen=True)
class AlignmentQuality:
    """How sure the clock alignment is (tcpest.evaluate.align)."""

    peak_corr: float | None = None
    runner_up_lag_s: float | None = None
    runner_up_corr: float | None = None
    margin: float | None = None
    min_margin: float | None = None
    overlap_s: float | None = None
    residual_lag_std_s: float | None = None
    drift: str | None = None
    height: str = "zero_phase_height"
    windows: list[AlignmentWindow] = field(default_factory=list)
    check_status: str | None = _key("check.status", default=None)  # of a given offset: ok, failed
    check_reason: str | None = _key("check.reason", default=None)
    check_offset_s: float | None = _key("check.auto_offset_s", default=None)
    warnings: list[str] = field(default_factory=list)


@dataclass(frozen=True)
class ReferenceRecord:
    """metrics.json's "reference": the instrument's file, the samples used, the alignment's
    quality (the alignment itself: ``RunRecord.alignment``)."""

    time_offset_s: float  # t_log - t_ref at pivot_s
    file: str | None = None
    sha256: str | None = None
    rows: int | None = None
    samples_read: int | None = None
    skipped: int | None = None
    rate_hz: float | None = None
    step_median_s: float | None = _key("step_s.median", default=None)
    step_max_s: float | None = _key("step_s.max", default=None)
    gaps: list[Dropout] = field(default_factory=list)
    noise_m: float | None = None
    samples_used: int | None = None
    samples_in_warmup: int | None = None
    samples_outside_log: int | None = None
    samples_in_log_gaps: int | None = None
    t_log_start: float | None = None
    t_log_end: float | None = None
    quality: AlignmentQuality = field(default_factory=AlignmentQuality)


@dataclass(frozen=True)
class Metrics:
    """metrics.json: per pipeline, quantity (y_tcp, x_tcp, theta{i}) and statistic its value
    (m, rad; None when it could not be computed), the window, the reference."""

    pipelines: dict[str, dict[str, dict[str, float | None]]] = field(default_factory=dict)
    evaluation: Evaluation = field(default_factory=Evaluation)
    reference: ReferenceRecord | None = None
    truth_columns: Metrics | None = None  # against a reference: the log's own truth columns
    notes: list[str] = field(default_factory=list)

    def stat(self, pipeline: str, statistic: str, quantity: str = "y_tcp") -> float | None:
        """One statistic (rmse, dyn_rmse, amp_est, ...) of a pipeline, None when missing."""
        return self.pipelines.get(pipeline, {}).get(quantity, {}).get(statistic)

    @property
    def kind(self) -> str:
        """What the errors are taken against: "reference" (an instrument) or "truth"."""
        return "reference" if self.reference is not None else "truth"


@dataclass(frozen=True)
class RunRecord:
    """A run folder as read back (:func:`load_run_folder`): run.json's info and settings,
    metrics.json, the estimates (None for a metrics-only folder), the statistics window."""

    path: Path
    info: RunInfo
    settings: RunSettings
    metrics: Metrics | None
    estimates: Estimates | None
    warmup: float  # s: the window of every statistic (metrics.json's, else run.json's)
    alignment: Alignment | None = None  # of the reference instrument, as the runner had it
    calibration: Calibration | None = None  # the IMU mounting calibration the run applied
    calibration_source: str = ""  # the boom file it came from
    missing: tuple[str, ...] = ()  # run.json keys the folder lacks (an older tcpest)
    notes: tuple[str, ...] = ()  # what the reader says about the folder

    @property
    def pipelines(self) -> list[str]:
        """The run's pipelines (those with estimates when the folder holds them)."""
        return list(self.estimates.pipelines) if self.estimates is not None \
            else list(self.settings.pipelines)

    @property
    def reference(self) -> ReferenceRecord | None:
        """The reference instrument the statistics were taken against (None without)."""
        return self.metrics.reference if self.metrics is not None else None

    @property
    def group(self) -> tuple[str, str | None] | None:
        """What the errors are measured on: (log SHA-256, reference SHA-256 or None); None
        when the folder records no log SHA-256."""
        sha = self.info.log.sha256
        return (sha, self.reference.sha256 if self.reference else None) if sha else None


def applied_calibration(attrs: dict) -> tuple[Calibration | None, str]:
    """The calibration of run.json's log.attrs (Calibration.summary) and the file it came from."""
    cal = attrs.get("calibration")
    if not isinstance(cal, dict) or "imu_offsets_deg" not in cal:
        return None, ""
    c = from_json(Calibration, cal, "log.attrs.calibration")
    files = tuple(from_json(CalibrationFile, f, "log.attrs.calibration.file") for f in c.file)
    poses = tuple(from_json(CalibrationPose, p, "log.attrs.calibration.pose") for p in c.pose)
    return dataclasses.replace(c, file=files, pose=poses), str(cal.get("source", ""))


# ------------------------------------------------------------------------------------- reading
def _damaged(d: Path, what: str) -> InputError:
    return InputError(f"{d}: damaged run folder ({what}); rerun `tcpest run` with --force")


def check_estimates_frame(d, est, pipelines, what: str = "estimates.csv") -> None:
    """InputError "damaged run folder" unless the estimates (DataFrame ``est``) have the height
    columns of run.json's ``pipelines`` and only numeric content (NaN allowed).

    One line naming the file and the first bad column (and row, for a non-numeric value).
    """
    d = Path(d)
    need = ["t"] + [column_name(q, p) for p in pipelines for q in ("y_tcp", "x_tcp")]
    missing = [c for c in need if c not in est.columns]
    if missing:
        raise _damaged(d, f"{what} lacks column(s) {', '.join(missing)} "
                          f"that run.json's pipelines {', '.join(pipelines)} need")
    for c in est.columns:
        col, boolean = est[c], pd.api.types.is_bool_dtype(est[c])
        if pd.api.types.is_numeric_dtype(col) and not boolean:
            continue
        bad = col.notna() & (boolean or pd.to_numeric(col, errors="coerce").isna())
        if bad.any():
            i = int(np.flatnonzero(bad.to_numpy())[0])
            raise _damaged(d, f"{what}: non-numeric value {str(col.iloc[i])!r} "
                              f"in column {c}, data row {i + 1}")


def _read_csv_estimates(d: Path, est_file: Path):
    with open(est_file, "rb") as fh:
        fh.seek(0, 2)
        size = fh.tell()
        fh.seek(max(0, size - 1))
        last = fh.read(1)
    if size == 0 or last not in (b"\n", b"\r"):
        raise _damaged(d, "estimates.csv ends mid-line, the file was cut short")
    try:
        return pd.read_csv(est_file)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise _damaged(d, f"estimates.csv: {str(exc).strip()}") from None


def _read_mcap_estimates(d: Path, mcap_file: Path):
    """The estimates of estimates.mcap as the columns estimates.csv would hold."""
    try:
        series = read_series(mcap_file)
    except Exception as exc:  # noqa: BLE001 - any failure to read it is damage
        raise _damaged(d, f"estimates.mcap: {exc}") from None
    cols: dict[str, np.ndarray] = {}
    for topic, fields in series.items():
        if "t" in fields and "t" not in cols:
            cols["t"] = np.asarray(fields["t"], float)
        if topic.startswith("/tcpest/estimate/"):
            name = topic.rsplit("/", 1)[-1]
            cols.update({column_name(k, name): np.asarray(v, float) for k, v in fields.items() if k != "t"})
    for topic, fields in series.items():
        if topic in ("/tcpest/truth", SLEW_TOPIC):
            cols.update({k: np.asarray(v, float) for k, v in fields.items() if k != "t"})
    return pd.DataFrame(cols)


def _read_parquet_estimates(d: Path, path: Path):
    if not has_pyarrow():
        raise UsageError(f"{d}: the run folder holds its estimates only as estimates.parquet, "
                         "which needs the optional package pyarrow; pip install 'tcpest[parquet]'")
    try:
        return pd.read_parquet(path)
    except Exception as exc:  # noqa: BLE001 - any failure to read it is damage
        raise _damaged(d, f"estimates.parquet: {str(exc).strip()}") from None


_READERS = {"estimates.csv": _read_csv_estimates, "estimates.parquet": _read_parquet_estimates,
            "estimates.mcap": _read_mcap_estimates}  # in order of preference


def _json(d: Path, path: Path):
    try:
        return json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise _damaged(d, f"{path.name}: {exc}") from None


def load_run_folder(run_dir, need_estimates: bool = True) -> RunRecord:
    """Read a run folder back into a :class:`RunRecord` (one owner: written by :func:`write_run`).

    Checked for damage (InputError "damaged run folder", exit 2): unreadable JSON or a value
    of the wrong kind in it; estimates cut short, with another sample count than run.json,
    without the columns of run.json's pipelines or with non-numeric cells. The estimates come
    from estimates.csv, else estimates.parquet, else estimates.mcap (``--outputs`` without
    csv). Without ``need_estimates`` a folder with metrics.json but no estimates (the committed
    example reports) loads metrics-only, with ``estimates`` None. Keys a folder of an older
    tcpest lacks take their defaults and are named in ``missing`` and ``notes``.
    """
    d = Path(run_dir)
    if not d.exists():
        raise UsageError(f"{d}: run folder not found; create it with tcpest run")
    if not d.is_dir():
        raise UsageError(f"{d}: is a file, not a run folder; pass the folder tcpest run wrote")
    what = next((name for name in _READERS if (d / name).is_file()), None)
    run_file, met_file = d / "run.json", d / "metrics.json"
    if what is None:
        if need_estimates or not met_file.is_file():
            raise UsageError(f"{d}: not a run folder (no estimates.csv); create one with tcpest run")
    elif not run_file.is_file():
        raise _damaged(d, f"{what} without run.json")
    run = _json(d, run_file) if run_file.is_file() else {}
    metrics = _json(d, met_file) if met_file.is_file() else None
    missing: list[str] = []
    try:
        info = from_json(RunInfo, run, "", missing)
        settings = from_json(RunSettings, run, "", missing)
        cal, cal_source = applied_calibration(info.log.attrs)
    except JsonTypeError as exc:
        raise _damaged(d, f"run.json: {exc}") from None
    try:
        met = None if metrics is None else from_json(Metrics, metrics)
        al = Alignment.from_summary(metrics["reference"]) if met and met.reference else None
    except (JsonTypeError, TypeError, ValueError) as exc:
        raise _damaged(d, f"metrics.json: {exc}") from None
    warmup, note = statistics_warmup(settings.warmup, met.evaluation.warmup_s if met else None)
    notes = [note] if note else []
    missing = list(dict.fromkeys(missing))
    if missing and run:
        notes.append(f"run.json lacks {', '.join(missing)} (written by an older tcpest): "
                     "shown as not recorded")
    est = None if what is None else _estimates(d, what, settings.pipelines, info.log.n_samples)
    return RunRecord(path=d, info=info, settings=settings, metrics=met, estimates=est,
                     warmup=warmup, alignment=al, calibration=cal, calibration_source=cal_source,
                     missing=tuple(missing), notes=tuple(notes))


def _estimates(d: Path, what: str, pipelines: list[str], n_samples: int | None) -> Estimates:
    """The estimates file ``what`` read and checked against run.json (rows, columns, numbers)."""
    frame = _READERS[what](d, d / what)
    if "t" not in frame.columns:
        raise _damaged(d, f"{what} has no t column")
    if n_samples is not None and len(frame) != n_samples:
        raise _damaged(d, f"{what} has {len(frame)} rows, run.json records {n_samples} samples")
    check_estimates_frame(d, frame, pipelines, what)
    prefix = column_name("y_tcp", "")
    found = [p for p in pipelines if column_name("y_tcp", p) in frame.columns] or \
        [c[len(prefix):] for c in frame.columns if c.startswith(prefix)]
    return Estimates(frame, tuple(found))
