"""Slewing (tcpest.estimate.slew): the slew rate from the gyros or a channel, the centripetal
force it puts on the accelerometers, its compensation before every pipeline, and the bad inputs;
checked against the slewing rigid-boom oracle of tests/slew_synth.py."""
import dataclasses

import numpy as np
import pytest

from slew_synth import G, luffing, ramp_slews, slewing_rigid_log, static
from tcpest.boom import SlewTable, load_boom
from tcpest.errors import InputError, UsageError
from tcpest.estimate.pipelines import PIPELINES, get_pipeline
from tcpest.estimate.slew import compensate_slew, imu_radii
from tcpest.slew_rate import imu_slew_rate, slewing_mask, white_noise_std
from tcpest.runner import run_pipelines

FS = 100.0
BOOM = dataclasses.replace(load_boom(None), kinematics="rigid", slew_axis_offset=1.5)
POSE = [0.6, 0.2, -0.1, -0.4]
#: (t_start, rate, hold, ramp) as --slew
SLEWS = [(30.0, 0.10, 15.0, 3.0), (65.0, -0.15, 15.0, 3.0), (100.0, 0.20, 15.0, 3.0)]
#: gyro biases per IMU (the TCP last) and axis (xi, zeta, n)
GYRO_BIAS = np.array([[1e-3, -1e-3, 2e-3], [-2e-3, 1e-3, 2e-3], [5e-4, 2e-3, 2e-3],
                      [0.0, -5e-4, 2e-3], [0.0, 0.0, 0.0]])
NOISY = dict(noise_f=0.05, noise_omega=2e-3, gyro_bias=GYRO_BIAS, seed=3)


def _t(duration):
    return np.arange(int(round(duration * FS))) / FS


def _luffing(duration, slews=(), **kw):
    """A luffing boom (every joint slowly up and back) with the slews ``slews``."""
    motion = luffing(POSE, [0.15, 0.1, 0.1, 0.1], [150.0, 120.0, 100.0, 90.0])
    return slewing_rigid_log(BOOM, _t(duration), motion, ramp_slews(slews), **kw)


def _static(duration, slews=(), **kw):
    """The boom held at POSE with the slews ``slews``."""
    return slewing_rigid_log(BOOM, _t(duration), static(POSE), ramp_slews(slews), **kw)


def test_oracle_at_rest_and_slewing_is_the_closed_form():
    """The oracle's sensors (finite differences of the 3D motion) against the rotating-frame
    closed forms at a pose held still while the turret slews (minimum-jerk ramps s(u) = 10u^3 -
    15u^4 + 6u^5): f = g y0 - Omega^2 r x0 in the plane, f_n = -r dOmega/dt (the tangential
    acceleration; no Coriolis term without in-plane motion), gyros (Omega sin theta,
    Omega cos theta, 0)."""
    t = np.array([1.7, 2.4, 3.5, 4.3, 5.6])  # ramp up, hold, hold, ramp down
    log = slewing_rigid_log(BOOM, t, static(POSE), ramp_slews([(1.0, 0.2, 2.0, 2.0)]))
    def s(u):
        u = np.clip(u, 0.0, 1.0)
        return u ** 3 * (10 - 15 * u + 6 * u * u)
    ds = lambda u: np.where((u > 0) & (u < 1), 30 * u ** 2 * (1 - u) ** 2, 0.0)  # noqa: E731
    up, down = (t - 1.0) / 2.0, (t - 5.0) / 2.0
    om, dom = 0.2 * (s(up) - s(down)), 0.2 * (ds(up) - ds(down)) / 2.0
    assert np.allclose(log.truth["true_slew_rate"], om, rtol=0, atol=1e-12)
    L = np.asarray(BOOM.segment_lengths)
    for i in range(4):
        r = 1.5 + sum(L[j] * np.cos(POSE[j]) for j in range(i)) + 0.5 * L[i] * np.cos(POSE[i])
        c, sn = np.cos(POSE[i]), np.sin(POSE[i])
        assert np.allclose(log.f_xi[:, i], G * sn - om ** 2 * r * c, rtol=0, atol=1e-7)
        assert np.allclose(log.f_zeta[:, i], G * c + om ** 2 * r * sn, rtol=0, atol=1e-7)
        assert np.allclose(log.f_n[:, i], -r * dom, rtol=0, atol=1e-7)
        assert np.allclose(log.omega_xi[:, i], om * sn, rtol=0, atol=1e-11)
        assert np.allclose(log.omega_zeta[:, i], om * c, rtol=0, atol=1e-11)
        assert np.allclose(log.omega[:, i], 0.0, rtol=0, atol=1e-11)
    assert np.abs(log.f_n).max() > 1.0 and np.abs(dom).max() > 0.1


