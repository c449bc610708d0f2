"""EKF pipelines and the RTS smoother (tcpest.estimate.ekf, ekf_fast, ekf_reference, rts).

References used here: filterpy's own ExtendedKalmanFilter / KalmanFilter.rts_smoother, exact
rigid-boom sensor logs (tests/synth.py), chi-square statistics, the complementary filter's
analytic DC gain, and short simulator runs with truth.
"""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter
from filterpy.kalman import rts_smoother as filterpy_rts

from synth import rigid_boom_log, sine_motion
from tcpest.boom import Boom, load_boom
from tcpest.conventions import G
from tcpest.errors import ConfigError, EstimatorError
from tcpest.estimate import ekf, ekf_fast, rts
from tcpest.estimate.ekf_model import initial_state, make_inputs, make_model, process_noise
from tcpest.estimate.ekf_noise import filter_noise
from tcpest.estimate.ekf_params import EkfParams
from tcpest.estimate.ekf_reference import run_filter_filterpy
from tcpest.estimate.nis import nis_summary
from tcpest.estimate.pipelines import get_pipeline
from tcpest.estimate.static_noise import estimate_static_noise
from tcpest.log import Gap

REPO = Path(__file__).resolve().parents[2]
POSE1 = np.radians([10.0, -10.0, -10.0, -10.0])
BOOM = replace(load_boom(), kinematics="rigid")  # the synthetic logs here are of a rigid boom


def motion(t, theta0, parts):
    """theta0 + sum of sinusoids [(amp (N,), freq (N,)), ...] with exact derivatives."""
    th = np.tile(np.asarray(theta0, float), (t.size, 1))
    thd = np.zeros_like(th)
    thdd = np.zeros_like(th)
    for amp, freq in parts:
        a, b, c = sine_motion(t, 0 * np.asarray(theta0, float), amp, freq)
        th, thd, thdd = th + a, thd + b, thdd + c
    return th, thd, thdd


def noisy_log(seconds=30.0, seed=1, gyro_bias=(0.004, -0.003, 0.005, 0.002), tcp_bias=(0.01, 0.02),
              parts=None, noise_f=0.02, noise_omega=0.002, boom=BOOM, theta0=POSE1):
    t = np.arange(0.0, seconds, 0.01)
    N = boom.n_segments
    parts = parts or [(np.full(N, 0.01), np.linspace(0.02, 0.05, N)),
                      (np.full(N, 0.002), np.full(N, 0.3))]
    th, thd, thdd = motion(t, theta0, parts)
    return rigid_boom_log(boom, t, th, thd, thdd, gyro_bias=np.asarray(gyro_bias)[:N],
                          tcp_accel_bias=tcp_bias, noise_f=noise_f, noise_omega=noise_omega, seed=seed)


def with_nans(log):
    """Copy of a log with missing samples in accelerometers, gyros and the TCP IMU."""
    cols = {k: v.copy() for k, v in log.columns().items()}
    cols["imu2_f_xi"][[5, 40, 41]] = np.nan
    cols["imu1_f_zeta"][[40, 300]] = np.nan
    cols["imu3_omega"][[10, 11, 200]] = np.nan
    cols["imu4_omega"][[0, 350]] = np.nan
    cols["tcp_f_zeta"][[7, 8, 9, 250]] = np.nan
    cols["tcp_f_xi"][[120]] = np.nan
    return type(log).from_columns(cols, log.meta)


def rms(e):
    return float(np.sqrt(np.mean(np.square(e))))


# -- the fast implementations equal the filterpy reference -------------------------------------


def _segment_filter(log, noise, i):
    """Model, inputs and prior of the attitude EKF of segment i (0-based)."""
    nz = noise.segment(i)
    model = make_model(nz, BOOM.segment_lengths[i:i + 1], 0.0, height=False)
    inp = make_inputs(nz, log.f_xi[:, i:i + 1], log.f_zeta[:, i:i + 1], log.omega[:, i:i + 1])
    return model, inp, *initial_state(model, nz, inp)


def _boom_filter(log, noise):
    model = make_model(noise, BOOM.segment_lengths, BOOM.base_height, height=True)
    inp = make_inputs(noise, log.f_xi, log.f_zeta, log.omega, log.tcp_f_xi, log.tcp_f_zeta)
    return model, inp, *initial_state(model, noise, inp)


def test_attitude_fast_equals_filterpy_per_segment():
    log = with_nans(noisy_log(6.0))
    noise = filter_noise(EkfParams(), log.dt, log.n_segments)
    for i in range(log.n_segments):
        args = _segment_filter(log, noise, i)
        ref = run_filter_filterpy(*args)
        fast = ekf_fast.run_filter(*args)
        assert not np.allclose(args[1].r_along, args[1].r_accel)  # R is anisotropic here
        for key in ("x", "var", "nis", "dof", "nis_g"):
            np.testing.assert_allclose(fast[key], ref[key], rtol=0, atol=1e-9,
                                       err_msg=f"{key} seg {i}")
        assert np.isnan(ref["nis"]).sum() == np.isnan(fast["nis"]).sum() > 0 or i in (2, 3)


