"""Errors at the reference's times (tcpest.evaluate.reference): equal to the truth-based
metrics when the reference is the truth at the log's own times, close to them at 20 Hz, and the
skipping rules (warm-up, log gaps, outside the log, NaN estimates)."""
import numpy as np
import pytest

from tcpest.sim.field import joint_move_log, make_reference
from tcpest.errors import InputError, UsageError
from tcpest.estimate.pipelines import DEFAULT_PIPELINES, get_pipeline
from tcpest.evaluate.align import Alignment, sample_at
from tcpest.evaluate.metrics import (compute_metrics, dynamic_error, error_stats,
                                     finite_stretches, settle_time)
from tcpest.evaluate.reference import (evaluate_reference, log_reference_window,
                                       parse_time_offset, reference_metrics)
from tcpest.io.reference import Reference
from tcpest.log import Gap

ZERO = Alignment(offset_s=0.0, method="given")


@pytest.fixture(scope="module")
def run():
    """A 300 s log with moves and pumping, a 6 s gap, NaN estimates; the default pipelines."""
    log, boom = joint_move_log(300.0, seed=2)
    keep = (log.t < 150.0) | (log.t >= 156.0)  # a gap: 150-156 s has no samples
    log = log.slice(slice(None))
    cols = {k: v[keep] for k, v in log.columns().items()}
    i = int(np.flatnonzero(~keep)[0])
    log = type(log).from_columns(cols, log.meta)
    log.meta.gaps = [Gap(i, float(log.t[i - 1]), float(log.t[i]))]
    res = {p: get_pipeline(p)(log, boom) for p in DEFAULT_PIPELINES}
    res["observer"].y_tcp[[3000, 3001, 9000]] = np.nan  # NaN estimates count as n_missing
    return log, boom, res


def _truth_reference(log, t=None):
    t = log.t if t is None else t
    return Reference(t=t, y_tcp=sample_at(log.t, log.truth["true_y_tcp"], t),
                     x_tcp=sample_at(log.t, log.truth["true_x_tcp"], t), source="truth.ref.csv")


def test_truth_at_the_logs_own_times_gives_the_truth_based_metrics_exactly(run):
    log, boom, res = run
    truth = compute_metrics(log, res, 20.0)
    got = reference_metrics(log, res, _truth_reference(log), ZERO, 20.0)
    for p in res:
        for q in ("y_tcp", "x_tcp"):
            a, b = got["pipelines"][p][q], truth["pipelines"][p][q]
            assert set(a) == set(b), (p, q)
            for k in b:
                assert a[k] == pytest.approx(b[k], rel=1e-12, abs=1e-15), (p, q, k)
    assert got["pipelines"]["observer"]["y_tcp"]["n_missing"] == 3
    assert got["evaluation"]["n_samples"] == truth["evaluation"]["n_samples"]
    ref = got["reference"]
    assert ref["samples_used"] == truth["evaluation"]["n_samples"]
    assert ref["method"] == "given" and ref["time_offset_s"] == 0.0


def test_auto_alignment_of_the_truth_finds_zero_and_the_same_metrics(run):
    log, boom, res = run
    m, al = evaluate_reference(log, boom, res, _truth_reference(log), warmup=20.0)
    assert abs(al.offset_s) < 0.005 and al.method == "auto"
    truth = compute_metrics(log, res, 20.0)
    for p in ("observer", "cf", "cf3"):
        assert m["pipelines"][p]["y_tcp"]["rmse"] == pytest.approx(
            truth["pipelines"][p]["y_tcp"]["rmse"], rel=0.01)


