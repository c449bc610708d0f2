"""ROS 2 Imu MCAP: vectorised CDR decode checked against mcap-ros2-support, axes, round trips."""
import warnings

import numpy as np
import pytest

from io_fixtures import boom_n, make_log
from tcpest.boom import boom_from_dict
from tcpest.errors import ConfigError, InputError
from tcpest.io import read_log
from tcpest.io.mcap_ros2 import IMU_MSGDEF, IMU_SCHEMA, decode_imu_payloads, encode_imu, write_ros2_imu


def _ros2_messages(path, topics=None):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        from mcap_ros2.reader import read_ros2_messages
        return list(read_ros2_messages(str(path), topics=topics, log_time_order=False))


def _imu_dict(sec, nsec, frame, gyro, acc):
    return {"header": {"stamp": {"sec": sec, "nanosec": nsec}, "frame_id": frame},
            "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
            "orientation_covariance": [-1.0] + [0.0] * 8,
            "angular_velocity": dict(zip("xyz", gyro)), "angular_velocity_covariance": [0.0] * 9,
            "linear_acceleration": dict(zip("xyz", acc)), "linear_acceleration_covariance": [0.0] * 9}


@pytest.mark.parametrize("frame", ["", "a", "imu", "seg1_imu", "a_longer_frame_id_x"])
def test_decode_matches_mcap_ros2_encoder(tmp_path, frame):
    """Payloads from mcap-ros2-support's own serializer decode to the same values (all paddings)."""
    from mcap_ros2.writer import Writer
    rng = np.random.default_rng(len(frame))
    n = 40
    gyro, acc = rng.standard_normal((n, 3)), rng.standard_normal((n, 3)) * 5
    sec = rng.integers(0, 2_000_000_000, n)
    nsec = rng.integers(0, 1_000_000_000, n)
    p = tmp_path / "ref.mcap"
    with open(p, "wb") as f:
        w = Writer(f)
        schema = w.register_msgdef(IMU_SCHEMA, IMU_MSGDEF)
        for k in range(n):
            w.write_message("/imu", schema, _imu_dict(int(sec[k]), int(nsec[k]), frame,
                                                       gyro[k].tolist(), acc[k].tolist()),
                            log_time=k, publish_time=k)
        w.finish()
    from mcap.reader import make_reader
    with open(p, "rb") as f:
        raw = [m.data for _, _, m in make_reader(f).iter_messages()]
    assert len(raw) == n
    stamp, g, a = decode_imu_payloads(raw)
    assert np.array_equal(stamp, sec * 1_000_000_000 + nsec)
    assert np.array_equal(g, gyro) and np.array_equal(a, acc)


@pytest.mark.parametrize("frame", ["", "tcp_imu", "seg10_imu"])
def test_encoder_decodes_with_mcap_ros2(tmp_path, frame):
    """Our encoder's payloads are decoded by mcap-ros2-support to the values we put in."""
    from mcap.writer import Writer
    rng = np.random.default_rng(2)
    n = 30
    gyro, acc = rng.standard_normal((n, 3)), rng.standard_normal((n, 3))
    ns = np.sort(rng.integers(0, 10 ** 18, n))
    p = tmp_path / "ours.mcap"
    with open(p, "wb") as f:
        w = Writer(f)
        w.start(profile="ros2")
        sid = w.register_schema(IMU_SCHEMA, "ros2msg", IMU_MSGDEF.encode())
        cid = w.register_channel("/imu", "cdr", sid)
        for k, d in enumerate(encode_imu(ns, gyro, acc, frame)):
            w.add_message(cid, k, d, k)
        w.finish()
    msgs = _ros2_messages(p)
    assert len(msgs) == n
    for k, m in enumerate(msgs):
        r = m.ros_msg
        assert r.header.frame_id == frame
        assert r.header.stamp.sec * 1_000_000_000 + r.header.stamp.nanosec == ns[k]
        assert [r.angular_velocity.x, r.angular_velocity.y, r.angular_velocity.z] == gyro[k].tolist()
        assert [r.linear_acceleration.x, r.linear_acceleration.y,
                r.linear_acceleration.z] == acc[k].tolist()
        assert r.orientation.w == 1.0 and r.orientation_covariance[0] == -1.0