def test_attitude_pipeline_fast_equals_filterpy():
    log = noisy_log(12.0)
    a = ekf.run_ekf_attitude(log, BOOM, {"implementation": "fast"})
    b = ekf.run_ekf_attitude(log, BOOM, {"implementation": "filterpy"})
    np.testing.assert_allclose(a.theta, b.theta, atol=1e-9)
    np.testing.assert_allclose(a.y_tcp, b.y_tcp, atol=1e-9)
    for key in a.channels:
        np.testing.assert_allclose(a.channels[key], b.channels[key], atol=1e-9, err_msg=key)
    for key in ("nis", "nis_along_gravity"):
        assert a.info[key]["mean"] == pytest.approx(b.info[key]["mean"], abs=1e-9)


@pytest.mark.parametrize("coupled", [False, True])
def test_boom_fast_equals_filterpy(coupled):
    log = with_nans(noisy_log(4.0))
    noise = filter_noise(EkfParams(coupled=coupled), log.dt, log.n_segments)
    args = _boom_filter(log, noise)
    ref = run_filter_filterpy(*args, store=True)
    fast = ekf_fast.run_filter(*args)
    for key in ("x", "var", "nis", "dof", "nis_g"):
        np.testing.assert_allclose(fast[key], ref[key], rtol=0, atol=1e-9, err_msg=key)
    # the compiled re-run keeps what filterpy stored: posteriors, predictions, Jacobians
    tape = ekf_fast.full_tape(*args)
    for key in ("x", "P", "x_prior", "P_prior", "F"):
        np.testing.assert_allclose(tape[key], ref[key], rtol=0, atol=1e-9, err_msg=key)
    # the checkpointed smoother equals the backward pass over filterpy's stored covariances
    xs_ref, vs_ref = rts.smooth_full(ref["x"], ref["P"], ref["x_prior"], ref["P_prior"], ref["F"])
    smooth = rts.rts_smooth(*args)
    np.testing.assert_allclose(smooth["x"], xs_ref, atol=1e-9)
    np.testing.assert_allclose(smooth["var"], vs_ref, atol=1e-9)


def test_boom_pipelines_fast_equal_filterpy():
    log = noisy_log(5.0)
    for fn in (ekf.run_ekf, ekf.run_ekf_rts):
        a = fn(log, BOOM, {"implementation": "fast"})
        b = fn(log, BOOM, {"implementation": "filterpy"})
        np.testing.assert_allclose(a.theta, b.theta, atol=1e-9)
        np.testing.assert_allclose(a.y_tcp, b.y_tcp, atol=1e-9)
        for key in a.channels:
            np.testing.assert_allclose(a.channels[key], b.channels[key], atol=1e-9, err_msg=key)
        for key in ("nis", "nis_along_gravity"):
            assert a.info[key]["mean"] == pytest.approx(b.info[key]["mean"], abs=1e-9)


# -- the RTS backward pass against filterpy's smoother ----------------------------------------


def test_rts_equals_filterpy_on_a_linear_system():
    rng = np.random.default_rng(4)
    d, m, n = 4, 2, 300
    kf = KalmanFilter(dim_x=d, dim_z=m)
    Fs = [np.eye(d) + 0.05 * rng.standard_normal((d, d)) for _ in range(n)]
    Q = 0.01 * np.eye(d)
    kf.H = rng.standard_normal((m, d))
    kf.R = 0.1 * np.eye(m)
    kf.x = np.zeros((d, 1))
    kf.P = np.eye(d)
    zs = [rng.standard_normal((m, 1)) for _ in range(n)]
    mu, cov, mu_p, cov_p = kf.batch_filter(zs, Fs=Fs, Qs=[Q] * n)
    xs_ref, Ps_ref, _, _ = kf.rts_smoother(mu, cov, Fs=Fs, Qs=[Q] * n)  # Fs[k+1]: k -> k+1
    xs, vs = rts.smooth_full(mu[:, :, 0], cov, mu_p[:, :, 0], cov_p, np.array(Fs[1:] + Fs[:1]))
    np.testing.assert_allclose(xs, xs_ref[:, :, 0], atol=1e-10)
    np.testing.assert_allclose(vs, np.diagonal(Ps_ref, axis1=1, axis2=2), atol=1e-10)


