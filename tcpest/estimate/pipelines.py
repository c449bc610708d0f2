"""Registry of the named pipelines a user can select (``tcpest run --pipelines``).

Each entry declares a pipeline once: its function, a one-line description, whether it is
causal and whether it runs by default. The function has the signature
``fn(log: SensorLog, boom: Boom, params=None) -> PipelineResult`` (``params``: the pipeline's
parameter dataclass, see :mod:`tcpest.estimate.params`) and handles gaps itself (usually via
:func:`tcpest.estimate.result.run_piecewise`). Add a pipeline: one entry here.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from tcpest.errors import UsageError
from tcpest.estimate import complementary, ekf, inclination, observer


@dataclass(frozen=True)
class Pipeline:
    """One pipeline: its function, what it is, and how its estimate may be used.

    ``causal``: the estimate at sample k uses the inputs up to sample k only, so a controller
    could use it (apart from the start-up state, which the batch runs take from the log's first
    seconds, docs/estimators.md#gaps-and-start-up); otherwise it is offline and uses later
    samples too (the RTS smoother's backward pass). ``default``: run when the user names no
    pipeline. ``tcp_accel``: its height fuses the TCP accelerometer with the kinematics (it
    needs a TCP IMU); otherwise the height is the kinematics of its inclinations alone.
    """

    run: Callable  # fn(log, boom, params=None) -> PipelineResult
    description: str
    causal: bool
    default: bool
    tcp_accel: bool = False


#: name -> pipeline. Order is the display order.
PIPELINES: dict[str, Pipeline] = {
    "accel": Pipeline(inclination.run_accel,
                      "accelerometer inclination atan2(f_xi, f_zeta), eq. (25), unfiltered",
                      causal=True, default=True),
    "accel_lp": Pipeline(inclination.run_accel_lp,
                         "accelerometer inclination after a low-pass (paper's realistic sensor)",
                         causal=True, default=True),
    "observer": Pipeline(observer.run_observer,
                         "discrete Luenberger observer with gyro bias, eq. (27)",
                         causal=True, default=True),
    "cf": Pipeline(complementary.run_cf,
                   "complementary filter with the TCP accelerometer, eq. (30)-(33)",
                   causal=True, default=True, tcp_accel=True),
    "cf3": Pipeline(complementary.run_cf3,
                    "exactly complementary 3rd-order filter, zero DC gain on acceleration",
                    causal=True, default=True, tcp_accel=True),
    "ekf_attitude": Pipeline(ekf.run_ekf_attitude,
                             "per-segment EKF (theta, gyro bias); filterpy classes as reference",
                             causal=True, default=False),
    "ekf": Pipeline(ekf.run_ekf, "whole-boom EKF fusing the TCP accelerometer",
                    causal=True, default=True, tcp_accel=True),
    "ekf_rts": Pipeline(ekf.run_ekf_rts, "offline RTS smoother over `ekf`",
                        causal=False, default=True, tcp_accel=True),
}

#: Pipelines run when the user names none (declared by ``Pipeline.default``).
DEFAULT_PIPELINES = tuple(n for n, p in PIPELINES.items() if p.default)


def is_causal(name: str) -> bool | None:
    """True for a causal pipeline, False for an offline one, None for a name outside the
    registry (a run folder of another version)."""
    return PIPELINES[name].causal if name in PIPELINES else None


def get_pipeline(name: str) -> Callable:
    """The pipeline function for ``name``; UsageError for an unknown one."""
    if name not in PIPELINES:
        raise UsageError(f"unknown pipeline {name!r}; choose from {', '.join(PIPELINES)}")
    return PIPELINES[name].run


def parse_pipelines(spec: str | None) -> list[str]:
    """Parse a comma-separated list (``None`` or ``"default"`` -> defaults, ``"all"`` -> all).

    Duplicates are dropped (first occurrence kept); an empty list is a UsageError.
    """
    if spec is None or spec.strip() == "default":
        return list(DEFAULT_PIPELINES)
    if spec.strip() == "all":
        return list(PIPELINES)
    names = list(dict.fromkeys(s.strip() for s in spec.split(",") if s.strip()))
    if not names:
        raise UsageError(f"--pipelines {spec!r} names no pipeline; give a comma-separated list "
                         f"such as observer,cf (choose from {', '.join(PIPELINES)}), "
                         "'default' or 'all'")
    for n in names:
        if n not in PIPELINES:
            raise UsageError(f"unknown pipeline {n!r}; choose from {', '.join(PIPELINES)}")
    return names
