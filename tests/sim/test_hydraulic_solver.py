"""The fast paths of the hydraulic simulation equal the plain ones they replace.

- ``Ros2.integrate`` (the driver's loop of solver steps) takes the same steps as solve_ivp with
  the same solver class, Jacobian cache included;
- the driver's direct path gives the same simulation as the solve_ivp path;
- ``BoomModel._terms_qq`` / ``accelerations_torque_qq`` (maps with gravity and the pumping force
  folded in) equal M, c, g, Q_d assembled from the reference kinematics, eq. (13)-(15).
"""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from tcpest.boom import load_boom
from tcpest.sim.hydraulics import Ros2, ros2_method
from tcpest.sim.mechanics import BoomModel
from tcpest.sim.simulate import run_simulation
from eom_reference import reference_terms


def _stiff_nonlinear(t, y, lam):
    """Van der Pol-like stiff oscillator plus a fast linear mode (autonomous)."""
    return np.array([y[1], lam * ((1 - y[0] ** 2) * y[1] - y[0]) * 1e-3 - y[0],
                     -5e4 * (y[2] - math.sin(y[0]))])


@pytest.mark.parametrize("extrapolate", [False, True])
def test_integrate_takes_the_solve_ivp_steps(extrapolate):
    y0 = np.array([2.0, 0.0, 0.5])
    m_ivp = ros2_method(0.004, refresh=7, extrapolate=extrapolate)
    m_dir = ros2_method(0.004, refresh=7, extrapolate=extrapolate)
    y_dir = y0.copy()
    for k in range(30):  # calls of 10 ms like the driver's samples, cache kept across calls
        t = 0.01 * k
        sol = solve_ivp(_stiff_nonlinear, (t, t + 0.01), y0 if k == 0 else sol.y[:, -1],
                        method=m_ivp, args=(50.0,))
        y_dir = m_dir.integrate(_stiff_nonlinear, t, t + 0.01, y_dir, (50.0,))
        np.testing.assert_allclose(y_dir, sol.y[:, -1], rtol=1e-14, atol=1e-14)
        assert m_dir.cache["age"] == m_ivp.cache["age"]
    assert m_dir.cache["njev"] == m_ivp.cache["njev"] == math.ceil(30 * 3 / 7)
    # one LU per step size and Jacobian (h may differ in the last bit between calls)
    assert m_dir.cache["nlu"] == m_ivp.cache["nlu"] >= m_ivp.cache["njev"] * (1 + extrapolate)
    assert np.all(np.isfinite(y_dir)) and abs(y_dir[0]) < 3.0


def test_integrate_agrees_with_a_tight_reference():
    """The direct loop is the extrapolated (third-order, L-stable) method: with a fresh
    Jacobian every step it follows a tight Radau solution at 5 ms steps."""
    y0 = np.array([2.0, 0.0, 0.5])
    m = ros2_method(0.005, refresh=1)
    y = y0.copy()
    for k in range(100):
        y = m.integrate(_stiff_nonlinear, 0.01 * k, 0.01 * (k + 1), y, (50.0,))
    ref = solve_ivp(_stiff_nonlinear, (0.0, 1.0), y0, method="Radau", rtol=1e-11, atol=1e-12,
                    args=(50.0,)).y[:, -1]
    np.testing.assert_allclose(y[:2], ref[:2], atol=1e-6)
    assert abs(y[2] - ref[2]) < 5e-5  # the stiff component: a Rosenbrock method's order reduction


def test_driver_direct_path_equals_the_solve_ivp_path():
    boom = load_boom(None)
    phi = np.radians((10.0, -10.0, -10.0, -10.0))
    direct = ros2_method()
    via_ivp = type("Ros2", (Ros2,), {"integrate": None, "cache": {}})  # driver falls back
    a = run_simulation(boom, phi, 1.5, control="damping+pd", actuators="hydraulic",
                       method=direct)
    b = run_simulation(boom, phi, 1.5, control="damping+pd", actuators="hydraulic",
                       method=via_ivp)
    assert np.ptp(a.q[:, :4]) > 1e-5  # it moves
    np.testing.assert_allclose(a.q, b.q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a.x_act, b.x_act, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(a.log.truth["true_y_tcp"], b.log.truth["true_y_tcp"], atol=1e-12)


def test_a_reused_method_starts_each_run_with_a_fresh_jacobian():
    """``run_simulation(..., method=Ros2)`` twice: the second run does not take the first
    run's Jacobian (of another pose) from the class's cache; it equals a run with a new method."""
    boom = load_boom(None)
    pose1 = np.radians((10.0, -10.0, -10.0, -10.0))
    pose2 = np.radians((60.0, -60.0, -45.0, 45.0))
    run_simulation(boom, pose2, 0.3, control="damping+pd", actuators="hydraulic", method=Ros2)
    assert Ros2.cache["age"] == 60  # 0.3 s of 5 ms steps, under pose 2's Jacobian
    a = run_simulation(boom, pose1, 1.0, control="damping+pd", actuators="hydraulic",
                       method=Ros2)
    b = run_simulation(boom, pose1, 1.0, control="damping+pd", actuators="hydraulic",
                       method=ros2_method())
    assert np.ptp(a.q[:, :4]) > 1e-5  # it moves
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.x_act, b.x_act)


@pytest.mark.parametrize("F_d", [0.0, 850.0])
def test_fast_terms_equal_the_reference_assembly(F_d):
    """M = J^T W J, bias = J^T W (dJ/dt) qd + J^T g_m + K q + D qd - Q_d with
    Q_d = F_d J_tip,y^T, from the reference kinematics (not from the fitted maps)."""
    model = BoomModel(load_boom(None))
    N, n_q = model.n, model.n_q
    rng = np.random.default_rng(7)
    for _ in range(5):
        q = np.concatenate([rng.uniform(-1.5, 1.5, N), rng.normal(0, 0.3, 2 * N)])
        qd = rng.normal(0, 0.5, n_q)
        M, bias = reference_terms(model, q, qd, F_d)
        M_f, bias_f = model._terms_qq(np.concatenate((q, qd)), F_d)
        np.testing.assert_allclose(M_f, M, rtol=1e-10, atol=1e-8 * np.abs(M).max())
        np.testing.assert_allclose(bias_f, bias, rtol=1e-10, atol=1e-9 * np.abs(bias).max())
        tau = rng.normal(0, 1e5, N)
        rhs = -bias
        rhs[:N] += tau
        np.testing.assert_allclose(model.accelerations_torque_qq(np.concatenate((q, qd)), tau, F_d),
                                   np.linalg.solve(M, rhs), rtol=1e-8, atol=1e-9)
        np.testing.assert_allclose(model.accelerations_torque(q, qd, tau, F_d),
                                   np.linalg.solve(M, rhs), rtol=1e-8, atol=1e-9)
