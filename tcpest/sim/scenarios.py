"""Simulation scenarios: the paper's pumping poses and user-defined poses."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tcpest.errors import UsageError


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
    "pose": "user pose from --pose PHI1,...,PHIN (deg)",
}


def parse_pose(text: str) -> tuple[float, ...]:
    try:
        vals = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise UsageError(f"--pose {text!r} is not a comma-separated list of angles in deg, "
                         "e.g. --pose 20,-10,-5,0") from None
    return vals


def get_scenario(name: str, n: int, pose: str | tuple | None = None) -> Scenario:
    """Scenario by name for an n-segment boom; ``pose`` (deg) overrides or defines the pose."""
    if isinstance(pose, str):
        pose = parse_pose(pose)
    if name not in SCENARIOS:
        raise UsageError(f"unknown scenario {name!r}; use one of {', '.join(SCENARIOS)}")
    if pose is None:
        if name == "paper-pose1":
            pose = paper_pose1(n)
        elif name == "paper-pose2":
            if n != 4:
                raise UsageError(f"paper-pose2 is defined for 4 segments, the boom has {n}; "
                                 "give the joint angles with --pose")
            pose = (60.0, -60.0, -45.0, 45.0)
        else:
            raise UsageError("scenario 'pose' needs --pose PHI1,...,PHIN (deg)")
    pose = tuple(float(v) for v in pose)
    if len(pose) != n:
        raise UsageError(f"pose has {len(pose)} joint angles but the boom has {n} segments")
    return Scenario(name, pose, SCENARIOS[name])
