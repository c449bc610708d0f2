"""The in-memory sensor log every reader produces and every estimator consumes.

A :class:`SensorLog` holds all channels on one time base ``t``. Within a *piece* the base is
uniform (period ``meta.dt``); pieces are separated by gaps (``meta.gaps``) across which nothing
may be integrated or interpolated. Estimators run piece by piece (:meth:`SensorLog.pieces`).

Canonical channel names (also the canonical CSV columns, see docs/formats.md#canonical-csv):
``t``; per segment IMU i = 1..N ``imu{i}_f_xi``, ``imu{i}_f_zeta``, ``imu{i}_omega``; TCP IMU
``tcp_f_xi``, ``tcp_f_zeta``, optional ``tcp_omega``; truth ``true_y_tcp``, ``true_x_tcp``,
``true_theta{i}``; anything else lives in ``extra`` under its documented column name.

3-axis IMUs (optional, in boom axes xi, zeta, n with n = xi x zeta the boom-plane normal):
``imu{i}_f_n`` (specific force along n), ``imu{i}_omega_xi``, ``imu{i}_omega_zeta`` (rates about
xi and zeta) and ``tcp_f_n``, ``tcp_omega_xi``, ``tcp_omega_zeta``. Each of the three kinds is
present for every segment IMU or for none (:data:`AXES3`); a planar log has none of them.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field, replace

import numpy as np

from tcpest.errors import InputError

TRUTH_PREFIX = "true_"
_IMU_COL = re.compile(r"^imu(\d+)_(f_xi|f_zeta|omega)$")
#: the out-of-plane channels of 3-axis IMUs, as SensorLog attributes (segment arrays (n, N);
#: the TCP IMU's as ``tcp_<kind>``, (n,)) and column suffixes: ``imu{i}_<kind>``, ``tcp_<kind>``
AXES3 = ("f_n", "omega_xi", "omega_zeta")
_TRUE_THETA = re.compile(r"^true_theta(\d+)$")


def imu_columns(i: int) -> list[str]:
    """Canonical column names of segment IMU i (1-based)."""
    return [f"imu{i}_f_xi", f"imu{i}_f_zeta", f"imu{i}_omega"]


def axes3_columns(prefix: str) -> list[str]:
    """The 3-axis column names of one IMU (``prefix`` "imu{i}" or "tcp"), see :data:`AXES3`."""
    return [f"{prefix}_{kind}" for kind in AXES3]


def segment_count(columns) -> int:
    """Number of segment IMUs N in a set of canonical column names (0 if none)."""
    idx = {int(m.group(1)) for c in columns if (m := _IMU_COL.match(c))}
    return max(idx) if idx else 0


@dataclass
class Gap:
    """A stretch of missing data between samples ``index - 1`` and ``index``."""

    index: int  # first sample after the gap
    t_before: float  # s, last time before the gap
    t_after: float  # s, first time after it

    @property
    def duration(self) -> float:
        return self.t_after - self.t_before


@dataclass
class LogMeta:
    """Where a log came from and what ingest did to it."""

    source: str = "<memory>"
    format: str = "memory"  # "csv", "mcap-json", "mcap-ros2", "sim", ...
    dt: float = 0.01  # s, sample period of the uniform time base
    units: dict = field(default_factory=lambda: {"f": "m/s^2", "omega": "rad/s", "t": "s"})
    gaps: list[Gap] = field(default_factory=list)
    nan_counts: dict = field(default_factory=dict)  # channel -> number of NaN/inf samples
    warnings: list[str] = field(default_factory=list)  # plausibility and ingest warnings
    time_base: str = ""  # the rule used to build the uniform time base, in words
    channel_info: dict = field(default_factory=dict)  # reader-specific details (topics, rates)
    attrs: dict = field(default_factory=dict)  # free-form (e.g. simulator scenario)
    #: per-IMU result of the sensor-configuration check (tcpest.io.sensor_check), JSON-ready
    #: dicts: imu, verdict ("ok", "warning", "error", "no-verdict"), gain, coherence, band, message
    sensor_check: list = field(default_factory=list)
    #: the time window the log was cut to (SensorLog.window), None for the whole recording
    window: dict | None = None

    @property
    def fs(self) -> float:
        return 1.0 / self.dt


@dataclass
class SensorLog:
    """All channels of one recording on one time base. Arrays are float64; shapes in comments."""

    t: np.ndarray  # (n,) s, strictly increasing
    f_xi: np.ndarray  # (n, N) m/s^2, segment IMUs
    f_zeta: np.ndarray  # (n, N) m/s^2
    omega: np.ndarray  # (n, N) rad/s
    tcp_f_xi: np.ndarray | None = None  # (n,) m/s^2
    tcp_f_zeta: np.ndarray | None = None  # (n,)
    tcp_omega: np.ndarray | None = None  # (n,) rad/s
    truth: dict[str, np.ndarray] = field(default_factory=dict)  # canonical true_* columns
    extra: dict[str, np.ndarray] = field(default_factory=dict)  # other documented channels
    meta: LogMeta = field(default_factory=LogMeta)
    # 3-axis IMUs (None for a planar log), boom axes; see AXES3
    f_n: np.ndarray | None = None  # (n, N) m/s^2, specific force along the plane normal n
    omega_xi: np.ndarray | None = None  # (n, N) rad/s, rate about xi
    omega_zeta: np.ndarray | None = None  # (n, N) rad/s, rate about zeta
    tcp_f_n: np.ndarray | None = None  # (n,) m/s^2
    tcp_omega_xi: np.ndarray | None = None  # (n,) rad/s
    tcp_omega_zeta: np.ndarray | None = None  # (n,) rad/s

    def __post_init__(self):
        self.t = np.asarray(self.t, dtype=float)
        n = self.t.shape[0]
        for name in ("f_xi", "f_zeta", "omega"):
            a = np.asarray(getattr(self, name), dtype=float)
            if a.ndim == 1:
                a = a[:, None]
            if a.shape[0] != n:
                raise InputError(f"{self.meta.source}: channel {name} has {a.shape[0]} samples, t has {n}")
            setattr(self, name, a)
        if not (self.f_xi.shape == self.f_zeta.shape == self.omega.shape):
            raise InputError(f"{self.meta.source}: segment IMU arrays differ in shape")
        for name in AXES3:
            a = getattr(self, name)
            if a is not None:
                a = np.asarray(a, dtype=float)
                a = a[:, None] if a.ndim == 1 else a
                if a.shape != self.f_xi.shape:
                    raise InputError(f"{self.meta.source}: 3-axis channel {name} has shape "
                                     f"{a.shape}, the segment IMUs {self.f_xi.shape}")
                setattr(self, name, a)
        for name in ("tcp_f_xi", "tcp_f_zeta", "tcp_omega") + tuple(f"tcp_{k}" for k in AXES3):
            a = getattr(self, name)
            if a is not None:
                setattr(self, name, np.asarray(a, dtype=float).reshape(n))
        self.truth = {k: np.asarray(v, dtype=float) for k, v in self.truth.items()}
        self.extra = {k: np.asarray(v, dtype=float) for k, v in self.extra.items()}

    # -- shape ---------------------------------------------------------------------------
    @property
    def n_samples(self) -> int:
        return self.t.shape[0]

    @property
    def n_segments(self) -> int:
        return self.f_xi.shape[1]

    @property
    def dt(self) -> float:
        return self.meta.dt

    @property
    def fs(self) -> float:
        return self.meta.fs

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0]) if self.n_samples else 0.0

    @property
    def has_tcp(self) -> bool:
        return self.tcp_f_xi is not None and self.tcp_f_zeta is not None

    @property
    def has_axes3(self) -> bool:
        """Whether the segment IMUs carry all three out-of-plane channels (:data:`AXES3`)."""
        return all(getattr(self, k) is not None for k in AXES3)

    @property
    def has_truth(self) -> bool:
        return "true_y_tcp" in self.truth

    def imus(self) -> list[tuple[str, str, np.ndarray, np.ndarray, np.ndarray | None]]:
        """(role, column prefix, f_xi, f_zeta, omega or None) of every IMU: seg1..segN, then
        the TCP IMU if present (its omega None without a TCP gyro)."""
        out = [(f"seg{i + 1}", f"imu{i + 1}", self.f_xi[:, i], self.f_zeta[:, i], self.omega[:, i])
               for i in range(self.n_segments)]
        if self.has_tcp:
            out.append(("tcp", "tcp", self.tcp_f_xi, self.tcp_f_zeta, self.tcp_omega))
        return out

    def true_theta(self) -> np.ndarray | None:
        """(n, N) true inclinations if every true_theta{i} is present, else None."""
        cols = [self.truth.get(f"true_theta{i}") for i in range(1, self.n_segments + 1)]
        return None if any(c is None for c in cols) else np.column_stack(cols)

    def pieces(self) -> list[slice]:
        """Slices of gap-free stretches; estimators start afresh on each one."""
        bounds = [0] + [g.index for g in self.meta.gaps] + [self.n_samples]
        return [slice(a, b) for a, b in zip(bounds[:-1], bounds[1:]) if b > a]

    # -- canonical columns ---------------------------------------------------------------
    def columns(self) -> dict[str, np.ndarray]:
        """All channels under their canonical column names, in canonical order."""
        out = {"t": self.t}
        for i in range(self.n_segments):
            out[f"imu{i + 1}_f_xi"] = self.f_xi[:, i]
            out[f"imu{i + 1}_f_zeta"] = self.f_zeta[:, i]
            out[f"imu{i + 1}_omega"] = self.omega[:, i]
        for name in ("tcp_f_xi", "tcp_f_zeta", "tcp_omega"):
            a = getattr(self, name)
            if a is not None:
                out[name] = a
        for i in range(self.n_segments):
            out.update({f"imu{i + 1}_{kind}": getattr(self, kind)[:, i] for kind in AXES3
                        if getattr(self, kind) is not None})
        for kind in AXES3:
            a = getattr(self, f"tcp_{kind}")
            if a is not None:
                out[f"tcp_{kind}"] = a
        out.update(self.truth)
        out.update(self.extra)
        return out

    @classmethod
    def from_columns(cls, cols: dict[str, np.ndarray], meta: LogMeta | None = None) -> SensorLog:
        """Build a log from canonical columns (the inverse of :meth:`columns`).

        Raises InputError naming the missing columns. The time base is taken as given; readers
        are responsible for making it uniform and recording gaps in ``meta``.
        """
        meta = meta or LogMeta()
        names = list(cols)
        n_seg = segment_count(names)
        missing = ["t"] if "t" not in cols else []
        if n_seg == 0:
            missing.append("imu1_f_xi, imu1_f_zeta, imu1_omega (no segment IMU columns)")
        for i in range(1, n_seg + 1):
            missing += [c for c in imu_columns(i) if c not in cols]
        if missing:
            raise InputError(f"{meta.source}: missing required columns: {', '.join(missing)}; "
                             "see docs/formats.md#canonical-csv")
        stack = lambda kind: np.column_stack([cols[f"imu{i}_{kind}"] for i in range(1, n_seg + 1)])
        axes3 = axes3_of(cols, n_seg, meta.source)
        used = {"t", "tcp_f_xi", "tcp_f_zeta", "tcp_omega"} | {f"tcp_{k}" for k in AXES3}
        for i in range(1, n_seg + 1):
            used.update(imu_columns(i))
            used.update(axes3_columns(f"imu{i}"))
        truth = {k: v for k, v in cols.items() if k.startswith(TRUTH_PREFIX)}
        extra = {k: v for k, v in cols.items() if k not in used and k not in truth}
        return cls(t=cols["t"], f_xi=stack("f_xi"), f_zeta=stack("f_zeta"), omega=stack("omega"),
                   tcp_f_xi=cols.get("tcp_f_xi"), tcp_f_zeta=cols.get("tcp_f_zeta"),
                   tcp_omega=cols.get("tcp_omega"), truth=truth, extra=extra, meta=meta,
                   **axes3, **{f"tcp_{k}": cols.get(f"tcp_{k}") for k in AXES3})

    def window(self, start=None, end=None) -> SensorLog:
        """The samples with ``start <= t < end`` (log time in s; None: from the first / to the last
        sample; a string ``"+S"`` counts S seconds from the first sample).

        Gaps are re-indexed and ``meta.window`` records the request and the result. InputError
        (one line naming the log and its span) when start >= end, the window lies outside the
        log or keeps fewer than 2 samples.
        """
        src = self.meta.source
        if self.n_samples == 0:
            raise InputError(f"{src}: the log is empty; no time window can be cut from it")
        t0, t1 = float(self.t[0]), float(self.t[-1])
        a, b = _window_time(start, t0, "start", src), _window_time(end, t0, "end", src)
        span = f"the log spans {t0:.6g} .. {t1:.6g} s"
        if a is not None and b is not None and not a < b:
            raise InputError(f"{src}: window start {a:.6g} s is not before its end {b:.6g} s; "
                             "give --start < --end")
        if a is not None and a > t1:
            raise InputError(f"{src}: window start {a:.6g} s is after the last sample ({span}); "
                             "choose a start inside the log")
        if b is not None and b <= t0:
            raise InputError(f"{src}: window end {b:.6g} s is at or before the first sample "
                             f"({span}); choose an end inside the log")
        i = 0 if a is None else int(np.searchsorted(self.t, a, "left"))
        j = self.n_samples if b is None else int(np.searchsorted(self.t, b, "left"))
        if j - i < 2:
            raise InputError(f"{src}: the window {_fmt_bound(a)} .. {_fmt_bound(b)} s keeps "
                             f"{max(j - i, 0)} sample(s), at least 2 are needed ({span}); "
                             "widen the window")
        sub = self.slice(slice(i, j))
        for v, what, outside in ((a, "start", a is not None and a < t0),
                                 (b, "end", b is not None and b > t1)):
            if outside:
                sub.meta.warnings.append(
                    f"{src}: window {what} {v:.6g} s lies outside the log ({span}); the window "
                    f"{'starts' if what == 'start' else 'ends'} with the log")
        sub.meta.window = {"start": a, "end": b, "requested": [_req(start), _req(end)],
                           "t_first": float(sub.t[0]), "t_last": float(sub.t[-1]),
                           "samples": sub.n_samples, "log_t_first": t0, "log_t_last": t1,
                           "log_samples": self.n_samples}
        return sub

    def slice(self, sl: slice) -> SensorLog:
        """A sub-log (samples ``sl``) with gaps re-indexed; used for piecewise processing."""
        cols = {k: v[sl] for k, v in self.columns().items()}
        start = sl.start or 0
        stop = self.n_samples if sl.stop is None else sl.stop
        gaps = [Gap(g.index - start, g.t_before, g.t_after) for g in self.meta.gaps
                if start < g.index < stop]
        m = self.meta
        meta = replace(m, gaps=gaps, warnings=list(m.warnings), units=dict(m.units),
                       nan_counts=dict(m.nan_counts), channel_info=dict(m.channel_info),
                       attrs=dict(m.attrs), sensor_check=list(m.sensor_check))
        return SensorLog.from_columns(cols, meta)


def axes3_of(cols: dict, n_seg: int, source: str) -> dict[str, np.ndarray | None]:
    """The segment IMUs' 3-axis arrays (n, N) of canonical columns, by kind (None when no IMU
    has that kind); InputError naming the missing columns when only some IMUs have it."""
    out = {}
    for kind in AXES3:
        names = [f"imu{i}_{kind}" for i in range(1, n_seg + 1)]
        have = [c for c in names if c in cols]
        if have and len(have) < len(names):
            missing = [c for c in names if c not in cols]
            raise InputError(f"{source}: 3-axis column(s) {', '.join(have)} without "
                             f"{', '.join(missing)}; give {kind} for every segment IMU or for "
                             "none (see docs/formats.md#canonical-csv)")
        out[kind] = np.column_stack([cols[c] for c in names]) if have else None
    return out


def mask_runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) index ranges where the boolean array ``mask`` is True."""
    d = np.diff(np.concatenate(([0], np.asarray(mask, bool).view(np.int8), [0])))
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist()))


def _req(v):
    return None if v is None else (v if isinstance(v, str) else float(v))


def _fmt_bound(v) -> str:
    return "-" if v is None else f"{v:.6g}"


def _window_time(v, t0: float, what: str, src: str) -> float | None:
    """A window bound in log time (s): a number, or ``"+S"`` = S seconds after ``t0``."""
    if v is None:
        return None
    rel = isinstance(v, str) and v.strip().startswith("+")
    try:
        x = float(v.strip()[1:] if rel else v)
    except (TypeError, ValueError):
        raise InputError(f"{src}: window {what} {v!r} is not a time in seconds; give a number "
                         "(log time) or +SECONDS (from the first sample)") from None
    if not np.isfinite(x):
        raise InputError(f"{src}: window {what} {v!r} is not finite; give a time in seconds")
    return t0 + x if rel else x
