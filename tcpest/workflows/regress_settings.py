"""The settings of a regress baseline: what its metrics depend on besides the logs.

A baseline records the options it was made with (:data:`RULES`); they are the defaults of a
check. An option given explicitly that differs from the baseline's is one of two kinds:

- a **change to validate** (``VALIDATED``: boom file, params file, kinematics, sensor check,
  clock offset and search range of a reference, slewing compensation): the check runs with it, like a code change,
  and the header and JSON state the baseline's and the given value (files: path and SHA-256);
- a change of **what the statistics mean** (``STATISTICS``: warm-up, pipelines, time window,
  stated units, whether a reference is used): an error naming both (exit 2), since such
  metrics are not comparable; ``--update-baseline`` replaces them instead.

A baseline written before a setting was recorded does not state it: the option given, else
its default, applies, and a note says so.
"""
from __future__ import annotations

import hashlib
from dataclasses import asdict, dataclass, field
from importlib import resources
from pathlib import Path

from tcpest.boom import DEFAULT_BOOM_NAME, KINEMATICS
from tcpest.errors import UsageError
from tcpest.estimate.pipelines import DEFAULT_PIPELINES
from tcpest.evaluate.align import MAX_OFFSET
from tcpest.evaluate.reference import check_max_offset, parse_time_offset
from tcpest.hashing import sha256_of
from tcpest.io.checks import ACCEL_UNITS, GYRO_UNITS
from tcpest.estimate.slew import MODES as SLEW_MODES
from tcpest.io.reader import SENSOR_CHECK

DEFAULT_WARMUP = 20.0
VALIDATED = "validated"  # a change to validate: allowed when given, stated in header and JSON
STATISTICS = "statistics"  # changes what the statistics mean: exit 2 (--update-baseline: replaced)


@dataclass(frozen=True)
class Settings:
    """What a baseline's metrics depend on besides the logs (the baseline's ``"settings"``)."""

    warmup: float  # s
    pipelines: tuple[str, ...]
    boom: str | None  # boom file as given (None: the shipped default boom)
    boom_sha256: str | None
    params: str | None  # params file (None: the defaults)
    params_sha256: str | None
    read: dict = field(default_factory=dict)  # stated units and time window (accel_units, ...)
    kinematics: str | None = None  # "rigid"/"elastic" (None: the boom file's)
    sensor_check: str = "error"
    reference: str | None = None  # None: none; "": <log stem>.ref.csv beside each log; a path
    time_offset: str | float = "auto"  # s, or "auto"
    max_offset: float = MAX_OFFSET  # s
    slew: str = "auto"  # slewing compensation (docs/slewing.md)

    def as_json(self) -> dict:
        d = asdict(self)
        d["pipelines"] = list(self.pipelines)
        return d


@dataclass(frozen=True)
class SettingRule:
    """One setting: where the baseline keeps it (``read.*``: in its ``"read"`` table), its
    option, its default and what a given value that differs from the baseline's does."""

    key: str
    option: str
    default: object
    effect: str  # VALIDATED or STATISTICS
    presence_only: bool = False  # only given vs not given changes the statistics (--reference)

    @property
    def name(self) -> str:
        return self.key.rsplit(".", 1)[-1]

    def effect_of(self, base, given) -> str:
        if self.presence_only and (base is None) != (given is None):
            return STATISTICS
        return self.effect


