"""The uniform time base every reader puts its channels on (docs/formats.md#time-base).

Rule, in order:

1. Each channel (one IMU topic, or the CSV's columns) has its own time stamps. Out-of-order
   stamps are sorted, repeated stamps keep the first sample (MCAP); a CSV must be strictly
   increasing. Samples whose required values are NaN/inf are dropped (counted in nan_counts);
   a channel with more than half of them missing is refused.
2. Period ``dt`` = median sample interval of the reference channel (segment-1 IMU).
3. A gap is any interval longer than ``gap_factor`` (3) median periods of the channel it occurs
   in. Nothing is interpolated across a gap; it separates two pieces (``SensorLog.pieces``).
4. If all required channels share the same stamps and every interval inside a piece is within
   ``uniform_tol`` (0.1 %) of ``dt``, the stamps are kept as they are (bit-exact pass-through);
   short NaN holes (neighbours at most ``gap_factor`` periods apart) are linearly interpolated
   in the affected column only, longer ones become gaps.
5. Otherwise a uniform grid of period ``dt`` is laid from the latest channel start to the
   earliest channel end, restarting after every gap, and each channel is linearly interpolated
   onto it (only within intervals shorter than the gap threshold, by 3.). Optional channels
   (truth, extras) are NaN on grid points outside their own coverage or inside their own gaps.

``LogMeta.time_base`` states which branch was taken and what it did (max jitter, resampled
channels, dropped and interpolated samples, gaps).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tcpest.errors import InputError
from tcpest.log import Gap, LogMeta, mask_runs

GAP_FACTOR = 3.0  # intervals longer than this many median periods are gaps
UNIFORM_TOL = 1e-3  # relative jitter below which stamps count as uniform (kept as they are)
MAX_MISSING = 0.5  # refuse a required channel with more than this fraction missing


@dataclass
class Channel:
    """Samples of one sensor with its own time stamps (s)."""

    name: str  # e.g. "seg1", "tcp", "truth", or the CSV file
    t: np.ndarray  # (m,) s
    columns: dict = field(default_factory=dict)  # canonical column name -> (m,) values
    required: bool = True  # IMU data (defines the time base) or optional (truth, extras)


def _median_dt(t: np.ndarray, what: str, source: str) -> float:
    if t.shape[0] < 2:
        raise InputError(f"{source}: {what} has {t.shape[0]} sample(s); need at least 2")
    dt = float(np.median(np.diff(t)))
    if not dt > 0:
        raise InputError(f"{source}: {what}: median sample interval is {dt}; check the time stamps")
    return dt


def _grid(pieces, dt):
    """Uniform grid of period dt on each [a, b] piece; returns grid and first index of each piece."""
    parts, starts, k = [], [], 0
    for a, b in pieces:
        m = int(np.floor((b - a) / dt + 1e-6)) + 1
        parts.append(a + dt * np.arange(m))
        starts.append(k)
        k += m
    return (np.concatenate(parts) if parts else np.empty(0)), starts


def _check_missing(name, col, bad, n, meta):
    k = int(bad.sum())
    meta.nan_counts[col] = meta.nan_counts.get(col, 0) + k
    if n and k / n > MAX_MISSING:
        raise InputError(f"{meta.source}: channel {col} ({name}) is {100 * k / n:.0f}% NaN/inf "
                         f"({k} of {n} samples); the log cannot be used for this channel")


FS_MIN, FS_MAX = 5.0, 10e3  # Hz: plausible sample rates of boom IMUs
FS_TYPICAL = (20.0, 2e3)  # Hz: a step this much too long by a unit factor is a unit error
TIME_UNITS = ((1e3, "milliseconds"), (1e6, "microseconds"), (1e9, "nanoseconds"))


def check_rate(dt: float, source: str) -> str | None:
    """Sample-rate plausibility of the median step ``dt`` (s).

    A step that is a typical IMU period (20 Hz .. 2 kHz) times 1e3, 1e6 or 1e9 means the time
    column is not in seconds: InputError. Any other rate outside 5 Hz .. 10 kHz: the warning
    text (a slow or fast logger may be meant), else None.
    """
    fs = 1.0 / dt
    if FS_MIN <= fs <= FS_MAX:
        return None
    for factor, unit in TIME_UNITS:
        if FS_TYPICAL[0] <= fs * factor <= FS_TYPICAL[1]:
            raise InputError(f"{source}: time stamps look like {unit} (median step {dt:.6g} s, "
                             f"{fs:.3g} Hz; {fs * factor:.4g} Hz if t were in {unit}); "
                             "convert t to seconds")
    return (f"{source}: sample rate {fs:.3g} Hz (median step {dt:.3g} s) is implausible for "
            f"boom IMUs (expected {FS_MIN:g} Hz .. {FS_MAX / 1e3:g} kHz); check that t is in "
            "seconds")


def assemble(channels: list[Channel], meta: LogMeta, *, strict_order: bool = False,
             gap_factor: float = GAP_FACTOR, uniform_tol: float = UNIFORM_TOL):
    """Put ``channels`` on one uniform time base; returns (t, columns) and fills ``meta``.

    ``strict_order``: non-increasing stamps are an InputError (CSV) instead of being sorted.
    The sample rate must be plausible (``check_rate``).
    """
    t, cols = _assemble(channels, meta, strict_order, gap_factor, uniform_tol)
    w = check_rate(meta.dt, meta.source)
    if w:
        meta.warnings.append(w)
    return t, cols


def _assemble(channels, meta, strict_order, gap_factor, uniform_tol):
    req = [c for c in channels if c.required]
    if not req:
        raise InputError(f"{meta.source}: no IMU channels found")
    trimmed = _trim_to_common_span(channels) if len(channels) > 1 else channels
    same = all(c.t.shape == trimmed[0].t.shape and np.array_equal(c.t, trimmed[0].t)
               for c in trimmed)
    if same:
        if trimmed is not channels and trimmed[0].t.shape != req[0].t.shape:
            meta.warnings.append(f"{meta.source}: channels cover different time spans; trimmed to "
                                 f"the common span {trimmed[0].t[0]:.6f} .. {trimmed[0].t[-1]:.6f} s")
        return _common(trimmed[0].t, trimmed, meta, strict_order, gap_factor, uniform_tol)
    return _resample(channels, meta, gap_factor)


def _trim_to_common_span(channels):
    """Channels cut to [latest start, earliest end] of all of them (stamps sorted ones only)."""
    try:
        start = max(float(c.t[0]) for c in channels)
        end = min(float(c.t[-1]) for c in channels)
    except IndexError:
        return channels
    if not end > start:
        return channels
    out = []
    for c in channels:
        if not np.all(np.diff(c.t) > 0):
            return channels
        a, b = int(np.searchsorted(c.t, start, "left")), int(np.searchsorted(c.t, end, "right"))
        if a == 0 and b == c.t.shape[0]:
            out.append(c)
        else:
            out.append(Channel(c.name, c.t[a:b], {k: v[a:b] for k, v in c.columns.items()},
                               c.required))
    return out


def _check_order(t, name, meta, strict):
    d = np.diff(t)
    bad = np.flatnonzero(~(d > 0))
    if bad.size == 0:
        return t, None
    i = int(bad[0])
    kind = "duplicate" if d[i] == 0 else "decreasing"
    if strict or not np.all(np.isfinite(t)):
        where = "" if name == meta.source else f" in {name}"
        raise InputError(f"{meta.source}: {kind} time stamp{where} at sample {i + 1} "
                         f"(t = {float(t[i]):.9g} then {float(t[i + 1]):.9g}; {bad.size} such places); "
                         "time must be strictly increasing")
    order = np.argsort(t, kind="stable")
    ts = t[order]
    keep = np.concatenate(([True], np.diff(ts) > 0))
    n_dup = int((~keep).sum())
    n_ooo = int(np.count_nonzero(np.diff(t) < 0))
    meta.warnings.append(f"{meta.source}: {name}: {n_ooo} out-of-order stamps sorted, "
                         f"{n_dup} repeated stamps dropped (first kept)")
    return ts[keep], order[keep]


def _common(t, channels, meta, strict, gap_factor, uniform_tol):
    """All channels share the stamps ``t``: keep them if uniform, handle NaN holes row-wise."""
    t, sel = _check_order(t, channels[0].name, meta, strict)
    cols = {}
    req_names = []
    for c in channels:
        for k, v in c.columns.items():
            cols[k] = v if sel is None else v[sel]
            if c.required:
                req_names.append(k)
    n = t.shape[0]
    dt0 = _median_dt(t, "the time column", meta.source)
    bad_row = np.zeros(n, bool)
    bad_by_col = {}
    for k, v in cols.items():
        b = ~np.isfinite(v)
        if k in req_names:
            _check_missing(k, k, b, n, meta)
            if b.any():
                bad_by_col[k] = b
                bad_row |= b
        elif b.any():
            meta.nan_counts[k] = int(b.sum())
    notes = []
    if bad_row.any():
        keep = np.ones(n, bool)
        n_interp = 0
        for a, b in mask_runs(bad_row):
            if a == 0 or b == n or t[b] - t[a - 1] > gap_factor * dt0 * (1 + 1e-9):
                keep[a:b] = False  # at an end, or too long: becomes a gap / is trimmed
        for k, b in bad_by_col.items():
            fix = b & keep
            if fix.any():
                good = ~b
                v = cols[k].copy()
                v[fix] = np.interp(t[fix], t[good], v[good])
                cols[k] = v
                n_interp += int(fix.sum())
        n_drop = int((~keep).sum())
        if n_drop:
            t = t[keep]
            cols = {k: v[keep] for k, v in cols.items()}
        msg = (f"{meta.source}: {int(bad_row.sum())} rows with NaN/inf IMU values: {n_interp} values "
               f"interpolated in short holes, {n_drop} rows dropped (long holes become gaps)")
        meta.warnings.append(msg)
        notes.append(f"{n_interp} NaN values interpolated, {n_drop} NaN rows dropped")
    dt = _median_dt(t, "the time column", meta.source)
    d = np.diff(t)
    is_gap = d > gap_factor * dt
    inner = d[~is_gap]
    jitter = float(np.max(np.abs(inner - dt))) if inner.size else 0.0
    gaps = [Gap(int(i) + 1, float(t[i]), float(t[i + 1])) for i in np.flatnonzero(is_gap)]
    meta.dt = dt
    info = meta.channel_info.setdefault("channels", {})
    for c in channels:
        info.setdefault(c.name, {"samples": int(c.t.shape[0]), "rate_hz": 1.0 / dt})
    if jitter <= uniform_tol * dt:
        meta.gaps = gaps
        meta.time_base = (f"stamps kept as recorded (uniform: dt = {dt:.6g} s, max jitter "
                          f"{jitter:.3g} s <= {uniform_tol:g} dt); {len(gaps)} gap(s) longer than "
                          f"{gap_factor:g} dt" + (f"; {'; '.join(notes)}" if notes else ""))
        return t, cols
    # jittery shared stamps: resample every column onto a uniform grid, piece by piece
    bounds = [0] + [g.index for g in gaps] + [t.shape[0]]
    pieces = [(float(t[a]), float(t[b - 1])) for a, b in zip(bounds[:-1], bounds[1:])]
    grid, starts = _grid(pieces, dt)
    out = {k: np.interp(grid, t, v) for k, v in cols.items()}
    meta.gaps = [Gap(starts[j], float(grid[starts[j] - 1]), float(grid[starts[j]]))
                 for j in range(1, len(starts))]
    meta.time_base = (f"resampled: shared stamps jitter up to {jitter:.3g} s (> {uniform_tol:g} dt), "
                      f"all columns linearly interpolated onto a uniform grid of dt = {dt:.6g} s "
                      f"restarting after each of {len(meta.gaps)} gap(s) longer than {gap_factor:g} dt"
                      + (f"; {'; '.join(notes)}" if notes else ""))
    return grid, out


def _clean_channel(c: Channel, meta: LogMeta) -> Channel:
    t, sel = _check_order(np.asarray(c.t, float), c.name, meta, strict=False)
    cols = {k: (v if sel is None else v[sel]) for k, v in c.columns.items()}
    if c.required:
        bad = np.zeros(t.shape[0], bool)
        for k, v in cols.items():
            b = ~np.isfinite(v)
            _check_missing(c.name, k, b, t.shape[0], meta)
            bad |= b
        if bad.any():
            meta.warnings.append(f"{meta.source}: {c.name}: {int(bad.sum())} samples with NaN/inf "
                                 "dropped before resampling")
            t = t[~bad]
            cols = {k: v[~bad] for k, v in cols.items()}
    return Channel(c.name, t, cols, c.required)


def _optional_on(grid, c: Channel, per: float, gap_factor: float) -> dict:
    """Columns of the optional channel ``c`` (sorted stamps, median period ``per``) linearly
    interpolated onto ``grid``, NaN outside its coverage and inside its own gaps."""
    outside = (grid < c.t[0]) | (grid > c.t[-1])
    d = np.diff(c.t)
    for i in np.flatnonzero(d > gap_factor * per):
        outside |= (grid > c.t[i]) & (grid < c.t[i + 1])
    out = {}
    for k, v in c.columns.items():
        y = np.interp(grid, c.t, v)
        y[outside] = np.nan
        out[k] = y
    return out


def onto(t: np.ndarray, c: Channel, meta: LogMeta, gap_factor: float = GAP_FACTOR) -> dict:
    """An optional channel put on an existing time base ``t`` without changing it (rule 5 for
    one channel): stamps sorted (repeats dropped, a warning), linear interpolation, NaN outside
    its coverage and inside its own gaps. Used for the slew channel of a ROS 2 recording, so
    that a JointState at its own rate leaves the IMUs' time base as it was."""
    c = _clean_channel(c, meta)
    if c.t.shape[0] < 2:
        return {k: np.full(t.shape, np.nan) for k in c.columns}
    info = meta.channel_info.setdefault("channels", {})
    per = _median_dt(c.t, c.name, meta.source)
    info[c.name] = {"samples": int(c.t.shape[0]), "rate_hz": 1.0 / per,
                    "start": float(c.t[0]), "end": float(c.t[-1])}
    return _optional_on(np.asarray(t, float), c, per, gap_factor)


