"""Flexible boom model, eq. (3)-(15): closed forms, energy, kinematics, eigenfrequencies."""
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from tcpest.boom import boom_from_dict, load_boom
from tcpest.conventions import G
from tcpest.sim.mechanics import BoomModel
from tcpest.sim.params import SimParams


def one_beam(L=8.0, mu=170.0, EI=4e7, support=None, tip_mass=0.0):
    b = {"base_height": 0.0, "segment_lengths": [L], "mass_per_length": [mu], "EI": [EI],
         "tip_mass": tip_mass}
    if support is not None:
        b["support_x1"] = support
    return boom_from_dict({"boom": b})


@pytest.fixture(scope="module", params=["default", "offsets"])
def model(request):
    """The default boom, and the same boom with joint offsets D_i (eq. 8)."""
    from dataclasses import replace
    boom = load_boom(None)
    if request.param == "offsets":
        boom = replace(boom, joint_offsets=(0.0, 0.35, -0.2, 0.25))
    return BoomModel(boom)


def test_clamped_free_beam_first_eigenfrequency():
    L, mu, EI = 8.0, 170.0, 4e7
    m = BoomModel(one_beam(L, mu, EI))
    f1 = m.modes([0.0])[0]
    exact = 1.8751 ** 2 * np.sqrt(EI / (mu * L ** 4)) / (2 * np.pi)
    assert f1 == pytest.approx(exact, rel=5e-3)
    assert f1 >= exact * (1 - 1e-4)  # Ritz: an upper bound


def test_static_tip_deflection_cantilever_exact():
    L, mu, EI = 8.0, 170.0, 4e7
    m = BoomModel(one_beam(L, mu, EI))
    q = m.static_state([0.0])
    assert m.tcp(q)[1] == pytest.approx(-mu * G * L ** 4 / (8 * EI), rel=1e-9)


def test_static_tip_deflection_supported_beam_one_exact():
    L, a, mu, EI = 9.0, 1.5, 295.0, 1.5e8
    c = L - a
    m = BoomModel(one_beam(L, mu, EI, support=a))
    q = m.static_state([0.0])
    qload = mu * G
    assert -m.tcp(q)[1] == pytest.approx(qload * c * (4 * c ** 2 * a - a ** 3 + 3 * c ** 3) / (24 * EI),
                                         rel=1e-9)
    # the joint torque holding the beam equals the moment of its weight about the pin
    _, tau = m.static_equilibrium([0.0])
    assert tau[0] == pytest.approx(qload * L ** 2 / 2, rel=1e-6)


@pytest.mark.parametrize("stiffen, rel", [(1.0, 5e-3), (30.0, 1e-4)])
def test_straight_boom_sag_matches_linear_beam_superposition(stiffen, rel):
    """Horizontal straight default boom: TCP sag from beam formulas chained along the boom
    (tip deflection + tip slope times the distance to the TCP) vs the model, which uses exact
    rotations: the difference is of second order in the slopes (shrinks with a stiffer boom)."""
    from dataclasses import replace
    boom = load_boom(None)
    boom = replace(boom, EI=tuple(stiffen * e for e in boom.EI))
    m = BoomModel(boom)
    L = np.array(boom.segment_lengths)
    mu = np.array(boom.mass_per_length)
    EI = np.array(boom.EI)
    ends = np.concatenate([[0.0], np.cumsum(L)])
    sag = 0.0
    for i in range(len(L)):
        outer_w = [G * mu[j] * L[j] for j in range(i + 1, len(L))] + [G * boom.tip_mass]
        arms = [ends[j] + L[j] / 2 - ends[i + 1] for j in range(i + 1, len(L))] + [ends[-1] - ends[i + 1]]
        F = sum(outer_w)
        C = sum(w * a for w, a in zip(outer_w, arms))
        q = G * mu[i]
        if i == 0:  # overhang: span a, overhang c, tip load F and moment C at the free end
            a = boom.support_x1
            c = L[0] - a
            theta_b = (-q * a ** 3 / 24 + (q * c ** 2 / 2 + F * c + C) * a / 3) / EI[0]
            tip = theta_b * c + (q * c ** 4 / 8 + F * c ** 3 / 3 + C * c ** 2 / 2) / EI[0]
            slope = theta_b + (q * c ** 3 / 6 + F * c ** 2 / 2 + C * c) / EI[0]
        else:
            tip = (q * L[i] ** 4 / 8 + F * L[i] ** 3 / 3 + C * L[i] ** 2 / 2) / EI[i]
            slope = (q * L[i] ** 3 / 6 + F * L[i] ** 2 / 2 + C * L[i]) / EI[i]
        sag += tip + slope * (ends[-1] - ends[i + 1])
    phi = np.zeros(m.n)
    y = m.tcp(m.static_state(phi))[1] - boom.base_height
    assert -y == pytest.approx(sag, rel=rel)