#: every setting a baseline records, in the order the header and notes name them
RULES: tuple[SettingRule, ...] = (
    SettingRule("warmup", "--warmup", DEFAULT_WARMUP, STATISTICS),
    SettingRule("pipelines", "--pipelines", list(DEFAULT_PIPELINES), STATISTICS),
    SettingRule("read.start", "--start", None, STATISTICS),
    SettingRule("read.end", "--end", None, STATISTICS),
    SettingRule("read.accel_units", "--accel-units", None, STATISTICS),
    SettingRule("read.gyro_units", "--gyro-units", None, STATISTICS),
    SettingRule("reference", "--reference", None, VALIDATED, presence_only=True),
    SettingRule("boom", "--boom", None, VALIDATED),  # a file: compared by SHA-256
    SettingRule("params", "--params", None, VALIDATED),  # a file: compared by SHA-256
    SettingRule("kinematics", "--kinematics", None, VALIDATED),
    SettingRule("sensor_check", "--sensor-check", "error", VALIDATED),
    SettingRule("time_offset", "--time-offset", "auto", VALIDATED),
    SettingRule("max_offset", "--max-offset", MAX_OFFSET, VALIDATED),
    SettingRule("slew", "--slew", "auto", VALIDATED),
)
FILE_SETTINGS = ("boom", "params")
READ_SETTINGS = ("accel_units", "gyro_units", "start", "end")  # the baseline's "read" table
_CHOICES = {"kinematics": KINEMATICS, "sensor_check": SENSOR_CHECK, "slew": SLEW_MODES,
            "accel_units": tuple(ACCEL_UNITS), "gyro_units": tuple(GYRO_UNITS)}


def default_boom_sha256() -> str:
    """SHA-256 of the shipped default boom file (a baseline made with it records this)."""
    data = resources.files("tcpest.data").joinpath(DEFAULT_BOOM_NAME).read_bytes()
    return hashlib.sha256(data).hexdigest()


def baseline_settings(doc: dict) -> dict:
    """The settings a baseline records; a baseline written before settings were kept records
    only its warm-up and pipelines ({} for none)."""
    s = doc.get("settings")
    if isinstance(s, dict):
        return s
    return {k: doc[k] for k in ("warmup", "pipelines") if k in doc}


def normalize(name: str, v):
    """A setting's value in the form it is compared and recorded in (None: not set)."""
    if v is None:
        return None
    if name in ("warmup", "max_offset"):
        return float(check_max_offset(v)) if name == "max_offset" else float(v)
    if name == "pipelines":
        if isinstance(v, str) or not all(isinstance(p, str) for p in v):
            raise ValueError("not a list of pipeline names")
        return list(v)
    if name == "time_offset":
        t = parse_time_offset(v)
        return "auto" if t is None else t
    if name in ("start", "end"):
        return v if isinstance(v, str) and v.strip().startswith("+") else float(v)
    if not isinstance(v, str):
        raise ValueError("not a string")
    if name in _CHOICES and v not in _CHOICES[name]:
        raise ValueError(f"not one of {', '.join(_CHOICES[name])}")
    return v


def describe(name: str, v, sha256: str | None = None) -> str:
    """A setting's value as the header and the messages print it."""
    if name in FILE_SETTINGS:
        what = v if v is not None else {"boom": f"the shipped default boom {DEFAULT_BOOM_NAME}",
                                        "params": "the default parameters"}[name]
        return what + (f", sha256 {sha256}" if sha256 else "")
    if v is None:
        return {"start": "from the first sample", "end": "to the last sample",
                "accel_units": "not stated", "gyro_units": "not stated",
                "reference": "no reference instrument", "kinematics": "the boom file's"}.get(name, "not set")
    if name == "reference" and v == "":
        return "<log stem>.ref.csv beside each log"
    if name == "pipelines":
        return ",".join(v)
    if isinstance(v, float):
        return f"{v:g} s"
    return str(v)


@dataclass(frozen=True)
class Resolved:
    """The settings of a check, the options that differ from the baseline's and the notes."""

    settings: Settings
    changes: list  # JSON rows: setting, option, effect, baseline, current
    notes: list  # e.g. the settings an older baseline does not record


def _recorded(base: dict, key: str) -> tuple[bool, object]:
    if key.startswith("read."):
        read = base.get("read")
        return isinstance(read, dict), (read or {}).get(key[5:]) if isinstance(read, dict) else None
    return key in base, base.get(key)


