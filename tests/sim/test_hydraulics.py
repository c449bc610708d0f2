"""Hydraulic actuators on an independent test rig: one rigid link (point mass on a lever) driven by
one cylinder, I phi_dd = tau - m g R cos(phi). Checks against geometry, closed forms and physics."""
import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from tcpest.boom import Boom, load_boom
from tcpest.conventions import G
from tcpest.errors import ConfigError
from tcpest.sim.hydraulics import (P_SCALE, CylinderLinkage, HydraulicActuators, _sqrt_reg,
                                   check_hydraulic_params, default_hydraulic_params,
                                   hydraulic_params_for, hydraulic_params_from_table,
                                   joint_stiffness, oil_volumes, stored_energy)

MASS = 5600.0  # kg at the end of the rig's link
R = 8.0  # m
PHI0 = math.radians(-35.0)
TABLE = dict(bore=[0.2], rod=[0.12], anchor_a=[2.16], anchor_b=[0.72], gamma0_deg=[105.5],
             closed_length=[1.50], stroke=[1.34], dead_volume_1=[0.035], dead_volume_2=[0.035],
             valve_area_1=[4.4e-5], viscous_friction=[0.0], coulomb_friction=[0.0])


def rig_boom(**over):
    table = dict(TABLE, **over)
    return Boom(base_height=0.0, segment_lengths=(R,), tables={"hydraulics": table},
                source="<rig>")


def gravity_torque(phi):
    return -MASS * G * R * math.cos(phi)


class Rig:
    """The rig's coupled state [phi, phi_dot, x_act] and right-hand side."""

    def __init__(self, c_load=0.0, **over):
        self.boom = rig_boom(**over)
        self.act = HydraulicActuators(self.boom)
        self.inertia = MASS * R ** 2
        self.c_load = c_load  # N m s/rad, external dashpot on the link
        self.u = lambda t: 0.0

    def x0(self):
        x_act = self.act.initial_state(None, np.array([PHI0]), np.array([-gravity_torque(PHI0)]))
        return np.concatenate([[PHI0, 0.0], x_act])

    def rhs(self, t, x):
        q, qd = x[:1], x[1:2]
        dx_act, tau = self.act.derivatives(x[2:], q, qd, np.array([self.u(t)]))
        phidd = (tau[0] + gravity_torque(q[0]) - self.c_load * qd[0]) / self.inertia
        return np.concatenate([[qd[0], phidd], dx_act])

    def energy(self, x):
        mech = 0.5 * self.inertia * x[1] ** 2 + MASS * G * R * math.sin(x[0])
        return mech + self.act.energy(x[2:], x[:1])


# -- geometry, eq. (11)-(12) --------------------------------------------------------------------
def test_piston_position_is_the_pin_distance():
    p = default_hydraulic_params()
    link = CylinderLinkage(p)
    phi = np.radians([10.0, -10.0, -10.0, -10.0])
    for i in range(4):
        # pin A fixed on the previous body at angle 0, pin B on segment i at angle gamma
        g = math.radians(p.gamma0_deg[i]) + phi[i]
        pin_a = np.array([p.anchor_a[i], 0.0])
        pin_b = p.anchor_b[i] * np.array([math.cos(g), math.sin(g)])
        ell = np.linalg.norm(pin_b - pin_a)
        assert link.length(phi)[i] == pytest.approx(ell, rel=1e-12)
        assert link.piston_position(phi)[i] == pytest.approx(ell - p.closed_length[i], rel=1e-12)
        # the lever arm is the distance of the joint from the cylinder's line of action
        d = pin_b - pin_a
        arm = abs(pin_a[0] * d[1] - pin_a[1] * d[0]) / ell
        assert link.lever_arm(phi)[i] == pytest.approx(arm, rel=1e-12)


