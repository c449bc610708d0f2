"""TCP height errors while the turret slews and while it does not (numbers only).

A run with a slewing compensation (:mod:`tcpest.estimate.slew`) marks the samples where it was
applied (estimates.csv ``slewing``); the same error statistics as metrics.json
(:func:`tcpest.evaluate.metrics.error_stats`) taken over each part separately show what the
slewing costs each pipeline after the compensation. Errors and mask over the same samples: the
statistics window (after the warm-up), on the log's time base or at a reference's times.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tcpest.evaluate.align import sample_at
from tcpest.evaluate.metrics import error_stats


@dataclass(frozen=True)
class SlewSplit:
    """One pipeline's TCP height error statistics (m) while slewing and while not."""

    slewing: dict  # error_stats of the samples while slewing (rmse, max_abs, ..., n)
    still: dict  # of the other samples
    share: float  # fraction of the samples while slewing (of the time on a uniform time base)


def slew_split(errors: dict[str, np.ndarray], slewing: np.ndarray) -> dict[str, SlewSplit]:
    """Per pipeline the error statistics of the samples while slewing (``slewing`` True) and of
    the others; ``errors`` (m) and ``slewing`` over the same samples."""
    m = np.asarray(slewing, bool)
    share = float(m.mean()) if m.size else 0.0
    return {p: SlewSplit(error_stats(np.asarray(e)[m]), error_stats(np.asarray(e)[~m]), share)
            for p, e in errors.items()}


def slewing_at(t_log: np.ndarray, slewing: np.ndarray, t: np.ndarray) -> np.ndarray:
    """The slewing mask of the log's samples at other times ``t`` (a reference's, on the log's
    clock): that of the nearer neighbouring log sample (False outside the log)."""
    return sample_at(t_log, np.asarray(slewing, float), t) >= 0.5
