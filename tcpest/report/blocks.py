"""Building blocks the report pages share: numbers as text, key-value tables, figure blocks and
the pipeline colour of each table row. No matplotlib here.

:func:`fmt` is the one formatter of measured quantities (and parameters): a number with a given
count of significant digits, plain decimals between 1e-3 and 1e6, never more digits than the
quantity carries (a noise estimate of 4.055302 mm reads "4.06"). :func:`cm` writes TCP heights
and their errors in cm with two decimals (0.1 mm), the unit of every error table.
"""
from __future__ import annotations

import math

import numpy as np

from tcpest.report.document import Figure, Table
from tcpest.report.palette import pipeline_color

#: significant digits of a measured quantity unless a caller asks for more
MEASURED_DIGITS = 3


def fmt(v, digits: int = MEASURED_DIGITS) -> str:
    """``v`` as text with ``digits`` significant digits (trailing zeros dropped); "–" for None,
    NaN and inf; integers as they are, booleans as true/false, short lists item by item."""
    if v is None:
        return "–"
    if isinstance(v, (bool, np.bool_)):
        return str(bool(v)).lower()
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        v = float(v)
        if not math.isfinite(v):
            return "–"
        if v == 0:
            return "0"
        if 1e-3 <= abs(v) < 1e6:
            decimals = max(digits - 1 - math.floor(math.log10(abs(v))), 0)
            text = f"{v:.{decimals}f}"
            return text.rstrip("0").rstrip(".") if "." in text else text
        return f"{v:.{digits}g}"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(fmt(x, digits) for x in v) + "]" if len(v) <= 12 else f"[{len(v)} values]"
    return str(v)


def cm(v) -> str:
    """A height or height error in m as cm with two decimals ("–" when missing)."""
    return "–" if v is None or not math.isfinite(v) else f"{100 * v:.2f}"


def readable_rows(d, labels: dict | None = None, prefix: str = "") -> list[tuple[str, object]]:
    """(label, value) rows of a nested dict: nested keys joined with " › ", list items of dicts
    numbered (by their "segment" when they have one); ``labels`` renames top-level keys."""
    out = []
    if not isinstance(d, dict):
        return [(prefix, d)]
    for k, v in d.items():
        name = (labels or {}).get(k, str(k)) if not prefix else str(k)
        key = f"{prefix} › {name}" if prefix else name
        if isinstance(v, dict) and v:
            out += readable_rows(v, None, key)
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            for i, x in enumerate(v, 1):
                out += readable_rows({kk: vv for kk, vv in x.items() if kk != "segment"}, None,
                                     f"{key} #{x.get('segment', i)}")
        else:
            out.append((key, v))
    return out


def kv_table(pairs, title="item", digits=6, collapsed=False, caption="") -> Table:
    """A two-column table of (label, value); numbers through :func:`fmt` with ``digits``."""
    return Table([title, "value"], [[k, fmt(v, digits)] for k, v in pairs], collapsed=collapsed,
                 caption=caption)


def column_best(vals: dict, names, n: int) -> list[str | None]:
    """Per column j of ``vals`` ({name: [n values]}) the name with the smallest |value| (None
    when the column is empty)."""
    out = []
    for j in range(n):
        cand = [(abs(vals[p][j]), p) for p in names if vals[p][j] is not None]
        out.append(min(cand)[1] if cand else None)
    return out


def add_figure(doc, fid, title, png, caption=""):
    """A figure block at the end of the document's last section."""
    doc.sections[-1].add(Figure(fid, title, png, caption))


def row_colors(names) -> list[str | None]:
    """The swatch colour of each table row: the pipeline's colour (none for truth/reference)."""
    return [None if n in ("truth", "reference") else pipeline_color(n) for n in names]
