"""Simulation driver: integration accuracy, energy over 60 s, the paper's qualitative results."""
import math
from dataclasses import replace

import numpy as np
import pytest
from scipy import linalg

from tcpest.boom import boom_from_dict, load_boom
from tcpest.estimate.params import CfParams
from tcpest.estimate.pipelines import get_pipeline
from tcpest.estimate.stream import LoopEstimator
from tcpest.sim.actuators import ACTUATORS, CompliantServo, IdealServo
from tcpest.sim.control import highpass
from tcpest.sim.hydraulics import HydraulicActuators
from tcpest.sim.mechanics import BoomModel
from tcpest.sim.params import ControlParams, DisturbanceParams, SimParams, sim_params_for_boom
from tcpest.sim.simulate import run_simulation, simulate

POSE1 = np.radians([10, -10, -10, -10])
POSE2 = np.radians([60, -60, -45, 45])


@pytest.fixture(scope="module")
def boom():
    return load_boom(None)


def test_energy_constant_over_60s_without_damping_input_disturbance(boom):
    """Locked joints, no Rayleigh damping, no pumping: the production RK4 keeps the energy of a
    first-mode vibration to 1e-6 of its kinetic energy over 60 s."""
    p = SimParams(damping_ratio=0.0, disturbance=DisturbanceParams(amplitude=0.0))
    m = BoomModel(boom, p)
    q0 = m.static_state(POSE1)
    hs = m.hs
    _, V = linalg.eigh(m.stiffness_matrix(q0)[hs, hs], m.mass_matrix(q0)[hs, hs])
    qd0 = np.zeros(m.n_q)
    qd0[hs] = 0.05 * V[:, 0] / np.max(np.abs(V[:, 0]))
    out = run_simulation(boom, POSE1, 60.0, control="none", params=p, qd0=qd0, actuators="ideal")
    E = np.array([sum(m.energy(q, qd)) for q, qd in zip(out.q, out.qd)])
    T0 = m.energy(q0, qd0)[0]
    assert np.ptp(out.log.truth["true_y_tcp"]) > 0.1  # it vibrates
    assert np.max(np.abs(E - E[0])) < 1e-6 * T0


def test_rk4_matches_tight_reference(boom):
    """Fixed-step RK4 vs DOP853 at rtol 1e-10 (same sampled controller and force)."""
    p = replace(SimParams(), disturbance=DisturbanceParams(t_start=0.2))
    p_ref = replace(p, rtol=1e-10, atol=1e-10)
    for act in ("ideal", "compliant"):
        a = run_simulation(boom, POSE1, 2.0, control="damping+pd", params=p, actuators=act)
        b = run_simulation(boom, POSE1, 2.0, control="damping+pd", params=p_ref, actuators=act,
                           method="DOP853")
        ya, yb = a.log.truth["true_y_tcp"], b.log.truth["true_y_tcp"]
        assert np.ptp(yb) > 0.01
        assert np.max(np.abs(ya - yb)) < 1e-5
        assert a.log.meta.attrs["integrator"].startswith("rk4")


def _p2p(boom, mode, duration=30.0, window=15.0, actuators="compliant", phi=POSE1):
    out = run_simulation(boom, phi, duration, control=mode, actuators=actuators)
    y = out.log.truth["true_y_tcp"]
    return np.ptp(y[out.t >= duration - window])


def test_paper_pose1_amplitude_ordering(boom):
    """Fig. 4: damping reduces the TCP movement well below the uncontrolled one, damping+PD
    (ideal measurement) further (joints with the oil-column compliance: first mode 0.33 Hz)."""
    none, damping, pd = (_p2p(boom, m) for m in ("none", "damping", "damping+pd"))
    assert damping < 0.6 * none
    assert pd < 0.8 * damping


def _tustin_highpass(x, w, dt):
    """s / (s + w) by the bilinear transform, started at rest on x[0] (reference loop)."""
    k = 2.0 / dt
    y, x_prev, y_prev = np.empty(len(x)), x[0], 0.0
    for i, xi in enumerate(x):
        y_prev = (k * (xi - x_prev) - (w - k) * y_prev) / (k + w)
        x_prev, y[i] = xi, y_prev
    return y


