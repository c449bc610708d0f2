"""End-to-end benchmark of ``tcpest run`` on long ROS 2 recordings: 10 min, 1 h and 3 h.

Usage: python benchmarks/bench_run.py [--sizes 600,3600,10800] [--sets default,fast,kalman]
                                      [--repeat 3] [--prepare] [--no-docs]

The logs: ``benchmarks/hour_log.py``'s synthetic boom (4 segment IMUs + a TCP IMU at 100 Hz)
as uncompressed ROS 2 ``sensor_msgs/msg/Imu`` MCAP, cached in ``benchmarks/.cache/`` (the hour
is hour_log's own file; the others are generated on first use, ``--prepare`` only does that).

Measured, every run in its own process (peak RSS and CPU time from the kernel, ``os.wait4``):

* the yardstick: ``mcap.reader.NonSeekingReader(f).iter_messages()`` merely iterating the
  hour's messages (best of --repeat, wall clock; its CPU time too);
* per size and pipeline set, the real CLI: for the default set exactly what a user runs,
  ``tcpest run LOG --out DIR -q`` (the default pipelines and outputs); for the other sets
  ``tcpest run LOG --pipelines ... --outputs csv,mcap[,parquet] -q`` (every output; parquet
  when pyarrow is installed): wall clock, CPU time, peak RSS, and the ratio to the yardstick
  (scaled to the log's length: iterating is linear in the number of messages);
* per size and pipeline set, the same steps through the library in one more process, timed
  at each ``progress`` callback of ``run_pipelines`` and ``write_run`` (what the CLI's progress
  display shows): reading, each pipeline, metrics, each writer.

Targets (the hour): the default set (what ``tcpest run LOG`` runs, from the registry:
accel, accel_lp, observer, cf, cf3, ekf, ekf_rts) <= 2x the yardstick and <= 800 MB peak; on
request (``--sets``) the fast set (accel, observer, cf) <= 1.5x and <= 600 MB, the Kalman set
(ekf_attitude, ekf, ekf_rts) <= 3x and <= 1 GB. Writes its tables into docs/benchmarks.md
(block bench_run.py) unless --no-docs.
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



def run_defaults() -> tuple[tuple[str, ...], str]:
    """``tcpest run``'s default pipelines and outputs, asked of a child process: importing the
    library here would load numba into this process, and a measured child's peak RSS starts
    from ours."""
    code = ("from tcpest.estimate.pipelines import DEFAULT_PIPELINES; "
            "from tcpest.runfolder import DEFAULT_OUTPUTS; "
            "print(','.join(DEFAULT_PIPELINES)); print(','.join(DEFAULT_OUTPUTS))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    pipes, outputs = out.stdout.split()
    return tuple(pipes.split(",")), outputs


SETS = {"default": None, "fast": ("accel", "observer", "cf"),
        "kalman": ("ekf_attitude", "ekf", "ekf_rts")}
TARGETS = {"default": (2.0, 800.0), "fast": (1.5, 600.0),
           "kalman": (3.0, 1024.0)}  # ratio, peak RSS MB (the hour)


def ros2_log(duration: float) -> str:
    """The cached ROS 2 MCAP of ``duration`` seconds (hour_log's, generated on first use)."""
    from hour_log import make_hour_log
    return make_hour_log(duration=duration, formats=("ros2",))["ros2"]


def _child(argv: list[str], allow_failure: bool = False) -> dict:
    """Run ``argv``; its wall time, CPU time (user + system) and peak RSS (MB) from the kernel,
    plus the JSON its last stdout line holds, if any. A failing run is an error (or, with
    ``allow_failure``, a result {"error": its last stderr line})."""
    with tempfile.TemporaryFile(mode="w+") as err:
        t0 = time.perf_counter()
        proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=err, cwd=REPO, text=True)
        out = proc.stdout.read()
        _, status, usage = os.wait4(proc.pid, 0)
        wall = time.perf_counter() - t0
        proc.returncode = os.waitstatus_to_exitcode(status)
        err.seek(0)
        msg = err.read()
    if proc.returncode != 0:
        last = (msg.strip().splitlines() or ["(no message)"])[-1]
        if allow_failure:
            return {"error": last}
        raise SystemExit(f"bench_run: failed: {' '.join(argv)}\n{msg}")
    lines = out.strip().splitlines()
    res = json.loads(lines[-1]) if lines and lines[-1].startswith("{") else {}
    return {**res, "wall": wall, "cpu": usage.ru_utime + usage.ru_stime,
            "peak_mb": usage.ru_maxrss / 1024}


