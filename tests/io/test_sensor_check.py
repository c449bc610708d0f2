"""Per-IMU sensor-configuration check: gyro against the rate of its own accelerometer inclination,
and every accelerometer against the whole boom's kinematics.

Exact rigid-boom logs (tests/synth.py, tcpest.sim.field) with slow joint moves or pumping only,
the simulated flexible-boom sample logs (vibration only) and a closed-form fast hand-held IMU;
each correct, and with the wiring mistakes the check exists for (deg/s, flipped gyro, flipped
axes, swapped xi/zeta, upside down, mixed-up IMUs). An IMU is ok only when a test confirmed it.
"""
import json
import re
import math
import warnings
from pathlib import Path

import numpy as np
import pytest
import scipy.signal as ss

from io_fixtures import boom_n
from synth import rigid_boom_log, sine_motion
from tcpest.boom import load_boom
from tcpest.conventions import G
from tcpest.errors import InputError
from tcpest.io import read_log, write_log
from tcpest.io.checks import plausibility
from tcpest.io.sensor_check import check_imus
from tcpest.io.spectra import cross_spectra
from tcpest.log import LogMeta, SensorLog
from tcpest.sim.field import joint_move_log

REPO = Path(__file__).resolve().parents[2]
POSE1 = REPO / "sample_logs" / "pose1.csv"
DEG = 180.0 / math.pi


def _quiet(fn, *a, **kw):
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        out = fn(*a, **kw)
    return out, [str(w.message) for w in rec]


def moving_boom(fs=50.0, duration=120.0, seed=3):
    """Rigid default boom with slow joint moves (0.02 .. 0.05 Hz, 0.1 .. 0.2 rad) and MEMS noise."""
    boom = load_boom(None)
    t = np.arange(int(duration * fs)) / fs
    th, thd, thdd = sine_motion(t, [0.5, 0.1, -0.2, -0.3], [0.2, 0.15, 0.1, 0.12],
                                [0.02, 0.03, 0.045, 0.05])
    return rigid_boom_log(boom, t, th, thd, thdd, gyro_bias=0.004, noise_f=0.02,
                          noise_omega=0.002, seed=seed, tcp_omega=True)


def mutate(log, imu=None, **how):
    """Copy of ``log`` with columns rewired: gyro scale/sign, xi/zeta flips or swap, on one
    segment IMU (1-based, or "tcp") or on all (imu=None)."""
    cols = {k: v.copy() for k, v in log.columns().items()}
    idx = range(1, log.n_segments + 1) if imu is None else [imu]
    for i in idx:
        i = "tcp" if i == "tcp" else f"imu{i}"
        fx, fz, w = cols[f"{i}_f_xi"], cols[f"{i}_f_zeta"], cols[f"{i}_omega"]
        if how.get("swap"):
            fx, fz = fz, fx
        fx = -fx if how.get("xi") else fx
        fz = -fz if how.get("zeta") else fz
        w = w * how.get("gyro", 1.0)
        cols[f"{i}_f_xi"], cols[f"{i}_f_zeta"], cols[f"{i}_omega"] = fx, fz, w
    if imu is None and "tcp_omega" in cols:
        cols["tcp_omega"] = cols["tcp_omega"] * how.get("gyro", 1.0)
    return SensorLog.from_columns(cols, LogMeta(source="mutated.csv", dt=log.dt, format="csv"))


def by_imu(log, boom=None):
    return {c.imu: c for c in check_imus(log, boom=boom)}


def swap_gyros(log, a, b):
    """Copy of ``log`` with the gyro columns of segment IMUs a and b exchanged."""
    cols = {k: v.copy() for k, v in log.columns().items()}
    cols[f"imu{a}_omega"], cols[f"imu{b}_omega"] = cols[f"imu{b}_omega"], cols[f"imu{a}_omega"]
    return SensorLog.from_columns(cols, LogMeta(source="swapped.csv", dt=log.dt, format="csv"))


# ---- joint moves (rigid boom, exact kinematics) --------------------------------------------