def _differs(bpath, rule: SettingRule, given, base) -> UsageError:
    o, name = rule.option, rule.name
    theirs = (f"the baseline's {describe(name, base)}" if base is not None else
              f"the baseline, made without {o} ({describe(name, None)})")
    return UsageError(f"{bpath}: {o} {describe(name, given)} differs from {theirs}; it changes "
                      "what the statistics mean, so a check uses the settings the baseline was "
                      f"made with: drop {o} (or pass the baseline's value), or write a new "
                      "baseline file with --update-baseline")


def _bad_setting(bpath, key: str, v, why) -> UsageError:
    return UsageError(f"{bpath}: setting {key} = {v!r} is unusable ({why}); regenerate the "
                      "baseline with --update-baseline")


def _resolve_value(bpath, rule: SettingRule, base: dict | None, given, update: bool,
                   changes: list, unrecorded: list):
    """The value of one setting: the given one, else the baseline's, else the default."""
    if base is None:
        return rule.default if given is None else given
    known, b = _recorded(base, rule.key)
    if not known:
        unrecorded.append((rule, given is not None))
        return rule.default if given is None else given
    try:
        b = normalize(rule.name, b)
    except (TypeError, ValueError, UsageError) as exc:
        raise _bad_setting(bpath, rule.key, b, exc) from None
    if given is None or given == b:
        return b
    effect = rule.effect_of(b, given)
    if effect == STATISTICS and not update:
        raise _differs(bpath, rule, given, b)
    changes.append({"setting": rule.name, "option": rule.option, "effect": effect,
                    "baseline": b, "current": given})
    return given


def _resolve_file(bpath, rule: SettingRule, base: dict | None, given, changes: list,
                  unrecorded: list):
    """(path, sha256) of the boom or params file of a check; a given file with other bytes than
    the baseline's is a change to validate, the baseline's own file is found by its path."""
    name = rule.name
    default_sha = default_boom_sha256() if name == "boom" else None
    g = (None, default_sha) if given is None else (str(given), sha256_of(given))
    if base is None:
        return g
    if f"{name}_sha256" not in base:
        unrecorded.append((rule, given is not None))
        return g
    b = (base.get(name), base.get(f"{name}_sha256"))
    if given is None:
        if b[1] == default_sha:
            return None, default_sha
        if b[0] and Path(b[0]).is_file() and sha256_of(b[0]) == b[1]:
            return b  # the baseline's own file, unchanged
        now = sha256_of(b[0]) if b[0] else None
        state = "is not there now" if now is None else f"has changed since (sha256 now {now})"
        raise UsageError(f"{bpath}: the baseline was made with {rule.option} {b[0]} (sha256 "
                         f"{b[1][:12]}...), which {state}; pass that file with {rule.option} (a "
                         "changed file is then checked against the baseline)")
    if g[1] != b[1]:
        changes.append({"setting": name, "option": rule.option, "effect": VALIDATED,
                        "baseline": {"path": b[0], "sha256": b[1]},
                        "current": {"path": g[0], "sha256": g[1]}})
    return g


def resolve_settings(bpath, base: dict | None, given: dict, *, update: bool = False) -> Resolved:
    """The settings of a check against the baseline settings ``base`` (None: no baseline yet).

    ``given``: the options given, by setting name (``warmup``, ``pipelines``, ``boom``,
    ``params``, ``start``, ``end``, ``accel_units``, ``gyro_units``, ``reference``,
    ``kinematics``, ``sensor_check``, ``time_offset``, ``max_offset``, ``slew``; None or absent: not
    given). A given value that changes what the statistics mean and differs from the
    baseline's is a UsageError naming both (not with ``update``).
    """
    values, files, changes, unrecorded = {}, {}, [], []
    for rule in RULES:
        g = given.get(rule.name)
        if rule.name in FILE_SETTINGS:
            files[rule.name] = _resolve_file(bpath, rule, base, g, changes, unrecorded)
            continue
        try:
            g = normalize(rule.name, g)
        except (TypeError, ValueError) as exc:
            raise UsageError(f"{rule.option} {g!r}: {exc}") from None
        values[rule.name] = _resolve_value(bpath, rule, base, g, update, changes, unrecorded)
    read = {k: values.pop(k) for k in READ_SETTINGS}
    settings = Settings(
        warmup=values.pop("warmup"), pipelines=tuple(values.pop("pipelines")),
        boom=files["boom"][0], boom_sha256=files["boom"][1], params=files["params"][0],
        params_sha256=files["params"][1], read={k: v for k, v in read.items() if v is not None},
        **values)
    notes = [_unrecorded_note(bpath, unrecorded, settings)] if unrecorded else []
    return Resolved(settings, changes, notes)


