"""Parameters of the estimator pipelines: dataclasses with the paper's defaults, and the params
file, read, inherited and validated in one place (:func:`load_params` -> :class:`Params`).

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

    [ekf]                    # the EKF tables: see tcpest.estimate.ekf (same keys for all three)

Inheritance (resolved here, once): ``cf`` and ``cf3`` run the observer of eq. (27) internally and
use the ``[observer]`` gains unless their own table sets ``k_theta`` / ``k_b``; ``[ekf_rts]``
smooths ``ekf`` and starts from the ``[ekf]`` table, its own keys overriding. Every table is
checked when the file is read (unknown tables and keys, types, finiteness, bounds, choices);
what needs the log (the sample rate: filter corners below Nyquist, observer stability) is
checked when a pipeline starts, and the message names the params file (``source``).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import ClassVar

from tcpest.errors import ConfigError
from tcpest.estimate.ekf_params import EKF_TUNE_DEFAULTS, EkfParams, ekf_params
from tcpest.tomlfile import read_table, read_toml, setting

Gain = float | tuple[float, ...]
#: how filters and observers start (docs/estimators.md#gaps-and-start-up): "fit" (batch: the
#: observers' gyro bias fitted over the first seconds, theta and the filters from the first
#: seconds), "robust" (the same with the gyro bias started at 0) or "first" (in the steady state
#: of the first sample, as the causal stream.py)
START_RULES = ("fit", "robust", "first")
#: the start rules of accel_lp, which has no gyro to fit a bias to
FILTER_START_RULES = ("robust", "first")


@dataclass(frozen=True)
class AccelLpParams:
    """Low-pass of the paper's "realistic inclination sensor" (section 4.1), on f_xi and f_zeta."""

    cutoff_hz: float = setting(5.0, unit="Hz", gt=0, tune=(0.2, 40.0))  # -3 dB, below fs/2
    order: int = setting(2, kind=int, ge=1, le=8)  # filter order
    kind: str = setting("butter", kind=str, choices=("butter", "bessel"))  # Butterworth / Bessel
    start: str = setting("robust", kind=str, choices=FILTER_START_RULES)  # see START_RULES
    source: str | None = field(default=None, compare=False)  # params file it came from


@dataclass(frozen=True)
class ObserverParams:
    """Gains of the discrete Luenberger observer, eq. (27); scalar or one per segment."""

    # 1, feedback of (theta_hat - theta_a); k_b in 1/s as printed in the paper
    k_theta: Gain = setting(-5e-3, shape="either", tune=(-0.5, -1e-4))
    k_b: Gain = setting(1e-4, shape="either", unit="1/s", tune=(1e-7, 0.05))
    start: str = setting("fit", kind=str, choices=START_RULES)  # see START_RULES
    source: str | None = field(default=None, compare=False)

    #: tuned gains must leave the error dynamics (eq. 29) stable with margin: every mode decays
    #: with a time constant of at most this many seconds (``tcpest tune``; the run accepts any
    #: stable gains)
    TUNE_MAX_TIME_CONSTANT: ClassVar[float] = 600.0

    def gains(self, n_segments: int) -> list[tuple[float, float]]:
        """(k_theta, k_b) for each of n_segments segments."""
        out = []
        for name in ("k_theta", "k_b"):
            v = getattr(self, name)
            if isinstance(v, tuple):
                if len(v) != n_segments:
                    where = f"{self.source}: " if self.source else ""
                    raise ConfigError(f"{where}[observer].{name} has {len(v)} values but the log has "
                                      f"{n_segments} segments; give one value or one per segment")
                out.append(list(v))
            else:
                out.append([v] * n_segments)
        return list(zip(*out))


@dataclass(frozen=True)
class CfParams:
    """Complementary filter of eq. (30)-(33) (the paper's values)."""

    w_cf: float = setting(0.5, unit="rad/s", gt=0, tune=(0.01, 10.0))  # cut-off of G_CF (30)
    w_a: float = setting(0.2, unit="rad/s", gt=0, tune=(0.005, 5.0))  # G_HP,a (31), w_a < w_cf
    theta_source: str = setting("observer", kind=str, choices=("observer", "tcp_gyro"))  # eq. (32)
    k_theta: Gain | None = setting(None, shape="either", tune=(-0.5, -1e-4))  # None: [observer]
    k_b: Gain | None = setting(None, shape="either", unit="1/s", tune=(1e-7, 0.05))
    start: str = setting("fit", kind=str, choices=START_RULES)  # see START_RULES
    source: str | None = field(default=None, compare=False)

    def __post_init__(self):
        if not self.w_a < self.w_cf:
            where = f"{self.source}: " if self.source else ""
            raise ConfigError(f"{where}[cf] needs w_a < w_cf (eq. 31), got w_a = {self.w_a}, "
                              f"w_cf = {self.w_cf}")


@dataclass(frozen=True)
class Cf3Params:
    """Exactly complementary third-order filter (beyond the paper), see complementary.py."""

    w: float = setting(0.2, unit="rad/s", gt=0, tune=(0.01, 5.0))  # triple pole of both paths
    theta_source: str = setting("observer", kind=str, choices=("observer", "tcp_gyro"))
    k_theta: Gain | None = setting(None, shape="either", tune=(-0.5, -1e-4))
    k_b: Gain | None = setting(None, shape="either", unit="1/s", tune=(1e-7, 0.05))
    start: str = setting("fit", kind=str, choices=START_RULES)  # see START_RULES
    source: str | None = field(default=None, compare=False)


