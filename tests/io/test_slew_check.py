"""Slewing in the sensor check (tcpest.io.slew_check): a slew named from the in-plane gyro axes
and removed before the per-IMU tests, the axes of an IMU that disagree, the centripetal
signature of a planar log.

The simulator's slewing pair (tcpest.sim.slewing.slewing_pair: the same run with and without
slews) for the whole check, and the rigid slewing boom of tests/slew_synth.py
(independent of tcpest's simulator and estimators) for the exact numbers.
"""
import dataclasses
import math
import warnings

import numpy as np
import pytest

from slew_synth import ramp_slews, slewing_rigid_log
from slew_synth import static as held
from tcpest.conventions import G
from tcpest.boom import SlewTable, load_boom
from tcpest.errors import InputError
from tcpest.io.checks import plausibility
from tcpest.io.sensor_check import check_log
from tcpest.io.slew_check import AGREE, recognise_slew
from tcpest.log import AXES3, LogMeta, SensorLog

BOOM = dataclasses.replace(load_boom(None), kinematics="rigid", slew_axis_offset=1.5)
FS = 50.0
SLEWS = [(15.0, 3.0, 12.0, 0.15), (50.0, 3.0, 12.0, -0.2)]  # (t_start, ramp, hold, rate)


def columns_log(log, source="log.csv", drop=(), **change) -> SensorLog:
    """``log`` through its canonical columns: without the columns ending in ``drop``, with
    ``change`` = {column: function of the column}."""
    cols = {k: v.copy() for k, v in log.columns().items()
            if not any(k.endswith(f"_{d}") for d in drop)}
    for k, f in change.items():
        cols[k] = f(cols[k])
    return SensorLog.from_columns(cols, LogMeta(source=source, dt=log.dt, format="csv"))


def planar(log, **change) -> SensorLog:
    """What planar IMUs would have recorded: ``log`` without its 3-axis channels."""
    return columns_log(log, "planar.csv", AXES3, **change)


