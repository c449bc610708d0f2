"""Elastic boom kinematics: textbook cantilevers, an independent discretised reference of the
model, the project's flexible-boom simulator in static poses, and the dispatcher boom_tcp."""
import dataclasses
import functools
import math

import numpy as np
import pytest
from scipy.integrate import cumulative_trapezoid

from synth import with_kinematics
from tcpest.boom import Boom, load_boom
from tcpest.conventions import G
from tcpest.errors import ConfigError
from tcpest.estimate import elastic
from tcpest.estimate.elastic import cantilever, cantilever_mean_deflection, elastic_shape
from tcpest.estimate.kinematics import (boom_shape, boom_tcp, chord_inclinations,
                                        rigid_body_tcp, tip_deflections, tip_inclination)

L, EI = 8.0, 8e7
POSES = {"paper pose 1": (10.0, -10.0, -10.0, -10.0), "paper pose 2": (60.0, -60.0, -45.0, 45.0)}


# ---- textbook cantilevers ------------------------------------------------------------------
@pytest.mark.parametrize("load, w_tip, slope_tip, mean", [
    ({"q": -3000.0}, -3000.0 * L ** 4 / (8 * EI), -3000.0 * L ** 3 / (6 * EI),
     -3000.0 * L ** 4 / (20 * EI)),
    ({"F": 2.5e4}, 2.5e4 * L ** 3 / (3 * EI), 2.5e4 * L ** 2 / (2 * EI), 2.5e4 * L ** 3 / (8 * EI)),
    ({"M": -4e5}, -4e5 * L ** 2 / (2 * EI), -4e5 * L / EI, -4e5 * L ** 2 / (6 * EI)),
])
def test_cantilever_tip_deflection_slope_and_mean_are_the_textbook_ones(load, w_tip, slope_tip,
                                                                        mean):
    w, slope = cantilever(L, L, EI, **load)
    assert w == pytest.approx(w_tip, rel=1e-14) and slope == pytest.approx(slope_tip, rel=1e-14)
    assert cantilever_mean_deflection(L, EI, **load) == pytest.approx(mean, rel=1e-14)
    assert cantilever(0.0, L, EI, **load) == (0.0, 0.0)  # clamped


def _integrated(x, q, F, M):
    """w, w' of EI w'' = q (L-x)^2/2 + F (L-x) + M by numerical integration from the clamp."""
    kappa = (q * (L - x) ** 2 / 2 + F * (L - x) + M) / EI
    slope = cumulative_trapezoid(kappa, x, initial=0.0)
    return cumulative_trapezoid(slope, x, initial=0.0), slope


def test_cantilever_bending_line_and_superposition_match_numerical_integration():
    x = np.linspace(0.0, L, 40001)
    loads = {"q": -2300.0, "F": -3.5e4, "M": -2.6e5}
    w_all, s_all = cantilever(x, L, EI, **loads)
    w_num, s_num = _integrated(x, **loads)
    scale = np.max(np.abs(w_all))
    assert np.max(np.abs(w_all - w_num)) < 1e-8 * scale
    assert np.max(np.abs(s_all - s_num)) < 1e-8 * np.max(np.abs(s_all))
    parts = [cantilever(x, L, EI, **{k: v}) for k, v in loads.items()]
    assert np.max(np.abs(w_all - sum(p[0] for p in parts))) < 1e-15 * 1e3
    assert np.max(np.abs(s_all - sum(p[1] for p in parts))) < 1e-15 * 1e3
    assert cantilever_mean_deflection(L, EI, **loads) == pytest.approx(
        np.trapezoid(w_num, x) / L, rel=1e-8)


def test_one_horizontal_segment_with_the_imu_at_its_tip():
    """theta = w'(L) of a horizontal cantilever (beta = 0) must give beta = 0 back, the chord
    w(L)/L and the TCP L sin(w(L)/L): own weight and tip mass, textbook formulas."""
    mu, m_tip = 150.0, 70.0
    q, F = -G * mu, -G * m_tip
    w_tip = q * L ** 4 / (8 * EI) + F * L ** 3 / (3 * EI)
    slope_tip = q * L ** 3 / (6 * EI) + F * L ** 2 / (2 * EI)
    boom = Boom(base_height=2.0, segment_lengths=(L,), mass_per_length=(mu,), EI=(EI,),
                tip_mass=m_tip, imu_positions=(1.0,))
    s = elastic_shape(np.array([slope_tip]), boom)
    assert abs(s.root[0]) < 1e-13 and s.chord[0] == pytest.approx(w_tip / L, rel=1e-10)
    assert s.tip_deflection[0] == pytest.approx(w_tip, rel=1e-10) and s.moment[0] == 0.0
    x, y = boom_tcp(np.array([slope_tip]), with_kinematics(boom, "elastic"))
    assert y == pytest.approx(2.0 + L * math.sin(w_tip / L), abs=1e-12)


