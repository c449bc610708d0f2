"""The plain data object every pipeline returns, and piecewise execution over log gaps."""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np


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
