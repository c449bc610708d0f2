"""What a simulated log carries: the choice of extra channels (``--extra``) and the resolution
of the ``--compact`` logs.

Every simulated log has the canonical IMU columns and the truth; its extra channels are the
joint angles ``phi{i}`` (rad), strain gauges ``strain{i}`` (root curvature, 1/m), pumping force
``F_d`` (N), commands ``u{i}`` (rad/s), ``y_meas`` (m) and the actuator states.
"""
from __future__ import annotations

import re
from dataclasses import replace

import numpy as np

from tcpest.errors import UsageError
from tcpest.log import SensorLog

#: --extra choices: every extra channel, the basic ones (phi{i}, strain{i}, F_d), none
EXTRA_CHOICES = ("all", "basic", "none")
_BASIC = re.compile(r"^(phi\d+|strain\d+|F_d)$")

#: --compact resolution (decimals) per channel pattern, first match wins: f 1e-4 m/s^2, omega
#: 1e-5 rad/s (every IMU axis), positions 1e-5 m, angles 1e-6 rad, strain 1e-8 1/m, F_d 0.1 N
COMPACT_DECIMALS = ((r"^t$", None), (r"_f_(xi|zeta|n)$", 4), (r"_omega(_xi|_zeta)?$", 5),
                    (r"^true_(y|x)_tcp$", 5), (r"theta|^phi", 6), (r"^strain", 8),
                    (r"^F_d$", 1), (r".*", 6))


def select_channels(log: SensorLog, extra: str = "all", compact: bool = False) -> SensorLog:
    """A new log with the extra channels ``extra`` (one of :data:`EXTRA_CHOICES`) and, if
    ``compact``, every channel rounded to :data:`COMPACT_DECIMALS` (``meta.attrs["compact"]``).
    The input log is not modified."""
    if extra not in EXTRA_CHOICES:
        raise UsageError(f"extra channels {extra!r}: choose one of {', '.join(EXTRA_CHOICES)}")
    cols = log.columns()
    known = set(log.extra)
    keep = {k: v for k, v in cols.items()
            if k not in known or extra == "all" or (extra == "basic" and _BASIC.match(k))}
    attrs = dict(log.meta.attrs)
    if compact:
        for k, v in keep.items():
            dec = next(d for pat, d in COMPACT_DECIMALS if re.search(pat, k))
            if dec is not None:
                keep[k] = np.round(v, dec)
        attrs["compact"] = True
    return SensorLog.from_columns(keep, replace(log.meta, attrs=attrs,
                                                warnings=list(log.meta.warnings)))
