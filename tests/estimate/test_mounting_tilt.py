"""Out-of-plane mounting (tcpest.estimate.mounting_tilt): the normal axis's closed form, roll and
yaw from still poses (exact data, standard errors against the scatter of noisy fits and the
linear closed form, one inclination refused naming the angle) and from slews on the exact
slewing-boom oracle (tests/slew_synth.py): the gyro equation holds exactly, ignores the
accelerometers' normal-axis bias, and the combined fit's standard errors are honest."""
import dataclasses
import math

import numpy as np
import pytest

from slew_synth import erf_slews, slewing_rigid_log
from tcpest.boom import load_boom
from tcpest.conventions import G, mounting_rotation
from tcpest.errors import InputError
from tcpest.estimate.calibration import still_stretches
from tcpest.estimate.mounting_tilt import (TiltEquations, fit_tilt, tilt_equations,
                                           tilt_residuals)
from tcpest.estimate.slew import compensate_slew
from tcpest.slew_rate import slewing_mask

ROLL, YAW, OFFSET = 2.0, -1.5, 0.3  # deg


def pose_equations(theta_deg, roll=ROLL, yaw=YAW, offset=OFFSET, sigma=0.0, bias_n=0.0, seed=0):
    """(K poses) the mean specific force an IMU mounted at (offset, roll, yaw) reads at rest at
    tangent inclinations theta_deg, F = R^T g (sin, cos, 0) + b_n n, with white noise sigma
    (m/s^2, of each component of the mean)."""
    th = np.radians(np.asarray(theta_deg, float))
    R = mounting_rotation(*np.radians([offset, roll, yaw]))
    F = (G * np.column_stack([np.sin(th), np.cos(th), np.zeros_like(th)])) @ R
    F = F + [0.0, 0.0, bias_n] + sigma * np.random.default_rng(seed).standard_normal(F.shape)
    return TiltEquations(F, np.full(th.size, max(sigma, 1e-9) / G))


def test_the_normal_axis_reads_the_closed_form():
    """(T1), (T2): m = R^T n = (-sin yaw cos roll, sin roll, cos yaw cos roll) is orthogonal to
    gravity in the IMU's axes, whose normal component is g (sin yaw sin phi - cos yaw sin roll
    cos phi) with phi = theta + offset."""
    rng = np.random.default_rng(4)
    for _ in range(20):
        off, roll, yaw, th = rng.uniform(-0.6, 0.6, 4)
        R = mounting_rotation(off, roll, yaw)
        f = R.T @ (G * np.array([np.sin(th), np.cos(th), 0.0]))
        m = R.T @ np.array([0.0, 0.0, 1.0])
        np.testing.assert_allclose(m, [-np.sin(yaw) * np.cos(roll), np.sin(roll),
                                       np.cos(yaw) * np.cos(roll)], atol=1e-15)
        phi = th + off
        assert f[2] == pytest.approx(G * (np.sin(yaw) * np.sin(phi)
                                          - np.cos(yaw) * np.sin(roll) * np.cos(phi)), abs=1e-13)
        assert abs(m @ f) < 1e-13


def test_exact_poses_give_roll_and_yaw_and_the_normal_bias():
    eq = pose_equations([10, 25, 40, 62, -15], bias_n=0.03)
    fit = fit_tilt({"1": eq}, ["roll1", "yaw1", "bias_n1"], {})
    assert fit.values["roll1"] == pytest.approx(ROLL, abs=1e-8)
    assert fit.values["yaw1"] == pytest.approx(YAW, abs=1e-8)
    assert fit.values["bias_n1"] == pytest.approx(0.03, abs=1e-9)
    # without the bias fitted, it tilts the fitted plane by about b_n / g
    fit = fit_tilt({"1": eq}, ["roll1", "yaw1"], {})
    assert abs(fit.values["roll1"] - ROLL) > 0.5 * math.degrees(0.03 / G)


def test_standard_errors_are_the_scatter_of_noisy_fits_and_the_linear_closed_form():
    """300 fits of 12 poses with white noise: the errors scatter as the standard errors say, and
    those agree on average with sigma sqrt(diag (A^T A)^-1), A = (cos phi, -sin phi) / sigma."""
    theta = np.linspace(-30, 60, 12)
    sigma = 0.002  # m/s^2 on each pose's mean
    err, se = [], []
    for seed in range(300):
        fit = fit_tilt({"1": pose_equations(theta, sigma=sigma, seed=seed)}, ["roll1", "yaw1"], {})
        err.append([fit.values["roll1"] - ROLL, fit.values["yaw1"] - YAW])
        se.append([fit.se["roll1"], fit.se["yaw1"]])
    err, se = np.array(err), np.array(se)
    ratio = err.std(axis=0) / np.sqrt(np.mean(se ** 2, axis=0))
    assert np.all((ratio > 0.85) & (ratio < 1.15)), ratio
    assert np.all(np.abs(err.mean(axis=0)) < 3 * err.std(axis=0) / np.sqrt(300))
    phi = np.radians(theta + OFFSET)
    A = np.column_stack([np.cos(phi), -np.sin(phi)]) / (sigma / G)
    closed = np.degrees(np.sqrt(np.diag(np.linalg.inv(A.T @ A))))
    np.testing.assert_allclose(np.sqrt(np.mean(se ** 2, axis=0)), closed, rtol=0.1)


