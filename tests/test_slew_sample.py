"""The slewing sample recording (sample_logs/slewing/, made by sample_logs/make_slew_sample.sh):
3-axis IMUs that see its three slews, a boom file whose out-of-plane mounting is the one the
IMUs were mounted with, the TCP above the ground, the slew rate the compensation finds."""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from tcpest.boom import load_boom
from tcpest.estimate.slew import compensate_slew
from tcpest.io import read_log

SAMPLE = Path(__file__).resolve().parent.parent / "sample_logs" / "slewing"
#: the slews of make_slew_sample.sh: (t_start, rate rad/s, hold s), 3 s ramps
SLEWS = ((25.0, 0.10, 12.0), (50.0, -0.15, 12.0), (75.0, 0.20, 12.0))


@pytest.fixture(scope="module")
def boom():
    return load_boom(SAMPLE / "boom.toml")


@pytest.fixture(scope="module")
def log(boom):
    return read_log(SAMPLE / "slew.mcap", boom)


def test_the_sample_is_small_three_axis_with_truth_above_the_ground(log):
    assert (SAMPLE / "slew.mcap").stat().st_size < 2e6
    assert log.has_axes3 and log.tcp_f_n is not None and log.tcp_omega_xi is not None
    assert log.fs == pytest.approx(50.0) and log.duration == pytest.approx(100.0)
    y = log.truth["true_y_tcp"]
    assert np.all(np.isfinite(y)) and y.min() > 0.0


def test_the_truth_has_the_three_slews(log):
    """The true slew rate holds each slew's rate, rests between them, and the slew angle has
    turned by the sum of rate x (ramp + hold)."""
    t, rate = log.t, log.truth["true_slew_rate"]
    for t0, r, hold in SLEWS:
        held = (t > t0 + 3.0) & (t < t0 + 3.0 + hold)
        assert np.allclose(rate[held], r, rtol=0, atol=1e-9)
    rest = np.ones(t.size, bool)
    for t0, _, hold in SLEWS:
        rest &= (t < t0) | (t > t0 + 6.0 + hold)
    assert np.abs(rate[rest]).max() < 1e-9
    turned = sum(r * (3.0 + hold) for _, r, hold in SLEWS)
    assert log.truth["true_slew_angle"][-1] == pytest.approx(turned, abs=1e-6)


def test_the_boom_files_mounting_takes_gravity_off_the_normal_axis(boom):
    """Before the first slew the boom is not turning: read with the boom file's roll_deg and
    yaw_deg every accelerometer's normal axis f_n holds only its bias (gravity lies in the
    boom plane); read without them it holds g times the sine of the mounting's tilt."""
    flat = dataclasses.replace(boom, imus=tuple(dataclasses.replace(s, roll_deg=0.0, yaw_deg=0.0)
                                                 for s in boom.imus))
    for b, low, high in ((boom, 0.0, 0.05), (flat, 0.15, 1.0)):
        lg = read_log(SAMPLE / "slew.mcap", b)
        still = lg.t < 24.0
        f_n = np.column_stack([lg.f_n, lg.tcp_f_n])[still].mean(axis=0)
        assert np.all((np.abs(f_n) >= low) & (np.abs(f_n) < high)), (b.source, f_n)


def test_the_gyros_give_the_slew_rate(log, boom):
    """The compensation's slew rate from the in-plane gyros against the truth, and the three
    slews found where they are."""
    _, comp = compensate_slew(log, boom, "auto")
    err = comp.rate - log.truth["true_slew_rate"]
    assert comp.info["source"] == "gyros" and np.sqrt(np.mean(err ** 2)) < 2e-3
    ivs = comp.info["intervals"]
    assert len(ivs) == 3
    for (t0, r, hold), iv in zip(SLEWS, ivs):
        assert t0 - 2.0 < iv["t_start"] <= t0 + 0.5 and t0 + 5.5 + hold <= iv["t_end"] < t0 + 8 + hold
        assert iv["max_abs_rate"] == pytest.approx(abs(r), abs=0.01)