def read_checks(log, boom, **kw):
    """(warnings, per-IMU checks, slew record) of the ingest checks of ``log``."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        warns = plausibility(log, boom=boom, **kw)
    return warns, {c["imu"]: c for c in log.meta.sensor_check}, log.meta.attrs["slew_check"]


def static(duration=90.0, pose=(0.6, 0.2, -0.1, -0.4), slews=SLEWS, **kw) -> SensorLog:
    """The closed-form rigid boom held in ``pose`` while it slews (``slews``)."""
    t = np.arange(int(duration * FS)) / FS
    psi = ramp_slews([(t0, rate, hold, ramp) for t0, ramp, hold, rate in slews]) if slews else None
    return slewing_rigid_log(BOOM, t, held(pose), psi, **kw)


# ---- the simulator's slewing pair: the whole check ----------------------------------------

@pytest.fixture(scope="module")
def pair():
    """A steep boom (70, -20, -20, -20 deg), pumping and damped, for 60 s with slews of 0.15
    and -0.2 rad/s; the same run without them; 3-axis IMUs, realistic MEMS sensors."""
    from tcpest.sim.params import REALISTIC_SENSORS, sim_params_for_boom
    from tcpest.sim.scenarios import Slew, SlewProfile
    from tcpest.sim.slewing import slewing_pair
    boom = load_boom(None)
    params = dataclasses.replace(sim_params_for_boom(boom), sensors=REALISTIC_SENSORS)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        on, off = slewing_pair(boom, np.radians([70, -20, -20, -20]), 60.0,
                               SlewProfile((Slew(12.0, 0.15, 8.0), Slew(32.0, -0.2, 8.0))),
                               params=params, seed=5, control="damping")
    return boom, on, off


def test_slewing_3axis_log_has_no_false_finding_and_the_slew_is_named(pair):
    """Before, the joint-move test saw the centripetal tilt of every accelerometer inclination
    and warned "a scale error, or the gyro of another IMU" on seg2..tcp (gains 0.22 .. 0.44)."""
    boom, on, _ = pair
    warns, checks, slew = read_checks(columns_log(on), boom)
    assert warns == [] and {c["verdict"] for c in checks.values()} == {"ok"}
    (note,) = [f["message"] for f in slew["findings"]]
    assert note.startswith("log.csv: the boom slews: 0.2 rad/s at most") and "(--slew)" in note
    assert "the in-plane gyro axes of all 5 IMUs agree on one rotation about the vertical" in note
    true = on.truth["true_slew_rate"]
    assert slew["max_abs_rate_rad_s"] == pytest.approx(np.abs(true).max(), abs=0.005)
    # slewing: the true rate above the threshold, widened by 1 s (slew_rate.MARGIN_S) per side
    assert slew["slewing_s"] == pytest.approx(np.sum(np.abs(true) > slew["threshold_rad_s"])
                                              * on.dt + 2 * 2 * 1.0, abs=1.5)
    assert slew["compensated"] and max(a["rel"] for a in slew["agreement"].values()) < 0.05


def test_planar_projection_gets_the_slewing_warning(pair):
    """The same log without its 3-axis channels: the accelerometer inclinations of all IMUs
    move with their horizontal radius; the warning names slewing, its size and what data would
    let tcpest compensate it, and blames no gyro."""
    boom, on, _ = pair
    warns, checks, slew = read_checks(planar(on), boom)
    (w,) = warns
    assert w.startswith("planar.csv: the accelerometer inclinations of all IMUs move together "
                        "with their horizontal distance from the slewing axis")
    for what in ("the boom probably slews", "3-axis gyros", "a turret IMU", "JointState",
                 "slew_rate / slew_angle column", "docs/slewing.md"):
        assert what in w
    sig = slew["signature"]
    assert sig["slewing"] and sig["fit"] > 0.95 and not sig["left_out"]
    assert sig["rate_rad_s"] == pytest.approx(0.2, rel=0.15)  # the larger slew
    assert all(c["verdict"] in ("ok", "no-verdict") for c in checks.values())
    assert all(c["moves"].get("slewing") for c in checks.values() if c["moves"])


def test_one_miswired_imu_does_not_hide_the_slews_of_the_others(pair):
    """The planar slewing log with seg3's xi axis flipped: its residual is its own (all IMUs
    together fit worse than noise), the other four still share one -atan(Omega^2 r / g); the
    mistake is found and the warning names slewing for all IMUs but seg3."""
    boom, on, _ = pair
    with pytest.raises(InputError, match=r"IMU seg3 .*the seg3 accelerometer xi flipped"):
        read_checks(planar(on, imu3_f_xi=lambda f: -f), boom)
    warns, checks, slew = read_checks(planar(on, imu3_f_xi=lambda f: -f), boom,
                                      sensor_check="warn")
    sig = slew["signature"]
    assert sig["slewing"] and sig["left_out"] == ["seg3"] and sig["fit_all"] < 0.5
    assert [w for w in warns if "of all IMUs but seg3 move together" in w]
    assert checks["seg3"]["finding"] == "sign" and checks["seg3"]["verdict"] == "error"


def test_the_pair_without_slewing_gets_neither(pair):
    boom, _, off = pair
    for log in (columns_log(off), planar(off)):
        warns, checks, slew = read_checks(log, boom)
        assert warns == [] and {c["verdict"] for c in checks.values()} == {"ok"}
        assert slew["findings"] == [] and not slew.get("slewing")
        assert not slew["signature"]["slewing"] and slew["signature"]["score"] < 0.8


def test_a_flipped_gyro_that_also_slews_is_still_found(pair):
    boom, on, _ = pair
    log = columns_log(on, imu3_omega=lambda w: -w)
    with pytest.raises(InputError) as exc:
        read_checks(log, boom)
    msg = str(exc.value)
    assert msg.startswith("log.csv: IMU seg3") and "disagree in sign" in msg and "\n" not in msg
    _, checks, slew = read_checks(columns_log(on, imu3_omega=lambda w: -w), boom,
                                  sensor_check="warn")
    assert checks["seg3"]["finding"] == "sign" and slew["slewing"] and slew["compensated"]
    assert all(checks[r]["verdict"] == "ok" for r in ("seg1", "seg2", "seg4", "tcp"))


# ---- the closed-form slewing boom: the exact numbers ------------------------------------

def test_the_check_removes_the_centripetal_force_exactly():
    """Rigid boom held still (slew_axis_offset 1.5 m): inside the slews the accelerometer
    inclinations the per-IMU tests get are the true ones (they read atan(Omega^2 r / g), up to
    5 deg, less as recorded); outside they are the recorded ones."""
    log = static()
    sc = recognise_slew(log, BOOM)
    assert sc.info["compensated"] and sc.info["source"] == "gyros"
    slewing = np.abs(log.truth["true_slew_rate"]) > 0.01
    for i in range(log.n_segments):
        true = log.truth[f"true_theta{i + 1}"][slewing]
        raw = np.arctan2(log.f_xi[slewing, i], log.f_zeta[slewing, i])
        new = np.arctan2(sc.log.f_xi[slewing, i], sc.log.f_zeta[slewing, i])
        assert np.max(np.abs(raw - true)) > np.radians(0.5 if i == 0 else 1.5)
        np.testing.assert_allclose(new, true, atol=1e-7)
    x = np.cos(log.true_theta()[0]) @ np.array(BOOM.segment_lengths)  # the TCP's radius
    tilt = np.degrees(np.arctan(0.2 ** 2 * (1.5 + x) / G))
    tcp = np.degrees(np.arctan2(log.tcp_f_xi, log.tcp_f_zeta) - log.truth["true_theta4"])
    assert np.min(tcp) == pytest.approx(-tilt, rel=1e-3) and tilt > 4
    np.testing.assert_allclose(np.arctan2(sc.log.tcp_f_xi, sc.log.tcp_f_zeta)[slewing],
                               log.truth["true_theta4"][slewing], atol=1e-7)
    np.testing.assert_array_equal(sc.log.f_xi[~sc_mask(sc, log)], log.f_xi[~sc_mask(sc, log)])


def sc_mask(sc, log):
    """Where the check compensated: its slewing intervals."""
    m = np.zeros(log.n_samples, bool)
    for iv in sc.info["intervals"]:
        m |= (log.t >= iv["t_start"]) & (log.t <= iv["t_end"])
    return m


def test_in_plane_gyro_axes_that_disagree_are_named_and_left_out():
    """seg4's omega_xi with the wrong sign (it reads Omega cos(2 theta) about the vertical and
    Omega sin(2 theta) about x0): a warning names it, the slew rate and the compensation do
    without it."""
    log = static(noise_f=0.02, noise_omega=1e-3, seed=2)
    bad = columns_log(log, imu4_omega_xi=lambda w: -w)
    warns, _, slew = read_checks(bad, BOOM, sensor_check="warn")
    (w,) = [m for m in warns if "disagree with the rotation" in m]
    assert "in-plane gyro axes of seg4" in w and "imu4_omega_xi / _omega_zeta" in w
    assert slew["left_out"] == ["seg4"] and slew["agreement"]["seg4"]["rel"] > AGREE
    assert all(slew["agreement"][r]["rel"] < 0.05 for r in ("seg1", "seg2", "seg3", "tcp"))
    assert slew["max_abs_rate_rad_s"] == pytest.approx(0.2, abs=0.01)
    sc = recognise_slew(bad, BOOM)
    inside = np.abs(log.truth["true_slew_rate"]) > 0.05
    theta = [(sc.log.f_xi[:, i], sc.log.f_zeta[:, i], f"true_theta{i + 1}") for i in range(3)]
    for fx, fz, true in theta + [(sc.log.tcp_f_xi, sc.log.tcp_f_zeta, "true_theta4")]:
        err = (np.arctan2(fx, fz) - log.truth[true])[inside]  # compensated with the others' rate
        assert abs(np.mean(err)) < 3e-4, true  # the tilt removed (0.6 .. 4 deg), noise 2e-3 rad
    np.testing.assert_array_equal(sc.log.f_xi[:, 3], bad.f_xi[:, 3])  # seg4 as read


def test_the_signature_measures_the_slew_of_a_planar_log():
    """Planar closed-form log held still: one common coefficient on the radius explains the
    inclination residuals; the slew rate it implies is the true one."""
    log = static(noise_f=0.02, noise_omega=1e-3, seed=4, axes3=False)
    _, slew = check_log(log, boom=BOOM)
    sig = slew.info["signature"]
    assert slew.info["source"] is None
    assert sig["slewing"] and sig["fit"] > 0.99 and sig["rate_rad_s"] == pytest.approx(0.2, rel=0.1)
    still = static(noise_f=0.02, noise_omega=1e-3, seed=4, axes3=False, slews=())
    sig = check_log(still, boom=BOOM)[1].info["signature"]
    assert not sig["slewing"] and sig["score"] < 0.5


def test_gyros_a_factor_57_off_are_no_slew(pair):
    """Gyros read 57 times too small leave the boom's own motion as the residual, which grows
    with the radius too: the vibration band's gain says units, not slewing."""
    boom, _, off = pair
    log = planar(off, **{f"imu{i}_omega": (lambda w: w * math.pi / 180) for i in (1, 2, 3, 4)},
                 tcp_omega=lambda w: w * math.pi / 180)
    _, _, slew = read_checks(log, boom, sensor_check="warn")
    sig = slew["signature"]
    assert sig["score"] >= 1 and not sig["slewing"]  # the statistic alone would say slewing
    assert sig["gyro_scale_vibration"] < 1 / 13.7
    assert not [f for f in slew["findings"] if "probably slews" in f["message"]]


