"""Clock alignment of a reference instrument (tcpest.evaluate.align): known offsets, sub-sample
precision, drift, the lag of causal estimators, and the refusals (flat, periodic, no overlap)."""
import math

import numpy as np
import pytest

from tcpest.sim.field import joint_move_log, make_reference
from tcpest.errors import InputError
from tcpest.estimate.pipelines import get_pipeline
from tcpest.evaluate.align import (Alignment, align_reference, imu_accelerations, sample_at,
                                   three_point_noise, zero_phase_height)
from tcpest.io import read_log
from tcpest.io.reference import read_reference, write_reference


@pytest.fixture(scope="module")
def moves():
    """A 180 s, 100 Hz rigid-boom log with slow joint moves and pumping, and its lag-free height."""
    log, boom = joint_move_log(180.0)
    return log, boom, zero_phase_height(log, boom)


# ------------------------------------------------------------------------------------ helpers
def test_sample_at_interpolates_linearly_never_extrapolates_nor_bridges_gaps():
    t = np.array([0.0, 1.0, 2.0, 5.0, 6.0])
    y = np.array([0.0, 10.0, 20.0, 50.0, np.nan])
    q = np.array([-0.1, 0.0, 0.25, 1.5, 2.0, 3.0, 5.0, 5.5, 6.0, 6.1])
    got = sample_at(t, y, q, max_step=1.5)
    np.testing.assert_array_equal(got[[1, 2, 3, 4, 6]], [0.0, 2.5, 15.0, 20.0, 50.0])
    assert np.isnan(got[[0, 5, 7, 8, 9]]).all()  # outside, in the 3 s gap, next to/at NaN, after
    # at a sample's own time its value, exactly, whatever its neighbour holds
    assert sample_at(t, y, np.array([5.0]))[0] == 50.0


def test_three_point_noise_of_white_noise_on_a_slow_motion_at_irregular_times():
    rng = np.random.default_rng(3)
    t = np.cumsum(rng.uniform(0.03, 0.07, 20000))
    y = 0.5 * np.sin(2 * np.pi * 0.02 * t) + 0.004 * rng.standard_normal(t.size)
    assert three_point_noise(t, y) == pytest.approx(0.004, rel=0.05)


def test_imu_accelerations_of_the_rigid_chain_match_finite_differences(moves):
    log, boom, _ = moves
    th = np.column_stack([log.truth[f"true_theta{i}"] for i in range(1, 5)])
    thd = np.gradient(th, log.t, axis=0)
    thdd = np.gradient(thd, log.t, axis=0)
    ax, ay = imu_accelerations(boom, th, thd, thdd)
    # independent reference: positions of the IMUs from the chain, differentiated twice
    L = np.asarray(boom.segment_lengths)
    for i in range(4):
        px = sum(L[j] * np.cos(th[:, j]) for j in range(i)) + 0.5 * L[i] * np.cos(th[:, i])
        py = sum(L[j] * np.sin(th[:, j]) for j in range(i)) + 0.5 * L[i] * np.sin(th[:, i])
        ddx = np.gradient(np.gradient(px, log.t), log.t)
        ddy = np.gradient(np.gradient(py, log.t), log.t)
        sl = slice(10, -10)
        np.testing.assert_allclose(ax[sl, i], ddx[sl], atol=2e-3)
        np.testing.assert_allclose(ay[sl, i], ddy[sl], atol=2e-3)


# ----------------------------------------------------------------------------- known offsets
@pytest.mark.parametrize("offset", [-17.25, -0.0123, 0.0, 3.4567, 21.03])
def test_known_offset_within_10_ms_at_20_hz_with_noise_jitter_and_dropouts(moves, offset):
    log, boom, y = moves
    t, yr, _ = make_reference(log, rate=20, offset=offset, noise=0.003, jitter=0.3,
                              dropouts=[(60, 64), (100, 101)], seed=7)
    al = align_reference(log.t, y, t, yr)
    assert al.method == "auto" and al.drift_ppm == 0.0
    assert abs(al.offset_s - offset) < 0.010
    q = al.quality
    assert q["peak_corr"] > 0.99 and q["margin"] is None or q["margin"] > 2
    np.testing.assert_allclose(al.to_log_time(t), t + al.offset_s)
    # the curve for the report: its maximum at the coarse peak next to the offset
    assert abs(al.lags_s[np.nanargmax(al.corr)] - offset) <= 0.5 / 20 + 0.01


