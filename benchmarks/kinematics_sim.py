"""Rigid vs elastic boom kinematics against the flexible-boom simulator.

Usage: python benchmarks/kinematics_sim.py [--no-docs]

1. Static poses of the default boom (the simulator's equilibrium under gravity, no pumping, no
   control) with the IMUs at several positions along their segments: the TCP from the true IMU
   slopes through the rigid chain and through the elastic model, minus the simulated TCP.
2. The sample logs (120 s, pumping, active damping, realistic sensors): RMSE of y_T after the
   20 s warm-up, from the true inclinations and from each pipeline, with either model.

Writes its tables into docs/kinematics.md (block kinematics_sim.py).
"""
from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(HERE))

from doctable import DocTable  # noqa: E402

from tcpest.boom import load_boom  # noqa: E402
from tcpest.estimate.elastic import elastic_shape  # noqa: E402
from tcpest.estimate.kinematics import rigid_body_tcp  # noqa: E402
from tcpest.estimate.pipelines import get_pipeline  # noqa: E402
from tcpest.io import read_log  # noqa: E402
from tcpest.sim.mechanics import BoomModel  # noqa: E402
from tcpest.sim.sensors import SensorGeometry  # noqa: E402

POSES = {"paper pose 1": (10, -10, -10, -10), "paper pose 2": (60, -60, -45, 45),
         "horizontal": (0, 0, 0, 0), "raised": (75, -30, -30, -20)}
PLACEMENTS = ((0.5,) * 4, (0.5, 0.75, 0.5, 0.8), (0.75,) * 4, (1.0,) * 4)


def static_table(out, boom):
    model = BoomModel(boom)
    zero = np.zeros(model.n_q)
    out.print("Static poses of the default boom: TCP from the true IMU slopes minus the simulated "
              "TCP, in mm (rigid y / elastic y / elastic x; iterations of the elastic model).")
    out.print()
    out.print("| pose | " + " | ".join("IMUs at " + "/".join(f"{p:g}" for p in fr)
                                      for fr in PLACEMENTS) + " |")
    out.print("|---|" + "---:|" * len(PLACEMENTS))
    for name, pose in POSES.items():
        q = model.static_state(np.radians(pose))
        xt, yt = model.tcp(q)
        cells = []
        for fr in PLACEMENTS:
            theta = SensorGeometry(model, fr).frame(q, zero, zero).theta[:-1]
            b = dataclasses.replace(boom, imu_positions=fr)
            _, yr = rigid_body_tcp(theta, b.segment_lengths, b.base_height)
            s = elastic_shape(theta, b)
            xe, ye = rigid_body_tcp(s.chord, b.segment_lengths, b.base_height)
            cells.append(f"{1e3 * (yr - yt):+.1f} / {1e3 * (ye - yt):+.1f} / {1e3 * (xe - xt):+.1f}"
                         f" ({s.iterations})")
        out.print(f"| {name} | " + " | ".join(cells) + " |")


def sample_table(out, boom):
    out.print()
    out.print("Sample logs (pumping, damping on, realistic sensors with biases): RMSE of y_T "
              "after the 20 s warm-up, rigid / elastic.")
    out.print()
    names = ("accel", "accel_lp", "observer", "cf", "cf3")
    out.print("| log | true inclinations (mm) | " + " | ".join(f"{n} (cm)" for n in names) + " |")
    out.print("|---|---:|" + "---:|" * len(names))
    for pose in (1, 2):
        log = read_log(REPO / "sample_logs" / f"pose{pose}.csv", boom)
        late = log.t - log.t[0] >= 20.0
        truth = log.truth["true_y_tcp"]
        rms = lambda y: float(np.sqrt(np.mean((y - truth)[late] ** 2)))
        rigid = dataclasses.replace(boom, kinematics="rigid")
        flex = dataclasses.replace(boom, kinematics="elastic")
        th = log.true_theta()
        chain = lambda theta: rigid_body_tcp(theta, boom.segment_lengths, boom.base_height)[1]
        flex_y = chain(elastic_shape(th, boom).chord)
        cells = [f"{1e3 * rms(chain(th)):.1f} / {1e3 * rms(flex_y):.1f}"]
        for n in names:
            cells.append(f"{100 * rms(get_pipeline(n)(log, rigid).y_tcp):.1f} / "
                         f"{100 * rms(get_pipeline(n)(log, flex).y_tcp):.1f}")
        out.print(f"| pose{pose}.csv | " + " | ".join(cells) + " |")


def main(argv=None) -> int:
    boom = load_boom(None)
    out = DocTable(__file__, doc=REPO / "docs" / "kinematics.md")
    static_table(out, boom)
    sample_table(out, boom)
    out.publish(argv)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