def _tustin_pd(e, k_p, k_d, T_R, dt):
    """k_P + k_D s / (1 + s T_R) by the bilinear transform, started at rest (reference loop)."""
    k = 2.0 / dt
    d, e_prev, d_prev = np.empty(len(e)), e[0], 0.0
    for i, ei in enumerate(e):
        d_prev = (k_d * k * (ei - e_prev) - (1.0 - k * T_R) * d_prev) / (1.0 + k * T_R)
        e_prev, d[i] = ei, d_prev
    return k_p * e + d


def test_fig15_timeline(boom):
    """Commands follow eq. (19) from t_damping (recomputed from the logged strain gauges and
    joint angles) and the last joint adds the PD command of eq. (20)-(21) from t_pd, recomputed
    from the logged y_meas with independent Tustin filters and u_N = -sgn(dy_T/dphi_N) R_PD G_HP y."""
    c = ControlParams(t_damping=1.0, t_pd=2.0)
    p = replace(SimParams(), control=c)
    out = run_simulation(boom, POSE1, 3.0, control="fig15", params=p, actuators="ideal")
    log, u = out.log, out.u
    strain = np.column_stack([log.extra[f"strain{i}"] for i in range(1, 5)])
    phi = np.column_stack([log.extra[f"phi{i}"] for i in range(1, 5)])
    hp = highpass(c.omega_hp_strain, log.dt, 4)
    u19 = np.array([c.k1 * hp.step(s) for s in strain]) - c.k2 * (phi - POSE1)
    assert np.all(u[out.t < 1.0] == 0.0)
    on = (out.t >= 1.0) & (out.t < 2.0)
    np.testing.assert_allclose(u[on], u19[on], atol=1e-12)
    late = out.t >= 2.0
    np.testing.assert_allclose(u[late, :3], u19[late, :3], atol=1e-12)
    # eq. (20)-(21): the ideal measurement is the true height, filtered from t = 0
    y = log.extra["y_meas"]
    np.testing.assert_allclose(y, log.truth["true_y_tcp"], atol=0)
    e = _tustin_highpass(y, c.omega_hp, log.dt)
    sign = np.sign(np.cos(np.sum(POSE1)))  # dy_T/dphi_N = L_N cos(theta_N) (rigid, > 0 here)
    u_pd = -sign * _tustin_pd(e, c.k_p, c.k_d, c.T_R, log.dt)
    assert np.max(np.abs(u_pd[late])) > 1e-4  # the PD really acts
    np.testing.assert_allclose(log.extra["u4"][late] - u19[late, 3], u_pd[late], rtol=1e-9,
                               atol=1e-12)


def test_estimator_in_the_loop_is_the_batch_pipeline_on_the_logged_sensors(boom):
    """LoopEstimator("cf") in the loop: the heights the PD used are the batch cf pipeline run
    afterwards over the log's (noisy, biased) sensors, and close to the truth."""
    p = replace(sim_params_for_boom(boom), sensors=replace(SimParams().sensors, noise_f=0.02,
                                                          noise_omega=0.002, gyro_bias=0.005))
    out = run_simulation(boom, POSE1, 3.0, control="damping+pd", estimator=LoopEstimator("cf"),
                         actuators="ideal", params=p)
    y_meas, y = out.log.extra["y_meas"], out.log.truth["true_y_tcp"]
    # the loop is causal: it starts in the steady state of the first sample (start = "first"),
    # which the batch pipeline does too when asked to; the elastic kinematics of the loop
    # iterate sample by sample from the last sample's shape, the batch from the rigid pose:
    # the same fixed point to the solver's tolerance (1e-10 rad per iteration step, ~1e-12 rad
    # at the end, i.e. well below 1e-9 m at the TCP)
    assert boom.kinematics == "elastic"
    batch = get_pipeline("cf")(out.log, boom, CfParams(start="first"))
    np.testing.assert_allclose(y_meas, batch.y_tcp, rtol=0, atol=1e-9)
    assert np.max(np.abs(y_meas - y)) < 0.3
    assert out.log.meta.attrs["estimator"] == "cf"


class _Recorder:
    """A user's height estimator: records what the loop gives it and returns a known signal."""

    name = "recorder"

    def __init__(self):
        self.built, self.calls, self.returned = [], [], []

    def __call__(self, boom, fs):  # the factory
        self.built.append((boom, fs))
        return self.estimate

    def estimate(self, f_xi, f_zeta, omega, tcp_f_xi, tcp_f_zeta, tcp_omega):
        self.calls.append(np.concatenate([f_xi, f_zeta, omega, [tcp_f_xi, tcp_f_zeta, tcp_omega]]))
        k = len(self.calls) - 1
        y = 5.0 + 0.02 * math.sin(2 * math.pi * 0.7 * k / 100.0) + 1e-3 * k / 100.0
        self.returned.append(y)
        return y