def test_file_decode_matches_reference_decoder_per_message(tmp_path):
    boom = boom_n(3)
    log = make_log(boom, n=300)
    p = write_ros2_imu(tmp_path / "r.mcap", log, boom)
    msgs = _ros2_messages(p)
    by_topic = {}
    for m in msgs:
        r = m.ros_msg
        by_topic.setdefault(m.channel.topic, []).append(
            (r.header.stamp.sec * 1e9 + r.header.stamp.nanosec, r.linear_acceleration.x,
             r.linear_acceleration.z, -r.angular_velocity.y))
    back = read_log(p, boom)
    for i in range(3):
        ref = np.array(by_topic[f"/b/seg{i + 1}/imu"])
        assert np.array_equal(back.f_xi[:, i], ref[:, 1])
        assert np.array_equal(back.f_zeta[:, i], ref[:, 2])
        assert np.array_equal(back.omega[:, i], ref[:, 3])
        assert np.allclose(back.t, ref[:, 0] * 1e-9, rtol=0, atol=1e-9)
    ref = np.array(by_topic["/b/tcp/imu"])
    assert np.array_equal(back.tcp_f_xi, ref[:, 1]) and np.array_equal(back.tcp_omega, ref[:, 3])


@pytest.mark.parametrize("compression", ["zstd", "none"])
def test_round_trip_equals_source_arrays(tmp_path, compression):
    boom = boom_n(5)
    log = make_log(boom, n=800, t0=1.7e9)  # epoch-like stamps
    p = write_ros2_imu(tmp_path / "r.mcap", log, boom, compression=compression)
    back = read_log(p, boom)
    assert back.meta.format == "mcap-ros2" and back.n_segments == 5
    for name in ("f_xi", "f_zeta", "omega"):
        assert np.array_equal(getattr(back, name), getattr(log, name))
    assert np.array_equal(back.tcp_f_xi, log.tcp_f_xi) and np.array_equal(back.tcp_f_zeta, log.tcp_f_zeta)
    assert np.allclose(back.t, log.t, rtol=0, atol=1e-6)  # ns stamps; float64 at 1.7e9 s
    assert back.meta.gaps == [] and back.dt == pytest.approx(0.01)


def test_axis_mapping_from_boom_file(tmp_path):
    """Message vectors with known values land on (f_xi, f_zeta, omega) by the [[imu]] axes."""
    from mcap_ros2.writer import Writer
    boom = boom_from_dict({"boom": {"base_height": 3.0, "segment_lengths": [5.0, 5.0]}, "imu": [
        {"role": "seg1", "topic": "/s1", "xi": "-z", "zeta": "+x", "omega": "+y"},
        {"role": "seg2", "topic": "/s2", "xi": "+y", "zeta": "-x", "omega": "-z"}]})
    p = tmp_path / "ax.mcap"
    n = 50
    with open(p, "wb") as f:
        w = Writer(f)
        schema = w.register_msgdef(IMU_SCHEMA, IMU_MSGDEF)
        for k in range(n):
            for topic in ("/s1", "/s2"):
                w.write_message(topic, schema, _imu_dict(100, k * 10_000_000, "f",
                                                         [0.1, 0.2, 0.3], [1.5, 0.7, -9.6]),
                                log_time=k, publish_time=k)
        w.finish()
    log = read_log(p, boom)
    assert np.all(log.f_xi[:, 0] == 9.6) and np.all(log.f_zeta[:, 0] == 1.5)
    assert np.all(log.omega[:, 0] == 0.2)
    assert np.all(log.f_xi[:, 1] == 0.7) and np.all(log.f_zeta[:, 1] == -1.5)
    assert np.all(log.omega[:, 1] == -0.3)
    assert not log.has_tcp
    assert log.t[0] == pytest.approx(100.0) and log.dt == pytest.approx(0.01)


def test_boom_topics_missing_from_file(tmp_path):
    boom = boom_n(3)
    log = make_log(boom, n=100)
    p = write_ros2_imu(tmp_path / "r.mcap", log, boom)
    other = boom_from_dict({"boom": {"base_height": 3.0, "segment_lengths": [6.0] * 3}, "imu": [
        {"role": "seg1", "topic": "/b/seg1/imu"}, {"role": "seg2", "topic": "/x/seg2"},
        {"role": "seg3", "topic": "/x/seg3"}]}, source="my_boom.toml")
    with pytest.raises(InputError, match=r"r\.mcap: topics from the boom file not in the MCAP: "
                                         r"/x/seg2, /x/seg3 \(topics present: /b/seg1/imu, "
                                         r"/b/seg2/imu, /b/seg3/imu, /b/tcp/imu\); fix the \[\[imu\]\] "
                                         r"topics in my_boom\.toml"):
        read_log(p, other)


