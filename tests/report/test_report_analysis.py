"""Numerics behind the report figures against closed forms."""
from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from tcpest.report import analysis as A


def test_welch_psd_peak_and_parseval():
    fs, f0, amp = 50.0, 0.3, 0.2
    t = np.arange(0, 400, 1 / fs)
    x = amp * np.sin(2 * np.pi * f0 * t)
    f, p = A.welch_psd(x, fs, seconds=100.0)
    assert f[np.argmax(p)] == pytest.approx(f0, abs=1 / 100.0)
    # the integral of the one-sided PSD is the variance amp^2 / 2
    assert np.trapezoid(p, f) == pytest.approx(amp ** 2 / 2, rel=0.02)


def test_pump_frequency_from_parameters_or_spectrum():
    assert A.find_pump_frequency({"sim": {"pump_frequency": 0.25}}, None, 100.0)[0] == 0.25
    f, src = A.find_pump_frequency({"pump_period": 4.0}, None, 100.0)
    assert f == 0.25 and "pump_period" in src
    fs = 20.0
    t = np.arange(0, 300, 1 / fs)
    y = 0.1 * np.sin(2 * np.pi * 0.42 * t) + 0.01 * np.sin(2 * np.pi * 3.0 * t)
    f, src = A.find_pump_frequency({}, y, fs)
    assert f == pytest.approx(0.42, abs=1 / 60.0) and "spectral" in src


def test_cycle_amplitudes_of_a_sine_are_twice_the_amplitude():
    fs, f0, amp = 100.0, 0.3, 0.12
    t = np.arange(0, 60, 1 / fs)
    y = 5.0 + amp * np.sin(2 * np.pi * f0 * t + 0.4)
    tm, a = A.cycle_amplitudes(t, y, f0, t_start=10.0)
    assert a.size == int((t[-1] - 10) * f0)  # complete cycles only (the 15th ends after t[-1])
    np.testing.assert_allclose(a, 2 * amp, rtol=2e-3)
    assert np.all(np.diff(tm) == pytest.approx(1 / f0))


def test_sample_interval_stats_jitter():
    rng = np.random.default_rng(1)
    dt = 0.01
    t = np.cumsum(dt + 1e-4 * rng.standard_normal(5000))
    t = np.concatenate([t, t[-1] + 0.5 + np.arange(100) * dt])  # one gap of 0.5 s
    gap = A.gap_mask(t.size - 1, [5000])  # the recorded gap: sample 5000 is the first after it
    assert np.flatnonzero(gap).tolist() == [4999] and np.diff(t)[4999] == pytest.approx(0.5, abs=1e-3)
    st = A.sample_interval_stats(t, dt, gap=gap)
    assert st["jitter_std_s"] == pytest.approx(1e-4, rel=0.05)
    assert st["gaps"] == 1
    assert st["max_s"] == pytest.approx(0.5, abs=1e-3)


def test_nis_window_band_matches_chi_square_of_the_mean():
    rng = np.random.default_rng(2)
    dof, w = 3, 200
    means = rng.chisquare(dof, (4000, w)).mean(axis=1) / dof
    lo, hi = A.nis_window_band(w, dof)
    inside = np.mean((means >= lo) & (means <= hi))
    assert inside == pytest.approx(0.95, abs=0.015)
    assert lo == pytest.approx(stats.chi2.ppf(0.025, w * dof) / (w * dof))


def test_running_mean_ignores_nan():
    x = np.array([1.0, np.nan, 3.0, 3.0, 3.0])
    m = A.running_mean(x, 3)
    assert m[0] == pytest.approx(1.0) and m[1] == pytest.approx(2.0) and m[3] == pytest.approx(3.0)


def test_time_stamp_round_off_is_no_jitter():
    """A uniform time base whose stamps carry float round-off (k * 0.01 s) has no jitter: the
    same rule as the histogram's single bar."""
    t = np.arange(12001) * 0.01
    assert np.ptp(np.diff(t)) > 0  # the round-off is there
    st = A.sample_interval_stats(t, 0.01, gap=np.zeros(t.size - 1, bool))
    assert st["jitter_std_s"] == 0.0 and st["jitter_max_abs_s"] == 0.0