@pytest.mark.parametrize("rate, bound", [(1, 0.015), (5, 0.010), (50, 0.010)])
def test_known_offset_at_other_reference_rates(moves, rate, bound):
    log, boom, y = moves
    t, yr, _ = make_reference(log, rate=rate, offset=-6.789, noise=0.003, jitter=0.2, seed=rate)
    assert abs(align_reference(log.t, y, t, yr).offset_s + 6.789) < bound


@pytest.mark.parametrize("offset", [-0.0123, 0.0371, 2.0007])
def test_sub_sample_precision_against_an_exact_estimate(moves, offset):
    """Noise-free reference at 20 Hz (50 ms steps) against the true height: the refinement
    recovers offsets far below the reference's and the log's sample steps (< 10 us)."""
    log, _, _ = moves
    t, yr, _ = make_reference(log, rate=20, offset=offset, noise=0.0, jitter=0.3)
    al = align_reference(log.t, log.truth["true_y_tcp"], t, yr)
    assert abs(al.offset_s - offset) < 1e-5


def test_causal_estimators_lag_the_zero_phase_estimate_does_not(moves):
    """The reason for the lag-free estimate: against the observer (eq. 27) the correlation finds
    its lag during joint moves (about 0.1 s), against zero_phase_height the clocks' offset."""
    log, boom, y = moves
    t, yr, _ = make_reference(log, rate=20, offset=4.0, noise=0.003)
    obs = get_pipeline("observer")(log, boom).y_tcp
    lag_obs = align_reference(log.t, obs, t, yr).offset_s - 4.0
    lag_zero = align_reference(log.t, y, t, yr).offset_s - 4.0
    assert 0.05 < lag_obs < 0.2
    assert abs(lag_zero) < 0.01


def test_zero_phase_height_is_accurate_and_keeps_nan_and_gaps(moves):
    log, boom, y = moves
    err = (y - log.truth["true_y_tcp"])[500:-500]
    assert np.sqrt(np.mean(err ** 2)) < 0.015  # m; the plain accelerometer height: ~0.1 m
    sub = log.slice(slice(0, 6000))
    sub.f_xi[100, 2] = np.nan
    y2 = zero_phase_height(sub, boom)
    assert np.isnan(y2[100]) and np.isfinite(np.delete(y2, 100)).all()


# ---------------------------------------------------------------------------------- drift
@pytest.fixture(scope="module")
def long_log():
    log, boom = joint_move_log(1500.0, fs=50.0, seed=11)
    return log, boom, zero_phase_height(log, boom)


@pytest.mark.parametrize("drift", [40.0, -25.0])
def test_drift_is_estimated_in_windows_and_applied(long_log, drift):
    log, boom, y = long_log
    t, yr, _ = make_reference(log, rate=20, offset=-4.321, drift_ppm=drift, noise=0.003, seed=2)
    al = align_reference(log.t, y, t, yr)
    q = al.quality
    assert q["drift_significant"] and al.drift_ppm != 0.0
    assert abs(al.drift_ppm - drift) < 4 * q["drift_ppm_std"] + 1.0
    assert len([w for w in q["windows"] if w["used"]]) >= 10 and q["residual_lag_std_s"] < 0.01
    pivot = 0.5 * (t[0] + t[-1])
    truth = t - 4.321 + drift * 1e-6 * (t - pivot)
    assert np.max(np.abs(al.to_log_time(t) - truth)) < 0.010


def test_no_drift_is_not_applied(long_log):
    log, boom, y = long_log
    t, yr, _ = make_reference(log, rate=20, offset=1.5, drift_ppm=0.0, noise=0.003, seed=4)
    al = align_reference(log.t, y, t, yr)
    assert al.drift_ppm == 0.0 and not al.quality["drift_significant"]
    assert "not significant" in al.quality["drift"]
    assert abs(al.offset_s - 1.5) < 0.005


def test_short_overlaps_are_not_checked_for_drift(moves):
    log, boom, y = moves
    t, yr, _ = make_reference(log, rate=20, offset=1.0, noise=0.003)
    q = align_reference(log.t, y, t, yr).quality
    assert q["windows"] == [] and q["drift"].startswith("not estimated")


# --------------------------------------------------------------------------------- given
def test_given_offset_is_used_and_checked(moves):
    log, boom, y = moves
    t, yr, _ = make_reference(log, rate=20, offset=2.5, noise=0.003)
    al = align_reference(log.t, y, t, yr, given=2.5)
    assert al.method == "given" and al.offset_s == 2.5 and al.quality["warnings"] == []
    assert abs(al.quality["check"]["auto_offset_s"] - 2.5) < 0.01
    wrong = align_reference(log.t, y, t, yr, given=1.9, source="r.csv")
    assert wrong.offset_s == 1.9 and len(wrong.quality["warnings"]) == 1
    msg = wrong.quality["warnings"][0]
    assert msg.startswith("r.csv: given --time-offset +1.900 s, the correlation finds +2.50")
    assert "(t_log = t_ref + offset" in msg and "sign" not in msg
    # a flat reference cannot be checked, but a given offset is never refused
    flat = align_reference(log.t, y, t, np.full_like(yr, 10.0), given=2.5)
    assert flat.offset_s == 2.5 and flat.quality["check"]["status"] == "failed"


