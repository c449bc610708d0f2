"""The centrifugal load of a slewing turret on the planar flexible boom (tcpest.sim.mechanics):
the generalised force against the gradient of an independently integrated potential, a static
deflection against the cantilever closed form, energy in the turning frame."""
from dataclasses import replace

import numpy as np
import pytest
from numpy.polynomial.legendre import leggauss

from slew_synth import with_slew_axis_offset
from tcpest.boom import boom_from_dict, load_boom
from tcpest.sim.mechanics import BoomModel
from tcpest.sim.params import DisturbanceParams, SimParams
from tcpest.sim.scenarios import Slew, SlewProfile
from tcpest.sim.simulate import run_simulation

POSE = np.radians([30, -20, -10, 15])


def _potential_by_quadrature(model, boom, q, omega, c):
    """-Omega^2/2 int mu (x + c)^2 over every beam (20-point Gauss on model.point) and the tip
    mass: no Gram matrix involved."""
    xs, ws = leggauss(20)
    total = 0.0
    for i, (L, mu) in enumerate(zip(model.L, boom.mass_per_length)):
        for x, w in zip(xs, ws):
            total += w * L / 2 * mu * (model.point(q, i, (x + 1) / 2 * L)[0] + c) ** 2
    total += boom.tip_mass * (model.point(q, model.n - 1, model.L[-1])[0] + c) ** 2
    return -0.5 * omega ** 2 * total


def test_centrifugal_force_is_minus_the_gradient_of_its_potential():
    boom = with_slew_axis_offset(load_boom(None), 2.0)
    m = BoomModel(boom)
    q = np.concatenate([POSE, np.random.default_rng(0).normal(0, 0.05, 8)])
    V = m.centrifugal_potential(q, 0.2)
    assert V == pytest.approx(_potential_by_quadrature(m, boom, q, 0.2, 2.0), rel=1e-9)
    zero = np.zeros(m.n_q)
    b0 = m.bias_forces(q, zero)
    m.slew_rate_sq = 0.2 ** 2
    Q_c = b0 - m.bias_forces(q, zero)  # bias = ... - Q_c
    grad = np.array([(_potential_by_quadrature(m, boom, q + e, 0.2, 2.0)
                      - _potential_by_quadrature(m, boom, q - e, 0.2, 2.0)) / 2e-6
                     for e in 1e-6 * np.eye(m.n_q)])
    assert np.max(np.abs(Q_c)) > 1e4
    np.testing.assert_allclose(Q_c, -grad, atol=1e-6 * np.max(np.abs(Q_c)))


def test_static_deflection_of_an_upright_cantilever():
    """An upright clamped beam (gravity along it) whose root is c from the slewing axis: the
    centrifugal load mu Omega^2 (c + x0 of the point) is a uniform transverse load mu Omega^2 c
    plus a softening part of relative size Omega^2 mu L^4 / EI (5e-6 here); its tip deflects by
    q L^4 / (8 EI) away from the axis (the static Ritz function is the exact uniform-load line)."""
    L, mu, EI, c, om = 8.0, 170.0, 4e7, 6.0, 0.2
    boom = with_slew_axis_offset(boom_from_dict({"boom": {
        "base_height": 0.0, "segment_lengths": [L], "mass_per_length": [mu], "EI": [EI]}}), c)
    m = BoomModel(boom)
    phi = np.array([np.pi / 2])
    h0, _ = m.static_equilibrium(phi)
    m.slew_rate_sq = om ** 2
    h, _ = m.static_equilibrium(phi)
    tip = m.tcp(m.join(phi, h))[0] - m.tcp(m.join(phi, h0))[0]  # along +x0, away from the axis
    assert tip == pytest.approx(mu * om ** 2 * c * L ** 4 / (8 * EI), rel=1e-4)


def test_energy_in_the_turning_frame_is_conserved_at_a_constant_slew_rate():
    """No damping, locked joints, no pumping: once the slew rate holds, T + V + V_c (V_c the
    centrifugal potential, T the kinetic energy of the motion in the plane) stays constant
    (production RK4); the ramp left the boom vibrating."""
    boom = with_slew_axis_offset(load_boom(None), 1.5)
    p = SimParams(damping_ratio=0.0, disturbance=DisturbanceParams(amplitude=0.0))
    slew = SlewProfile((Slew(0.0, 0.2, 30.0, 0.4),))
    out = run_simulation(boom, POSE, 12.0, control="none", params=p, actuators="ideal",
                         slew=slew)
    m = out.model
    hold = out.t >= 0.5
    T = np.array([m.energy(q, qd)[0] for q, qd in zip(out.q[hold], out.qd[hold])])
    V = np.array([m.energy(q, qd)[1] + m.centrifugal_potential(q, 0.2)
                  for q, qd in zip(out.q[hold], out.qd[hold])])
    E = T + V
    assert np.ptp(T) > 1.0  # J: it vibrates
    assert np.ptp(E) < 1e-5 * np.ptp(T)  # RK4's own drift (falls as h^5 with more substeps)
    # the load does work: without its potential the energy is not conserved
    V0 = np.array([m.energy(q, qd)[1] for q, qd in zip(out.q[hold], out.qd[hold])])
    assert np.ptp(T + V0) > np.ptp(T)
