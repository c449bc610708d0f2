"""CAN recordings for the tests, written by python-can and asammdf (payloads encoded by
cantools): a small exact rigid-boom log sent by five CAN IMU nodes of the sample database
(sample_logs/can/imu.dbc), each node on its own clock."""
from __future__ import annotations

import datetime
from pathlib import Path

import numpy as np

from io_fixtures import make_log
from tcpest.boom import load_boom

REPO = Path(__file__).resolve().parents[2]
DBC = REPO / "sample_logs" / "can" / "imu.dbc"
BOOM = REPO / "sample_logs" / "can" / "boom.toml"
#: each node sends its acceleration frame this long after the sample time, its rate frame
#: GYRO_AFTER later (s); node 1 first at the sample time itself, so every format starts at t0
LATENCY = (0.0, 0.0017, 0.0029, 0.004, 0.0011)
GYRO_AFTER = 0.00045
WRITERS = {"blf": "BLFWriter", "asc": "ASCWriter", "log": "CanutilsLogWriter",
           "trc": "TRCWriter", "mf4": "MF4Writer"}


def sample_boom():
    return load_boom(BOOM)


def boom_log(n=400, t0=0.0, seed=3):
    """The exact log the nodes measure (geometry of the sample boom, TCP IMU with gyro)."""
    return make_log(sample_boom(), n=n, t0=t0, seed=seed, tcp_omega=True, noise=0.02)


def node_values(log):
    """{node: (acc (n, 3) m/s^2, gyro (n, 3) deg/s)} in sensor axes, as the sample boom maps
    them (xi = +x, zeta = +y, omega = +z; node 5, the TCP IMU: -x, +y, -z)."""
    out = {}
    for node, (role, _, fx, fz, w) in enumerate(log.imus(), 1):
        s = -1.0 if role == "tcp" else 1.0
        z = np.zeros_like(fx)
        out[node] = (np.column_stack([s * fx, fz, z]), np.column_stack([z, z, s * np.degrees(w)]))
    return out


def messages(log, db=None, drop=lambda node, k: False, extra=()):
    """python-can Messages of the five nodes (time order) plus ``extra`` messages."""
    import can
    import cantools
    db = db or cantools.database.load_file(str(DBC))
    out = list(extra)
    for node, (acc, gyr) in node_values(log).items():
        ma, mg = db.get_message_by_name(f"IMU{node}_ACC"), db.get_message_by_name(f"IMU{node}_GYR")
        for k, t in enumerate(log.t):
            if drop(node, k):
                continue
            ts = float(t + LATENCY[node - 1])
            out.append(can.Message(timestamp=ts, arbitration_id=ma.frame_id, is_extended_id=False,
                                   data=ma.encode(dict(zip(("AccX", "AccY", "AccZ"), acc[k]))),
                                   channel=0))
            out.append(can.Message(timestamp=ts + GYRO_AFTER, arbitration_id=mg.frame_id,
                                   is_extended_id=False, channel=0,
                                   data=mg.encode(dict(zip(("GyrX", "GyrY", "GyrZ"), gyr[k])))))
    out.sort(key=lambda m: m.timestamp)
    return out


def write(path, msgs):
    """``msgs`` written by python-can's writer for the file's extension."""
    import can
    with getattr(can, WRITERS[Path(path).suffix[1:]])(str(path)) as w:
        for m in msgs:
            w.on_message_received(m)
    return Path(path)


def write_mf4_bus_logging(path, msgs, start=0.0):
    """ASAM bus logging (CAN_DataFrame, 8 data bytes; CAN_ErrorFrame) written by asammdf, with
    the measurement start ``start`` (Unix s) and master times relative to it."""
    from asammdf import MDF, Signal
    from asammdf.blocks.v4_blocks import SourceInformation
    from asammdf.blocks.v4_constants import BUS_TYPE_CAN, SOURCE_BUS
    src = SourceInformation(source_type=SOURCE_BUS, bus_type=BUS_TYPE_CAN)
    data = [m for m in msgs if not (m.is_error_frame or m.is_remote_frame)]
    rec = np.zeros(len(data), dtype=[("CAN_DataFrame.ID", "<u4"), ("CAN_DataFrame.IDE", "<u1"),
                                     ("CAN_DataFrame.DataLength", "<u1"),
                                     ("CAN_DataFrame.DataBytes", "(8,)u1")])
    rec["CAN_DataFrame.ID"] = [m.arbitration_id for m in data]
    rec["CAN_DataFrame.IDE"] = [m.is_extended_id for m in data]
    rec["CAN_DataFrame.DataLength"] = [len(m.data) for m in data]
    rec["CAN_DataFrame.DataBytes"] = np.array([bytes(m.data).ljust(8, b"\0") for m in data],
                                              "S8").view(np.uint8).reshape(-1, 8)
    mdf = MDF(version="4.11")
    mdf.header.start_time = datetime.datetime.fromtimestamp(start, datetime.timezone.utc)
    mdf.append(Signal(rec, np.array([m.timestamp for m in data]) - start, name="CAN_DataFrame",
                      source=src))
    mdf.save(str(path), overwrite=True, compression=0)
    mdf.close()
    return Path(path)


def expected(log, node: int, column: str, t):
    """What a reader must give for ``column`` of ``node`` on its grid ``t``: the node's sample
    values at their frame stamps (sample time + latency), linearly interpolated."""
    lat = LATENCY[node - 1] + (GYRO_AFTER if "omega" in column else 0.0)
    cols = log.columns()
    return np.interp(t, log.t + lat, cols[column])