@pytest.mark.parametrize("coupled", [False, True])
def test_rts_equals_filterpy_on_the_linearised_ekf(coupled):
    """filterpy's smoother is for x_k+1 = F_k x_k; the EKF's prediction f(x, u) is affine in
    the linearisation, so shift by s_k+1 = F_k s_k + (x_k+1|k - F_k x_k) and compare."""
    log = noisy_log(8.0, seed=3)
    N = log.n_segments
    noise = filter_noise(EkfParams(coupled=coupled), log.dt, N)
    args = _boom_filter(log, noise)
    out = ekf_fast.full_tape(*args)
    n = log.n_samples
    Fs = list(out["F"])
    s = np.zeros_like(out["x"])
    for k in range(n - 1):
        s[k + 1] = Fs[k] @ s[k] + out["x_prior"][k + 1] - Fs[k] @ out["x"][k]
    Q = process_noise(noise, N, True)
    xs_ref, Ps_ref, _, _ = filterpy_rts(out["x"] - s, out["P"].copy(), Fs, [Q] * n)
    smooth = rts.rts_smooth(*args)
    np.testing.assert_allclose(smooth["x"], xs_ref + s, atol=1e-9)
    np.testing.assert_allclose(smooth["var"], np.diagonal(Ps_ref, axis1=1, axis2=2), atol=1e-12)
    # and the backward pass over the stored covariances gives the same
    P_prior = np.array([out["P"][0]] + [Fs[k] @ out["P"][k] @ Fs[k].T + Q for k in range(n - 1)])
    xs2, _ = rts.smooth_full(out["x"], out["P"], out["x_prior"], P_prior, np.array(Fs))
    np.testing.assert_allclose(xs2, smooth["x"], atol=1e-9)


# -- physics --------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["ekf_attitude", "ekf", "ekf_rts"])
@pytest.mark.parametrize("lengths", [(9.0, 8.0, 8.0, 7.5), (10.0, 9.0, 8.0), (8.0, 7.0, 7.0, 6.0, 5.0)])
def test_static_pose_noise_free_is_exact(name, lengths):
    boom = Boom(base_height=3.0, segment_lengths=lengths)
    N = len(lengths)
    t = np.arange(0.0, 5.0, 0.01)
    th = np.tile(np.radians(np.linspace(25, -20, N)), (t.size, 1))
    log = rigid_boom_log(boom, t, th, 0 * th, 0 * th)
    res = get_pipeline(name)(log, boom)
    np.testing.assert_allclose(res.theta, th, atol=1e-12)
    np.testing.assert_allclose(res.y_tcp, log.truth["true_y_tcp"], atol=1e-9)
    np.testing.assert_allclose(res.x_tcp, log.truth["true_x_tcp"], atol=1e-9)
    assert res.theta.shape == (t.size, N)
    assert np.all(np.isfinite(res.channels["sigma_y_tcp"]))
    assert res.info["nis"]["mean"] < 1e-12  # noise-free: all innovations vanish


def test_attitude_recovers_gyro_biases():
    bias = np.array([0.006, -0.004, 0.003, -0.008])
    log = noisy_log(90.0, gyro_bias=bias, seed=5)
    res = ekf.run_ekf_attitude(log, BOOM)
    est = np.array(res.info["final_gyro_bias"])
    np.testing.assert_allclose(est, bias, atol=3e-4)
    th_err = res.theta[-1000:] - log.true_theta()[-1000:]
    assert np.all(np.abs(th_err).max(axis=0) < 2e-3)


def _vertical_bias(log, b_xi, b_zeta):
    th = log.truth["true_theta4"]
    return float(np.mean(b_xi * np.sin(th) + b_zeta * np.cos(th)))


def test_ekf_recovers_tcp_accel_bias_and_beats_cf():
    b = (0.01, 0.02)
    log = noisy_log(120.0, tcp_bias=b, seed=2)
    b_vert = _vertical_bias(log, *b)
    res = ekf.run_ekf(log, BOOM)
    assert abs(res.channels["tcp_accel_bias"][-1] - b_vert) < 2e-3
    assert abs(res.info["final_tcp_accel_bias"] - b_vert) < 2e-3
    cf = get_pipeline("cf")(log, BOOM)
    w = log.t > 40.0
    y = log.truth["true_y_tcp"]
    e_cf = cf.y_tcp[w] - y[w]
    e_ekf = res.y_tcp[w] - y[w]
    # premise: cf's accelerometer path has the DC gain 1/(w_a w_cf) = 10 s^2
    assert abs(np.mean(e_cf) - 10.0 * b_vert) < 0.3 * 10.0 * abs(b_vert)
    assert rms(e_ekf) < 0.2 * rms(e_cf)
    assert abs(np.mean(e_ekf)) < 0.01
    smooth = ekf.run_ekf_rts(log, BOOM)
    assert rms(smooth.y_tcp[w] - y[w]) <= rms(e_ekf)


def _phasor(x, t, f):
    x = x - x.mean()
    return 2 * np.mean(x * np.exp(-2j * np.pi * f * t))


