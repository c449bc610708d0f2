"""The simulator's IMUs on a slewing turret: the 3D sensor model against the independent rigid-boom
oracle (tests/slew_synth.py), the flexible boom's TCP IMU against its own truth, the choice of
axes, the out-of-plane noise, and the planar channels unchanged."""
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from slew_synth import D1, D2, H, erf_slews, joint_sines, slewing_rigid_log, with_slew_axis_offset
from tcpest.boom import load_boom
from tcpest.conventions import specific_force
from tcpest.errors import UsageError
from tcpest.sim.mechanics import BoomModel
from tcpest.sim.params import DisturbanceParams, REALISTIC_SENSORS, SensorParams, SimParams
from tcpest.sim.scenarios import Slew, SlewProfile
from tcpest.sim.sensors import SensorGeometry, SensorNoise
from tcpest.sim.simulate import run_simulation, uses_axes3

POSE1 = np.radians([10, -10, -10, -10])
QUIET = SimParams(disturbance=DisturbanceParams(amplitude=0.0))
SAMPLES = Path(__file__).resolve().parents[2] / "sample_logs"


@pytest.fixture(scope="module")
def boom():
    return load_boom(None)


def _fd(f, t, w):
    return sum(c * np.asarray(f(t + (k - 4) * H), float) for k, c in enumerate(w))


def test_sensor_model_matches_the_3d_rigid_boom_oracle(boom):
    """Same trajectory (locked elastic coordinates, moving joints, slews, joint 1 2.5 m from the
    slewing axis, IMUs turned in and out of the plane): the same six axes of every IMU to 1e-6."""
    b = with_slew_axis_offset(boom, 2.5)
    rng = np.random.default_rng(4)
    off, roll, yaw = (rng.uniform(-3, 3, 5) for _ in range(3))  # deg, the last the TCP IMU
    sens = SensorParams(mounting_offsets_deg=tuple(off[:4]), tcp_mounting_offset_deg=off[4],
                        mounting_roll_deg=tuple(roll[:4]), tcp_mounting_roll_deg=roll[4],
                        mounting_yaw_deg=tuple(yaw[:4]), tcp_mounting_yaw_deg=yaw[4])
    model = BoomModel(b, replace(QUIET, sensors=sens))
    geo = SensorGeometry(model, axes3=True)
    th0, amp, freq = np.array([0.6, 0.2, -0.1, -0.4]), np.array([0.1, 0.15, 0.2, 0.3]), \
        np.array([0.2, 0.35, 0.5, 0.7])
    theta = joint_sines(th0, amp, freq)
    psi = erf_slews([(1.0, 4.0, 0.2), (6.0, 8.0, -0.15)], width=0.7)
    t = np.linspace(0.0, 9.0, 181)
    log = slewing_rigid_log(b, t, theta, psi, axis_offset=2.5, offsets=np.radians(off),
                            roll=np.radians(roll), yaw=np.radians(yaw))
    w = 2 * np.pi * freq
    arg = w * t[:, None]
    th, thd, thdd = theta(t), amp * w * np.cos(arg), -amp * w * w * np.sin(arg)
    om, om_dot = _fd(psi, t, D1) / H, _fd(psi, t, D2) / H ** 2
    assert np.max(np.abs(om)) > 0.19 and np.max(np.abs(thd)) > 0.1
    rel = lambda a: np.diff(a, prepend=0.0, axis=1)  # relative joint angles phi_i
    got = {k: [] for k in ("f_xi", "f_zeta", "f_n", "omega_xi", "omega_zeta", "omega")}
    zero = np.zeros(8)
    for k in range(t.size):
        q, qd, qdd = (np.concatenate([rel(a[k:k + 1])[0], zero]) for a in (th, thd, thdd))
        fr = geo.frame(q, qd, qdd, (om[k], om_dot[k]))
        for name in got:
            got[name].append(getattr(fr, name))
    cols = log.columns()
    for name, vals in got.items():
        vals = np.array(vals)
        ref = np.column_stack([cols[f"imu{i}_{name}"] for i in range(1, 5)] + [cols[f"tcp_{name}"]])
        assert np.ptp(ref) > 0.05
        np.testing.assert_allclose(vals, ref, rtol=0, atol=1e-6, err_msg=name)


