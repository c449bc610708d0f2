"""Rauch-Tung-Striebel smoother over the EKF of :mod:`tcpest.estimate.ekf_model` (offline).

Backward pass, per step k (F_k the Jacobian of the transition k -> k + 1 at the posterior):
C_k = P_k F_k^T P_{k+1|k}^-1, x_s,k = x_k + C_k (x_s,k+1 - x_{k+1|k}),
P_s,k = P_k + C_k (P_s,k+1 - P_{k+1|k}) C_k^T.

Memory: the forward pass keeps only checkpoints of the posterior (x, P) every ``every``
samples. The backward pass walks the blocks from the end, re-runs the filter over each block
from its checkpoint (:func:`tcpest.estimate.ekf_fast.filter_loop`, the same compiled steps, so
the re-run reproduces the forward pass exactly) and smooths the block. What is kept for the
backward pass grows as n / every * d^2, i.e. O(n d) for every >= d, instead of the
n * 3 d^2 floats of keeping every covariance, prediction and Jacobian; the price is one more
forward pass.
"""
from __future__ import annotations

import numpy as np

from tcpest.errors import EstimatorError
from tcpest.estimate.ekf_fast import (Checkpoints, Tape, empty_outputs, filter_loop, run_filter,
                                      tape_arrays)
from tcpest.estimate.ekf_model import (BoomModel, StepInputs, copy2_to, copy_to, fill, sparse_matmul,
                                       sparse_rows, state_size, work_arrays)
from tcpest.estimate.jit import jit

#: default checkpoint interval (samples); >= the state size keeps the checkpoints O(n d)
EVERY = 256


@jit
def _cholesky(A, L):
    """L <- lower Cholesky factor of the symmetric A; False if A is not positive definite."""
    d = A.shape[0]
    for j in range(d):
        s = A[j, j]
        for c in range(j):
            s -= L[j, c] * L[j, c]
        if not s > 0.0:
            return False
        ljj = np.sqrt(s)
        L[j, j] = ljj
        for i in range(j + 1, d):
            t = A[i, j]
            for c in range(j):
                t -= L[i, c] * L[j, c]
            L[i, j] = t / ljj
        for i in range(j):
            L[i, j] = 0.0
    return True


@jit
def rts_step(x_post, P_post, x_prior, P_prior, F, xs, Ps, xs_out, Ps_out, w):
    """One backward step: (xs_out, Ps_out) <- smoothed sample k from the smoothed sample k + 1
    (xs, Ps), the posterior of k, the prediction of k + 1 and F_k. False if P_{k+1|k} is not
    positive definite. Row operations throughout (vectorisable)."""
    d = x_post.shape[0]
    L, Ct, E = w.M, w.M2, w.Qk
    if not _cholesky(P_prior, L):
        return False
    cols, cnt = w.cols, w.cnt
    sparse_rows(F, cols, cnt)
    sparse_matmul(F, cols, cnt, P_post, Ct)  # C^T <- F P_post ...
    for i in range(d):  # ... <- P_prior^-1 F P_post: L z = C^T, then L^T C^T = z
        for c in range(i):
            f = L[i, c]
            for j in range(d):
                Ct[i, j] -= f * Ct[c, j]
        f = 1.0 / L[i, i]
        for j in range(d):
            Ct[i, j] *= f
    for i in range(d - 1, -1, -1):
        for c in range(i + 1, d):
            f = L[c, i]
            for j in range(d):
                Ct[i, j] -= f * Ct[c, j]
        f = 1.0 / L[i, i]
        for j in range(d):
            Ct[i, j] *= f
    copy_to(xs_out, x_post)
    for c in range(d):  # xs_out = x_post + C (xs - x_prior)
        f = xs[c] - x_prior[c]
        for i in range(d):
            xs_out[i] += Ct[c, i] * f
    for i in range(d):  # E <- Ps - P_prior
        for j in range(d):
            E[i, j] = Ps[i, j] - P_prior[i, j]
    D = w.F  # D <- C E
    for i in range(d):
        fill(D[i], 0.0)
        for c in range(d):
            f = Ct[c, i]
            for j in range(d):
                D[i, j] += f * E[c, j]
    for i in range(d):  # Ps_out <- P_post + D C^T, upper triangle mirrored
        for j in range(d):
            Ps_out[i, j] = P_post[i, j]
        for c in range(d):
            f = D[i, c]
            for j in range(i, d):
                Ps_out[i, j] += f * Ct[c, j]
        for j in range(i):
            Ps_out[i, j] = Ps_out[j, i]
    return True


