"""Damping (19) and PD (20)-(21) controllers (sim.control), their discretisation and the gain
tuning on the linearised loop (sim.tuning)."""
import numpy as np
import pytest
from scipy import signal

from tcpest.boom import load_boom
from tcpest.sim.actuators import CompliantServo, IdealServo
from tcpest.sim.control import BoomController, ControlMode, TustinFilter, highpass
from tcpest.sim.disturbance import pumping_force
from tcpest.sim.mechanics import BoomModel
from tcpest.sim.params import ControlParams
from tcpest.sim.tuning import closed_loop_matrix, periodic_response, ziegler_nichols_pd

POSE1 = np.radians([10, -10, -10, -10])
POSE2 = np.radians([60, -60, -45, 45])


@pytest.fixture(scope="module")
def boom():
    return load_boom(None)


@pytest.fixture(scope="module")
def model(boom):
    return BoomModel(boom)


def test_tustin_filters_match_scipy_bilinear():
    fs = 100.0
    x = np.random.default_rng(0).normal(size=500)
    for num, den in (([1.0, 0.0], [1.0, 1.0]), ([0.04, 0.0], [0.05, 1.0])):
        b, a = signal.bilinear(num, den, fs)
        ref = signal.lfilter(b, a, x, zi=None)
        flt = TustinFilter(num[0], num[1], den[0], den[1], 1 / fs)
        flt.reset([0.0])
        out = np.array([flt.step([v])[0] for v in x])
        np.testing.assert_allclose(out, ref, atol=1e-12)


def test_highpass_rejects_constant_and_passes_fast_signals():
    hp = highpass(1.0, 0.01, 1)
    assert all(abs(hp.step([3.0])[0]) < 1e-12 for _ in range(100))
    t = np.arange(0, 20, 0.01)
    y = np.array([hp.step([np.sin(2 * np.pi * 2 * tk)])[0] for tk in t])
    assert np.ptp(y[-200:]) == pytest.approx(2 * 2 * np.pi * 2 / np.hypot(2 * np.pi * 2, 1.0), rel=0.01)


def test_controller_modes_and_timeline():
    p = ControlParams(t_damping=1.0, t_pd=2.0)
    phi_d = np.zeros(3)
    c = BoomController(3, phi_d, p, ControlMode.FIG15, 100.0)
    assert c.active(0.5) == (False, False) and c.active(1.5) == (True, False)
    assert c.active(2.5) == (True, True)
    # position term of eq. (19): u = -k2 (phi - phi_d) with zero strain dynamics
    c = BoomController(3, phi_d, p, ControlMode.DAMPING, 100.0)
    u = c.step(0.0, np.ones(3), np.array([0.1, 0.0, -0.2]), None)
    np.testing.assert_allclose(u, -p.k2 * np.array([0.1, 0.0, -0.2]))
    # the PD acts on the last joint only, with negative feedback sign
    c = BoomController(3, phi_d, p, ControlMode.DAMPING_PD, 100.0, pd_sign=1.0)
    c.step(0.0, np.zeros(3), phi_d, 1.0)
    u = c.step(0.01, np.zeros(3), phi_d, 1.1)
    assert u[:2] == pytest.approx([0.0, 0.0]) and u[2] < 0
    with pytest.raises(Exception):
        ControlMode.parse("pid")


def test_ziegler_nichols_defaults(boom, model):
    """The default PD gains are half the Ziegler-Nichols gains of pose 1 (compliant joints):
    k_u from the imaginary-axis crossing of the linearised loop, k_P = 0.8 k_u, k_D = k_P T_u/8."""
    p = ControlParams()
    zn = ziegler_nichols_pd(model, POSE1, p, CompliantServo(boom))
    A = closed_loop_matrix(model, POSE1, p, CompliantServo(boom), pd=True, k_p=zn["k_u"], k_d=0.0)
    assert abs(np.max(np.linalg.eigvals(A).real)) < 1e-6  # on the stability boundary
    assert p.k_p == pytest.approx(0.5 * zn["k_p"], rel=0.03)
    assert p.k_d == pytest.approx(0.5 * zn["k_d"], rel=0.03)


@pytest.mark.parametrize("phi", [POSE1, POSE2], ids=["pose1", "pose2"])
@pytest.mark.parametrize("act", ["ideal", "compliant"])
def test_default_gains_stable_and_ordered(boom, model, phi, act):
    """Linearised loop with the default gains is stable in both poses (the paper used the same
    parameters for both); the steady periodic response to the pumping force is smaller with PD
    than with damping alone, and with damping than without control where the first mode is
    near the pumping frequency (compliant joints; rigid joints in pose 1 are sub-resonant)."""
    a = CompliantServo(boom) if act == "compliant" else IdealServo(boom)
    p = ControlParams()
    fs = 100.0
    F = pumping_force(np.arange(1000) / fs)  # 3 periods
    A0, b, c = closed_loop_matrix(model, phi, p, a, damping=False, io=True)
    A1 = closed_loop_matrix(model, phi, p, a)
    A2 = closed_loop_matrix(model, phi, p, a, pd=True)
    for A in (A1, A2):
        assert np.max(np.linalg.eigvals(A).real) < -0.01
    p2p = [np.ptp(periodic_response(A, b, c, F, fs)) for A in (A0, A1, A2)]
    assert p2p[2] < 0.7 * p2p[1]
    if act == "compliant" or phi is POSE2:
        assert p2p[1] < p2p[0]


def test_ziegler_nichols_with_hydraulic_actuators(boom, model):
    """With hydraulic actuators the shut valves give one structural zero eigenvalue per joint;
    ZN must find the imaginary-axis crossing of the oscillatory loop regardless, and the
    defaults (half the compliant ZN gains) stay below the hydraulic ultimate gain."""
    from tcpest.sim.hydraulics import HydraulicActuators
    act = HydraulicActuators(boom)
    p = ControlParams()
    zn = ziegler_nichols_pd(model, POSE1, p, act)
    lam = np.linalg.eigvals(closed_loop_matrix(model, POSE1, p, act, pd=True, k_p=zn["k_u"], k_d=0.0))
    lam = lam[np.abs(lam) >= 1e-6]
    assert abs(lam.real.max()) < 1e-6 and abs(lam[np.argmax(lam.real)].imag) > 1.0
    assert 0.0 < p.k_p < zn["k_u"]