def test_ekf_takes_fast_motion_from_the_tcp_accelerometer():
    """0.3 Hz boom motion: the mid-segment accelerometers see translational accelerations that
    leak into theta and y_kin; the TCP accelerometer path of ``ekf`` removes most of it."""
    parts = [(np.array([0.002, 0.003, 0.004, 0.005]), np.full(4, 0.3))]
    log = noisy_log(100.0, parts=parts, noise_f=0.0, noise_omega=0.0, gyro_bias=np.zeros(4),
                    tcp_bias=(0.0, 0.0))
    w = log.t > 40.0
    t = log.t[w]
    Y = _phasor(log.truth["true_y_tcp"][w], t, 0.3)
    res = ekf.run_ekf(log, BOOM)
    err_kin = abs(_phasor(res.channels["y_kin"][w], t, 0.3) - Y)
    err_ekf = abs(_phasor(res.y_tcp[w], t, 0.3) - Y)
    assert err_kin > 5e-4 * abs(Y)  # the disturbance is there
    assert err_ekf < 0.7 * err_kin


def test_first_order_hold_has_no_half_sample_lag():
    """The Euler rule theta += T omega_k lags by T/2 (0.94 % phase at 0.3 Hz, 100 Hz); with the
    first-order hold the smoother (no causal lag of its own) is phase-exact."""
    parts = [(np.full(4, 0.005), np.full(4, 0.3))]
    log = noisy_log(60.0, parts=parts, noise_f=0.0, noise_omega=0.0, gyro_bias=np.zeros(4),
                    tcp_bias=(0.0, 0.0))
    w = log.t > 20.0
    th = log.true_theta()[w, 3]
    res = ekf.run_ekf_rts(log, BOOM)
    rel = _phasor(res.theta[w, 3], log.t[w], 0.3) / _phasor(th, log.t[w], 0.3) - 1
    assert abs(rel.imag) < 1e-3
    euler = th[0] + np.concatenate([[0.0], np.cumsum(log.omega[w, 3][:-1]) * log.dt])
    rel_e = _phasor(euler, log.t[w], 0.3) / _phasor(th, log.t[w], 0.3) - 1
    assert abs(rel_e.imag + np.pi * 0.3 * log.dt) < 5e-4  # -omega T / 2: the lag we avoid


def _pumping_rigid_log():
    """A rigid boom whose joints swing 0.02 rad at 0.3 Hz for 60 s (noise, gyro bias)."""
    t = np.arange(0, 60, 0.01)
    th, thd, thdd = sine_motion(t, [0.6, 0.2, -0.2, -0.4], [0.02] * 4, [0.3] * 4)
    return rigid_boom_log(BOOM, t, th, thd, thdd, gyro_bias=0.01, noise_f=0.02,
                          noise_omega=0.002, seed=2)


@pytest.mark.parametrize("name", ["ekf_attitude", "ekf", "ekf_rts"])
def test_mean_inclination_of_a_pumping_boom_is_not_biased(name):
    """Joints swinging 0.02 rad at 0.3 Hz: the mid-segment IMUs' centripetal acceleration
    shifts the mean of theta_a = atan2(f_xi, f_zeta) by up to 3.0 mrad, while the EKF's
    linearised 2-axis row sees the horizontal translational acceleration, whose mean over
    whole periods is 0: its mean inclination is within 1 mrad of the truth. The adaptive
    inflation of R by ||f| - g| weights the samples by the motion's phase and moved the mean by
    up to 3.7 mrad (6 cm of y_T); it is off by default."""
    log = _pumping_rigid_log()
    th = log.true_theta()
    w = log.t >= 30.0  # 9 periods
    theta_a = np.arctan2(log.f_xi, log.f_zeta)
    assert np.max(np.abs(np.mean(theta_a[w] - th[w], axis=0))) > 2.5e-3  # the disturbance
    for params, ok in (({}, True), ({"adaptive_gain": 1.0}, False)):
        res = get_pipeline(name)(log, BOOM, params)
        worst = np.max(np.abs(np.mean(res.theta[w] - th[w], axis=0)))
        assert (worst < 1e-3) == ok, (params, worst)