def test_accel_inclination_is_off_by_the_closed_form():
    """While slewing at Omega, eq. (25) reads theta - atan(Omega^2 r / g), r the IMU's horizontal
    distance from the slewing axis (slew_axis_offset + its x along the boom)."""
    log = _static(40.0, [(5.0, 0.15, 30.0, 2.0)])
    theta = get_pipeline("accel")(log, BOOM).theta
    hold = (log.t > 8.0) & (log.t < 36.0)
    L, q = np.asarray(BOOM.segment_lengths), 0.5
    for i in range(4):
        r = 1.5 + sum(L[j] * np.cos(POSE[j]) for j in range(i)) + q * L[i] * np.cos(POSE[i])
        expect = POSE[i] - np.arctan(0.15 ** 2 * r / G)
        assert np.allclose(theta[hold, i], expect, rtol=0, atol=1e-8)  # the oracle's round-off
    assert np.degrees(POSE[3] - theta[hold, 3][0]) > 1.0  # the effect is not small


def test_imu_radii_rigid_closed_form():
    th = np.array([[0.6, 0.2, -0.1, -0.4], [1.0, 0.5, 0.1, -0.2]])
    r, r_tcp = imu_radii(th, BOOM)
    L = np.asarray(BOOM.segment_lengths)
    x = np.concatenate([np.zeros((2, 1)), np.cumsum(L * np.cos(th), axis=1)], axis=1)
    assert np.allclose(r, 1.5 + x[:, :-1] + 0.5 * L * np.cos(th), rtol=0, atol=1e-12)
    assert np.allclose(r_tcp, 1.5 + x[:, -1], rtol=0, atol=1e-12)


def test_compensation_restores_the_inclination_exactly():
    """Noise-free, at rest while slewing (ramps and holds): after the compensation eq. (25)
    gives the true inclination of every IMU, the TCP's too, to the iteration's tolerance."""
    slews = [(5.0, 0.15, 10.0, 2.0), (20.0, -0.2, 8.0, 3.0)]
    log = _static(40.0, slews)
    out, comp = compensate_slew(log, BOOM, "on")
    th = np.arctan2(out.f_xi, out.f_zeta)
    assert np.abs(th - POSE).max() < 1e-7
    assert np.abs(np.arctan2(out.tcp_f_xi, out.tcp_f_zeta) - POSE[3]).max() < 1e-7
    assert comp.info["applied"] and comp.info["converged"] and 3 <= comp.info["iterations"] <= 12
    assert np.allclose(comp.rate, log.truth["true_slew_rate"], rtol=0, atol=1e-12)
    assert np.array_equal(log.f_xi, _static(40.0, slews).f_xi)  # the input is not changed


def test_compensation_with_the_elastic_radius_of_the_boom():
    """With the elastic kinematics the radius comes from the sagging boom's chords: on a rigid
    log that is a wrong radius, of the size of the sag (a few cm), so eq. (25) is off by
    Omega^2 dr / g at most; the record names the model."""
    elastic = dataclasses.replace(BOOM, kinematics="elastic")
    log = _static(20.0, [(2.0, 0.2, 10.0, 2.0)])
    out, comp = compensate_slew(log, elastic, "on")
    dr = np.abs(imu_radii(np.array([POSE]), elastic)[0] - imu_radii(np.array([POSE]), BOOM)[0])
    assert 0.005 < dr.max() < 0.5
    err = np.abs(np.arctan2(out.f_xi, out.f_zeta) - POSE).max(axis=0)
    assert np.all(err <= 0.2 ** 2 * dr[0] / G * 1.01 + 1e-7)
    assert comp.info["radius_model"] == "elastic"