def test_joint_moves_measure_gain_one_and_the_mistakes():
    log = moving_boom()
    ok = by_imu(log)
    for role in ("seg1", "seg2", "seg3", "seg4", "tcp"):
        c = ok[role]
        assert c.verdict == "ok" and c.band_name == "joint moves", (role, c.message)
        assert c.gain == pytest.approx(1.0, abs=0.15) and c.coherence > 0.9
    deg = by_imu(mutate(log, gyro=DEG))
    assert all(deg[r].finding == "deg/s" and deg[r].verdict == "error" for r in deg if r != "tcp")
    assert deg["seg2"].gain == pytest.approx(57.3, rel=0.15)
    rad = by_imu(mutate(log, gyro=1 / DEG))
    assert rad["seg3"].finding == "rad/s" and rad["seg3"].gain == pytest.approx(1 / 57.3, rel=0.15)
    for how in ({"gyro": -1.0}, {"xi": True}, {"zeta": True}, {"swap": True}):
        res = by_imu(mutate(log, imu=2, **how))
        assert res["seg2"].verdict == "error" and res["seg2"].finding == "sign", how
        assert res["seg2"].gain == pytest.approx(-1.0, abs=0.2)
        assert all(res[r].verdict == "ok" for r in ("seg1", "seg3", "seg4")), how


def test_gyro_of_another_imu_is_a_gain_warning():
    log = moving_boom()
    cols = log.columns()
    cols["imu2_omega"], cols["imu4_omega"] = cols["imu4_omega"].copy(), cols["imu2_omega"].copy()
    res = by_imu(SensorLog.from_columns(cols, LogMeta(source="mixed.csv", dt=log.dt)))
    for role in ("seg2", "seg4"):
        assert res[role].verdict == "warning" and res[role].finding == "no-coherence"
        assert "another IMU" in res[role].message and res[role].band_name == "joint moves"
    assert res["seg1"].verdict == res["seg3"].verdict == "ok"


def test_static_log_has_no_verdict_and_no_warning():
    log = moving_boom()
    cols = {k: (np.full_like(v, v[0]) + 0.02 * np.random.default_rng(1).standard_normal(v.shape)
                if k.endswith(("_f_xi", "_f_zeta")) else
                0.002 * np.random.default_rng(2).standard_normal(v.shape) if k.endswith("_omega")
                else v) for k, v in log.columns().items()}
    static = SensorLog.from_columns(cols, LogMeta(source="static.csv", dt=log.dt))
    assert {c.verdict for c in check_imus(static)} == {"no-verdict"}
    # noise alone: the wiring that predicts least would fit best; no finding from that
    assert {c.verdict for c in check_imus(static, boom=load_boom(None))} == {"no-verdict"}
    warns = plausibility(static)
    assert not [w for w in warns if "IMU" in w or "gyro" in w]


def test_dead_channels_never_raise():
    """A constant accelerometer, a gyro stuck at 0, all gyros at 0: verdicts, no exception."""
    log, boom = joint_move_log(duration=80.0, moves=False, seed=6)
    cols = log.columns()
    cols["imu2_f_xi"] = np.full_like(cols["imu2_f_xi"], 1.5)
    cols["imu3_omega"] = np.zeros_like(cols["imu3_omega"])
    dead = SensorLog.from_columns(cols, LogMeta(source="dead.csv", dt=log.dt))
    res = by_imu(dead, boom)
    assert res["seg3"].verdict != "ok" and res["seg1"].verdict == "ok"
    for k in cols:
        if k.endswith("_omega"):
            cols[k] = np.zeros_like(cols[k])
    res = check_imus(SensorLog.from_columns(cols, LogMeta(source="zero.csv", dt=log.dt)), boom=boom)
    assert {c.verdict for c in res} <= {"no-verdict", "warning"}


# ---- vibration only: the pumping sample log --------------------------------------------------

@pytest.fixture(scope="module")
def pose1():
    return read_log(POSE1)


