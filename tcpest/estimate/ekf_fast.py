"""Compiled loop of the Kalman pipelines over the model of :mod:`tcpest.estimate.ekf_model`.

One loop, :func:`filter_loop`, compiled once (the model's :func:`~ekf_model.predict` and
:func:`~ekf_model.update` inlined into it), serves two uses: :func:`run_filter` runs the EKF
over a whole log (per sample: the update with the sample's accelerometers, then the prediction
to the next sample), optionally keeping checkpoints of the posterior every ``every`` samples;
:func:`filter_tape` re-runs it from a checkpoint over one block keeping every posterior,
prediction and Jacobian, which is what the RTS backward pass of :mod:`tcpest.estimate.rts`
needs. The re-run executes the same compiled code on the same numbers, so it reproduces the
forward pass bit for bit.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from tcpest.estimate.ekf_model import (BoomModel, StepInputs, copy2_to, copy_to, predict, state_size,
                                       update, work_arrays)
from tcpest.estimate.jit import jit


class Checkpoints(NamedTuple):
    """Posteriors (x, P) at samples 0, every, 2 every, ... of a forward pass."""

    every: int
    x: np.ndarray  # (c, d)
    P: np.ndarray  # (c, d, d)

    @property
    def nbytes(self) -> int:
        return self.x.nbytes + self.P.nbytes


class Outputs(NamedTuple):
    """Per-sample outputs of the loop (arrays with no rows are not written)."""

    x: np.ndarray  # (n, d) posterior
    var: np.ndarray  # (n, d) its variances
    nis: np.ndarray  # (n,) normalised innovation squared (NaN without rows)
    dof: np.ndarray  # (n,) rows used
    nis_g: np.ndarray  # (n,) the NIS's share along gravity (NaN without accelerometer rows)
    seg_nis: np.ndarray  # (n, N) each segment's share of the NIS (NaN: no sample)


class Tape(NamedTuple):
    """Everything of a block of m + 1 samples from sample k0 (arrays with no rows: not kept)."""

    x_post: np.ndarray  # (m + 1, d) posterior of k0 + j
    P_post: np.ndarray  # (m + 1, d, d)
    x_prior: np.ndarray  # (m + 1, d) prediction of k0 + j from k0 + j - 1 (j >= 1)
    P_prior: np.ndarray  # (m + 1, d, d)
    F: np.ndarray  # (m, d, d) Jacobian of step k0 + j -> k0 + j + 1


def empty_tape(d: int) -> Tape:
    return Tape(np.empty((0, d)), np.empty((0, d, d)), np.empty((0, d)), np.empty((0, d, d)),
                np.empty((0, d, d)))


def empty_outputs(d: int, n_seg: int) -> Outputs:
    return Outputs(np.empty((0, d)), np.empty((0, d)), np.empty(0), np.empty(0), np.empty(0),
                   np.empty((0, n_seg)))


@jit
def filter_loop(model, inp, x, P, k0, k1, from_prior, out, every, ck_x, ck_P, tape, w):
    """The EKF over samples k0..k1-1. ``from_prior``: (x, P) is the prediction of sample k0
    (its update comes first); else the posterior of k0. Writes the outputs, the checkpoints
    (posterior of every k with k % every == 0, when every > 0) and the tape that have rows."""
    for k in range(k0, k1):
        j = k - k0
        if k > k0:
            predict(model, x, P, inp, k - 1, w)
            if tape.F.shape[0] > 0:
                copy2_to(tape.F[j - 1], w.F)
                copy_to(tape.x_prior[j], x)
                copy2_to(tape.P_prior[j], P)
        if k > k0 or from_prior:
            e, m, e_g = update(model, x, P, inp, k, w)
            if out.nis.shape[0] > 0:
                out.nis[k] = e if m > 0 else np.nan
                out.dof[k] = m
                out.nis_g[k] = e_g if m > (1 if model.height else 0) else np.nan
            if out.seg_nis.shape[0] > 0:
                copy_to(out.seg_nis[k], w.seg_nis)
        if out.x.shape[0] > 0:
            copy_to(out.x[k], x)
            for i in range(x.shape[0]):
                out.var[k, i] = P[i, i]
        if every > 0 and k % every == 0:
            copy_to(ck_x[k // every], x)
            copy2_to(ck_P[k // every], P)
        if tape.x_post.shape[0] > 0:
            copy_to(tape.x_post[j], x)
            copy2_to(tape.P_post[j], P)


def run_filter(model: BoomModel, inp: StepInputs, x0, P0, keep: bool = True, every: int = 0,
               seg_nis: bool = False) -> dict:
    """The EKF over the log: x (n, d) posteriors, var (n, d) their variances (no rows without
    ``keep``), nis (n,) and dof (n,) (rows used; NaN NIS without rows), nis_g (n,) the share of
    the accelerometer rows' components along gravity, with ``seg_nis`` the
    (n, N) share of each segment, and with ``every`` > 0 the :class:`Checkpoints` of the
    posterior every ``every`` samples."""
    n = inp.f_xi.shape[0]
    d = state_size(model.n_seg, model.height)
    rows = n if keep else 0
    out = Outputs(np.empty((rows, d)), np.empty((rows, d)), np.empty(n), np.zeros(n), np.empty(n),
                  np.empty((n if seg_nis else 0, model.n_seg)))
    c = -(-n // every) if every > 0 else 0
    ck = Checkpoints(every, np.empty((c, d)), np.empty((c, d, d)))
    filter_loop(model, inp, np.array(x0, dtype=float), np.array(P0, dtype=float), 0, n, True, out,
                every, ck.x, ck.P, empty_tape(d), work_arrays(model))
    res = out._asdict()
    if every > 0:
        res["checkpoints"] = ck
    return res


def tape_arrays(model: BoomModel, m: int) -> Tape:
    """A :class:`Tape` for blocks of up to m steps."""
    d = state_size(model.n_seg, model.height)
    return Tape(np.empty((m + 1, d)), np.empty((m + 1, d, d)), np.zeros((m + 1, d)),
                np.zeros((m + 1, d, d)), np.zeros((max(m, 1), d, d)))


def filter_tape(model: BoomModel, inp: StepInputs, x, P, k0: int, tape: Tape, m: int | None = None,
                w=None) -> None:
    """Re-run the filter from the posterior (x, P) of sample k0 over the next m samples
    (default: as many as ``tape`` holds), filling ``tape`` (x, P overwritten)."""
    d = state_size(model.n_seg, model.height)
    m = tape.x_post.shape[0] - 1 if m is None else m
    filter_loop(model, inp, x, P, k0, k0 + m + 1, False, empty_outputs(d, model.n_seg), 0,
                np.empty((0, d)), np.empty((0, d, d)), tape, work_arrays(model) if w is None else w)


def full_tape(model: BoomModel, inp: StepInputs, x0, P0) -> dict:
    """Every posterior x, P, prediction x_prior, P_prior (of sample k from k - 1; entry 0 the
    prior) and Jacobian F (of step k -> k + 1; F[n - 1] = 0) of the filter over the whole log:
    n * 3 d^2 floats, for checks on short logs (the smoother itself re-runs blocks instead)."""
    n = inp.f_xi.shape[0]
    first = run_filter(model, inp, x0, P0, keep=False, every=n)["checkpoints"]
    t = tape_arrays(model, n - 1)
    t = t._replace(F=np.zeros((n,) + t.P_post.shape[1:]))
    filter_tape(model, inp, first.x[0].copy(), first.P[0].copy(), 0, t)
    t.x_prior[0], t.P_prior[0] = x0, P0
    return {"x": t.x_post, "P": t.P_post, "x_prior": t.x_prior, "P_prior": t.P_prior, "F": t.F}
