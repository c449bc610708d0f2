"""tcpest tune: speed of the searches, and tuned parameters on logs of another boom.

Run: python benchmarks/bench_tune.py [--duration S] [--speed-only] [--no-docs]

Simulates (once, cached in benchmarks/.cache/tune/) three training logs of the shipped
4-segment boom (paper-pose1, paper-pose2, a third pose; realistic sensors, damping + PD, pumping)
and two validation logs of a different, 3-segment boom (other lengths, masses, stiffness and
poses), each --duration s at 100 Hz, with ``tcpest simulate``. Then measures, in this process
(``tcpest.workflows.tune.tune``, the function behind the command, logs read from the files):

* speed: the cf3 corner on one log, the observer's two gains on three logs in this process,
  on two worker processes (forked, and spawned) and on a Dask LocalCluster of two workers
  (wall clock, and CPU seconds of this process and its finished workers);
* generalisation (not with --speed-only): observer (objective dyn_rmse and rmse), cf3,
  ekf_attitude and ekf (dyn_rmse) tuned on the three 4-segment logs (summed), validated on the
  two 3-segment logs (never used for fitting).

Prints markdown tables and writes them (unless --no-docs) into the blocks "bench_tune.py speed"
(speed) and "bench_tune.py" (generalisation) of docs/tuning.md.
"""
from __future__ import annotations

import argparse
import multiprocessing
import os
import subprocess
import sys
import time
from pathlib import Path

from doctable import DOC, DocTable
from tcpest.io import read_log
from tcpest.workflows.tune import tune

HERE = Path(__file__).resolve().parent
CACHE = HERE / ".cache" / "tune"
BOOM3 = """[boom]
label = "synthetic 30 m class, 3 segments (tune benchmark)"
synthetic = true
base_height = 3.5
segment_lengths = [11.0, 10.0, 9.0]
mass_per_length = [280.0, 200.0, 140.0]
EI = [1.3e8, 6e7, 2.5e7]
tip_mass = 60.0
joint_offsets = [0.0, 0.0, 0.0]
support_x1 = 1.5
imu_positions = [0.5, 0.5, 0.5]

[sim]
joint_stiffness = [2.5e7, 1.0e7, 4.0e6]  # N m/rad, oil columns of the three joints
"""
#: (file, scenario arguments, seed, boom file or None)
TRAIN = [("train-pose1", ["paper-pose1"], 1), ("train-pose2", ["paper-pose2"], 2),
         ("train-pose3", ["pose", "--pose", "30,-20,-15,-5"], 3)]
#: (pipeline, objective) of the generalisation table
CASES = [("observer", "dyn_rmse"), ("observer", "rmse"), ("cf3", "dyn_rmse"),
         ("ekf_attitude", "dyn_rmse"), ("ekf", "dyn_rmse")]
VALIDATE = [("val3-a", ["pose", "--pose", "20,-15,-10"], 4),
            ("val3-b", ["pose", "--pose", "45,-30,-20"], 5)]


def simulated_logs(duration: float):
    """The cached logs (simulated when missing): (train paths, validation paths, 3-segment boom)."""
    CACHE.mkdir(parents=True, exist_ok=True)
    boom3 = CACHE / "boom3.toml"
    if not boom3.exists() or boom3.read_text() != BOOM3:
        boom3.write_text(BOOM3)
    out = []
    for group, boom in ((TRAIN, None), (VALIDATE, boom3)):
        paths = []
        for name, scenario, seed in group:
            path = CACHE / f"{name}-{duration:g}s.csv"
            if not path.exists():
                cmd = [str(Path(sys.executable).with_name("tcpest")), "simulate", *scenario,
                       "--duration", f"{duration:g}", "--seed", str(seed), "--out", str(path),
                       "--quiet"] + (["--boom", str(boom)] if boom else [])
                subprocess.run(cmd, check=True)
            paths.append(path)
        out.append(paths)
    return out[0], out[1], boom3


def timed(**kw):
    """(result, wall s, CPU s of this process and its finished workers)."""
    t0, c0 = time.perf_counter(), os.times()
    res = tune(**kw)
    c1 = os.times()
    cpu = (c1.user + c1.system + c1.children_user + c1.children_system
           - c0.user - c0.system - c0.children_user - c0.children_system)
    return res, time.perf_counter() - t0, cpu


def _values(pt) -> str:
    return ", ".join(f"{k} {_fmt(pt.start[k])} → {_fmt(pt.tuned[k])}" for k in pt.tuned)


def _fmt(v) -> str:
    if isinstance(v, (tuple, list)):
        return "[" + ", ".join(_fmt(x) for x in v) + "]"
    return f"{v:.3g}"


def _pct(b, a) -> str:
    return f"{100.0 * (a - b) / b:+.0f} %"


def _cm(v) -> str:
    return f"{100.0 * v:.3f}"


