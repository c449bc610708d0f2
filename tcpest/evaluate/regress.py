"""Regression check of the pipelines' metrics against a stored baseline: the numbers (tolerances,
baseline validation, the check of each metric, the text table). The workflow that re-runs the
logs is :mod:`tcpest.workflows.regress`.

Every metric is a flat key ``"<pipeline>.<quantity>.<statistic>"`` (see
:func:`tcpest.evaluate.compare.flat_metrics`; logs without truth use ``field_metrics``). A metric
*regresses* when it is worse than the baseline by more than its tolerance
``max(abs, rel * |baseline|)``:

- error statistics (rmse, mae, max_abs, p95_abs, p99_abs, std and their dyn_ forms, rms_diff_ref):
  worse = larger;
- ``bias``: worse = larger |bias|;
- every other number (means, amplitudes, counts): any change beyond tolerance in either direction.

A metric present in the baseline but missing now regresses; a new metric is reported only. A
metric that is unavailable (null in the baseline, NaN in a run) on one side only regresses; on
both sides it is identical. Baselines and tolerances files are validated (exit-2 errors).
"""
from __future__ import annotations

import fnmatch
import json
import math

from dataclasses import dataclass
from pathlib import Path

from tcpest.hashing import sha256_of
from tcpest.errors import ConfigError, UsageError
from tcpest.tomlfile import read_table, read_toml, setting

BASELINE_FORMAT = "tcpest-regress-baseline"
LOWER_IS_BETTER = ("rmse", "mae", "max_abs", "p95_abs", "p99_abs", "std", "rms_diff_ref")


@dataclass(frozen=True)
class Tolerance:
    """Allowed worsening of a metric: max(abs, rel * |baseline|)."""

    abs: float = 1e-3  # in the metric's unit (m for heights, rad for inclinations)
    rel: float = 0.02  # fraction of |baseline|

    def allowed(self, base: float) -> float:
        return max(self.abs, self.rel * abs(base))


#: Built-in rules (glob on the metric key -> tolerance); the first match wins, user rules first.
DEFAULT_RULES: tuple[tuple[str, Tolerance], ...] = (
    ("*.theta*.*", Tolerance(abs=1e-4, rel=0.02)),  # rad (0.006 deg)
    ("*max_abs", Tolerance(abs=2e-3, rel=0.05)),  # m, single samples move more
    ("*", Tolerance(abs=1e-3, rel=0.02)),  # m
)


def direction(key: str) -> str:
    """'lower' (error statistic), 'abs' (bias) or 'both' for a metric key."""
    stat = key.rsplit(".", 1)[-1]
    base = stat[4:] if stat.startswith("dyn_") else stat
    if base in LOWER_IS_BETTER:
        return "lower"
    if base == "bias":
        return "abs"
    return "both"


def load_tolerances(path: str | Path | None) -> list[tuple[str, Tolerance]]:
    """Rules from a TOML file (user rules first, then the built-in rules or the user's default).

    Format: a table ``[tolerances]`` whose keys are globs on the metric key (or ``default``)
    and whose values are inline tables ``{abs = ..., rel = ...}``::

        [tolerances]
        "*.y_tcp.rmse" = {abs = 0.0005, rel = 0.01}
        "cf.*" = {rel = 0.05}
        default = {abs = 0.002, rel = 0.03}

    Rules are tried in file order, the first glob that matches wins; without a ``default`` the
    built-in :data:`DEFAULT_RULES` follow, with one they are replaced by it.
    """
    rules = list(DEFAULT_RULES)
    if path is None:
        return rules
    p = Path(path)
    data = read_toml(p, "tolerances")
    table = data.get("tolerances")
    if not isinstance(table, dict):
        raise ConfigError(f"{p}: missing table [tolerances] (keys: metric globs or 'default')")
    user, default = [], None
    for pat, val in table.items():
        tol = _read_tolerance(p, pat, val)
        if pat == "default":
            default = tol
        else:
            user.append((pat, tol))
    if default is not None:  # a user default replaces all built-in rules
        rules = [("*", default)]
    return user + rules


@dataclass(frozen=True)
class _Entry:
    """One ``[tolerances]`` entry as written: what it does not give allows nothing."""

    abs: float = setting(0.0, ge=0.0, doc="allowed change in the metric's unit")
    rel: float = setting(0.0, ge=0.0, doc="allowed change as a fraction of |baseline|")


def _read_tolerance(p: Path, pat: str, val) -> Tolerance:
    """One ``[tolerances]`` entry: an inline table of abs/rel, each a finite number >= 0
    (:func:`tcpest.tomlfile.read_table`)."""
    if not isinstance(val, dict):
        raise ConfigError(f"{p}: tolerance {pat!r} must be an inline table {{abs = ..., rel = ...}}, "
                          f"got {val!r}; accepted keys: abs, rel")
    if not val:
        raise ConfigError(f"{p}: tolerance {pat!r} is empty; give abs and/or rel (accepted keys: "
                          "abs, rel)")
    e = read_table(_Entry, val, source=str(p), table="tolerances", label=f"tolerance {pat!r}." + "{key}",
                   title=f"tolerance {pat!r}")
    return Tolerance(abs=e.abs, rel=e.rel)


