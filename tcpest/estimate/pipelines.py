"""Registry of the named pipelines a user can select (``tcpest run --pipelines``).

Each pipeline module declares its pipelines beside their functions
(:class:`tcpest.estimate.result.Pipeline`); ``DECLARED`` lists them in display order and
:func:`register` adds one in a running process.
"""
from __future__ import annotations

from collections.abc import Callable

from tcpest.errors import UsageError
from tcpest.estimate import complementary, ekf, inclination, observer
from tcpest.estimate.result import Pipeline

#: the declared pipelines, in display order
DECLARED = (inclination.ACCEL, inclination.ACCEL_LP, observer.OBSERVER, complementary.CF,
            complementary.CF3, ekf.EKF_ATTITUDE, ekf.EKF, ekf.EKF_RTS)
#: name -> pipeline: the declared ones, then those added with :func:`register`
PIPELINES: dict[str, Pipeline] = {p.name: p for p in DECLARED}
#: the declared pipelines run when the user names none (``Pipeline.default``)
DEFAULT_PIPELINES = tuple(p.name for p in DECLARED if p.default)


def register(pipeline: Pipeline) -> None:
    """Add ``pipeline`` after the others, in this process (a plug-in, a test); UsageError for a
    name already in the registry."""
    if pipeline.name in PIPELINES:
        raise UsageError(f"pipeline {pipeline.name!r} is already registered")
    PIPELINES[pipeline.name] = pipeline


def unregister(name: str) -> None:
    """Remove a pipeline added with :func:`register` (a declared one stays)."""
    if name not in {p.name for p in DECLARED}:
        PIPELINES.pop(name, None)


def lookup(name: str) -> Pipeline:
    """The declaration of pipeline ``name``; UsageError for an unknown one."""
    if name not in PIPELINES:
        raise UsageError(f"unknown pipeline {name!r}; choose from {', '.join(PIPELINES)}")
    return PIPELINES[name]


def is_causal(name: str) -> bool | None:
    """True for a causal pipeline, False for an offline one, None for a name outside the
    registry (a run folder of another version)."""
    return PIPELINES[name].causal if name in PIPELINES else None


def get_pipeline(name: str) -> Callable:
    """The pipeline function for ``name``; UsageError for an unknown one."""
    return lookup(name).run


def parse_pipelines(spec: str | None) -> list[str]:
    """Parse a comma-separated list (``None`` or ``"default"`` -> defaults, ``"all"`` -> all).

    Duplicates are dropped (first occurrence kept); an empty list is a UsageError.
    """
    if spec is None or spec.strip() == "default":
        return [n for n, p in PIPELINES.items() if p.default]
    if spec.strip() == "all":
        return list(PIPELINES)
    names = list(dict.fromkeys(s.strip() for s in spec.split(",") if s.strip()))
    if not names:
        raise UsageError(f"--pipelines {spec!r} names no pipeline; give a comma-separated list "
                         f"such as observer,cf (choose from {', '.join(PIPELINES)}), "
                         "'default' or 'all'")
    for n in names:
        lookup(n)
    return names
