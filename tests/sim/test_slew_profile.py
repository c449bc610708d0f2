"""Slew profiles of the turret (tcpest.sim.scenarios.SlewProfile): psi, Omega = d psi/dt and
dOmega/dt in closed form, checked by finite differences and the profile's own geometry."""
import numpy as np
import pytest

from tcpest.errors import UsageError
from tcpest.sim.scenarios import Slew, SlewProfile, check_slews, parse_slews

PROFILE = SlewProfile((Slew(2.0, 0.1, 5.0, 3.0), Slew(14.0, -0.15, 0.0, 2.0),
                       Slew(20.0, 0.2, 4.0, 1.5)))


def _fd(f, t, h):
    """8th-order central first derivative of f at t."""
    c = np.array([1 / 280, -4 / 105, 1 / 5, -4 / 5, 0, 4 / 5, -1 / 5, 4 / 105, -1 / 280])
    return sum(ck * f(t + (k - 4) * h) for k, ck in enumerate(c)) / h


def test_rate_is_the_derivative_of_the_angle_and_acceleration_of_the_rate():
    t = np.linspace(0.0, 32.0, 3201)
    psi, om, dom = PROFILE(t)
    np.testing.assert_allclose(_fd(lambda x: PROFILE(x)[0], t, 1e-3), om, atol=1e-9)
    # dOmega/dt has kinks (d2 Omega/dt2 jumps at the ramp ends): a small step, 2nd order
    num = (PROFILE(t + 1e-6)[1] - PROFILE(t - 1e-6)[1]) / 2e-6
    np.testing.assert_allclose(num, dom, atol=1e-6)
    assert np.max(np.abs(dom)) > 0.1


def test_ramp_hold_stop_geometry():
    """Rest before, the rate during the hold, rest after; each slew turns by rate (ramp + hold);
    the minimum-jerk ramp's peak acceleration is 1.875 rate / ramp, at the middle of the ramp."""
    s = PROFILE.slews[0]
    psi, om, dom = PROFILE(np.array([0.0, 1.99, 5.0, 7.0, 9.99, 11.0, 13.9]))
    np.testing.assert_array_equal(om[:2], 0.0)
    np.testing.assert_allclose(om[2:5], 0.1, rtol=0, atol=1e-15)
    np.testing.assert_allclose(dom[2:5], 0.0, atol=1e-15)
    np.testing.assert_allclose(om[6], 0.0, atol=1e-15)
    np.testing.assert_allclose(psi[6], 0.1 * (3.0 + 5.0), rtol=1e-14)
    np.testing.assert_allclose(PROFILE(s.t_start + 1.5)[2], 1.875 * 0.1 / 3.0, rtol=1e-14)
    np.testing.assert_allclose(PROFILE(s.t_end - 1.5)[2], -1.875 * 0.1 / 3.0, rtol=1e-14)
    total = sum(x.rate * (x.ramp_s + x.hold_s) for x in PROFILE.slews)
    np.testing.assert_allclose(PROFILE(40.0)[0], total, rtol=1e-14)
    assert PROFILE.t_end == pytest.approx(27.0)


def test_parse_and_defaults():
    p = parse_slews("10:0.1:15, 40:-0.15:15:4")
    assert p.slews == (Slew(10.0, 0.1, 15.0, 3.0), Slew(40.0, -0.15, 15.0, 4.0))
    assert p.as_list() == [[10.0, 0.1, 15.0, 3.0], [40.0, -0.15, 15.0, 4.0]]


@pytest.mark.parametrize("text, words", [
    ("10:0.1", "is not t0:rate:hold"),
    ("a:0.1:5", "is not t0:rate:hold"),
    ("10:0.1:5:1:2", "is not t0:rate:hold"),
    ("10:nan:5", "finite"),
    ("-1:0.1:5", "before t = 0"),
    ("10:6:5", "not deg/s"),
    ("10:0:5", "non-zero"),
    ("10:0.1:-5", "hold must be >= 0"),
    ("10:0.1:5:0", "ramp > 0"),
    ("10:0.1:5,20:0.1:5", "before the previous slew ends at 21 s"),
])
def test_bad_slews_are_one_line_usage_errors(text, words):
    with pytest.raises(UsageError, match=words) as e:
        parse_slews(text)
    assert "\n" not in str(e.value)


def test_a_slew_after_the_end_of_the_run_is_refused():
    with pytest.raises(UsageError, match="at or after the end of the 60 s run"):
        check_slews(parse_slews("65:0.1:5"), duration=60.0)
    check_slews(parse_slews("55:0.1:5"), duration=60.0)  # may run past the end
