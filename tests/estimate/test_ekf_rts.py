"""The checkpointed RTS smoother (tcpest.estimate.rts) against a full-storage smoother kept here:
the same results on logs with NaN samples and gaps, independent of the checkpoint interval, and
what it keeps for the backward pass is O(n d), not O(n d^2)."""
from __future__ import annotations

import numpy as np
import pytest

from test_ekf import BOOM, noisy_log, with_nans
from tcpest.errors import EstimatorError
from tcpest.estimate import ekf, ekf_fast, rts
from tcpest.estimate.ekf_model import initial_state, make_inputs, make_model, state_size
from tcpest.estimate.ekf_noise import filter_noise
from tcpest.estimate.ekf_params import EkfParams
from tcpest.log import Gap


def full_storage_rts(x_post, P_post, x_prior, P_prior, F):
    """Textbook RTS backward pass over every stored posterior, prediction and Jacobian."""
    xs, Ps = x_post.copy(), P_post.copy()
    for k in range(len(xs) - 2, -1, -1):
        C = np.linalg.solve(P_prior[k + 1], F[k] @ P_post[k]).T
        xs[k] = x_post[k] + C @ (xs[k + 1] - x_prior[k + 1])
        Ps[k] = P_post[k] + C @ (Ps[k + 1] - P_prior[k + 1]) @ C.T
    return xs, np.diagonal(Ps, axis1=1, axis2=2)


def _filter_args(log, coupled=True, bias0=None):
    noise = filter_noise(EkfParams(coupled=coupled), log.dt, log.n_segments)
    model = make_model(noise, BOOM.segment_lengths, BOOM.base_height, height=True)
    inp = make_inputs(noise, log.f_xi, log.f_zeta, log.omega, log.tcp_f_xi, log.tcp_f_zeta)
    return model, inp, *initial_state(model, noise, inp, bias0)


def _assert_same(xs, vs, xs_ref, vs_ref):
    np.testing.assert_allclose(xs, xs_ref, rtol=0, atol=1e-10)
    # the smoothed variance of the nearly constant TCP accel bias is ill-conditioned (the
    # difference of nearly equal covariances): relative agreement 1e-8 there, 1e-12 elsewhere
    np.testing.assert_allclose(vs[:, :-1], vs_ref[:, :-1], rtol=1e-10, atol=1e-15)
    np.testing.assert_allclose(vs[:, -1], vs_ref[:, -1], rtol=1e-8)


@pytest.mark.parametrize("coupled", [True, False])
def test_checkpointed_smoother_equals_full_storage_on_a_log_with_nans(coupled):
    log = with_nans(noisy_log(5.0, seed=4))
    args = _filter_args(log, coupled)
    tape = ekf_fast.full_tape(*args)
    xs_ref, vs_ref = full_storage_rts(tape["x"], tape["P"], tape["x_prior"], tape["P_prior"], tape["F"])
    out = rts.rts_smooth(*args, every=64)
    _assert_same(out["x"], out["var"], xs_ref, vs_ref)
    # the smoothed estimate is not the filtered one (the smoother did something)
    assert np.max(np.abs(out["x"][:-1] - tape["x"][:-1])) > 1e-4


def test_the_checkpoint_interval_does_not_change_the_result():
    log = with_nans(noisy_log(4.0, seed=5))
    args = _filter_args(log)
    n = log.n_samples
    ref = rts.rts_smooth(*args, every=256)
    for every in (1, 2, 7, 100, n - 1, n, n + 5):
        out = rts.rts_smooth(*args, every=every)
        np.testing.assert_array_equal(out["x"], ref["x"], err_msg=f"every={every}")
        np.testing.assert_array_equal(out["var"], ref["var"], err_msg=f"every={every}")


def test_pipeline_with_gaps_equals_full_storage_per_piece():
    log = with_nans(noisy_log(6.0, seed=6))
    log.meta.gaps.append(Gap(index=250, t_before=2.49, t_after=2.5))
    log.meta.gaps.append(Gap(index=420, t_before=4.19, t_after=4.2))
    res = ekf.run_ekf_rts(log, BOOM)
    assert res.info["pieces"] == 3
    N = log.n_segments
    for sl in log.pieces():  # each piece from its own fitted gyro biases (start "fit")
        piece = log.slice(sl)
        tape = ekf_fast.full_tape(*_filter_args(piece, bias0=ekf.initial_biases(piece, EkfParams())))
        xs_ref, vs_ref = full_storage_rts(tape["x"], tape["P"], tape["x_prior"], tape["P_prior"],
                                          tape["F"])
        np.testing.assert_allclose(res.theta[sl], xs_ref[:, :N], rtol=0, atol=1e-10)
        np.testing.assert_allclose(res.y_tcp[sl], xs_ref[:, 2 * N], rtol=0, atol=1e-10)
        np.testing.assert_allclose(res.channels["tcp_accel_bias"][sl], xs_ref[:, -1], atol=1e-10)
        np.testing.assert_allclose(res.channels["sigma_tcp_accel_bias"][sl], np.sqrt(vs_ref[:, -1]),
                                   rtol=1e-8)


@pytest.mark.parametrize("n_seg", [3, 4, 5])
def test_what_the_backward_pass_keeps_is_linear_in_n_times_the_state(n_seg):
    """Structural: the checkpoints are n / every posteriors, i.e. at most ~n * d floats for
    every >= d, and the per-block tape does not grow with the log."""
    from tcpest.boom import Boom

    lengths = {3: (10.0, 9.0, 8.0), 4: (9.0, 8.0, 8.0, 7.5), 5: (8.0, 7.0, 7.0, 6.0, 5.0)}[n_seg]
    boom = Boom(base_height=3.0, segment_lengths=lengths)
    d = state_size(n_seg, True)
    kept = {}
    for seconds in (4.0, 8.0):
        log = noisy_log(seconds, boom=boom, theta0=np.radians(np.linspace(20, -10, n_seg)),
                        gyro_bias=np.zeros(n_seg))
        noise = filter_noise(EkfParams(coupled=True), log.dt, n_seg)
        model = make_model(noise, boom.segment_lengths, boom.base_height, height=True)
        inp = make_inputs(noise, log.f_xi, log.f_zeta, log.omega, log.tcp_f_xi, log.tcp_f_zeta)
        out = rts.rts_smooth(model, inp, *initial_state(model, noise, inp))
        ck = out["checkpoints"]
        n = log.n_samples
        assert ck.every == rts.EVERY >= d
        assert ck.nbytes <= 8 * (n // ck.every + 1) * (d + d * d)
        assert ck.nbytes <= 8 * n * d  # O(n d), against 8 * n * 3 d^2 for full storage
        tape_bytes = sum(a.nbytes for a in ekf_fast.tape_arrays(model, ck.every))
        assert tape_bytes <= 8 * (ck.every + 1) * (3 * d * d + 2 * d)  # per block, not per log
        kept[seconds] = ck.nbytes
    assert kept[8.0] <= 2 * kept[4.0] + 8 * (d + d * d)


def test_a_covariance_that_is_not_positive_definite_is_a_clear_error():
    log = noisy_log(1.0)
    model, inp, x0, P0 = _filter_args(log)
    bad = model._replace(Q=-model.Q * 1e6, Q_tcp_missing=-model.Q_tcp_missing * 1e6)
    with pytest.raises(EstimatorError, match="not positive definite"):
        rts.rts_smooth(bad, inp, x0, P0)
