"""What a pipeline is (:class:`Pipeline`, its declaration) and returns (:class:`PipelineResult`),
its parameters read from a table, and piecewise execution over log gaps."""
from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, fields

import numpy as np

from tcpest.errors import ConfigError
from tcpest.tomlfile import read_table


@dataclass(frozen=True)
class Pipeline:
    """The one declaration of a pipeline, beside its function; the registry
    (:mod:`tcpest.estimate.pipelines`) collects them, and every other module reads them.

    ``causal``: the estimate at sample k uses the inputs up to sample k only, so a controller
    could use it (apart from the start-up state, which the batch runs take from the log's first
    seconds, docs/estimators.md#gaps-and-start-up); otherwise it is offline and uses later
    samples too (the RTS smoother's backward pass). ``default``: run when the user names no
    pipeline. ``tcp_accel``: its height fuses the TCP accelerometer with the kinematics (it
    needs a TCP IMU); otherwise the height is the kinematics of its inclinations alone.
    """

    name: str
    run: Callable  # fn(log, boom, params=None) -> PipelineResult
    description: str
    causal: bool
    default: bool
    tcp_accel: bool = False
    params: type | None = None  # its parameter dataclass, the [name] table of the params file
    inherits: Pipeline | None = None  # the pipeline whose table its own starts from
    inherit_keys: tuple[str, ...] | None = None  # the keys taken from there (None: all)
    tune: tuple[str, ...] = ()  # what ``tcpest tune`` fits when no parameter is named
    corners: tuple[str, ...] = ()  # keys tune may change with what comes before them kept:
    corner_height: Callable | None = None  # fn(log, boom, name, base) -> (params -> y_T)
    stream: type | None = None  # causal per-sample estimator, cls(boom, fs, params, name)
    color: str | None = None  # "#RRGGBB" in every figure (None: a spare, tcpest.report.palette)
    reference_rank: int | None = None  # reference of a run without truth: 1 first, None never

    def resolve(self, params):
        """``params`` (None, its table as a dict, or its dataclass) as its dataclass; None for a
        pipeline without parameters."""
        cls = self.params
        if cls is None or params is None:
            return cls() if cls else None
        if isinstance(params, cls):
            return params
        if isinstance(params, dict):
            return read_params(cls, params, self.name, "<params>")
        raise ConfigError(f"parameters of {self.name}: expected a dict or {cls.__name__}, got "
                          f"{type(params).__name__}")


def read_params(cls, table: dict | None, name: str, source: str):
    """Dataclass ``cls`` from the params table [name] of ``source``, validated (its ``source``
    field, if it has one, set to ``source``)."""
    extra = {"source": source} if "source" in {f.name for f in fields(cls)} else None
    return read_table(cls, table, source=source, table=name, extra=extra)


def to_jsonable(p) -> dict:
    """Parameters as a plain dict (tuples -> lists) for run.json / metrics.json."""
    return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(p).items()
            if k != "source"}


@dataclass
class PipelineResult:
    """Output of one pipeline on one log: named arrays + info.

    ``theta`` is (n, N) for per-segment pipelines (None otherwise). ``channels`` holds further
    per-sample arrays under a short name (e.g. ``bias1``); in estimates.csv they appear as
    ``{name}_{pipeline}``. ``info`` holds the parameters used and derived facts (eigenvalues,
    noise estimates, ...), JSON-serialisable.
    """

    name: str
    t: np.ndarray  # (n,) s
    y_tcp: np.ndarray  # (n,) m
    x_tcp: np.ndarray  # (n,) m
    theta: np.ndarray | None = None  # (n, N) rad
    channels: dict[str, np.ndarray] = field(default_factory=dict)
    info: dict = field(default_factory=dict)
    runtime_s: float = 0.0


def concat_results(parts: list[PipelineResult]) -> PipelineResult:
    """Join the results of consecutive log pieces into one result (info from the first)."""
    if len(parts) == 1:
        return parts[0]
    first = parts[0]
    cat = lambda xs: None if xs[0] is None else np.concatenate(xs, axis=0)
    return PipelineResult(
        name=first.name,
        t=cat([p.t for p in parts]),
        y_tcp=cat([p.y_tcp for p in parts]),
        x_tcp=cat([p.x_tcp for p in parts]),
        theta=cat([p.theta for p in parts]),
        channels={k: np.concatenate([p.channels[k] for p in parts]) for k in first.channels},
        info={**first.info, "pieces": len(parts)},
        runtime_s=sum(p.runtime_s for p in parts),
    )


def run_piecewise(log, fn, *args, **kwargs) -> PipelineResult:
    """Run ``fn(piece_log, *args, **kwargs) -> PipelineResult`` on every gap-free piece.

    Every piece starts afresh (filters re-initialised), so nothing is integrated across a gap.
    Measures the wall time of the whole run into ``runtime_s``.
    """
    t0 = time.perf_counter()
    pieces = log.pieces()
    if len(pieces) == 1:
        res = fn(log, *args, **kwargs)
    else:
        res = concat_results([fn(log.slice(sl), *args, **kwargs) for sl in pieces])
    res.runtime_s = time.perf_counter() - t0
    return res