def test_sample_log_is_confirmed_by_the_boom_kinematics(pose1):
    res = check_imus(pose1, boom=load_boom(None))
    assert [c.verdict for c in res] == ["ok"] * 5
    assert res[0].band_name == "vibration" and "segment 1 turns about a joint" in res[0].message
    for c in res[1:]:
        assert c.band_name == "kinematics" and 0.8 < c.gain < 1.25, (c.imu, c.message)
        assert c.kinematics["margin"] > 2 and c.kinematics["fit"] > 0.8 and not c.kinematics["found"]
    log = read_log(POSE1)  # no boom file: the default boom's geometry, the one it was made with
    assert [c["verdict"] for c in log.meta.sensor_check] == ["ok"] * 5
    assert [c["gain"] for c in log.meta.sensor_check] == pytest.approx([c.gain for c in res])
    json.dumps(log.meta.sensor_check, allow_nan=False)  # JSON-ready
    assert not [w for w in log.meta.warnings if "gyro" in w or "sign" in w]


def test_without_geometry_an_outer_segment_in_pure_vibration_is_never_ok(pose1):
    """The vibration band sees the gyro's magnitude, not its sign: no verdict, also when the
    sign is wrong (the OK this check used to print for a flipped outer gyro)."""
    for log in (pose1, mutate(pose1, imu=3, gyro=-1.0)):
        res = by_imu(log)
        assert res["seg1"].verdict == "ok"  # segment 1's own sign rule
        for role in ("seg2", "seg3", "seg4", "tcp"):
            c = res[role]
            assert c.verdict == "no-verdict" and c.band_name == "vibration", (role, c.message)
            assert "needs the boom's geometry" in c.message and 0.1 < c.gain < 2.2


def test_flipped_outer_gyro_in_pure_vibration_is_found_by_the_boom_kinematics():
    """The finding: seg3 only vibrates (no joint moves); its flipped gyro was called ok."""
    log, boom = joint_move_log(duration=150.0, moves=False, seed=2)
    ok = by_imu(log, boom)
    assert [c.verdict for c in ok.values()] == ["ok"] * 4
    assert all(c.band_name == "kinematics" and c.gain == pytest.approx(1, abs=0.15)
               for c in list(ok.values())[1:])
    for imu in (2, 3, 4):
        res = by_imu(mutate(log, imu=imu, gyro=-1.0), boom)
        c = res[f"seg{imu}"]
        assert (c.verdict, c.finding, c.band_name) == ("error", "sign", "kinematics"), c.message
        assert f"seg{imu} gyro's sign flipped" in c.message
        assert all(r.verdict == "ok" for role, r in res.items() if role != f"seg{imu}")


def test_flipped_outer_gyro_of_the_flexible_sample_log_is_refused(tmp_path, pose1):
    p = tmp_path / "seg3.csv"
    write_log(mutate(pose1, imu=3, gyro=-1.0), p)
    with pytest.raises(InputError) as exc:
        read_log(p, boom=load_boom(None))
    msg = str(exc.value)
    assert msg.startswith(f"{p}: IMU seg3 (imu3_f_xi, imu3_f_zeta, imu3_omega)") and "\n" not in msg
    assert "the seg3 gyro's sign flipped" in msg and "fix the column wiring" in msg
    # without a boom file the geometry is only the default boom's: a warning, not a refusal
    log, warns = _quiet(read_log, p)
    seg3 = log.meta.sensor_check[2]
    assert (seg3["verdict"], seg3["finding"]) == ("warning", "sign")
    assert any("IMU seg3" in w and "default boom (pass --boom)" in w for w in warns)