@jit
def rts_backward(tape, m, xs_end, Ps_end, xs_out, var_out, k_out, w):
    """Backward pass over samples 0..m of ``tape`` (as :func:`filter_tape` fills it), starting
    from the smoothed sample m (xs_end, Ps_end), which it overwrites with the smoothed sample 0.
    xs_out, var_out[k_out + j] <- smoothed state and variances of sample j < m. Returns -1, or
    the j where P_{j+1|j} was not positive definite."""
    d = xs_end.shape[0]
    xs_k = np.empty(d)
    Ps_k = np.empty((d, d))
    for j in range(m - 1, -1, -1):
        if not rts_step(tape.x_post[j], tape.P_post[j], tape.x_prior[j + 1], tape.P_prior[j + 1],
                        tape.F[j], xs_end, Ps_end, xs_k, Ps_k, w):
            return j
        copy_to(xs_end, xs_k)
        copy2_to(Ps_end, Ps_k)
        copy_to(xs_out[k_out + j], xs_k)
        for i in range(d):
            var_out[k_out + j, i] = Ps_k[i, i]
    return -1


def smooth_checkpointed(model: BoomModel, inp: StepInputs, checkpoints: Checkpoints) -> tuple:
    """Smoothed states and variances (n, d) from the checkpoints of the forward pass: blocks
    from the last, each re-run from its checkpoint into one reused tape, then smoothed.

    The loop over blocks stays in Python (one compiled call per block, ~10 us each): compiling
    it would link the filter loop and the backward pass into one more kernel for seconds of
    compile time and nothing at run time.
    """
    n = inp.f_xi.shape[0]
    d = state_size(model.n_seg, model.height)
    every = checkpoints.every
    xs, var = np.empty((n, d)), np.empty((n, d))
    tape, w = tape_arrays(model, every), work_arrays(model)
    no_out, no_x, no_P = empty_outputs(d, model.n_seg), np.empty((0, d)), np.empty((0, d, d))
    xs_end, Ps_end = np.empty(d), np.empty((d, d))  # the smoothed sample after the block
    for c in range((n - 1) // every, -1, -1):
        k0 = c * every
        m = min(every, n - 1 - k0)
        filter_loop(model, inp, checkpoints.x[c].copy(), checkpoints.P[c].copy(), k0, k0 + m + 1,
                    False, no_out, 0, no_x, no_P, tape, w)
        if k0 + m == n - 1:  # the last sample: smoothed = filtered
            xs_end[:], Ps_end[:] = tape.x_post[m], tape.P_post[m]
            xs[n - 1], var[n - 1] = xs_end, np.diagonal(Ps_end)
        j = rts_backward(tape, m, xs_end, Ps_end, xs, var, k0, w)
        _check(k0 + j if j >= 0 else -1)
    return xs, var


def smooth_full(x_post, P_post, x_prior, P_prior, F) -> tuple:
    """Smoothed states and variances (n, d) from every posterior x_post, P_post, prediction
    x_prior, P_prior (of sample k from k - 1) and Jacobian F (of step k -> k + 1) kept, as the
    filterpy reference engine keeps them."""
    n, d = np.shape(x_post)
    xs, var = np.empty((n, d)), np.empty((n, d))
    xs[-1] = x_post[-1]
    var[-1] = np.diagonal(P_post[-1])
    xs_end, Ps_end = np.array(x_post[-1], dtype=float), np.array(P_post[-1], dtype=float)
    tape = Tape(*(np.ascontiguousarray(a, dtype=float)
                  for a in (x_post, P_post, x_prior, P_prior, F)))
    _check(rts_backward(tape, n - 1, xs_end, Ps_end, xs, var, 0, work_arrays(d=d)))
    return xs, var


def rts_smooth(model: BoomModel, inp: StepInputs, x0, P0, every: int = EVERY) -> dict:
    """Forward EKF pass keeping checkpoints, then the blocked backward pass. Returns x, var
    (n, d) smoothed, nis, dof (n,) of the forward pass and the checkpoints."""
    out = run_filter(model, inp, x0, P0, keep=False, every=max(1, int(every)))
    out["x"], out["var"] = smooth_checkpointed(model, inp, out["checkpoints"])
    return out


def _check(k: int) -> None:
    if k >= 0:
        raise EstimatorError(f"ekf_rts: the predicted covariance at sample {k + 1} is not positive "
                             "definite; check the noise parameters (no zero or negative figures)")