@pytest.mark.parametrize("rate", [20, 5])
def test_truth_resampled_at_20_hz_on_a_jittered_clock_is_close(run, rate):
    """Bound: within 2 % for the filtered pipelines (the reference sees a 20 Hz subset of a
    time-correlated error; the estimate is interpolated between 10 ms samples, much finer than
    its error changes) and 8 % for the unfiltered ``accel`` (its error is white sensor noise;
    interpolating between two samples averages it, variance x 2/3 on average)."""
    log, boom, res = run
    t, _, _ = make_reference(log, rate=rate, offset=0.0, noise=0.0, jitter=0.3, seed=5)
    got = reference_metrics(log, res, _truth_reference(log, t), ZERO, 20.0)
    truth = compute_metrics(log, res, 20.0)
    for p in res:
        a, b = got["pipelines"][p]["y_tcp"], truth["pipelines"][p]["y_tcp"]
        rel = 0.08 if p == "accel" else 0.02
        for k in ("rmse", "mae", "std", "dyn_rmse", "dyn_std"):
            assert a[k] == pytest.approx(b[k], rel=rel), (p, k)
        assert abs(a["bias"] - b["bias"]) < 2e-3
        assert a["amp_true"] == pytest.approx(b["amp_true"], rel=0.02 if rate == 20 else 0.05)
        assert a["n"] == pytest.approx(b["n"] * rate / 100.0, rel=0.02)


def test_dyn_rmse_at_one_hz_follows_the_truth_based_one(run):
    """The dyn_* rule (errors at the reference times, interpolated, high-passed on the log's
    grid) against the alternative of treating the reference as uniform at its median rate:
    on a 1 Hz jittered reference the rule stays within 4 %, the alternative is further off."""
    log, boom, res = run
    t, _, _ = make_reference(log, rate=1, offset=0.0, noise=0.0, jitter=0.3, seed=5)
    ref = _truth_reference(log, t)
    got = reference_metrics(log, res, ref, ZERO, 20.0)
    truth = compute_metrics(log, res, 20.0)
    used = log_reference_window(log, ref, ZERO, 20.0)["used"]
    worst_rule, worst_uniform = 0.0, 0.0
    for p in ("accel_lp", "observer", "cf", "cf3"):
        b = truth["pipelines"][p]["y_tcp"]["dyn_rmse"]
        worst_rule = max(worst_rule, abs(got["pipelines"][p]["y_tcp"]["dyn_rmse"] / b - 1))
        err = sample_at(log.t, res[p].y_tcp, t, 1.5 * log.dt) - ref.y_tcp
        dyn = np.full_like(err, np.nan)
        for lo, hi in finite_stretches(np.isfinite(err) & (np.diff(t, prepend=t[0]) < 3)):
            keep = t[lo:hi] >= t[lo] + settle_time()
            dyn[lo:hi] = np.where(keep, dynamic_error(err[lo:hi], 1.0 / np.median(np.diff(t))),
                                  np.nan)
        worst_uniform = max(worst_uniform, abs(error_stats(dyn[used])["rmse"] / b - 1))
    assert worst_rule < 0.04 and worst_uniform > 1.5 * worst_rule  # measured: 3.4 %, 5.8 %


def test_reference_samples_in_the_warmup_gaps_and_outside_are_skipped(run):
    log, boom, res = run
    t = np.arange(-5.0, 310.0, 0.05)
    ref = Reference(t=t, y_tcp=np.full(t.size, 10.0), x_tcp=None, source="r.ref.csv")
    win = log_reference_window(log, ref, ZERO, 20.0)
    assert win["outside"].sum() == np.sum((t < 0) | (t > log.t[-1]))
    assert win["gap"].sum() == np.sum((t > 149.99) & (t < 156.0))
    assert win["warmup"].sum() == np.sum((t >= 0) & (t < 20.0))
    m = reference_metrics(log, res, ref, ZERO, 20.0)
    assert m["reference"]["samples_used"] == int(win["used"].sum())
    assert "x_tcp" not in m["pipelines"]["observer"]  # the reference has no x_tcp
    assert any("inside gaps of the log" in n for n in m["notes"])
    assert any("outside the log" in n for n in m["notes"])


def test_movement_amplitude_of_a_sine_reference(run):
    log, boom, res = run
    t = np.arange(0.0, 299.0, 0.02)
    ref = Reference(t=t, y_tcp=10.0 + 0.05 * np.sin(2 * np.pi * 0.3 * t), x_tcp=None, source="r")
    st = reference_metrics(log, res, ref, ZERO, 20.0)["pipelines"]["cf3"]["y_tcp"]
    # peak-to-peak 2 A; the two windows that straddle the log's 6 s gap hold less of a cycle
    assert st["amp_true"] == pytest.approx(0.10, rel=1e-2)
    assert st["amp_true"] < 0.10
    assert st["n_cycles"] == int((t[-1] - 20.0) * 0.3) - 1  # one lies wholly inside the gap