@pytest.mark.parametrize("name", ["ekf_attitude", "ekf", "ekf_rts"])
def test_the_variance_along_gravity_changes_the_nis_only(name):
    """The rows' component along gravity carries no information on theta: its variance
    (along_gravity_window; 0 = isotropic R) leaves every estimate and sigma unchanged and sets
    the NIS share of that component, which the pumping's vertical translational acceleration
    lifts far above its dof with the isotropic R."""
    log = _pumping_rigid_log()
    runs = {w: get_pipeline(name)(log, BOOM, {"along_gravity_window": w}) for w in (0.0, 3.0, 10.0)}
    base = runs[10.0]
    for w, res in runs.items():
        np.testing.assert_array_equal(res.theta, base.theta, err_msg=str(w))
        np.testing.assert_array_equal(res.y_tcp, base.y_tcp, err_msg=str(w))
        for key in base.channels:
            if key != "nis":
                np.testing.assert_array_equal(res.channels[key], base.channels[key], err_msg=key)
    along = {w: r.info["nis_along_gravity"] for w, r in runs.items()}
    assert along[10.0]["expected_mean"] == 4
    assert along[0.0]["mean"] > 3 * 4  # isotropic: the vertical acceleration's share
    for w in (3.0, 10.0):
        assert 0.9 < along[w]["mean"] / 4 < 1.15, (w, along[w])
        drop = runs[0.0].info["nis"]["mean"] - runs[w].info["nis"]["mean"]
        assert drop > 0.7 * along[0.0]["mean"]  # the excess was the along-gravity share


# -- consistency: 3-sigma bounds and NIS ------------------------------------------------------


def test_nis_summary_matches_chi_square():
    rng = np.random.default_rng(0)
    x = rng.chisquare(3, 200_000)
    s = nis_summary(x, 3)
    assert abs(s["mean"] - 3) < 0.03
    assert abs(s["fraction_inside_95"] - 0.95) < 0.005
    assert s["mean_bounds_95"][0] < s["mean"] < s["mean_bounds_95"][1]


MATCHED = {"accel_noise_density": 0.002, "gyro_noise_density": 2e-4, "trans_accel_std": 0.0,
           "adaptive_gain": 0.0, "accel_bias_std": 0.0, "kin_model_std": 0.0}


def _inside(err, sigma):
    return float(np.mean(np.abs(err) <= 3 * sigma))


@pytest.mark.parametrize("name", ["ekf_attitude", "ekf", "ekf_rts"])
def test_consistent_when_the_noise_model_is_right(name):
    """Rigid boom, slow motion (translational accelerations < 2.5 mm/s^2, 1/8 of the noise),
    sensor noise as the filter assumes: errors inside 3 sigma >= 99 % of the time, NIS as the
    chi-square law says (the kinematic row of ``ekf`` has R_kin set by the crossover, not by a
    noise figure: its share is between 0 and 1)."""
    parts = [(np.full(4, 0.02), np.array([0.005, 0.0075, 0.01, 0.0125]))]
    log = noisy_log(80.0, parts=parts, seed=7)
    res = get_pipeline(name)(log, BOOM, MATCHED)
    w = log.t > 10.0
    th = log.true_theta()
    for i in range(4):
        assert _inside(res.theta[w, i] - th[w, i], res.channels[f"sigma_theta{i + 1}"][w]) >= 0.99
    assert _inside(res.y_tcp[w] - log.truth["true_y_tcp"][w], res.channels["sigma_y_tcp"][w]) >= 0.99
    nis = res.info["nis"]
    if name == "ekf_attitude":
        assert abs(nis["mean"] / nis["expected_mean"] - 1) < 0.05
        assert nis["fraction_inside_95"] > 0.93
        for seg in res.info["nis_per_segment"].values():
            assert seg["mean_bounds_95"][0] < seg["mean"] < seg["mean_bounds_95"][1]
    else:
        assert 0.95 * 8 < nis["mean"] < 9.0


def _sim_log(pose, seconds, seed):
    from tcpest.sim.params import REALISTIC_SENSORS
    from tcpest.sim.scenarios import get_scenario
    from tcpest.sim.simulate import sim_params_for_boom, simulate

    params = replace(sim_params_for_boom(BOOM), sensors=REALISTIC_SENSORS)
    return simulate(BOOM, get_scenario(pose, 4).phi, seconds, control="damping", params=params,
                    seed=seed)


@pytest.fixture(scope="module")
def sim_log():
    return _sim_log("paper-pose1", 40.0, 3)


def test_three_sigma_on_a_simulated_flexible_boom(sim_log):
    """Realistic sensors (noise, gyro / accelerometer / TCP biases) on the flexible model: the
    reported sigmas (filter covariance + unobservable accelerometer offset + rigid-body model
    error) bound the errors nearly always."""
    w = sim_log.t > 15.0
    y = sim_log.truth["true_y_tcp"]
    th = sim_log.true_theta()
    for name in ("ekf_attitude", "ekf", "ekf_rts"):
        res = get_pipeline(name)(sim_log, BOOM)
        assert _inside(res.y_tcp[w] - y[w], res.channels["sigma_y_tcp"][w]) >= 0.95, name
        for i in range(4):
            assert _inside(res.theta[w, i] - th[w, i], res.channels[f"sigma_theta{i + 1}"][w]) >= 0.95