YARDSTICK = """
import json, sys
from mcap.reader import NonSeekingReader
with open(sys.argv[1], "rb") as f:
    n = sum(1 for _ in NonSeekingReader(f).iter_messages())
print(json.dumps({"messages": n}))
"""

STAGES = """
import json, resource, sys, time
from tcpest.boom import load_boom
from tcpest.io import read_log
from tcpest.runfolder import parse_outputs, write_run
from tcpest.runner import run_pipelines
log_path, pipes, outputs, out = sys.argv[1], sys.argv[2].split(","), sys.argv[3], sys.argv[4]
marks = []
step = lambda what: marks.append((what, time.perf_counter(), time.process_time(),
                                   resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024))
step("reading")
log = read_log(log_path, None)
run = run_pipelines(log, load_boom(None), pipes, None, progress=step)
write_run(run, out, force=True, outputs=parse_outputs(outputs), progress=step)
step("end")
print(json.dumps({"stages": {a[0]: [b[1] - a[1], b[2] - a[2], b[3]]
                             for a, b in zip(marks, marks[1:])}, "samples": log.n_samples}))
"""


CANDIDATES = """
import io, json, sys, time
import numpy as np, pandas as pd
sys.path.insert(0, {here!r})
from timing import best_cpu
from tcpest.runfolder import write_estimates_csv
rng = np.random.default_rng(1)
n, k = 36000, 25  # 6 min at 100 Hz, 25 estimate columns (the fast set's width)
cols = {{"t": np.arange(n) / 100.0}}
for j in range(k):
    cols[f"c{{j}}"] = np.cumsum(rng.normal(size=n)) * 10.0 ** rng.integers(-4, 2)
M = np.column_stack([cols[c] for c in cols])
out = {{}}
def pandas_csv():
    df = pd.DataFrame(cols); df["t"] = [repr(v) for v in cols["t"].tolist()]
    df.to_csv(io.StringIO(), index=False, float_format="%.10g")
def savetxt():
    np.savetxt(io.StringIO(), M, fmt="%.10g", delimiter=",")
def rows():
    fmt = "%r" + ",%.10g" * k + "\\n"
    "".join([fmt % tuple(r) for r in M.tolist()])
def csvmod():
    import csv
    w = csv.writer(io.StringIO())
    w.writerows([repr(r[0])] + ["%.10g" % v for v in r[1:]] for r in M.tolist())
def numtext():
    write_estimates_csv("/dev/null", cols)
fns = {{"pandas DataFrame.to_csv(float_format='%.10g') (the writer before)": pandas_csv,
        "numpy.savetxt(fmt='%.10g')": savetxt, "csv.writer, '%.10g' % v per cell": csvmod,
        "one '%r,%.10g,...' % row per row": rows,
        "tcpest.io.numtext (write_estimates_csv)": numtext}}
try:
    import pyarrow as pa, pyarrow.csv as pcsv
    tbl = pa.table(cols)
    fns["pyarrow.csv.write_csv (shortest repr, not %.10g: other bytes)"] = (
        lambda: pcsv.write_csv(tbl, io.BytesIO()))
except ImportError:
    pass
for name, fn in fns.items():
    out[name] = best_cpu(fn, 3)[0] / (n * (k + 1)) * 1e9
print(json.dumps(out))
"""


def yardstick(path: str, repeat: int) -> dict:
    runs = [_child([sys.executable, "-c", YARDSTICK, path]) for _ in range(repeat)]
    return min(runs, key=lambda r: r["wall"])


