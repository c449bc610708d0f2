"""What ``tcpest tune`` found: the logs, the tuning of each pipeline and the whole result
(dataclasses), the aggregation of per-log objectives, and the warnings drawn from them
(overfitting, a traded absolute error). Written as text by :mod:`tcpest.report.tune_text`, as
a page by :mod:`tcpest.report.tune_page` (from :meth:`TuneResult.to_json`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from tcpest import __version__
from tcpest.jsonsafe import json_safe


@dataclass
class LogInfo:
    """A log of the tuning: training ("train") or validation ("validate")."""

    index: int
    path: str
    role: str
    sha256: str | None
    boom: str  # the boom file it was read with ("default": the shipped boom)
    n_samples: int = 0
    duration: float = 0.0
    fs: float = 0.0
    n_segments: int = 0
    against: str = "truth"  # what the objective compares with: "truth" or "reference"
    reference: str | None = None  # the reference file (None: the truth columns)
    reference_sha256: str | None = None
    alignment: dict | None = None  # Alignment.summary() without the curve
    reference_note: str | None = None  # --reference given but this log has no file

    @property
    def name(self) -> str:
        return Path(self.path).name


@dataclass
class PipelineTuning:
    """What the tuning of one pipeline found: start and written values, the statistics of every
    log before and after (the pipeline's own runs), and every evaluation of the search."""

    pipeline: str
    dims: list[dict]  # label, key, segment (1-based or None), low, high, unit
    start: dict  # key -> value the search started from
    tuned: dict  # key -> value written into the params file
    before: dict[int, dict] = field(default_factory=dict)  # log index -> statistics
    after: dict[int, dict] = field(default_factory=dict)
    history: list[dict] = field(default_factory=list)  # n, phase, objective, values, per_log
    budget: int = 0
    stop: str = ""
    kept_start: bool = False  # no better values found: the start values are written
    overfit: str | None = None  # validation worse while training improved: the message
    tradeoff: str | None = None  # the objective improved but the absolute error (rmse) did not
    notes: list[str] = field(default_factory=list)

    @property
    def evaluations(self) -> int:
        return len(self.history)

    @property
    def warnings(self) -> list[str]:
        return [m for m in (self.overfit, self.tradeoff) if m]


@dataclass
class TuneResult:
    objective: str
    aggregate: str  # "sum" or "worst"
    warmup: float
    seed: int
    logs: list[LogInfo]
    pipelines: list[PipelineTuning]
    start_params: str | None  # the --params file (None: the defaults)
    start_sha256: str | None
    boom: str
    boom_sha256: str | None
    tables: dict  # the tables of the written params file
    comments: dict  # (table, key) -> the comment written beside it
    date: str = ""
    version: str = __version__
    notes: list[str] = field(default_factory=list)

    def role(self, role: str) -> list[LogInfo]:
        return [g for g in self.logs if g.role == role]

    def total(self, pt: PipelineTuning, when: str, role: str = "train") -> float | None:
        """The objective over the logs of ``role`` ("before"/"after"), summed or worst."""
        vals = [getattr(pt, when)[g.index].get(self.objective) for g in self.role(role)]
        return aggregate(vals, self.aggregate == "worst") if vals else None

    def to_json(self) -> dict:
        d = {k: getattr(self, k) for k in ("objective", "aggregate", "warmup", "seed",
                                            "start_params", "start_sha256", "boom",
                                            "boom_sha256", "tables", "date", "version", "notes")}
        d["format"] = "tcpest-tune"
        d["logs"] = [dict(vars(g), name=g.name) for g in self.logs]
        d["pipelines"] = [vars(pt) for pt in self.pipelines]
        return json_safe(d)


def aggregate(values, worst: bool = False) -> float:
    """Sum (or the largest) of per-log objectives; inf when one is missing (infeasible)."""
    vals = list(values)
    if not vals or any(v is None or not math.isfinite(v) for v in vals):
        return math.inf
    return float(max(vals) if worst else sum(vals))


def overfit_message(result: TuneResult, pt: PipelineTuning) -> str | None:
    """The warning when the validation logs got worse while the training logs improved."""
    if not result.role("validate"):
        return None
    tb, ta = result.total(pt, "before"), result.total(pt, "after")
    vb, va = result.total(pt, "before", "validate"), result.total(pt, "after", "validate")
    if ta < tb and va > vb:
        return (f"the validation logs got worse ({result.objective} {vb:.4g} -> {va:.4g} m) "
                f"while the training logs improved ({tb:.4g} -> {ta:.4g} m): the tuned "
                "parameters overfit the training logs")
    return None


#: rmse may grow by this share (summed over the logs of a role) before tune warns about a
#: tuning of another statistic
TRADEOFF_SHARE = 0.1


def tradeoff_message(result: TuneResult, pt: PipelineTuning) -> str | None:
    """The warning when another objective improved but the absolute error (rmse) grew by more
    than TRADEOFF_SHARE, on the training or the validation logs: e.g. dyn_rmse (eq. 21 high-
    passes the error) cannot see a slow offset, so it may favour a slow bias estimate."""
    if result.objective == "rmse" or result.total(pt, "after") >= result.total(pt, "before"):
        return None
    for role, what in (("train", "training"), ("validate", "validation")):
        vals = [(pt.before[g.index].get("rmse"), pt.after[g.index].get("rmse"))
                for g in result.role(role)]
        if not vals or any(b is None or a is None for b, a in vals):
            continue
        b, a = sum(v[0] for v in vals), sum(v[1] for v in vals)
        if a > (1.0 + TRADEOFF_SHARE) * b:
            return (f"{result.objective} improved but the rmse of the {what} logs grew "
                    f"({b:.4g} -> {a:.4g} m summed, {100.0 * (a - b) / b:+.0f} %): the tuned "
                    f"parameters trade absolute accuracy for {result.objective}; tune with "
                    "--objective rmse if the absolute height counts")
    return None


def log_notes(infos: list[LogInfo]) -> list[str]:
    """Per log: a missing reference file (tuned against the truth instead) and the warnings of
    its alignment."""
    out = []
    for g in infos:
        if g.reference_note:
            out.append(f"{g.name}: {g.reference_note}")
        out += [f"{g.name}: {w}" for w in ((g.alignment or {}).get("quality") or {}).get(
            "warnings") or []]
    return out
