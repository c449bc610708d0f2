"""Canonical CSV logs (docs/formats.md#canonical-csv), read and written with pandas."""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd

from tcpest.errors import InputError
from tcpest.io.atomic import atomic_path
from tcpest.io.timebase import Channel
from tcpest.log import TRUTH_PREFIX, axes3_columns, imu_columns, segment_count


def _header(path) -> list[str]:
    with open(path, "rb") as f:
        line = f.readline(1 << 20)
    try:
        text = line.decode("utf-8-sig").strip()
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a CSV or MCAP file (header is not text); "
                         "pass a canonical CSV or an MCAP log") from None
    return [c.strip() for c in text.split(",")]


_DECIMAL_COMMA = re.compile(rb"(?:^|[;,\s])-?\d+,\d+(?:[eE][-+]?\d+)?(?=[;\s]|$)")


def _decimal_commas(path) -> bool:
    """Whether the first data lines hold numbers like ``9,81`` between ';' (or at the ends)."""
    with open(path, "rb") as f:
        f.readline(1 << 20)
        lines = [f.readline(1 << 16) for _ in range(5)]
    return any((b";" in x and _DECIMAL_COMMA.search(x.strip()))
               or len(_DECIMAL_COMMA.findall(x.strip())) >= 2 for x in lines)


def required_columns(names) -> tuple[list[str], list[str]]:
    """(required IMU columns, missing ones) of a canonical CSV header."""
    n_seg = segment_count(names)
    req = ["t"]
    for i in range(1, max(n_seg, 1) + 1):
        req += imu_columns(i)
    if "tcp_f_xi" in names or "tcp_f_zeta" in names:
        req += ["tcp_f_xi", "tcp_f_zeta"]
    if "tcp_omega" in names:
        req.append("tcp_omega")
    missing = [c for c in req if c not in names]
    # 3-axis columns present are IMU data too (docs/formats.md#canonical-csv)
    req += [c for c in _axes3_order(n_seg) if c in names]
    return req, missing


def _axes3_order(n_seg: int) -> list[str]:
    """The 3-axis columns of N segment IMUs and the TCP IMU, in canonical order."""
    return [c for i in range(1, n_seg + 1) for c in axes3_columns(f"imu{i}")] + \
        axes3_columns("tcp")


def _first_bad_cell(path, names):
    """(column, 1-based data row, cell text) of the first non-numeric cell (slow path)."""
    df = pd.read_csv(path, dtype=str, keep_default_na=False, skipinitialspace=True)
    best = None
    for c in df.columns:
        s = df[c].str.strip()
        num = pd.to_numeric(s.where(s != "", "nan"), errors="coerce")
        bad = np.flatnonzero(num.isna().to_numpy() & ~s.str.lower().isin(
            ["", "nan", "-nan", "na", "null", "inf", "-inf", "+inf", "infinity", "-infinity"]).to_numpy())
        if bad.size and (best is None or bad[0] < best[1] - 1):
            best = (c, int(bad[0]) + 1, df[c].iloc[bad[0]])
    return best


_BLOCK = 1 << 24  # bytes per block of the field-count passes


def _last_line(path) -> tuple[bytes, bool]:
    """(last line without its terminator, whether the file ends with a line break)."""
    with open(path, "rb") as f:
        end = f.seek(0, 2)
        if end == 0:
            return b"", True
        f.seek(end - 1)
        if f.read(1) in (b"\n", b"\r"):
            return b"", True
        tail, pos = b"", end
        while pos > 0:
            step = min(pos, 1 << 16)
            pos -= step
            f.seek(pos)
            tail = f.read(step) + tail
            cut = max(tail.rfind(b"\n"), tail.rfind(b"\r"))
            if cut >= 0:
                return tail[cut + 1:], False
        return tail, False


