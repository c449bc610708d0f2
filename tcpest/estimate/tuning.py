"""Parameter spaces of the pipelines and the bounded search of ``tcpest tune``.

What can be tuned is declared beside each pipeline's parameter table
(``Pipeline.params``): every field with ``tune=(low, high)`` in its
:func:`tcpest.tomlfile.setting` is a tunable number, searched in log space between its bounds
(both bounds of one sign: the observer's k_theta is negative), and ``Pipeline.tune`` names what
a pipeline fits when no parameter is named. The constraints are
the tables' own checks (``CfParams``: w_a < w_cf), the checks a pipeline runs when it starts
(corners below the Nyquist frequency, observer gains stable) and one tuning margin: tuned
observer gains must make every error mode of eq. (29) decay within
``ObserverParams.TUNE_MAX_TIME_CONSTANT`` s. A candidate that fails any of them is infeasible.

:func:`parameter_space` builds the space of one pipeline around its start parameters;
:func:`height_function` gives y_T of a candidate on one log, computing what does not depend on
the tuned parameters once (a pipeline with only its ``Pipeline.corners`` tuned, cf/cf3: the
observer, the kinematics and eq. (32), :func:`tcpest.estimate.complementary.fusion_pieces`);
:func:`minimize` is the
search: the start, a scrambled Sobol sample of the box, then Powell's method with bounds from
the best point, all within a budget of objective evaluations and deterministic for a seed.
Pure numerics: no files, no metrics (the caller's objective turns y_T into a number).
"""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy import optimize
from scipy.stats import qmc

from tcpest.errors import ConfigError, UsageError
from tcpest.estimate.ekf_noise import tcp_noise_density
from tcpest.estimate.ekf_params import EkfParams
from tcpest.estimate.observer import GAIN_KEYS, ObserverParams, check_gains, observer_params_of
from tcpest.estimate.pipelines import PIPELINES, lookup
from tcpest.estimate.result import to_jsonable
from tcpest.tomlfile import table_fields

#: noise densities that ``static_noise`` of the EKF tables replaces from the log
STATIC_NOISE_KEYS = ("gyro_noise_density", "accel_noise_density", "tcp_accel_noise_density")


@dataclass(frozen=True)
class Dimension:
    """One searched number: ``key`` of ``pipeline`` (``segment``: 0-based index of a
    per-segment value, None for a shared one), between ``low`` and ``high`` (one sign), in log
    space; ``start`` is where the search starts."""

    pipeline: str
    key: str
    segment: int | None
    low: float
    high: float
    start: float
    unit: str = ""

    @property
    def label(self) -> str:
        seg = f"[{self.segment + 1}]" if self.segment is not None else ""
        return f"{self.pipeline}.{self.key}{seg}"

    def _log_range(self) -> tuple[float, float]:
        a, b = sorted((math.log(abs(self.low)), math.log(abs(self.high))))
        return a, b

    def to_unit(self, v: float) -> float:
        """Position of value ``v`` in [0, 1] (log|v| between the log bounds)."""
        a, b = self._log_range()
        return (math.log(abs(v)) - a) / (b - a)

    def value(self, u: float) -> float:
        """The parameter value at unit position ``u`` (the start exactly at its own position)."""
        if float(u) == self.to_unit(self.start):
            return self.start
        a, b = self._log_range()
        return math.copysign(math.exp(a + float(u) * (b - a)), self.high)


@dataclass(frozen=True)
class ParameterSpace:
    """The tuned numbers of one pipeline around its start parameters ``base``."""

    pipeline: str
    dims: tuple[Dimension, ...]
    base: object  # the pipeline's parameter dataclass the search starts from
    n_segments: int

    @property
    def keys(self) -> tuple[str, ...]:
        return tuple(dict.fromkeys(d.key for d in self.dims))

    @property
    def labels(self) -> list[str]:
        return [d.label for d in self.dims]

    def start_unit(self) -> np.ndarray:
        return np.array([d.to_unit(d.start) for d in self.dims])

    def values(self, u) -> dict:
        """{key: value} at unit point ``u`` (a tuple for per-segment keys)."""
        out: dict = {}
        for d, ui in zip(self.dims, np.asarray(u, float)):
            v = d.value(ui)
            if d.segment is None:
                out[d.key] = v
            else:
                out.setdefault(d.key, [None] * self.n_segments)[d.segment] = v
        return {k: tuple(v) if isinstance(v, list) else v for k, v in out.items()}

    def params(self, values: dict):
        """The pipeline's parameter dataclass with ``values`` over ``base``, validated like a
        params table (ConfigError: infeasible, e.g. w_a >= w_cf)."""
        table = {k: list(v) if isinstance(v, tuple) else v
                 for k, v in to_jsonable(self.base).items() if v is not None}
        table.update({k: list(v) if isinstance(v, tuple) else v for k, v in values.items()})
        return lookup(self.pipeline).resolve(table)

    def tunes_gains(self) -> bool:
        return any(k in GAIN_KEYS for k in self.keys)