def _resample(channels, meta, gap_factor):
    """Channels with different stamps: interpolate all onto one uniform grid (rule 5)."""
    chans = [_clean_channel(c, meta) for c in channels]
    req = [c for c in chans if c.required]
    dt = _median_dt(req[0].t, req[0].name, meta.source)
    start = max(float(c.t[0]) for c in req)
    end = min(float(c.t[-1]) for c in req)
    if not end > start:
        raise InputError(f"{meta.source}: the IMU channels do not overlap in time; "
                         "check that all topics come from the same recording")
    gaps_all = []
    info = meta.channel_info.setdefault("channels", {})
    jitters = {}
    for c in chans:
        per = _median_dt(c.t, c.name, meta.source)
        d = np.diff(c.t)
        g = d > gap_factor * per
        inner = d[~g]
        jitters[c.name] = float(np.max(np.abs(inner - per))) if inner.size else 0.0
        ivals = [(float(c.t[i]), float(c.t[i + 1])) for i in np.flatnonzero(g)]
        info[c.name] = {"samples": int(c.t.shape[0]), "rate_hz": 1.0 / per,
                        "max_jitter_s": jitters[c.name], "gaps": len(ivals),
                        "start": float(c.t[0]), "end": float(c.t[-1])}
        if c.required:
            gaps_all += ivals
    # pieces: [start, end] minus the union of all open gap intervals
    pieces, cur = [], start
    for a, b in sorted(gaps_all):
        if b <= cur or a >= end:
            if a < cur < b:
                cur = b
            continue
        if a > cur:
            pieces.append((cur, a))
        cur = max(cur, b)
    if cur < end:
        pieces.append((cur, end))
    grid, starts = _grid(pieces, dt)
    if grid.size < 2:
        raise InputError(f"{meta.source}: fewer than 2 samples left after removing gaps")
    out = {}
    for c in chans:
        if c.required:
            out.update({k: np.interp(grid, c.t, v) for k, v in c.columns.items()})
        else:
            out.update(_optional_on(grid, c, info[c.name]["rate_hz"] ** -1, gap_factor))
    meta.dt = dt
    meta.gaps = [Gap(starts[j], float(grid[starts[j] - 1]), float(grid[starts[j]]))
                 for j in range(1, len(starts))]
    names = ", ".join(c.name for c in chans)
    jit = max(jitters[c.name] for c in req)
    meta.time_base = (f"resampled: channels ({names}) have their own stamps (max jitter {jit:.3g} s); "
                      f"uniform grid of dt = {dt:.6g} s (median interval of {req[0].name}) from the "
                      f"latest channel start {start:.6f} s to the earliest end {end:.6f} s, "
                      f"each channel linearly interpolated; {len(meta.gaps)} gap(s) longer than "
                      f"{gap_factor:g} median periods of any channel left out")
    return grid, out