def test_boom_without_topic_for_a_segment(tmp_path):
    boom = boom_n(2)
    p = write_ros2_imu(tmp_path / "r.mcap", make_log(boom, n=50), boom)
    nt = boom_from_dict({"boom": {"base_height": 3.0, "segment_lengths": [6.0, 6.0]},
                         "imu": [{"role": "seg1", "topic": "/b/seg1/imu"}]}, source="nt.toml")
    with pytest.raises(ConfigError, match=r"nt\.toml: no \[\[imu\]\] topic for role\(s\) seg2"):
        read_log(p, nt)


def test_default_boom_topics(tmp_path):
    from tcpest.boom import load_boom
    default = load_boom(None)
    log = make_log(default, n=200)
    p = write_ros2_imu(tmp_path / "r.mcap", log, default)
    back = read_log(p)  # default boom maps /boom/seg{i}/imu
    assert back.n_segments == 4 and np.array_equal(back.f_xi, log.f_xi)
    assert back.meta.channel_info["roles"]["seg2"] == "/boom/seg2/imu"


def test_big_endian_cdr():
    """A CDR_BE payload (encapsulation 0x0000) decodes like its little-endian twin."""
    rng = np.random.default_rng(9)
    gyro, acc = rng.standard_normal((3, 3)), rng.standard_normal((3, 3))
    ns = np.array([5_000_000_123, 6_000_000_456, 7_999_999_999])
    le = encode_imu(ns, gyro, acc, "ab")
    be = []
    for p in le:
        b = bytearray(p)
        b[1] = 0  # CDR_BE
        for off, size in ((4, 4), (8, 4), (12, 4)):  # sec, nanosec, string length
            b[off:off + size] = b[off:off + size][::-1]
        block = 4 + (12 + 3 + 7) // 8 * 8
        for k in range(37):  # the double block
            o = block + 8 * k
            b[o:o + 8] = b[o:o + 8][::-1]
        be.append(bytes(b))
    s1, g1, a1 = decode_imu_payloads(le)
    s2, g2, a2 = decode_imu_payloads(be)
    assert np.array_equal(s1, ns) and np.array_equal(s2, ns)
    assert np.array_equal(g2, gyro) and np.array_equal(a2, acc)


# ---- the product writer (tcpest convert --to ros2) ------------------------------------------

ODD = {"boom": {"base_height": 3.0, "segment_lengths": [5.0, 5.0]}, "imu": [
    {"role": "seg1", "topic": "/s1", "xi": "-z", "zeta": "+x", "omega": "+y"},
    {"role": "seg2", "topic": "/s2", "xi": "+y", "zeta": "-x", "omega": "-z"},
    {"role": "tcp", "topic": "/tip", "xi": "+x", "zeta": "+z", "omega": "-y"}]}


def test_writer_inverts_the_reader_mapping_axis_by_axis(tmp_path):
    """Each IMU's xi/zeta/omega go to the message axes of its [[imu]] entry with their signs
    (checked with mcap-ros2-support's decoder); the out-of-plane axes are zero; read back exact."""
    boom = boom_from_dict(ODD)
    log = make_log(boom, n=200, tcp_omega=True)
    p = write_ros2_imu(tmp_path / "odd.mcap", log, boom)
    msgs = {}
    for m in _ros2_messages(p):
        msgs.setdefault(m.channel.topic, []).append(m.ros_msg)
    assert {m.channel.topic: m.schema.name for m in _ros2_messages(p)} == {
        "/s1": IMU_SCHEMA, "/s2": IMU_SCHEMA, "/tip": IMU_SCHEMA}
    s1, s2 = msgs["/s1"], msgs["/s2"]
    assert [r.linear_acceleration.z for r in s1] == (-log.f_xi[:, 0]).tolist()
    assert [r.linear_acceleration.x for r in s1] == log.f_zeta[:, 0].tolist()
    assert [r.linear_acceleration.y for r in s1] == [0.0] * 200
    assert [r.angular_velocity.y for r in s1] == log.omega[:, 0].tolist()
    assert {r.angular_velocity.x for r in s1} == {r.angular_velocity.z for r in s1} == {0.0}
    assert [r.linear_acceleration.y for r in s2] == log.f_xi[:, 1].tolist()
    assert [r.linear_acceleration.x for r in s2] == (-log.f_zeta[:, 1]).tolist()
    assert [r.angular_velocity.z for r in s2] == (-log.omega[:, 1]).tolist()
    stamps = [r.header.stamp.sec * 1_000_000_000 + r.header.stamp.nanosec for r in s1]
    assert stamps == np.round(log.t * 1e9).astype(np.int64).tolist()
    back = read_log(p, boom)
    for name in ("f_xi", "f_zeta", "omega", "tcp_f_xi", "tcp_f_zeta", "tcp_omega"):
        np.testing.assert_array_equal(getattr(back, name), getattr(log, name))
    np.testing.assert_allclose(back.t, log.t, rtol=0, atol=1e-9)