def _value(d: dict, name: str):
    """A setting's value in recorded settings ``d`` (units and window: in its ``read`` table)."""
    return (d.get("read") or {}).get(name) if name in READ_SETTINGS else d.get(name)


def _unrecorded_note(bpath, missing, settings: Settings) -> str:
    d = settings.as_json()
    used = ", ".join(f"{r.option} {describe(r.name, _value(d, r.name), d.get(r.name + '_sha256'))} "
                     f"({'given' if given else 'default'})" for r, given in missing)
    return (f"{bpath} records no {', '.join(r.option for r, _ in missing)} setting (written by an "
            f"older tcpest), so they are not compared; used: {used}")


#: the recorded settings two sets of entries of one baseline must share
MIXED = tuple(dict.fromkeys("read" if r.name in READ_SETTINGS else
                            f"{r.key}_sha256" if r.key in FILE_SETTINGS else r.key for r in RULES))


def check_no_mixing(bpath, baseline: dict | None, settings: Settings, keys) -> None:
    """--update-baseline may not leave entries made with other settings beside the new ones."""
    if not baseline:
        return
    old = baseline_settings(baseline)
    kept = [k for k in baseline["logs"] if k not in keys]
    if not kept:
        return
    mine = settings.as_json()
    for name in MIXED:
        if name not in old:
            continue
        try:
            was = old[name] if name == "read" or name.endswith("_sha256") else \
                normalize(name, old[name])
        except (TypeError, ValueError, UsageError):
            was = old[name]
        if was != mine[name]:
            raise UsageError(f"{bpath}: --update-baseline would mix settings: the entries of "
                             f"{', '.join(kept[:3])}{' ...' if len(kept) > 3 else ''} were made "
                             f"with {name} = {old[name]}, these with {mine[name]}; re-run those "
                             "logs too, or write a new baseline file")


def format_header(summary: dict) -> str:
    """The lines printed before the tables: the baseline and the settings of the check, every
    setting that differs from the baseline's (both values; files with path and SHA-256), and
    the notes."""
    n = len(summary["logs"])
    made = summary.get("baseline_settings") is not None
    lines = [f"regress: {n} log{'s' if n != 1 else ''} against "
             f"{summary['baseline'] if made else summary['baseline'] + ' (new baseline)'}"]
    s = summary["settings"]
    shown = []
    for rule in RULES:
        name = rule.name
        v = _value(s, name)
        if name in ("warmup", "pipelines", "boom", "params") or v != rule.default:
            shown.append(f"{rule.option} {describe(name, v)}")
    lines.append("settings: " + "; ".join(shown))
    for c in summary.get("changes", []):
        head = ("checked like a code change" if c["effect"] == VALIDATED else
                "changes what the statistics mean")
        if summary.get("updated_baseline"):
            head += "; the new baseline takes it"
        lines.append(f"{c['option']} differs from the baseline's ({head}):")
        for side, label in (("baseline", "baseline"), ("current", "now")):
            v = c[side]
            text = (describe(c["setting"], v["path"], v["sha256"]) if c["setting"] in FILE_SETTINGS
                    else describe(c["setting"], v))
            lines.append(f"  {label + ':':9s} {text}")
    lines += [f"note: {x}" for x in summary.get("notes", [])]
    return "\n".join(lines) + "\n"
