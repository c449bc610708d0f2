"""Pumping force F_d at the TCP (vertical, + up, in N), the disturbance of eq. (13).

Shape (the paper's "special shape" is not printed; this is ours): per pumping cycle of period
T = 1/frequency the concrete plug flows during the stroke fraction s of T and stops during the
piston changeover. While it flows the end hose carries its weight and the flow's reaction,
F_d = -A (downward); at the changeover the flow stops and the force drops abruptly to zero, then
jumps back to -A when the other piston starts its stroke. That is a rectangular pulse train with
abrupt transitions, zero before ``t_start``, mean -s A.
"""
from __future__ import annotations

import numpy as np

from tcpest.sim.params import DisturbanceParams


def pumping_force(t, params: DisturbanceParams | None = None):
    """F_d(t) in N (+ up): -amplitude during each stroke, 0 at changeover and before t_start."""
    p = params or DisturbanceParams()
    if isinstance(t, (float, int)):  # the simulator's per-sample call: scalar arithmetic
        tau = float(t) - p.t_start
        return -float(p.amplitude) if tau >= 0 and (tau * p.frequency) % 1.0 < p.stroke_fraction \
            else 0.0
    t = np.asarray(t, dtype=float)
    tau = t - p.t_start
    phase = np.mod(tau * p.frequency, 1.0)
    f = np.where((tau >= 0) & (phase < p.stroke_fraction), -p.amplitude, 0.0)
    return f if f.ndim else float(f)