def _peak_at(log, y, t, yr, lag):
    """Pearson correlation of the reference with the estimate at one offset (the oracle)."""
    e = np.interp(t + lag, log.t, y)
    ok = (t + lag >= log.t[0]) & (t + lag <= log.t[-1]) & np.isfinite(yr)
    return float(np.corrcoef(e[ok], yr[ok])[0, 1])


def test_a_given_offset_with_the_wrong_sign_is_named_as_such(moves):
    """+8.25 given for a reference whose clock runs 8.25 s ahead (t_log = t_ref - 8.25): the
    warning states both offsets with the convention, both correlations and the sign."""
    log, boom, y = moves
    t, yr, _ = make_reference(log, rate=20, offset=-8.25, noise=0.003)
    al = align_reference(log.t, y, t, yr, given=8.25, source="r.csv")
    assert al.offset_s == 8.25 and al.method == "given"
    [msg] = al.quality["warnings"]
    found = al.quality["check"]["auto_offset_s"]
    assert abs(found + 8.25) < 0.01
    assert msg.startswith(f"r.csv: given --time-offset +8.250 s, the correlation finds "
                          f"{found:+.3f} s (t_log = t_ref + offset;")
    assert "at the given one): the opposite sign (a reference clock ahead of the log's" in msg
    r_given = al.quality["check"]["given_corr"]
    assert r_given == pytest.approx(_peak_at(log, y, t, yr, 8.25), abs=2e-3)
    assert r_given < al.quality["check"]["peak_corr"] - 0.1
    assert f"r = {al.quality['check']['peak_corr']:.3f} there, {r_given:.3f} at the given" in msg


def test_a_given_offset_far_outside_the_search_range_is_checked_around_zero(moves):
    """-100 s given, 2.5 s true: the search around -100 s finds nothing; the check then
    searches the automatic range around 0 and names the offset it finds."""
    log, boom, y = moves
    t, yr, _ = make_reference(log, rate=20, offset=2.5, noise=0.003)
    al = align_reference(log.t, y, t, yr, given=-100.0, source="r.csv")
    assert al.offset_s == -100.0 and al.quality["check"]["status"] == "ok"
    assert abs(al.quality["check"]["auto_offset_s"] - 2.5) < 0.01
    assert al.quality["check"]["search_s"] == [-30.0, 30.0]
    [msg] = al.quality["warnings"]
    assert msg.startswith("r.csv: given --time-offset -100.000 s, the correlation finds +2.50")


def test_alignment_round_trips_through_its_summary(moves):
    log, boom, y = moves
    t, yr, _ = make_reference(log, rate=20, offset=-3.0, noise=0.003)
    al = align_reference(log.t, y, t, yr)
    al.drift_ppm, al.pivot_s = 12.5, 40.0
    back = Alignment.from_summary(al.summary())
    np.testing.assert_array_equal(back.to_log_time(t), al.to_log_time(t))
    np.testing.assert_array_equal(back.corr, al.corr)
    assert back.quality == al.quality and back.method == "auto"


# ------------------------------------------------------------------------------- refusals
def _one_line(exc, *words):
    msg = str(exc.value)
    assert "\n" not in msg and msg.startswith("ref.csv: ")
    for w in words:
        assert w in msg, msg


def test_pumping_alone_is_ambiguous(moves):
    log, boom = joint_move_log(120.0, moves=False)
    t, yr, _ = make_reference(log, rate=20, offset=3.21, noise=0.003)
    with pytest.raises(InputError) as exc:
        align_reference(log.t, zero_phase_height(log, boom), t, yr, source="ref.csv")
    _one_line(exc, "cannot align", "no unique peak", "pumping", "pass --time-offset")


def test_the_simulated_pumping_sample_log_is_ambiguous(tmp_path):
    """The simulator's paper pose 1 (held pose, pumping at 0.3 Hz): periodic only."""
    from tcpest.boom import load_boom
    boom = load_boom(None)
    log = read_log("sample_logs/pose1.csv", boom)
    t, yr, _ = make_reference(log, rate=20, offset=-1.7, noise=0.002)
    with pytest.raises(InputError) as exc:
        align_reference(log.t, zero_phase_height(log, boom), t, yr, source="ref.csv")
    _one_line(exc, "no unique peak")


