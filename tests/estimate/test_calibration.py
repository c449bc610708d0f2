"""IMU mounting calibration, the numbers (tcpest.estimate.calibration): still stretches found on
exact rigid-boom logs, the fit against closed forms and exact model data, standard errors, and
every refusal."""
import math
from dataclasses import replace

import numpy as np
import pytest

from calibration_synth import OFFSETS, POSES, tour_log
from slew_synth import erf_slews, slewing_rigid_log
from tcpest.boom import load_boom, mounting_correction
from tcpest.conventions import G, specific_force, theta_from_specific_force
from tcpest.errors import InputError, UsageError
from tcpest.estimate.calibration import (PoseData, StillRules, _window_stats, distinct_poses,
                                         fit_calibration, model_residuals, parse_fit,
                                         reference_means, still_stretches)
from tcpest.estimate.kinematics import boom_tcp, tip_inclination
from tcpest.estimate.slew import compensate_slew
from tcpest.slew_rate import slewing_mask
from tcpest.sim.rigid import rigid_boom_log

TRUE = {"offset1": 0.3, "offset2": -0.2, "offset3": 0.25, "offset4": -0.15, "base_height": 4.137}
#: 8 further poses the fits are checked on
OTHER = POSES[:, ::-1] * [0.5, -1, 1, 1] + [30, 0, 0, 0]


@pytest.fixture(scope="module")
def boom():
    return load_boom(None)


def model_poses(boom, poses_deg, offsets=OFFSETS, base_height=4.137, tcp_offset=0.0,
                bias=(0.0, 0.0)):
    """PoseData of the boom's own kinematics model at rest: IMU inclinations theta, measured
    specific force g (sin, cos)(theta + offset) + bias, TCP from boom_tcp (exact data)."""
    theta = np.radians(np.cumsum(poses_deg, axis=1))
    x, y = boom_tcp(theta, replace(boom, base_height=base_height))
    th_t = tip_inclination(theta, boom) + math.radians(tcp_offset)
    return PoseData(G * np.sin(theta + offsets) + bias[0], G * np.cos(theta + offsets) + bias[1],
                    y, x, np.column_stack([G * np.sin(th_t), G * np.cos(th_t)])), theta


# --- the sensor model --------------------------------------------------------------------------
def test_mounting_correction_removes_exactly_the_offset_and_the_biases():
    rng = np.random.default_rng(0)
    theta, off = rng.uniform(-1.5, 1.5, 1000), rng.uniform(-0.2, 0.2, 1000)
    ax, ay = rng.normal(0, 2, 1000), rng.normal(0, 2, 1000)
    fx, fz = specific_force(theta + off, ax, ay)  # the mounted IMU's frame
    for k in range(0, 1000, 97):
        gx, gz = mounting_correction(fx[k] + 0.03, fz[k] - 0.02, off[k], 0.03, -0.02)
        ex, ez = specific_force(theta[k], ax[k], ay[k])  # the tangent frame
        assert gx == pytest.approx(ex, abs=1e-12) and gz == pytest.approx(ez, abs=1e-12)
    at_rest = mounting_correction(*specific_force(theta + off, 0.0, 0.0), off)
    np.testing.assert_allclose(theta_from_specific_force(*at_rest), theta, atol=1e-13)


def test_window_statistics_equal_numpy():
    rng = np.random.default_rng(3)
    X = rng.normal(9.0, 0.3, (500, 3)) + np.linspace(0, 1, 500)[:, None]
    mean, std = _window_stats(X, 50)
    ref = np.lib.stride_tricks.sliding_window_view(X, 50, axis=0)
    np.testing.assert_allclose(mean, ref.mean(axis=-1), atol=1e-12)
    np.testing.assert_allclose(std, ref.std(axis=-1, ddof=1), atol=1e-10)


