"""The pair of simulated logs with and without slewing (tcpest.sim.slewing)."""
from dataclasses import replace

import numpy as np

from tcpest.boom import load_boom
from tcpest.sim.params import REALISTIC_SENSORS, SimParams
from tcpest.sim.scenarios import Slew, SlewProfile
from tcpest.sim.slewing import FIELD_SLEWS, slewing_pair


def test_slewing_pair_differs_only_by_the_slews():
    """One call: the same run with and without slews (same seed, pose, sensors, axes); equal
    bit for bit until the first slew starts, then apart; only the first has slew truth."""
    assert [s.rate for s in FIELD_SLEWS.slews] == [0.10, -0.15, 0.20]
    p = replace(SimParams(), sensors=REALISTIC_SENSORS)
    on, off = slewing_pair(load_boom(None), np.radians([10, -10, -10, -10]), 1.5,
                           SlewProfile((Slew(0.8, 0.2, 0.2, 0.2),)), params=p, seed=4,
                           actuators="compliant", imu_axes="auto")
    assert on.has_axes3 and off.has_axes3
    assert "true_slew_rate" in on.truth and "true_slew_rate" not in off.truth
    before = on.t <= 0.8
    for name in ("f_xi", "f_zeta", "omega", "f_n", "omega_xi", "omega_zeta"):
        a, b = getattr(on, name), getattr(off, name)
        np.testing.assert_array_equal(a[before], b[before])
        assert np.max(np.abs(a - b)) > 0.01, name  # the slew shows on every axis
    np.testing.assert_array_equal(on.truth["true_y_tcp"][before], off.truth["true_y_tcp"][before])
