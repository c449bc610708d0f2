"""Parameters of the estimator pipelines: the params file, read, inherited and validated in one
place (:func:`load_params` -> :class:`Params`).

The params file (``tcpest run --params FILE``, docs/estimators.md#params-file) has one table
per pipeline with parameters, named after it, e.g.::

    [observer]
    k_theta = -5e-3          # scalar, or one value per segment: [-5e-3, -5e-3, -4e-3, -3e-3]
    k_b = 1e-4               # 1/s, scalar or per segment

    [cf3]
    w = 0.2                  # rad/s

Inheritance (resolved here, once, as the pipelines declare it, ``Pipeline.inherits``): ``cf``
and ``cf3`` run the observer of eq. (27) internally and use the ``[observer]`` gains unless
their own table sets ``k_theta`` / ``k_b``; ``[ekf_rts]`` smooths ``ekf`` and starts from the
``[ekf]`` table, its own keys overriding. Every table is checked when the file is read (unknown
tables and keys, types, finiteness, bounds, choices); what needs the log (the sample rate:
filter corners below Nyquist, observer stability) is checked when a pipeline starts, and the
message names the params file (``source``). The parameter dataclasses live beside their
pipelines (``Pipeline.params``) and are imported here for the params file's users.
"""
from __future__ import annotations

from pathlib import Path

from tcpest.errors import ConfigError
from tcpest.estimate.complementary import Cf3Params, CfParams  # noqa: F401 (the tables' classes)
from tcpest.estimate.ekf_params import EkfParams  # noqa: F401
from tcpest.estimate.inclination import AccelLpParams  # noqa: F401
from tcpest.estimate.observer import ObserverParams  # noqa: F401
from tcpest.estimate.pipelines import PIPELINES
from tcpest.estimate.result import read_params
from tcpest.tomlfile import read_toml


class Params:
    """Every pipeline's parameters, resolved (inherited and validated) from one params file:
    ``params.of(name)`` or ``params.<name>`` (None for a pipeline without parameters)."""

    def __init__(self, tables: dict | None = None, source: str | None = None):
        tables = tables or {}
        #: pipeline -> its parameter dataclass, in registry order (absent: the defaults)
        self.by_pipeline = {p.name: tables.get(p.name) or p.params()
                            for p in PIPELINES.values() if p.params}
        self.source = source  # the params file (None: defaults)

    def of(self, pipeline: str):
        """The parameters pipeline ``pipeline`` receives (None for one without parameters)."""
        return self.by_pipeline.get(pipeline)

    def __getattr__(self, name):
        try:
            return self.__dict__["by_pipeline"][name]
        except KeyError:
            raise AttributeError(name) from None


def params_from_tables(data: dict | None, source: str = "<params>") -> Params:
    """:class:`Params` from parsed tables {pipeline: table}: inherited and validated once."""
    data = dict(data or {})
    for name, table in data.items():
        if name in PIPELINES and PIPELINES[name].params is None:
            raise ConfigError(f"{source}: pipeline {name} has no parameters; remove the [{name}] "
                              "table")
        if name not in PIPELINES:
            raise ConfigError(f"{source}: unknown table [{name}]; tables are pipeline names: "
                              f"{', '.join(n for n, p in PIPELINES.items() if p.params)}")
        if not isinstance(table, dict):
            raise ConfigError(f"{source}: [{name}] must be a table of parameters")
    tables = {}
    for p in PIPELINES.values():
        if p.params is None:
            continue
        own = dict(data.get(p.name) or {})
        if p.inherits is not None:
            keys = p.inherit_keys
            own = {**{k: v for k, v in (data.get(p.inherits.name) or {}).items()
                      if keys is None or k in keys}, **own}
        tables[p.name] = read_params(p.params, own, p.name, source)
    return Params(tables, source=source if data else None)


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

