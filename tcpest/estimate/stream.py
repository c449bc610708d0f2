"""Causal per-sample height estimators for closed-loop simulation (the simulator's controller).

``make_height_estimator(name, boom, fs)`` returns an object whose ``update(f_xi, f_zeta, omega,
tcp_f_xi, tcp_f_zeta)`` takes one sample of all IMUs and returns the estimated TCP height y_T
(m) at that sample. The first call initialises exactly like the batch pipeline on the first
sample, and every stage uses the batch pipeline's coefficients (ObserverSystem, Path), so
feeding a log sample by sample reproduces the batch output (to round-off).

``LoopEstimator(name, params)`` is the factory the simulator takes for the height measurement of
its PD loop (eq. 20-21): ``tcpest.sim.simulate.run_simulation(..., estimator=LoopEstimator(name))``
calls it with (boom, fs) once per run and feeds the returned callable one sample of the simulated
IMUs per control step; the simulator itself imports no estimator. Each pipeline declares its
streaming estimator class (``Pipeline.stream``, a subclass of
:class:`tcpest.estimate.kinematics.StreamingEstimator`) beside its batch function.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

from tcpest.errors import UsageError
from tcpest.estimate.pipelines import PIPELINES
from tcpest.estimate.result import Pipeline


def streaming(name: str) -> Pipeline:
    """The declaration of pipeline ``name`` if it has a streaming estimator (``Pipeline.stream``);
    UsageError otherwise."""
    if name not in PIPELINES or PIPELINES[name].stream is None:
        raise UsageError(f"no streaming height estimator {name!r}; choose from "
                         f"{', '.join(n for n, p in PIPELINES.items() if p.stream)}")
    return PIPELINES[name]


def make_height_estimator(name: str, boom, fs: float, params=None):
    """Causal per-sample estimator of pipeline ``name`` at fs Hz (accel, accel_lp, observer, cf,
    cf3: those with a ``Pipeline.stream``).

    ``params``: that pipeline's table (dict) or parameter dataclass, None for the defaults.
    """
    spec = streaming(name)
    return spec.stream(boom, fs, spec.resolve(params), name)


@dataclass(frozen=True)
class LoopEstimator:
    """Factory of the causal height estimator ``name`` for a closed-loop simulation.

    ``LoopEstimator(name)(boom, fs)`` returns a fresh estimator's ``update``: y_T (m) from one
    sample ``(f_xi, f_zeta, omega, tcp_f_xi, tcp_f_zeta, tcp_omega)`` of all IMUs at fs Hz.
    ``params``: that pipeline's table (dict) or parameter dataclass, None for the defaults. An
    unknown ``name`` is a UsageError at construction, before any simulation.
    """

    name: str
    params: Any = None

    def __post_init__(self):
        streaming(self.name)

    def __call__(self, boom, fs: float) -> Callable[..., float]:
        return make_height_estimator(self.name, boom, fs, self.params).update
