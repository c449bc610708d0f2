"""The runs behind the paper's simulator figures: data equal to independent simulate() runs, the
PD command of eq. (20) recomputed with scipy.signal, physics ordering of the amplitudes.

Short runs (20-24 s, the Fig. 15 timeline compressed to switches at 8 and 16 s) keep this fast.
"""
from dataclasses import replace

import numpy as np
import pytest
from scipy.signal import bilinear, lfilter

from tcpest.boom import load_boom
from tcpest.estimate.stream import LoopEstimator
from tcpest.sim import paper
from tcpest.sim.params import REALISTIC_SENSORS, sim_params_for_boom
from tcpest.sim.simulate import simulate

POSE1 = np.radians([10.0, -10.0, -10.0, -10.0])
CF = LoopEstimator("cf")


@pytest.fixture(scope="module")
def boom():
    return load_boom(None)


@pytest.fixture(scope="module")
def fig4(boom):
    return paper.pose1_ideal_measurement(boom=boom, duration=20.0)


@pytest.fixture(scope="module")
def fig15(boom):
    return paper.fig15_pose1(CF, boom=boom, duration=24.0, t_damping=8.0, t_pd=16.0)


def test_amplitude_of_a_sine_is_twice_its_amplitude():
    t = np.arange(0, 30, 0.01)
    y = 0.2 * np.sin(2 * np.pi * 0.3 * t) + np.where(t < 20, 5.0, 0.0)
    amp, win = paper.amplitude(t, y, 0.0, 20.0, settle=10.0)
    assert amp == pytest.approx(0.4, rel=1e-3)
    assert win == (10.0, 20.0)
    assert paper.amplitude(t, y, 20.0, 26.0)[1] == (23.0, 26.0)  # half of a short phase


def test_fig4_data_equal_an_independent_simulation(fig4, boom):
    log = simulate(boom, POSE1, 20.0, control="damping+pd", actuators="compliant",
                   params=sim_params_for_boom(boom))
    assert fig4.kind == "ideal_measurement" and fig4.name == "fig04_pose1_ideal_measurement"
    np.testing.assert_array_equal(fig4.arrays["t"], log.t)
    np.testing.assert_array_equal(fig4.arrays["y_T_damping_pd"], log.truth["true_y_tcp"])
    np.testing.assert_array_equal(fig4.arrays["u_N_damping_pd"], log.extra["u4"])
    np.testing.assert_array_equal(fig4.arrays["phi_N_damping_pd"], log.extra["phi4"])


def test_fig4_pd_command_is_eq20_on_the_true_height(fig4, boom):
    """u_T = -(k_P + k_D s/(1 + s T_R)) s/(s + w_HP) y_T, Tustin at fs, by scipy.signal (the last
    segment of pose 1 points 20 deg below horizontal: dy_T/dphi_4 > 0, so the sign is +1)."""
    c = sim_params_for_boom(boom).control
    fs = 100.0
    y = fig4.arrays["y_T_damping_pd"]
    bh, ah = bilinear([1.0, 0.0], [1.0, c.omega_hp], fs)
    bd, ad = bilinear([c.k_d, 0.0], [c.T_R, 1.0], fs)
    e = lfilter(bh, ah, y - y[0])
    u_ref = -(c.k_p * e + lfilter(bd, ad, e))
    np.testing.assert_allclose(fig4.arrays["u_T"], u_ref, atol=1e-9)
    assert np.ptp(u_ref[-1000:]) > 0.01  # the PD acts (rad/s)


def test_fig4_pose1_amplitude_ordering(fig4):
    a = fig4.amplitudes
    assert fig4.windows["none"] == pytest.approx((10.0, 20.0), abs=0.01)  # last 10 s
    assert a["none"] > 1.5 * a["damping"] > 1.5 * a["damping+pd"]
    for ctrl in paper.CONTROLS:  # the amplitudes are those of the returned arrays
        t, y = fig4.arrays["t"], fig4.arrays[f"y_T_{ctrl.replace('+', '_')}"]
        assert a[ctrl] == pytest.approx(np.ptp(y[t >= fig4.windows[ctrl][0]]))


def _realistic(boom, t_damping, t_pd):
    base = sim_params_for_boom(boom)
    return replace(base, sensors=replace(REALISTIC_SENSORS, fs=base.sensors.fs),
                   control=replace(base.control, t_damping=t_damping, t_pd=t_pd))


def test_fig15_data_equal_an_independent_simulation(fig15, boom):
    log = simulate(boom, POSE1, 24.0, control="fig15", estimator=LoopEstimator("cf"),
                   actuators="compliant", params=_realistic(boom, 8.0, 16.0))
    assert fig15.kind == "timeline" and fig15.name == "fig15_pose1_timeline"
    np.testing.assert_array_equal(fig15.arrays["y_T"], log.truth["true_y_tcp"])
    np.testing.assert_array_equal(fig15.arrays["y_hat"], log.extra["y_meas"])
    np.testing.assert_array_equal(fig15.arrays["F_d"], log.extra["F_d"])
    # the estimate is the cf pipeline on noisy sensors: close to, not equal to, the truth
    err = fig15.arrays["y_hat"] - fig15.arrays["y_T"]
    assert 0 < np.std(err) < 0.1
    assert fig15.info["estimator"] == "cf" and "'cf' estimate in the loop" in fig15.title


def test_fig15_phase_ordering(fig15):
    a, w = fig15.amplitudes, fig15.windows
    assert w["none"] == pytest.approx((4.0, 8.0)) and w["damping"] == pytest.approx((12.0, 16.0))
    assert a["none"] > 1.5 * a["damping"] > 1.5 * a["damping+pd"]
    u = fig15.arrays["u_N"]
    t = fig15.arrays["t"]
    assert np.all(u[t < 8.0] == 0.0)  # no control before the damping is switched on


def test_hydraulic_fig15_data_equal_an_independent_simulation(boom):
    fig = paper.fig15_hydraulic(CF, boom=boom, duration=6.0, t_damping=2.0, t_pd=4.0)
    assert fig.info["actuators"] == "hydraulic" and fig.name == "fig15_pose1_timeline_hydraulic"
    log = simulate(boom, POSE1, 6.0, control="fig15", estimator=CF, actuators="hydraulic",
                   params=_realistic(boom, 2.0, 4.0))
    np.testing.assert_array_equal(fig.arrays["y_T"], log.truth["true_y_tcp"])
    np.testing.assert_array_equal(fig.arrays["y_hat"], log.extra["y_meas"])


def test_the_figure_set_of_reports_paper():
    runs = paper.paper_figure_set(CF, duration=60.0)
    assert [r.stem for r in runs] == ["fig04_pose1_ideal_measurement", "fig15_pose1_timeline",
                                      "fig17_pose2_timeline", "fig15_pose1_timeline_hydraulic"]
    assert [r.stem for r in paper.paper_figure_set(CF, hydraulic=False)] == \
        [r.stem for r in runs[:3]]
