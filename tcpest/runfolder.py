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
import datetime as _dt
import io
import json
import platform
import sys
import warnings
from dataclasses import dataclass, field
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import numpy as np
import pandas as pd

from tcpest.boom import Boom
from tcpest.errors import InputError, UsageError
from tcpest.estimate.result import PipelineResult
from tcpest.hashing import sha256_of
from tcpest.io.atomic import atomic_dir
from tcpest.io.mcap_bulk import write_json_samples
from tcpest.io.mcap_json import read_series
from tcpest.io.numtext import Text, g10_text, join, repr_text
from tcpest.jsonsafe import json_safe
from tcpest.log import SensorLog

#: the estimate files a run can write (``--outputs``), and their file names
OUTPUTS = {"csv": "estimates.csv", "mcap": "estimates.mcap", "parquet": "estimates.parquet"}
DEFAULT_OUTPUTS = ("csv", "mcap")
#: every file a run folder may hold (besides a report), in the order of run.json's "files"
RUN_FILES = ("estimates.csv", "estimates.mcap", "estimates.parquet", "run.json", "metrics.json")
#: samples formatted at a time by the estimate writers (their memory is bounded by a block)
BLOCK = 8192
REPORT_FILES = ("report.html", "report.md", "figures")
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


def file_sha256(path) -> str | None:
    """SHA-256 of a log file or rosbag2 folder (None for an in-memory log)."""
    return sha256_of(path)


def log_summary(log: SensorLog) -> dict:
    """The "log" block of metrics.json / run.json."""
    return {"source": log.meta.source, "sha256": file_sha256(log.meta.source),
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
            cols[f"{field_name}_{name}"] = arr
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


# ------------------------------------------------------------------------------------- reading
def _damaged(d: Path, what: str) -> InputError:
    return InputError(f"{d}: damaged run folder ({what}); rerun `tcpest run` with --force")


def expected_estimate_columns(run: dict) -> list[str] | None:
    """The y_tcp_P / x_tcp_P columns the estimates must hold for run.json's pipelines
    (None when run.json records no pipeline list)."""
    pipes = run.get("pipelines") if isinstance(run, dict) else None
    if not isinstance(pipes, list) or not all(isinstance(p, str) for p in pipes):
        return None
    return ["t"] + [f"{q}_{p}" for p in pipes for q in ("y_tcp", "x_tcp")]


def check_estimates_frame(d, est, run: dict, what: str = "estimates.csv") -> None:
    """InputError "damaged run folder" unless the estimates (DataFrame ``est``) have the columns
    run.json's pipelines need and only numeric content (NaN allowed).

    One line naming the file and the first bad column (and row, for a non-numeric value).
    """
    d = Path(d)
    need = expected_estimate_columns(run)
    if need is not None:
        missing = [c for c in need if c not in est.columns]
        if missing:
            raise _damaged(d, f"{what} lacks column(s) {', '.join(missing)} "
                              f"that run.json's pipelines {', '.join(run['pipelines'])} need")
    for c in est.columns:
        col = est[c]
        if pd.api.types.is_numeric_dtype(col) and not pd.api.types.is_bool_dtype(col):
            continue
        num = pd.to_numeric(col, errors="coerce")
        bad = num.isna() & col.notna()
        if pd.api.types.is_bool_dtype(col):
            bad = col.notna()
        if bad.any():
            i = int(np.flatnonzero(bad.to_numpy())[0])
            raise _damaged(d, f"{what}: non-numeric value {str(col.iloc[i])!r} "
                              f"in column {c}, data row {i + 1}")


def _check_row_count(d: Path, est, run: dict, what: str) -> None:
    if "t" not in est.columns:
        raise _damaged(d, f"{what} has no t column")
    log = run.get("log") if isinstance(run.get("log"), dict) else {}
    n = log.get("n_samples")
    if isinstance(n, (int, float)) and not isinstance(n, bool) and len(est) != int(n):
        raise _damaged(d, f"{what} has {len(est)} rows, run.json records {int(n)} samples")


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
            cols.update({f"{k}_{name}": np.asarray(v, float) for k, v in fields.items() if k != "t"})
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


def load_run_folder(run_dir, need_estimates: bool = True) -> dict:
    """Read a run folder: {"estimates": DataFrame | None, "metrics": dict | None, "run": dict}.

    Checked for damage (InputError "damaged run folder", exit 2): unreadable JSON; estimates
    cut short, with another sample count than run.json, without the columns of run.json's
    pipelines or with non-numeric cells. The estimates come from estimates.csv, else from
    estimates.parquet, else from estimates.mcap (``--outputs`` without csv). Without
    ``need_estimates`` a folder with metrics.json but no estimates (the committed example
    reports) loads metrics-only, with ``estimates`` None.
    """
    d = Path(run_dir)
    if not d.exists():
        raise UsageError(f"{d}: run folder not found; create it with tcpest run")
    if not d.is_dir():
        raise UsageError(f"{d}: is a file, not a run folder; pass the folder tcpest run wrote")
    what = next((name for name in _READERS if (d / name).is_file()), None)
    run_file, met_file = d / "run.json", d / "metrics.json"
    has_est = what is not None
    if not has_est:
        if need_estimates or not met_file.is_file():
            raise UsageError(f"{d}: not a run folder (no estimates.csv); create one with tcpest run")
    elif not run_file.is_file():
        raise _damaged(d, f"{what} without run.json")
    try:
        run = json.loads(run_file.read_text()) if run_file.is_file() else {}
        metrics = json.loads(met_file.read_text()) if met_file.is_file() else None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise _damaged(d, str(exc)) from None
    est = None
    if has_est:
        est = _READERS[what](d, d / what)
        _check_row_count(d, est, run, what)
        check_estimates_frame(d, est, run, what)
    return {"estimates": est, "metrics": metrics, "run": run}


def load_run(out_dir) -> dict:
    """A run folder with its estimates (:func:`load_run_folder` with ``need_estimates``)."""
    return load_run_folder(out_dir, need_estimates=True)
