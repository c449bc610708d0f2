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
