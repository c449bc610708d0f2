"""EKF benchmark: ekf_attitude, ekf, ekf_rts on 10 min, 1 h and 3 h logs at 100 Hz (4 + 1 IMUs).

Usage: python benchmarks/bench_ekf.py [--sizes 600,3600,10800] [--repeat 3] [--ref-seconds 30]
                                      [--skip-run] [--no-docs]

Measures, each in its own process so that peak memory is per measurement:
* the yardstick: ``mcap.reader.NonSeekingReader(f).iter_messages()`` over the hour's ROS 2 MCAP
  file of ``benchmarks/hour_log.py`` (best of 3; CPU seconds, the measure that a shared machine
  disturbs least, and wall clock);
* the compiled kernels' first call: with an empty numba cache (compilation) and with the cache
  written by that run (loading), on a 10 s log;
* per log length (the SensorLog of ``hour_log.hour_sensor_log`` built in memory): each
  pipeline's CPU time (best of --repeat; one run for logs over 1 h), the resident memory after
  building the log and the peak while the three pipelines run (the kernel's high-water mark,
  reset after building the log);
* ``tcpest run --pipelines ekf_attitude,ekf,ekf_rts`` on the hour's ROS 2 file (CPU and wall
  clock, peak RSS), and the same without the writers (read the file, run the three pipelines);
* the filterpy reference (``implementation = "filterpy"``) on the first --ref-seconds of the hour,
  extrapolated linearly (both are O(n)), and the largest difference fast vs filterpy there.
Writes the tables into docs/benchmarks.md (block bench_ekf.py) unless --no-docs.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(HERE))

from doctable import DocTable  # noqa: E402

NAMES = ("ekf_attitude", "ekf", "ekf_rts")
TARGET_RATIO = 3.0  # the three pipelines within a run of <= 3x the yardstick
TARGET_RSS_MB = 1024.0


def _child(code: str, env: dict | None = None) -> dict:
    """Run ``code`` (which prints one JSON line last) in a fresh interpreter; its result plus the
    child's peak RSS (MB) from the kernel."""
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True,
                            cwd=REPO, env={**os.environ, **(env or {})})
    out = proc.stdout.read()
    _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise SystemExit(f"bench_ekf: child failed ({proc.returncode}):\n{code}")
    res = json.loads(out.strip().splitlines()[-1])
    res["child_peak_mb"] = usage.ru_maxrss / 1024
    res["child_cpu_s"] = usage.ru_utime + usage.ru_stime
    return res


PRELUDE = f"""
import json, sys, time
sys.path.insert(0, {str(HERE)!r})
"""


def yardstick(path: str) -> dict:
    return _child(PRELUDE + f"""
from mcap.reader import NonSeekingReader
wall = cpu = 1e9
for _ in range(3):
    t0, c0 = time.perf_counter(), time.process_time()
    with open({path!r}, "rb") as f:
        n = sum(1 for _ in NonSeekingReader(f).iter_messages())
    wall, cpu = min(wall, time.perf_counter() - t0), min(cpu, time.process_time() - c0)
print(json.dumps({{"seconds": cpu, "wall": wall, "messages": n}}))
""")


def first_calls(cache_dir: str) -> dict:
    """Per pipeline: first call in a fresh process (compile or load from cache_dir), then warm."""
    code = PRELUDE + f"""
from hour_log import hour_sensor_log
log, boom = hour_sensor_log(duration=10.0)
t0 = time.perf_counter()
from tcpest.estimate.pipelines import get_pipeline
fns = [get_pipeline(n) for n in {NAMES!r}]
out = {{"import": time.perf_counter() - t0}}
for name, fn in zip({NAMES!r}, fns):
    t0 = time.perf_counter(); fn(log, boom); t1 = time.perf_counter(); fn(log, boom)
    out[name] = [t1 - t0, time.perf_counter() - t1]
print(json.dumps(out))
"""
    env = {"NUMBA_CACHE_DIR": cache_dir}
    return {"compile": _child(code, env), "cached": _child(code, env)}


