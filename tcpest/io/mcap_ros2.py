"""ROS 2 MCAP with ``sensor_msgs/msg/Imu`` (CDR), as rosbag2 writes it (docs/formats.md#ros-2-mcap).

Decoding is vectorised: the Imu message has a fixed layout except for ``header.frame_id``, so
for every message the string length is read, the offset of the 8-byte aligned double block
computed, and stamp, angular_velocity and linear_acceleration gathered with numpy. The boom
file's ``[[imu]]`` entries map topics to roles and message axes to (xi, zeta, omega), and for
3-axis IMUs to (f_n, omega_xi, omega_zeta) (docs/formats.md#ros-2-mcap).
``write_ros2_imu`` writes a SensorLog in the same layout (``tcpest convert --to ros2``), with the
inverse of that mapping.
"""
from __future__ import annotations

import struct

import numpy as np
from mcap.well_known import MessageEncoding, Profile, SchemaEncoding
from mcap.writer import CompressionType, Writer

from tcpest.errors import ConfigError, InputError, UsageError
from tcpest.io import mcap_json
from tcpest.io.atomic import atomic_path
from tcpest.io.mcap_scan import gather
from tcpest.io.timebase import Channel
from tcpest.log import AXES3

IMU_SCHEMA = "sensor_msgs/msg/Imu"
IMU_MSGDEF = """\
std_msgs/Header header
geometry_msgs/Quaternion orientation
float64[9] orientation_covariance
geometry_msgs/Vector3 angular_velocity
float64[9] angular_velocity_covariance
geometry_msgs/Vector3 linear_acceleration
float64[9] linear_acceleration_covariance
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
================================================================================
MSG: geometry_msgs/Quaternion
float64 x
float64 y
float64 z
float64 w
================================================================================
MSG: geometry_msgs/Vector3
float64 x
float64 y
float64 z
"""
_AX = {"x": 0, "y": 1, "z": 2}
# offsets inside the 8-aligned double block (after header): orientation 0, its covariance 32,
# angular_velocity 104, covariance 128, linear_acceleration 200, covariance 224, end 296
_GYRO, _GYRO_COV, _ACC, _BLOCK_END = 104, 128, 200, 296
COV_STEP = 64  # the "no gyro" flag is read from every COV_STEP-th message (it is per sensor)


def _axis(spec: str) -> tuple[int, float]:
    return _AX[spec[1]], (1.0 if spec[0] == "+" else -1.0)


def is_ros2_imu(ch, schema) -> bool:
    return ch.message_encoding == MessageEncoding.CDR and schema is not None and \
        schema.name == IMU_SCHEMA


class ImuSink:
    """Collects stamp, angular velocity and linear acceleration per channel."""

    def __init__(self):
        self.parts: dict[int, list] = {}
        self.bad = 0

    def __call__(self, buf, cid, log_time, starts, ends):
        arr = np.frombuffer(buf, dtype=np.uint8)
        if starts.size == 0:
            return
        ok = (ends - starts) >= 16
        enc = np.where(ok, arr[np.minimum(starts + 1, arr.size - 1)], 255)
        for little in (True, False):
            m = ok & (enc == (1 if little else 0))
            if not m.any():
                continue
            s, e = starts[m], ends[m]
            bo = "<" if little else ">"
            slen = gather(arr, s, 12, bo + "u4").astype(np.int64)
            rel = 12 + slen  # after the string, relative to the CDR body (payload + 4)
            block = 4 + (rel + 7) // 8 * 8
            good = (s + block + _BLOCK_END) <= e
            self.bad += int((~good).sum())
            s, block = s[good], block[good]
            if s.size == 0:
                continue
            sec = gather(arr, s, 4, bo + "i4").astype(np.int64)
            nsec = gather(arr, s, 8, bo + "u4").astype(np.int64)
            gyro = _vec(arr, s + block + _GYRO, bo)
            acc = _vec(arr, s + block + _ACC, bo)
            # angular_velocity_covariance[0] of every COV_STEP-th message ("-1": no gyro)
            cov0 = gather(arr, s[::COV_STEP] + block[::COV_STEP], _GYRO_COV, bo + "f8")
            self.parts.setdefault(cid, []).append((sec * 1_000_000_000 + nsec, gyro, acc, cov0))
        self.bad += int((~ok).sum() + (ok & (enc > 1)).sum())

    def result(self, cid):
        """(stamp_ns (m,), angular_velocity (m, 3), linear_acceleration (m, 3))."""
        return self.result_cov(cid)[:3]

    def result_cov(self, cid):
        """As :meth:`result`, plus angular_velocity_covariance[0] of every ``COV_STEP``-th
        message (-1: no gyro estimate)."""
        parts = self.parts.get(cid)
        if not parts:
            return np.empty(0, np.int64), np.empty((0, 3)), np.empty((0, 3)), np.empty(0)
        return tuple(np.concatenate([p[k] for p in parts]) for k in range(4))


