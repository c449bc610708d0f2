"""IMU mounting offsets in the simulated sensors and the still-poses calibration tour."""
from dataclasses import replace

import numpy as np
import pytest

from tcpest.boom import load_boom
from tcpest.conventions import theta_from_specific_force
from tcpest.errors import UsageError
from tcpest.sim.params import DisturbanceParams, SensorParams, SimParams
from tcpest.sim.scenarios import TOUR_K2, PoseTrajectory, generated_poses, get_scenario
from tcpest.sim.simulate import run_simulation

POSE1 = np.radians([10, -10, -10, -10])
OFFSETS = (0.3, -0.2, 0.25, -0.15)


@pytest.fixture(scope="module")
def boom():
    return load_boom(None)


def _quiet(**sensors):
    return SimParams(disturbance=DisturbanceParams(amplitude=0.0),
                     sensors=replace(SensorParams(), **sensors))


def test_the_mounting_offset_appears_exactly_in_the_accelerometer_inclination(boom):
    """At rest theta_a = atan2(f_xi, f_zeta) is the true inclination plus the offset of each
    IMU (the TCP IMU's too); gyros, truth and the norm of the specific force are unchanged."""
    plain = run_simulation(boom, POSE1, 1.0, control="none", params=_quiet(), actuators="ideal")
    rot = run_simulation(boom, POSE1, 1.0, control="none", actuators="ideal",
                         params=_quiet(mounting_offsets_deg=OFFSETS, tcp_mounting_offset_deg=0.4))
    a, b = plain.log, rot.log
    np.testing.assert_allclose(theta_from_specific_force(b.f_xi, b.f_zeta) - b.true_theta(),
                               np.broadcast_to(np.radians(OFFSETS), b.f_xi.shape), atol=1e-9)
    np.testing.assert_allclose(theta_from_specific_force(b.tcp_f_xi, b.tcp_f_zeta)
                               - b.truth["true_theta_tcp"], np.radians(0.4), atol=1e-9)
    np.testing.assert_array_equal(b.omega, a.omega)
    np.testing.assert_array_equal(b.true_theta(), a.true_theta())
    np.testing.assert_allclose(np.hypot(b.f_xi, b.f_zeta), np.hypot(a.f_xi, a.f_zeta), rtol=1e-12)


def test_offsets_must_match_the_segments_and_be_finite(boom):
    from tcpest.sim.params import check_sim_params
    for bad in ((0.1, 0.2, 0.3), (0.1, float("nan"), 0.2, 0.3)):
        with pytest.raises(Exception, match="mounting_offsets_deg"):
            check_sim_params(_quiet(mounting_offsets_deg=bad), "b.toml", 4)


def test_the_trajectory_holds_each_pose_and_moves_rest_to_rest():
    traj = PoseTrajectory(((10, -10, 0, 0), (30, -20, 5, -5), (20, 0, -10, 10)), 5.0, (4.0, 3.0))
    assert traj.holds() == [(0.0, 5.0), (9.0, 14.0), (17.0, 22.0)] and traj.duration == 22.0
    for k, (a, b) in enumerate(traj.holds()):
        for t in np.linspace(a, b, 7):
            phi, rate = traj(t)
            np.testing.assert_allclose(np.degrees(phi), traj.poses_deg[k], atol=1e-12)
            assert np.all(rate == 0)
    # the moves: rate continuous (zero at both ends) and the integral of the rate is the move
    t = np.linspace(5.0, 9.0, 4001)
    rates = np.array([traj(x)[1] for x in t])
    assert np.abs(rates[[0, -1]]).max() < 1e-9
    travel = np.trapezoid(rates, t, axis=0)
    np.testing.assert_allclose(np.degrees(travel), np.subtract(traj.poses_deg[1],
                                                               traj.poses_deg[0]), atol=1e-5)


def test_generated_poses_are_distinct_and_clear_the_ground(boom):
    poses = np.array(generated_poses(boom, 8))
    theta = np.cumsum(poses, axis=1)
    assert len({tuple(p) for p in poses}) == 8
    assert np.min(np.abs(theta[:, None] - theta[None]).max(axis=2) + 99 * np.eye(8)) > 5.0
    y = boom.base_height + np.cumsum(np.asarray(boom.segment_lengths) *
                                     np.sin(np.radians(theta)), axis=1)
    assert y.min() >= 3.0
    sc = get_scenario("still-poses", 4, boom=boom, poses=8)
    assert sc.trajectory.poses_deg == tuple(tuple(p) for p in poses)
    with pytest.raises(UsageError, match="--poses"):
        get_scenario("paper-pose1", 4, poses=3)


def test_the_simulated_tour_is_still_in_its_holds(boom):
    """The flexible boom driven through 3 poses (ideal sensors, no pumping, the tour's joint
    position gain, the default joint rate): the lightly damped boom rings for several seconds
    after each move; over the last 4 s of each 12 s hold the inclinations stay within 0.5 deg
    and the rates within 0.5 deg/s, and averaged over them the accelerometer inclination is the
    truth (no mean translational acceleration): what the calibration averages."""
    sc = get_scenario("still-poses", 4, "20,-10,-10,-10;35,-25,-5,-15;15,5,-20,-5", boom=boom,
                      hold_s=12.0)
    traj = sc.trajectory
    params = _quiet()
    params = replace(params, control=replace(params.control, k2=TOUR_K2))  # as tcpest simulate
    out = run_simulation(boom, np.radians(sc.pose_deg), traj.duration, control="damping",
                         actuators="compliant", params=params, trajectory=traj)
    log = out.log
    for a, b in traj.holds():
        m = (log.t >= b - 4.0) & (log.t < b)
        assert np.abs(log.omega[m]).max() < np.radians(0.5)
        assert np.all(np.ptp(log.true_theta()[m], axis=0) < np.radians(0.5))
        th_a = theta_from_specific_force(log.f_xi[m], log.f_zeta[m]).mean(axis=0)
        np.testing.assert_allclose(th_a, log.true_theta()[m].mean(axis=0), atol=np.radians(0.005))


def test_mounting_offsets_option_needs_one_finite_angle_per_segment():
    from tcpest_cli.cmd_simulate import mounting_angles as mounting_offsets
    assert mounting_offsets("0.3,-0.2,0.25,-0.15", 4) == OFFSETS
    assert mounting_offsets(None, 4) is None
    for bad in ("0.3,-0.2,0.25", "0.3,x,0.25,0.1", "0.3,nan,0.25,0.1"):
        with pytest.raises(UsageError, match="--mounting-offsets"):
            mounting_offsets(bad, 4)