# --- still stretches ---------------------------------------------------------------------------
def test_still_stretches_are_the_holds_and_the_noise_is_measured(boom):
    log, holds = tour_log(boom, POSES[:5])
    found, info = still_stretches(log)
    assert len(found) == 5
    for s, (a, b) in zip(found, holds):
        assert a - 1e-9 <= s.t_start and s.t_end <= b  # inside the hold
        assert s.t_end - s.t_start > b - a - 2.5  # all but about two windows of it
    # noise measured on the log itself: 0.02 m/s^2 and 0.002 rad/s per sample, gyro biases to
    # their standard error
    assert np.allclose(info["noise_accel"][:8], 0.02, rtol=0.05)
    assert np.allclose(info["noise_gyro"][:4], 0.002, rtol=0.05)
    np.testing.assert_allclose(info["gyro_bias"][:4], [0.004, -0.003, 0.002, 0.001], atol=3e-4)
    # and the stretch means are the offset inclinations (noise 0.02 / g / sqrt(n) rad)
    for s, th in zip(found, np.radians(np.cumsum(POSES[:5], axis=1))):
        n = s.stop - s.start
        assert np.all(np.abs(s.theta_a - th - OFFSETS) < 5 * 0.02 / G / math.sqrt(n))


def test_a_slow_creep_is_not_still(boom):
    """A hold in which one joint creeps at 0.1 deg/s (the accelerometer alone could not see it
    over 1 s: the window trend is 0.03 deg against 0.1 deg of noise) is caught by the gyro's
    mean rate; the other holds stay still."""
    log, holds = tour_log(boom, POSES[:4], hold=10.0)
    creep = (log.t >= holds[1][0]) & (log.t < holds[1][1])
    log.omega[creep, 2] += math.radians(0.1)
    found, _ = still_stretches(log)
    assert len(found) == 3
    assert not any(s.t_end > holds[1][0] and s.t_start < holds[1][1] for s in found)


def test_still_stretches_leave_out_the_slews(boom):
    """A boom held in one pose while the turret turns at 0.1 rad/s for 20 s: its in-plane
    accelerometers are constant (gravity plus the centripetal force) and its planar gyros read
    0, so the stretch finder alone calls the slew still; with the slewing intervals of the slew
    rate excluded (as calibrate does) only the rests before and after it are still."""
    t = np.arange(0, 40, 0.01)
    th = np.radians(np.cumsum([30, -20, -10, -15]))
    rigid = replace(boom, kinematics="rigid")
    log = slewing_rigid_log(rigid, t, lambda t: np.tile(th, (len(t), 1)),
                            erf_slews([(10, 30, 0.1)]), noise_f=0.02, noise_omega=0.002)
    slew = (t > 12) & (t < 28)  # the constant rate
    assert any(slew[s.start:s.stop].any() for s in still_stretches(log)[0])
    comp = compensate_slew(log, rigid, "auto")[1]
    mask = slewing_mask(comp.rate, comp.info["rate_noise_rad_s"], log.fs, log.pieces())[0]
    found = still_stretches(log, exclude=mask)[0]
    assert len(found) == 2 and not any(mask[s.start:s.stop].any() for s in found)
    assert found[0].t_end < 9.0 and found[1].t_start > 31.0
    assert found[0].f_n.shape == (4,) and found[0].tcp_f_n is not None


def test_a_moving_log_has_no_still_stretch(boom):
    t = np.arange(6000) / 100.0
    th = np.radians([30, 10, -10, -30]) + 0.05 * np.sin(2 * np.pi * 0.1 * t)[:, None]
    thd = 0.05 * 2 * np.pi * 0.1 * np.cos(2 * np.pi * 0.1 * t)[:, None] * np.ones(4)
    thdd = -0.05 * (2 * np.pi * 0.1) ** 2 * np.sin(2 * np.pi * 0.1 * t)[:, None] * np.ones(4)
    log = rigid_boom_log(boom, t, th, thd, thdd, noise_f=0.02, noise_omega=0.002)
    log.meta.dt = 0.01
    assert still_stretches(log)[0] == []


def test_noise_free_log_uses_the_floors(boom):
    log, holds = tour_log(boom, POSES[:3], noise_f=0.0, noise_omega=0.0)
    found, info = still_stretches(log)
    assert len(found) == 3
    rules = StillRules()
    assert min(info["threshold_accel"]) == rules.floor_f
    assert min(info["threshold_rate"]) == rules.floor_rate


def test_distinct_poses_and_reference_means():
    th = np.radians([[10, 20], [10.2, 19.9], [30, 20], [10, 20]])
    assert distinct_poses(th) == 2
    stretches = [type("S", (), {"t_start": 1.0, "t_end": 2.0})(),
                 type("S", (), {"t_start": 5.0, "t_end": 6.0})()]
    t = np.arange(0, 8, 0.05)
    keep = (t < 4.9) | (t > 5.9)  # a dropout over the second stretch
    y, x, n = reference_means(t[keep], 2 * t[keep], t[keep] + 1, stretches)
    assert y[0] == pytest.approx(3.0) and x[0] == pytest.approx(2.5) and n[0] == 21
    assert np.isnan(y[1]) and n[1] == 2


