"""The CAN sample recordings of the field sample's machine (deterministic: fixed seed).

    python sample_logs/can/make_can_samples.py [--seconds 120]

Source: the simulated pumping recording sample_logs/field/pump (read with tcpest, 100 Hz, four
segment IMUs and a TCP IMU, no truth). Every IMU is a CAN node (sample_logs/can/imu.dbc: node n
sends IMUn_ACC at 0x180 + n and IMUn_GYR at 0x280 + n, three int16 signals each, 100 Hz) mounted
as sample_logs/can/boom.toml maps it: sensor x along the segment, y perpendicular in the boom
plane, z the plane normal (the TCP node turned half a turn about y). The nodes are not
synchronous: each sends its sample 0.3 .. 4 ms after the sample time (its latency, plus 50 us
of jitter), the rate frame 0.45 ms after the acceleration frame. The bus also carries the
truck engine's J1939 EEC1 frame (extended id 0x18F00400, 10 Hz), 3 error frames and a remote
request for IMU5_ACC; 0.05 % of the IMU frames are lost, and node 3 drops out for 80 ms once.

Written with the libraries, not with tcpest: the payloads by cantools (``Message.encode``),
pump.blf by python-can's BLFWriter, pump.mf4 (ASAM bus logging, CAN_DataFrame) by asammdf, and
pump_decoded.mf4 by asammdf's own decoding of pump.mf4 with the database
(``MDF.extract_bus_logging``): channels IMU1_ACC.AccX, ... as CANape or INCA would export them.
The recordings run on the simulator's clock (start time 0, no wall-clock date), so
sample_logs/field/pump.ref.csv is their reference.
"""
from __future__ import annotations

import argparse
import datetime
import sys
import warnings
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parent.parent
SEED = 41
LATENCY_MS = (0.3, 1.7, 2.9, 4.0, 1.1)  # per node, after the sample time
GYRO_AFTER_S, JITTER_S = 0.45e-3, 50e-6
LOSS, OUTAGE = 5e-4, (3, 61.0, 0.08)  # fraction of frames lost; node 3 silent 80 ms at 61 s


def sensor_frames(log):
    """{node: (f_sensor (n, 3) m/s^2, omega_sensor (n, 3) rad/s)} from a SensorLog: the boom
    axes mapped back through the boom file's mounting (xi = +x, zeta = +y, d theta/dt = +z;
    the TCP node -x, +y, -z)."""
    out = {}
    for node, (role, prefix, fx, fz, w) in enumerate(log.imus(), 1):
        s = -1.0 if role == "tcp" else 1.0
        acc = np.column_stack([s * fx, fz, np.zeros_like(fx)])
        gyr = np.column_stack([np.zeros_like(fx), np.zeros_like(fx), s * w])
        out[node] = (acc, gyr)
    return out


def bus_messages(log, db, seconds: float, rng):
    """python-can Messages of the whole bus, in time order."""
    import can
    keep = log.t < log.t[0] + seconds
    t = log.t[keep]
    msgs = []
    for node, (acc, gyr) in sensor_frames(log).items():
        acc, gyr = acc[keep], gyr[keep]
        m_acc, m_gyr = db.get_message_by_name(f"IMU{node}_ACC"), db.get_message_by_name(f"IMU{node}_GYR")
        lat = LATENCY_MS[node - 1] * 1e-3
        for k in range(t.size):
            if node == OUTAGE[0] and OUTAGE[1] <= t[k] < OUTAGE[1] + OUTAGE[2]:
                continue
            ts = t[k] + lat + rng.normal(0, JITTER_S)
            for m, vals, names, dt, scale in ((m_acc, acc[k], ("AccX", "AccY", "AccZ"), 0.0, 1.0),
                                              (m_gyr, gyr[k], ("GyrX", "GyrY", "GyrZ"),
                                               GYRO_AFTER_S, 180 / np.pi)):
                if rng.random() < LOSS:
                    continue
                data = m.encode({n: float(v) * scale for n, v in zip(names, vals)})
                msgs.append(can.Message(timestamp=float(ts + dt), arbitration_id=m.frame_id,
                                        is_extended_id=False, data=data, channel=0))
    eec1 = db.get_message_by_name("ENGINE_EEC1")
    for ts in np.arange(t[0] + 0.0137, t[-1], 0.1):
        rpm = 1450 + 30 * np.sin(0.21 * ts)
        msgs.append(can.Message(timestamp=float(ts), arbitration_id=eec1.frame_id,
                                is_extended_id=True, data=eec1.encode({"EngineSpeed": rpm}),
                                channel=0))
    for ts in (17.3, 58.91, 102.4):
        msgs.append(can.Message(timestamp=ts, is_error_frame=True, arbitration_id=0, channel=0))
    msgs.append(can.Message(timestamp=33.3, is_remote_frame=True, is_extended_id=False,
                            arbitration_id=db.get_message_by_name("IMU5_ACC").frame_id, dlc=8,
                            channel=0))
    msgs.sort(key=lambda m: m.timestamp)
    return msgs