def test_tcp_without_gyro_round_trips_as_no_gyro(tmp_path):
    boom = boom_n(2)
    log = make_log(boom, n=100, tcp_omega=False)
    p = write_ros2_imu(tmp_path / "r.mcap", log, boom)
    tip = [m.ros_msg for m in _ros2_messages(p) if m.channel.topic == "/b/tcp/imu"]
    assert {r.angular_velocity_covariance[0] for r in tip} == {-1.0}  # ROS: "no estimate"
    back = read_log(p, boom)
    assert back.has_tcp and back.tcp_omega is None
    np.testing.assert_array_equal(back.tcp_f_zeta, log.tcp_f_zeta)


def test_truth_is_dropped_with_a_warning_or_kept_as_json_channels(tmp_path):
    boom = boom_n(3)
    log = make_log(boom, n=150)
    log.extra["strain1"] = np.linspace(0, 1, 150)
    notes = []
    p = write_ros2_imu(tmp_path / "a.mcap", log, boom, notes=notes)
    assert len(notes) == 1 and "6 truth/extra column(s) not written (strain1, true_theta1" in notes[0]
    assert "--with-truth" in notes[0]
    assert not read_log(p, boom).truth
    notes = []
    q = write_ros2_imu(tmp_path / "b.mcap", log, boom, with_truth=True, notes=notes)
    assert notes == []
    back = read_log(q, boom)
    assert back.meta.format == "mcap-ros2" and sorted(back.truth) == sorted(log.truth)
    for k, v in {**log.truth, **log.extra}.items():
        np.testing.assert_array_equal(back.columns()[k], v)
    # ROS 2 readers decode the Imu topics; the JSON channels are for tcpest and Foxglove only
    imu_topics = [f"/b/seg{i}/imu" for i in (1, 2, 3)] + ["/b/tcp/imu"]
    assert len(_ros2_messages(q, topics=imu_topics)) == 4 * 150
    from mcap.exceptions import DecoderNotFoundError
    with pytest.raises(DecoderNotFoundError):
        _ros2_messages(q)


def test_writer_refuses_times_a_header_stamp_cannot_hold(tmp_path):
    from tcpest.errors import UsageError
    boom = boom_n(2)
    log = make_log(boom, n=50, t0=-1.0)
    with pytest.raises(UsageError, match=r"ROS 2 header stamps need times from 0 to 2\^31 s "
                                         r"\(the log spans -1 \.\. -0\.51 s\)"):
        write_ros2_imu(tmp_path / "neg.mcap", log, boom)
    assert not (tmp_path / "neg.mcap").exists()


def test_writer_follows_the_output_safety_rules(tmp_path):
    from tcpest.errors import OutputError, OutputExistsError
    boom = boom_n(2)
    p = tmp_path / "r.mcap"
    p.write_bytes(b"keep")
    with pytest.raises(OutputExistsError):
        write_ros2_imu(p, make_log(boom, n=20), boom)
    with pytest.raises(OutputError, match="not written by tcpest"):
        write_ros2_imu(p, make_log(boom, n=20), boom, force=True)
    assert p.read_bytes() == b"keep"
    q = tmp_path / "q.mcap"
    write_ros2_imu(q, make_log(boom, n=30), boom)
    write_ros2_imu(q, make_log(boom, n=20), boom, force=True)  # its own output: replaced
    assert read_log(q, boom).n_samples == 20