# --- the fit -----------------------------------------------------------------------------------
@pytest.mark.parametrize("kinematics", ["rigid", "elastic"])
def test_fit_recovers_the_parameters_of_exact_model_data(boom, kinematics):
    b = replace(boom, kinematics=kinematics)
    data, _ = model_poses(b, POSES, tcp_offset=0.1)
    fit = fit_calibration(data, b, parse_fit("offsets,base_height,tcp_offset", 4, True))
    for k, v in {**TRUE, "tcp_offset": 0.1}.items():
        assert fit.values[k] == pytest.approx(v, abs=1e-9)
    assert fit.rms_after < 1e-10 and fit.rms_before > 0.05
    assert fit.rank == 6 and fit.condition < 100


def test_fit_recovers_accelerometer_biases_with_enough_variety(boom):
    data, _ = model_poses(boom, np.vstack([POSES, OTHER]), bias=(0.03, -0.02))
    fit = fit_calibration(data, boom, parse_fit("offsets,base_height,accel_bias", 4, True))
    for k, v in TRUE.items():
        assert fit.values[k] == pytest.approx(v, abs=1e-8)
    for i in range(1, 5):
        assert fit.values[f"bias_xi{i}"] == pytest.approx(0.03, abs=1e-8)
        assert fit.values[f"bias_zeta{i}"] == pytest.approx(-0.02, abs=1e-8)


def test_base_height_alone_is_the_mean_residual_with_its_standard_error(boom):
    """One parameter entering linearly: the least-squares value is the mean of the height
    differences and its standard error std(ddof=1) / sqrt(K) (closed form)."""
    rng = np.random.default_rng(4)
    data, _ = model_poses(boom, POSES, offsets=np.zeros(4), base_height=4.0)
    noise = rng.normal(0, 0.003, 8)
    data = replace(data, y_ref=data.y_ref + 0.137 + noise, x_ref=None)
    fit = fit_calibration(data, boom, ("base_height",))
    d = data.y_ref - model_poses(boom, POSES, offsets=np.zeros(4), base_height=0.0)[0].y_ref
    assert fit.values["base_height"] == pytest.approx(d.mean(), abs=1e-10)
    assert fit.se["base_height"] == pytest.approx(d.std(ddof=1) / math.sqrt(8), rel=1e-6)


def test_standard_errors_describe_the_scatter_of_noisy_fits(boom):
    """80 fits of poses with 2 mm reference noise: the errors divided by their standard errors
    scatter with a standard deviation near 1 (chi-square bounds for 80 draws: 0.8..1.2)."""
    rng = np.random.default_rng(5)
    rigid = replace(boom, kinematics="rigid")
    exact, _ = model_poses(rigid, POSES)
    names = parse_fit(None, 4, True, has_x=True)
    z = []
    for _ in range(80):
        d = replace(exact, y_ref=exact.y_ref + rng.normal(0, 0.002, 8),
                    x_ref=exact.x_ref + rng.normal(0, 0.002, 8))
        f = fit_calibration(d, rigid, names)
        z.append([(f.values[k] - TRUE.get(k, 0.0)) / f.se[k] for k in names])
    s = np.std(np.array(z), axis=0)
    assert np.all((s > 0.8) & (s < 1.2)), s


def test_rigid_kinematics_on_a_sagging_boom_absorbs_the_sag_into_wrong_offsets(boom):
    """Data of the elastic boom fitted with the rigid chain: the offsets take up the sag of
    these 8 poses and miss the TCP of 8 other poses by centimetres; the elastic fit does not."""
    data, _ = model_poses(boom, POSES)
    check, _ = model_poses(boom, OTHER)
    names = parse_fit(None, 4, True, has_x=True)
    out = {}
    for kin in ("rigid", "elastic"):
        b = replace(boom, kinematics=kin)
        fit = fit_calibration(data, b, names)
        out[kin] = (fit, model_residuals(fit.values, check, b))
    rigid, elastic = out["rigid"], out["elastic"]
    assert max(abs(rigid[0].values[k] - TRUE[k]) for k in TRUE if k != "base_height") > 0.05
    assert np.sqrt(np.nanmean(rigid[1][:, :2] ** 2)) > 0.01
    assert np.sqrt(np.nanmean(elastic[1][:, :2] ** 2)) < 1e-8


