"""Pumping force F_d: amplitude, period, abrupt changeover, start time."""
import numpy as np
import pytest

from tcpest.sim.disturbance import pumping_force
from tcpest.sim.params import DisturbanceParams


def test_shape_period_and_start():
    p = DisturbanceParams(t_start=2.0)
    t = np.arange(0, 40, 0.001)
    f = pumping_force(t, p)
    assert np.all(f[t < 2.0] == 0.0)
    assert f.min() == -700.0 and f.max() == 0.0
    on = t >= 2.0
    # periodic with 1/0.3 s
    T = 1 / 0.3
    ts = np.random.default_rng(0).uniform(2.0, 30.0, 2000)
    np.testing.assert_array_equal(pumping_force(ts, p), pumping_force(ts + T, p))
    # duty: the force is on during stroke_fraction of each cycle
    whole = on & (t < 2.0 + 10 * T)
    assert np.mean(f[whole] < 0) == pytest.approx(p.stroke_fraction, abs=1e-3)
    # transitions are abrupt: a jump of the full amplitude within one sample
    jumps = np.abs(np.diff(f[on]))
    assert np.sum(jumps == 700.0) >= 2 * int(38 * 0.3) - 1
    assert np.all((jumps == 0) | (jumps == 700.0))


def test_scalar_and_zero_amplitude():
    assert pumping_force(0.5) == -700.0
    assert pumping_force(5.0, DisturbanceParams(amplitude=0.0)) == 0.0
