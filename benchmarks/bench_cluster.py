"""Batches on a Dask cluster against the local process pool, on this machine.

Usage: python benchmarks/bench_cluster.py [--logs N] [--seconds S] [--repeat R] [--hour-minutes M]
                                          [--no-docs]
(about 10 minutes on the 2-core machine, most of it the log-hour)

1. Throughput: a batch of N small logs (S s at 50 Hz, pipelines accel,observer,cf3, default
   outputs) through ``run_batch`` on the local pool (1 and 2 processes) and on a LocalCluster
   (real scheduler and worker processes talking TCP) of 1 and 2 workers; logs per minute
   (wall clock, best of R interleaved runs, the cluster already started and its workers'
   imports done: both are listed apart as its start-up, paid once per batch and worker
   process) and the cluster's
   overhead per log, (cluster time - pool time) / N at the same parallelism.
2. Round trip of a trivial task (a dict in, the same dict out): one at a time, and 500 at once.
3. What goes over the wire per log, and the cost of a log-hour: an M-minute log (default 60)
   at 100 Hz with 4 segment IMUs + TCP IMU (benchmarks/hour_log.py) run as ``tcpest batch``
   runs a log (read, the default pipelines, run folder with estimates.csv + estimates.mcap), in
   a fresh process: CPU seconds, peak memory, run-folder size (scaled to one hour when M < 60);
   the pickled task and record a worker receives and returns, against the pickled RunResult a
   client would receive if it wrote the run folders itself.

Writes its block of docs/benchmarks.md (skipped with --no-docs). Wall-clock numbers on a
shared machine vary with its load, which the block states.
"""
from __future__ import annotations

import argparse
import json
import os
import pickle
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent / "tests"))

from doctable import DocTable  # noqa: E402

PIPES = ["accel", "observer", "cf3"]


def _wall(fn):
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def _warm(ex):
    """A fresh worker imports tcpest's batch code on its first log (seconds, once per worker
    process); done here at start-up so that the batch times show the steady state."""
    ex.client.run(__import__, "tcpest.workflows.batch")
    return ex


def throughput(n_logs: int, seconds: float, repeat: int, tmp: Path, out: DocTable) -> None:
    from report_fixtures import write_pumping_log

    from tcpest.workflows.batch import run_batch
    from tcpest.workflows.distributed import connect

    logs = tmp / "logs"
    logs.mkdir()
    for i in range(n_logs):
        write_pumping_log(logs / f"log{i:03d}.csv", T=seconds, fs=50.0, seed=i)
    runs = iter(range(10 ** 6))

    def batch(**kw) -> float:
        t, recs = _wall(lambda: run_batch(str(logs), tmp / f"b{next(runs)}", pipelines=PIPES,
                                          warmup=5.0, **kw))
        assert all(r["status"] == "ok" for r in recs), [r["error"] for r in recs]
        return t

    best = {}
    starts = {}
    clusters = {}
    try:
        for n in (1, 2):
            starts[n], clusters[n] = _wall(lambda: _warm(connect("local", workers=n)))
        for _ in range(repeat):  # interleaved, best of each: the machine's load varies
            for n in (1, 2):
                best[("pool", n)] = min(best.get(("pool", n), 1e9), batch(jobs=n))
                best[("dask", n)] = min(best.get(("dask", n), 1e9), batch(executor=clusters[n]))
    finally:
        for ex in reversed(list(clusters.values())):  # last opened first (log levels)
            ex.close()
    out.print(f"Batch of {n_logs} logs ({seconds:g} s at 50 Hz, pipelines {','.join(PIPES)}, "
              f"estimates.csv + estimates.mcap per log), wall clock, best of {repeat}")
    out.print()
    out.print("| where | batch s | logs per minute | cluster start-up s | overhead per log vs the pool, same parallelism (ms) |")
    out.print("|---|---:|---:|---:|---:|")
    for (kind, n), t in sorted(best.items(), key=lambda kv: (kv[0][0] != "pool", kv[0][1])):
        name = (f"local process pool, {n} process{'es' if n > 1 else ''}" if kind == "pool"
                else f"Dask LocalCluster, {n} worker{'s' if n > 1 else ''}")
        over = (t - best[("pool", n)]) / n_logs
        out.print(f"| {name} | {t:.1f} | {60 * n_logs / t:.0f} | "
                  f"{f'{starts[n]:.1f}' if kind == 'dask' else ''} | "
                  f"{f'{1000 * over:.0f}' if kind == 'dask' else ''} |")
    out.print()