def test_oracle_without_slews_is_the_planar_rigid_boom_log(boom):
    """The 3D oracle with psi = 0 gives the planar channels of tcpest.sim.rigid's closed forms
    (analytic accelerations of the chain) and nothing on the out-of-plane axes."""
    from tcpest.sim.rigid import rigid_boom_log, sine_motion
    t = np.linspace(0.0, 4.0, 81)
    th0, amp, freq = np.array([0.6, 0.2, -0.1, -0.4]), np.array([0.1, 0.2, 0.3, 0.2]), \
        np.array([0.3, 0.4, 0.6, 0.9])
    ref = rigid_boom_log(boom, t, *sine_motion(t, th0, amp, freq), tcp_omega=True)
    log = slewing_rigid_log(boom, t, joint_sines(th0, amp, freq), lambda x: 0.0 * x)
    for name, v in ref.columns().items():
        np.testing.assert_allclose(log.columns()[name], v, rtol=0, atol=1e-7, err_msg=name)
    for name in ("f_n", "omega_xi", "omega_zeta", "tcp_f_n"):
        assert np.max(np.abs(getattr(log, name))) < 1e-7


def test_flexible_boom_tcp_imu_sees_the_turning_frame(boom):
    """A slewing flexible boom at 1 kHz: the TCP IMU's specific force in boom axes is
    R(theta)^T (r_dd - Omega^2 r x0 + g y0) in the plane and -(r dOmega/dt + 2 Omega x_dot) along
    n, from second differences of the log's own truth; the gyros read (Omega sin theta,
    Omega cos theta) on the in-plane axes."""
    b = with_slew_axis_offset(boom, 3.0)
    p = replace(QUIET, sensors=SensorParams(fs=1000.0))
    out = run_simulation(b, POSE1, 2.5, control="none", params=p, actuators="ideal",
                         slew=SlewProfile((Slew(0.2, 0.2, 0.6, 0.5),)))
    log = out.log
    h, tr = log.dt, log.truth
    c2 = np.array([1 / 90, -3 / 20, 3 / 2, -49 / 18, 3 / 2, -3 / 20, 1 / 90]) / h ** 2
    c1 = np.array([-1 / 60, 3 / 20, -3 / 4, 0, 3 / 4, -3 / 20, 1 / 60]) / h
    d2 = lambda y: np.convolve(y, c2[::-1], mode="valid")
    d1 = lambda y: np.convolve(y, c1[::-1], mode="valid")
    x, y, th = tr["true_x_tcp"], tr["true_y_tcp"], tr["true_theta_tcp"]
    om = tr["true_slew_rate"]
    r = x + 3.0
    inner = slice(3, -3)
    fx, fz = specific_force(th[inner], d2(x) - om[inner] ** 2 * r[inner], d2(y))
    scale = np.max(np.abs(d2(y))) + np.max(om ** 2 * r)
    assert np.ptp(d2(y)) > 0.5  # the slew sets the boom vibrating
    assert np.max(np.abs(log.tcp_f_xi[inner] - fx)) < 2e-4 * scale
    assert np.max(np.abs(log.tcp_f_zeta[inner] - fz)) < 2e-4 * scale
    f_n = -(r[inner] * d1(om) + 2 * om[inner] * d1(x))
    assert np.ptp(f_n) > 3.0
    assert np.max(np.abs(log.tcp_f_n[inner] - f_n)) < 2e-4 * np.max(np.abs(f_n))
    np.testing.assert_allclose(log.omega_xi, om[:, None] * np.sin(log.true_theta()), atol=1e-12)
    np.testing.assert_allclose(log.tcp_omega_zeta, om * np.cos(th), atol=1e-12)
    np.testing.assert_allclose(tr["true_slew_angle"][-1], 0.2 * (0.6 + 0.5), rtol=1e-12)


def test_which_runs_carry_the_out_of_plane_axes(boom):
    slew = SlewProfile((Slew(0.1, 0.1, 0.1, 0.1),))
    plain, rolled = SensorParams(), SensorParams(tcp_mounting_roll_deg=2.0)
    assert uses_axes3("auto", slew, plain, 4) and uses_axes3("auto", None, rolled, 4)
    assert not uses_axes3("auto", None, plain, 4) and not uses_axes3("planar", slew, rolled, 4)
    assert uses_axes3("3", None, plain, 4)
    with pytest.raises(UsageError, match="choose one of auto, planar, 3"):
        uses_axes3("2", None, plain, 4)
    log = run_simulation(boom, POSE1, 0.5, control="none", params=QUIET, slew=slew,
                         imu_axes="planar").log
    assert not log.has_axes3 and log.tcp_f_n is None
    assert {"true_slew_rate", "true_slew_angle"} <= set(log.truth)
    assert log.meta.attrs["slews"] == [[0.1, 0.1, 0.1, 0.1]]