def measure(path: str, pipes, outputs: str, tmp: str, default: bool = False) -> dict:
    """The real CLI (total, CPU, peak RSS) and the library's stages, each in its own process;
    ``default``: the CLI without --pipelines and --outputs (``pipes`` and ``outputs`` are then
    the defaults, for the library run). {"error": ...} when the CLI fails."""
    out = os.path.join(tmp, "run")
    chosen = [] if default else ["--pipelines", ",".join(pipes), "--outputs", outputs]
    cli = _child([sys.executable, "-m", "tcpest_cli", "run", path, *chosen, "--out", out,
                  "--force", "-q"], allow_failure=True)
    if "error" in cli:
        return cli
    stages = _child([sys.executable, "-c", STAGES, path, ",".join(pipes), outputs, out + "-lib"])
    return {"cli": cli, "stages": stages["stages"], "samples": stages["samples"],
            "stages_peak_mb": stages["peak_mb"]}


def print_set(doc, name: str, pipes, outputs: str, rows: list, ys: dict) -> None:
    """The table of one pipeline set (stages, totals, ratios, RSS), the RSS fit and the target."""
    writers = [w for w in ("estimates.csv", "estimates.parquet", "estimates.mcap")
               if w.split(".")[1] in outputs.split(",")]
    how = ("`tcpest run LOG` (the default pipelines and outputs)" if name == "default"
           else f"`--pipelines {','.join(pipes)} --outputs {outputs}`")
    doc.print(f"**{name}** ({', '.join(pipes)}; {outputs}), {how}: stages in s wall (from the "
              "library run's progress callbacks), total, CPU and peak RSS of the CLI run")
    doc.print()
    head = ["log", "read"] + list(pipes) + ["metrics"] + writers
    doc.print("| " + " | ".join(head + ["total s", "CPU s", "x yardstick (wall)",
                                       "x yardstick (CPU)", "peak RSS MB",
                                       "peak RSS after reading MB"]) + " |")
    doc.print("|---|" + "---:|" * (len(head) + 5))
    for s, r in rows:
        label = f"{s / 60:g} min" if s < 3600 else f"{s / 3600:g} h"
        if "error" in r:
            doc.print(f"| {label} | run failed: {r['error']} |" + " |" * (len(head) + 4))
            continue
        st, cli = r["stages"], r["cli"]
        cells = [label, f"{st['reading'][0]:.2f}"]
        cells += [f"{st[p][0]:.2f}" if p in st else "-" for p in pipes]
        cells += [f"{st['metrics'][0]:.2f}"] + [f"{st[w][0]:.2f}" for w in writers]
        scale = s / 3600.0  # the yardstick scaled to the log's length (linear in messages)
        cells += [f"{cli['wall']:.1f}", f"{cli['cpu']:.1f}",
                  f"{cli['wall'] / (ys['wall'] * scale):.2f}",
                  f"{cli['cpu'] / (ys['cpu'] * scale):.2f}", f"{cli['peak_mb']:.0f}",
                  f"{st['reading'][2]:.0f}"]
        doc.print("| " + " | ".join(cells) + " |")
    doc.print()
    hour_row = next((r for s, r in rows if s == 3600.0 and "error" not in r), None)
    if hour_row is not None:  # where the hour's time goes, from the library run's stages
        st = hour_row["stages"]
        total = sum(v[0] for v in st.values())
        share = lambda keys: 100 * sum(st[k][0] for k in keys if k in st) / total
        kalman = [p for p in pipes if p.startswith("ekf")]
        doc.print(f"1 h, share of the library run's stage time: reading {share(['reading']):.0f} %, "
                  f"pipelines {share(pipes):.0f} %"
                  + (f" ({', '.join(kalman)} {share(kalman):.0f} %)" if kalman else "")
                  + f", metrics {share(['metrics']):.0f} %, writers {share(writers):.0f} %")
        doc.print()
    ok_rows = [(s, r) for s, r in rows if "error" not in r]
    sz = [s / 3600.0 for s, _ in ok_rows]
    mb = [r["cli"]["peak_mb"] for _, r in ok_rows]
    if len(sz) > 1:
        slope, icpt = np.polyfit(sz, mb, 1)
        doc.print(f"peak RSS ~ {icpt:.0f} MB + {slope:.0f} MB per hour of log (least squares "
                  f"over {len(sz)} lengths; largest deviation "
                  f"{max(abs(m - (icpt + slope * x)) for x, m in zip(sz, mb)):.0f} MB)")
        doc.print()
    ratio, rss = TARGETS[name]
    if hour_row is not None:
        cli = hour_row["cli"]
        ok = cli["wall"] / ys["wall"] <= ratio and cli["peak_mb"] <= rss
        doc.print(f"target (1 h): <= {ratio:g}x the yardstick, <= {rss:.0f} MB peak -> "
                  f"{'met' if ok else 'missed'} ({cli['wall'] / ys['wall']:.2f}x wall, "
                  f"{cli['cpu'] / ys['cpu']:.2f}x CPU, {cli['peak_mb']:.0f} MB)")
        doc.print()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="600,3600,10800", help="log lengths in s")
    ap.add_argument("--sets", default="default",
                    help="pipeline sets, comma-separated: default, fast, kalman")
    ap.add_argument("--repeat", type=int, default=3, help="yardstick runs (best taken)")
    ap.add_argument("--prepare", action="store_true", help="only generate the cached logs")
    ap.add_argument("--no-docs", action="store_true", help="print only, leave the docs alone")
    args = ap.parse_args(argv)
    sizes = [float(s) for s in args.sizes.split(",")]
    SETS["default"], default_outputs = run_defaults()
    logs = {s: ros2_log(s) for s in sizes}
    hour = ros2_log(3600.0)
    if args.prepare:
        return 0
    try:
        import pyarrow  # noqa: F401
        every = "csv,mcap,parquet"
    except ImportError:
        every = "csv,mcap"
    outputs = {name: default_outputs if name == "default" else every for name in SETS}
    doc = DocTable(__file__)
    cand = _child([sys.executable, "-c", CANDIDATES.format(here=str(HERE))])
    ys = yardstick(hour, args.repeat)
    load = os.getloadavg()[0]
    doc.print(f"`tcpest run` on uncompressed ROS 2 Imu MCAP logs at 100 Hz (4 segment IMUs + TCP "
              f"IMU, 5 messages per sample); each run its own process. Load average at the "
              f"start: {load:.1f} on {os.cpu_count()} cores.")
    doc.print()
    doc.print(f"Yardstick: `NonSeekingReader(f).iter_messages()` over the hour "
              f"({ys['messages']} messages, {Path(hour).stat().st_size / 1e6:.0f} MB): "
              f"**{ys['wall']:.1f} s** wall (best of {args.repeat}), {ys['cpu']:.1f} s CPU, "
              f"{ys['peak_mb']:.0f} MB peak RSS.")
    doc.print()
    rows = {name: [] for name in args.sets.split(",")}
    with tempfile.TemporaryDirectory(prefix="bench_run.") as tmp:
        for name in rows:
            for s in sizes:
                r = measure(logs[s], SETS[name], outputs[name], tmp, default=name == "default")
                rows[name].append((s, r))
                print(f"  {name} {s:g} s: " + (r["error"] if "error" in r else
                      f"{r['cli']['wall']:.1f} s wall, {r['cli']['peak_mb']:.0f} MB"),
                      file=sys.stderr)
    for name, set_rows in rows.items():
        print_set(doc, name, SETS[name], outputs[name], set_rows, ys)
    doc.print("CSV formatters measured for estimates.csv (ns of CPU per cell, best of 3, "
              "6 min x 26 columns):")
    doc.print()
    doc.print("| formatter | ns per cell |")
    doc.print("|---|---:|")
    for k, v in cand.items():
        if k not in ("wall", "cpu", "peak_mb"):
            doc.print(f"| {k} | {v:.0f} |")
    doc.print()
    doc.publish(["--no-docs"] if args.no_docs else [])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