def test_slew_rate_from_gyros_matches_the_truth_and_biases_are_removed():
    log = _luffing(150.0, SLEWS, **NOISY)
    out, comp = compensate_slew(log, BOOM, "auto")
    info = comp.info
    assert info["source"] == "gyros" and info["applied"]
    assert info["imus"] == ["imu1", "imu2", "imu3", "imu4", "tcp"]
    # biases: the mean of the still samples, error ~ noise / sqrt(samples)
    assert np.allclose(info["bias_xi"][:4], GYRO_BIAS[:4, 0], rtol=0, atol=2e-4)
    assert np.allclose(info["bias_zeta"][:4], GYRO_BIAS[:4, 1], rtol=0, atol=2e-4)
    err = comp.rate - log.truth["true_slew_rate"]
    sigma = 2e-3 / np.sqrt(5)  # five IMUs of equal noise combined
    assert abs(err.mean()) < 1e-4 and np.sqrt(np.mean(err ** 2)) < 1.3 * sigma
    assert info["rate_noise_rad_s"] == pytest.approx(sigma, rel=0.1)
    assert np.allclose(info["weights"], 0.2, atol=0.02)
    # every true slew lies inside one detected interval, and nothing else is detected
    assert len(info["intervals"]) == 3
    for (t0, rate, hold, ramp), iv in zip(SLEWS, info["intervals"]):
        assert iv["t_start"] <= t0 + 0.2 and iv["t_end"] >= t0 + 2 * ramp + hold - 0.2
        assert iv["t_start"] > t0 - 2.0 and iv["t_end"] < t0 + 2 * ramp + hold + 2.0
        assert iv["max_abs_rate"] == pytest.approx(abs(rate), abs=0.005)
    assert info["max_abs_rate_rad_s"] == pytest.approx(0.2, abs=0.005)


def test_bias_errors_would_show():
    """The same log with the biases ignored (STILL_MIN_S above the log): a biased slew rate
    (the weighted mean of b_xi sin(theta) + b_zeta cos(theta): 3.6e-4 rad/s here)."""
    import tcpest.slew_rate as slew
    log = _luffing(150.0, SLEWS, **NOISY)
    old = slew.STILL_MIN_S
    slew.STILL_MIN_S = 1e9
    try:
        _, comp = compensate_slew(log, BOOM, "on")
    finally:
        slew.STILL_MIN_S = old
    assert comp.info["bias_method"].startswith("none")
    assert abs(np.mean(comp.rate - log.truth["true_slew_rate"])) > 3e-4
    _, comp = compensate_slew(log, BOOM, "on")
    assert abs(np.mean(comp.rate - log.truth["true_slew_rate"])) < 5e-5


def test_every_pipeline_on_a_slewing_log_is_as_good_as_without_slewing():
    """The requirement's target on an independent slewing log (three slews of 0.10, -0.15 and
    0.20 rad/s, a luffing move, noise, gyro biases): with the compensation every pipeline's
    TCP-height rmse is within 10 % (+3 mm) and its max error within 25 % (+5 mm) of the same
    motion without slewing; without it the error is many times larger."""
    slewing, still = _luffing(150.0, SLEWS, **NOISY), _luffing(150.0, **NOISY)
    names = list(PIPELINES)
    runs = {k: run_pipelines(lg, BOOM, names, slew=mode) for k, lg, mode in
            (("still", still, "auto"), ("slew", slewing, "auto"), ("off", slewing, "off"))}
    y = {k: r.metrics["pipelines"] for k, r in runs.items()}
    for p in names:
        base, got, off = (y[k][p]["y_tcp"] for k in ("still", "slew", "off"))
        assert got["rmse"] <= 1.10 * base["rmse"] + 0.003, p
        assert got["max_abs"] <= 1.25 * base["max_abs"] + 0.005, p
        assert off["rmse"] > 3 * got["rmse"] and off["rmse"] > 0.2, p
    assert not runs["still"].slew.info["applied"]
    assert runs["still"].slew.info["reason"] == "the slew rate never rises above its noise"
    assert any(n.startswith("slew compensation (gyros, --slew auto): 3 slewing interval(s)")
               for n in runs["slew"].notes)