def test_no_motion_is_too_flat(moves):
    log, boom = joint_move_log(120.0, moves=False, pumping=False)
    t, yr, _ = make_reference(log, rate=20, offset=0.5, noise=0.003)
    with pytest.raises(InputError) as exc:
        align_reference(log.t, zero_phase_height(log, boom), t, yr, source="ref.csv")
    _one_line(exc, "too flat", "noise", "pass --time-offset")


def test_a_reference_of_another_motion_does_not_correlate(moves):
    log, boom, y = moves
    other, _ = joint_move_log(180.0, seed=9)
    t, yr, _ = make_reference(other, rate=20, offset=0.0, noise=0.003)
    with pytest.raises(InputError) as exc:
        align_reference(log.t, y, t, yr, source="ref.csv")
    _one_line(exc, "cannot align")


def test_no_overlap_names_both_spans(moves):
    log, boom, y = moves
    t, yr, _ = make_reference(log, rate=20, offset=0.0, noise=0.003)
    with pytest.raises(InputError) as exc:
        align_reference(log.t, y, t + 1000.0, yr, source="ref.csv")
    _one_line(exc, "no overlap with the log", "start to start: -1001", "--max-offset")


def test_an_offset_beyond_the_search_range_is_at_its_edge(moves):
    log, boom, y = moves
    t, yr, _ = make_reference(log, rate=20, offset=14.0, noise=0.003)
    with pytest.raises(InputError) as exc:
        align_reference(log.t, y, t, yr, max_offset=10.0, source="ref.csv")
    _one_line(exc, "edge of the search range", "larger --max-offset")
    assert abs(align_reference(log.t, y, t, yr, max_offset=10.0, center=10.0).offset_s - 14) < 0.01


def test_alignment_through_a_reference_file(tmp_path, moves):
    """The file round trip: written, read (NaN rows skipped), aligned."""
    log, boom, y = moves
    t, yr, xr = make_reference(log, rate=20, offset=-2.2, noise=0.003, nan_every=50)
    ref = read_reference(write_reference(tmp_path / "a.ref.csv", t, yr, xr), boom)
    assert ref.n_skipped == math.ceil(t.size / 50)
    assert abs(align_reference(log.t, y, ref.t, ref.y_tcp).offset_s + 2.2) < 0.01


FIELD = __import__("pathlib").Path(__file__).resolve().parents[2] / "sample_logs" / "field"


@pytest.mark.parametrize("log_name, ref_name, true_offset", [
    ("pump", "pump.ref.csv", -8.25), ("still.mcap", "still.ref.csv", -12.5)])
def test_field_sample_aligns_within_10_ms_on_the_smoothed_height(log_name, ref_name, true_offset):
    """The field-like sample (a simulated flexible boom, realistic sensors, IMUs mounted off,
    20 Hz references with noise and dropouts; offsets set by sample_logs/make_field_samples.sh):
    the automatic alignment, against the RTS smoother's height, is within 10 ms of the
    generator's offset; the zero-phase height of the segment IMUs alone is further off (its
    kinematics cannot follow the flexible boom's dynamic deflection)."""
    import warnings
    from tcpest.boom import load_boom
    from tcpest.evaluate.reference import align_log
    boom = load_boom(FIELD / "boom.toml")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        log = read_log(FIELD / log_name, boom)
    ref = read_reference(FIELD / ref_name, boom)
    al = align_log(log, boom, ref)
    assert al.quality["height"] == "ekf_rts"
    assert abs(al.offset_s - true_offset) < 0.010
    zp = align_reference(log.t, zero_phase_height(log, boom), ref.t, ref.y_tcp, max_offset=30.0)
    assert abs(zp.offset_s - true_offset) > abs(al.offset_s - true_offset)


def test_without_a_tcp_accelerometer_the_zero_phase_height_aligns():
    """A log of segment IMUs only: the alignment falls back to the zero-phase height."""
    from dataclasses import replace
    from tcpest.evaluate.reference import alignment_height
    log, boom = joint_move_log(120.0, seed=4)
    bare = replace(log, tcp_f_xi=None, tcp_f_zeta=None, tcp_omega=None)
    y, height = alignment_height(bare, boom)
    assert height == "zero_phase_height"
    assert np.array_equal(y, zero_phase_height(bare, boom), equal_nan=True)
    assert alignment_height(log, boom)[1] == "ekf_rts"