def test_lever_arm_derivatives_match_finite_differences():
    link = CylinderLinkage(default_hydraulic_params())
    phi = np.radians([60.0, -60.0, -45.0, 45.0])
    e = 1e-6
    fd1 = (link.piston_position(phi + e) - link.piston_position(phi - e)) / (2 * e)
    fd2 = (link.lever_arm(phi + e) - link.lever_arm(phi - e)) / (2 * e)
    np.testing.assert_allclose(link.lever_arm(phi), fd1, rtol=1e-8)
    np.testing.assert_allclose(link.lever_arm_derivative(phi), fd2, rtol=1e-6, atol=1e-9)


def test_virtual_work_of_the_cylinder_force():
    """tau dphi = F ds_p (eq. 12): the torque returned is F times the lever arm."""
    rig = Rig()
    x = rig.x0()
    _, tau = rig.act.derivatives(x[2:], x[:1], x[1:2], np.zeros(1))
    out = rig.act.outputs(x[2:], x[:1], x[1:2])
    assert tau[0] == pytest.approx(out["F_1"] * rig.act.link.lever_arm(x[:1])[0], rel=1e-12)
    assert out["F_1"] == pytest.approx(out["p1_1"] * rig.act.a1[0] - out["p2_1"] * rig.act.a2[0])