def test_no_slewing_leaves_the_log_unchanged():
    """A 3-axis log that does not slew: auto applies nothing, the pipelines get the log as read
    (the same arrays), so every estimate equals the run with --slew off and the planar copy's."""
    log = _luffing(60.0, **NOISY)
    out, comp = compensate_slew(log, BOOM, "auto")
    assert out is log and not comp.info["applied"] and not comp.slewing.any()
    planar = dataclasses.replace(log, f_n=None, omega_xi=None, omega_zeta=None, tcp_f_n=None,
                                 tcp_omega_xi=None, tcp_omega_zeta=None)
    names = ["accel", "observer", "cf3", "ekf"]
    a = run_pipelines(log, BOOM, names)
    b = run_pipelines(planar, BOOM, names, slew="auto")
    c = run_pipelines(log, BOOM, names, slew="off")
    for p in names:
        for r in (b, c):
            assert np.array_equal(a.results[p].y_tcp, r.results[p].y_tcp), p
            assert np.array_equal(a.results[p].theta, r.results[p].theta), p
    assert b.slew.rate is None and "no slew-rate source" in b.slew.info["reason"]


def test_planar_run_equals_the_pipelines_on_the_log():
    """A planar log through the runner gives exactly what each pipeline gives on the log."""
    log = _luffing(60.0, **NOISY, axes3=False)
    run = run_pipelines(log, BOOM, ["accel_lp", "observer", "cf"])
    for p in ("accel_lp", "observer", "cf"):
        direct = get_pipeline(p)(log, BOOM)
        assert np.array_equal(run.results[p].y_tcp, direct.y_tcp)
    assert run.slew.info == {"mode": "auto", "applied": False, "reason": run.slew.info["reason"]}
    assert run.slew.channels() == {} and run.slew.note() is None


# --- slew channels -----------------------------------------------------------------------------------
def test_slew_rate_column_wins_over_the_gyros():
    gyros = {**NOISY, "noise_f": 0.0}  # exact accelerometers: the compensation is exact too
    log = _static(40.0, [(5.0, 0.15, 20.0, 2.0)], **gyros)
    log.extra["slew_rate"] = log.truth["true_slew_rate"].copy()
    out, comp = compensate_slew(log, BOOM, "auto")
    assert comp.info["source"] == "column" and comp.info["channel"] == "slew_rate"
    assert np.array_equal(comp.rate, log.extra["slew_rate"])
    hold = (log.t > 8) & (log.t < 26)
    assert np.allclose(np.arctan2(out.f_xi, out.f_zeta)[hold], POSE, rtol=0, atol=1e-7)
    gy, _ = compensate_slew(log, dataclasses.replace(BOOM, slew=SlewTable(source="gyros")), "auto")
    assert not np.array_equal(gy.f_xi, out.f_xi)  # the gyros give another (noisier) rate


def test_slew_angle_column_is_differentiated():
    log = _static(40.0, [(5.0, -0.12, 20.0, 3.0)])
    log.extra["slew_angle"] = np.angle(np.exp(1j * (log.truth["true_slew_angle"] + 3.0)))  # wrapped
    _, comp = compensate_slew(log, BOOM, "auto")
    assert comp.info["channel"] == "slew_angle" and comp.info["smoothing_s"] == 0.5
    err = comp.rate - log.truth["true_slew_rate"]
    assert np.abs(err).max() < 1e-3 and np.sqrt(np.mean(err ** 2)) < 2e-4  # (largest at the ramps' ends)


def test_turret_gyro_bias_is_removed():
    boom = dataclasses.replace(BOOM, slew=SlewTable(source="imu", topic="/t", axis="+z"))
    log = _static(60.0, [(10.0, 0.15, 20.0, 2.0)], axes3=False)
    log.extra["slew_rate"] = log.truth["true_slew_rate"] + 3e-3
    _, comp = compensate_slew(log, boom, "auto")
    assert comp.info["source"] == "imu" and comp.info["bias"] == pytest.approx(3e-3, abs=1e-12)
    assert np.allclose(comp.rate, log.truth["true_slew_rate"], atol=1e-12)