# --- 3-axis IMUs ---------------------------------------------------------------------------------
def test_three_axis_mapping_from_boom_file(tmp_path):
    """All axes of known message vectors land on (f_xi, f_zeta, f_n) and (omega_xi, omega_zeta,
    omega) by the [[imu]] mapping, the 3-axis keys explicit or by default."""
    from mcap_ros2.writer import Writer
    boom = boom_from_dict({"boom": {"base_height": 3.0, "segment_lengths": [5.0, 5.0]}, "imu": [
        {"role": "seg1", "topic": "/s1"},  # default: xi +x, zeta +z, n = omega = -y
        {"role": "seg2", "topic": "/s2", "xi": "+y", "zeta": "+z", "omega": "+x",
         "normal": "+x", "omega_xi": "+y", "omega_zeta": "+z"}]})
    p = tmp_path / "ax.mcap"
    with open(p, "wb") as f:
        w = Writer(f)
        schema = w.register_msgdef(IMU_SCHEMA, IMU_MSGDEF)
        for k in range(50):
            for topic in ("/s1", "/s2"):
                w.write_message(topic, schema, _imu_dict(100, k * 10_000_000, "f", [0.1, 0.2, 0.3],
                                                         [1.5, 0.7, 9.6]), log_time=k, publish_time=k)
        w.finish()
    log = read_log(p, boom, sensor_check="warn")
    assert log.has_axes3
    got = {k: getattr(log, k)[0].tolist() for k in ("f_xi", "f_zeta", "f_n", "omega_xi",
                                                     "omega_zeta", "omega")}
    assert got == {"f_xi": [1.5, 0.7], "f_zeta": [9.6, 9.6], "f_n": [-0.7, 1.5],
                   "omega_xi": [0.1, 0.2], "omega_zeta": [0.3, 0.3], "omega": [-0.2, 0.1]}


@pytest.mark.parametrize("mapping", [{}, {"xi": "-z", "zeta": "+x", "omega": "-y", "normal": "-y",
                                          "omega_xi": "-z", "omega_zeta": "+x"}])
def test_three_axis_round_trip(tmp_path, mapping):
    """A 3-axis log written as ROS 2 Imu and read back: every channel bit for bit."""
    from io_fixtures import make_log3
    boom = boom_n(4)
    boom = boom_from_dict({"boom": {"base_height": 3.0, "segment_lengths": [6.0] * 4},
                           "imu": [{**{"role": s.role, "topic": s.topic}, **mapping}
                                   for s in boom.imus]})
    log = make_log3(boom, n=500)
    back = read_log(write_ros2_imu(tmp_path / "r.mcap", log, boom), boom, sensor_check="warn")
    assert back.has_axes3
    for k in ("f_xi", "f_zeta", "omega", "f_n", "omega_xi", "omega_zeta", "tcp_f_xi", "tcp_f_n",
              "tcp_omega_xi", "tcp_omega_zeta", "tcp_omega"):
        assert np.array_equal(getattr(back, k), getattr(log, k)), k


def test_planar_log_written_as_ros2_reads_back_planar(tmp_path):
    """tcpest fills the out-of-plane axes of a planar log with zeros; an IMU whose out-of-plane
    axes carry no data is read planar, so the round trip gives the same planar log."""
    boom = boom_n(3)
    log = make_log(boom, n=300)
    back = read_log(write_ros2_imu(tmp_path / "r.mcap", log, boom), boom)
    assert not back.has_axes3 and back.f_n is None and back.tcp_f_n is None
    assert set(back.columns()) == set(log.columns()) - set(log.truth)


def test_left_handed_default_mapping_reads_planar_with_a_warning(tmp_path):
    """omega = +y with xi = +x, zeta = +z: the default normal +y is a mirror of n = -y; an IMU
    whose out-of-plane axes carry data is read planar and the warning says what to add."""
    from io_fixtures import make_log3
    good = boom_n(2)
    log = make_log3(good, n=300)
    p = write_ros2_imu(tmp_path / "r.mcap", log, good)
    bad = boom_from_dict({"boom": {"base_height": 3.0, "segment_lengths": [6.0] * 2},
                          "imu": [{"role": s.role, "topic": s.topic, "omega": "+y"}
                                  for s in good.imus]}, source="lh.toml")
    with pytest.warns(Warning, match=r"lh\.toml: \[\[imu\]\] seg1: the accelerometer \(xi, zeta, "
                                     r"normal\) mapping \+x, \+z, \+y is left-handed .* read planar"):
        back = read_log(p, bad, sensor_check="warn")
    assert not back.has_axes3 and np.array_equal(back.f_xi, log.f_xi)


