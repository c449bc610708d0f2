"""Estimator benchmark on the 1-hour, 100 Hz, 4 + 1 IMU log: stages, pipelines, ingest.

Usage: python benchmarks/bench_estimators.py [--duration S] [--loop-seconds S] [--repeat K]
       [--no-docs]

Times, after ingest, the vectorised stages of the pipelines: accel (eq. 25), the observer
(eq. 27, robust start), the rigid kinematics (eq. 22), the elastic kinematics (the cantilever
model of tcpest.estimate.elastic, then eq. 22 on the chords), eq. (32) with the cf and cf3
filters (robust start), then the whole pipelines with rigid and with elastic kinematics, and
the ingest time of the same log from each file format (read_log), with the ratio of the
pipelines to each. For scale, a plain per-sample Python loop of eq. (27) as printed runs on the
first --loop-seconds and is extrapolated linearly (it is O(n)). Best of --repeat runs in
process CPU time (the machine is shared). Writes its tables into docs/benchmarks.md (block
bench_estimators.py) unless --no-docs.
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from doctable import DocTable  # noqa: E402
from timing import best_cpu  # noqa: E402

PIPELINES = ("accel", "accel_lp", "observer", "cf", "cf3")


def loop_observer(theta_a, omega, dt, kt=-5e-3, kb=1e-4):
    """Eq. (27a)/(27b) as printed, one Python step per sample and segment (lists of floats)."""
    out = []
    for i in range(len(theta_a[0])):
        th, b, col = theta_a[0][i], 0.0, []
        for k in range(len(theta_a)):
            col.append(th)
            innov = th - theta_a[k][i]
            th, b = th - dt * b + dt * omega[k][i] + kt * innov, b + kb * innov
        out.append(col)
    return out


def stages(log, boom, repeat):
    """{stage: (CPU s, note)} of the vectorised stages on the whole log."""
    from tcpest.conventions import vertical_acceleration
    from tcpest.estimate.complementary import cf3_filters, cf_filters, combine
    from tcpest.estimate.elastic import elastic_shape
    from tcpest.estimate.inclination import accel_inclination
    from tcpest.estimate.kinematics import rigid_body_tcp
    from tcpest.estimate.observer import observe_segments, observer_systems
    from tcpest.estimate.params import ObserverParams

    fs, L, h0 = log.fs, boom.segment_lengths, boom.base_height
    out = {}
    out["accel (eq. 25)"], theta_a = best_cpu(
        lambda: accel_inclination(log.f_xi, log.f_zeta), repeat)
    systems = observer_systems(fs, ObserverParams(), log.n_segments)
    out["observer (eq. 27), 4 segments"], (theta, _) = best_cpu(
        lambda: observe_segments(theta_a, log.omega, systems), repeat)
    out["kinematics, rigid (eq. 22)"], (_, y_kin) = best_cpu(
        lambda: rigid_body_tcp(theta, L, h0), repeat)
    t_el, shape = best_cpu(lambda: elastic_shape(theta, boom), repeat)
    t_chain, _ = best_cpu(lambda: rigid_body_tcp(shape.chord, L, h0), repeat)
    out[f"kinematics, elastic ({shape.iterations} iterations + eq. 22)"] = t_el + t_chain
    theta_T = np.ascontiguousarray(theta[:, -1])
    for name, filters in (("cf", cf_filters(fs)), ("cf3", cf3_filters(fs))):
        out[f"eq. (32) + {name} filters"], _ = best_cpu(lambda: combine(
            y_kin, vertical_acceleration(log.tcp_f_xi, log.tcp_f_zeta, theta_T), filters, fs),
            repeat)
    return out, theta_a


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=3600.0, help="log length in s (default 1 h)")
    ap.add_argument("--loop-seconds", type=float, default=60.0, help="slice timed for the loop")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--no-docs", action="store_true", help="print only, leave docs/ alone")
    args = ap.parse_args(argv)

    from hour_log import make_hour_log

    from tcpest.boom import load_boom
    from tcpest.estimate.pipelines import get_pipeline
    from tcpest.io import read_log

    paths = make_hour_log(duration=args.duration)
    boom = load_boom(None)
    ingest, log = {}, None
    for fmt in ("ros2", "json", "csv"):
        ingest[fmt], lg = best_cpu(lambda: read_log(paths[fmt], boom), 1)
        log = lg if fmt == "csv" else log
    n, fs = log.n_samples, log.fs
    stage, theta_a = stages(log, boom, args.repeat)
    pipes = {}
    for model in ("rigid", "elastic"):
        b = dataclasses.replace(boom, kinematics=model)
        for name in PIPELINES:
            pipes[(name, model)], _ = best_cpu(lambda: get_pipeline(name)(log, b), args.repeat)
    m = min(n, int(round(args.loop_seconds * fs)))
    t_loop, _ = best_cpu(lambda: loop_observer(theta_a[:m].tolist(), log.omega[:m].tolist(),
                                               1.0 / fs), 2)
    t_loop *= n / m

    out = DocTable(__file__)
    load = os.getloadavg()[0]
    out.print(f"Log: {n} samples ({n / fs / 3600:.3g} h at {fs:g} Hz), {log.n_segments} segment "
              f"IMUs + TCP IMU; CPU seconds, best of {args.repeat}; load average {load:.1f} on "
              f"{os.cpu_count()} cores when measured.")
    out.print()
    out.print("| stage (vectorised, whole log) | s |")
    out.print("|---|---:|")
    for k, v in stage.items():
        out.print(f"| {k} | {v:.4f} |")
    obs = stage["observer (eq. 27), 4 segments"]
    out.print(f"| for scale: eq. (27) as a per-sample Python loop (first {m} samples, "
              f"extrapolated) | {t_loop:.2f} ({t_loop / obs:.0f}x the observer) |")
    out.print()
    total = {model: sum(pipes[(k, model)] for k in PIPELINES) for model in ("rigid", "elastic")}
    out.print("| pipeline (all its stages) | rigid kinematics (s) | elastic kinematics (s) |")
    out.print("|---|---:|---:|")
    for k in PIPELINES:
        out.print(f"| {k} | {pipes[(k, 'rigid')]:.3f} | {pipes[(k, 'elastic')]:.3f} |")
    out.print(f"| **all five** | **{total['rigid']:.3f}** | **{total['elastic']:.3f}** |")
    out.print()
    out.print("| ingest format | read_log (s) | five pipelines / ingest, rigid | elastic |")
    out.print("|---|---:|---:|---:|")
    for fmt, v in ingest.items():
        out.print(f"| {fmt} | {v:.2f} | {100 * total['rigid'] / v:.0f} % | "
                  f"{100 * total['elastic'] / v:.0f} % |")
    if not args.no_docs:
        out.publish([])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