def test_slewing_mask_threshold_is_the_noise_of_the_window_mean():
    rng = np.random.default_rng(0)
    x = 0.05 * rng.standard_normal(200_000)  # white noise only: nothing is a slew
    assert white_noise_std(x) == pytest.approx(0.05, rel=0.02)
    mask, thr = slewing_mask(x, 0.05, FS, [slice(0, x.size)])
    assert thr == pytest.approx(5 * 0.05 / 10) and not mask.any()
    x[50_000:50_300] += 2 * thr  # a 3 s step of twice the threshold
    mask, _ = slewing_mask(x, 0.05, FS, [slice(0, x.size)])
    runs = np.flatnonzero(np.diff(mask.astype(int)))
    assert len(runs) == 2 and abs(runs[0] - (50_000 - 100)) < 60 and abs(runs[1] - (50_300 + 100)) < 60
    assert imu_slew_rate(0.3 * np.sin(0.4), 0.3 * np.cos(0.4), 0.4) == pytest.approx(0.3)


# --- bad input ----------------------------------------------------------------------------------------
def test_slew_on_without_the_needed_axes():
    log = _static(20.0, axes3=False)
    with pytest.raises(InputError, match=r"synthetic slewing rigid boom>: --slew on needs a "
                                         r"slew-rate source, but the log has no in-plane gyro axes "
                                         r"\(omega_xi, omega_zeta\) and no slew channel .*; use "
                                         r"--slew auto or off"):
        compensate_slew(log, BOOM, "on")
    with pytest.raises(UsageError, match=r"--slew 'sometimes': choose one of auto, on, off"):
        compensate_slew(log, BOOM, "sometimes")


@pytest.mark.parametrize("table, what", [
    (SlewTable(source="column"), "a slew_rate or slew_angle column"),
    (SlewTable(source="column", signal="angle"), r"a slew_rate or slew_angle column \(slew_angle\)"),
    (SlewTable(source="joint", topic="/js", joint="slew"), r"the joint 'slew' of the JointState on topic /js"),
    (SlewTable(source="imu", topic="/t/imu", axis="+z"), r"the turret IMU on topic /t/imu \(gyro axis \+z\)"),
])
def test_a_named_slew_channel_missing_from_the_log(table, what):
    log = _static(20.0, [(2.0, 0.1, 5.0, 2.0)])
    if table.signal == "angle":
        log.extra["slew_rate"] = log.truth["true_slew_rate"]
    boom = dataclasses.replace(BOOM, slew=table)
    with pytest.raises(InputError, match=rf"boom file's \[slew\] source = \"{table.source}\" names "
                                         rf"{what}, which the log does not have; record it, or set "
                                         r"\[slew\] source = \"gyros\""):
        compensate_slew(log, boom, "auto")
    assert compensate_slew(log, boom, "off")[1].info["reason"] == "--slew off"


def test_planar_arrays_and_estimates_identical_with_and_without_the_three_axis_path(tmp_path):
    """The same IMU data as ROS 2 Imu twice: once with the out-of-plane axes (read through the
    3-axis path) and once without (tcpest's planar writer: zeros, read planar). The planar
    arrays and every estimate are identical, bit for bit."""
    from tcpest.io import read_log
    from tcpest.io.mcap_ros2 import write_ros2_imu
    log3 = _luffing(60.0, **NOISY)
    planar = dataclasses.replace(log3, f_n=None, omega_xi=None, omega_zeta=None, tcp_f_n=None,
                                 tcp_omega_xi=None, tcp_omega_zeta=None)
    a = read_log(write_ros2_imu(tmp_path / "three.mcap", log3, BOOM), BOOM)
    b = read_log(write_ros2_imu(tmp_path / "planar.mcap", planar, BOOM), BOOM)
    assert a.has_axes3 and not b.has_axes3
    for k in ("t", "f_xi", "f_zeta", "omega", "tcp_f_xi", "tcp_f_zeta", "tcp_omega"):
        assert np.array_equal(getattr(a, k), getattr(b, k)), k
    ra, rb = run_pipelines(a, BOOM, list(PIPELINES)), run_pipelines(b, BOOM, list(PIPELINES))
    for p in PIPELINES:
        assert np.array_equal(ra.results[p].y_tcp, rb.results[p].y_tcp), p
        assert np.array_equal(ra.results[p].x_tcp, rb.results[p].x_tcp), p
