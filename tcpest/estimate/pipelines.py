"""Registry of the named pipelines a user can select (``tcpest run --pipelines``).

Each entry maps a pipeline name to ``"module:function"``; the function has the signature
``fn(log: SensorLog, boom: Boom, params: dict | None = None) -> PipelineResult`` and handles
gaps itself (usually via :func:`tcpest.estimate.result.run_piecewise`). Modules are imported
lazily so that a missing optional pipeline never slows down or breaks the others.
"""
from __future__ import annotations

from importlib import import_module

from tcpest.errors import UsageError

#: name -> (target, one-line description). Order is the display order.
PIPELINES: dict[str, tuple[str, str]] = {
    "accel": ("tcpest.estimate.inclination:run_accel",
              "accelerometer inclination atan2(f_xi, f_zeta), eq. (25), unfiltered"),
    "accel_lp": ("tcpest.estimate.inclination:run_accel_lp",
                 "accelerometer inclination after a low-pass (paper's realistic sensor)"),
    "observer": ("tcpest.estimate.observer:run_observer",
                 "discrete Luenberger observer with gyro bias, eq. (27)"),
    "cf": ("tcpest.estimate.complementary:run_cf",
           "complementary filter with the TCP accelerometer, eq. (30)-(33)"),
    "cf3": ("tcpest.estimate.complementary:run_cf3",
            "exactly complementary 3rd-order filter, zero DC gain on acceleration"),
    "ekf_attitude": ("tcpest.estimate.ekf:run_ekf_attitude",
                     "per-segment EKF (theta, gyro bias); filterpy classes as reference"),
    "ekf": ("tcpest.estimate.ekf:run_ekf", "whole-boom EKF fusing the TCP accelerometer"),
    "ekf_rts": ("tcpest.estimate.ekf:run_ekf_rts", "offline RTS smoother over `ekf`"),
}

#: Pipelines run when the user names none.
DEFAULT_PIPELINES = ("accel", "accel_lp", "observer", "cf", "cf3")


def available_pipelines() -> list[str]:
    """Names whose implementation can be imported here."""
    out = []
    for name in PIPELINES:
        try:
            get_pipeline(name)
        except UsageError:
            continue
        out.append(name)
    return out


def get_pipeline(name: str):
    """The pipeline function for ``name``; UsageError for an unknown or unavailable one."""
    if name not in PIPELINES:
        raise UsageError(f"unknown pipeline {name!r}; choose from {', '.join(PIPELINES)}")
    target = PIPELINES[name][0]
    mod_name, fn_name = target.split(":")
    try:
        return getattr(import_module(mod_name), fn_name)
    except (ImportError, AttributeError) as exc:
        raise UsageError(f"pipeline {name!r} is not available in this build ({exc})") from None


def parse_pipelines(spec: str | None) -> list[str]:
    """Parse a comma-separated list (``None`` or ``"default"`` -> defaults, ``"all"`` -> all).

    Duplicates are dropped (first occurrence kept); an empty list is a UsageError.
    """
    if spec is None or spec.strip() == "default":
        return list(DEFAULT_PIPELINES)
    if spec.strip() == "all":
        return available_pipelines()
    names = list(dict.fromkeys(s.strip() for s in spec.split(",") if s.strip()))
    if not names:
        raise UsageError(f"--pipelines {spec!r} names no pipeline; give a comma-separated list "
                         f"such as observer,cf (choose from {', '.join(PIPELINES)}), "
                         "'default' or 'all'")
    for n in names:
        if n not in PIPELINES:
            raise UsageError(f"unknown pipeline {n!r}; choose from {', '.join(PIPELINES)}")
    return names