def write_blf(msgs, path: Path):
    import can
    with can.BLFWriter(str(path), compression_level=9) as w:
        for m in msgs:
            w.on_message_received(m)


def write_mf4(msgs, path: Path, decoded: Path, dbc: Path):
    """ASAM bus logging (CAN_DataFrame with 8 data bytes, CAN_ErrorFrame, CAN_RemoteFrame) by
    asammdf, and asammdf's decoding of it with the database."""
    from asammdf import MDF, Signal
    from asammdf.blocks.v4_blocks import SourceInformation
    from asammdf.blocks.v4_constants import BUS_TYPE_CAN, SOURCE_BUS
    src = SourceInformation(source_type=SOURCE_BUS, bus_type=BUS_TYPE_CAN)
    data = [m for m in msgs if not (m.is_error_frame or m.is_remote_frame)]
    rec = np.zeros(len(data), dtype=[("CAN_DataFrame.BusChannel", "<u1"), ("CAN_DataFrame.ID", "<u4"),
                                     ("CAN_DataFrame.IDE", "<u1"), ("CAN_DataFrame.DLC", "<u1"),
                                     ("CAN_DataFrame.DataLength", "<u1"),
                                     ("CAN_DataFrame.DataBytes", "(8,)u1"), ("CAN_DataFrame.Dir", "<u1")])
    rec["CAN_DataFrame.BusChannel"] = 1
    rec["CAN_DataFrame.ID"] = [m.arbitration_id for m in data]
    rec["CAN_DataFrame.IDE"] = [m.is_extended_id for m in data]
    rec["CAN_DataFrame.DLC"] = rec["CAN_DataFrame.DataLength"] = [m.dlc for m in data]
    rec["CAN_DataFrame.DataBytes"] = np.array([bytes(m.data).ljust(8, b"\0") for m in data], "S8").view(np.uint8).reshape(-1, 8)
    mdf = MDF(version="4.11")
    mdf.header.start_time = datetime.datetime(1970, 1, 1, tzinfo=datetime.timezone.utc)
    mdf.append(Signal(rec, np.array([m.timestamp for m in data]), name="CAN_DataFrame", source=src))
    err = [m.timestamp for m in msgs if m.is_error_frame]
    erec = np.zeros(len(err), dtype=[("CAN_ErrorFrame.BusChannel", "<u1"), ("CAN_ErrorFrame.ID", "<u4")])
    mdf.append(Signal(erec, np.array(err), name="CAN_ErrorFrame", source=src))
    rem = [m for m in msgs if m.is_remote_frame]
    rrec = np.zeros(len(rem), dtype=[("CAN_RemoteFrame.BusChannel", "<u1"), ("CAN_RemoteFrame.ID", "<u4"),
                                     ("CAN_RemoteFrame.DLC", "<u1")])
    rrec["CAN_RemoteFrame.ID"] = [m.arbitration_id for m in rem]
    rrec["CAN_RemoteFrame.DLC"] = 8
    mdf.append(Signal(rrec, np.array([m.timestamp for m in rem]), name="CAN_RemoteFrame", source=src))
    mdf.save(str(path), overwrite=True, compression=2)
    mdf.close()
    with MDF(str(path)) as raw:
        dec = raw.extract_bus_logging({"CAN": [(str(dbc), 0)]})
        dec.save(str(decoded), overwrite=True, compression=2)
        dec.close()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=120.0)
    args = ap.parse_args(argv)
    sys.path.insert(0, str(REPO))
    import cantools

    from tcpest.boom import load_boom
    from tcpest.io import read_log
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        log = read_log(REPO / "sample_logs/field/pump", load_boom(REPO / "sample_logs/field/boom.toml"))
    dbc = HERE / "imu.dbc"
    msgs = bus_messages(log, cantools.database.load_file(str(dbc)), args.seconds,
                        np.random.default_rng(SEED))
    write_blf(msgs, HERE / "pump.blf")
    write_mf4(msgs, HERE / "pump.mf4", HERE / "pump_decoded.mf4", dbc)
    for name in ("pump.blf", "pump.mf4", "pump_decoded.mf4"):
        print(f"wrote sample_logs/can/{name} ({(HERE / name).stat().st_size / 1e6:.2f} MB, "
              f"{len(msgs)} bus events)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