def test_nis_near_its_dof_on_the_sample_and_field_logs():
    """The pumping logs (simulated flexible boom, and the walkthrough's field recording): the
    rows' components along gravity, normalised by their running mean square, have NIS about 1
    per segment (with the isotropic R they had 3.3-4.2, which put the NIS at 1.8-2.7 times its
    dof); the whole NIS is then between 0.6 and 1.2 times its dof (below 1 where the default
    trans_accel_std is larger than the horizontal translational accelerations, docs/kalman.md)."""
    import warnings

    from tcpest.io import read_log
    field = REPO / "sample_logs" / "field"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        boom = load_boom(field / "boom.toml")
        logs = [(name, log, load_boom()) for name, log in _sample_logs()]
        logs.append(("field pump", read_log(field / "pump", boom), boom))
    for label, log, boom in logs:
        for name in ("ekf_attitude", "ekf", "ekf_rts"):
            res = get_pipeline(name)(log, boom)
            nis, along = res.info["nis"], res.info["nis_along_gravity"]
            assert 0.95 < along["mean"] / along["expected_mean"] < 1.1, (label, name, along)
            assert 0.6 < nis["mean"] / nis["expected_mean"] < 1.2, (label, name, nis)


# -- ekf_rts at least as accurate as ekf -------------------------------------------------------


def _sample_logs():
    paths = sorted((REPO / "sample_logs").glob("*.csv"))
    assert paths, "sample_logs/*.csv are part of the repository"
    from tcpest.io import read_log

    return [(p.name, read_log(p)) for p in paths]


def test_rts_at_least_as_accurate_as_ekf(sim_log):
    """ekf_rts is at least as accurate as the EKF it smooths (the joint EKF, ``coupled = true``),
    and on every sample log as the default ``ekf`` (Schmidt blocks). Rigid synthetic logs: rms
    error of y_T and theta against the smoothed filter.
    Simulated flexible logs: the error about its mean (std), and for every sample log also the
    rms. (The rms of a flexible log is dominated by a constant offset no EKF observes: segment
    accelerometer offsets b/g and the rigid-body model error, up to ~0.1 m, which the smoother
    can shift by a few mm either way; on the 40 s simulation in this test it does, by 0.8 mm.
    There the Schmidt blocks' error std, 3.1 mm, is below the smoother's 3.5 mm: the smoother
    is the optimal one of the joint EKF's white-noise model, which the coloured translational
    accelerations of the flexible boom violate, docs/kalman.md.)"""
    synthetic = [("synthetic-1", noisy_log(60.0, seed=11)), ("synthetic-2", noisy_log(60.0, seed=12))]
    sims = [("sim-pose1", sim_log)] + _sample_logs()
    for kind, logs in (("rigid", synthetic), ("flexible", sims)):
        for label, log in logs:
            assert log.has_truth, label
            w = log.t > 20.0
            y = log.truth["true_y_tcp"]
            th = log.true_theta()
            smooth = ekf.run_ekf_rts(log, BOOM)
            for filt in (ekf.run_ekf(log, BOOM, {"coupled": True}), ekf.run_ekf(log, BOOM)):
                joint = filt.info["update"] == "joint EKF update"
                if kind == "rigid" and joint:
                    assert rms(smooth.y_tcp[w] - y[w]) <= rms(filt.y_tcp[w] - y[w]), label
                    assert rms(smooth.theta[w] - th[w]) <= rms(filt.theta[w] - th[w]), label
                if joint or label != "sim-pose1":
                    assert np.std(smooth.y_tcp[w] - y[w]) <= np.std(filt.y_tcp[w] - y[w]), label
                if label.endswith(".csv"):  # the sample logs: also the plain rms error
                    assert rms(smooth.y_tcp[w] - y[w]) <= rms(filt.y_tcp[w] - y[w]), label


# -- static-stretch noise estimation ----------------------------------------------------------


def _static_then_moving(seconds=40.0):
    t = np.arange(0.0, seconds, 0.01)
    th, thd, thdd = motion(t, POSE1, [(np.full(4, 0.03), np.full(4, 0.1))])
    r = np.clip((t - 15.0) / 5.0, 0, 1)  # still for 15 s, then a smooth start of the motion
    inside = (t > 15) & (t < 20)
    smooth = (r * r * (3 - 2 * r))[:, None]
    dsm = np.where(inside, 6 * r * (1 - r) / 5.0, 0.0)[:, None]
    ddsm = np.where(inside, (6 - 12 * r) / 25.0, 0.0)[:, None]
    dev = th - POSE1
    th2 = POSE1 + smooth * dev
    thd2 = dsm * dev + smooth * thd
    thdd2 = ddsm * dev + 2 * dsm * thd + smooth * thdd
    return rigid_boom_log(BOOM, t, th2, thd2, thdd2, gyro_bias=0.003, noise_f=0.02,
                          noise_omega=0.002, seed=9)


