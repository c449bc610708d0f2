"""The headline of a run: the best causal and the best offline pipeline by one criterion.

A causal pipeline (``Pipeline.causal`` in :mod:`tcpest.estimate.pipelines`) uses the samples
up to the present only, so a controller could use its estimate; an offline one (the RTS
smoother) uses later samples too and gives the best estimate an offline analysis can have.
The headline names the best of each kind with its value and the criterion, so it never names
a pipeline that is not the best without saying why. Numbers only: the terminal table of
``tcpest run``, the report's verdict and the batch summary word it with :func:`headline_text`.
"""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from tcpest.estimate.pipelines import PIPELINES, is_causal


@dataclass(frozen=True)
class Best:
    """A pipeline and its value of the criterion (m for heights)."""

    name: str
    value: float


@dataclass(frozen=True)
class Headline:
    """The lowest value of the criterion among the causal pipelines, among the offline ones,
    and among names outside the registry (a run folder of another version); None where the
    run has none of that kind."""

    causal: Best | None
    offline: Best | None
    other: Best | None = None

    @property
    def best(self) -> Best | None:
        """The lowest of the three (the run's best estimate by the criterion)."""
        cand = [b for b in (self.causal, self.offline, self.other) if b is not None]
        return min(cand, key=lambda b: b.value) if cand else None


def best_pipelines(values: dict[str, float | None]) -> Headline:
    """The headline of ``values`` (pipeline -> criterion, lower is better; None/NaN skipped;
    ties go to the first name in ``values``' order)."""
    kinds: dict[bool | None, Best] = {}
    for name, v in values.items():
        if v is None or not math.isfinite(v):
            continue
        kind = is_causal(name)
        if kind not in kinds or v < kinds[kind].value:
            kinds[kind] = Best(name, float(v))
    return Headline(kinds.get(True), kinds.get(False), kinds.get(None))


#: how the headline describes a pipeline outside the registry
UNKNOWN = "a pipeline this version of tcpest does not know, so neither causal nor offline"


def _cm(v: float) -> str:
    return f"{100 * v:.2f} cm"


def headline_text(h: Headline, criterion: str = "TCP height rmse", window: str = "",
                  value: Callable[[float], str] = _cm) -> str:
    """One line, e.g. "best causal: ekf, TCP height rmse 2.06 cm after the 20 s warm-up; best
    offline: ekf_rts 1.92 cm". ``window``: where the criterion is taken ("after the 20 s
    warm-up"); ``value``: a value as text (default: cm with 2 decimals). An offline pipeline
    no better than the best causal one is named as such; a missing kind is said to be missing.
    """
    where = f" {window}" if window else ""
    c, o, x = h.causal, h.offline, h.other
    if c is None and o is None and x is None:
        return f"no pipeline has a {criterion}{where}, so there is no best pipeline"
    if c is not None:
        text = f"best causal: {c.name}, {criterion} {value(c.value)}{where}"
        if o is None:
            offline = ", ".join(n for n, p in PIPELINES.items() if not p.causal)
            text += f"; no offline pipeline ({offline}) in this run"
        else:
            text += f"; best offline: {o.name} {value(o.value)}"
            if o.value >= c.value:
                text += f", no better than {c.name} here"
    elif o is not None:
        text = (f"best offline: {o.name}, {criterion} {value(o.value)}{where}; "
                "no causal pipeline in this run")
    else:
        return (f"{x.name}: {criterion} {value(x.value)}{where} ({UNKNOWN}); no pipeline of "
                "this version in this run")
    if x is not None and h.best is x:
        text += f"; lower still: {x.name} {value(x.value)} ({UNKNOWN})"
    return text