@pytest.mark.parametrize("theta, missing", [(10.0, "yaw1"), (84.0, "roll1")])
def test_one_inclination_refuses_the_undetermined_angle(theta, missing):
    eq = pose_equations(theta + np.linspace(-0.5, 0.5, 8), sigma=0.002)
    with pytest.raises(InputError) as e:
        fit_tilt({"1": eq}, ["roll1", "yaw1"], {}, source="one.csv")
    msg = str(e.value)
    assert msg.startswith("one.csv: 8 still pose(s) and 0 slew(s) see seg1 at inclinations ")
    assert f": {missing} not determined, only roll1 cos(phi) - yaw1 sin(phi) at phi = " in msg
    assert "at inclinations at least 5 deg apart" in msg and "out of --fit" in msg
    # the angle it does determine is fitted alone (the other held at its start value)
    other = {"yaw1": "roll1", "roll1": "yaw1"}[missing]
    alone = pose_equations(theta + np.linspace(-0.5, 0.5, 8), **{missing[:-1]: 0.0})
    fit = fit_tilt({"1": alone}, [other], {})
    assert fit.values[other] == pytest.approx({"roll1": ROLL, "yaw1": YAW}[other], abs=1e-8)
    # poses 6 deg apart determine both
    spread = pose_equations(np.r_[np.full(4, theta - 3.0), np.full(4, theta + 3.0)])
    fit = fit_tilt({"1": spread}, ["roll1", "yaw1"], {})
    assert fit.values["yaw1"] == pytest.approx(YAW, abs=1e-8)


def test_too_few_equations_and_bias_n_without_spread_are_refused():
    with pytest.raises(InputError, match=r"1 equation\(s\) cannot determine the 2 parameters "
                                         r"roll1, yaw1; record at least 3 still poses"):
        fit_tilt({"1": pose_equations([20.0])}, ["roll1", "yaw1"], {})
    with pytest.raises(InputError, match="not determined .*30 deg apart, as bias_n is fitted"):
        fit_tilt({"1": pose_equations([0, 5, 10, 15])}, ["roll1", "yaw1", "bias_n1"], {})
    with pytest.raises(InputError, match="no still pose or slew of the TCP IMU"):
        fit_tilt({"1": pose_equations([0, 30])}, ["tcp_roll"], {})


# --- slews: the exact slewing-boom oracle ----------------------------------------------------
ROLLS, YAWS = np.radians([2.0, 1.5, -2.5, 3.0, 1.0]), np.radians([-1.5, 2.0, 2.5, -3.0, -2.0])
#: three poses (joint angles, deg) held 24 s each with a slew in the middle of every hold
POSES = np.radians(np.cumsum([[40, -33, -31, -27], [25, 2, -39, -30], [55, -62, 6, -34]], axis=1))
SLEWS = [(8, 16, 0.12), (38, 46, -0.15), (68, 76, 0.2)]


def _theta(t):
    t = np.asarray(t, float)
    out = np.repeat(POSES[:1], t.size, 0)
    for k in range(1, len(POSES)):  # minimum-jerk moves of 6 s at 24, 54 s
        u = np.clip((t - 30.0 * k + 6.0) / 6.0, 0, 1)
        out = out + (u ** 3 * (10 - 15 * u + 6 * u * u))[:, None] * (POSES[k] - POSES[k - 1])
    return out


@pytest.fixture(scope="module")
def boom():
    return dataclasses.replace(load_boom(None), kinematics="rigid")


@pytest.fixture(scope="module")
def exact(boom):
    """The noise-free slewing tour (84 s at 100 Hz) of IMUs mounted at ROLLS, YAWS."""
    t = np.arange(0, 84, 0.01)
    return slewing_rigid_log(boom, t, _theta, erf_slews(SLEWS), axis_offset=1.5, roll=ROLLS,
                             yaw=YAWS, offsets=np.radians([0.3, -0.2, 0.25, -0.15, 0.1]))


