"""CAN and MDF4 ingest benchmark: a one-hour recording of five CAN IMU nodes (3.6 M frames).

    python benchmarks/bench_can.py [--repeat 3] [--duration 3600] [--no-docs]

The recording: benchmarks/hour_log.py's synthetic boom (4 segment IMUs + a TCP IMU, 100 Hz)
sent as sample_logs/can/imu.dbc frames (two int16 frames per node and sample, the node
latencies of the CAN sample), mapped by sample_logs/can/boom.toml; written once into
benchmarks/.cache/ by python-can's BLFWriter (BLF) and by asammdf (MF4, ASAM bus logging),
the payloads encoded with numpy and checked against cantools' ``encode_message``.

Measured, each in a fresh process pinned to one core (best of --repeat, the call only):

* BLF: python-can's ``BLFReader`` iterating every frame (the yardstick, 1.0x) against tcpest's
  read and decode (``can_log.read_frames`` + ``frame_channels``: all 15 mapped signals) and
  the whole ``read_log`` (time base, sensor check); target: read and decode <= 1.5x;
* MF4: asammdf's own decoding (``MDF`` + ``extract_bus_logging`` with the database + ``get`` of
  the 15 mapped signals) against tcpest's ``read_log`` of the same file;
* peak memory (ru_maxrss of the child, os.wait4) of ``tcpest run`` (fast pipelines
  accel,observer,cf, CSV outputs) on the BLF, the MF4 and the same hour as ROS 2 MCAP
  (hour_log's file); target: CAN and MF4 no more than ROS 2 MCAP.

Writes its tables into docs/benchmarks.md (block bench_can.py) unless --no-docs.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(HERE))

from doctable import DocTable  # noqa: E402

CACHE = HERE / ".cache"
DBC = REPO / "sample_logs" / "can" / "imu.dbc"
BOOM = REPO / "sample_logs" / "can" / "boom.toml"
VERSION = "v1"
LATENCY_S = (0.0003, 0.0017, 0.0029, 0.004, 0.0011)  # per node, as the CAN sample
GYRO_AFTER_S = 0.00045
TARGET_BLF, PIPES = 1.5, "accel,observer,cf"


def _paths(duration: float) -> dict:
    tag = f"can_hour_{VERSION}" if duration == 3600 else f"can_{duration:g}s_{VERSION}"
    return {"blf": CACHE / f"{tag}.blf", "mf4": CACHE / f"{tag}.mf4"}


def node_frames(log):
    """(stamps (m,), ids (m,), payloads (m, 8)) of the five nodes, time-ordered, encoded with
    numpy as imu.dbc lays them out (three Intel int16 per frame: acc 1 mm/s^2, rate 0.01
    deg/s per bit) and mounted as boom.toml maps them."""
    ts, ids, pl = [], [], []
    for node, (role, _, fx, fz, w) in enumerate(log.imus(), 1):
        s = -1.0 if role == "tcp" else 1.0
        z = np.zeros_like(fx)
        acc = np.column_stack([s * fx, fz, z]) / 0.001
        gyr = np.column_stack([z, z, s * np.degrees(w)]) / 0.01
        for vals, fid, dt in ((acc, 0x180 + node, 0.0), (gyr, 0x280 + node, GYRO_AFTER_S)):
            raw = np.clip(np.rint(vals), -32768, 32767).astype("<i2")
            p = np.zeros((raw.shape[0], 8), np.uint8)
            p[:, :6] = raw.view(np.uint8).reshape(-1, 6)
            ts.append(log.t + LATENCY_S[node - 1] + dt)
            ids.append(np.full(raw.shape[0], fid, np.uint32))
            pl.append(p)
    t, i, p = np.concatenate(ts), np.concatenate(ids), np.concatenate(pl)
    order = np.argsort(t, kind="stable")
    return t[order], i[order], p[order]


def _check_encoding(t, ids, payload):
    """The numpy payloads decode with cantools to what was encoded (a few frames per id)."""
    import cantools
    db = cantools.database.load_file(str(DBC))
    for fid in np.unique(ids):
        k = np.flatnonzero(ids == fid)[:3]
        m = db.get_message_by_frame_id(int(fid))
        for j in k:
            vals = m.decode(bytes(payload[j]))
            again = np.frombuffer(m.encode(vals), np.uint8)
            assert np.array_equal(again, payload[j]), (hex(fid), vals)


def generate(duration: float) -> None:
    """Write the BLF and the MF4 of the hour (a child process: the parent never holds them)."""
    import can
    from asammdf import MDF, Signal
    from asammdf.blocks.v4_blocks import SourceInformation
    from asammdf.blocks.v4_constants import BUS_TYPE_CAN, SOURCE_BUS
    from hour_log import hour_sensor_log
    paths = _paths(duration)
    CACHE.mkdir(parents=True, exist_ok=True)
    log, _ = hour_sensor_log(duration)
    t, ids, payload = node_frames(log)
    _check_encoding(t, ids, payload)
    t0 = time.perf_counter()
    tmp = paths["blf"].with_suffix(".tmp.blf")
    with can.BLFWriter(str(tmp)) as w:
        add, msg, raw = w.on_message_received, can.Message, payload.tobytes()
        for k, (ts, fid) in enumerate(zip(t.tolist(), ids.tolist())):
            add(msg(timestamp=ts, arbitration_id=fid, is_extended_id=False,
                    data=raw[8 * k:8 * k + 8], channel=0))
    os.replace(tmp, paths["blf"])
    print(f"bench_can: wrote {paths['blf']} ({paths['blf'].stat().st_size / 1e6:.0f} MB, "
          f"{t.size} frames, {time.perf_counter() - t0:.0f} s)", file=sys.stderr)
    rec = np.zeros(t.size, dtype=[("CAN_DataFrame.BusChannel", "<u1"),
                                  ("CAN_DataFrame.ID", "<u4"), ("CAN_DataFrame.IDE", "<u1"),
                                  ("CAN_DataFrame.DataLength", "<u1"),
                                  ("CAN_DataFrame.DataBytes", "(8,)u1")])
    rec["CAN_DataFrame.ID"], rec["CAN_DataFrame.DataLength"] = ids, 8
    rec["CAN_DataFrame.BusChannel"] = 1
    rec["CAN_DataFrame.DataBytes"] = payload
    mdf = MDF(version="4.11")
    import datetime
    mdf.header.start_time = datetime.datetime(1970, 1, 1, tzinfo=datetime.timezone.utc)
    mdf.append(Signal(rec, t, name="CAN_DataFrame",
                      source=SourceInformation(source_type=SOURCE_BUS, bus_type=BUS_TYPE_CAN)))
    tmp = paths["mf4"].with_suffix(".tmp.mf4")
    mdf.save(str(tmp), overwrite=True, compression=0)
    mdf.close()
    os.replace(tmp, paths["mf4"])
    print(f"bench_can: wrote {paths['mf4']} ({paths['mf4'].stat().st_size / 1e6:.0f} MB)",
          file=sys.stderr)


CHILD = r"""
import json, os, resource, sys, time, warnings
try:
    os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
