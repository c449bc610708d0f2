"""How the controller gains were chosen (linearised closed loop, no simulation needed).

Run: python benchmarks/tune_control.py [--no-docs]
1. Damping gain k1 (eq. 19, same for every joint) and position gain k2: steady periodic
   peak-to-peak TCP movement under the pumping force and the first mode's damping ratio, pose 1.
2. PD (eq. 20-21) by Ziegler-Nichols on the loop with damping active: ultimate gain k_u and
   period T_u of a P controller on the last joint, ZN PD gains, and stability of the chosen
   gains (half ZN) in both paper poses.
Prints markdown tables and writes them into the tune_control.py block of docs/simulator.md
(benchmarks/doctable.py; not with --no-docs). The library functions are tcpest.sim.tuning.
"""
import argparse
from dataclasses import replace
from pathlib import Path

import numpy as np

from doctable import DocTable
from tcpest.boom import load_boom
from tcpest.sim.actuators import CompliantServo, IdealServo
from tcpest.sim.disturbance import pumping_force
from tcpest.sim.mechanics import BoomModel
from tcpest.sim.params import ControlParams
from tcpest.sim.tuning import closed_loop_matrix, modal_damping, periodic_response, ziegler_nichols_pd

POSES = {"pose1": np.radians([10, -10, -10, -10]), "pose2": np.radians([60, -60, -45, 45])}
DOC = Path(__file__).resolve().parent.parent / "docs" / "simulator.md"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--no-docs", action="store_true", help="print only, leave docs/simulator.md")
    args = ap.parse_args(argv)
    boom = load_boom(None)
    model = BoomModel(boom)
    fs = 100.0
    F = pumping_force(np.arange(1000) / fs)  # three pumping periods
    acts = {"ideal": IdealServo(boom), "compliant": CompliantServo(boom)}
    base = ControlParams()
    doc = DocTable(__file__, doc=DOC)
    doc.print("| actuators | k1 | k2 | p2p none m | p2p damping m | f1 Hz | zeta1 |")
    doc.print("|---|---|---|---|---|---|---|")
    for name, act in acts.items():
        A0, b, c = closed_loop_matrix(model, POSES["pose1"], base, act, damping=False, io=True)
        p0 = np.ptp(periodic_response(A0, b, c, F, fs))
        for k1 in (5.0, 10.0, 20.0, 40.0):
            for k2 in (0.1, 0.3):
                p = replace(base, k1=k1, k2=k2)
                A = closed_loop_matrix(model, POSES["pose1"], p, act)
                f, z = modal_damping(A)
                doc.print(f"| {name} | {k1:g} | {k2:g} | {p0:.3f} | "
                          f"{np.ptp(periodic_response(A, b, c, F, fs)):.3f} | {f[0]:.2f} | {z[0]:.2f} |")
    doc.print()
    doc.print("| actuators | pose | k_u (rad/s)/m | T_u s | ZN k_P | ZN k_D | default k_P, k_D: max Re(lambda) 1/s | p2p damping -> +PD m |")
    doc.print("|---|---|---|---|---|---|---|---|")
    for name, act in acts.items():
        for pose, phi in POSES.items():
            zn = ziegler_nichols_pd(model, phi, base, act)
            A1, b, c = closed_loop_matrix(model, phi, base, act, io=True)
            A2 = closed_loop_matrix(model, phi, base, act, pd=True)
            p1, p2 = (np.ptp(periodic_response(A, b, c, F, fs)) for A in (A1, A2))
            doc.print(f"| {name} | {pose} | {zn['k_u']:.3f} | {zn['T_u']:.3f} | {zn['k_p']:.3f} | "
                      f"{zn['k_d']:.3f} | {np.max(np.linalg.eigvals(A2).real):.3f} | {p1:.3f} -> {p2:.3f} |")
    if not args.no_docs:
        doc.publish([])


if __name__ == "__main__":
    main()
