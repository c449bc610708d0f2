"""Simulation scenarios: the paper's pumping poses and user-defined poses."""
from __future__ import annotations

from dataclasses import dataclass

import math

import numpy as np

from tcpest.errors import UsageError

#: largest |phi_i| (deg) of a pose: relative joint angles in [-180, 180] reach every configuration
POSE_LIMIT_DEG = 180.0


@dataclass(frozen=True)
class Scenario:
    """A pose (joint angles phi_i in deg, eq. 10) held by the controllers while pumping."""

    name: str
    pose_deg: tuple[float, ...]
    description: str = ""

    @property
    def phi(self) -> np.ndarray:
        return np.radians(self.pose_deg)


def paper_pose1(n: int) -> tuple[float, ...]:
    """Sprawled, weak pose of the paper's Fig. 4/5: 10, -10, -10, -10 deg (10, then -10 for N != 4)."""
    return (10.0,) + (-10.0,) * (n - 1)


SCENARIOS = {
    "paper-pose1": "joint angles 10, -10, -10, -10 deg: the sprawled, weak pose (Fig. 4, 5, 15)",
    "paper-pose2": "joint angles 60, -60, -45, 45 deg: the stiffer pose (Fig. 16, 17); 4 segments",
    "pose": "user pose from --pose PHI1,...,PHIN (deg, each within +-180)",
}


def parse_pose(text: str) -> tuple[float, ...]:
    try:
        vals = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise UsageError(f"--pose {text!r} is not a comma-separated list of angles in deg, "
                         "e.g. --pose 20,-10,-5,0") from None
    return vals


def check_pose(pose: tuple[float, ...], n: int) -> tuple[float, ...]:
    """UsageError unless ``pose`` has n finite joint angles phi_i (deg, eq. 10) with
    |phi_i| <= POSE_LIMIT_DEG. Returns the pose as floats."""
    pose = tuple(float(v) for v in pose)
    text = ",".join(f"{v:g}" for v in pose)
    if not all(math.isfinite(v) for v in pose):
        raise UsageError(f"--pose {text}: joint angles must be finite numbers in deg, "
                         "e.g. --pose 20,-10,-5,0")
    if len(pose) != n:
        raise UsageError(f"pose has {len(pose)} joint angles but the boom has {n} segments")
    for i, v in enumerate(pose, 1):
        if abs(v) > POSE_LIMIT_DEG:
            raise UsageError(f"--pose {text}: joint angle {i} = {v:g} deg is outside "
                             f"-{POSE_LIMIT_DEG:g}..{POSE_LIMIT_DEG:g} deg (phi_i is relative "
                             "to the previous segment); give angles in deg within "
                             f"+-{POSE_LIMIT_DEG:g}, e.g. --pose 20,-10,-5,0")
    return pose


def get_scenario(name: str, n: int, pose: str | tuple | None = None) -> Scenario:
    """Scenario by name for an n-segment boom. ``pose`` (deg) defines the pose of scenario
    ``pose`` and is refused for the named paper poses (a log called paper-pose1 always holds
    the paper's pose)."""
    if isinstance(pose, str):
        pose = parse_pose(pose)
    if name not in SCENARIOS:
        raise UsageError(f"unknown scenario {name!r}; use one of {', '.join(SCENARIOS)}")
    if name != "pose":
        if pose is not None:
            raise UsageError(f"--pose overrides the pose of scenario {name}; use scenario "
                             f"'pose' for a free pose (tcpest simulate pose --pose "
                             f"{','.join(f'{float(v):g}' for v in pose)}), or drop --pose")
        if name == "paper-pose1":
            pose = paper_pose1(n)
        else:
            if n != 4:
                raise UsageError(f"paper-pose2 is defined for 4 segments, the boom has {n}; "
                                 "give the joint angles with scenario 'pose' and --pose")
            pose = (60.0, -60.0, -45.0, 45.0)
    elif pose is None:
        raise UsageError("scenario 'pose' needs --pose PHI1,...,PHIN (deg)")
    return Scenario(name, check_pose(pose, n), SCENARIOS[name])
