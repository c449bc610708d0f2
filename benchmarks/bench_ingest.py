"""Ingest benchmark: 1-hour log (1.8 M IMU messages) to SensorLog vs the practical floors.

Prints a markdown table. Each measurement runs in a fresh subprocess pinned to one core
(``os.sched_setaffinity``), timing only the call (imports excluded); the best of ``--repeat``
runs is reported with the peak resident memory of that process (ru_maxrss, includes the
interpreter and libraries). Floors: the mcap package's stream reader iterating every record of
the same file without decoding messages; ``pandas.read_csv`` of the same CSV.

    python benchmarks/bench_ingest.py [--repeat 3] [--duration 3600] [--no-docs]

Writes its table into docs/benchmarks.md (block bench_ingest.py).
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

CHILD = r"""
import json, os, resource, sys, time, warnings
try:
    os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
except (AttributeError, OSError):
    pass
task, path = sys.argv[1], sys.argv[2]
import numpy, pandas
from mcap.stream_reader import StreamReader
from tcpest.io import read_log
warnings.simplefilter("ignore")
t0 = time.perf_counter()
if task == "ingest":
    n = read_log(path).n_samples
elif task == "pandas":
    n = len(pandas.read_csv(path))
else:
    n = 0
    with open(path, "rb") as f:
        for rec in StreamReader(f).records:
            n += 1
dt = time.perf_counter() - t0
print(json.dumps({"s": dt, "n": n, "rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def measure(task: str, path: str, repeat: int) -> dict:
    best = None
    for _ in range(repeat):
        out = subprocess.run([sys.executable, "-c", CHILD, task, path], capture_output=True,
                             text=True, check=True).stdout
        r = json.loads(out.strip().splitlines()[-1])
        if best is None or r["s"] < best["s"]:
            best = r
    return best


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--duration", type=float, default=3600.0, help="log length in s (default 1 h)")
    ap.add_argument("--no-docs", action="store_true", help="print only, do not update the docs")
    args = ap.parse_args(argv)
    from doctable import DocTable
    out = DocTable(__file__)
    from hour_log import make_hour_log
    paths = make_hour_log(duration=args.duration)
    rows = []
    for fmt, floor, target in (("ros2", "mcap StreamReader records", 1.5),
                               ("json", "mcap StreamReader records", 1.5),
                               ("csv", "pandas.read_csv", 1.3)):
        p = paths[fmt]
        ing = measure("ingest", p, args.repeat)
        flo = measure("pandas" if fmt == "csv" else "records", p, args.repeat)
        ratio = ing["s"] / flo["s"]
        rows.append((fmt, os.path.getsize(p) / 1e6, ing, floor, flo, ratio, target))
    name = {"ros2": "ROS 2 MCAP (CDR Imu, uncompressed)", "json": "JSON MCAP (sample msgs, zstd)",
            "csv": "canonical CSV"}
    out.print(f"Ingest of a {args.duration / 3600:g} h log, 100 Hz, 4 segment + 1 TCP IMU "
              f"(one core, best of {args.repeat}; includes the sensor check)\n")
    out.print("| format | file MB | ingest to SensorLog s | floor | floor s | ratio | target | "
              "peak RSS ingest MB | peak RSS floor MB |")
    out.print("|---|---:|---:|---|---:|---:|---:|---:|---:|")
    for fmt, mb, ing, floor, flo, ratio, target in rows:
        ok = "met" if ratio <= target else "MISSED"
        out.print(f"| {name[fmt]} | {mb:.0f} | {ing['s']:.2f} | {floor} | {flo['s']:.2f} | "
                  f"{ratio:.2f} | <= {target} ({ok}) | {ing['rss_mb']:.0f} | {flo['rss_mb']:.0f} |")
    out.publish(["--no-docs"] if args.no_docs else [])


if __name__ == "__main__":
    main()
