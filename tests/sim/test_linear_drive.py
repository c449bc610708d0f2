"""The fused right-hand side (LinearDrive) and the sensor maps against closed forms.

- LinearDrive's x' equals eq. (15) assembled from the reference kinematics (M = J^T W J,
  bias = J^T W (dJ/dt) qd + J^T g_m + K q + D qd - Q_d) with the compliant joint torque
  k (phi_s - phi) + c (phi_s' - phi') and the servo lag phi_s'' = (u - phi_s') / tau, and with
  prescribed joints phi_dd = (u - phi') / tau;
- compliant joints with fixed anchors (no command, no damping, no pumping): the production
  RK4 keeps T + V + sum k (phi_s - phi)^2 / 2 of a first-mode vibration;
- the sensor frame's positions and accelerations equal psi P_i and psi (J_i qdd + a0_i) of the
  reference kinematics.
"""
import numpy as np
import pytest
from scipy import linalg

from tcpest.boom import load_boom
from tcpest.sim.mechanics import BoomModel
from tcpest.sim.params import DisturbanceParams, SimParams, sim_params_for_boom
from tcpest.sim.sensors import SensorGeometry
from tcpest.sim.actuators import CompliantServo, IdealServo
from tcpest.sim.simulate import run_simulation
from eom_reference import reference_terms

POSE1 = np.radians([10, -10, -10, -10])


@pytest.fixture(scope="module")
def boom():
    return load_boom(None)


def _reference_qdd(model, q, qd, F_d, tau=None, phi_dd=None):
    """qdd of eq. (15) from the reference kinematics: free joints with torques tau, or
    prescribed joint accelerations phi_dd (elastic rows solved)."""
    N = model.n
    M, bias = reference_terms(model, q, qd, F_d)
    if phi_dd is None:
        rhs = -bias
        rhs[:N] += tau
        return np.linalg.solve(M, rhs)
    hdd = np.linalg.solve(M[N:, N:], -bias[N:] - M[N:, :N] @ phi_dd)
    return np.concatenate([phi_dd, hdd])


@pytest.mark.parametrize("F_d", [0.0, -700.0])
def test_compliant_drive_equals_reference_equations(boom, F_d):
    p = sim_params_for_boom(boom)
    model = BoomModel(boom, p)
    N, n_q = model.n, model.n_q
    act = CompliantServo(boom, 0.03, damping_ratio=0.1)  # c != 0: the damper term counts
    q0 = model.static_state(POSE1)
    _, tau0 = model.static_equilibrium(POSE1)
    xa0 = act.initial_state(model, q0, tau0)
    assert np.all(act.c > 0)
    drive = model.linear_drive(xa0.size, act.linear_maps(n_q))
    rng = np.random.default_rng(3)
    for _ in range(4):
        q = q0 + np.concatenate([rng.normal(0, 0.05, N), rng.normal(0, 0.05, 2 * N)])
        qd = rng.normal(0, 0.2, n_q)
        xa = xa0 + rng.normal(0, 0.01, 2 * N)
        u = rng.normal(0, 0.1, N)
        x = np.concatenate([q, qd, xa])
        xd = np.empty(x.size)
        drive.evaluate(x, drive.input(u), F_d, xd)
        phi_s, phi_s_dot = xa[:N], xa[N:]
        tau = act.k * (phi_s - q[:N]) + act.c * (phi_s_dot - qd[:N])
        qdd = _reference_qdd(model, q, qd, F_d, tau=tau)
        np.testing.assert_allclose(xd[:n_q], qd, rtol=0, atol=0)
        np.testing.assert_allclose(xd[n_q:2 * n_q], qdd, rtol=1e-8, atol=1e-8 * np.abs(qdd).max())
        np.testing.assert_allclose(xd[2 * n_q:2 * n_q + N], phi_s_dot, rtol=0, atol=0)
        np.testing.assert_allclose(xd[2 * n_q + N:], (u - phi_s_dot) / 0.03, rtol=1e-14)
        qdd_s, tau_s, xd_s = drive.accelerations(x, drive.input(np.zeros(N)), F_d)
        np.testing.assert_array_equal(qdd_s, xd[n_q:2 * n_q])  # qdd does not depend on u
        np.testing.assert_allclose(tau_s, tau, rtol=1e-12, atol=1e-9 * np.abs(tau).max())
        # the driver's first RK4 stage: x' of that evaluation with the command u instead
        np.testing.assert_array_equal(drive.with_input(xd_s, drive.input(u)), xd)