def per_size(duration: float, repeat: int) -> dict:
    return _child(PRELUDE + f"""
from hour_log import hour_sensor_log
from tcpest.estimate.pipelines import get_pipeline

def rss(key):
    return next(int(l.split()[1]) for l in open("/proc/self/status") if l.startswith(key)) / 1024

log, boom = hour_sensor_log(duration={duration!r})
fns = {{n: get_pipeline(n) for n in {NAMES!r}}}
for fn in fns.values():
    fn(log.slice(slice(0, 500)), boom)  # load the compiled kernels
out = {{"n": log.n_samples, "rss_log_mb": rss("VmRSS")}}
with open("/proc/self/clear_refs", "w") as f:
    f.write("5")  # reset the peak RSS (VmHWM) to the current RSS
for name, fn in fns.items():
    best = 1e9
    for _ in range({repeat!r}):
        t0 = time.process_time()
        res = fn(log, boom)
        best = min(best, time.process_time() - t0)
        del res
    out[name] = best
out["peak_mb"] = rss("VmHWM")
print(json.dumps(out))
""")


def whole_run(path: str, out_dir: str) -> dict:
    """``tcpest run`` in a child; the run folder goes next to the cached log (benchmarks/.cache)."""
    t0 = time.perf_counter()
    res = _child(f"""
import json, sys
from tcpest_cli.main import main
rc = main(["run", {path!r}, "--pipelines", "ekf_attitude,ekf,ekf_rts", "--out", {out_dir!r},
           "--quiet"])
print(json.dumps({{"rc": rc}}))
""")
    res["seconds"] = time.perf_counter() - t0
    if res["rc"] != 0:
        raise SystemExit(f"bench_ekf: tcpest run failed (exit {res['rc']})")
    return res


def read_and_pipelines(path: str) -> dict:
    return _child(PRELUDE + f"""
from tcpest.boom import load_boom
from tcpest.estimate.pipelines import get_pipeline
from tcpest.io import read_log
t0 = time.perf_counter()
log = read_log({path!r})
t1 = time.perf_counter()
boom = load_boom()
out = {{"read": t1 - t0}}
keep = []
for name in {NAMES!r}:
    t = time.perf_counter()
    keep.append(get_pipeline(name)(log, boom))  # results kept, as a run keeps them
    out[name] = time.perf_counter() - t
print(json.dumps(out))
""")


def reference(ref_seconds: float) -> dict:
    return _child(PRELUDE + f"""
import numpy as np
from hour_log import hour_sensor_log
from tcpest.estimate.pipelines import get_pipeline
log, boom = hour_sensor_log()
n = log.n_samples
part = log.slice(slice(0, int(round({ref_seconds!r} * log.fs))))
out = {{"scale": n / part.n_samples}}
for name in {NAMES!r}:
    fn = get_pipeline(name)
    fast = fn(part, boom)
    t0 = time.process_time()
    ref = fn(part, boom, {{"implementation": "filterpy"}})
    out[name] = [time.process_time() - t0,
                 max(float(np.max(np.abs(fast.y_tcp - ref.y_tcp))),
                     float(np.max(np.abs(fast.theta - ref.theta))))]
print(json.dumps(out))
""")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="600,3600,10800", help="log lengths in s (comma-separated)")
    ap.add_argument("--repeat", type=int, default=3, help="best of this many runs (logs <= 1 h)")
    ap.add_argument("--ref-seconds", type=float, default=30.0,
                    help="length of the slice run through the filterpy reference (s)")
    ap.add_argument("--skip-run", action="store_true", help="leave out the whole tcpest run")
    ap.add_argument("--no-docs", action="store_true", help="print only, do not write the docs")
    args = ap.parse_args(argv)

    from hour_log import make_hour_log

    ros2 = make_hour_log()["ros2"]
    out = DocTable(__file__)
    load = os.getloadavg()[0]
    ys = yardstick(ros2)
    with tempfile.TemporaryDirectory() as tmp:
        fc = first_calls(str(Path(tmp) / "numba-cache"))
    sizes = {float(s): per_size(float(s), args.repeat if float(s) <= 3600 else 1)
             for s in args.sizes.split(",")}
    run_dir = Path(ros2).parent / "bench_ekf_run"
    shutil.rmtree(run_dir, ignore_errors=True)
    run = None if args.skip_run else whole_run(ros2, str(run_dir))
    shutil.rmtree(run_dir, ignore_errors=True)
    rp = read_and_pipelines(ros2)
    ref = reference(args.ref_seconds)
    _tables(out, ys, fc, sizes, run, rp, ref, args, load)
    if not args.no_docs:
        out.publish([])
    return 0


