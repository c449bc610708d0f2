"""``tcpest tune`` as text: the params file (a header of TOML comments, then the tables) and the
before/after table the command prints, from a :class:`tcpest.workflows.tune_results.TuneResult`
(read by its attributes; this module imports nothing above the report floor).
"""
from __future__ import annotations

from tcpest.estimate.pipelines import PIPELINES
from tcpest.tomlfile import toml_text

#: significant digits of the values written into the params file
DIGITS = 6


def show_value(v) -> str:
    """A parameter value as the params file's comments and the table show it."""
    if isinstance(v, (tuple, list)):
        return "[" + ", ".join(show_value(x) for x in v) + "]"
    return f"{v:.{DIGITS}g}" if isinstance(v, float) else str(v)


def params_text(result) -> str:
    """The params file: header of comments, then the tables in the order of the pipelines
    (``tomllib`` reads them back to the same values), comments beside the tuned keys."""
    tables = result.tables
    order = [n for n in PIPELINES if n in tables] + [n for n in tables if n not in PIPELINES]
    body = toml_text({n: tables[n] for n in order}, result.comments)
    return "\n".join(header_lines(result)) + "\n\n" + body


def header_lines(result) -> list[str]:
    """The header of the params file: what was fitted on which logs, and how it went."""
    agg = "the largest over" if result.aggregate == "worst" else "summed over"
    lines = [f"# tcpest tune, {result.date}, tcpest {result.version}: read with "
             "`tcpest run --params FILE`",
             f"# objective: {result.objective} of y_tcp (m) after a {result.warmup:g} s warm-up, "
             f"{agg} the training logs; seed {result.seed}; against "
             + _against(result),
             f"# start: {result.start_params or 'the default parameters'}"
             + (f" (sha256 {result.start_sha256})" if result.start_sha256 else ""),
             f"# boom: {result.boom}" + (f" (sha256 {result.boom_sha256})" if result.boom_sha256 else "")]
    for role, title in (("train", "training logs"),
                        ("validate", "validation logs (never used for fitting)")):
        if result.role(role):
            lines.append(f"# {title}:")
            for g in result.role(role):
                lines.append(f"#   {g.path}  sha256 {g.sha256}")
                if g.reference is not None or g.reference_note:
                    lines.append(f"#     against {reference_line(g)}"
                                 + (f" ({g.reference_note})" if g.reference_note else ""))
    for pt in result.pipelines:
        changes = ", ".join(f"{k} {show_value(pt.start[k])} -> {show_value(pt.tuned[k])}"
                            for k in pt.tuned)
        lines.append(f"# [{pt.pipeline}] {changes} ({pt.evaluations} evaluations, {pt.stop})")
        for g in result.logs:
            b, a = pt.before[g.index][result.objective], pt.after[g.index][result.objective]
            lines.append(f"#   {g.name} ({g.role}): {result.objective} {_m(b)} -> {_m(a)} m"
                         f"{_change(b, a)}")
        lines += [f"#   note: {m}" for m in pt.notes]
        lines += [f"#   warning: {m}" for m in pt.warnings]
    return lines


def _against(result) -> str:
    kinds = {g.against for g in result.logs}
    if kinds == {"truth"}:
        return "the truth columns"
    if kinds == {"reference"}:
        return "reference files at their sample times"
    return "reference files at their sample times where given, else the truth columns"


def reference_line(g) -> str:
    """What the objective of log ``g`` (a LogInfo) compared with: "truth columns" or the
    reference file with its alignment."""
    if g.reference is None:
        return "truth columns"
    al = g.alignment or {}
    drift = f", drift {al['drift_ppm']:.3g} ppm" if al.get("drift_ppm") else ""
    return (f"reference {g.reference} (sha256 {g.reference_sha256}), time offset "
            f"{al['time_offset_s']:.6g} s ({al['method']}){drift}")


def _m(v) -> str:
    return "-" if v is None else f"{v:.6g}"


def _change(b, a) -> str:
    if b is None or a is None or b == 0:
        return ""
    return f" ({100.0 * (a - b) / b:+.1f} %)"


def summary_table(result) -> str:
    """The before/after table printed by ``tcpest tune``: one line per pipeline and log."""
    obj = result.objective
    lines = [f"{'pipeline':12s} {'log':28s} {'role':9s} {obj + '_before_m':>16s} "
             f"{obj + '_after_m':>15s} {'change':>8s}"]
    for pt in result.pipelines:
        for g in result.logs:
            b, a = pt.before[g.index][obj], pt.after[g.index][obj]
            lines.append(f"{pt.pipeline:12s} {g.name[:28]:28s} {g.role:9s} {_m(b):>16s} "
                         f"{_m(a):>15s} {_change(b, a).strip(' ()'):>8s}")
        for role in ("train", "validate"):
            if result.role(role):
                b, a = result.total(pt, "before", role), result.total(pt, "after", role)
                what = f"{result.aggregate} ({role})"
                lines.append(f"{pt.pipeline:12s} {what:28s} {'':9s} {_m(b):>16s} {_m(a):>15s} "
                             f"{_change(b, a).strip(' ()'):>8s}")
    lines.append("")
    for pt in result.pipelines:
        for k in pt.tuned:
            unit = next((d["unit"] for d in pt.dims if d["key"] == k), "")
            lines.append(f"{pt.pipeline}.{k}: {show_value(pt.start[k])} -> "
                         f"{show_value(pt.tuned[k])}{' ' + unit if unit else ''}")
        lines.append(f"{pt.pipeline}: {pt.evaluations} of {pt.budget} evaluations ({pt.stop})")
    for g in result.logs:
        if g.reference is not None:
            lines.append(f"{g.name}: against {reference_line(g)}")
    return "\n".join(lines)