def test_a_user_supplied_estimator_is_exactly_what_the_pd_uses(boom):
    """The simulator takes the height estimator from its caller: the factory is built once with
    (boom, fs), sees exactly the logged sensor samples, and its outputs are y_meas and the input
    of eq. (20)-(21) (recomputed with independent Tustin filters)."""
    rec = _Recorder()
    c = ControlParams()
    out = run_simulation(boom, POSE1, 2.0, control="damping+pd", estimator=rec, actuators="ideal",
                         params=replace(SimParams(), control=c))
    log = out.log
    assert rec.built == [(boom, 100.0)] and len(rec.calls) == log.n_samples
    seen = np.array(rec.calls)
    logged = np.column_stack([log.f_xi, log.f_zeta, log.omega, log.tcp_f_xi, log.tcp_f_zeta,
                              log.tcp_omega])
    np.testing.assert_array_equal(seen, logged)
    expected = np.array(rec.returned)
    np.testing.assert_array_equal(log.extra["y_meas"], expected)
    assert log.meta.attrs["estimator"] == "recorder"
    # the last joint's command = damping (19) + PD (20)-(21) of exactly those heights
    strain = np.column_stack([log.extra[f"strain{i}"] for i in range(1, 5)])
    phi = np.column_stack([log.extra[f"phi{i}"] for i in range(1, 5)])
    hp = highpass(c.omega_hp_strain, log.dt, 4)
    u19 = np.array([c.k1 * hp.step(s) for s in strain]) - c.k2 * (phi - POSE1)
    sign = np.sign(np.cos(np.sum(POSE1)))
    u_pd = -sign * _tustin_pd(_tustin_highpass(expected, c.omega_hp, log.dt), c.k_p, c.k_d,
                              c.T_R, log.dt)
    np.testing.assert_allclose(log.extra["u4"] - u19[:, 3], u_pd, rtol=1e-9, atol=1e-12)
    assert np.max(np.abs(u_pd)) > 1e-4


def test_an_estimator_name_instead_of_a_factory_is_a_usage_error(boom):
    from tcpest.errors import UsageError
    with pytest.raises(UsageError, match=r"LoopEstimator\('cf'\)"):
        run_simulation(boom, POSE1, 0.1, estimator="cf")
    with pytest.raises(UsageError, match="choose from"):
        LoopEstimator("ekf_rts")


def test_log_layout_and_meta(boom):
    log = simulate(boom, POSE1, 0.5, control="damping", seed=3, actuators="ideal",
                   attrs={"scenario": "paper-pose1"})
    assert log.meta.format == "sim" and log.meta.dt == 0.01 and log.n_samples == 51
    assert log.meta.attrs["scenario"] == "paper-pose1" and log.meta.attrs["seed"] == 3
    assert log.n_segments == 4 and log.has_tcp and log.has_truth
    for k in ("true_y_tcp", "true_x_tcp", "true_theta1", "true_theta4"):
        assert k in log.truth
    for k in ("phi1", "phi4", "strain1", "strain4", "u4", "F_d"):
        assert k in log.extra
    np.testing.assert_allclose(log.extra["phi2"], POSE1[1], atol=1e-3)  # held by eq. (19)


def test_other_segment_counts():
    for n in (3, 6):
        boom = boom_from_dict({"boom": {"base_height": 4.0, "segment_lengths": [32.0 / n] * n,
                                        "mass_per_length": list(np.linspace(295, 125, n)),
                                        "EI": list(np.geomspace(1.5e8, 1.5e7, n)),
                                        "tip_mass": 70.0, "support_x1": 1.5}})
        phi = np.radians([10.0] + [-10.0] * (n - 1))
        log = simulate(boom, phi, 1.0, control="damping+pd", actuators="ideal")
        assert log.n_segments == n and np.all(np.isfinite(log.f_xi))
        stiff = {"sim": {"joint_stiffness": [3e7 / (k + 1) for k in range(n)]}}
        boom_c = replace(boom, tables=stiff)
        log = simulate(boom_c, phi, 1.0, actuators="compliant", params=sim_params_for_boom(boom_c))
        assert np.all(np.isfinite(log.truth["true_y_tcp"]))


