"""Test helpers around the exact rigid-boom sensor logs of :mod:`tcpest.sim.rigid` (the
kinematic ground truth of the analytic tests)."""
from __future__ import annotations

import dataclasses

from tcpest.sim.rigid import rigid_boom_log, sine_motion  # noqa: F401  (the tests' imports)


def with_kinematics(boom, model: str):
    """The boom with ``kinematics = model`` ("rigid" or "elastic")."""
    return dataclasses.replace(boom, kinematics=model)