# --- refusals ----------------------------------------------------------------------------------
def test_too_few_poses_say_how_many_are_needed(boom):
    data, _ = model_poses(boom, POSES[:2])
    with pytest.raises(InputError, match=r"2 distinct still pose\(s\) .* cannot separate the 5 "
                                         r"parameters .*at least 3 distinct poses"):
        fit_calibration(data, boom, parse_fit(None, 4, True), n_distinct=2, source="two.csv")
    data, _ = model_poses(boom, POSES[:4])
    with pytest.raises(InputError, match=r"at least 5 distinct poses \(each gives 1 equation"):
        fit_calibration(replace(data, x_ref=None), boom, parse_fit(None, 4, True))


def test_the_same_pose_twice_does_not_separate_more(boom):
    data, _ = model_poses(boom, np.vstack([POSES[:2]] * 4))
    with pytest.raises(InputError, match="rank 4 of 5"):
        fit_calibration(data, boom, parse_fit(None, 4, True), n_distinct=2)


def test_base_tilt_with_every_offset_is_refused_naming_them(boom):
    """A rotation of the reference frame about joint 1 turns the rigid boom like a common
    offset of all its IMUs: rank deficient; the message names the tied parameters."""
    data, _ = model_poses(boom, POSES)
    with pytest.raises(InputError, match=r"offset1, offset2, offset3, offset4.*base_tilt change"):
        fit_calibration(data, replace(boom, kinematics="rigid"),
                        parse_fit("offsets,base_height,base_tilt", 4, True))
    fit = fit_calibration(data, boom, parse_fit("offset1,offset2,base_height,base_tilt", 4, True))
    assert fit.rank == 4


def test_base_x_without_x_tcp_is_refused(boom):
    data, _ = model_poses(boom, POSES)
    with pytest.raises(InputError, match="base_x change.* no residual .*no x_tcp"):
        fit_calibration(replace(data, x_ref=None), boom, parse_fit("offsets,base_x", 4, True))


def test_parse_fit_names_and_groups():
    assert parse_fit(None, 4, True) == ("offset1", "offset2", "offset3", "offset4", "base_height")
    assert parse_fit(None, 4, True, has_x=True)[-1] == "base_x"
    assert parse_fit("accel_bias,tcp_offset", 2, True) == (
        "tcp_offset", "bias_xi1", "bias_xi2", "bias_zeta1", "bias_zeta2", "tcp_bias_xi",
        "tcp_bias_zeta")
    with pytest.raises(UsageError, match=r"--fit offsets,heigth: unknown parameter\(s\) heigth; "
                                         r"choose from offsets, base_height, base_x"):
        parse_fit("offsets,heigth", 4, True)
    with pytest.raises(UsageError, match="tcp_offset: the log has no TCP IMU"):
        parse_fit("offsets,tcp_offset", 4, False)
    # 3-axis logs: roll and yaw by default (the TCP IMU's when it has 3 axes); accel_bias adds the
    # normal axis's bias of the IMUs whose roll or yaw is fitted
    assert parse_fit(None, 2, True, axes3=True) == (
        "offset1", "offset2", "base_height", "roll1", "roll2", "yaw1", "yaw2")
    assert parse_fit(None, 2, True, axes3=True, tcp_axes3=True)[-3:] == ("yaw1", "yaw2", "tcp_yaw")
    assert parse_fit("roll2,accel_bias", 2, True, axes3=True) == (
        "bias_xi1", "bias_xi2", "bias_zeta1", "bias_zeta2", "roll2", "bias_n2")
    with pytest.raises(UsageError, match="tcp_yaw: the log has no 3-axis data for the TCP IMU"):
        parse_fit("offsets,tcp_yaw", 2, True, axes3=True)


def test_the_residual_limit_is_five_noise_sigmas_with_a_one_centimetre_floor():
    from tcpest.estimate.calibration import residual_limit
    assert residual_limit(0.004) == pytest.approx(0.020)  # 4 mm noise: 20 mm
    assert residual_limit(0.0001) == 0.01  # a laser tracker: the floor, the model's misfit
    assert residual_limit(float("nan")) == 0.01
