"""Hydraulic actuators: speed, solver accuracy, eigenfrequencies and static pressures.

Run: python benchmarks/bench_hydraulics.py [--duration S] [--accuracy-seconds S] [--repeat N]
                                           [--no-docs]

1. 60 s of paper-pose1, damping+pd, realistic sensors: real-time factor (CPU time) with
   hydraulic actuators (default solver: extrapolated ROS2, 5 ms) beside the ideal servo;
   with --repeat N the run with the least CPU time of N (the machine is shared).
2. Solver accuracy on the first --accuracy-seconds: default solver and LSODA at the driver's
   tolerances against LSODA at rtol 1e-8 (TCP height, TCP accelerometer raw and 0-5 Hz).
3. First eigenfrequencies of both paper poses, locked joints vs the oil-column stiffness, and
   the static chamber pressures. Prints markdown tables and writes them into its block of
   docs/benchmarks.md (benchmarks/doctable.py; not with --no-docs).

Pinned to one core (``os.sched_setaffinity``, the first CPU allowed) like bench_ingest.py, so
the real-time factor is a one-core figure.
"""
from __future__ import annotations

import argparse
import os
import time
from dataclasses import replace

import numpy as np
from scipy.signal import butter, sosfiltfilt

from doctable import DocTable
from tcpest.boom import load_boom
from tcpest.sim.hydraulics import HydraulicActuators, joint_stiffness
from tcpest.sim.mechanics import BoomModel
from tcpest.sim.params import REALISTIC_SENSORS, sim_params_for_boom
from tcpest.sim.simulate import run_simulation

POSES = {"paper-pose1": (10.0, -10.0, -10.0, -10.0), "paper-pose2": (60.0, -60.0, -45.0, 45.0)}


def run(boom, actuators, duration, params, method=None):
    phi = np.radians(POSES["paper-pose1"])
    t0, c0 = time.perf_counter(), time.process_time()
    out = run_simulation(boom, phi, duration, control="damping+pd", actuators=actuators,
                         params=params, seed=0, method=method)
    return out, time.perf_counter() - t0, time.process_time() - c0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--accuracy-seconds", type=float, default=10.0)
    ap.add_argument("--repeat", type=int, default=1,
                    help="runs per speed row; the one with the least CPU time is reported")
    ap.add_argument("--no-docs", action="store_true", help="print only, leave docs/benchmarks.md")
    args = ap.parse_args(argv)
    try:  # one core: the target is a one-core real-time factor
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    except (AttributeError, OSError):
        pass
    boom = load_boom(None)
    doc = DocTable(__file__)
    params = replace(sim_params_for_boom(boom), sensors=REALISTIC_SENSORS)

    doc.print("| actuators | simulated s | integrator | wall s | CPU s | real-time factor (CPU) |")
    doc.print("|-----------|-------------|------------|--------|-------|------------------------|")
    for act in ("ideal", "hydraulic"):
        out, wall, cpu = min((run(boom, act, args.duration, params)
                              for _ in range(max(1, args.repeat))), key=lambda r: r[2])
        integ = out.log.meta.attrs["integrator"]
        integ = integ if isinstance(integ, str) else getattr(integ, "__name__", str(integ))
        doc.print(f"| {act} | {args.duration:g} | {integ} | {wall:.2f} | {cpu:.2f} | "
              f"{args.duration / cpu:.1f}x |")

    # accuracy against a tight reference (noise-free sensors so that only the solver differs)
    exact = sim_params_for_boom(boom)
    d = args.accuracy_seconds
    ref, _, _ = run(boom, "hydraulic", d, replace(exact, rtol=1e-8, atol=1e-10), "LSODA")
    sos = butter(4, 5.0, fs=exact.sensors.fs, output="sos")
    doc.print()
    doc.print(f"| solver ({d:g} s, hydraulic, pose 1) | CPU s | max dy_T (m) "
          "| max d f_zeta TCP (m/s^2) "
          "| same, 0-5 Hz | std f_zeta TCP |")
    doc.print("|---|---|---|---|---|---|")
    for label, method in (("ROS2 extrapolated, 5 ms (default)", None),
                          (f"LSODA rtol {exact.rtol:g}", "LSODA")):
        out, _, cpu = run(boom, "hydraulic", d, exact, method)
        dy = np.abs(out.log.truth["true_y_tcp"] - ref.log.truth["true_y_tcp"]).max()
        df = out.log.tcp_f_zeta - ref.log.tcp_f_zeta
        doc.print(f"| {label} | {cpu:.2f} | {dy:.1e} | {np.abs(df).max():.3f} | "
              f"{np.abs(sosfiltfilt(sos, df)).max():.3f} | {np.std(ref.log.tcp_f_zeta):.3f} |")

    model = BoomModel(boom)
    act = HydraulicActuators(boom)
    doc.print()
    doc.print("| pose | locked f1, f2 (Hz) | hydraulic f1, f2 (Hz) | k_cyl (MN m/rad) | "
          "p1 (bar) | p2 (bar) |")
    doc.print("|---|---|---|---|---|---|")
    for name, deg in POSES.items():
        phi = np.radians(deg)
        _, tau = model.static_equilibrium(phi)
        k = joint_stiffness(boom, phi, tau=tau)
        f_l = model.modes(phi)[:2]
        f_h = model.modes(phi, joint_stiffness=k)[:2]
        x = act.initial_state(model, phi, tau)
        p1, p2 = x[:4], x[4:8]
        doc.print(f"| {name} | {f_l[0]:.3f}, {f_l[1]:.3f} | {f_h[0]:.3f}, {f_h[1]:.3f} | "
              f"{', '.join(f'{v / 1e6:.1f}' for v in k)} | {', '.join(f'{v:.0f}' for v in p1)} | "
              f"{', '.join(f'{v:.0f}' for v in p2)} |")
    if not args.no_docs:
        doc.publish([])


if __name__ == "__main__":
    main()