def round_trip(out: DocTable) -> None:
    from tcpest.jsonsafe import json_safe  # a trivial importable task: a dict in, the dict out
    from tcpest.workflows.distributed import connect
    from tcpest.workflows.executor import run_tasks

    task = {"log": "/data/fleet/m1/a.csv", "name": "m1/a", "warmup": 20.0}
    with _warm(connect("local", workers=2)) as ex:
        run_tasks(json_safe, [task] * 20, executor=ex)
        n1 = 50
        t1, _ = _wall(lambda: [run_tasks(json_safe, [task], executor=ex) for _ in range(n1)])
        n2 = 500
        t2, res = _wall(lambda: run_tasks(json_safe, [task] * n2, executor=ex))
        assert all(r["log"] == task["log"] for r in res)
    tp, _ = _wall(lambda: run_tasks(json_safe, [task] * n2, jobs=2))
    out.print("| trivial task (dict in, dict out) | ms per task |")
    out.print("|---|---:|")
    out.print(f"| Dask, 2 workers: one task at a time (submit, run, result; {n1} in a row) | {1000 * t1 / n1:.1f} |")
    out.print(f"| Dask, 2 workers: {n2} tasks at once | {1000 * t2 / n2:.2f} |")
    out.print(f"| local process pool, 2 processes: {n2} tasks at once (pool start included) | {1000 * tp / n2:.2f} |")
    out.print()


def log_hour(minutes: float, tmp: Path, out: DocTable) -> None:
    import subprocess

    from hour_log import hour_sensor_log

    from tcpest.io.csvlog import write_csv

    log, _ = hour_sensor_log(duration=60.0 * minutes)
    path = tmp / "long.csv"
    write_csv(log, path, force=True)
    # a fresh process, as a worker's: its peak memory is the task's
    p = subprocess.run([sys.executable, __file__, "--one-log", str(path), str(tmp / "long_out")],
                       capture_output=True, text=True)
    if p.returncode:
        raise SystemExit(f"--one-log failed:\n{p.stderr}")
    m = json.loads(p.stdout.strip().splitlines()[-1])
    scale = 60.0 / minutes
    out.print(f"Cost of a log-hour: a {minutes:g}-minute log at 100 Hz (4 segment IMUs + TCP IMU, "
              f"{log.n_samples} samples, CSV {path.stat().st_size / 1e6:.0f} MB) run as `tcpest "
              f"batch` runs it (pipelines {m['pipelines']}; estimates.csv + estimates.mcap), CPU "
              f"s of one process" + (f", scaled x{scale:g} to one hour" if scale != 1 else ""))
    out.print()
    out.print("| step | CPU s per log-hour |")
    out.print("|---|---:|")
    out.print(f"| read + pipelines + metrics | {m['compute_s'] * scale:.1f} |")
    out.print(f"| writing the run folder | {m['write_s'] * scale:.1f} |")
    out.print(f"| **one log-hour, as a batch task** | **{m['task_s'] * scale:.1f}** |")
    out.print()
    out.print("| --outputs | writing the run folder, CPU s per log-hour | run folder MB per log-hour |")
    out.print("|---|---:|---:|")
    out.print(f"| csv,mcap (default) | {m['write_s'] * scale:.1f} | {m['folder_bytes'] * scale / 1e6:.0f} |")
    for o, (t, size) in m["outputs"].items():
        out.print(f"| {o} | {t * scale:.1f} | {size * scale / 1e6:.0f} |")
    out.print()
    out.print(f"Peak memory of the process: {m['peak_mb']:.0f} MB"
              + (f" (for {minutes:g} min)" if scale != 1 else "") + f"; run folder: "
              f"{m['folder_bytes'] * scale / 1e6:.0f} MB per log-hour.")
    out.print()
    out.print("| over the wire, per log | bytes (pickled) |")
    out.print("|---|---:|")
    out.print(f"| task sent to the worker | {m['task_bytes']:,} |")
    out.print(f"| record returned (its index line) | {m['record_bytes']:,} |")
    out.print(f"| RunResult of a log-hour (what a client writing the run folders would receive) | "
              f"{m['run_bytes'] * scale:,.0f} |")
    out.print()
    sizing(m, scale, out)
    sizing(m, scale, out.sizing)