def test_right_hand_side_is_eq_16_to_18_assembled_from_the_pieces():
    """derivatives() (written per joint for speed) equals eq. (16)-(18), the spool lag and the
    transducer filter assembled from the vectorised pieces, at random states."""
    act = HydraulicActuators(load_boom(None))
    p = act.params
    rng = np.random.default_rng(3)
    for _ in range(20):
        phi = np.radians([10.0, -10.0, -10.0, -10.0]) + rng.uniform(-0.3, 0.3, 4)
        phid, u = rng.uniform(-0.1, 0.1, 4), rng.uniform(-0.2, 0.2, 4)
        p1, p2 = rng.uniform(5e5, 3.1e7, 4), rng.uniform(5e5, 3.1e7, 4)
        s_v, f_f = rng.uniform(-1, 1, 4), p1 * act.a1 - p2 * act.a2 + rng.normal(0, 1e4, 4)
        x = np.concatenate([p1 / P_SCALE, p2 / P_SCALE, s_v, f_f / 1e5])
        q = np.concatenate([phi, np.zeros(8)])
        qd = np.concatenate([phid, np.zeros(8)])
        dx, tau = act.derivatives(x, q, qd, u)
        s_p, jac = act.link.piston_position(phi), act.link.lever_arm(phi)
        v1, v2 = oil_volumes(p, s_p)
        q1, q2 = act.valve_flows(s_v, p1, p2)
        v_p = jac * phid
        f_l = p1 * act.a1 - p2 * act.a2
        expect = np.concatenate([
            p.beta / v1 * (q1 - act.a1 * v_p) / P_SCALE,
            p.beta / v2 * (act.a2 * v_p - q2) / P_SCALE,
            (act.servo_compensation(u, phi, p1, p2, f_f) - s_v) / p.tau_v,
            (f_l - f_f) / p.t_load / 1e5])
        np.testing.assert_allclose(dx, expect, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(tau, (f_l - act.friction(v_p)) * jac, rtol=1e-12)


# -- valve and friction, eq. (17)-(18) ----------------------------------------------------------
def test_regularised_square_root():
    dp = np.array([-1e7, -1e6, 1e6, 1e7])
    np.testing.assert_allclose(_sqrt_reg(dp, 1e5), np.sign(dp) * np.sqrt(np.abs(dp)), rtol=0.01)
    small = np.linspace(-1e3, 1e3, 11)
    np.testing.assert_allclose(_sqrt_reg(small, 1e5), small / math.sqrt(1e5), rtol=1e-4)
    x = np.linspace(-1e6, 1e6, 200001)
    slope = np.max(np.abs(np.diff(_sqrt_reg(x, 1e5)) / np.diff(x)))
    assert slope <= 1.0 / math.sqrt(1e5) * 1.0001  # Lipschitz, steepest at 0


def test_valve_flows_are_the_orifice_equation():
    act = HydraulicActuators(rig_boom(dp_reg=1.0))
    p = act.params
    c = 0.65 * math.sqrt(2 / 860)
    p1, p2 = np.array([150e5]), np.array([80e5])
    q1, q2 = act.valve_flows(np.array([0.4]), p1, p2)
    assert q1[0] == pytest.approx(c * 0.4 * 4.4e-5 * math.sqrt(p.p_s - 150e5), rel=1e-9)
    assert q2[0] == pytest.approx(c * 0.4 * act.av2[0] * math.sqrt(80e5 - p.p_t), rel=1e-9)
    q1, q2 = act.valve_flows(np.array([-0.4]), p1, p2)
    assert q1[0] == pytest.approx(-c * 0.4 * 4.4e-5 * math.sqrt(150e5 - p.p_t), rel=1e-9)
    assert q2[0] == pytest.approx(-c * 0.4 * act.av2[0] * math.sqrt(p.p_s - 80e5), rel=1e-9)
    assert act.valve_flows(np.zeros(1), p1, p2) == (0.0, 0.0)
    # matched valve: opening-area ratio equals the piston-area ratio
    assert act.av2[0] / act.av1[0] == pytest.approx(act.a2[0] / act.a1[0])


def test_friction_only_dissipates():
    act = HydraulicActuators(rig_boom(viscous_friction=[1e4], coulomb_friction=[2000.0]))
    v = np.linspace(-0.1, 0.1, 2001)
    f = np.array([act.friction(np.array([x]))[0] for x in v])
    assert np.all(f * v >= 0)
    assert f[-1] == pytest.approx(1e4 * 0.1 + 2000.0, rel=1e-6)  # tanh saturated


# -- stored energy ------------------------------------------------------------------------------
def test_stored_energy_is_the_compression_work():
    """Closed chamber dp = -beta dV/V: E(p, V) + integral of p dV is constant (dE = -p dV)."""
    beta, p0, v0 = 1.2e9, 250e5, 0.05
    v = np.linspace(v0, 0.98 * v0, 20001)
    p = p0 - beta * np.log(v / v0)  # exact solution of dp/dV = -beta / V
    work_on_oil = -np.concatenate([[0.0], np.cumsum(0.5 * (p[1:] + p[:-1]) * np.diff(v))])
    e = stored_energy(p, v, beta)
    np.testing.assert_allclose(e - e[0], work_on_oil, rtol=1e-6, atol=1e-6 * e[0])
    # first order in p / beta: the familiar p^2 V / (2 beta)
    assert stored_energy(1e5, 1.0, beta) == pytest.approx(1e10 / 2.4e9, rel=1e-4)


# -- statics and linearisation ------------------------------------------------------------------
def test_initial_state_holds_the_load_with_balanced_pressures():
    rig = Rig()
    x = rig.x0()
    p = rig.act.params
    dx = rig.rhs(0.0, x)
    np.testing.assert_allclose(dx, 0.0, atol=1e-9)
    p1, p2 = x[2] * P_SCALE, x[3] * P_SCALE
    assert p1 + p2 == pytest.approx(p.p_s + p.p_t)  # matched valve: zero-velocity servo state
    assert p.p_t < p2 < p1 < p.p_s


def test_rig_rests_with_valves_closed_and_servo_active():
    rig = Rig()
    sol = solve_ivp(rig.rhs, (0, 20), rig.x0(), method="LSODA", rtol=1e-9, atol=1e-10)
    assert np.max(np.abs(sol.y[0] - PHI0)) < 1e-8


def _jacobian(f, x, eps):
    J = np.empty((x.size, x.size))
    for k in range(x.size):
        e = np.zeros_like(x)
        e[k] = eps[k]
        J[:, k] = (f(x + e) - f(x - e)) / (2 * eps[k])
    return J


def test_oil_column_stiffness_sets_the_rig_frequency():
    """Linearised coupled rig: omega^2 = (k_cyl + k_geo + k_grav) / I, k_cyl = beta (A1^2/V1 +
    A2^2/V2) (df/dphi)^2, gravity stiffness d(m g R cos phi)/dphi."""
    rig = Rig()
    x0 = rig.x0()
    J = _jacobian(lambda x: rig.rhs(0.0, x), x0, np.array([1e-6, 1e-6, 1e-3, 1e-3, 1e-6, 1e-3]))
    w = np.abs(np.linalg.eigvals(J).imag).max()
    tau = np.array([-gravity_torque(PHI0)])
    k = joint_stiffness(rig.boom, np.array([PHI0]), tau=tau)[0]
    k_grav = -MASS * G * R * math.sin(PHI0)
    assert w == pytest.approx(math.sqrt((k + k_grav) / rig.inertia), rel=1e-5)
    # the oil-column term alone, by its closed form
    p = rig.act.params
    a1, a2 = math.pi / 4 * 0.2 ** 2, math.pi / 4 * (0.2 ** 2 - 0.12 ** 2)
    v1, v2 = oil_volumes(p, rig.act.link.piston_position(np.array([PHI0])))
    jac = rig.act.link.lever_arm(np.array([PHI0]))[0]
    k_cyl = 1.2e9 * (a1 ** 2 / v1[0] + a2 ** 2 / v2[0]) * jac ** 2
    assert joint_stiffness(rig.boom, np.array([PHI0]))[0] == pytest.approx(k_cyl, rel=1e-12)


# -- energy conservation ------------------------------------------------------------------------
def test_rig_energy_is_conserved_with_valves_closed():
    rig = Rig()  # zero command: the valves stay shut
    x0 = rig.x0()
    x0[1] = 0.05  # rad/s, kicked out of its equilibrium
    sol = solve_ivp(rig.rhs, (0, 60), x0, method="DOP853", rtol=1e-11, atol=1e-12,
                    dense_output=True)
    t = np.linspace(0, 60, 601)
    e = np.array([rig.energy(sol.sol(s)) for s in t])
    swing = np.ptp([0.5 * rig.inertia * sol.sol(s)[1] ** 2 for s in t])
    assert swing > 100  # J: it really oscillates
    assert np.max(np.abs(e - e[0])) / abs(e[0]) < 1e-6
    assert np.max(np.abs(e - e[0])) / swing < 1e-6


def test_rig_energy_balance_with_open_valves_and_friction():
    """d(E_mech + E_oil)/dt = valve power_in - friction power, integrated over a move."""
    rig = Rig(viscous_friction=[2e4], coulomb_friction=[1000.0])
    rig.u = lambda t: 0.03 * math.sin(1.5 * t)

    def rhs(t, y):
        x = y[:-1]
        v_p = rig.act.link.lever_arm(x[:1])[0] * x[1]
        loss = rig.act.friction(np.array([v_p]))[0] * v_p
        return np.concatenate([rig.rhs(t, x), [rig.act.power_in(x[2:], x[:1]) - loss]])

    y0 = np.concatenate([rig.x0(), [0.0]])
    sol = solve_ivp(rhs, (0, 10), y0, method="LSODA", rtol=1e-10, atol=1e-10)
    e = np.array([rig.energy(y[:-1]) for y in sol.y.T])
    supplied = sol.y[-1]
    assert np.max(np.abs(supplied)) > 1e3
    np.testing.assert_allclose(e - e[0], supplied, atol=1e-5 * np.max(np.abs(supplied)))


# -- servo compensation -------------------------------------------------------------------------
@pytest.mark.parametrize("v", [0.02, -0.02])
def test_servo_compensation_inverts_the_steady_state_flows(v):
    act = HydraulicActuators(rig_boom(dp_reg=1e-3))
    p, c = act.params, act.c
    s = 0.3 * np.sign(v)
    a1, a2, av1, av2 = act.a1[0], act.a2[0], act.av1[0], act.av2[0]
    if v > 0:
        p1 = p.p_s - (a1 * v / (c * av1 * s)) ** 2
        p2 = p.p_t + (a2 * v / (c * av2 * s)) ** 2
    else:
        p1 = p.p_t + (a1 * v / (c * av1 * s)) ** 2
        p2 = p.p_s - (a2 * v / (c * av2 * s)) ** 2
    phi = np.array([PHI0])
    u = v / act.link.lever_arm(phi)
    s_cmd = act.servo_compensation(u, phi, np.array([p1]), np.array([p2]))
    assert s_cmd[0] == pytest.approx(s, rel=1e-4)
    q1, q2 = act.valve_flows(s_cmd, np.array([p1]), np.array([p2]))
    assert q1[0] == pytest.approx(a1 * v, rel=1e-4) and q2[0] == pytest.approx(a2 * v, rel=1e-4)
    # saturation at the valve's limits
    assert act.servo_compensation(100 * u, phi, np.array([p1]), np.array([p2]))[0] == np.sign(v)


def _step_response(rig, u_step, t_end=6.0):
    rig.u = lambda t: u_step if t >= 0.5 else 0.0
    return solve_ivp(rig.rhs, (0, t_end), rig.x0(), method="LSODA", rtol=1e-8, atol=1e-9,
                     max_step=0.01, dense_output=True)


@pytest.mark.parametrize("u_step", [0.04, -0.04])
def test_servo_compensation_delivers_the_commanded_flow(u_step):
    """After the valve lag the valve flows are A1 v_d and A2 v_d, whatever the load does
    (the oil column and the mass then oscillate about the commanded velocity)."""
    rig = Rig(viscous_friction=[1e4], coulomb_friction=[1000.0])
    sol = _step_response(rig, u_step)
    t = np.linspace(0.5 + 10 * rig.act.params.tau_v, 6.0, 500)
    x = sol.sol(t)
    v_d = rig.act.link.lever_arm(x[0]) * u_step
    p1, p2, s_v = x[2] * P_SCALE, x[3] * P_SCALE, x[4]
    q1, q2 = rig.act.valve_flows(s_v, p1, p2)
    # within 5 %: the 20 ms spool lag trails the pressure swing of the 1.1 Hz load resonance
    np.testing.assert_allclose(q1 / rig.act.a1[0], v_d, rtol=0.05)
    np.testing.assert_allclose(q2 / rig.act.a2[0], v_d, rtol=0.05)
    assert np.all(np.abs(s_v) < 1) and np.all(np.sign(s_v) == np.sign(u_step))
    # the joint follows on average: the fitted slope of phi(t) is the command within 3 %
    assert np.polyfit(t, x[0], 1)[0] == pytest.approx(u_step, rel=0.03)


@pytest.mark.parametrize("u_step", [0.04, -0.04])
def test_servo_compensation_tracks_a_velocity_step(u_step):
    """With the load resonance damped (dashpot on the link, so the load force changes with the
    motion, as does gravity) the joint velocity settles on the command within 2 %."""
    rig = Rig(c_load=1.5e6, viscous_friction=[1e4], coulomb_friction=[1000.0])
    sol = _step_response(rig, u_step)
    t = np.linspace(3.0, 6.0, 301)
    assert np.max(np.abs(sol.sol(t)[1] - u_step)) < 0.02 * abs(u_step)


# -- parameters ---------------------------------------------------------------------------------
def test_default_boom_uses_the_synthetic_defaults():
    boom = load_boom(None)
    assert hydraulic_params_for(boom) == default_hydraulic_params()


def test_table_overrides_and_defaults():
    p = hydraulic_params_from_table({"beta": 1.0e9, "tau_v": 0.01,
                                     "bore": [0.26, 0.2, 0.16, 0.125]}, 4)
    assert p.beta == 1.0e9 and p.tau_v == 0.01 and p.bore[0] == 0.26
    assert p.rod == default_hydraulic_params().rod
    a1 = math.pi / 4 * 0.26 ** 2
    a2 = a1 - math.pi / 4 * 0.16 ** 2
    assert p.valve_area_2[0] == pytest.approx(p.valve_area_1[0] * a2 / a1)


@pytest.mark.parametrize("table, n, match", [
    ({"betta": 1e9}, 4, r"unknown key\(s\) betta in \[hydraulics\]"),
    ({"beta": -1.0}, 4, r"\[hydraulics\].beta must be positive"),
    ({"beta": "1e9"}, 4, r"\[hydraulics\].beta must be a number"),
    ({"beta": math.inf}, 4, "beta must be finite"),  # inf > 0, but a NaN log downstream
    ({"beta": math.nan}, 4, "beta must be finite"),
    ({"p_s": math.inf}, 4, "p_s must be finite"),
    ({"bore": [0.25, math.inf, 0.16, 0.125]}, 4, "bore must be finite"),
    ({"gamma0_deg": [35.5, math.nan, 98.0, 53.0]}, 4, "gamma0_deg must be finite"),
    ({"viscous_friction": [math.inf, 0.0, 0.0, 0.0]}, 4, "viscous_friction must be finite"),
    ({"viscous_friction": [-1.0, 0.0, 0.0, 0.0]}, 4, "viscous_friction must not be negative"),
    ({"dead_volume_1": [0.07, 0.035, 0.015, -math.inf]}, 4, "dead_volume_1 must be finite"),
    ({"bore": [0.2, 0.2]}, 4, "bore has 2 entries but the boom has 4"),
    ({"bore": []}, 4, "bore is empty"),
    ({"rod": [0.3, 0.12, 0.1, 0.08]}, 4, "joint 1: rod .* must be thinner than bore"),
    ({"p_t": 400e5}, 4, "must exceed"),
    ({"stroke": [5.0, 1.34, 1.03, 0.75]}, 4, "reachable pin distance"),
    ({}, 3, "only for 4 joints"),
    ({"alpha": 1.5}, 4, "alpha"),
])
def test_table_validation(table, n, match):
    with pytest.raises(ConfigError, match=match) as exc:
        hydraulic_params_from_table(table, n, "boom.toml")
    assert str(exc.value).startswith("boom.toml: ") and "\n" not in str(exc.value)


@pytest.mark.parametrize("key, value", [("beta", math.inf), ("tau_v", math.nan),
                                        ("stroke", (1.77, 1.34, math.inf, 0.75))])
def test_parameters_given_directly_must_be_finite(key, value):
    params = replace(default_hydraulic_params(), **{key: value})
    with pytest.raises(ConfigError, match=f"{key} must be finite"):
        check_hydraulic_params(params, "boom.toml")


def test_pose_that_cannot_be_held_is_a_config_error():
    rig = Rig()
    with pytest.raises(ConfigError, match="cannot hold"):
        rig.act.initial_state(None, np.array([PHI0]), np.array([-5 * gravity_torque(PHI0)]))
    with pytest.raises(ConfigError, match="outside its stroke"):
        rig.act.initial_state(None, np.array([math.radians(60)]), np.array([1e3]))
    # flipped linkage: gamma = gamma0 + phi = -30 deg gives the pin distance of +30 deg, a
    # piston inside its stroke, but a negative lever arm (the cylinder pushes the wrong way)
    phi = np.array([math.radians(-30.0 - 105.5)])
    assert 0 < rig.act.link.piston_position(phi)[0] < rig.act.params.stroke[0]
    assert rig.act.link.lever_arm(phi)[0] < 0
    with pytest.raises(ConfigError, match=r"joint 1 .*gamma = gamma0 \+ phi = -30\.0 deg"):
        rig.act.initial_state(None, phi, np.array([-gravity_torque(phi[0])]))
    flipped = Rig(gamma0_deg=[150.0])  # gamma = 200 deg: past the straight line
    with pytest.raises(ConfigError, match=r"joint 1 .*200\.0 deg outside \(0, 180\)"):
        flipped.act.initial_state(None, np.array([math.radians(50.0)]), np.array([1e5]))


@pytest.mark.parametrize("pose, joint", [((10, -10, -10, -170), 4), ((90, -170, 0, 0), 2)])
def test_flipped_linkage_of_the_default_boom_is_a_config_error(pose, joint):
    """The audit's poses: every piston inside its stroke, but one joint's lever arm < 0."""
    boom = load_boom(None)
    act = HydraulicActuators(boom)
    phi = np.radians(pose)
    s_p = act.link.piston_position(phi)
    assert np.all((s_p >= 0) & (s_p <= np.asarray(act.params.stroke)))
    assert act.link.lever_arm(phi)[joint - 1] < 0
    with pytest.raises(ConfigError, match=f"joint {joint} at .*outside \\(0, 180\\) deg"):
        act.initial_state(None, phi, np.full(4, 1e5))


# -- the recommended solver ---------------------------------------------------------------------
def _prothero_robinson(method, lam, t_end=2.0):
    """y' = lam (y - cos s) - sin s, s' = 1, y(0) = 1: exact y = cos t for every lam (stiff for
    lam << 0); autonomous like the driver's calls (inputs held over each call)."""
    f = lambda t, y: np.array([lam * (y[0] - np.cos(y[1])) - np.sin(y[1]), 1.0])  # noqa: E731
    sol = solve_ivp(f, (0.0, t_end), [1.0, 0.0], method=method)
    return abs(sol.y[0, -1] - math.cos(t_end))


@pytest.mark.parametrize("extrapolate, order", [(False, 2), (True, 3)])
def test_ros2_converges_at_its_order(extrapolate, order):
    from tcpest.sim.hydraulics import ros2_method
    f = lambda t, y: np.array([-y[1], y[0]])  # noqa: E731 harmonic oscillator, y = (cos, sin)
    errs = []
    for h in (0.02, 0.01):
        sol = solve_ivp(f, (0.0, 2.0), [1.0, 0.0], method=ros2_method(h, 10, extrapolate))
        errs.append(abs(sol.y[0, -1] - math.cos(2.0)))
    assert math.log2(errs[0] / errs[1]) == pytest.approx(order, abs=0.3)


def test_ros2_is_stable_and_accurate_on_a_stiff_problem():
    from tcpest.sim.hydraulics import ros2_method
    # |lam h| = 500: far outside any explicit method's stability region
    assert _prothero_robinson(ros2_method(0.005, refresh=1), -1e5) < 1e-5
    # with the Jacobian frozen over 100 steps (the default) it stays stable, one order less
    assert _prothero_robinson(ros2_method(0.005), -1e5) < 1e-3


def test_ros2_cache_is_kept_along_a_trajectory_only():
    """A solve_ivp call continuing where the previous one ended reuses its Jacobian; a call
    starting elsewhere (a new run) forms a fresh one; every method class has its own cache."""
    from tcpest.sim.hydraulics import Ros2, ros2_method
    lam = -1e5
    f = lambda t, y: np.array([lam * (y[0] - np.cos(y[1])) - np.sin(y[1]), 1.0])  # noqa: E731
    method = ros2_method(0.005, refresh=1000)
    sol = solve_ivp(f, (0.0, 1.0), [1.0, 0.0], method=method)
    assert method.cache["age"] == 200 and method.cache["njev"] == 1
    sol = solve_ivp(f, (1.0, 2.0), sol.y[:, -1], method=method)
    assert method.cache["age"] == 400 and method.cache["njev"] == 1  # kept across the calls
    whole = solve_ivp(f, (0.0, 2.0), [1.0, 0.0], method=ros2_method(0.005, refresh=1000))
    np.testing.assert_allclose(sol.y[:, -1], whole.y[:, -1], rtol=1e-13)  # as one call
    solve_ivp(f, (0.0, 1.0), [1.0, 0.0], method=method)  # a new start: fresh Jacobian
    assert method.cache["age"] == 200 and method.cache["njev"] == 2
    # the direct loop follows the same rule
    y = method.integrate(f, 0.0, 0.5, np.array([1.0, 0.0]))
    assert method.cache["age"] == 100 and method.cache["njev"] == 3
    method.integrate(f, 0.5, 1.0, y)
    assert method.cache["age"] == 200 and method.cache["njev"] == 3
    # subclasses never share a cache with Ros2 or each other
    sub = type("Sub", (Ros2,), {})
    assert sub.cache is not Ros2.cache and sub.cache is not method.cache


# -- the solver through scipy's public API --------------------------------------------------------
def test_no_private_scipy_modules_in_the_package():
    """tcpest uses scipy's public API only (no ``scipy.<...>._private`` imports)."""
    import re
    from pathlib import Path
    root = Path(__file__).resolve().parents[2] / "tcpest"
    private = re.compile(r"^\s*(from|import)\s+scipy(\.\w+)*\._", re.M)
    bad = [str(p.relative_to(root)) for p in root.rglob("*.py") if private.search(p.read_text())]
    assert not bad


def _ros2_reference(A, y0, h, n_steps, extrapolate):
    """ROS2 of y' = A y written out (exact Jacobian A): W k1 = A y, W k2 = A (y + h k1) - 2 k1,
    y+ = y + h (3 k1 + k2) / 2, W = I - g h A, g = 1 + 1/sqrt(2); extrapolated: (4 y_h/2 - y_h) / 3."""
    g = 1.0 + 1.0 / math.sqrt(2.0)

    def step(y, h):
        W = np.eye(len(y)) - g * h * A
        k1 = np.linalg.solve(W, A @ y)
        k2 = np.linalg.solve(W, A @ (y + h * k1) - 2.0 * k1)
        return y + h * (1.5 * k1 + 0.5 * k2)

    y = np.array(y0, float)
    for _ in range(n_steps):
        y_h = step(y, h)
        y = (4.0 * step(step(y, h / 2), h / 2) - y_h) / 3.0 if extrapolate else y_h
    return y


@pytest.mark.parametrize("extrapolate", [False, True])
def test_ros2_is_a_public_scipy_solver_equal_to_the_written_out_method(extrapolate):
    """Ros2 subclasses scipy.integrate.OdeSolver and its dense output scipy.integrate.DenseOutput
    (public classes); through solve_ivp it takes the steps of ROS2 written out independently, and
    its dense output interpolates linearly between them."""
    from scipy.integrate import DenseOutput, OdeSolver

    from tcpest.sim.hydraulics import ros2_method
    A = np.array([[0.0, 1.0], [-40.0, -2000.0]])  # a stiff, damped oscillator
    method = ros2_method(0.01, refresh=1000, extrapolate=extrapolate)
    assert issubclass(method, OdeSolver)
    sol = solve_ivp(lambda t, y: A @ y, (0.0, 0.5), [1.0, 0.0], method=method, dense_output=True)
    assert sol.success and len(sol.t) == 51
    ref = _ros2_reference(A, [1.0, 0.0], 0.01, 50, extrapolate)
    np.testing.assert_allclose(sol.y[:, -1], ref, rtol=1e-6, atol=1e-12)
    assert abs(sol.y[0, -1] - 1.0) > 0.005  # it moved
    assert all(isinstance(seg, DenseOutput) for seg in sol.sol.interpolants)
    mid = 0.5 * (sol.t[10] + sol.t[11])
    np.testing.assert_allclose(sol.sol(mid), 0.5 * (sol.y[:, 10] + sol.y[:, 11]), rtol=1e-12)
    np.testing.assert_allclose(sol.sol(sol.t[7]), sol.y[:, 7], rtol=1e-12)