# ---- an independent, discretised reference of the same model ------------------------------
def reference_shape(theta, boom, k=2000, iterations=15):
    """Per sample: every segment as k + 1 point masses on its bending line in its root frame;
    the moment at each point from the weights beyond it (own segment: lever arms along the root
    tangent, perpendicular components, as linear beam theory; outboard: absolute positions of
    every point mass and the tip mass); w and w' by numerical integration of M/EI."""
    N = boom.n_segments
    Ls, mus, EIs = (np.array(v, float)
                    for v in (boom.segment_lengths, boom.mass_per_length, boom.EI))
    xs = [np.linspace(0.0, Ls[i], k + 1) for i in range(N)]
    dm = [np.full(k + 1, mus[i] * Ls[i] / k) for i in range(N)]
    for d in dm:
        d[0] = d[-1] = d[1] / 2  # trapezoid weights: the exact mass mu L
    w = [np.zeros(k + 1) for _ in range(N)]
    slope = [np.zeros(k + 1) for _ in range(N)]
    beta = np.array(theta, float)
    for _ in range(iterations):
        joint = [np.zeros(2)]
        pts = []
        for i in range(N):
            c, s = math.cos(beta[i]), math.sin(beta[i])
            pts.append(joint[i][:, None] + np.array([[c, -s], [s, c]]) @ np.vstack([xs[i], w[i]]))
            g = beta[i] + w[i][-1] / Ls[i]
            joint.append(joint[i] + Ls[i] * np.array([math.cos(g), math.sin(g)]))
        new = np.empty(N)
        for i in range(N):
            X_tip = joint[i + 1][0]
            M_tip = -G * boom.tip_mass * (joint[N][0] - X_tip)
            for j in range(i + 1, N):
                M_tip -= G * np.sum(dm[j] * (pts[j][0] - X_tip))
            W = G * (sum(mus[j] * Ls[j] for j in range(i + 1, N)) + boom.tip_mass)
            perp = -math.cos(beta[i])
            x = xs[i]
            s0 = np.cumsum(dm[i][::-1])[::-1]  # mass at or beyond each point
            s1 = np.cumsum((dm[i] * x)[::-1])[::-1]
            own = s1 - x * s0  # sum over x' >= x of dm (x' - x)
            M = G * perp * own + perp * W * (Ls[i] - x) + M_tip
            slope[i] = cumulative_trapezoid(M / EIs[i], x, initial=0.0)
            w[i] = cumulative_trapezoid(slope[i], x, initial=0.0)
            at = int(round(boom.imu_fraction(i + 1) * k))
            new[i] = theta[i] - slope[i][at]
        beta = new
    chord = np.array([beta[i] + w[i][-1] / Ls[i] for i in range(N)])
    tip_slope = np.array([beta[i] + slope[i][-1] for i in range(N)])
    return chord, np.array([w[i][-1] for i in range(N)]), tip_slope


@pytest.mark.parametrize("pose", [(0.5, 0.2, -0.1, -0.4), (1.2, 0.4, -0.6, 0.1),
                                  (-0.2, -0.5, -1.0, -1.4)])
def test_model_equals_a_discretised_reference(pose):
    boom = dataclasses.replace(load_boom(None), imu_positions=(0.5, 0.75, 0.5, 0.8))
    s = elastic_shape(np.array(pose), boom)
    chord, w_tip, tip_slope = reference_shape(pose, boom)
    assert np.max(np.abs(s.chord - chord)) < 1e-8
    assert np.max(np.abs(s.tip_deflection - w_tip)) < 1e-7
    assert np.max(np.abs(s.tip_slope - tip_slope)) < 1e-8
    assert np.max(np.abs(s.chord - np.array(pose))) > 1e-3  # the correction is not nothing


def test_fixed_point_has_converged(monkeypatch):
    boom = load_boom(None)
    rng = np.random.default_rng(3)
    theta = rng.uniform(-1.5, 1.5, (500, 4))
    s = elastic_shape(theta, boom)
    assert s.iterations <= 8
    monkeypatch.setattr(elastic, "TOLERANCE", 1e-15)
    tight = elastic_shape(theta, boom)
    assert tight.iterations > s.iterations
    assert np.max(np.abs(tight.chord - s.chord)) < 1e-11