def sizing(m: dict, scale: float, out: DocTable) -> None:
    """The 10 000 log-hour estimate from the measured log-hour (also docs/cluster.md's block)."""
    per_hour = m["task_s"] * scale
    hours = 10_000
    out.print(f"Sizing {hours:,} log-hours at {per_hour:.0f} CPU s each: "
              f"{hours * per_hour / 3600:,.0f} core-hours, "
              f"{hours * m['folder_bytes'] * scale / 1e12:.1f} TB of run folders "
              f"({m['folder_bytes'] * scale / 1e6:.0f} MB per log-hour); peak memory of a worker "
              f"on an hour-long log: {m['peak_mb']:.0f} MB")
    out.print()
    out.print("| workers (one core each) | wall time |")
    out.print("|---:|---:|")
    for workers in (16, 64, 256, 1024):
        t = hours * per_hour / workers
        out.print(f"| {workers} | {t / 3600:.1f} h |" if t >= 3600 else f"| {workers} | {t / 60:.0f} min |")
    out.print()


def one_log(path: str, out_dir: str) -> None:
    """--one-log: what a worker does with one log (times, memory, sizes as JSON)."""
    import resource

    from tcpest.boom import load_boom
    from tcpest.estimate.params import load_params
    from tcpest.io import read_log
    from tcpest.runfolder import write_run
    from tcpest.runner import run_pipelines
    from tcpest.workflows.batch import batch_tasks, process_log

    task = batch_tasks(path, out_dir)[0]  # the defaults of tcpest batch
    c0 = time.process_time()
    rec = process_log(task)
    task_s = time.process_time() - c0
    assert rec["status"] == "ok", rec
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    boom = load_boom(None)
    c0 = time.process_time()
    run = run_pipelines(read_log(path, boom), boom, task["pipelines"], load_params(None),
                        warmup=task["warmup"])
    compute_s = time.process_time() - c0
    c0 = time.process_time()
    write_run(run, Path(out_dir) / "again")
    write_s = time.process_time() - c0
    folder = sum(f.stat().st_size for f in (Path(out_dir) / "runs").rglob("*") if f.is_file())
    outputs = {}
    for o in ("csv", "mcap"):
        c0 = time.process_time()
        d = write_run(run, Path(out_dir) / f"only_{o}", outputs=(o,))
        outputs[o] = (time.process_time() - c0, sum(f.stat().st_size for f in d.rglob("*") if f.is_file()))
    print(json.dumps({"task_s": task_s, "compute_s": compute_s, "write_s": write_s, "outputs": outputs,
                      "peak_mb": peak, "folder_bytes": folder, "pipelines": ",".join(task["pipelines"]),
                      "task_bytes": len(pickle.dumps(task)), "record_bytes": len(pickle.dumps(rec)),
                      "run_bytes": len(pickle.dumps(run))}))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--logs", type=int, default=12, help="logs in the throughput batch")
    ap.add_argument("--seconds", type=float, default=30.0, help="length of each small log (s)")
    ap.add_argument("--repeat", type=int, default=3, help="best of this many batches each")
    ap.add_argument("--hour-minutes", type=float, default=60.0,
                    help="length of the log the log-hour cost is measured on (min)")
    ap.add_argument("--no-docs", action="store_true", help="print only")
    ap.add_argument("--one-log", nargs=2, metavar=("LOG", "OUT"), help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.one_log:
        one_log(*args.one_log)
        return 0
    out = DocTable(__file__)
    out.sizing = DocTable(__file__, doc=REPO / "docs" / "cluster.md")
    load = os.getloadavg()[0]
    out.print(f"Measured on this project's 2-core machine, load average {load:.1f} at the start "
              f"({'loaded: other work shared the cores' if load > 1.5 else 'otherwise idle'}).")
    out.print()
    cache = HERE / ".cache"  # not /tmp: a stray tcpest manifest there makes every write scan it
    cache.mkdir(exist_ok=True)
    with tempfile.TemporaryDirectory(dir=cache) as d:
        throughput(args.logs, args.seconds, args.repeat, Path(d), out)
        round_trip(out)
        log_hour(args.hour_minutes, Path(d), out)
    out.publish(sys.argv[1:] if argv is None else argv)
    out.sizing.publish(sys.argv[1:] if argv is None else argv)
    return 0


if __name__ == "__main__":  # the guard matters: LocalCluster starts its workers by spawn
    sys.exit(main())