#: pipeline name -> its parameter dataclass (the EKF tables share EkfParams)
PARAM_CLASSES = {"accel_lp": AccelLpParams, "observer": ObserverParams, "cf": CfParams,
                 "cf3": Cf3Params, "ekf_attitude": EkfParams, "ekf": EkfParams,
                 "ekf_rts": EkfParams}
#: pipelines without parameters (a table for them is an error that says so)
NO_PARAMS = ("accel",)
#: what ``tcpest tune`` fits when no parameter is named (bounds: ``tune=`` of each field; the
#: cross-field checks stay in the dataclasses and the pipelines' own start checks)
TUNE_DEFAULTS = {"accel_lp": ("cutoff_hz",), "observer": ("k_theta", "k_b"),
                 "cf": ("w_cf", "w_a"), "cf3": ("w",), **EKF_TUNE_DEFAULTS}
_OBSERVER_KEYS = ("k_theta", "k_b")


@dataclass(frozen=True)
class Params:
    """Every pipeline's parameters, resolved (inherited and validated) from one params file."""

    accel_lp: AccelLpParams = field(default_factory=AccelLpParams)
    observer: ObserverParams = field(default_factory=ObserverParams)
    cf: CfParams = field(default_factory=CfParams)
    cf3: Cf3Params = field(default_factory=Cf3Params)
    ekf_attitude: EkfParams = field(default_factory=EkfParams)
    ekf: EkfParams = field(default_factory=EkfParams)
    ekf_rts: EkfParams = field(default_factory=EkfParams)
    source: str | None = None  # the params file (None: defaults)

    def of(self, pipeline: str):
        """The parameters pipeline ``pipeline`` receives (None for one without parameters)."""
        return getattr(self, pipeline, None) if pipeline in PARAM_CLASSES else None


def _read(name: str, table: dict | None, source: str):
    if name.startswith("ekf"):
        return ekf_params(table, where=name, source=source)
    return read_table(PARAM_CLASSES[name], table, source=source, table=name,
                      extra={"source": source})


def params_from_tables(data: dict | None, source: str = "<params>") -> Params:
    """:class:`Params` from parsed tables {pipeline: table}: inherited and validated once."""
    data = dict(data or {})
    for name, table in data.items():
        if name in NO_PARAMS:
            raise ConfigError(f"{source}: pipeline {name} has no parameters; remove the [{name}] "
                              "table")
        if name not in PARAM_CLASSES:
            raise ConfigError(f"{source}: unknown table [{name}]; tables are pipeline names: "
                              f"{', '.join(PARAM_CLASSES)}")
        if not isinstance(table, dict):
            raise ConfigError(f"{source}: [{name}] must be a table of parameters")
    tables = {name: dict(data.get(name) or {}) for name in PARAM_CLASSES}
    for name in ("cf", "cf3"):
        for key in _OBSERVER_KEYS:
            if key in tables["observer"]:
                tables[name].setdefault(key, tables["observer"][key])
    tables["ekf_rts"] = {**tables["ekf"], **tables["ekf_rts"]}
    return Params(**{name: _read(name, tables[name], source) for name in PARAM_CLASSES},
                  source=source if data else None)


def load_params(path: str | Path | None) -> Params:
    """Read and resolve a params TOML file (None -> the paper's defaults)."""
    if path is None:
        return Params()
    return params_from_tables(read_toml(path, "params", "--params"), str(Path(path)))


def as_params(params) -> Params:
    """``params`` as :class:`Params`: None -> defaults, a {pipeline: table} dict -> resolved."""
    if params is None:
        return Params()
    if isinstance(params, Params):
        return params
    if isinstance(params, dict):
        return params_from_tables(params, "parameters")
    raise ConfigError(f"parameters: expected a params table or Params, got {type(params).__name__}")


def observer_params_of(p) -> ObserverParams:
    """The observer gains a pipeline uses (cf/cf3 fall back to the paper's defaults)."""
    if isinstance(p, ObserverParams):
        return p
    d = ObserverParams()
    return ObserverParams(k_theta=d.k_theta if p.k_theta is None else p.k_theta,
                          k_b=d.k_b if p.k_b is None else p.k_b, source=p.source)


def resolve(name: str, params, cls=None):
    """A pipeline's ``params`` argument (None, its table as dict, or a dataclass) -> dataclass."""
    cls = cls or PARAM_CLASSES[name]
    if params is None:
        return cls()
    if isinstance(params, cls):
        return params
    if isinstance(params, dict):
        return _read(name, params, "<params>")
    raise ConfigError(f"parameters of {name}: expected a dict or {cls.__name__}, got "
                      f"{type(params).__name__}")


def to_jsonable(p) -> dict:
    """Parameters as a plain dict (tuples -> lists) for run.json / metrics.json."""
    return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(p).items()
            if k != "source"}


def params_from_dict(name: str, table: dict | None, source: str = "<params>",
                     observer: dict | None = None):
    """Validated parameter dataclass of pipeline ``name`` from its table (``observer``: the
    ``[observer]`` table cf/cf3 inherit gains from)."""
    tables = {name: dict(table or {})}
    if observer is not None and name != "observer":
        tables["observer"] = observer
    return params_from_tables(tables, source).of(name)