def test_a_segment_imu_without_three_axis_data_makes_the_log_planar(tmp_path):
    from io_fixtures import make_log3
    boom = boom_n(3)
    log = make_log3(boom, n=300)
    for k in ("f_n", "omega_xi", "omega_zeta"):
        getattr(log, k)[:, 1] = 0.0  # seg2's out-of-plane axes empty
    p = write_ros2_imu(tmp_path / "r.mcap", log, boom)
    with pytest.warns(Warning, match=r"r\.mcap: f_n of seg1, seg3 not used: seg2 has no 3-axis data"):
        back = read_log(p, boom, sensor_check="warn")
    assert not back.has_axes3 and back.f_n is None and back.tcp_f_n is not None


# --- slew channels: JointState and a turret Imu ----------------------------------------------------
def _joint_dicts(stamps_ns, names, position, velocity):
    return [{"header": {"stamp": {"sec": int(ns // 10**9), "nanosec": int(ns % 10**9)},
                        "frame_id": "base"},
             "name": names, "position": [float(v) for v in position[k]],
             "velocity": [float(v) for v in velocity[k]], "effort": []}
            for k, ns in enumerate(stamps_ns)]


def _with_joint_states(src, dst, stamps_ns, names, position, velocity, topic="/joint_states"):
    """``src`` (a ROS 2 Imu MCAP) copied to ``dst`` with JointState messages added (serialized
    by mcap-ros2-support)."""
    from mcap.reader import make_reader
    from mcap_ros2.writer import Writer
    from tcpest.io.mcap_ros2 import JOINT_MSGDEF, JOINT_SCHEMA
    with open(src, "rb") as f:
        msgs = list(make_reader(f).iter_messages())
    with open(dst, "wb") as f:
        w = Writer(f)
        imu, js = w.register_msgdef(IMU_SCHEMA, IMU_MSGDEF), w.register_msgdef(JOINT_SCHEMA, JOINT_MSGDEF)
        chans = {}
        for _, ch, m in msgs:
            if ch.topic not in chans:
                chans[ch.topic] = w._writer.register_channel(ch.topic, "cdr", imu.id)
            w._writer.add_message(chans[ch.topic], m.log_time, m.data, m.publish_time)
        for ns, msg in zip(stamps_ns, _joint_dicts(stamps_ns, names, position, velocity)):
            w.write_message(topic, js, msg, log_time=int(ns), publish_time=int(ns))
        w.finish()
    return dst


@pytest.mark.parametrize("names", [["slew"], ["boom1", "slew", "boom2"], ["a_longer_joint_name", "slew"]])
def test_joint_state_decoder_matches_mcap_ros2(tmp_path, names):
    """Payloads of mcap-ros2-support's serializer decode to the same names and values (all
    string paddings); ours decode with its reader."""
    from mcap.reader import make_reader
    from tcpest.io.mcap_ros2 import decode_joint_state, encode_joint_state
    rng = np.random.default_rng(len(names))
    pos, vel = rng.standard_normal((5, len(names))), rng.standard_normal((5, len(names)))
    stamps = [1_700_000_000_123_456_789 + k * 10_000_000 for k in range(5)]
    from mcap_ros2.writer import Writer as Ros2Writer
    from mcap.writer import Writer
    from tcpest.io.mcap_ros2 import JOINT_MSGDEF, JOINT_SCHEMA
    with open(tmp_path / "j.mcap", "wb") as f:
        w = Ros2Writer(f)
        js = w.register_msgdef(JOINT_SCHEMA, JOINT_MSGDEF)
        for ns, msg in zip(stamps, _joint_dicts(stamps, names, pos, vel)):
            w.write_message("/j", js, msg, log_time=ns, publish_time=ns)
        w.finish()
    with open(tmp_path / "j.mcap", "rb") as f:
        raw = [m.data for _, _, m in make_reader(f).iter_messages()]
    for k, payload in enumerate(raw):
        stamp, got_names, p, v = decode_joint_state(payload)
        assert (stamp, got_names) == (stamps[k], names)
        assert np.array_equal(p, pos[k]) and np.array_equal(v, vel[k])
    with open(tmp_path / "ours.mcap", "wb") as f:
        w = Writer(f)
        w.start(profile="ros2")
        cid = w.register_channel("/j", "cdr", w.register_schema(JOINT_SCHEMA, "ros2msg",
                                                                JOINT_MSGDEF.encode()))
        for k, ns in enumerate(stamps):
            w.add_message(cid, ns, encode_joint_state(ns, names, pos[k], vel[k]), ns)
        w.finish()
    back = [m.ros_msg for m in _ros2_messages(tmp_path / "ours.mcap")]
    for k, msg in enumerate(back):
        assert list(msg.name) == names and np.array_equal(msg.position, pos[k])
        assert np.array_equal(msg.velocity, vel[k]) and list(msg.effort) == []
        assert msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec == stamps[k]


def _slew_boom(**slew):
    boom = boom_n(2)
    return boom_from_dict({"boom": {"base_height": 3.0, "segment_lengths": [6.0] * 2},
                           "imu": [{"role": s.role, "topic": s.topic} for s in boom.imus],
                           "slew": slew}, source="slew.toml")


def test_joint_state_slew_channel_on_the_imu_time_base(tmp_path):
    """A JointState at its own rate (25 Hz, other stamps) becomes slew_angle / slew_rate (times
    sign) interpolated onto the IMUs' time base, which stays as recorded."""
    from io_fixtures import make_log3
    boom = _slew_boom(source="joint", topic="/joint_states", joint="slew", sign=-1)
    log = make_log3(boom, n=400, t0=5.0)
    p = write_ros2_imu(tmp_path / "r.mcap", log, boom_n(2))
    planar = read_log(p, boom_n(2), sensor_check="warn")
    ts = np.arange(4.0, 10.0, 0.04) + 0.013
    psi, om = 0.3 * ts, np.full(ts.size, 0.3)  # a slew at 0.3 rad/s
    p = _with_joint_states(p, tmp_path / "j.mcap", np.round(ts * 1e9).astype(np.int64),
                           ["boom1", "slew"], np.column_stack([ts, -psi]), np.column_stack([ts, -om]))
    back = read_log(p, boom, sensor_check="warn")
    assert np.array_equal(back.t, planar.t) and np.array_equal(back.f_xi, planar.f_xi)
    assert np.allclose(back.extra["slew_angle"], 0.3 * back.t, rtol=0, atol=1e-12)
    assert np.allclose(back.extra["slew_rate"], 0.3, rtol=0, atol=1e-12)
    assert back.meta.channel_info["slew"]["topic"] == "/joint_states"


def test_slew_channels_round_trip_through_ros2(tmp_path):
    """convert --to ros2 writes slew_angle/slew_rate as the JointState (or slew_rate as the turret
    Imu's gyro axis) the boom's [slew] names; reading it back gives the columns again."""
    from io_fixtures import make_log3
    for slew, cols in (({"source": "joint", "topic": "/js", "joint": "turret", "sign": -1},
                        ("slew_angle", "slew_rate")),
                       ({"source": "imu", "topic": "/turret/imu", "axis": "-z"}, ("slew_rate",))):
        boom = _slew_boom(**slew)
        log = make_log3(boom, n=300)
        log.extra.update(slew_rate=log.truth["true_slew_rate"].copy(),
                         slew_angle=log.truth["true_slew_angle"].copy())
        notes = []
        p = write_ros2_imu(tmp_path / f"{slew['source']}.mcap", log, boom, notes=notes)
        back = read_log(p, boom, sensor_check="warn")
        for c in cols:
            assert np.array_equal(back.extra[c], log.extra[c]), (slew, c)
        assert set(back.extra) == set(cols)


def test_missing_slew_topic_or_joint_is_recorded(tmp_path):
    """The reader records what it found; the slewing compensation refuses with it
    (tests/estimate/test_slew.py)."""
    boom = _slew_boom(source="joint", topic="/joint_states", joint="slew")
    p = write_ros2_imu(tmp_path / "r.mcap", make_log(boom_n(2), n=200), boom_n(2))
    log = read_log(p, boom)
    assert "slew_rate" not in log.extra
    assert log.meta.channel_info["slew"]["found"].startswith("no topic /joint_states (topics: /b/")
    p = _with_joint_states(p, tmp_path / "j.mcap", [10**9 + k * 10**7 for k in range(200)],
                           ["boom1"], np.zeros((200, 1)), np.zeros((200, 1)))
    log = read_log(p, boom)
    assert log.meta.channel_info["slew"]["found"] == ("no joint 'slew' on /joint_states "
                                                     "(joints: boom1)")