def _vec(arr, offs, bo):
    return arr[offs[:, None] + np.arange(24)].copy().view(bo + "f8").reshape(-1, 3)


def decode_imu_payloads(payloads: list[bytes]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(stamp_ns (m,), angular_velocity (m, 3), linear_acceleration (m, 3)) of CDR Imu payloads."""
    buf = b"".join(payloads)
    lens = np.array([len(p) for p in payloads], dtype=np.int64)
    ends = np.cumsum(lens)
    sink = ImuSink()
    sink(buf, 0, np.zeros(len(payloads), np.int64), ends - lens, ends)
    if sink.bad:
        raise InputError(f"{sink.bad} malformed sensor_msgs/msg/Imu payloads")
    return sink.result(0)


def check_boom_topics(boom) -> dict:
    """{topic: ImuSpec} of the boom's [[imu]] entries; ConfigError if a segment has no topic."""
    specs = {s.topic: s for s in boom.imus if s.topic}
    roles = {s.role for s in specs.values()}
    lack = [f"seg{i}" for i in range(1, boom.n_segments + 1) if f"seg{i}" not in roles]
    if lack:
        raise ConfigError(f"{boom.source}: no [[imu]] topic for role(s) {', '.join(lack)}; "
                          "add one [[imu]] entry with a topic per segment IMU")
    return specs


def ros2_channels(path, res, sink, boom):
    """Time-base channels from a finished scan with an :class:`ImuSink`; (channels, warnings)."""
    specs = check_boom_topics(boom)
    present = {}
    for cid, ch in res.channels.items():
        present.setdefault(ch.topic, []).append(cid)
    absent = [tp for tp in specs if tp not in present]
    if absent:
        listing = ", ".join(sorted(present)) or "none"
        raise InputError(f"{path}: topics from the boom file not in the MCAP: {', '.join(absent)} "
                         f"(topics present: {listing}); fix the [[imu]] topics in {boom.source}")
    chans, warns = [], []
    for topic, spec in specs.items():
        wrong = [res.channels[c] for c in present[topic]
                 if not is_ros2_imu(res.channels[c], res.schemas.get(res.channels[c].schema_id))]
        if len(wrong) == len(present[topic]):
            ch = wrong[0]
            sc = res.schemas.get(ch.schema_id)
            raise InputError(f"{path}: topic {topic} carries {sc.name if sc else 'schemaless'} "
                             f"({ch.message_encoding}), expected {IMU_SCHEMA} (cdr)")
        stamps, gyro, acc, cov0 = (np.concatenate(x) for x in
                                   zip(*(sink.result_cov(c) for c in present[topic])))
        ix, sx = _axis(spec.xi)
        iz, sz = _axis(spec.zeta)
        iw, sw = _axis(spec.omega)
        prefix = "tcp_" if spec.role == "tcp" else f"imu{spec.segment}_"
        cols = {prefix + "f_xi": sx * acc[:, ix], prefix + "f_zeta": sz * acc[:, iz]}
        # a TCP IMU whose messages say "no angular velocity" (covariance[0] = -1) has no gyro
        has_gyro = not (spec.role == "tcp" and cov0.size and np.all(cov0 == -1.0))
        if has_gyro:
            cols[prefix + "omega"] = sw * gyro[:, iw]
        cols.update(_axes3_columns(spec, prefix, acc, gyro if has_gyro else None, warns))
        chans.append(Channel(spec.role, stamps * 1e-9, cols, True))
    chans.sort(key=lambda c: (c.name == "tcp", c.name))
    chans.sort(key=lambda c: c.name != "seg1")
    _all_or_none(path, [c for c in chans if c.name != "tcp"], warns)
    if sink.bad:
        warns.insert(0, f"{path}: {sink.bad} malformed Imu messages skipped")
    return chans, warns


def _out_of_plane(a: np.ndarray) -> bool:
    """Whether a message axis carries data: some finite value other than 0 (tcpest's writer
    fills the unused axes of a planar log with zeros)."""
    return bool(np.any(np.isfinite(a) & (a != 0.0)))


def _axes3_columns(spec, prefix: str, acc, gyro, warns: list) -> dict:
    """The 3-axis columns (f_n, omega_xi, omega_zeta) of one IMU from its messages, or none: an
    IMU whose out-of-plane axes carry no data is planar; one whose [[imu]] mapping is not a
    rotation too, with the mapping's note as a warning when the recording is 3-axis (both its
    accelerometer and its gyro carry data on axes the planar mapping does not use)."""
    if not spec.axes3:
        used = {spec.xi[1], spec.zeta[1]}
        if any(_out_of_plane(acc[:, _AX[a]]) for a in "xyz" if a not in used) and (
                gyro is not None and any(_out_of_plane(gyro[:, _AX[a]]) for a in "xyz"
                                         if a != spec.omega[1])):
            warns.append(spec.axes3_note)
        return {}
    (i_n, s_n), (i_x, s_x), (i_z, s_z) = (_axis(a) for a in (spec.normal, spec.omega_xi,
                                                             spec.omega_zeta))
    out = {prefix + "f_n": s_n * acc[:, i_n]}
    if gyro is not None:
        out[prefix + "omega_xi"] = s_x * gyro[:, i_x]
        out[prefix + "omega_zeta"] = s_z * gyro[:, i_z]
    return out if any(_out_of_plane(v) for v in out.values()) else {}


def _all_or_none(path, chans, warns: list) -> None:
    """Segment IMUs carry each 3-axis kind all or none (tcpest.log.AXES3): a kind some segment
    IMUs lack is dropped from the others, with a warning naming them."""
    for kind in AXES3:
        have = [c for c in chans if any(k.endswith(f"_{kind}") for k in c.columns)]
        if not have or len(have) == len(chans):
            continue
        lack = [c.name for c in chans if c not in have]
        for c in have:
            c.columns = {k: v for k, v in c.columns.items() if not k.endswith(f"_{kind}")}
        warns.append(f"{path}: {kind} of {', '.join(c.name for c in have)} not used: "
                     f"{', '.join(lack)} {'has' if len(lack) == 1 else 'have'} no 3-axis data "
                     "(every segment IMU needs it, or the log is read planar)")


def encode_imu(stamp_ns: np.ndarray, gyro: np.ndarray, acc: np.ndarray, frame_id: str = "",
               has_gyro: bool = True) -> list[bytes]:
    """CDR (little endian) payloads of sensor_msgs/msg/Imu; orientation unknown (its
    covariance[0] = -1, the ROS convention for "no estimate"), likewise the angular velocity
    when ``has_gyro`` is False."""
    stamp_ns = np.asarray(stamp_ns, dtype=np.int64)
    n = stamp_ns.shape[0]
    fid = frame_id.encode() + b"\0"
    rel = 12 + len(fid)
    block = 4 + (rel + 7) // 8 * 8
    size = block + _BLOCK_END
    out = np.zeros((n, size), dtype=np.uint8)
    out[:, 1] = 1  # CDR_LE encapsulation
    head = np.zeros(n, dtype=[("sec", "<i4"), ("nsec", "<u4"), ("len", "<u4")])
    head["sec"] = stamp_ns // 1_000_000_000
    head["nsec"] = stamp_ns % 1_000_000_000
    head["len"] = len(fid)
    out[:, 4:16] = head.view(np.uint8).reshape(n, 12)
    out[:, 16:16 + len(fid)] = np.frombuffer(fid, np.uint8)
    dbl = np.zeros((n, _BLOCK_END // 8))
    dbl[:, 3] = 1.0  # orientation w
    dbl[:, 4] = -1.0  # orientation_covariance[0] = -1: no orientation estimate
    dbl[:, 13:16] = gyro
    if not has_gyro:
        dbl[:, _GYRO_COV // 8] = -1.0
    dbl[:, 25:28] = acc
    out[:, block:] = dbl.view(np.uint8).reshape(n, _BLOCK_END)
    raw = out.tobytes()
    return [raw[k * size:(k + 1) * size] for k in range(n)]


def _imu_messages(path, log, boom, ns, warns: list) -> list[tuple[str, list[bytes]]]:
    """(topic, CDR Imu payloads) of every [[imu]] entry with a topic that the log has."""
    topics = []
    for spec in boom.imus:
        if not spec.topic:
            continue
        if spec.role == "tcp":
            if not log.has_tcp:
                continue
            fx, fz, w = log.tcp_f_xi, log.tcp_f_zeta, log.tcp_omega
            ax3 = {k: getattr(log, f"tcp_{k}") for k in AXES3}
        else:
            i = spec.segment - 1
            fx, fz, w = log.f_xi[:, i], log.f_zeta[:, i], log.omega[:, i]
            ax3 = {k: None if getattr(log, k) is None else getattr(log, k)[:, i] for k in AXES3}
        acc = np.zeros((log.n_samples, 3))
        gyro = np.zeros((log.n_samples, 3))
        ix, sx = _axis(spec.xi)
        iz, sz = _axis(spec.zeta)
        iw, sw = _axis(spec.omega)
        acc[:, ix], acc[:, iz] = sx * fx, sz * fz
        if w is not None:
            gyro[:, iw] = sw * w
        _put_axes3(spec, ax3, acc, gyro if w is not None else None, path, warns)
        topics.append((spec.topic, encode_imu(ns, gyro, acc, frame_id=f"{spec.role}_imu",
                                              has_gyro=w is not None)))
    return topics


def _put_axes3(spec, ax3: dict, acc, gyro, path, warns: list) -> None:
    """Write an IMU's 3-axis data (``ax3``: kind -> (n,) or None) into its message axes, the
    inverse of :func:`_axes3_columns`; a mapping that is not a rotation leaves them zero."""
    if all(v is None for v in ax3.values()):
        return
    if not spec.axes3:
        warns.append(f"{path}: the 3-axis data of {spec.role} is not written: {spec.axes3_note}")
        return
    for kind, axis, arr in (("f_n", spec.normal, acc), ("omega_xi", spec.omega_xi, gyro),
                            ("omega_zeta", spec.omega_zeta, gyro)):
        if ax3[kind] is not None and arr is not None:
            k, sign = _axis(axis)
            arr[:, k] = sign * ax3[kind]


def _slew_messages(log, boom, ns):
    """The slew channel of ``log`` as the ROS 2 messages the boom's [slew] names (a turret Imu
    with ``slew_rate`` on its ``axis``, or a JointState of its joint with ``slew_angle`` /
    ``slew_rate`` divided by ``sign``): ((topic, schema, msgdef, payloads), columns used), or
    (None, ()) when the table names no such channel or the log has none."""
    table = boom.slew
    have = [c for c in ("slew_angle", "slew_rate") if c in log.extra]
    if table.source == "imu" and "slew_rate" in log.extra:
        gyro = np.zeros((log.n_samples, 3))
        k, sign = _axis(table.axis)
        gyro[:, k] = sign * log.extra["slew_rate"]
        msgs = encode_imu(ns, gyro, np.zeros((log.n_samples, 3)), frame_id="turret_imu")
        return (table.topic, IMU_SCHEMA, IMU_MSGDEF, msgs), ("slew_rate",)
    if table.source == "joint" and have:
        cols = {c: log.extra[c] / table.sign for c in have}
        pos = cols.get("slew_angle", np.empty((log.n_samples, 0)))
        vel = cols.get("slew_rate", np.empty((log.n_samples, 0)))
        pos = pos[:, None] if pos.ndim == 1 else pos
        vel = vel[:, None] if vel.ndim == 1 else vel
        msgs = [encode_joint_state(int(stamp), [table.joint], p, v)
                for stamp, p, v in zip(ns.tolist(), pos.tolist(), vel.tolist())]
        return (table.topic, JOINT_SCHEMA, JOINT_MSGDEF, msgs), tuple(have)
    return None, ()


def write_ros2_imu(path, log, boom, *, force: bool = False, compression: str = "zstd",
                   stamp_offset_ns: int = 0, with_truth: bool = False, notes: list | None = None):
    """Write a SensorLog as a rosbag2-style ROS 2 MCAP of sensor_msgs/msg/Imu; returns the path.

    One topic per boom ``[[imu]]`` entry with a topic; each IMU's (xi, zeta, omega), and for
    3-axis logs (f_n, omega_xi, omega_zeta), go to the message axes of its mapping with their
    signs (the inverse of the reader's mapping), the other axes are zero; a TCP IMU without gyro
    has angular_velocity_covariance[0] = -1. header.stamp = log_time = publish_time =
    round(t * 1e9) + ``stamp_offset_ns``. A slew_rate / slew_angle column goes to the turret Imu
    or JointState topic of the boom's [slew] (docs/slewing.md) when it names one. Truth and
    other extra columns have no place in an Imu message: they are left out with a warning, or,
    with ``with_truth``, written as the JSON channels ``/tcpest/truth`` and ``/tcpest/extra`` of the tcpest JSON convention.
    Atomic; ``force`` replaces an existing file. UsageError for time stamps before 0 s. The
    warnings are appended to ``notes`` (a list) when given.
    """

    boom.check_segments(log.n_segments, f"log {log.meta.source}")
    check_boom_topics(boom)
    t = np.asarray(log.t, float)
    if t.size and not (np.all(np.isfinite(t)) and t.min() >= 0 and t.max() < 2 ** 31):
        raise UsageError(f"{path}: ROS 2 header stamps need times from 0 to 2^31 s (the log spans "
                         f"{np.nanmin(t):g} .. {np.nanmax(t):g} s); shift the time base or write CSV")
    comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
            "none": CompressionType.NONE}[compression]
    ns = np.round(t * 1e9).astype(np.int64) + int(stamp_offset_ns)
    warns = []
    topics = _imu_messages(path, log, boom, ns, warns)
    slew_msgs, slew_cols = _slew_messages(log, boom, ns)
    if log.has_tcp and boom.imu_for_role("tcp") is None:
        warns.append(f"{path}: the TCP IMU is not written: {boom.source} has no [[imu]] entry "
                     "with role tcp and a topic")
    json_topics, names = mcap_json.log_topics(log)
    json_topics = {k: v for k, v in json_topics.items() if not k.startswith("/tcpest/imu/")}
    if slew_cols:
        json_topics[mcap_json.EXTRA_TOPIC] = {k: v for k, v in json_topics.get(
            mcap_json.EXTRA_TOPIC, {}).items() if k not in slew_cols}
        json_topics = {k: v for k, v in json_topics.items() if v}
    dropped = sorted({*log.truth, *log.extra} - set(slew_cols))
    if dropped and not with_truth:
        warns.append(f"{path}: {len(dropped)} truth/extra column(s) not written "
                     f"({', '.join(dropped[:6])}{', ...' if len(dropped) > 6 else ''}): "
                     "sensor_msgs/msg/Imu has no place for them; --with-truth adds them as JSON "
                     "channels /tcpest/truth and /tcpest/extra")
    with atomic_path(path, force) as tmp, open(tmp, "wb") as f:
        w = Writer(f, compression=comp)
        w.start(profile=Profile.ROS2, library="tcpest write_ros2_imu (rosbag2 layout)")
        sid = w.register_schema(IMU_SCHEMA, SchemaEncoding.ROS2, IMU_MSGDEF.encode())
        qos = {"offered_qos_profiles": ""}
        cids = [(w.register_channel(topic, MessageEncoding.CDR, sid, qos), msgs)
                for topic, msgs in topics]
        if slew_msgs:
            topic, schema, msgdef, msgs = slew_msgs
            jid = sid if schema == IMU_SCHEMA else w.register_schema(schema, SchemaEncoding.ROS2,
                                                                     msgdef.encode())
            cids.append((w.register_channel(topic, MessageEncoding.CDR, jid, qos), msgs))
        if with_truth and json_topics:
            tstr = mcap_json.number_texts(ns * 1e-9)  # the stamps' times, as the reader sees them
            for topic, fields in json_topics.items():
                cids.append((mcap_json.register_json_channel(w, topic, names[topic], list(fields)),
                             mcap_json.sample_messages(tstr, fields)))
        add = w.add_message
        for k, lt in enumerate(ns.tolist()):
            for cid, msgs in cids:
                add(cid, lt, msgs[k], lt, sequence=k)
        w.finish()
    if notes is not None:
        notes += warns
    return path


# ---------------------------------------------------------------- slew channels (docs/slewing.md)
JOINT_SCHEMA = "sensor_msgs/msg/JointState"
#: name of the (optional) time-base channel of a slew channel read from ROS 2 messages
SLEW_CHANNEL = "slew"
JOINT_MSGDEF = """\
std_msgs/Header header
string[] name
float64[] position
float64[] velocity
float64[] effort
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
"""


def is_joint_state(ch, schema) -> bool:
    return ch.message_encoding == MessageEncoding.CDR and schema is not None and \
        schema.name == JOINT_SCHEMA


def _align(pos: int, n: int) -> int:
    """CDR alignment of ``pos`` to n bytes, counted from the body (after the 4-byte header)."""
    return 4 + (pos - 4 + n - 1) // n * n


def decode_joint_state(payload: bytes):
    """(stamp_ns, names, position, velocity) of one CDR ``sensor_msgs/msg/JointState``;
    ValueError (struct.error) for a malformed payload."""
    if len(payload) < 16 or payload[1] > 1:
        raise ValueError("not a CDR payload")
    bo = "<" if payload[1] == 1 else ">"
    sec, nsec, n = struct.unpack_from(bo + "iII", payload, 4)
    pos = _align(16 + n, 4)
    (count,) = struct.unpack_from(bo + "I", payload, pos)
    pos += 4
    names = []
    for _ in range(count):
        pos = _align(pos, 4)
        (n,) = struct.unpack_from(bo + "I", payload, pos)
        names.append(payload[pos + 4:pos + 3 + n].decode("utf-8", "replace"))
        pos += 4 + n
    arrays = []
    for _ in range(2):  # position, velocity (effort unused)
        pos = _align(pos, 4)
        (n,) = struct.unpack_from(bo + "I", payload, pos)
        pos = _align(pos + 4, 8) if n else pos + 4
        arrays.append(struct.unpack_from(f"{bo}{n}d", payload, pos))
        pos += 8 * n
    return sec * 1_000_000_000 + nsec, names, arrays[0], arrays[1]


def encode_joint_state(stamp_ns: int, names, position, velocity) -> bytes:
    """CDR (little endian) payload of one ``sensor_msgs/msg/JointState`` (frame_id "", no
    effort), the inverse of :func:`decode_joint_state`."""
    out = bytearray(b"\x00\x01\x00\x00")
    out += struct.pack("<iII", stamp_ns // 1_000_000_000, stamp_ns % 1_000_000_000, 1) + b"\0"

    def pad(n):
        out.extend(b"\0" * (_align(len(out), n) - len(out)))

    pad(4)
    out += struct.pack("<I", len(names))
    for name in names:
        pad(4)
        b = name.encode() + b"\0"
        out += struct.pack("<I", len(b)) + b
    for arr in (position, velocity, ()):
        pad(4)
        out += struct.pack("<I", len(arr))
        if len(arr):
            pad(8)
            out += struct.pack(f"<{len(arr)}d", *arr)
    return bytes(out)


class JointSink:
    """Collects stamp, position and velocity of one named joint from JointState messages."""

    def __init__(self, joint: str):
        self.joint = joint
        self.stamps, self.position, self.velocity = [], [], []
        self.names: set[str] = set()
        self.bad = 0

    def __call__(self, buf, cid, log_time, starts, ends):
        mv = memoryview(buf)
        nan = float("nan")
        for s, e in zip(starts.tolist(), ends.tolist()):
            try:
                stamp, names, pos, vel = decode_joint_state(mv[s:e].tobytes())
            except (ValueError, struct.error):
                self.bad += 1
                continue
            self.names.update(names)
            if self.joint in names:
                k = names.index(self.joint)
                self.stamps.append(stamp)
                self.position.append(pos[k] if k < len(pos) else nan)
                self.velocity.append(vel[k] if k < len(vel) else nan)


def slew_channel(path, res, imu_sink, joint_sink, table, gyro_factor: float = 1.0):
    """The slew channel the boom's ``[slew]`` table names, from a finished scan: a Channel
    (optional) with ``slew_rate`` (a turret Imu's gyro ``axis`` times ``gyro_factor``, or a
    JointState's velocity) and/or ``slew_angle`` (its position), both times ``table.sign`` for a
    joint; None when the recording lacks it. Returns (channel or None, {what was found})."""
    found = {"source": table.source, "topic": table.topic}
    cids = [cid for cid, ch in res.channels.items() if ch.topic == table.topic]
    found["topics"] = sorted({ch.topic for ch in res.channels.values()})
    if not cids:
        found["found"] = f"no topic {table.topic} (topics: {', '.join(found['topics']) or 'none'})"
        return None, found
    if table.source == "imu":
        stamps, gyro, _, _ = (np.concatenate(x) for x in
                              zip(*(imu_sink.result_cov(c) for c in cids)))
        if not stamps.size:
            found["found"] = f"no sensor_msgs/msg/Imu messages on {table.topic}"
            return None, found
        k, sign = _axis(table.axis)
        return Channel(SLEW_CHANNEL, stamps * 1e-9,
                       {"slew_rate": sign * gyro_factor * gyro[:, k]}, False), found
    if not joint_sink.stamps:
        names = ", ".join(sorted(joint_sink.names)) or "none"
        found["found"] = f"no joint {table.joint!r} on {table.topic} (joints: {names})"
        return None, found
    t = np.array(joint_sink.stamps, np.int64) * 1e-9
    cols = {}
    for name, vals in (("slew_angle", joint_sink.position), ("slew_rate", joint_sink.velocity)):
        v = table.sign * np.array(vals, float)
        if np.isfinite(v).any():
            cols[name] = v
    return Channel(SLEW_CHANNEL, t, cols, False), found