def test_planar_channels_do_not_change_with_the_out_of_plane_axes(boom):
    """Realistic sensors: a run with imu_axes "3" has the same planar channels, bit for bit, as
    the planar run (their noise comes from a generator of their own); a slewing run equals them
    up to its first slew."""
    p = replace(SimParams(), sensors=replace(REALISTIC_SENSORS, accel_lowpass=5.0))
    run = lambda **kw: run_simulation(boom, POSE1, 1.0, control="damping+pd", params=p, seed=5,
                                      actuators="compliant", **kw).log
    planar, three = run(), run(imu_axes="3")
    slewing = run(slew=SlewProfile((Slew(0.5, 0.1, 0.1, 0.2),)))
    assert not planar.has_axes3 and three.has_axes3 and slewing.has_axes3
    for k, v in planar.columns().items():
        np.testing.assert_array_equal(three.columns()[k], v, err_msg=k)
    before = slice(0, 51)  # t <= 0.5 s
    for name in ("f_xi", "f_zeta", "omega", "tcp_f_xi", "tcp_omega"):
        np.testing.assert_array_equal(getattr(slewing, name)[before], getattr(planar, name)[before])
        assert not np.array_equal(getattr(slewing, name), getattr(planar, name))
    np.testing.assert_array_equal(slewing.f_n[before], three.f_n[before])


def test_regenerated_sample_log_is_bit_identical(tmp_path):
    """The first 2 s of sample_logs/pose1.csv regenerated with its own options
    (sample_logs/make_samples.sh) are the same numbers."""
    from tcpest.io import read_log
    from tcpest_cli.main import main
    out = tmp_path / "pose1.csv"
    assert main(["simulate", "pose", "--pose", "15,-10,-10,-10", "--duration", "2", "--control",
                 "damping", "--seed", "1", "--sensors", "realistic", "--extra", "basic",
                 "--compact", "--quiet", "--out", str(out)]) == 0
    new, old = read_log(out), read_log(SAMPLES / "pose1.csv").slice(slice(0, 201))
    assert new.n_samples == 201
    for k, v in old.columns().items():
        np.testing.assert_array_equal(new.columns()[k], v, err_msg=k)


def test_out_of_plane_noise_and_biases(boom):
    """f_n, omega_xi, omega_zeta get white noise of the configured std and a constant bias per
    IMU; the accelerometer low pass filters f_n like the in-plane axes."""
    model = BoomModel(boom, QUIET)
    fr = SensorGeometry(model, axes3=True).frame(model.static_state(POSE1), np.zeros(12),
                                                 np.zeros(12), (0.1, 0.0))
    sens = SensorParams(noise_f=0.05, noise_omega=0.01, gyro_bias=0.02, accel_bias=0.1,
                        tcp_accel_bias=0.2)
    noise = SensorNoise(5, 4, sens, 7, axes3=True)
    for _ in range(3):
        noise.apply(fr)
    f_n, w_xi, w_zeta = (np.array(v) for v in zip(*(noise.apply3(fr) for _ in range(20000))))
    for meas, ideal, std in ((f_n, fr.f_n, 0.05), (w_xi, fr.omega_xi, 0.01),
                             (w_zeta, fr.omega_zeta, 0.01)):
        e = meas - ideal
        np.testing.assert_allclose(np.std(e, axis=0), std, rtol=0.03)
        assert np.std(np.mean(e, axis=0)) > 20 * std / np.sqrt(e.shape[0])  # biases
    lp = SensorNoise(5, 4, SensorParams(noise_f=0.1, accel_lowpass=5.0), 3, axes3=True)
    f_lp = np.array([lp.apply3(fr)[0] for _ in range(20000)])
    a = 1 - np.exp(-2 * np.pi * 5.0 / 100.0)
    np.testing.assert_allclose(np.std(f_lp[100:] - fr.f_n, axis=0), 0.1 * np.sqrt(a / (2 - a)),
                               rtol=0.05)
