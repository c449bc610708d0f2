"""Reference files: the TCP measured by a separate instrument (total station, laser tracker, RTK
GNSS at the TCP) on its own clock, at its own rate, with dropouts.

Format: CSV with a header; ``t`` (s, the reference's own clock; strictly increasing, irregular
steps fine), ``y_tcp`` (m, height above the same ground as the boom's ``base_height``), optional
``x_tcp`` (m, horizontal from joint 1 in the boom plane). Other columns are ignored (named in a
warning). Rows with a NaN/empty ``y_tcp`` (or ``t``) are skipped and counted. Any rate from 1
to 100 Hz; other rates are read with a warning. The clocks are related by
``t_log = t_ref + time_offset_s`` (see :mod:`tcpest.evaluate.align`).
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from tcpest.errors import InputError
from tcpest.hashing import sha256_of
from tcpest.io.atomic import atomic_path
from tcpest.io.csvlog import check_field_counts, refuse_ragged

#: plausible reference rates (Hz); outside: a warning
RATE_RANGE = (1.0, 100.0)
#: a median step in this range, read as seconds, is a millisecond clock (1-100 Hz in ms)
MS_STEPS = (5.0, 2000.0)
#: without a boom: no TCP is this high or low (m); with a boom: base + total length + 50 %
MAX_HEIGHT = 500.0
KNOWN = ("t", "y_tcp", "x_tcp")


@dataclass
class Reference:
    """A reference measurement of the TCP on the reference's own clock."""

    t: np.ndarray  # s, reference clock, strictly increasing
    y_tcp: np.ndarray  # m
    x_tcp: np.ndarray | None  # m
    source: str = "<memory>"
    sha256: str | None = None
    n_rows: int = 0  # data rows in the file
    n_skipped: int = 0  # rows without a finite t and y_tcp
    warnings: list[str] = field(default_factory=list)

    @property
    def n(self) -> int:
        return int(self.t.size)

    @property
    def rate_hz(self) -> float:
        """Median rate of the reference (Hz)."""
        d = np.diff(self.t)
        return float(1.0 / np.median(d)) if d.size else float("nan")

    def gaps(self, factor: float = 3.0) -> list[tuple[float, float]]:
        """(t_before, t_after) of every step longer than ``factor`` median steps (dropouts)."""
        d = np.diff(self.t)
        if not d.size:
            return []
        big = np.flatnonzero(d > factor * np.median(d))
        return [(float(self.t[i]), float(self.t[i + 1])) for i in big]

    def summary(self) -> dict:
        """The reference's facts for metrics.json / run.json (before alignment)."""
        d = np.diff(self.t)
        return {"file": self.source, "sha256": self.sha256, "rows": self.n_rows,
                "samples_read": self.n, "skipped": self.n_skipped, "rate_hz": self.rate_hz,
                "t_start": float(self.t[0]), "t_end": float(self.t[-1]),
                "has_x_tcp": self.x_tcp is not None,
                "step_s": {"median": float(np.median(d)), "max": float(d.max())} if d.size else None,
                "gaps": [{"t_before": a, "t_after": b} for a, b in self.gaps()],
                "warnings": list(self.warnings)}