@pytest.mark.parametrize("F_d", [0.0, -700.0])
def test_prescribed_drive_equals_reference_equations(boom, F_d):
    model = BoomModel(boom)
    N, n_q = model.n, model.n_q
    act = IdealServo(boom, 0.03)
    drive = model.linear_drive(0, act.linear_maps(n_q), prescribed=True)
    q0 = model.static_state(POSE1)
    rng = np.random.default_rng(4)
    for _ in range(4):
        q = q0 + rng.normal(0, 0.05, n_q)
        qd = rng.normal(0, 0.2, n_q)
        u = rng.normal(0, 0.1, N)
        x = np.concatenate([q, qd])
        xd = np.empty(x.size)
        drive.evaluate(x, drive.input(u), F_d, xd)
        phi_dd = (u - qd[:N]) / 0.03
        qdd = _reference_qdd(model, q, qd, F_d, phi_dd=phi_dd)
        np.testing.assert_allclose(xd[:n_q], qd, rtol=0, atol=0)
        np.testing.assert_allclose(xd[n_q:], qdd, rtol=1e-8, atol=1e-8 * np.abs(qdd).max())
        # joint torques by inverse dynamics: M qdd + bias, phi rows, from the same reference
        _, tau, _ = drive.accelerations(x, drive.input(u), F_d)
        assert drive.with_input(xd, drive.input(u)) is None  # phi_dd depends on u
        kin = model._kinematics_reference(q, qd)
        J = kin.J.reshape(8 * N, n_q)
        tip = np.zeros((N, 4, 2))
        tip[-1, :, 1] = model.psiL[-1]
        bias = J.T @ (model.W @ kin.a0.reshape(-1) + model.gm - F_d * tip.reshape(-1))
        tau_ref = (J.T @ model.W @ J @ qdd + bias)[:N]
        np.testing.assert_allclose(tau, tau_ref, rtol=1e-9, atol=1e-9 * np.abs(tau_ref).max())


def test_compliant_joint_energy_conserved_with_fixed_anchors(boom):
    """Control off (u = 0: the servo angles phi_s stay put), no Rayleigh damping, no joint
    damper, no pumping: boom + joint springs are conservative. Over 20 s of a first-mode
    vibration of the compliant boom the production RK4 keeps T + V + sum k (phi_s - phi)^2 / 2
    to 1e-6 of its kinetic energy."""
    p = SimParams(damping_ratio=0.0, joint_damping_ratio=0.0,
                  disturbance=DisturbanceParams(amplitude=0.0))
    m = BoomModel(boom, p)
    N = m.n
    q0 = m.static_state(POSE1)
    _, tau0 = m.static_equilibrium(POSE1)
    act = CompliantServo(boom, p.servo_tau)
    act.initial_state(m, q0, tau0)
    Kt = m.stiffness_matrix(q0)
    Kt[:N, :N] += np.diag(act.k)
    _, V = linalg.eigh(Kt, m.mass_matrix(q0))
    qd0 = 0.02 * V[:, 0] / np.max(np.abs(V[:, 0]))
    out = run_simulation(boom, POSE1, 20.0, control="none", params=p, qd0=qd0,
                         actuators="compliant")
    assert out.log.meta.attrs["integrator"] == "rk4 x4"
    assert np.min(np.ptp(out.q[:, :N], axis=0)) > 1e-3  # every joint works its spring
    assert np.ptp(out.log.truth["true_y_tcp"]) > 0.1  # it vibrates
    assert np.all(out.x_act == out.x_act[0])  # the anchors phi_s stay put
    E = np.array([sum(m.energy(q, qd)) + act.energy(xa, q)
                  for q, qd, xa in zip(out.q, out.qd, out.x_act)])
    T0 = m.energy(q0, qd0)[0]
    assert np.max(np.abs(E - E[0])) < 1e-6 * T0


def test_sensor_frame_equals_reference_kinematics(boom):
    model = BoomModel(boom)
    geo = SensorGeometry(model)
    rng = np.random.default_rng(5)
    for _ in range(4):
        q = np.concatenate([rng.uniform(-1.5, 1.5, model.n), rng.normal(0, 0.3, 2 * model.n)])
        qd, qdd = rng.normal(0, 0.5, model.n_q), rng.normal(0, 2.0, model.n_q)
        kin = model._kinematics_reference(q, qd)
        fr = geo.frame(q, qd, qdd)
        for s, (i, psi) in enumerate(zip(geo.beam, geo.psi)):
            r = psi @ kin.P[i] + np.array([0.0, boom.base_height])
            a = np.tensordot(psi, kin.J[i], 1) @ qdd + psi @ kin.a0[i]
            np.testing.assert_allclose(fr.position[s], r, rtol=0, atol=1e-10)
            np.testing.assert_allclose(fr.accel[s], a, rtol=0,
                                       atol=1e-9 * max(1.0, np.abs(a).max()))