def _count_commas(path) -> int:
    buf, n = np.empty(1 << 22, np.uint8), 0
    with open(path, "rb", buffering=0) as f:
        while k := f.readinto(buf):
            n += int(np.count_nonzero(buf[:k] == 44))
    return n


def _first_ragged_line(path, n_fields: int, end: int):
    """(1-based line number, field count) of the first non-blank line in the first ``end``
    bytes whose field count is not ``n_fields``, or None (vectorised, block by block)."""
    ws = np.zeros(256, bool)
    ws[[9, 10, 13, 32]] = True
    line0, rest, left = 0, b"", end
    with open(path, "rb") as f:
        while True:
            block = f.read(min(_BLOCK, left))
            left -= len(block)
            data = rest + block
            if not data:
                return None
            if block:
                cut = data.rfind(b"\n") + 1  # (a file with bare \r breaks: one block)
                if cut == 0:
                    rest = data
                    continue
                data, rest = data[:cut], data[cut:]
            else:
                data, rest = data + b"\n", b""  # last line without a line break
            data = data.replace(b"\r\n", b"\n").replace(b"\r", b"\n")
            buf = np.frombuffer(data, np.uint8)
            starts = np.concatenate(([0], np.flatnonzero(buf == 10)[:-1] + 1))
            commas = np.add.reduceat((buf == 44).view(np.uint8), starts, dtype=np.int64)
            filled = np.add.reduceat((~ws[buf]).view(np.uint8), starts, dtype=np.int64)
            bad = np.flatnonzero((filled > 0) & (commas != n_fields - 1))
            if bad.size:
                return line0 + int(bad[0]) + 1, int(commas[bad[0]]) + 1
            line0 += starts.size
            if not block:
                return None


def check_field_counts(path, df, *, any_unterminated: bool = False):
    """The line rules of a CSV read by pandas into ``df``: refuse rows with too few fields
    (pandas pads them with NaN), naming the line; drop a last line that was cut short (no final
    line break) with a warning. Returns (df, warnings).

    A last line without a line break is cut short when it has too few fields or ends in a
    comma; with ``any_unterminated`` every last line without a line break is (it may be cut
    inside its last number, ``3.7916`` -> ``3.``, which a field count cannot see). A short
    row always leaves the last column NaN, so only files with a NaN there pay for the comma
    count; only when that count is off is the file scanned line by line (vectorised).
    """
    n_fields = df.shape[1]
    warns = []
    last, ended = _last_line(path)
    cut_commas, dropped = 0, False
    if not ended and last.strip():
        n = last.count(b",")
        if any_unterminated or n < n_fields - 1 or last.rstrip().endswith(b","):
            df, cut_commas, dropped = df.iloc[:-1], n, True
            warns.append(f"{path}: last line is incomplete (no newline): ignored; the file was "
                         "probably cut short")
    if df.shape[0] == 0 or not df.iloc[:, -1].isna().to_numpy().any():
        return df, warns
    if _count_commas(path) - cut_commas == (df.shape[0] + 1) * (n_fields - 1):
        return df, warns
    end = Path(path).stat().st_size - (len(last) if dropped else 0)
    refuse_ragged(path, n_fields, end)
    return df, warns


def refuse_ragged(path, n_fields: int, end: int) -> None:
    """InputError naming the first line (in the first ``end`` bytes) with a wrong field count."""
    bad = _first_ragged_line(path, n_fields, end)
    if bad is not None:
        hint = (", or written with decimal commas: export with points as the decimal mark"
                if bad[1] > n_fields else "")
        raise InputError(f"{path}: line {bad[0]} has {bad[1]} fields, the header has {n_fields}; "
                         f"every row needs one value per column (the file may be damaged{hint})")