def test_field_sample_with_a_flipped_seg3_gyro_is_refused_naming_its_boom_file_entry(tmp_path):
    """The finding as met: the field-like pumping recording (a rosbag2 folder; seg3 only
    vibrates) read with a boom file whose seg3 gyro axis has the wrong sign."""
    text = (REPO / "sample_logs" / "field" / "boom.toml").read_text()
    seg3 = text.index('role = "seg3"')
    end = text.index("[[imu]]", seg3)
    assert 'omega = "-y"' in text[seg3:end]
    p = tmp_path / "boom.toml"
    p.write_text(text[:seg3] + text[seg3:end].replace('omega = "-y"', 'omega = "+y"') + text[end:])
    with pytest.raises(InputError) as exc:
        read_log(REPO / "sample_logs" / "field" / "pump", load_boom(p))
    msg = str(exc.value)
    assert "IMU seg3" in msg and "topic /boom/seg3/imu" in msg and "\n" not in msg
    assert "the seg3 gyro's sign flipped" in msg
    assert "fix the omega/xi/zeta signs of [[imu]] seg3 in the boom file" in msg
    log = read_log(REPO / "sample_logs" / "field" / "pump", load_boom(REPO / "sample_logs" / "field" / "boom.toml"))
    assert [c["verdict"] for c in log.meta.sensor_check] == ["ok"] * 5


@pytest.mark.parametrize("how, name", [({"xi": True}, "xi flipped"),
                                       ({"zeta": True}, "zeta flipped"),
                                       ({"swap": True}, "xi/zeta swapped"),
                                       ({"xi": True, "zeta": True}, "upside down")])
def test_outer_accelerometer_axis_mistakes_are_named(pose1, how, name):
    res = by_imu(mutate(pose1, imu=3, **how), load_boom(None))
    c = res["seg3"]
    assert c.verdict == "error" and c.band_name == "kinematics", c.message
    assert c.finding == ("axes" if name == "upside down" else "sign")
    assert f"seg3 accelerometer {name}" in c.message
    assert [res[r].verdict for r in ("seg1", "seg2", "seg4", "tcp")] == ["ok"] * 4


def test_swapped_outer_gyros_are_named_and_the_tcp_sign_is_checked(pose1):
    boom = load_boom(None)
    res = by_imu(swap_gyros(pose1, 2, 4), boom)
    for role in ("seg2", "seg4"):
        assert (res[role].verdict, res[role].finding) == ("error", "swap"), res[role].message
        assert "the seg2 and seg4 gyros swapped" in res[role].message
    res = by_imu(mutate(pose1, imu="tcp", gyro=-1.0), boom)
    assert (res["tcp"].verdict, res["tcp"].finding) == ("error", "sign"), res["tcp"].message


def test_joint_moves_of_a_gyro_that_another_accelerometer_follows_better_are_no_verdict():
    """seg3 and seg4 move together (one time profile, 6 and 10 degrees): with their gyros
    mixed up each still follows its own accelerometer (gains 1.7 and 0.6, inside the ok range),
    but the other's follows with gain 1."""
    boom = load_boom(None)
    t = np.arange(0, 150, 0.02)
    prof = np.sin(2 * np.pi * 0.03 * t)
    dprof = 2 * np.pi * 0.03 * np.cos(2 * np.pi * 0.03 * t)
    ddprof = -(2 * np.pi * 0.03) ** 2 * prof
    amp = np.radians([0.0, 0.0, 6.0, 10.0])
    pose = np.array([0.6, 0.2, -0.1, -0.4])
    log = rigid_boom_log(boom, t, pose + amp * prof[:, None], amp * dprof[:, None],
                         amp * ddprof[:, None], noise_f=0.02, noise_omega=0.001, seed=5)
    ok = by_imu(log)
    assert ok["seg3"].verdict == ok["seg4"].verdict == "ok"
    res = by_imu(swap_gyros(log, 3, 4))
    for role, other in (("seg3", "seg4"), ("seg4", "seg3")):
        c = res[role]
        assert c.verdict == "no-verdict" and 0.5 < c.moves["gain"] < 2, c.message
        assert f"{other}'s accelerometer follows this gyro more closely" in c.message


def test_an_upside_down_accelerometer_is_never_ok():
    """Turned by 180 degrees (both axes flipped, gyro unchanged) gyro and accelerometer still
    agree: in joint moves alone that is no verdict; vibration lets the kinematics name it."""
    moving = moving_boom()
    c = by_imu(mutate(moving, imu=3, xi=True, zeta=True))["seg3"]
    assert c.verdict == "no-verdict" and c.moves["gain"] == pytest.approx(1, abs=0.15)
    assert "beyond vertical" in c.message
    log, boom = joint_move_log(duration=150.0, seed=3)  # joint moves and pumping
    c = by_imu(mutate(log, imu=3, xi=True, zeta=True), boom)["seg3"]
    assert (c.verdict, c.finding) == ("error", "axes") and "upside down" in c.message