def test_the_accelerometer_medians_leave_the_slews_out():
    """Segment 4 pointing straight down, slewing 60 % of the time: the centripetal force makes
    its f_zeta negative while it slews (before: "mounted upside down"), never outside."""
    slews = [(5.0, 3.0, 20.0, 0.2), (40.0, 3.0, 20.0, -0.2)]
    log = static(75.0, pose=(0.6, 0.2, -0.1, -math.pi / 2), slews=slews, noise_f=0.02,
                 noise_omega=1e-3, seed=5)
    assert np.median(log.f_zeta[:, 3]) < -0.05 * G
    warns, _, slew = read_checks(log, BOOM, sensor_check="warn")
    assert slew["slewing"] and not [w for w in warns if "f_zeta" in w]


def test_a_missing_slew_channel_or_an_implausible_rate_is_recorded_not_raised():
    log = static(noise_f=0.02, noise_omega=1e-3, seed=6)
    column = dataclasses.replace(BOOM, slew=SlewTable(source="column"))
    sc = recognise_slew(log, column)
    assert sc.log is log and sc.info["source"] is None
    assert "slew_rate or slew_angle" in sc.info["reason"]
    deg = columns_log(log, **{f"imu{i}_omega_{a}": (lambda w: w * 180 / math.pi)
                              for i in (1, 2, 3, 4) for a in ("xi", "zeta")},
                      tcp_omega_xi=lambda w: w * 180 / math.pi,
                      tcp_omega_zeta=lambda w: w * 180 / math.pi)
    sc = recognise_slew(deg, BOOM)
    assert sc.log is deg and not sc.info["slewing"] and "gyro units?" in sc.info["reason"]


def test_info_prints_the_named_slew(tmp_path, capsys):
    from tcpest.io import write_log
    from tcpest_cli.main import main
    p = tmp_path / "slewing.csv"
    write_log(static(noise_f=0.02, noise_omega=1e-3, seed=7), p)
    assert main(["info", str(p)]) == 0
    out = capsys.readouterr().out
    (line,) = [x for x in out.splitlines() if x.startswith("  slewing: ")]
    assert f"{p}: the boom slews: 0.2 rad/s at most" in line