def _read_frame(p: Path) -> tuple[pd.DataFrame, list[str]]:
    """The file's rows and the warnings of the log reader's line rules
    (:func:`tcpest.io.csvlog.check_field_counts`: a ragged row refused naming its line, a last
    line without a line break ignored, whatever its field count)."""
    if p.is_dir():
        raise InputError(f"{p}: is a directory, not a reference file; pass a CSV with t and y_tcp")
    if not p.is_file():
        raise InputError(f"{p}: reference file not found; pass a CSV with t and y_tcp")
    try:
        df = pd.read_csv(p, skipinitialspace=True)
    except pd.errors.EmptyDataError:
        raise InputError(f"{p}: empty reference file; it needs a header t,y_tcp[,x_tcp] and rows") from None
    except (pd.errors.ParserError, UnicodeDecodeError) as exc:
        if isinstance(exc, pd.errors.ParserError):  # a row with more fields than the header
            refuse_ragged(p, len(pd.read_csv(p, nrows=0).columns), p.stat().st_size)
        raise InputError(f"{p}: not a readable CSV reference file ({str(exc).strip()})") from None
    df.columns = [str(c).strip() for c in df.columns]
    if len(df.columns) == 1 and ";" in df.columns[0]:
        raise InputError(f"{p}: looks like a semicolon-separated file; a reference file is "
                         "comma-separated (t,y_tcp[,x_tcp])")
    if not isinstance(df.index, pd.RangeIndex):  # the first row has more fields than the header
        refuse_ragged(p, len(df.columns), p.stat().st_size)
    missing = [c for c in ("t", "y_tcp") if c not in df.columns]
    if missing:
        raise InputError(f"{p}: reference file lacks column(s) {', '.join(missing)} (has "
                         f"{', '.join(df.columns)}); it needs t (s) and y_tcp (m), optional x_tcp")
    return check_field_counts(p, df, any_unterminated=True)


def _numeric(p: Path, df: pd.DataFrame, col: str) -> np.ndarray:
    num = pd.to_numeric(df[col], errors="coerce")
    bad = num.isna() & df[col].notna() & ~df[col].astype(str).str.strip().str.lower().isin(
        ["nan", "", "na", "null"])
    if bad.any():
        i = int(np.flatnonzero(bad.to_numpy())[0])
        raise InputError(f"{p}: non-numeric value {str(df[col].iloc[i])!r} in column {col}, "
                         f"data row {i + 1}; every cell must be a number (or empty/NaN)")
    return num.to_numpy(float)


def _check_time(p: Path, t: np.ndarray, rows: np.ndarray) -> list[str]:
    """Increasing time in seconds; ``rows``: the data row number of each sample in the file."""
    d = np.diff(t)
    bad = np.flatnonzero(d <= 0)
    if bad.size:
        i = int(bad[0])
        raise InputError(f"{p}: reference time not increasing at data row {int(rows[i + 1])}: "
                         f"t = {t[i + 1]:g} after {t[i]:g}; sort the file by t (the clock must "
                         "not run backwards)")
    step = float(np.median(d))
    if MS_STEPS[0] <= step <= MS_STEPS[1]:
        raise InputError(f"{p}: reference time stamps look like milliseconds (median step "
                         f"{step:g}; {1000.0 / step:.3g} Hz if t were in ms); convert t to seconds")
    rate = 1.0 / step
    if not RATE_RANGE[0] <= rate <= RATE_RANGE[1]:
        return [f"{p}: reference rate {rate:.3g} Hz (median step {step:.3g} s) is outside the "
                f"expected {RATE_RANGE[0]:g}-{RATE_RANGE[1]:g} Hz; check that t is in seconds"]
    return []


def _check_heights(p: Path, y: np.ndarray, boom) -> None:
    limit = MAX_HEIGHT if boom is None else 1.5 * (abs(boom.base_height) + boom.total_length)
    med = float(np.median(np.abs(y)))
    if med > limit:
        what = f"the boom reaches at most about {limit / 1.5:.3g} m" if boom is not None else \
            f"no TCP is {limit:g} m high"
        unit = " (millimetres?)" if med / 1000.0 <= limit else ""
        raise InputError(f"{p}: reference heights are implausible: median |y_tcp| = {med:.4g} but "
                         f"{what}{unit}; y_tcp must be in metres above the ground of base_height")


