"""Hydraulic actuators coupled with the flexible boom model and the simulation driver."""
from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from tcpest.boom import load_boom
from tcpest.sim.hydraulics import HydraulicActuators, hydraulic_params_for, joint_stiffness
from tcpest.sim.mechanics import BoomModel
from tcpest.sim.params import SimParams
from tcpest.sim.simulate import run_simulation

POSES = {"pose1": (10.0, -10.0, -10.0, -10.0), "pose2": (60.0, -60.0, -45.0, 45.0)}


@pytest.fixture(scope="module")
def boom():
    return load_boom(None)


def coupled(model, act, u=None):
    n_q, N = model.n_q, model.n
    u = np.zeros(N) if u is None else u

    def f(x):
        q, qd, xa = x[:n_q], x[n_q:2 * n_q], x[2 * n_q:]
        dxa, tau = act.derivatives(xa, q, qd, u)
        return np.concatenate([qd, model.accelerations_torque(q, qd, tau, 0.0), dxa])
    return f


def equilibrium(model, act, phi):
    q = model.static_state(phi)
    _, tau = model.static_equilibrium(phi)
    return np.concatenate([q, np.zeros(model.n_q), act.initial_state(model, q, tau)]), tau


@pytest.mark.parametrize("pose", POSES)
def test_static_pressures_hold_both_paper_poses(boom, pose):
    phi = np.radians(POSES[pose])
    params = replace(SimParams(), disturbance=replace(SimParams().disturbance, amplitude=0.0))
    out = run_simulation(boom, phi, 3.0, control="none", actuators="hydraulic", params=params)
    assert np.max(np.abs(out.q[:, :4] - phi)) < 1e-9
    p = hydraulic_params_for(boom)
    for i in range(1, 5):  # well inside (p_t, p_s)
        p1, p2 = out.log.extra[f"p1_{i}"], out.log.extra[f"p2_{i}"]
        assert np.all(p1 < 0.85 * p.p_s) and np.all(p2 > 10 * p.p_t)
    # with the controllers' servo compensation active at zero deviation nothing moves either
    out = run_simulation(boom, phi, 3.0, control="damping", actuators="hydraulic", params=params)
    assert np.max(np.abs(out.q[:, :4] - phi)) < 1e-7


@pytest.mark.parametrize("pose, f_lo, f_hi", [("pose1", 0.30, 0.37), ("pose2", 0.35, 0.43)])
def test_oil_column_stiffness_matches_the_linearised_model(boom, pose, f_lo, f_hi):
    """Eigenfrequencies of the numerically linearised boom + cylinders (valves shut) equal the
    mechanical model's modes with the joint stiffness k_cyl (+ the linkage's geometric term)."""
    model = BoomModel(boom)
    act = HydraulicActuators(boom)
    phi = np.radians(POSES[pose])
    x0, tau = equilibrium(model, act, phi)
    f = coupled(model, act)
    n = x0.size
    J = np.empty((n, n))
    for k in range(n):
        e = np.zeros(n)
        e[k] = 1e-6 * max(1.0, abs(x0[k]))
        J[:, k] = (f(x0 + e) - f(x0 - e)) / (2 * e[k])
    lam = np.linalg.eigvals(J)
    lam = lam[np.abs(lam.imag) > 1e-3]
    f_lin = np.sort(np.abs(lam) / (2 * np.pi))[::2][:3]  # |lambda| = omega_n of each pair
    f_modes = model.modes(phi, joint_stiffness=joint_stiffness(boom, phi, tau=tau))[:3]
    assert f_lin[0] == pytest.approx(f_modes[0], rel=1e-4)
    np.testing.assert_allclose(f_lin[1:], f_modes[1:], rtol=1e-2)  # Rayleigh damping shifts these
    assert f_lo < f_modes[0] < f_hi
    assert model.modes(phi)[0] > 1.3 * f_modes[0]  # locked joints are clearly stiffer


def test_energy_of_boom_and_oil_is_conserved_with_valves_shut(boom):
    model = BoomModel(boom, replace(SimParams(), damping_ratio=0.0))
    params = replace(hydraulic_params_for(boom), viscous_friction=(0.0,) * 4,
                     coulomb_friction=(0.0,) * 4)
    act = HydraulicActuators(boom, params)
    phi = np.radians(POSES["pose1"])
    x0, _ = equilibrium(model, act, phi)
    n_q = model.n_q
    x0[n_q:n_q + 4] = [0.02, -0.01, 0.01, -0.01]  # rad/s kick on the joints

    def energy(x):
        q, qd = x[:n_q], x[n_q:2 * n_q]
        return sum(model.energy(q, qd)) + act.energy(x[2 * n_q:], q)

    f = coupled(model, act)
    t_end = 60.0
    sol = solve_ivp(lambda t, x: f(x), (0, t_end), x0, method="DOP853", rtol=1e-6,
                    atol=1e-8, t_eval=np.linspace(0, t_end, 61))
    assert sol.success
    e = np.array([energy(x) for x in sol.y.T])
    kinetic = np.array([model.energy(x[:n_q], x[n_q:2 * n_q])[0] for x in sol.y.T])
    assert kinetic.max() > 100.0  # J, it moves
    assert np.max(np.abs(e - e[0])) / abs(e[0]) < 1e-6
    assert np.max(np.abs(e - e[0])) / kinetic.max() < 1e-4  # also against the energy that moves


def test_pose1_ordering_with_hydraulic_actuators(boom):
    """uncontrolled > damping > damping+pd (ideal measurement) in TCP movement, pose 1, with the
    default controller gains (the same as for the ideal servo)."""
    phi = np.radians(POSES["pose1"])
    amp = {}
    for mode in ("none", "damping", "damping+pd"):
        out = run_simulation(boom, phi, 25.0, control=mode, actuators="hydraulic")
        y = out.log.truth["true_y_tcp"]
        amp[mode] = np.ptp(y[out.t > 15.0])
        assert np.all(np.abs(out.log.extra["s_v_4"]) < 1.0)  # no valve saturation
    assert amp["none"] > 1.5 * amp["damping"]
    assert amp["damping"] > 1.5 * amp["damping+pd"]
