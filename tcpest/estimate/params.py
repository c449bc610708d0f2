"""Parameters of the estimator pipelines: dataclasses with the paper's defaults, TOML loading.

The params file (``tcpest run --params FILE``) has one table per pipeline, e.g.::

    [accel_lp]
    cutoff_hz = 5.0          # Hz
    order = 2
    kind = "butter"          # "butter" or "bessel"

    [observer]
    k_theta = -5e-3          # scalar, or one value per segment: [-5e-3, -5e-3, -4e-3, -3e-3]
    k_b = 1e-4               # 1/s, scalar or per segment

    [cf]
    w_cf = 0.5               # rad/s
    w_a = 0.2                # rad/s
    theta_source = "observer"  # or "tcp_gyro"

    [cf3]
    w = 0.2                  # rad/s

``cf`` and ``cf3`` run the observer of eq. (27) internally; they use the ``[observer]`` gains
unless their own table sets ``k_theta`` / ``k_b``. Tables of other pipelines (e.g. ``[ekf]``)
are passed through unchanged to their owners, who validate them.
"""
from __future__ import annotations


import math
from dataclasses import asdict, dataclass, fields
from pathlib import Path

from tcpest.errors import ConfigError
from tcpest.tomlfile import read_toml, setting

Gain = float | tuple[float, ...]
#: how filters and observers start: "robust" (from the first seconds, batch) or "first" (in the
#: steady state of the first sample, as the causal stream.py), docs/estimators.md#gaps-and-start-up
START_RULES = ("robust", "first")


@dataclass(frozen=True)
class AccelLpParams:
    """Low-pass of the paper's "realistic inclination sensor" (section 4.1), on f_xi and f_zeta."""

    cutoff_hz: float = 5.0  # Hz, -3 dB frequency
    order: int = 2  # filter order
    kind: str = "butter"  # "butter" (Butterworth) or "bessel"
    start: str = setting("robust", kind=str, choices=START_RULES)  # see START_RULES


@dataclass(frozen=True)
class ObserverParams:
    """Gains of the discrete Luenberger observer, eq. (27); scalar or one per segment."""

    k_theta: Gain = -5e-3  # 1, feedback of (theta_hat - theta_a) into theta_hat
    k_b: Gain = 1e-4  # 1/s as printed in the paper, feedback into the bias estimate
    start: str = setting("robust", kind=str, choices=START_RULES)  # see START_RULES

    def gains(self, n_segments: int) -> list[tuple[float, float]]:
        """(k_theta, k_b) for each of n_segments segments."""
        out = []
        for name in ("k_theta", "k_b"):
            v = getattr(self, name)
            if isinstance(v, tuple):
                if len(v) != n_segments:
                    raise ConfigError(f"observer: {name} has {len(v)} values but the log has "
                                      f"{n_segments} segments; give one value or one per segment")
                out.append(list(v))
            else:
                out.append([v] * n_segments)
        return list(zip(*out))


@dataclass(frozen=True)
class CfParams:
    """Complementary filter of eq. (30)-(33) (the paper's values)."""

    w_cf: float = 0.5  # rad/s, cut-off of G_CF (30)
    w_a: float = 0.2  # rad/s, cut-off of the extra high-pass G_HP,a (31), w_a < w_cf
    theta_source: str = "observer"  # theta_T of eq. (32): "observer" (last segment) or "tcp_gyro"
    k_theta: Gain | None = None  # observer gains of the kinematic path; None -> [observer] table
    k_b: Gain | None = None
    start: str = setting("robust", kind=str, choices=START_RULES)  # see START_RULES


@dataclass(frozen=True)
class Cf3Params:
    """Exactly complementary third-order filter (beyond the paper), see complementary.py."""

    w: float = 0.2  # rad/s, triple pole of both paths
    theta_source: str = "observer"  # as in CfParams
    k_theta: Gain | None = None
    k_b: Gain | None = None
    start: str = setting("robust", kind=str, choices=START_RULES)  # see START_RULES


#: pipeline name -> its parameter dataclass (pipelines of this module only)
PARAM_CLASSES = {"accel_lp": AccelLpParams, "observer": ObserverParams, "cf": CfParams,
                 "cf3": Cf3Params}
_CHOICES = {"kind": ("butter", "bessel"), "theta_source": ("observer", "tcp_gyro"),
            "start": START_RULES}