def tolerance_for(key: str, rules) -> Tolerance:
    for pat, tol in rules:
        if fnmatch.fnmatchcase(key, pat):
            return tol
    return Tolerance()


def _unavailable(v) -> bool:
    """A metric present but without a value: null in a baseline, NaN/inf in a run."""
    return v is None or not math.isfinite(v)


def check_metric(key: str, base: float | None, cur: float | None, tol: Tolerance, *,
                 in_baseline: bool | None = None, in_current: bool | None = None) -> dict:
    """One row: baseline, current, delta, rel change, allowed, status.

    status: 'ok' (identical to round-off, or unavailable in both), 'changed' (moved within
    tolerance), 'improved', 'regression', 'new' (not in the baseline), 'missing' (not in the
    current run). ``in_baseline`` / ``in_current`` say whether the key exists at all (default:
    the value is not None); a key that exists with a null/NaN value is *unavailable* (e.g. an
    amplitude ratio without motion), and a metric that is available on one side only regresses.
    """
    in_baseline = base is not None if in_baseline is None else in_baseline
    in_current = cur is not None if in_current is None else in_current
    row = {"metric": key, "baseline": base, "current": cur, "delta": None, "rel": None,
           "allowed": None, "status": "ok"}
    if not in_baseline:
        row["status"] = "new"
        return row
    if not in_current:
        row["status"] = "missing"
        return row
    base_na, cur_na = _unavailable(base), _unavailable(cur)
    if base_na or cur_na:
        if base_na != cur_na:
            row["status"] = "regression"
            row["note"] = "unavailable in the baseline" if base_na else "unavailable now"
        return row  # unavailable on both sides: identical
    allowed = tol.allowed(base)
    delta = cur - base
    row.update(delta=delta, allowed=allowed, rel=(delta / abs(base)) if base else None)
    d = direction(key)
    worse = {"lower": delta, "abs": abs(cur) - abs(base), "both": abs(delta)}[d]
    better = {"lower": -delta, "abs": abs(base) - abs(cur), "both": 0.0}[d]
    if worse > allowed:
        row["status"] = "regression"
    elif better > allowed:
        row["status"] = "improved"
    elif abs(delta) > 1e-12 * max(1.0, abs(base)):  # below that: floating-point round-off
        row["status"] = "changed"
    return row


def compare_to_baseline(base: dict[str, float | None], cur: dict[str, float], rules) -> list[dict]:
    """Rows for every metric of the baseline and of the current run (null = unavailable)."""
    keys = list(base) + [k for k in cur if k not in base]
    return [check_metric(k, base.get(k), cur.get(k), tolerance_for(k, rules),
                         in_baseline=k in base, in_current=k in cur) for k in keys]


def sha256_file(path) -> str | None:
    """SHA-256 of a log (file or rosbag2 folder), :func:`tcpest.hashing.sha256_of`."""
    return sha256_of(path)


def _not_a_baseline(p: Path, why: str) -> UsageError:
    # never overwritten, not even by --update-baseline: it may be some other file
    return UsageError(f"{p}: not a tcpest regress baseline ({why}); remove it or choose another "
                      "--baseline file, then create it with --update-baseline")


def is_baseline(path) -> bool:
    """A regress baseline by its content (it may come from another checkout or machine)."""
    try:
        return json.loads(Path(path).read_text()).get("format") == BASELINE_FORMAT
    except (OSError, ValueError, AttributeError):
        return False