def speed_table(out: DocTable, train, duration: float) -> None:
    """The speed rows: in this process, on worker processes, on a Dask LocalCluster."""
    load = os.getloadavg()[0]
    out.print(f"Logs of {duration:g} s at 100 Hz simulated by `tcpest simulate` (realistic "
              f"sensors, damping + PD, pumping), default budget; load average {load:.1f} on 2 "
              "cores when the timings started "
              f"({'loaded: other work shared the cores' if load > 1.5 else 'otherwise idle'}).")
    out.print()
    out.print("| search | training logs | where | evaluations | wall / s | CPU / s | wall per evaluation / ms |")
    out.print("|---|---|---|---|---|---|---|")
    t0, c0 = time.perf_counter(), time.process_time()
    for path in train:
        read_log(path)
    out.print(f"| (reading and decoding the {len(train)} logs, once per process and tuning: "
              f"part of every row with them) | {len(train)} | this process | – | "
              f"{time.perf_counter() - t0:.1f} | {time.process_time() - c0:.1f} | – |")
    obs = "observer `k_theta`, `k_b`"
    cases = [("cf3 `w`", train[:1], "cf3", 1, "this process"), (obs, train, "observer", 1,
             "this process"), (obs, train, "observer", 2, "2 worker processes (`--jobs 2`), "
             "forked: they start with the logs read here"), (obs, train, "observer", 2,
             "the same, spawned: each reads the logs it gets itself")]
    method = multiprocessing.get_start_method()
    for label, logs, pipe, jobs, where in cases:
        multiprocessing.set_start_method("spawn" if "spawned" in where else method, force=True)
        try:
            res, wall, cpu = timed(logs=logs, pipelines=pipe, jobs=jobs)
        finally:
            multiprocessing.set_start_method(method, force=True)
        n = res.pipelines[0].evaluations
        out.print(f"| {label} | {len(logs)} | {where} | {n} | {wall:.1f} | {cpu:.1f} | "
                  f"{1000.0 * wall / n:.0f} |")
    try:
        from tcpest.workflows.distributed import connect
        t0 = time.perf_counter()
        ex = connect("local", workers=2)
    except Exception as exc:  # noqa: BLE001 - Dask not installed: the row says so
        out.print(f"| {obs} | {len(train)} | Dask LocalCluster: not measured ({exc}) | – | – | – | – |")
        return
    with ex:
        start = time.perf_counter() - t0
        res, wall, _ = timed(logs=train, pipelines="observer", executor=ex)
    n = res.pipelines[0].evaluations
    out.print(f"| {obs} | {len(train)} | Dask LocalCluster of 2 workers (`--scheduler local "
              f"--jobs 2`; its start, {start:.1f} s, not counted) | {n} | {wall:.1f} | – | "
              f"{1000.0 * wall / n:.0f} |")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=150.0, help="seconds per simulated log")
    ap.add_argument("--speed-only", action="store_true", help="only the speed table")
    ap.add_argument("--no-docs", action="store_true", help="print only, leave docs/tuning.md")
    args = ap.parse_args(argv)
    train, val, boom3 = simulated_logs(args.duration)
    out = DocTable(f"{Path(__file__).name} speed", DOC.parent / "tuning.md")
    speed_table(out, train, args.duration)
    out.publish(argv)
    if args.speed_only:
        return
    gen = DocTable(__file__, DOC.parent / "tuning.md")
    gen.print("Tuned on the three 4-segment logs (default boom), validated on two logs of a "
              "3-segment boom (11 + 10 + 9 m, other masses and stiffness, other poses) that the "
              "search never saw; the objective summed over the logs, default budget, seed 0, "
              f"two processes; {args.duration:g} s logs at 100 Hz, load average "
              f"{os.getloadavg()[0]:.1f} on 2 cores:")
    gen.print()
    gen.print("| pipeline | objective | start → tuned | training objective / cm (sum of 3) | "
              "validation objective / cm (sum of 2) | validation rmse / cm (sum of 2) | "
              "evaluations | wall / s |")
    gen.print("|---|---|---|---|---|---|---|---|")
    notes = []
    for pipe, objective in CASES:
        res, wall, _ = timed(logs=train, pipelines=pipe, objective=objective, validate=val,
                             validate_boom=boom3, jobs=2)
        pt = res.pipelines[0]
        notes += [f"{pipe} ({objective}): {n}" for n in pt.notes]
        tb, ta = res.total(pt, "before"), res.total(pt, "after")
        vb, va = res.total(pt, "before", "validate"), res.total(pt, "after", "validate")
        rb, ra = (sum(getattr(pt, when)[g.index]["rmse"] for g in res.role("validate"))
                  for when in ("before", "after"))
        flags = (" (overfit)" if pt.overfit else "") + (" (warning: rmse traded)"
                                                        if pt.tradeoff else "")
        gen.print(f"| {pipe} | `{objective}` | {_values(pt)} | {_cm(tb)} → {_cm(ta)} "
                  f"({_pct(tb, ta)}) | {_cm(vb)} → {_cm(va)} ({_pct(vb, va)}){flags} | "
                  f"{_cm(rb)} → {_cm(ra)} ({_pct(rb, ra)}) | {pt.evaluations} | {wall:.0f} |")
    if notes:
        gen.print()
        gen.print("Notes of these tunings:")
        gen.print()
        gen.print("\n".join(f"- {n}" for n in notes))
    gen.publish(argv)


if __name__ == "__main__":
    main()
