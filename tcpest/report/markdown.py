"""Render a :class:`~tcpest.report.document.Document` as Markdown with PNG files beside it."""
from __future__ import annotations

from tcpest.report.document import Document, Figure, Table, Verdict

BAND_MARK = {"green": "🟢", "orange": "🟠", "red": "🔴"}


def _cell(val: str, cls: str) -> str:
    val = str(val).replace("|", "\\|")
    marks = [BAND_MARK[c] for c in cls.split() if c in BAND_MARK]
    if "best" in cls.split():
        val = f"**{val}**"
    return f"{val} {marks[0]}" if marks else val


def _table(t: Table) -> str:
    lines = ["| " + " | ".join(c.replace("|", "\\|") for c in t.columns) + " |",
             "|" + "|".join("---" for _ in t.columns) + "|"]
    for r, row in enumerate(t.rows):
        cls = t.classes[r] if t.classes and r < len(t.classes) else [""] * len(row)
        lines.append("| " + " | ".join(_cell(v, (cls[c] if c < len(cls) else "") or "")
                                       for c, v in enumerate(row)) + " |")
    if t.caption:
        lines += ["", f"*{t.caption}*"]
    return "\n".join(lines)


def figure_path(f: Figure, folder: str = "figures") -> str:
    """Relative path of a figure's PNG file beside report.md."""
    return f"{folder}/{f.id}.png"


def render_markdown(doc: Document, folder: str = "figures") -> str:
    """The report as Markdown; figures referenced as ``folder/<id>.png``."""
    out = [f"# {doc.title}", ""]
    if doc.subtitle:
        out += [doc.subtitle, ""]
    for s in doc.sections:
        out += [("## " if s.level == 2 else "### ") + s.title, f'<a id="{s.id}"></a>', ""]
        for b in s.blocks:
            if isinstance(b, Table):
                out += [_table(b), ""]
            elif isinstance(b, Figure):
                out += [f"**{b.title}**", "", f"![{b.title}]({figure_path(b, folder)})", ""]
                if b.caption:
                    out += [f"*{b.caption}*", ""]
            elif isinstance(b, Verdict):  # the band in words (the HTML colours it)
                band = f" ({b.band})" if b.band in BAND_MARK else ""
                out += [f"**Verdict{band}:** {b.text}", ""]
            elif isinstance(b, str) and b.startswith("!"):
                out += [f"> **Note:** {b[1:]}", ""]
            else:
                out += [str(b), ""]
    return "\n".join(out).rstrip() + "\n"