def tunable_fields(pipeline: str) -> dict:
    """{key: Spec} of the fields of ``pipeline``'s parameter table with ``tune=`` bounds."""
    cls = lookup(pipeline).params  # UsageError naming the known pipelines
    return {} if cls is None else {name: spec for name, _, spec in table_fields(cls)
                                   if spec.tune is not None}


def effective_value(pipeline: str, key: str, p, n_segments: int):
    """The value ``key`` of parameters ``p`` takes in a run (a None default resolved: cf/cf3's
    inherited observer gains, the EKF's TCP accelerometer density from the segments')."""
    v = getattr(p, key)
    if v is not None:
        return v
    if key in GAIN_KEYS:
        return getattr(observer_params_of(p), key)
    if key == "tcp_accel_noise_density":
        return tcp_noise_density(p, n_segments)
    raise ConfigError(f"[{pipeline}].{key} has no value to start from; give one in --params")


def parameter_space(pipeline: str, base, n_segments: int, keys=None,
                    per_segment: bool = False) -> ParameterSpace:
    """The space of ``pipeline`` around its start parameters ``base``.

    ``keys``: the parameters to fit (None: ``Pipeline.tune``); ``per_segment``: one value per
    segment for the keys that take one (observer gains, EKF noise densities; a start value given
    per segment is always tuned per segment). A start value outside the declared bounds widens
    them (the search always contains the start); a start of 0 (e.g. a disabled adaptive gain)
    starts the search at the bound nearest to it. UsageError for a pipeline without tunable
    parameters, an unknown or untunable key, or a density the EKF's ``static_noise`` replaces.
    """
    fields = tunable_fields(pipeline)
    if not fields:
        raise UsageError(f"pipeline {pipeline} has no tunable parameters; choose from "
                         f"{', '.join(n for n, p in PIPELINES.items() if p.tune)}")
    keys = list(dict.fromkeys(keys if keys is not None else lookup(pipeline).tune))
    known = {name for name, _, _ in table_fields(lookup(pipeline).params)} - {"source"}
    for k in keys:
        if k not in known:
            raise UsageError(f"unknown parameter {pipeline}.{k}; tunable parameters of "
                             f"{pipeline}: {', '.join(fields)}")
        if k not in fields:
            raise UsageError(f"parameter {pipeline}.{k} is not tunable (tcpest tune searches "
                             f"numbers with declared bounds); tunable parameters of "
                             f"{pipeline}: {', '.join(fields)}")
    if isinstance(base, EkfParams) and base.static_noise is not None:
        clash = [k for k in keys if k in STATIC_NOISE_KEYS]
        if clash:
            raise UsageError(f"[{pipeline}].static_noise replaces {', '.join(clash)} with the "
                             "figures of a static stretch of each log, so they cannot be tuned; "
                             "remove static_noise from the start parameters or tune other keys")
    dims = []
    for k in keys:
        spec = fields[k]
        start = effective_value(pipeline, k, base, n_segments)
        split = isinstance(start, tuple) or (per_segment and spec.shape == "either")
        if not split:
            dims.append(_dimension(pipeline, k, None, spec, float(start)))
            continue
        starts = start if isinstance(start, tuple) else (start,) * n_segments
        if len(starts) != n_segments:
            raise UsageError(f"[{pipeline}].{k} has {len(starts)} values but the logs have "
                             f"{n_segments} segments; give one value or one per segment")
        dims += [_dimension(pipeline, k, i, spec, float(s)) for i, s in enumerate(starts)]
    return ParameterSpace(pipeline, tuple(dims), base, n_segments)


def _dimension(pipeline, key, segment, spec, start) -> Dimension:
    lo, hi = spec.tune
    if start * hi > 0:  # of the bounds' sign: widen the box to hold the start
        lo, hi, s = min(lo, start), max(hi, start), start
    else:  # 0 or of the other sign: start at the bound nearest to it in value
        s = lo if abs(lo) <= abs(hi) else hi
    return Dimension(pipeline, key, segment, float(lo), float(hi), float(s), spec.unit)