def test_fast_kinematics_equals_reference(model):
    rng = np.random.default_rng(1)
    for _ in range(5):
        q = np.concatenate([rng.uniform(-2, 2, model.n), rng.normal(0, 0.3, 2 * model.n)])
        qd = rng.normal(0, 0.5, model.n_q)
        a, b = model.kinematics(q, qd), model._kinematics_reference(q, qd)
        for name in ("P", "J", "a0"):
            np.testing.assert_allclose(getattr(a, name), getattr(b, name), atol=1e-10)


def test_point_velocity_and_acceleration_by_finite_differences(model):
    """v = d r/dt and a = d^2 r/dt^2 along q(t) = q0 + qd t + qdd t^2 / 2 (central differences
    of positions) equal J qd and J qdd + (dJ/dt) qd of the model."""
    rng = np.random.default_rng(2)
    q0 = np.concatenate([np.radians([10, -10, -10, -10]), rng.normal(0, 0.1, 2 * model.n)])
    qd, qdd = rng.normal(0, 0.3, model.n_q), rng.normal(0, 0.5, model.n_q)
    path = lambda t: q0 + qd * t + 0.5 * qdd * t * t
    h = 1e-4
    kin = model.kinematics(q0, qd)
    for i, x in ((0, 4.5), (2, 1.0), (3, 7.5)):
        r = [model.point(path(k * h), i, x) for k in (-1, 0, 1)]
        v_fd = (r[2] - r[0]) / (2 * h)
        a_fd = (r[2] - 2 * r[1] + r[0]) / h ** 2
        _, v, a, theta, theta_dot = model.point_motion(kin, qd, qdd, i, x)
        np.testing.assert_allclose(v, v_fd, atol=1e-6)
        np.testing.assert_allclose(a, a_fd, atol=2e-4)


def test_mass_matrix_from_kinetic_energy_by_quadrature(model):
    """T = 1/2 qd^T M qd equals 1/2 int mu |v|^2 dx (+ tip mass) by dense quadrature."""
    from scipy.integrate import simpson
    rng = np.random.default_rng(3)
    q = np.concatenate([np.radians([10, -10, -10, -10]), rng.normal(0, 0.1, 2 * model.n)])
    qd = rng.normal(0, 0.3, model.n_q)
    kin = model.kinematics(q, qd)
    boom = model.boom
    T = 0.0
    for i in range(model.n):
        xs = np.linspace(0, model.L[i], 801)
        v2 = [np.sum(model.point_motion(kin, qd, np.zeros(model.n_q), i, x)[1] ** 2) for x in xs]
        T += 0.5 * boom.mass_per_length[i] * simpson(v2, x=xs)
    v_tip = model.point_motion(kin, qd, np.zeros(model.n_q), model.n - 1, model.L[-1])[1]
    T += 0.5 * boom.tip_mass * v_tip @ v_tip
    assert model.energy(q, qd)[0] == pytest.approx(T, rel=1e-9)


def test_energy_conserved_free_flexible_chain():
    """No damping, no torques: a falling flexible 4-beam chain keeps its total energy."""
    m = BoomModel(load_boom(None), SimParams(damping_ratio=0.0))
    n_q, N = m.n_q, m.n
    q0 = m.static_state(np.radians([10, -10, -10, -10]))
    q0[N:] *= 1.3
    f = lambda t, x: np.concatenate([x[n_q:], m.accelerations_torque(x[:n_q], x[n_q:], np.zeros(N))])
    sol = solve_ivp(f, (0, 1.0), np.concatenate([q0, np.zeros(n_q)]), method="DOP853", rtol=1e-10,
                    atol=1e-10)
    E = np.array([sum(m.energy(x[:n_q], x[n_q:])) for x in sol.y.T])
    T_max = max(m.energy(x[:n_q], x[n_q:])[0] for x in sol.y.T)
    assert T_max > 1e4  # it really moved
    assert np.max(np.abs(E - E[0])) < 1e-8 * T_max


def test_power_balance_instantaneous(model):
    """dE/dt = tau . phi_dot + F_d v_T,y - qd^T D qd at random states (prescribed joints):
    dE/dt from central differences of the energy along (qd, qdd)."""
    rng = np.random.default_rng(4)
    for _ in range(3):
        q = np.concatenate([np.radians([10, -10, -10, -10]) + rng.normal(0, 0.1, 4),
                            rng.normal(0, 0.1, 2 * model.n)])
        qd = rng.normal(0, 0.3, model.n_q)
        phi_dd = rng.normal(0, 0.5, model.n)
        F = 700.0
        qdd = model.accelerations_prescribed(q, qd, phi_dd, F)
        tau = model.joint_torques(q, qd, qdd, F)
        h = 1e-6  # central-difference error ~ h^2, round-off ~ 1e-16 E / h
        Ep = sum(model.energy(q + h * qd + 0.5 * h * h * qdd, qd + h * qdd))
        Em = sum(model.energy(q - h * qd + 0.5 * h * h * qdd, qd - h * qdd))
        dE = (Ep - Em) / (2 * h)
        kin = model.kinematics(q, qd)
        v_tip = model.point_motion(kin, qd, qdd, model.n - 1, model.L[-1])[1]
        power = tau @ qd[:model.n] + F * v_tip[1] - model.dissipation(q, qd)
        scale = abs(tau @ qd[:model.n]) + model.dissipation(q, qd)
        assert dE == pytest.approx(power, abs=1e-6 * scale)