except (AttributeError, OSError):
    pass
task, path, boom_path, dbc = sys.argv[1:5]
import numpy, can, cantools, asammdf
from tcpest.boom import load_boom
from tcpest.io import read_log
from tcpest.io.can_log import can_plan, frame_channels, read_frames
warnings.simplefilter("ignore")
boom = load_boom(boom_path)
t0 = time.perf_counter()
if task == "iterate":
    n = 0
    for m in can.BLFReader(path):
        n += 1
elif task == "decode":
    plan, keys, _ = can_plan(path, boom, None, None)
    frames, _ = read_frames(path, "blf")
    chans = frame_channels(path, frames, plan, keys)[0]
    n = frames.n
elif task == "asammdf":
    with asammdf.MDF(path) as mdf:
        dec = mdf.extract_bus_logging({"CAN": [(dbc, 0)]})
        names = [s.name for s in can_plan(path, boom, None, None)[0]]
        n = sum(dec.get(nm).samples.size for nm in names)
        dec.close()
else:
    n = read_log(path, boom).n_samples
dt = time.perf_counter() - t0
print(json.dumps({"s": dt, "n": n, "rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def measure(task: str, path, repeat: int) -> dict:
    best = None
    for _ in range(repeat):
        out = subprocess.run([sys.executable, "-c", CHILD, task, str(path), str(BOOM), str(DBC)],
                             capture_output=True, text=True, check=True, cwd=REPO).stdout
        r = json.loads(out.strip().splitlines()[-1])
        if best is None or r["s"] < best["s"]:
            best = r
    return best


def run_peak(path, boom) -> dict:
    """Wall time and peak RSS of ``tcpest run`` (fast pipelines, CSV outputs) on ``path``."""
    with tempfile.TemporaryDirectory() as tmp:
        argv = [sys.executable, "-m", "tcpest_cli", "run", str(path), "--pipelines", PIPES,
                "--outputs", "csv", "--out", os.path.join(tmp, "run"), "-q"]
        if boom:
            argv += ["--boom", str(boom)]
        t0 = time.perf_counter()
        proc = subprocess.Popen(argv, cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        err = proc.stderr.read().decode()
        _, status, usage = os.wait4(proc.pid, 0)
        if os.waitstatus_to_exitcode(status) != 0:
            raise SystemExit(f"bench_can: tcpest run failed on {path}:\n{err}")
        return {"s": time.perf_counter() - t0, "rss_mb": usage.ru_maxrss / 1024}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--duration", type=float, default=3600.0, help="length in s (default 1 h)")
    ap.add_argument("--no-docs", action="store_true", help="print only, do not update the docs")
    args = ap.parse_args(argv)
    paths = _paths(args.duration)
    if not all(p.exists() for p in paths.values()):
        subprocess.run([sys.executable, __file__, "--generate", repr(args.duration)], check=True)
    from hour_log import make_hour_log
    ros2 = make_hour_log(duration=args.duration, formats=("ros2",))["ros2"]
    out = DocTable(__file__)
    it = measure("iterate", paths["blf"], args.repeat)
    dec = measure("decode", paths["blf"], args.repeat)
    blf = measure("read_log", paths["blf"], args.repeat)
    own = measure("asammdf", paths["mf4"], args.repeat)
    mf4 = measure("read_log", paths["mf4"], args.repeat)
    n = it["n"]
    out.print(f"CAN ingest of a {args.duration / 3600:g} h recording, 5 IMU nodes x 2 frames at "
              f"100 Hz ({n / 1e6:.2f} M frames, 15 mapped signals; one core, best of "
              f"{args.repeat})\n")
    out.print("| file | MB | measured | s | ratio | target | peak RSS MB |")
    out.print("|---|---:|---|---:|---:|---|---:|")
    mb = {k: p.stat().st_size / 1e6 for k, p in paths.items()}
    ok = "met" if dec["s"] / it["s"] <= TARGET_BLF else "MISSED"
    rows = [("BLF (python-can BLFWriter)", mb["blf"], "python-can BLFReader iterating every frame (yardstick)", it, 1.0, ""),
            ("", None, "tcpest read + decode (read_frames + frame_channels)", dec, dec["s"] / it["s"], f"<= {TARGET_BLF} ({ok})"),
            ("", None, "tcpest read_log (+ time base, sensor check)", blf, blf["s"] / it["s"], ""),
            ("MF4 bus logging (asammdf)", mb["mf4"], "asammdf MDF + extract_bus_logging + get (its own decoding)", own, 1.0, ""),
            ("", None, "tcpest read_log", mf4, mf4["s"] / own["s"], "")]
    for name, size, what, r, ratio, target in rows:
        out.print(f"| {name} | {'' if size is None else f'{size:.0f}'} | {what} | {r['s']:.2f} | "
                  f"{ratio:.2f} | {target} | {r['rss_mb']:.0f} |")
    peaks = {"ROS 2 MCAP (hour_log)": run_peak(ros2, None), "BLF": run_peak(paths["blf"], BOOM),
             "MF4": run_peak(paths["mf4"], BOOM)}
    ref = peaks["ROS 2 MCAP (hour_log)"]["rss_mb"]
    out.print(f"\nPeak memory of `tcpest run LOG --pipelines {PIPES} --outputs csv` on the same "
              "hour (one run each; target: no more than ROS 2 MCAP)\n")
    out.print("| log | wall s | peak RSS MB | vs ROS 2 MCAP |")
    out.print("|---|---:|---:|---|")
    for name, r in peaks.items():
        verdict = "" if name.startswith("ROS") else ("met" if r["rss_mb"] <= ref else "MISSED")
        out.print(f"| {name} | {r['s']:.1f} | {r['rss_mb']:.0f} | {r['rss_mb'] / ref:.2f} {verdict} |")
    out.publish(["--no-docs"] if args.no_docs else [])
    return 0


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "--generate":
        sys.path.insert(0, str(REPO))
        generate(float(sys.argv[2]))
    else:
        sys.exit(main())
