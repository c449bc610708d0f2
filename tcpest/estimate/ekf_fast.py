"""Compiled loops of the Kalman pipelines over the model of :mod:`tcpest.estimate.ekf_model`.

:func:`run_filter` runs the EKF over a whole log (per sample: the update with the sample's
accelerometers, then the prediction to the next sample) and optionally keeps checkpoints of the
posterior every ``every`` samples; :func:`filter_tape` re-runs it from a checkpoint over one
block keeping every posterior, prediction and Jacobian, which is what the RTS backward pass of
:mod:`tcpest.estimate.rts` needs. Both loops call the model's :func:`~ekf_model.predict` and
:func:`~ekf_model.update`, so a re-run reproduces the forward pass bit for bit.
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


@jit
def _forward(model, inp, x, P, out_x, out_var, nis, dof, every, ck_x, ck_P, w):
    """The filter over all samples; x, P: the prior of sample 0, overwritten."""
    n = nis.shape[0]
    keep = out_x.shape[0] > 0
    for k in range(n):
        if k > 0:
            predict(model, x, P, inp, k - 1, w)
        e, m = update(model, x, P, inp, k, w)
        nis[k] = e if m > 0 else np.nan
        dof[k] = m
        if keep:
            copy_to(out_x[k], x)
            for i in range(x.shape[0]):
                out_var[k, i] = P[i, i]
        if every > 0 and k % every == 0:
            copy_to(ck_x[k // every], x)
            copy2_to(ck_P[k // every], P)


def run_filter(model: BoomModel, inp: StepInputs, x0, P0, keep: bool = True,
               every: int = 0) -> dict:
    """The EKF over the log: x (n, d) posteriors, var (n, d) their variances (empty without
    ``keep``), nis (n,) and dof (n,) (rows used; NaN NIS without rows) and with ``every`` > 0
    the :class:`Checkpoints` of the posterior every ``every`` samples."""
    n = inp.f_xi.shape[0]
    d = state_size(model.n_seg, model.height)
    rows = n if keep else 0
    out = {"x": np.empty((rows, d)), "var": np.empty((rows, d)), "nis": np.empty(n),
           "dof": np.zeros(n)}
    c = -(-n // every) if every > 0 else 0
    ck = Checkpoints(every, np.empty((c, d)), np.empty((c, d, d)))
    _forward(model, inp, np.array(x0, dtype=float), np.array(P0, dtype=float), out["x"], out["var"],
             out["nis"], out["dof"], every, ck.x, ck.P, work_arrays(model))
    if every > 0:
        out["checkpoints"] = ck
    return out


@jit
def filter_tape(model, inp, x, P, k0, x_post, P_post, x_prior, P_prior, F, w):
    """Re-run the filter from the posterior (x, P) of sample k0 over the next m = len(x_post) - 1
    samples: x_post, P_post[j] the posterior of sample k0 + j (j = 0..m), x_prior, P_prior[j] its
    prediction from k0 + j - 1 (j >= 1), F[j] the Jacobian of step k0 + j -> k0 + j + 1."""
    copy_to(x_post[0], x)
    copy2_to(P_post[0], P)
    for j in range(x_post.shape[0] - 1):
        predict(model, x, P, inp, k0 + j, w)
        copy2_to(F[j], w.F)
        copy_to(x_prior[j + 1], x)
        copy2_to(P_prior[j + 1], P)
        update(model, x, P, inp, k0 + j + 1, w)
        copy_to(x_post[j + 1], x)
        copy2_to(P_post[j + 1], P)


def tape_arrays(model: BoomModel, m: int) -> tuple:
    """Arrays for :func:`filter_tape` over m steps: x_post, P_post, x_prior, P_prior, F."""
    d = state_size(model.n_seg, model.height)
    return (np.empty((m + 1, d)), np.empty((m + 1, d, d)), np.zeros((m + 1, d)),
            np.zeros((m + 1, d, d)), np.empty((max(m, 1), d, d)))


def full_tape(model: BoomModel, inp: StepInputs, x0, P0) -> dict:
    """Every posterior x, P, prediction x_prior, P_prior (of sample k from k - 1; entry 0 the
    prior) and Jacobian F (of step k -> k + 1) of the filter over the whole log: n * 3 d^2
    floats, for checks on short logs (the smoother itself re-runs blocks instead)."""
    n = inp.f_xi.shape[0]
    first = run_filter(model, inp, x0, P0, keep=False, every=n)["checkpoints"]
    x_post, P_post, x_prior, P_prior, _ = tape_arrays(model, n - 1)
    F = np.zeros((n,) + P_post.shape[1:])  # no step after the last sample: F[n - 1] = 0
    filter_tape(model, inp, first.x[0].copy(), first.P[0].copy(), 0, x_post, P_post, x_prior,
                P_prior, F, work_arrays(model))
    x_prior[0], P_prior[0] = x0, P0
    return {"x": x_post, "P": P_post, "x_prior": x_prior, "P_prior": P_prior, "F": F}