def test_deg_per_s_on_a_vibration_only_log_is_an_error_naming_the_fix(tmp_path, pose1):
    p = tmp_path / "pose1_deg.csv"
    write_log(mutate(pose1, gyro=DEG), p)
    with pytest.raises(InputError) as exc:
        read_log(p)
    msg = str(exc.value)
    assert msg.startswith(f"{p}: gyro rates look like deg/s") and msg.endswith(
        "pass --gyro-units deg/s") and "\n" not in msg
    # about 57 (deg/s over rad/s), for the median and for seg1
    assert re.search(r"the gyros read (5\d|6\d|7\d)\.?\d*x the rate .*seg1 (5\d|6\d|7\d)", msg)
    back = read_log(p, gyro_units="deg/s")
    np.testing.assert_allclose(back.omega, pose1.omega, rtol=1e-12, atol=1e-15)
    # stated explicitly, the units are used and the disagreement is a warning
    log, warns = _quiet(read_log, p, gyro_units="rad/s")
    assert any("look like deg/s" in w and "read as rad/s as stated" in w for w in warns)
    assert [c["verdict"] for c in log.meta.sensor_check][:4] == ["warning"] * 4


@pytest.mark.parametrize("how, hint", [({"gyro": -1.0}, "the gyro sign is flipped"),
                                       ({"swap": True}, "the gyro sign is flipped"),
                                       ({"zeta": True}, "zeta axis is flipped")])
def test_first_segment_sign_mistakes_on_a_vibration_only_log(tmp_path, pose1, how, hint):
    p = tmp_path / "m.csv"
    write_log(mutate(pose1, imu=1, **how), p)
    with pytest.raises(InputError) as exc:
        read_log(p)
    msg = str(exc.value)
    assert msg.startswith(f"{p}: IMU seg1 (imu1_f_xi, imu1_f_zeta, imu1_omega)")
    assert "disagree in sign" in msg and hint in msg and "fix the column wiring" in msg
    assert "\n" not in msg
    log, warns = _quiet(read_log, p, sensor_check="warn")  # reported, not refused
    assert log.meta.sensor_check[0]["verdict"] == "error"
    assert any("IMU seg1" in w and "disagree in sign" in w for w in warns)


def test_ros2_messages_point_at_the_boom_file_mapping(tmp_path, pose1):
    from tcpest.io.mcap_ros2 import write_ros2_imu
    boom = load_boom(None)
    p = write_ros2_imu(tmp_path / "r.mcap", mutate(pose1, imu=1, gyro=-1.0), boom)
    with pytest.raises(InputError, match=r"topic /boom/seg1/imu\).*fix the omega/xi/zeta signs "
                                         r"of \[\[imu\]\] seg1 in the boom file"):
        read_log(p)


# ---- explicit units beat the heuristics ----------------------------------------------------

