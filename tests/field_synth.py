"""The field-like logs and references of :mod:`tcpest.sim.field` (the tests' imports)."""
from tcpest.sim.field import POSE, joint_move_log, make_reference  # noqa: F401