def test_low_rate_references_note_the_amplitude(run):
    log, boom, res = run
    t = np.arange(0.0, 299.0, 1.0)
    m = reference_metrics(log, res, _truth_reference(log, t), ZERO, 20.0)
    assert any("under-estimate the peaks" in n for n in m["notes"])


def test_no_overlap_and_too_little_overlap(run):
    log, boom, res = run
    ref = _truth_reference(log)
    with pytest.raises(InputError, match=r"^truth.ref.csv: no overlap with the log: with time "
                                         r"offset 1000 s \(given\)"):
        reference_metrics(log, res, ref, Alignment(offset_s=1000.0, method="given"), 20.0)
    with pytest.raises(UsageError, match="after the 20 s warm-up"):
        reference_metrics(log, res, ref, Alignment(offset_s=-285.0, method="given"), 20.0)


@pytest.mark.parametrize("text, value", [("auto", None), (" AUTO ", None), (None, None),
                                         ("-2.5", -2.5), (3, 3.0)])
def test_parse_time_offset(text, value):
    assert parse_time_offset(text) == value


@pytest.mark.parametrize("text", ["abc", "nan", "1s", ""])
def test_time_offset_not_a_number(text):
    with pytest.raises(UsageError, match="--time-offset"):
        parse_time_offset(text)


# ---------------------------------------------------------------------------------- coverage
@pytest.mark.parametrize("a, b", [(0.0, 300.0), (100.0, 190.0), (250.0, 320.0)])
def test_coverage_is_the_share_of_the_log_after_the_warmup_the_reference_spans(run, a, b):
    """A 20 Hz reference over [a, b] on the log's clock: it covers the part of [20 s, end]
    outside the log's 6 s gap that [a, b] spans; below half, a warning with the fraction."""
    log, boom, res = run
    t = np.arange(a, b, 0.05)
    ref = Reference(t=t, y_tcp=np.full(t.size, 10.0), x_tcp=None, source="r.ref.csv")
    al = Alignment(offset_s=0.0, method="given", quality={"warnings": []})
    m = reference_metrics(log, res, ref, al, 20.0)
    gap = float(log.t[log.meta.gaps[0].index] - log.t[log.meta.gaps[0].index - 1])
    lo, hi = max(a, 20.0), min(t[-1], log.t[-1])
    overlap_gap = max(0.0, min(hi, 156.0) - max(lo, 150.0)) > 0
    expected = (hi - lo - (gap if overlap_gap else 0.0)) / (log.t[-1] - 20.0 - gap)
    cov = m["reference"]["coverage"]
    assert cov == pytest.approx(expected, abs=0.002)
    warned = [w for w in al.quality["warnings"] if "of the log after the 20 s warm-up" in w]
    if expected < 0.5:
        n = m["reference"]["samples_used"]
        assert warned == [f"r.ref.csv: the reference covers {100 * cov:.0f} % of the log after "
                          f"the 20 s warm-up ({n} of {t.size} reference samples used, with time "
                          "offset 0 s (given)); the statistics describe that part only: check "
                          "--time-offset (t_log = t_ref + offset) and that the files belong "
                          "together"]
        assert warned[0] in m["notes"]
        # the warning is recorded once, however often the window is taken (tune: per candidate)
        reference_metrics(log, res, ref, al, 20.0)
        assert al.quality["warnings"].count(warned[0]) == 1
    else:
        assert warned == []


def test_a_reference_dropout_is_not_coverage(run):
    log, boom, res = run
    t = np.r_[np.arange(0.0, 60.0, 0.05), np.arange(230.0, 300.0, 0.05)]  # 170 s without
    ref = Reference(t=t, y_tcp=np.full(t.size, 10.0), x_tcp=None, source="r.ref.csv")
    m = reference_metrics(log, res, ref, ZERO, 20.0)
    gap = float(log.t[log.meta.gaps[0].index] - log.t[log.meta.gaps[0].index - 1])
    span = log.t[-1] - 20.0 - gap
    assert m["reference"]["coverage"] == pytest.approx((40.0 + (log.t[-1] - 230.0)) / span,
                                                       abs=0.002)