def hand_held(fs=100.0, duration=120.0, seed=4):
    """One IMU turned by hand in its plane about itself (no translation): theta(t) in closed form,
    f = g (sin theta, cos theta) + noise, omega = d theta/dt + noise; p99 |omega| about 12 rad/s."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(duration * fs)) / fs
    parts = [(0.6, 0.04, 0.0), (2.0, 0.4, 1.0), (1.2, 0.9, 2.0)]  # (amplitude rad, f Hz, phase)
    th = sum(a * np.sin(2 * np.pi * f * t + p) for a, f, p in parts)
    w = sum(a * 2 * np.pi * f * np.cos(2 * np.pi * f * t + p) for a, f, p in parts)
    cols = {"t": t, "imu1_f_xi": G * np.sin(th) + 0.02 * rng.standard_normal(t.size),
            "imu1_f_zeta": G * np.cos(th) + 0.02 * rng.standard_normal(t.size),
            "imu1_omega": w + 0.002 * rng.standard_normal(t.size)}
    return SensorLog.from_columns(cols, LogMeta(source="hand.csv", dt=1 / fs))


def test_fast_rad_per_s_motion_is_read_as_rad_per_s(tmp_path):
    log = hand_held()
    assert 11.0 < np.percentile(np.abs(log.omega), 99) < 13.0
    p = tmp_path / "hand.csv"
    write_log(log, p)
    back, warns = _quiet(read_log, p)  # units not stated: the consistency check settles it
    assert back.meta.sensor_check[0]["verdict"] == "ok"
    assert any("fast for a boom, but the gyros agree" in w for w in warns)
    back, warns = _quiet(read_log, p, gyro_units="rad/s")
    np.testing.assert_array_equal(back.omega, log.omega)
    q = tmp_path / "hand_deg.csv"
    write_log(mutate(log, gyro=DEG), q)
    with pytest.raises(InputError, match="gyro rates look like deg/s"):
        read_log(q)
    back, warns = _quiet(read_log, q, gyro_units="deg/s")
    np.testing.assert_allclose(back.omega, log.omega, rtol=1e-12, atol=1e-15)


def test_magnitude_heuristic_alone_still_decides_without_a_verdict(tmp_path):
    """A short log (no verdict from the consistency check) with p99 |omega| 17 'rad/s' that
    would be 0.3 rad/s in deg/s: refused unless the units are stated."""
    log = hand_held(duration=8.0)
    cols = log.columns()
    cols["imu1_omega"] = 17.0 * np.sin(cols["t"])
    p = tmp_path / "short.csv"
    write_log(SensorLog.from_columns(cols, LogMeta(source="s")), p)
    with pytest.raises(InputError, match=r"look like deg/s \(p99 \|omega\| = 1[67]"):
        read_log(p)
    _, warns = _quiet(read_log, p, gyro_units="rad/s")
    assert any("implausible for a boom" in w for w in warns)


# ---- synthetic logs of the other tests -----------------------------------------------------

@pytest.mark.parametrize("n", [1, 3, 4, 5])
def test_nothing_fires_on_the_synthetic_rigid_logs(n):
    from io_fixtures import make_log
    boom = boom_n(n) if n != 4 else load_boom(None)
    log = make_log(boom, n=6000, noise=0.01)
    assert {c.verdict for c in check_imus(log)} <= {"ok", "no-verdict"}
    assert {c.verdict for c in check_imus(log, boom=boom)} <= {"ok", "no-verdict"}


@pytest.mark.parametrize("fs", [30.0, 100.0 / 1.0001])
def test_long_log_analyses_its_most_active_stretch_at_any_rate(fs):
    """A log longer than the analysed span is cut to its most active stretch, also when a 10 s
    block is not a whole number of every-8th-sample strides (30 Hz: 300 samples; a 3 h 100 Hz
    recording whose median period rounds 10 s to 999 samples)."""
    from tcpest.io.sensor_check import MAX_SECONDS, analysis_pieces
    log = moving_boom(fs=fs, duration=40.0)
    n = len(log.t)
    t = np.arange(int(3 * MAX_SECONDS * fs)) / fs
    cols = {k: np.resize(v, t.shape) for k, v in log.columns().items()}
    cols["t"] = t
    quiet = t < 1.5 * MAX_SECONDS  # gyros silent over the first half: the active half is chosen
    for k in cols:
        if k.endswith("_omega"):
            cols[k] = np.where(quiet, 0.0, cols[k])
    long = SensorLog.from_columns(cols, LogMeta(source="long.csv", dt=1.0 / fs))
    (sl,) = analysis_pieces(long)
    assert sl.stop - sl.start == int(MAX_SECONDS / long.dt) and t[sl.start] >= 1.5 * MAX_SECONDS - 10.0
    res = check_imus(long)  # the quiet half would leave every IMU without a verdict
    assert n and {c.verdict for c in res} <= {"ok", "no-verdict"}
    assert sum(c.verdict == "ok" and c.band_name == "joint moves" for c in res) >= 4
