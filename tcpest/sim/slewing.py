"""The same simulated log with and without slewing: one call makes the pair that measures what
slewing (and its compensation) does to the estimates.

:func:`slewing_pair` runs :func:`tcpest.sim.simulate.run_simulation` twice with the same pose,
controllers, sensors, seed and IMU axes, once with the slews and once with the turret at rest;
the random streams are the same, so the two logs differ only by what the slews do (the turning
frame in the sensors, the centrifugal load on the boom). :data:`FIELD_SLEWS` are slews of the
size a truck-mounted pump makes while it pours along a wall.
"""
from __future__ import annotations

import numpy as np

from tcpest.boom import Boom
from tcpest.log import SensorLog
from tcpest.sim.scenarios import Slew, SlewProfile
from tcpest.sim.simulate import run_simulation

#: three slews of 0.10, -0.15 and 0.20 rad/s, 18 s each (3 s ramps, 12 s hold), from 20 s, 50 s
#: and 80 s: a 120 s run has turned the boom by 1.35 rad and slewed for 54 s of it
FIELD_SLEWS = SlewProfile((Slew(20.0, 0.10, 12.0), Slew(50.0, -0.15, 12.0),
                           Slew(80.0, 0.20, 12.0)))


def slewing_pair(boom: Boom, phi, duration: float = 120.0, slew: SlewProfile = FIELD_SLEWS, *,
                 imu_axes: str = "3", **kw) -> tuple[SensorLog, SensorLog]:
    """(slewing log, the same log without slewing): pose ``phi`` (rad) for ``duration`` s with
    the slews ``slew`` and with none; ``imu_axes`` for both ("auto" is "3", what the slewing
    run would get); every other keyword as :func:`tcpest.sim.simulate.run_simulation`
    (control, actuators, params, seed, ...)."""
    phi = np.asarray(phi, dtype=float)
    imu_axes = "3" if imu_axes == "auto" else imu_axes
    on = run_simulation(boom, phi, duration, slew=slew, imu_axes=imu_axes, **kw).log
    off = run_simulation(boom, phi, duration, slew=None, imu_axes=imu_axes, **kw).log
    return on, off