def test_actuator_registry_and_errors(boom):
    from tcpest.errors import ConfigError, UsageError
    assert set(ACTUATORS) == {"ideal", "compliant", "hydraulic"}
    p = replace(SimParams(), servo_tau=0.05)
    for name, cls in (("ideal", IdealServo), ("compliant", CompliantServo),
                      ("hydraulic", HydraulicActuators)):
        act = ACTUATORS[name](boom, p)  # plain factories (boom, SimParams) -> actuators
        assert type(act) is cls
    assert ACTUATORS["ideal"](boom, p).tau == 0.05
    with pytest.raises(UsageError):
        simulate(boom, POSE1, 0.1, actuators="magic")
    with pytest.raises(UsageError):
        simulate(boom, POSE1[:3], 0.1)
    with pytest.raises(UsageError):
        simulate(boom, POSE1, 0.1, control="pid")
    three = boom_from_dict({"boom": {"base_height": 4.0, "segment_lengths": [10.0, 10.0, 10.0],
                                     "mass_per_length": [200.0] * 3, "EI": [1e8] * 3}})
    with pytest.raises(ConfigError):  # no joint stiffness for a 3-joint boom
        simulate(three, np.radians([10, -10, -10]), 0.1, actuators="compliant")


def test_nonfinite_state_raises_simulation_error(boom):
    """One RK4 step per 10 ms sample is far outside RK4's stability bound for the highest
    mode: the state explodes, and the run stops with a one-line error instead of a NaN log."""
    from tcpest.sim.simulate import SimulationError
    p = replace(SimParams(), substeps=1)
    with pytest.raises(SimulationError, match=r"diverged at t = \d+\.\d+ s") as exc:
        run_simulation(boom, POSE1, 5.0, control="damping", params=p, actuators="ideal")
    assert "\n" not in str(exc.value)


def test_bad_params_and_duration_rejected(boom):
    from tcpest.errors import ConfigError, UsageError
    with pytest.raises(ConfigError, match="damping_ratio"):
        run_simulation(boom, POSE1, 1.0, params=SimParams(damping_ratio=-0.5))
    for d in (float("nan"), 0.0, -1.0, float("inf")):
        with pytest.raises(UsageError, match="duration"):
            run_simulation(boom, POSE1, d)


def _plausible(out, phi=POSE1):
    """Max joint deviation (deg) and max TCP distance from the start (m), from the log."""
    log = out.log
    dev = np.degrees(np.max(np.abs(np.column_stack(
        [log.extra[f"phi{i + 1}"] for i in range(len(phi))]) - phi)))
    x, y = log.truth["true_x_tcp"], log.truth["true_y_tcp"]
    return dev, np.max(np.hypot(x - x[0], y - y[0]))


@pytest.mark.parametrize("est", ["accel", "accel_lp"])
def test_accelerometer_height_in_the_loop_diverges_with_a_warning(boom, est):
    """Paper section 4.1: the PD loop on the accelerometer-only height is not possible. The run
    is kept (a legitimate result) but warned about and marked in the log."""
    with pytest.warns(RuntimeWarning, match="plausible range") as rec:
        out = run_simulation(boom, POSE1, 3.0, control="damping+pd", estimator=LoopEstimator(est))
    dev, dist = _plausible(out)
    assert dev > 30.0 or dist > 5.0  # it really left the range (independent of the driver)
    assert any("section 4.1" in str(w.message) for w in rec)
    meta = out.log.meta
    assert any("plausible range" in w for w in meta.warnings)
    rng = meta.attrs["out_of_range"]
    assert 0.0 < rng["t"] < 3.0 and rng["max_joint_deviation_deg"] == pytest.approx(
        max(dev, 0), rel=1e-9)


def test_observer_and_cf_in_the_loop_stay_bounded(boom):
    """Fig. 15: with the observer or the complementary filter measuring the height the closed
    loop is stable: over 20 s the TCP moves less than without control, and no warning."""
    import warnings
    none = _p2p(boom, "none", duration=20.0, window=10.0)
    for est in ("observer", "cf"):
        with warnings.catch_warnings():
            warnings.simplefilter("error", RuntimeWarning)
            out = run_simulation(boom, POSE1, 20.0, control="damping+pd",
                                 estimator=LoopEstimator(est))
        y = out.log.truth["true_y_tcp"]
        assert np.ptp(y[out.t >= 10.0]) < 0.6 * none
        dev, dist = _plausible(out)
        assert dev < 10.0 and dist < 1.0
        assert "out_of_range" not in out.log.meta.attrs and not out.log.meta.warnings