def test_vectorised_over_samples_and_leading_axes_nan_rows_left_alone():
    boom = load_boom(None)
    rng = np.random.default_rng(4)
    theta = rng.uniform(-1.0, 1.0, (3, 7, 4))
    theta[1, 2] = np.nan
    s = elastic_shape(theta, boom)
    assert s.chord.shape == theta.shape
    for a in (s.chord, s.root, s.tip_deflection, s.tip_slope, s.moment):
        assert np.all(np.isnan(a[1, 2])) and np.isfinite(np.delete(a.reshape(-1, 4), 9, 0)).all()
    for a in range(3):
        for b in range(7):
            if (a, b) != (1, 2):
                one = elastic_shape(theta[a, b], boom)
                # equal to the tolerance: the whole array iterates until its slowest sample is done
                assert np.max(np.abs(one.chord - s.chord[a, b])) < elastic.TOLERANCE
                assert np.max(np.abs(one.tip_slope - s.tip_slope[a, b])) < elastic.TOLERANCE
    long = rng.uniform(-1.0, 1.0, (2 * elastic.CHUNK + 5, 4))  # solved in three blocks
    s = elastic_shape(long, boom)
    for k in (0, elastic.CHUNK - 1, elastic.CHUNK, 2 * elastic.CHUNK + 4):
        assert np.max(np.abs(elastic_shape(long[k], boom).chord - s.chord[k])) < elastic.TOLERANCE


def test_boom_without_mechanical_data_or_far_too_flexible_is_refused():
    rigid_only = Boom(base_height=4.0, segment_lengths=(9.0, 8.0), source="b.toml")
    with pytest.raises(ConfigError, match=r"b.toml: elastic kinematics need \[boom\].EI"):
        elastic_shape(np.zeros(2), rigid_only)
    limp = dataclasses.replace(load_boom(None), EI=(1e3,) * 4, source="limp.toml")
    with pytest.raises(ConfigError, match="too flexible") as exc:
        elastic_shape(np.array([0.5, 0.2, -0.1, -0.4]), limp)
    assert str(exc.value).startswith("limp.toml: ") and "\n" not in str(exc.value)


# ---- the project's flexible-boom simulator, static poses -------------------------------------
@functools.lru_cache(maxsize=None)
def _static_state(support, pose_deg):
    from tcpest.sim.mechanics import BoomModel
    model = BoomModel(dataclasses.replace(load_boom(None), support_x1=support))
    return model, model.static_state(np.radians(pose_deg))


def static_truth(boom, pose_deg):
    """True IMU slopes (segments and TCP IMU) and TCP of the simulator at rest in a pose (the
    default boom with the IMU positions and cylinder support of ``boom``; the simulator's IMU
    slope is its frame angle plus the local bending slope, tcpest/sim/sensors.py)."""
    from tcpest.sim.sensors import SensorGeometry
    model, q = _static_state(boom.support_x1, tuple(pose_deg))
    zero = np.zeros(model.n_q)
    fractions = [boom.imu_fraction(i + 1) for i in range(boom.n_segments)]
    frame = SensorGeometry(model, fractions).frame(q, zero, zero)
    return frame.theta[:-1], frame.theta[-1], np.array(model.tcp(q))


@pytest.mark.parametrize("pose", list(POSES))
@pytest.mark.parametrize("fractions, rigid_low", [((0.5,) * 4, 0.02), ((0.75,) * 4, 0.10),
                                                  ((0.5, 0.75, 0.5, 0.8), 0.06)])
def test_simulated_static_boom_elastic_within_mm_rigid_off_by_cm(pose, fractions, rigid_low):
    """Default boom at rest, true IMU slopes: the elastic TCP height is within 3 mm of the
    simulated one (the simulator's beam 1 rests on its cylinder at x_m, not modelled here),
    the rigid chain is centimetres low; the TCP IMU's slope is predicted to 1e-6 rad."""
    boom = dataclasses.replace(load_boom(None), imu_positions=fractions)
    theta, theta_tcp, tcp = static_truth(boom, POSES[pose])
    x_r, y_r = rigid_body_tcp(theta, boom.segment_lengths, boom.base_height)
    elastic_boom = with_kinematics(boom, "elastic")
    x_e, y_e = boom_tcp(theta, elastic_boom)
    assert y_r - tcp[1] < -rigid_low
    assert abs(y_e - tcp[1]) < 3e-3 and abs(x_e - tcp[0]) < 5e-3
    assert abs(tip_inclination(theta, elastic_boom) - theta_tcp) < 1e-6
    rigid_tip = tip_inclination(theta, with_kinematics(boom, "rigid"))  # the last IMU's slope
    assert abs(rigid_tip - theta_tcp) > 5e-5


