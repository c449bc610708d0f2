"""Hydraulic actuators coupled with the flexible boom model and the simulation driver."""
import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.linalg import lu_factor, lu_solve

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


def test_servo_compensation_holds_pose1_after_a_kick(boom):
    """Pose 1 kicked with joint velocities, damping control, no pumping: the damping term
    opens the valves (the servo compensation really works here), the joints swing by a few
    mrad, and the mean angles then stay within 5e-4 rad of the set point while the k2 term of
    eq. (19) pulls the remaining offset back at its rate: d(phi - phi_d)/dt = -k2 (phi - phi_d)
    once the servo makes the joints move at the commanded velocity."""
    phi = np.radians(POSES["pose1"])
    base = SimParams()
    params = replace(base, disturbance=replace(base.disturbance, amplitude=0.0))
    k2 = params.control.k2
    assert k2 == 0.1
    qd0 = np.zeros(BoomModel(boom).n_q)
    qd0[:4] = [0.02, -0.01, 0.01, -0.01]  # rad/s
    out = run_simulation(boom, phi, 15.0, control="damping", actuators="hydraulic",
                         params=params, qd0=qd0)
    d = out.q[:, :4] - phi
    assert np.all(np.abs(d).max(axis=0) > 2e-3)  # the kick moves every joint
    s_v = np.array([out.log.extra[f"s_v_{i}"] for i in range(1, 5)])
    assert np.all(np.abs(s_v).max(axis=1) > 1e-3)  # the valves open (not the ~1e-17 of rest)
    assert np.all(np.abs(s_v) < 1.0)

    def mean(a, b):
        return d[(out.t >= a) & (out.t < b)].mean(axis=0)
    for a in (3.0, 6.0, 9.0, 12.0):
        assert np.all(np.abs(mean(a, a + 3.0)) < 5e-4)  # rad, the stated tolerance
    np.testing.assert_allclose(mean(12.0, 15.0) / mean(9.0, 12.0), math.exp(-3.0 * k2),
                               rtol=0.15)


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


def implicit_midpoint(f, x0, h, n_steps, every):
    """x_{k+1} = x_k + h f((x_k + x_{k+1}) / 2), Newton with the Jacobian at x0, to 1e-13.

    A-stable without numerical damping (|R(i omega h)| = 1): the undamped stiff Ritz modes
    neither blow up nor lose energy, and the discrete energy error stays bounded (it does not
    drift), so drift would be the model's. Much cheaper than an explicit method, whose step
    the fastest undamped mode limits. Returns the states every ``every`` steps."""
    n = x0.size
    J = np.empty((n, n))
    for k in range(n):
        e = np.zeros(n)
        e[k] = 1e-6 * max(1.0, abs(x0[k]))
        J[:, k] = (f(x0 + e) - f(x0 - e)) / (2 * e[k])
    lu = lu_factor(np.eye(n) - 0.5 * h * J)
    x, out = x0.copy(), [x0.copy()]
    for k in range(n_steps):
        z = x + 0.5 * h * f(x)
        for _ in range(50):
            dz = lu_solve(lu, z - x - 0.5 * h * f(z))
            z -= dz
            if np.max(np.abs(dz) / (1.0 + np.abs(z))) < 1e-13:
                break
        else:
            raise AssertionError("implicit midpoint: Newton did not converge")
        x = 2.0 * z - x
        if (k + 1) % every == 0:
            out.append(x.copy())
    return np.array(out)


def _kicked_pose1(boom, friction):
    model = BoomModel(boom, replace(SimParams(), damping_ratio=0.0))
    params = hydraulic_params_for(boom)
    if not friction:
        params = replace(params, viscous_friction=(0.0,) * 4, coulomb_friction=(0.0,) * 4)
    act = HydraulicActuators(boom, params)
    x0, _ = equilibrium(model, act, np.radians(POSES["pose1"]))
    n_q = model.n_q
    x0[n_q:n_q + 4] = [0.02, -0.01, 0.01, -0.01]  # rad/s kick on the joints

    def energy(x):
        q, qd = x[:n_q], x[n_q:2 * n_q]
        return sum(model.energy(q, qd)) + act.energy(x[2 * n_q:], q)

    def kinetic(x):
        return model.energy(x[:n_q], x[n_q:2 * n_q])[0]
    return coupled(model, act), x0, energy, kinetic


def test_energy_of_boom_and_oil_is_conserved_with_valves_shut(boom):
    f, x0, energy, kinetic = _kicked_pose1(boom, friction=False)
    xs = implicit_midpoint(f, x0, 0.01, 6000, 100)  # 60 s in 10 ms steps, sampled every 1 s
    e = np.array([energy(x) for x in xs])
    kin = np.array([kinetic(x) for x in xs])
    assert kin.max() > 100.0  # J, it moves
    assert np.max(np.abs(e - e[0])) / abs(e[0]) < 1e-6
    assert np.max(np.abs(e - e[0])) / kin.max() < 1e-4  # also against the energy that moves


def test_energy_check_sees_cylinder_friction(boom):
    """The same integration with the default cylinder friction loses energy far beyond the
    conservation test's tolerance (the integrator does not hide dissipation)."""
    f, x0, energy, kinetic = _kicked_pose1(boom, friction=True)
    xs = implicit_midpoint(f, x0, 0.01, 500, 100)  # 5 s
    e = np.array([energy(x) for x in xs])
    assert np.all(np.diff(e) < 0)
    assert e[0] - e[-1] > 0.1 * kinetic(x0)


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
