"""The reference instrument of a stored run and the errors of each pipeline at its samples.

A run evaluated against a reference records it in metrics.json's ``reference`` block (file,
SHA-256, alignment). The per-sample errors at the reference's times are not stored; they are
taken again here from the estimates and the reference file (re-read and checked against its
SHA-256, or passed in), with the same rules as the statistics
(:mod:`tcpest.evaluate.reference`). Never re-runs an estimator.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tcpest.errors import TcpestError
from tcpest.evaluate.reference import errors_at, reference_window
from tcpest.io.reference import read_run_reference


@dataclass
class ReferenceView:
    """The reference on the log's clock and the errors of each pipeline at its used samples."""

    block: object  # tcpest.runfolder.ReferenceRecord: metrics.json's "reference"
    t: np.ndarray  # s, log clock: every reference sample
    y: np.ndarray  # m
    used: np.ndarray  # mask of the samples the statistics use
    errors: dict[str, np.ndarray] = field(default_factory=dict)  # at t[used]
    t_ref: np.ndarray | None = None  # s, the reference's own clock
    shown: np.ndarray | None = None  # mask: inside the log, not in a gap (warm-up included)
    errors_shown: dict[str, np.ndarray] = field(default_factory=dict)  # at t[shown]

    @property
    def t_used(self) -> np.ndarray:
        return self.t[self.used]

    def dropouts(self) -> np.ndarray:
        """The mask over the reference's intervals (``np.diff(t_ref)``) of its dropouts, as
        metrics.json's reference block records them (``Reference.gaps``): the one definition
        the table, the interval histogram and the error lines use."""
        if self.t_ref is None or self.t_ref.size < 2:
            return np.zeros(0, bool)
        return np.isin(self.t_ref[:-1], np.asarray([g.t_before for g in self.block.gaps], float))

    def error_lines(self) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """(t, errors) of every reference sample inside the log (warm-up included) with a NaN
        inserted at each dropout and wherever samples are left out (outside the log, in its
        gaps), so a plotted line breaks there."""
        idx = np.flatnonzero(self.shown)
        drop = self.dropouts()
        brk = np.diff(idx) > 1
        if drop.size:
            brk |= drop[idx[:-1]]
        cut = np.flatnonzero(brk) + 1
        ins = lambda a: np.insert(np.asarray(a, float), cut, np.nan)
        return ins(self.t[self.shown]), {p: ins(e) for p, e in self.errors_shown.items()}


def reference_view(run, reference=None) -> tuple[ReferenceView | None, str]:
    """(view, note) of a loaded run folder (:class:`tcpest.runfolder.RunRecord`): None and ""
    without a reference or estimates; None and a note when the reference file is gone, changed
    or the estimates do not fit it. ``reference``: the run's Reference (None: re-read)."""
    block, est = run.reference, run.estimates
    if block is None or est is None:
        return None, ""
    t_log = est.t
    try:
        ref = reference if reference is not None else \
            read_run_reference({"file": block.file or "", "sha256": block.sha256})
        al = run.alignment
        gaps = [(g.t_before, g.t_after) for g in run.info.log.gaps]
        win = reference_window(t_log, gaps, al.to_log_time(ref.t), run.warmup, ref.source)
    except (TcpestError, ValueError) as exc:
        return None, f"reference-time figures omitted: {exc}"
    dt = run.info.log.dt or float(np.median(np.diff(t_log)))
    t, used = win["t"], win["used"]
    shown = ~win["outside"] & ~win["gap"]
    shown_err = {p: errors_at(t_log, y, t[shown], ref.y_tcp[shown], dt)
                 for p, y in est.heights().items()}
    at_used = used[shown]
    return ReferenceView(block=block, t=t, y=ref.y_tcp, used=used,
                         errors={p: e[at_used] for p, e in shown_err.items()}, t_ref=ref.t,
                         shown=shown, errors_shown=shown_err), ""