@pytest.mark.parametrize("pose", list(POSES))
def test_simulated_boom_clamped_like_the_model_agrees_to_a_fraction_of_a_mm(pose):
    """With beam 1 clamped at its joint (no cylinder support) the simulator's beams are the
    model's; placing each tip at R(beta) [L, w(L)] as the simulator does (a chord longer than
    L by w^2 / 2L, which the model does not take) both TCP coordinates agree to 0.5 mm."""
    boom = dataclasses.replace(load_boom(None), support_x1=None)
    theta, _, tcp = static_truth(boom, POSES[pose])
    s = elastic_shape(theta, boom)
    p = np.array([0.0, boom.base_height])
    for i, length in enumerate(boom.segment_lengths):
        c, sn = math.cos(s.root[i]), math.sin(s.root[i])
        w = s.tip_deflection[i]
        p = p + np.array([c * length - sn * w, sn * length + c * w])
    assert np.max(np.abs(p - tcp)) < 5e-4
    x_e, y_e = boom_tcp(theta, with_kinematics(boom, "elastic"))
    assert abs(y_e - tcp[1]) < 2e-3 and x_e < tcp[0]  # the model's chords stay L long


def test_dispatcher_rigid_and_elastic():
    boom = load_boom(None)
    theta = np.array([[0.5, 0.2, -0.1, -0.4], [0.3, 0.0, -0.2, -0.6]])
    rigid = with_kinematics(boom, "rigid")
    assert np.array_equal(chord_inclinations(theta, rigid), theta)
    assert np.all(tip_deflections(theta, rigid) == 0.0)
    assert np.array_equal(tip_inclination(theta, rigid), theta[:, -1])
    assert np.array_equal(np.array(boom_tcp(theta, rigid)),
                          np.array(rigid_body_tcp(theta, boom.segment_lengths, boom.base_height)))
    flex = with_kinematics(boom, "elastic")
    s = elastic_shape(theta, boom)
    assert np.array_equal(chord_inclinations(theta, flex), s.chord)
    assert np.array_equal(tip_deflections(theta, flex), s.tip_deflection)
    assert np.all(tip_deflections(theta, flex) < 0)  # every tip sags in these poses
    assert np.array_equal(np.array(boom_tcp(theta, flex)),
                          np.array(rigid_body_tcp(s.chord, boom.segment_lengths, boom.base_height)))
    assert boom_shape(theta, flex).tip_slope.shape == theta.shape
    with pytest.raises(ConfigError, match="kinematics 'bent'"):
        boom_tcp(theta, with_kinematics(boom, "bent"))


def test_the_per_sample_stepper_is_the_vectorised_solution():
    """ElasticStepper (the simulator's loop) reaches the fixed point of elastic_shape, sample by
    sample warm-started, to the solver's tolerance; NaN in, NaN out, and the state survives it."""
    import math as _m
    from tcpest.boom import load_boom
    from tcpest.estimate.elastic import ElasticStepper, elastic_shape
    boom = load_boom(None)
    rng = np.random.default_rng(3)
    th = np.array([0.9, 0.3, -0.2, -0.6]) + np.cumsum(rng.normal(0, 2e-3, (600, 4)), axis=0)
    th[300] = np.nan
    s = ElasticStepper(boom)
    steps = [s.step(x) for x in th]
    chord = np.array([c for c, _ in steps])
    tip = np.array([t for _, t in steps])
    ref = elastic_shape(th, boom)
    ok = np.isfinite(th).all(axis=1)
    assert np.isnan(chord[~ok]).all() and np.isnan(tip[~ok]).all()
    np.testing.assert_allclose(chord[ok], ref.chord[ok], rtol=0, atol=1e-11)
    np.testing.assert_allclose(tip[ok], ref.tip_slope[ok], rtol=0, atol=1e-11)
    assert np.abs(chord[ok] - th[ok]).max() > 1e-3  # the correction is really there
    assert _m.isfinite(s.step(th[0])[0][0])