def test_static_noise_detected_and_estimated():
    log = _static_then_moving()
    est = estimate_static_noise(log, window=5.0)
    assert est["detected"] and est["static"]
    assert est["window_s"][1] <= 15.0
    np.testing.assert_allclose(est["gyro_std"], 0.002, rtol=0.1)
    np.testing.assert_allclose(est["accel_std"], 0.02, rtol=0.1)
    np.testing.assert_allclose(est["tcp_accel_std"], 0.02, rtol=0.1)
    np.testing.assert_allclose(est["gyro_mean"], 0.003, atol=3 * 0.002 / np.sqrt(500))
    np.testing.assert_allclose(est["gyro_noise_density"], np.array(est["gyro_std"]) * 0.1)
    res = ekf.run_ekf_attitude(log, BOOM, {"static_noise": "auto"})
    assert res.info["noise_source"] == "static stretch of the log"
    assert res.info["static_noise_estimate"]["window_s"] == est["window_s"]
    np.testing.assert_allclose(res.info["noise_used"]["gyro_noise_density"], est["gyro_noise_density"])


def test_static_noise_of_a_pumping_log_is_not_called_static():
    """sample_logs/pose1.csv pumps from t = 0: even its quietest window moves, so the estimate
    must say so (and the runner passes the warning on, as a note and on stderr)."""
    from tcpest.io import read_log
    from tcpest.runner import run_pipelines
    log = read_log(REPO / "sample_logs" / "pose1.csv")
    est = estimate_static_noise(log, window=5.0)
    assert est["detected"] and not est["static"] and "still moves" in est["warning"]
    short = log.slice(slice(0, 3001))
    with pytest.warns(UserWarning, match="still moves"):
        run = run_pipelines(short, BOOM, ["ekf_attitude"], {"ekf_attitude": {"static_noise": "auto"}},
                            warmup=5.0)
    assert any("noise estimated from" in n for n in run.notes)
    assert any("still moves" in n for n in run.notes)


def test_static_noise_from_a_time_range_and_bad_ranges():
    log = _static_then_moving()
    est = estimate_static_noise(log, time_range=(2.0, 12.0))
    assert not est["detected"] and est["samples"] == 1001
    np.testing.assert_allclose(est["accel_std"], 0.02, rtol=0.1)
    moving = estimate_static_noise(log, time_range=(25.0, 35.0))
    assert np.all(np.array(moving["accel_std"]) > np.array(est["accel_std"]))
    res = ekf.run_ekf(log, BOOM, {"static_noise": [2.0, 12.0]})
    assert res.info["static_noise_estimate"]["window_s"] == [2.0, 12.0]
    with pytest.raises(ConfigError, match="static_noise"):
        ekf.run_ekf(log, BOOM, {"static_noise": [100.0, 200.0]})
    log.meta.gaps.append(Gap(index=800, t_before=7.99, t_after=8.0))
    with pytest.raises(ConfigError, match="gap"):
        estimate_static_noise(log, time_range=(2.0, 12.0))


# -- gaps, inputs, parameters, registry ---------------------------------------------------------


def test_gaps_start_each_piece_afresh():
    log = noisy_log(10.0)
    log.meta.gaps.append(Gap(index=400, t_before=3.99, t_after=4.0))
    for fn in (ekf.run_ekf_attitude, ekf.run_ekf, ekf.run_ekf_rts):
        whole = fn(log, BOOM)
        parts = [fn(log.slice(sl), BOOM) for sl in log.pieces()]
        np.testing.assert_array_equal(whole.y_tcp, np.concatenate([p.y_tcp for p in parts]))
        np.testing.assert_array_equal(whole.theta, np.concatenate([p.theta for p in parts]))
        assert whole.info["pieces"] == 2
        assert whole.info["nis"]["samples"] == log.n_samples


def test_missing_samples_are_bridged():
    log = with_nans(noisy_log(6.0))
    for fn in (ekf.run_ekf_attitude, ekf.run_ekf, ekf.run_ekf_rts):
        res = fn(log, BOOM)
        assert np.all(np.isfinite(res.y_tcp)) and np.all(np.isfinite(res.theta))


