"""rosbag2 folders written by another implementation (rosbags: its rosbag2 Writer with the MCAP
storage plugin, sensor_msgs/msg/Imu serialised by its own CDR serializer): single file, split
into parts, parts missing or cut, metadata.yaml missing or damaged; and the metadata.yaml reader
(PyYAML's safe loader, checked against the ruamel.yaml that rosbags writes with)."""
import io
import random
import shutil
import warnings

import numpy as np
import pytest

from io_fixtures import make_log
from tcpest.boom import load_boom
from tcpest.errors import InputError
from tcpest.io import describe, find_logs, is_log_path, read_log, write_log
from tcpest.io.rosbag2 import parse_metadata

rosbags = pytest.importorskip("rosbags", reason="rosbags (test dependency) writes the reference bags")
from rosbags.rosbag2 import StoragePlugin, Writer  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402
from ruamel.yaml import YAML  # noqa: E402 (comes with rosbags)

TS = get_typestore(Stores.ROS2_HUMBLE)
IMU = "sensor_msgs/msg/Imu"
_T = TS.types


def _imu_msgs(log, spec, a, b):
    """(stamp ns, CDR bytes) of samples a..b of one IMU role under the boom mapping ``spec``."""
    ax = {"x": 0, "y": 1, "z": 2}
    if spec.role == "tcp":
        fx, fz, w = log.tcp_f_xi, log.tcp_f_zeta, log.tcp_omega
    else:
        i = spec.segment - 1
        fx, fz, w = log.f_xi[:, i], log.f_zeta[:, i], log.omega[:, i]
    out = []
    for k in range(a, b):
        acc, gyr = [0.0] * 3, [0.0] * 3
        acc[ax[spec.xi[1]]] = (1 if spec.xi[0] == "+" else -1) * float(fx[k])
        acc[ax[spec.zeta[1]]] = (1 if spec.zeta[0] == "+" else -1) * float(fz[k])
        gyr[ax[spec.omega[1]]] = (1 if spec.omega[0] == "+" else -1) * float(w[k])
        ns = int(round(log.t[k] * 1e9))
        msg = _T[IMU](
            header=_T["std_msgs/msg/Header"](stamp=_T["builtin_interfaces/msg/Time"](
                sec=ns // 10**9, nanosec=ns % 10**9), frame_id=f"{spec.role}_link"),
            orientation=_T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
            orientation_covariance=np.array([-1.0] + [0.0] * 8),
            angular_velocity=_T["geometry_msgs/msg/Vector3"](x=gyr[0], y=gyr[1], z=gyr[2]),
            angular_velocity_covariance=np.zeros(9),
            linear_acceleration=_T["geometry_msgs/msg/Vector3"](x=acc[0], y=acc[1], z=acc[2]),
            linear_acceleration_covariance=np.zeros(9))
        out.append((ns, TS.serialize_cdr(msg, IMU)))
    return out


def write_bag(folder, log, boom, a=0, b=None):
    """A rosbag2 folder (rosbags' Writer, MCAP storage) with samples a..b of ``log``."""
    b = log.n_samples if b is None else b
    with Writer(folder, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conns = {s.topic: w.add_connection(s.topic, IMU, typestore=TS) for s in boom.imus}
        msgs = sorted((ns, s.topic, data) for s in boom.imus for ns, data in _imu_msgs(log, s, a, b))
        for ns, topic, data in msgs:
            w.write(conns[topic], ns, data)
    return folder


def split_bag(tmp_path, log, boom, cuts, name="rec"):
    """One rosbag2 folder split at sample indices ``cuts``: parts rec_0.mcap, rec_1.mcap, ...
    written as separate rosbags bags and joined under one metadata.yaml listing them in order."""
    bounds = [0, *cuts, log.n_samples]
    out = tmp_path / name
    out.mkdir()
    files, infos = [], []
    for k, (a, b) in enumerate(zip(bounds[:-1], bounds[1:])):
        part = write_bag(tmp_path / f"_part{k}", log, boom, a, b)
        y = YAML(typ="safe")
        info = y.load((part / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        dst = out / f"{name}_{k}.mcap"
        shutil.move(str(next(part.glob("*.mcap"))), dst)
        files.append(dst.name)
        infos.append(info)
        shutil.rmtree(part)
    meta = dict(infos[0])
    meta["relative_file_paths"] = files
    meta["files"] = [{**inf["files"][0], "path": f} for inf, f in zip(infos, files)]
    meta["message_count"] = sum(inf["message_count"] for inf in infos)
    y = YAML(typ="safe")
    y.default_flow_style = False
    buf = io.StringIO()
    y.dump({"rosbag2_bagfile_information": meta}, buf)
    (out / "metadata.yaml").write_text(buf.getvalue())
    return out


def _read(path, **kw):
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        log = read_log(path, **kw)
    return log, [str(w.message) for w in rec]


@pytest.fixture(scope="module")
def src():
    return make_log(n=900, t0=1.7e9 - 1.7e9 + 100.0)  # 9 s at 100 Hz, t from 100 s


def _same(log, ref, sl=slice(None)):
    np.testing.assert_array_equal(log.f_xi, ref.f_xi[sl])
    np.testing.assert_array_equal(log.f_zeta, ref.f_zeta[sl])
    np.testing.assert_array_equal(log.omega, ref.omega[sl])
    np.testing.assert_array_equal(log.tcp_f_zeta, ref.tcp_f_zeta[sl])
    np.testing.assert_allclose(log.t, ref.t[sl], rtol=0, atol=1e-9)


def test_single_file_bag_reads_as_the_source(tmp_path, src):
    bag = write_bag(tmp_path / "bag", src, load_boom(None))
    log, warns = _read(bag)
    assert log.meta.format == "rosbag2" and warns == []
    _same(log, src)
    assert log.meta.channel_info["rosbag2"]["order"] == "metadata.yaml"
    assert is_log_path(bag) and not is_log_path(tmp_path)


def test_split_bag_reads_as_one_continuous_log(tmp_path, src):
    bag = split_bag(tmp_path, src, load_boom(None), [300, 650])
    log, warns = _read(bag)
    assert warns == [] and log.meta.gaps == []
    _same(log, src)
    parts = log.meta.channel_info["rosbag2"]["parts"]
    assert [p["file"].rsplit("/", 1)[-1] for p in parts] == ["rec_0.mcap", "rec_1.mcap", "rec_2.mcap"]
    assert [p["messages"] for p in parts] == [300 * 5, 350 * 5, 250 * 5]
    d = describe(bag)
    assert d["container"] == "rosbag2" and len(d["rosbag2"]["parts"]) == 3
    assert d["log"]["samples"] == 900 and d["mcap"]["message_count"] == 4500


def test_parts_are_read_in_metadata_order_not_name_order(tmp_path, src):
    bag = split_bag(tmp_path, src, load_boom(None), [450])
    (bag / "rec_0.mcap").rename(bag / "z.mcap")  # listed first, sorts last by name
    text = (bag / "metadata.yaml").read_text().replace("rec_0.mcap", "z.mcap")
    (bag / "metadata.yaml").write_text(text)
    log, warns = _read(bag)
    assert warns == []
    parts = [p["file"].rsplit("/", 1)[-1] for p in log.meta.channel_info["rosbag2"]["parts"]]
    assert parts == ["z.mcap", "rec_1.mcap"]
    _same(log, src)


@pytest.mark.parametrize("damage, what", [
    ("missing", "metadata.yaml: missing"), ("garbage", "metadata.yaml: unreadable"),
    ("duplicate", "metadata.yaml: unreadable (line ")])
def test_without_readable_metadata_parts_go_by_their_index(tmp_path, src, damage, what):
    bag = split_bag(tmp_path, src, load_boom(None), [200, 400, 600, 800])  # rec_0 .. rec_4
    (bag / "rec_4.mcap").rename(bag / "rec_10.mcap")  # index 10 sorts after 2 (not as text)
    if damage == "missing":
        (bag / "metadata.yaml").unlink()
    elif damage == "garbage":
        (bag / "metadata.yaml").write_text("rosbag2_bagfile_information:\n  files: [\n\t- x: 'a\n")
    else:  # a second relative_file_paths (a hand edit): which of the two is meant?
        with open(bag / "metadata.yaml", "a") as f:
            f.write("  relative_file_paths: [rec_0.mcap]\n")
    log, warns = _read(bag)
    hits = [w for w in warns if what in w]
    assert len(hits) == 1 and "order of their index: rec_0.mcap, rec_1.mcap, rec_2.mcap, " \
                               "rec_3.mcap, rec_10.mcap" in hits[0]
    _same(log, src)


def test_missing_part_is_named_and_leaves_a_gap(tmp_path, src):
    bag = split_bag(tmp_path, src, load_boom(None), [300, 600])
    (bag / "rec_1.mcap").unlink()
    log, warns = _read(bag)
    assert any("part rec_1.mcap listed in metadata.yaml is missing" in w for w in warns)
    assert log.n_samples == 600 and len(log.meta.gaps) == 1
    g = log.meta.gaps[0]
    assert g.t_before == pytest.approx(src.t[299]) and g.t_after == pytest.approx(src.t[600])
    np.testing.assert_array_equal(log.omega, np.concatenate([src.omega[:300], src.omega[600:]]))


def test_truncated_part_is_recovered_with_a_warning(tmp_path, src):
    bag = split_bag(tmp_path, src, load_boom(None), [450])
    part = bag / "rec_1.mcap"
    data = part.read_bytes()
    part.write_bytes(data[: len(data) * 2 // 3])
    log, warns = _read(bag)
    hits = [w for w in warns if "rec_1.mcap: damaged MCAP" in w]
    assert len(hits) == 1 and "recovered" in hits[0]
    assert 450 < log.n_samples < 900
    _same(log, src, slice(0, log.n_samples))
    parts = log.meta.channel_info["rosbag2"]["parts"]
    assert [p["complete"] for p in parts] == [True, False]


def test_other_storage_and_empty_folders_are_refused(tmp_path):
    sq = tmp_path / "sq"
    sq.mkdir()
    (sq / "sq_0.db3").write_bytes(b"SQLite format 3\0")
    with pytest.raises(InputError, match="sqlite3 storage.*ros2 bag convert"):
        read_log(sq)
    (sq / "metadata.yaml").write_text("rosbag2_bagfile_information:\n  storage_identifier: sqlite3\n"
                                      "  relative_file_paths:\n    - sq_0.db3\n")
    with pytest.raises(InputError, match="with sqlite3 storage"):
        read_log(sq)
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(InputError, match="is a directory, not a log file or a rosbag2 folder"):
        read_log(empty)


def test_find_logs_treats_a_bag_as_one_log(tmp_path, src):
    boom = load_boom(None)
    root = tmp_path / "logs"
    (root / "day1").mkdir(parents=True)
    split_bag(root / "day1", src, boom, [450], name="rec")
    write_log(src, root / "a.csv")
    write_log(src, root / "day1" / "b.mcap")
    (root / "notes.txt").write_text("x")
    assert find_logs(root) == [root / "a.csv", root / "day1" / "b.mcap", root / "day1" / "rec"]
    assert find_logs(root / "day1" / "rec") == [root / "day1" / "rec"]
    (root / "day1" / "rec" / "metadata.yaml").unlink()  # still a bag: rosbag2's part names
    assert find_logs(root)[-1] == root / "day1" / "rec" and is_log_path(root / "day1" / "rec")
    assert not is_log_path(root / "day1")


# ---- metadata.yaml reader -------------------------------------------------------------------

YAML_CPP = """\
rosbag2_bagfile_information:
  version: 5
  storage_identifier: mcap
  duration:
    nanoseconds: 143497058611
  starting_time:
    nanoseconds_since_epoch: 1592508377900096491
  message_count: 1414
  topics_with_message_count:
    - topic_metadata:
        name: /boom/seg1/imu
        type: sensor_msgs/msg/Imu
        serialization_format: cdr
        offered_qos_profiles: "- history: 3\\n  depth: 0\\n  reliability: 1\\n  durability: 2"
      message_count: 1414
  compression_format: ""
  compression_mode: ""
  relative_file_paths:
    - rec_0.mcap   # first part
    - 'rec_1.mcap'
  files:
    - path: rec_0.mcap
      starting_time:
        nanoseconds_since_epoch: 1592508377900096491
      duration:
        nanoseconds: 70000000000
      message_count: 700
  custom_data: ~
  ros_distro: humble
"""


def test_yaml_as_rosbag2_writes_it():
    info = parse_metadata(YAML_CPP)
    assert info["relative_file_paths"] == ["rec_0.mcap", "rec_1.mcap"]
    assert info["files"][0] == {"path": "rec_0.mcap", "message_count": 700,
                                "starting_time": {"nanoseconds_since_epoch": 1592508377900096491},
                                "duration": {"nanoseconds": 70000000000}}
    qos = info["topics_with_message_count"][0]["topic_metadata"]["offered_qos_profiles"]
    assert qos == "- history: 3\n  depth: 0\n  reliability: 1\n  durability: 2"
    assert info["custom_data"] is None and info["compression_mode"] == ""
    assert info == YAML(typ="safe").load(YAML_CPP)["rosbag2_bagfile_information"]


def test_yaml_reader_agrees_with_ruamel_on_random_documents():
    rng = random.Random(7)
    leaves = [0, -5, 2 ** 63, 3.25, -1e-9, "text", "with space", "a: b", "it's", 'say "x"', "",
              None, True, False, "#hash", "multi\nline", "x" * 90 + " y" * 20, "1.5e3", "~",
              "-dash", "[br]", "tab\there", "ünï",
              # YAML 1.1 (PyYAML's default) reads these otherwise than YAML 1.2 (the writers')
              "yes", "off", "1:20", "2024-01-05", "0755", "<<", 1e300, float("-inf")]

    def rnd(depth=0):
        k = rng.random()
        if depth > 3 or k < 0.4:
            return rng.choice(leaves)
        if k < 0.7:
            return {f"k{i}": rnd(depth + 1) for i in range(rng.randint(0, 4))}
        return [rnd(depth + 1) for _ in range(rng.randint(0, 4))]

    for _ in range(300):
        doc = {"rosbag2_bagfile_information": {"root": rnd()}}
        for flow in (False, None):
            y = YAML(typ="safe")
            y.default_flow_style = flow
            buf = io.StringIO()
            y.dump(doc, buf)
            assert parse_metadata(buf.getvalue()) == doc["rosbag2_bagfile_information"], \
                buf.getvalue()


@pytest.mark.parametrize("text, what", [
    ("a:\n\t- b\n", r"^line 2: .*found character '\\t' that cannot start any token$"),
    ("a: 'open\n", r"^line 2: while scanning a quoted scalar, found unexpected end of stream$"),
    ("rosbag2_bagfile_information:\n  a: 1\n  a: 2\n", r"^line 3: duplicate key 'a'$"),
    ("a: 1\n---\nb: 2\n", r"^line 2: expected a single document in the stream, but found another"),
    ("a: [1, 2\n", r"^line 2: while parsing a flow sequence, expected ',' or ']'"),
    ("a: !!python/object/apply:os.getpid []\n", r"^line 1: could not determine a constructor"),
    ("a: 1\n", r"^no rosbag2_bagfile_information$"),
])
def test_yaml_reader_refuses_what_it_does_not_know(text, what):
    with pytest.raises(ValueError, match=what):
        parse_metadata(text)