def _noisy(log, seed, f=0.02, w=0.002, bias_n=0.0):
    """The log with white noise (m/s^2, rad/s) and a normal-axis accelerometer bias added."""
    rng = np.random.default_rng(seed)
    out = {k: getattr(log, k) + s * rng.standard_normal(getattr(log, k).shape)
           for k, s in (("f_xi", f), ("f_zeta", f), ("f_n", f), ("omega", w), ("omega_xi", w),
                        ("omega_zeta", w), ("tcp_f_xi", f), ("tcp_f_zeta", f), ("tcp_f_n", f),
                        ("tcp_omega", w), ("tcp_omega_xi", w), ("tcp_omega_zeta", w))}
    out["f_n"] = out["f_n"] + bias_n
    return dataclasses.replace(log, **out)


def _equations(log, boom):
    """The tilt equations of a log as calibrate finds them (slews compensated, still stretches
    outside the slews)."""
    log, comp = compensate_slew(log, boom, "auto")
    mask = slewing_mask(comp.rate, comp.info["rate_noise_rad_s"], log.fs, log.pieces())[0]
    found, _ = still_stretches(log, exclude=mask)
    assert not any(mask[s.start:s.stop].any() for s in found)
    return tilt_equations(log, found, comp.rate, mask)


def _slews_only(eqs):
    return {k: TiltEquations(np.zeros((0, 3)), np.zeros(0), e.slew_w, e.slew_fa, e.slew_fb,
                             e.slew_angle, e.slew_sigma) for k, e in eqs.items()}


def _names(keys):
    return [n for k in keys for n in (("tcp_roll", "tcp_yaw") if k == "tcp" else
                                      (f"roll{k}", f"yaw{k}"))]


def _true(name):
    k = 4 if name.startswith("tcp") else int(name[-1]) - 1
    return math.degrees((ROLLS if "roll" in name else YAWS)[k])


def test_the_gyro_equation_of_a_slew_holds_exactly(exact, boom):
    """(T3): m . sum c (w - b) = phi_B - phi_A on the noise-free oracle, at the true angles; half
    a degree of roll leaves about 0.5 deg cos(phi), the tilt the gyros see while slewing."""
    eqs = _equations(exact, boom)
    assert set(eqs) == {"1", "2", "3", "4", "tcp"}
    for k, e in eqs.items():
        assert e.n_slews == 3 and e.n_poses >= 6
        np.testing.assert_allclose(np.abs(e.slew_angle), [0.96, 1.2, 1.6], rtol=0.01)
        i = 4 if k == "tcp" else int(k) - 1
        pose, slew = tilt_residuals(ROLLS[i], YAWS[i], 0.0, e)
        assert np.max(np.abs(slew)) < 1e-9 and np.max(np.abs(pose)) < 1e-7
        _, off = tilt_residuals(ROLLS[i] + math.radians(0.5), YAWS[i], 0.0, e)
        phi = np.arctan2(e.slew_fa[:, 0], e.slew_fa[:, 1])
        np.testing.assert_allclose(off, math.radians(0.5) * np.cos(phi), rtol=0.05)


def test_slews_alone_give_roll_and_yaw_free_of_the_normal_accelerometer_bias(exact, boom):
    log = _noisy(exact, 1, bias_n=0.05)
    eqs = _equations(log, boom)
    names = _names(eqs)
    slews = fit_tilt(_slews_only(eqs), names, {})
    for n in names:  # 3 slews for 2 angles: within 4 standard errors of the noise model itself
        key = "tcp" if n.startswith("tcp") else n[-1]
        assert abs(slews.values[n] - _true(n)) < 4 * slews.se[n] / slews.imus[key]["sigma"], n
    # the same slews without the bias: the gyro equations do not see it ...
    again = fit_tilt(_slews_only(_equations(_noisy(exact, 1), boom)), names, {})
    for n in names:
        assert again.values[n] == pytest.approx(slews.values[n], abs=2e-3)
    # ... while the still poses tilt by about b_n / g = 0.29 deg
    poses = fit_tilt({k: TiltEquations(e.pose_f, e.pose_sigma) for k, e in eqs.items()}, names, {})
    assert abs(poses.values["roll1"] - _true("roll1")) > 0.1


def test_poses_and_slews_combined_have_honest_standard_errors(exact, boom):
    """30 noise draws on the oracle: the combined fit's errors divided by its standard errors
    scatter with a standard deviation near 1."""
    z = []
    for seed in range(30):
        eqs = _equations(_noisy(exact, 100 + seed), boom)
        fit = fit_tilt(eqs, _names(eqs), {})
        z += [(fit.values[n] - _true(n)) / fit.se[n] for n in fit.values]
        assert all(i["slews"] == 3 for i in fit.imus.values())
    z = np.array(z)
    assert 0.75 < z.std() < 1.35 and abs(z.mean()) < 0.3, (z.std(), z.mean())
