"""Linearised eigenfrequencies and static sag of a pose (``tcpest simulate --modes``).

Locked joints (ideal servo: only the elastic coordinates move) and with the joint stiffness of
the actuators (the oil columns of the cylinders, eq. 16 linearised, or ``[sim]
joint_stiffness`` for the compliant servo), from the undamped linearisation of eq. (15) at the
static equilibrium of the pose.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tcpest.boom import Boom
from tcpest.errors import TcpestError
from tcpest.sim.actuators import joint_stiffness_of
from tcpest.sim.mechanics import BoomModel
from tcpest.sim.params import sim_params_for_boom
from tcpest.sim.scenarios import Scenario


@dataclass
class PoseModes:
    """Eigenfrequencies (Hz, ascending) and static TCP heights (m) of one pose."""

    scenario: Scenario
    n_segments: int
    locked: np.ndarray  # joints locked (ideal servo)
    jointed: np.ndarray | None  # with the actuators' joint stiffness; None if not available
    joint_label: str  # what ``jointed`` is, e.g. "compliant joints (oil column)"
    jointed_error: str  # why ``jointed`` is None
    y_static: float  # static TCP height with the elastic deflection
    y_rigid: float  # the same pose without deflection


def pose_modes(boom: Boom, scenario: Scenario, actuators: str = "compliant") -> PoseModes:
    """Eigenfrequencies of the pose locked and with the joint stiffness of ``actuators``
    (compliant: ``[sim] joint_stiffness`` or the oil columns; hydraulic: always the oil columns
    of the ``[hydraulics]`` cylinders, and a ConfigError if they cannot be computed)."""
    params = sim_params_for_boom(boom)
    model = BoomModel(boom, params)
    phi = scenario.phi
    h, tau = model.static_equilibrium(phi)
    label = ("hydraulic actuators (oil column)" if actuators == "hydraulic"
             else "compliant joints (oil column)")
    jointed, why = None, ""
    try:
        k = joint_stiffness_of(actuators, boom, params, phi, tau)
        jointed = model.modes(phi, k)
    except TcpestError as exc:
        if actuators == "hydraulic":
            raise
        why = str(exc)
    y_static = model.tcp(model.join(phi, h))[1]
    y_rigid = model.tcp(model.join(phi, np.zeros_like(h)))[1]
    return PoseModes(scenario, model.n, model.modes(phi), jointed, label, why, y_static, y_rigid)


def format_modes(modes: PoseModes, n_show: int = 6) -> str:
    """The ``--modes`` table: the first ``n_show`` frequencies of each line, the static sag."""
    sc = modes.scenario
    def freqs(f):
        return "  ".join(f"{v:.3f}" for v in f[:n_show])

    lines = [f"linearised eigenfrequencies (Hz), {sc.name} "
             f"({', '.join(f'{v:g}' for v in sc.pose_deg)} deg), N = {modes.n_segments}:",
             f"  locked joints (ideal servo): {freqs(modes.locked)}"]
    if modes.jointed is not None:
        lines.append(f"  {modes.joint_label}: {freqs(modes.jointed)}")
    else:
        lines.append(f"  {modes.joint_label}: n/a ({modes.jointed_error})")
    lines.append(f"  static TCP height {modes.y_static:.3f} m (rigid {modes.y_rigid:.3f} m, "
                 f"sag {modes.y_rigid - modes.y_static:.3f} m)")
    return "\n".join(lines)