def read_csv_channels(path) -> tuple[list[Channel], dict]:
    """Parse a canonical CSV into time-base channels (IMU columns required, others optional)."""
    names = _header(path)
    if not any(names):
        raise InputError(f"{path}: empty header line; the first line must name the columns "
                         "(see docs/formats.md#canonical-csv)")
    dup = sorted({c for c in names if names.count(c) > 1})
    if dup:
        raise InputError(f"{path}: duplicate columns {', '.join(dup)}; every column name must be unique")
    req, missing = required_columns(names)
    if missing:
        semi = [c.strip() for c in ",".join(names).split(";")]
        if len(semi) > len(names) and not required_columns(semi)[1]:
            decimal = _decimal_commas(path)
            raise InputError(f"{path}: looks like a semicolon-separated file (columns separated "
                             f"by ';'{', decimal commas' if decimal else ''}, as a European Excel "
                             "export writes it); export with commas as separator and points as "
                             "decimal marks (see docs/formats.md#canonical-csv)")
        raise InputError(f"{path}: missing required columns: {', '.join(missing)}; "
                         "see docs/formats.md#canonical-csv")
    try:
        # dtype inference is faster than dtype=float in pandas' C parser; non-float columns are
        # then converted (int) or diagnosed (object: a non-numeric cell)
        df = pd.read_csv(path, engine="c")
        if not isinstance(df.index, pd.RangeIndex):  # rows with more fields than the header
            refuse_ragged(path, len(names), Path(path).stat().st_size)
        if df.shape[0] and any(dt.kind not in "fiu" for dt in df.dtypes):
            raise ValueError("non-numeric column")
    except pd.errors.ParserError as exc:
        raise InputError(f"{path}: not a valid CSV ({str(exc).strip().splitlines()[-1]}); "
                         "every row needs one value per column") from None
    except (ValueError, TypeError):
        bad = _first_bad_cell(path, names)
        where = (f"column {bad[0]}, data row {bad[1]} (line {bad[1] + 1}): {bad[2]!r}"
                 if bad else "a cell")
        raise InputError(f"{path}: non-numeric value in {where}; every cell must be a number "
                         "(NaN allowed)") from None
    warns = []
    if df.shape[0]:
        df, warns = check_field_counts(path, df)
    if df.shape[0] == 0:
        if warns:
            raise InputError(f"{path}: no complete data row (the only one is cut short, no "
                             "newline); the log is empty")
        raise InputError(f"{path}: no data rows (header only); the log is empty")
    df.columns = [str(c).strip() for c in df.columns]
    cols = {c: df[c].to_numpy(dtype=np.float64, copy=False) for c in df.columns}
    t = cols.pop("t")
    if not np.all(np.isfinite(t)):
        i = int(np.flatnonzero(~np.isfinite(t))[0])
        raise InputError(f"{path}: time column t is NaN/inf at data row {i + 1}; every row needs a time")
    imu = {c: cols[c] for c in req if c != "t"}
    other = {c: v for c, v in cols.items() if c not in imu}
    chans = [Channel(str(path), t, imu, True)]
    if other:
        chans.append(Channel("optional columns", t, other, False))
    info = {"columns": list(df.columns), "rows": int(df.shape[0])}
    if warns:
        info["warnings"] = warns
    return chans, info


def _ordered_columns(cols: dict) -> list[str]:
    n_seg = segment_count(cols)
    order = ["t"] + [c for i in range(1, n_seg + 1) for c in imu_columns(i)]
    order += [c for c in ("tcp_f_xi", "tcp_f_zeta", "tcp_omega") if c in cols]
    order += [c for c in _axes3_order(n_seg) if c in cols]
    order += [c for c in cols if c.startswith(TRUTH_PREFIX) and c not in order]
    order += [c for c in cols if c not in order]
    return order


def write_csv(log, path, *, force: bool = False):
    """Write the canonical CSV (floats as shortest round-trip decimals, NaN as `nan`). Atomic."""
    cols = log.columns()
    df = pd.DataFrame({c: cols[c] for c in _ordered_columns(cols)})
    with atomic_path(path, force) as tmp:
        df.to_csv(tmp, index=False, na_rep="nan", lineterminator="\n")
    return path
