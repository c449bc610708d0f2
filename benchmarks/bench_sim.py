"""Simulator speed: 60 s of paper-pose1 with damping+pd and sensors, real-time factor vs N.

Run: python benchmarks/bench_sim.py [--duration S] [--hydraulic-duration S] [--repeat N] [--no-docs]
Prints a markdown table and writes it into its block of docs/benchmarks.md (benchmarks/doctable.py;
not with --no-docs). N = 3 and 6 are synthetic booms of the same 32.5 m class (lengths,
mass per length and EI interpolated from the default boom, joint stiffness for the compliant
servo likewise); N = 4 is the shipped default boom.
"""
from __future__ import annotations

import argparse
import time
from dataclasses import replace

import numpy as np

from doctable import DocTable
from tcpest.boom import boom_from_dict, load_boom
from tcpest.sim.params import REALISTIC_SENSORS, sim_params_for_boom
from tcpest.sim.scenarios import paper_pose1
from tcpest.sim.simulate import run_simulation


def synthetic_boom(n: int):
    """An n-segment boom of the default boom's class (32.5 m, 4 m base)."""
    L = [32.5 / n] * n
    return boom_from_dict({
        "boom": {"base_height": 4.0, "segment_lengths": L, "support_x1": 1.5, "tip_mass": 70.0,
                 "mass_per_length": list(np.linspace(295.0, 125.0, n)),
                 "EI": list(np.geomspace(1.5e8, 1.5e7, n))},
        "sim": {"joint_stiffness": list(np.geomspace(3.0e7, 3.6e6, n))}}, source=f"<synthetic N={n}>")


def run_case(boom, actuators: str, duration: float):
    params = replace(sim_params_for_boom(boom), sensors=REALISTIC_SENSORS)
    phi = np.radians(paper_pose1(boom.n_segments))
    t0, c0 = time.perf_counter(), time.process_time()
    out = run_simulation(boom, phi, duration, control="damping+pd", actuators=actuators,
                         params=params, seed=0)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    return out, wall, cpu


def best(run, repeat: int):
    """(out, wall, cpu) of the run with the least CPU time of ``repeat``."""
    return min((run() for _ in range(max(1, repeat))), key=lambda r: r[2])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--hydraulic-duration", type=float, default=10.0)
    ap.add_argument("--repeat", type=int, default=1,
                    help="runs per row; the one with the least CPU time is reported (shared machine)")
    ap.add_argument("--no-docs", action="store_true", help="print only, leave docs/benchmarks.md")
    args = ap.parse_args(argv)
    rows = []
    for n in (3, 4, 6):
        boom = load_boom(None) if n == 4 else synthetic_boom(n)
        for act in ("ideal", "compliant"):
            out, wall, cpu = best(lambda: run_case(boom, act, args.duration), args.repeat)
            rows.append((n, act, args.duration, str(out.log.meta.attrs["integrator"]), wall, cpu))
    out, wall, cpu = best(lambda: run_case(load_boom(None), "hydraulic", args.hydraulic_duration),
                          args.repeat)
    rows.append((4, "hydraulic", args.hydraulic_duration, str(out.log.meta.attrs["integrator"]), wall, cpu))
    doc = DocTable(__file__)
    doc.print("| N | actuators | simulated s | integrator | wall s | CPU s | real-time factor (CPU) |")
    doc.print("|---|-----------|-------------|------------|--------|-------|------------------------|")
    for n, act, dur, integ, wall, cpu in rows:
        doc.print(f"| {n} | {act} | {dur:g} | {integ} | {wall:.2f} | {cpu:.2f} | {dur / cpu:.1f}x |")
    if not args.no_docs:
        doc.publish([])


if __name__ == "__main__":
    main()