def test_rayleigh_damping_ratio_of_first_locked_mode(model):
    """The documented 1.5 % Rayleigh damping shows up on the first locked mode."""
    from tcpest.sim.actuators import IdealServo
    from tcpest.sim.params import ControlParams
    from tcpest.sim.tuning import closed_loop_matrix, modal_damping
    A = closed_loop_matrix(model, np.radians([10, -10, -10, -10]), ControlParams(),
                           IdealServo(model.boom), damping=False)
    f, z = modal_damping(A)
    assert f[0] == pytest.approx(model.modes(np.radians([10, -10, -10, -10]))[0], rel=1e-3)
    assert 0.01 < z[0] < 0.02


@pytest.mark.parametrize("pose, f_locked, f_hyd", [((10, -10, -10, -10), 0.47, 0.33),
                                                   ((60, -60, -45, 45), 0.54, 0.38)])
def test_paper_pose_eigenfrequencies(model, pose, f_locked, f_hyd):
    """First eigenfrequency of both paper poses near the pumping frequency; within 10 % of the
    frame finite-element values of the default boom (simulator notes)."""
    phi = np.radians(pose)
    f1 = model.modes(phi)[0]
    assert 0.3 < f1 < 0.6
    assert f1 == pytest.approx(f_locked, rel=0.10)
    from tcpest.sim.hydraulics import joint_stiffness
    _, tau = model.static_equilibrium(phi)
    f1h = model.modes(phi, joint_stiffness(model.boom, phi, tau=tau))[0]
    assert f1h == pytest.approx(f_hyd, rel=0.10)


def test_static_sag_of_paper_poses(model):
    """Static TCP sag within some 10 % of the FE values 1.9 m / 1.4 m (Ritz is stiffer)."""
    for pose, sag_fe in (((10, -10, -10, -10), 1.9), ((60, -60, -45, 45), 1.4)):
        phi = np.radians(pose)
        q = model.static_state(phi)
        rigid = model.tcp(model.join(phi, np.zeros((4, 2))))[1]
        sag = rigid - model.tcp(q)[1]
        assert 0.85 * sag_fe < sag < 1.02 * sag_fe


def test_n_segments_from_boom_file():
    for n in (3, 6):
        L = [32.0 / n] * n
        boom = boom_from_dict({"boom": {"base_height": 4.0, "segment_lengths": L,
                                        "mass_per_length": list(np.linspace(295, 125, n)),
                                        "EI": list(np.geomspace(1.5e8, 1.5e7, n)),
                                        "tip_mass": 70.0, "support_x1": 1.5}})
        m = BoomModel(boom)
        assert m.n == n and m.n_q == 3 * n
        assert m.mass_matrix(np.zeros(3 * n)).shape == (3 * n, 3 * n)
        assert 0.1 < m.modes(np.radians([10.0] + [-10.0] * (n - 1)))[0] < 2.0


def test_joint_offsets_and_deflection_term_in_the_chain():
    """Frame i+1 starts at the deflected end of beam i, offset D_{i+1} normal to frame i+1 (eq. 8
    with the deflection term): checked with hand-computed positions."""
    from dataclasses import replace
    boom = replace(load_boom(None), joint_offsets=(0.0, 0.4, 0.0, 0.0))
    m = BoomModel(boom)
    a1 = np.radians(30.0)
    phi = np.array([a1, -a1, 0.0, 0.0])
    h = np.zeros((4, 2))
    h[0, 0] = 0.1  # tip deflection of beam 1 (eta^b(L) = 1)
    q = m.join(phi, h)
    slope = 0.1 * m.etapL[0, 0]
    L1 = boom.segment_lengths[0]
    tip1 = np.array([L1 * np.cos(a1) - 0.1 * np.sin(a1), L1 * np.sin(a1) + 0.1 * np.cos(a1)])
    alpha2 = slope  # phi_1 + phi_2 + w_1'(L_1)
    joint2 = tip1 + 0.4 * np.array([-np.sin(alpha2), np.cos(alpha2)])
    np.testing.assert_allclose(m.point(q, 1, 0.0), joint2 + [0, boom.base_height], atol=1e-12)
    np.testing.assert_allclose(m.point(q, 0, L1), tip1 + [0, boom.base_height], atol=1e-12)
    x2 = 3.0
    np.testing.assert_allclose(m.point(q, 1, x2), joint2 + [0, boom.base_height]
                               + x2 * np.array([np.cos(alpha2), np.sin(alpha2)]), atol=1e-12)