def read_reference(path, boom=None) -> Reference:
    """Read and check a reference file (see the module docstring); InputError on bad input.

    ``boom`` (optional) bounds the plausible heights.
    """
    p = Path(path)
    df, notes = _read_frame(p)
    extra = [c for c in df.columns if c not in KNOWN]
    t, y = _numeric(p, df, "t"), _numeric(p, df, "y_tcp")
    x = _numeric(p, df, "x_tcp") if "x_tcp" in df.columns else None
    ok = np.isfinite(t) & np.isfinite(y)
    n_rows = int(len(df))
    if int(ok.sum()) < 2:
        raise InputError(f"{p}: reference file has {int(ok.sum())} usable rows (of {n_rows}); it "
                         "needs at least 2 rows with a finite t and y_tcp")
    t, y = t[ok], y[ok]
    x = x[ok] if x is not None else None
    if x is not None and not np.isfinite(x).any():
        x = None
    notes += _check_time(p, t, np.flatnonzero(ok) + 1)
    _check_heights(p, y, boom)
    if extra:
        notes.append(f"{p}: reference columns {', '.join(extra)} ignored (known: t, y_tcp, x_tcp)")
    skipped = n_rows - int(ok.sum())
    if skipped:
        notes.append(f"{p}: {skipped} of {n_rows} reference rows without a finite t and y_tcp "
                     "skipped")
    for n in notes:
        warnings.warn(n, stacklevel=2)
    return Reference(t=t, y_tcp=y, x_tcp=x, source=str(p), sha256=sha256_of(p), n_rows=n_rows,
                     n_skipped=skipped, warnings=notes)


#: the file name of a log's reference beside it (or in a reference folder): <log stem>.ref.csv
SUFFIX = ".ref.csv"


def is_reference_file(path, *, by_content: bool = False) -> bool:
    """A reference file by its name (``*.ref.csv``), and with ``by_content`` also a CSV whose
    header names only reference columns (t and y_tcp, perhaps x_tcp): never taken for a log."""
    p = Path(path)
    if p.name.lower().endswith(SUFFIX):
        return True
    if not by_content or p.suffix.lower() != ".csv" or not p.is_file():
        return False
    try:
        with open(p, encoding="utf-8", errors="replace") as fh:
            head = fh.readline(4096)
    except OSError:
        return False
    cols = {c.strip().strip('"') for c in head.strip().split(",")}
    return {"t", "y_tcp"} <= cols <= set(KNOWN)


def reference_path(log_path, where=None, root=None) -> Path:
    """Where the reference of ``log_path`` is expected: ``where`` None or "" -> beside the log,
    <log folder>/<log stem>.ref.csv; a folder -> <folder>/<path of the log relative to root
    without its suffix>.ref.csv (just <stem>.ref.csv without ``root``); a file -> that file."""
    log_path = Path(log_path)
    if not where:
        return log_path.with_name(log_path.stem + SUFFIX)
    w = Path(where)
    if not w.is_dir():
        return w
    rel = Path(log_path.name)
    if root is not None:
        try:
            rel = Path(log_path).resolve().relative_to(Path(root).resolve())
        except ValueError:
            pass
    return w / rel.parent / (rel.stem + SUFFIX)


def read_run_reference(block: dict, boom=None) -> Reference:
    """The reference file a run's metrics were taken against (metrics.json "reference" block),
    re-read; InputError when it is gone or no longer the file of the run (SHA-256)."""
    p = Path(str(block.get("file", "")))
    if not p.is_file():
        raise InputError(f"{p}: the run's reference file is not found; the reference-time "
                         "figures need it (the statistics in metrics.json do not)")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ref = read_reference(p, boom)
    if block.get("sha256") and ref.sha256 != block["sha256"]:
        raise InputError(f"{p}: the reference file changed since the run (SHA-256 differs); "
                         "rerun tcpest run to evaluate against it")
    return ref


def write_reference(path, t, y_tcp, x_tcp=None, force: bool = False) -> Path:
    """Write a reference file (t, y_tcp[, x_tcp]; shortest round-trip decimals), atomically."""
    cols = {"t": np.asarray(t, float), "y_tcp": np.asarray(y_tcp, float)}
    if x_tcp is not None:
        cols["x_tcp"] = np.asarray(x_tcp, float)
    with atomic_path(path, force) as tmp:
        pd.DataFrame(cols).to_csv(tmp, index=False, float_format="%.17g")
    return Path(path)