def test_errors_are_clear():
    log = noisy_log(2.0)
    with pytest.raises(ConfigError, match="unknown key"):
        ekf.run_ekf(log, BOOM, {"kin_std": 1.0})
    with pytest.raises(ConfigError, match="implementation"):
        ekf.run_ekf(log, BOOM, {"implementation": "numba"})
    with pytest.raises(ConfigError, match="gyro_noise_density"):
        ekf.run_ekf_attitude(log, BOOM, {"gyro_noise_density": [1e-4, 1e-4]})
    with pytest.raises(ConfigError, match="segments"):
        ekf.run_ekf(log, Boom(base_height=3.0, segment_lengths=(9.0, 8.0)))
    with pytest.raises(ConfigError, match=r"\[ekf_rts\] must be a table"):
        ekf.run_ekf_rts(log, BOOM, 5)  # neither a table nor EkfParams: one line, no TypeError
    cols = {k: v for k, v in log.columns().items() if not k.startswith("tcp_")}
    no_tcp = type(log).from_columns(cols, log.meta)
    for fn in (ekf.run_ekf, ekf.run_ekf_rts):
        with pytest.raises(EstimatorError, match="TCP accelerometer") as exc:
            fn(no_tcp, BOOM)
        assert exc.value.missing_input
    assert ekf.run_ekf_attitude(no_tcp, BOOM).theta.shape == (no_tcp.n_samples, 4)


def test_registry_names_these_functions():
    assert get_pipeline("ekf_attitude") is ekf.run_ekf_attitude
    assert get_pipeline("ekf") is ekf.run_ekf
    assert get_pipeline("ekf_rts") is ekf.run_ekf_rts


def test_info_is_json_serialisable_and_complete():
    import json

    log = noisy_log(5.0)
    for fn in (ekf.run_ekf_attitude, ekf.run_ekf, ekf.run_ekf_rts):
        res = fn(log, BOOM)
        text = json.dumps(res.info)
        assert "nis" in res.info and "parameters" in res.info and "noise_used" in res.info
        assert json.loads(text)["parameters"]["height_crossover"] == 0.5
    res = ekf.run_ekf(log, BOOM)
    assert abs(res.info["height_crossover_rad_s"] - 0.5) < 1e-12
    assert {"bias1", "sigma_y_tcp", "tcp_accel_bias", "nis", "y_kin"} <= set(res.channels)


def test_calibration_improves_the_kalman_filters_on_the_field_walkthrough(tmp_path):
    """The README walkthrough, pumping log against its reference: with the calibrated boom
    file every EKF's mean error after the warm-up is within 1 cm of accel_lp's and its rmse
    below the nominal boom file's. (With the adaptive inflation of R the EKFs carried an offset
    of their own, +1.8 cm against accel_lp, which the nominal file's -3.8 cm hid: calibration
    then raised ekf's rmse from 2.06 to 2.18 cm.)"""
    import warnings

    from test_start import _field_file
    from tcpest.io import read_log
    from tcpest.io.reference import read_reference
    from tcpest.runner import run_pipelines
    from tcpest.workflows.calibrate import calibrate
    d = REPO / "sample_logs" / "field"
    cal = tmp_path / "field-boom.toml"
    names = ["accel_lp", "ekf_attitude", "ekf", "ekf_rts"]
    stats = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        calibrate([d / "still.mcap"], [_field_file(d, "still")], d / "boom.toml", cal)
        for label, path in (("nominal", d / "boom.toml"), ("calibrated", cal)):
            boom = load_boom(path)
            run = run_pipelines(read_log(d / "pump", boom), boom, names,
                                reference=read_reference(_field_file(d, "pump"), boom))
            stats[label] = {p: run.metrics["pipelines"][p]["y_tcp"] for p in names}
    cal_stats, nom = stats["calibrated"], stats["nominal"]
    for p in names[1:]:
        assert abs(cal_stats[p]["bias"] - cal_stats["accel_lp"]["bias"]) < 0.01, p
        assert cal_stats[p]["rmse"] < nom[p]["rmse"], p


def test_the_effective_sample_count_of_correlated_innovations():
    """An AR(1) series x_k = a x_{k-1} + e_k has the integrated autocorrelation time
    (1 + a) / (1 - a): its mean is worth n (1 - a) / (1 + a) independent samples; white noise
    is worth n. The correlated band of a run's mean NIS is wider by about sqrt(n / n_eff)."""
    from scipy.signal import lfilter

    from tcpest.estimate.nis import effective_samples, nis_summary
    rng = np.random.default_rng(3)
    n = 200_000
    assert effective_samples(rng.standard_normal(n)) == pytest.approx(n, rel=0.05)
    for a in (0.5, 0.9, 0.98):
        x = lfilter([1.0], [1.0, -a], rng.standard_normal(n))
        assert effective_samples(x) == pytest.approx(n * (1 - a) / (1 + a), rel=0.15), a
    chi = rng.chisquare(2, n)
    nis = 2.0 * lfilter([1.0 - 0.9], [1.0, -0.9], chi) / 2.0  # mean 2, correlated
    s = nis_summary(nis, 2)
    wide = np.diff(s["mean_bounds_95_correlated"])[0] / np.diff(s["mean_bounds_95"])[0]
    assert wide == pytest.approx(np.sqrt(n / s["effective_samples"]), rel=0.05)
    assert s["mean_bounds_95_correlated"][0] < s["mean"] < s["mean_bounds_95_correlated"][1]