def load_baseline(path: str | Path) -> dict:
    """A baseline's JSON document; its top level checked (entries: :func:`baseline_entry_problem`)."""
    p = Path(path)
    if not p.is_file():
        raise UsageError(f"{p}: baseline not found; create it with --update-baseline")
    try:
        data = json.loads(p.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise UsageError(f"{p}: not a JSON baseline ({exc}); recreate it with --update-baseline") from None
    if not isinstance(data, dict):
        raise _not_a_baseline(p, f"the file holds {_json_type(data)}, not an object")
    if data.get("format") != BASELINE_FORMAT:
        raise _not_a_baseline(p, f'no "format": "{BASELINE_FORMAT}"')
    if not isinstance(data.get("logs"), dict):
        raise UsageError(f'{p}: "logs" must be an object of log entries; regenerate it with '
                         "--update-baseline")
    return data


def baseline_entry_problem(entry) -> str | None:
    """What is wrong with one log entry of a baseline (None: usable).

    An entry is what :func:`regress` writes: an object with a non-empty ``"metrics"`` object of
    numbers, null where a metric was unavailable (NaN), optional ``"sha256"`` (string) and
    ``"kind"`` (``truth`` or ``field``).
    """
    if not isinstance(entry, dict):
        return f"is {_json_type(entry)}, not an object"
    if "metrics" not in entry:
        return 'has no "metrics"'
    m = entry["metrics"]
    if not isinstance(m, dict):
        return f'"metrics" is {_json_type(m)}, not an object of numbers'
    if not m:
        return '"metrics" is empty'
    for k, v in m.items():
        if v is None:
            continue
        if not isinstance(v, (int, float)) or isinstance(v, bool):
            return f"metric {k!r} is {_json_type(v)} {json.dumps(v)[:40]}, not a number or null"
        if not math.isfinite(v):
            return f"metric {k!r} is {v}; a baseline holds finite numbers (null if unavailable)"
        if v < 0 and direction(k) == "lower":
            return f"metric {k!r} is {v:g}, but an error statistic is never negative"
    if "sha256" in entry and not isinstance(entry["sha256"], str):
        return f'"sha256" is {_json_type(entry["sha256"])}, not a string'
    if "kind" in entry and entry["kind"] not in ("truth", "reference", "field"):
        return f'"kind" is {json.dumps(entry["kind"])[:40]}, not "truth", "reference" or "field"'
    return None


def _json_type(v) -> str:
    if v is None:
        return "null"
    if isinstance(v, bool):
        return "a boolean"
    if isinstance(v, (int, float)):
        return "a number"
    if isinstance(v, str):
        return "a string"
    if isinstance(v, list):
        return "an array"
    if isinstance(v, dict):
        return "an object"
    return type(v).__name__


def check_entries(p: Path, logs: dict, keys) -> None:
    for key in keys:
        problem = baseline_entry_problem(logs[key])
        if problem:
            raise UsageError(f"{p}: log entry {key!r} {problem}; regenerate it with --update-baseline")


def log_key(path) -> str:
    """Baseline key of a log: its file name (so a baseline works from any checkout)."""
    return Path(path).name


def format_table(summary: dict, show_all: bool = False) -> str:
    """Text table of what moved (every metric with delta != 0, or all) and by how much."""
    lines = []
    for e in summary["logs"]:
        head = f"{e['key']}: {e['status'].upper()}"
        if e.get("error"):
            head += f" ({e['error']})"
        if e.get("warning"):
            head += f" [warning: {e['warning']}]"
        if e.get("damaged"):
            head += f" ({e['damaged']}: not compared, replaced)"
        elif e["status"] == "new":
            head += " (not in the baseline)"
        lines.append(head)
        rows = [r for r in e["rows"] if show_all or r["status"] != "ok"]
        if not rows:
            if e["rows"]:
                lines.append(f"  all {len(e['rows'])} metrics identical to the baseline")
            continue
        na = lambda r, side: r["status"] not in ("new", "missing") and r[side] is None
        rows.sort(key=lambda r: (r["status"] != "regression", -abs(r["rel"] or 0)))
        tab = [["metric", "baseline", "current", "delta", "rel", "allowed", "status"]]
        fmt = lambda v, f="{:.5g}": "–" if v is None else f.format(v)
        for r in rows:
            tab.append([r["metric"], "null" if na(r, "baseline") else fmt(r["baseline"]),
                        "nan" if na(r, "current") else fmt(r["current"]), fmt(r["delta"], "{:+.3g}"),
                        fmt(None if r["rel"] is None else 100 * r["rel"], "{:+.2f} %"),
                        fmt(r["allowed"], "{:.3g}"), r["status"]])
        w = [max(len(x) for x in col) for col in zip(*tab)]
        for i, row in enumerate(tab):
            lines.append("  " + "  ".join(x.ljust(w[j]) if j in (0, 6) else x.rjust(w[j]) for j, x in enumerate(row)))
            if i == 0:
                lines.append("  " + "  ".join("-" * x for x in w))
        n = {k: sum(r["status"] == k for r in e["rows"]) for k in ("ok", "changed", "improved", "new")}
        line = f"  {n['ok'] + n['changed']}/{len(e['rows']) - n['new']} metrics within tolerance"
        extra = [f"{n['improved']} improved"] * bool(n["improved"]) + \
            [f"{n['new']} new, not in the baseline"] * bool(n["new"])
        lines.append(line + (f" ({'; '.join(extra)})" if extra else ""))
    lines.append(_verdict(summary))
    return "\n".join(lines) + "\n"


def _verdict(summary: dict) -> str:
    """The last line: the outcome, the improvements and the changes checked (--boom, ...)."""
    verdict = {0: "all metrics within tolerance", 1: "processing error", 3: "REGRESSION"}[summary["exit_code"]]
    rows = [r for e in summary["logs"] for r in e["rows"]]
    compared = sum(r["status"] != "new" for r in rows)
    improved = sum(r["status"] == "improved" for r in rows)
    if summary["exit_code"] == 0 and not compared:
        verdict = "no metric compared (no log has a usable baseline entry)"
    elif summary["exit_code"] == 0 and any(e["status"] == "regression" for e in summary["logs"]):
        verdict = "regressions accepted into the new baseline"  # only with --update-baseline
    elif summary["exit_code"] == 0 and improved:
        verdict = f"no regression, {improved} metric{'s' if improved != 1 else ''} improved"
    checked = [c["option"] for c in summary.get("changes", []) if c.get("effect") == "validated"]
    if checked:
        verdict += f" (with the changed {', '.join(checked)})"
    if summary.get("updated_baseline"):
        verdict += f"; baseline written to {summary['baseline']}"
    return f"regress: {verdict}"