def _tables(out, ys, fc, sizes, run, rp, ref, args, load):
    out.print(f"Machine: 2 cores, load average {load:.1f} at the start "
              f"({'loaded' if load > 1.5 else 'otherwise idle'}). Yardstick: "
              f"`NonSeekingReader(f).iter_messages()` over the hour's ROS 2 MCAP "
              f"({ys['messages']} messages) takes **{ys['seconds']:.2f} CPU s** "
              f"({ys['wall']:.2f} s wall; best of 3).\n")
    out.print("| log | samples | ekf_attitude s | ekf s | ekf_rts s | all three s | "
              "x yardstick | RSS with the log MB | peak RSS in the pipelines MB |")
    out.print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for dur, r in sizes.items():
        tot = sum(r[n] for n in NAMES)
        out.print(f"| {dur / 3600:g} h | {r['n']} | {r['ekf_attitude']:.2f} | {r['ekf']:.2f} | "
                  f"{r['ekf_rts']:.2f} | **{tot:.2f}** | {tot / ys['seconds']:.2f} | "
                  f"{r['rss_log_mb']:.0f} | {r['peak_mb']:.0f} |")
    out.print(f"\nCPU seconds, best of {args.repeat} up to 1 h (one run above), against the "
              "yardstick's CPU seconds; each length in its own process, peak RSS = the process's "
              "high-water mark while the three run (log and results included).\n")
    out.print("| first call (10 s log) | import s | ekf_attitude s | ekf s | ekf_rts s |")
    out.print("|---|---:|---:|---:|---:|")
    for key, label in (("compile", "empty numba cache (compiles)"), ("cached", "cache written")):
        r = fc[key]
        cells = " | ".join(f"{r[n][0]:.2f}" for n in NAMES)
        out.print(f"| {label} | {r['import']:.2f} | {cells} |")
    r = fc["cached"]
    out.print("| compiled, second call | | " + " | ".join(f"{r[n][1]:.3f}" for n in NAMES) + " |")
    out.print("")
    if run is not None:
        lim = TARGET_RATIO * ys["seconds"]
        out.print(f"Whole `tcpest run --pipelines ekf_attitude,ekf,ekf_rts` on the hour's ROS 2 "
                  f"MCAP: {run['child_cpu_s']:.1f} CPU s ({run['seconds']:.1f} s wall), peak RSS "
                  f"{run['child_peak_mb']:.0f} MB. Without the writers (read into a SensorLog, "
                  f"then the three pipelines): {rp['child_cpu_s']:.1f} CPU s (wall: read "
                  f"{rp['read']:.2f} s, pipelines {sum(rp[n] for n in NAMES):.2f} s), peak RSS "
                  f"{rp['child_peak_mb']:.0f} MB. Target: the whole run <= {lim:.1f} CPU s "
                  f"({TARGET_RATIO:g}x the yardstick) -> "
                  f"{'met' if run['child_cpu_s'] <= lim else 'missed'}; reading + the three "
                  f"pipelines {'within' if rp['child_cpu_s'] <= lim else 'over'} it; "
                  f"peak RSS <= {TARGET_RSS_MB:.0f} MB -> "
                  f"{'met' if run['child_peak_mb'] <= TARGET_RSS_MB else 'missed'} for the run, "
                  f"{'met' if rp['child_peak_mb'] <= TARGET_RSS_MB else 'missed'} without the "
                  "writers.\n")
    out.print(f"filterpy reference on the first {args.ref_seconds:g} s, extrapolated "
              f"x{ref['scale']:.0f} to the hour: " + ", ".join(
                  f"{n} {ref[n][0] * ref['scale']:.0f} s (max abs diff fast vs filterpy "
                  f"{ref[n][1]:.1e})" for n in NAMES) + ".")


if __name__ == "__main__":
    sys.exit(main())