def _is_num(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _check_finite(where, value):
    """ConfigError for nan/inf (TOML allows them) in a single value or any list entry."""
    vals = value if isinstance(value, list) else [value]
    bad = [v for v in vals if _is_num(v) and not math.isfinite(v)]
    if bad:
        raise ConfigError(f"{where} must be finite, got {value!r}; give a finite number")


def _convert(source, table, key, value, default):
    where = f"{source}: [{table}].{key}"
    if key in _CHOICES:
        if value not in _CHOICES[key]:
            raise ConfigError(f"{where} = {value!r}; choose one of {', '.join(_CHOICES[key])}")
        return value
    if key == "order":
        if not isinstance(value, int) or isinstance(value, bool) or not 1 <= value <= 8:
            raise ConfigError(f"{where} must be an integer 1..8, got {value!r}")
        return value
    if key in ("k_theta", "k_b"):
        if isinstance(value, list):
            if not value or not all(_is_num(v) for v in value):
                raise ConfigError(f"{where} must be a number or a list of numbers, got {value!r}")
            _check_finite(where, value)
            return tuple(float(v) for v in value)
        if not _is_num(value):
            raise ConfigError(f"{where} must be a number or a list of numbers, got {value!r}")
        _check_finite(where, value)
        return float(value)
    if not _is_num(value):
        raise ConfigError(f"{where} must be a number, got {value!r}")
    _check_finite(where, value)
    if value <= 0:
        raise ConfigError(f"{where} must be positive, got {value!r}")
    return float(value)


def params_from_dict(name: str, table: dict | None, source: str = "<params>",
                     observer: dict | None = None):
    """Validated parameter dataclass of pipeline ``name`` from its table (None -> defaults).

    ``observer`` is the ``[observer]`` table, inherited by cf/cf3 for gains they do not set.
    """
    cls = PARAM_CLASSES[name]
    table = dict(table or {})
    if name in ("cf", "cf3"):
        for key in ("k_theta", "k_b"):
            if key not in table and observer and key in observer:
                table[key] = observer[key]
    known = {f.name: f.default for f in fields(cls)}
    unknown = sorted(set(table) - set(known))
    if unknown:
        raise ConfigError(f"{source}: unknown key(s) {', '.join(unknown)} in [{name}]; "
                          f"known keys: {', '.join(known)}")
    values = {k: _convert(source, name, k, v, known[k]) for k, v in table.items()}
    p = cls(**values)
    if name == "cf" and not p.w_a < p.w_cf:
        raise ConfigError(f"{source}: [cf] needs w_a < w_cf (eq. 31), got w_a = {p.w_a}, "
                          f"w_cf = {p.w_cf}")
    return p


#: filter corner frequencies (rad/s) of the parameter dataclasses, checked against the log's rate
CORNER_FREQUENCIES = ("w_cf", "w_a", "w")


def check_below_nyquist(name: str, p, fs: float) -> None:
    """ConfigError when a corner frequency (rad/s) of ``p`` is at or above the Nyquist frequency.

    Needs the log's sample rate ``fs`` (Hz), so it runs when a pipeline starts, not when the
    params file is read (which happens before any log is known). Nyquist = pi fs rad/s.
    """
    nyq = math.pi * fs
    for key in CORNER_FREQUENCIES:
        w = getattr(p, key, None)
        if w is not None and w >= nyq:
            raise ConfigError(f"{name}: [{name}].{key} = {w:g} rad/s is at or above the Nyquist "
                              f"frequency {nyq:.4g} rad/s (pi x {fs:g} Hz) of the log; lower "
                              f"[{name}].{key} (default {getattr(type(p)(), key):g} rad/s)")


def observer_params_of(p) -> ObserverParams:
    """The observer gains a pipeline uses (cf/cf3 fall back to the paper's defaults)."""
    if isinstance(p, ObserverParams):
        return p
    d = ObserverParams()
    return ObserverParams(k_theta=d.k_theta if p.k_theta is None else p.k_theta,
                          k_b=d.k_b if p.k_b is None else p.k_b)


def resolve(name: str, params: dict | None, cls=None):
    """A pipeline's ``params`` argument (None, its table as dict, or a dataclass) -> dataclass."""
    cls = cls or PARAM_CLASSES[name]
    if params is None:
        return cls()
    if isinstance(params, cls):
        return params
    if isinstance(params, dict):
        return params_from_dict(name, params)
    raise ConfigError(f"parameters of {name}: expected a dict or {cls.__name__}, got "
                      f"{type(params).__name__}")


def to_jsonable(p) -> dict:
    """Parameters as a plain dict (tuples -> lists) for run.json / metrics.json."""
    return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(p).items()}


def load_params(path: str | Path | None) -> dict[str, dict]:
    """Read a params TOML file into {pipeline: table}; validates the tables of this module.

    Returns the raw tables (inheritance of the observer gains is applied for cf/cf3) so that
    the runner can hand each pipeline its own table.
    """
    if path is None:
        return {}
    return check_params(read_toml(path, "params", "--params"), str(Path(path)))


def check_params(data: dict, source: str = "<params>") -> dict[str, dict]:
    """Validate a {pipeline: table} mapping; returns it with cf/cf3 observer gains inherited."""
    from tcpest.estimate.pipelines import PIPELINES
    out = {}
    for name, table in data.items():
        if name not in PIPELINES:
            raise ConfigError(f"{source}: unknown table [{name}]; tables are pipeline names: "
                              f"{', '.join(PIPELINES)}")
        if not isinstance(table, dict):
            raise ConfigError(f"{source}: [{name}] must be a table of parameters")
        out[name] = dict(table)
    for name in PARAM_CLASSES:
        if name in ("cf", "cf3") and "observer" in out:
            for key in ("k_theta", "k_b"):
                if key in out["observer"]:
                    out.setdefault(name, {}).setdefault(key, out["observer"][key])
        if name in out:
            params_from_dict(name, out[name], source)
    return out