def check_candidate(space: ParameterSpace, p, fs: float) -> None:
    """The tuning margin on a candidate (ConfigError when it fails): tuned observer gains
    must make every error mode (eq. 29) decay within ObserverParams.TUNE_MAX_TIME_CONSTANT."""
    if not space.tunes_gains():
        return
    for i, (kt, kb) in enumerate(observer_params_of(p).gains(space.n_segments)):
        check_gains(fs, kt, kb, table=space.pipeline, segment=i + 1,
                    max_time_constant=ObserverParams.TUNE_MAX_TIME_CONSTANT)


def height_function(space: ParameterSpace, log, boom) -> Callable:
    """``height(params) -> y_T (n,)`` of ``space.pipeline`` on ``log`` (ConfigError for an
    infeasible candidate). What the tuned keys do not change is computed here, once: with only
    its ``Pipeline.corners`` tuned (cf, cf3), everything before the final filters (eq. 33)."""
    spec = lookup(space.pipeline)
    run = spec.run
    if spec.corners and set(space.keys) <= set(spec.corners):
        return spec.corner_height(log, boom, spec.name, space.base)

    def height(p):
        check_candidate(space, p, log.fs)
        return run(log, boom, p).y_tcp
    return height


# -- the search ---------------------------------------------------------------------------------

@dataclass
class Evaluation:
    """One evaluation of the objective: unit point, value (inf: infeasible), phase."""

    index: int
    u: np.ndarray
    value: float
    phase: str  # "start", "explore" (Sobol sample) or "local" (Powell)
    detail: object = None  # what the objective returned beside the value (per-log figures)


@dataclass
class SearchResult:
    best: Evaluation
    start: Evaluation
    history: list[Evaluation] = field(default_factory=list)
    stop: str = ""  # "budget" (all evaluations used) or "converged"


class _Exhausted(Exception):
    pass


def explore_count(budget: int) -> int:
    """Sobol points sampled before the local search: a quarter of the budget, as a power of
    two (Sobol's balance), none for a budget under 8."""
    n = budget // 4
    return 0 if n < 2 else 2 ** int(math.floor(math.log2(n)))


def minimize(fun: Callable, x0, budget: int, seed: int = 0, progress=None,
             xtol: float = 1e-3, ftol: float = 1e-5) -> SearchResult:
    """Minimise ``fun(u) -> (value, detail)`` over the unit box [0, 1]^d from ``x0``.

    At most ``budget`` distinct evaluations (a point already evaluated is not evaluated
    again): the start, :func:`explore_count` points of a scrambled Sobol sequence (seeded by
    ``seed``), then Powell's method with bounds from the best point so far (``xtol`` in unit
    coordinates, ``ftol`` relative). An infeasible point has the value inf (Powell sees a finite
    penalty above the start). Returns the best evaluation: never worse than the start.
    ``progress(n_evaluations, best_value)`` after each evaluation.
    """
    if budget < 1:
        raise UsageError(f"budget {budget}: needs at least 1 evaluation")
    x0 = np.clip(np.asarray(x0, float), 0.0, 1.0)
    d = x0.size
    history: list[Evaluation] = []
    seen: dict[tuple, Evaluation] = {}

    def evaluate(u, phase: str) -> Evaluation:
        u = np.clip(np.asarray(u, float), 0.0, 1.0)
        key = tuple(np.round(u, 12))
        if key in seen:
            return seen[key]
        if len(history) >= budget:
            raise _Exhausted
        value, detail = fun(u)
        value = float(value) if value is not None and np.isfinite(value) else math.inf
        ev = Evaluation(len(history), u, value, phase, detail)
        history.append(ev)
        seen[key] = ev
        if progress:
            progress(len(history), min(e.value for e in history))
        return ev

    start = evaluate(x0, "start")
    penalty = 100.0 * abs(start.value) + 1.0 if math.isfinite(start.value) else 1e12
    stop = "converged"
    try:
        n = min(explore_count(budget), budget - 1)
        if n and d:
            sample = qmc.Sobol(d, scramble=True, seed=seed).random_base2(int(math.log2(n)))
            for u in sample:
                evaluate(u, "explore")
        best = min(history, key=lambda e: e.value)
        if d and len(history) < budget:
            def local(u):
                v = evaluate(u, "local").value
                return v if math.isfinite(v) else penalty
            optimize.minimize(local, best.u, method="Powell", bounds=[(0.0, 1.0)] * d,
                              options={"xtol": xtol, "ftol": ftol, "maxfev": 10 * budget})
    except _Exhausted:
        stop = "budget"
    if len(history) >= budget:
        stop = "budget"
    best = min(history, key=lambda e: (e.value, e.index))
    return SearchResult(best=best, start=start, history=history, stop=stop)
