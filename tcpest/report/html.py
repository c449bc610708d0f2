"""Render a :class:`~tcpest.report.document.Document` as one self-contained HTML file.

Figures are embedded as ``data:image/png;base64`` URIs, the CSS is inline, there are no scripts
and no external references, so the file opens offline in any browser.
"""
from __future__ import annotations

import base64
from html import escape

from tcpest.report.document import Document, Figure, Table, Verdict

CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;margin:0;color:#222;background:#fafafa}
main{max-width:1080px;margin:0 auto;padding:1.2em 1.6em 4em;background:#fff}
h1{font-size:1.55em;margin:.2em 0 .1em}h2{border-bottom:2px solid #ddd;padding-bottom:.2em;margin-top:1.8em}
h3{margin-top:1.4em}.subtitle{color:#666;margin:0 0 1em}
table{border-collapse:collapse;margin:.6em 0 1em;font-size:.9em}
th,td{border:1px solid #ccc;padding:.25em .6em;text-align:left;vertical-align:top}
th{background:#f0f0f0}td.num{text-align:right;font-variant-numeric:tabular-nums}
td.green{background:#d9f2d9}td.orange{background:#ffe5bf}td.red{background:#f9cccc}
td.best,tr.best td:first-child{font-weight:bold}caption{caption-side:bottom;color:#666;font-size:.85em;text-align:left;padding-top:.3em}
figure{margin:1em 0 1.6em}figure img{max-width:100%;height:auto;border:1px solid #eee}
figcaption{color:#555;font-size:.88em;margin-top:.3em}
nav ol{display:flex;flex-wrap:wrap;gap:0 1.6em;list-style:none;padding-left:0;margin:.2em 0;font-size:.9em}
summary{cursor:pointer;color:#345;margin:.3em 0}summary h2{display:inline;border:0}
.note{background:#fff8e1;border-left:4px solid #f0b400;padding:.4em .8em}
.verdict{font-size:1.12em;font-weight:600;padding:.5em .8em;border-left:6px solid #999;background:#f4f4f4}
.verdict.green{border-color:#2e8b2e;background:#e8f6e8}.verdict.orange{border-color:#e08a00;background:#fff1dc}
.verdict.red{border-color:#c62828;background:#fbe3e3}
.sw{display:inline-block;width:.8em;height:.8em;margin-right:.4em;vertical-align:baseline;border-radius:2px}
"""


def _table(t: Table) -> str:
    out = ["<table>"]
    if t.caption:
        out.append(f"<caption>{escape(t.caption)}</caption>")
    out.append("<thead><tr>" + "".join(f"<th>{escape(c)}</th>" for c in t.columns) + "</tr></thead><tbody>")
    for r, row in enumerate(t.rows):
        cells = []
        for c, val in enumerate(row):
            cls = (t.classes[r][c] if t.classes and r < len(t.classes) and c < len(t.classes[r]) else "") or ""
            if _is_num(val):
                cls = (cls + " num").strip()
            attr = f' class="{cls}"' if cls else ""
            color = t.colors[r] if c == 0 and t.colors and r < len(t.colors) else None
            swatch = f'<span class="sw" style="background:{escape(color)}"></span>' if color else ""
            cells.append(f"<td{attr}>{swatch}{escape(str(val))}</td>")
        out.append("<tr>" + "".join(cells) + "</tr>")
    out.append("</tbody></table>")
    html = "\n".join(out)
    if t.collapsed:
        html = f"<details><summary>{escape(t.columns[0])} ({len(t.rows)} rows)</summary>{html}</details>"
    return html


def _is_num(s) -> bool:
    try:
        float(str(s).replace("★", "").strip())
        return True
    except ValueError:
        return False


def _figure(f: Figure) -> str:
    b64 = base64.b64encode(f.png).decode("ascii")
    cap = f"<figcaption>{escape(f.caption)}</figcaption>" if f.caption else ""
    return (f'<figure id="{escape(f.id)}"><h3>{escape(f.title)}</h3>'
            f'<img src="data:image/png;base64,{b64}" alt="{escape(f.title)}">{cap}</figure>')


def _block(b) -> str:
    if isinstance(b, Table):
        return _table(b)
    if isinstance(b, Figure):
        return _figure(b)
    if isinstance(b, Verdict):
        cls = f"verdict {b.band}".strip()
        return f'<p class="{escape(cls)}">{escape(b.text)}</p>'
    if isinstance(b, str) and b.startswith("!"):
        return f'<p class="note">{escape(b[1:])}</p>'
    return f"<p>{escape(str(b))}</p>"


def render_html(doc: Document) -> str:
    """The whole report as one HTML string; a folded section is one <details> element."""
    body = [f"<h1>{escape(doc.title)}</h1>"]
    if doc.subtitle:
        body.append(f'<p class="subtitle">{escape(doc.subtitle)}</p>')
    toc = [f'<li><a href="#{escape(s.id)}">{escape(s.title)}</a></li>' for s in doc.sections if s.level == 2]
    body.append("<nav><ol>" + "".join(toc) + "</ol></nav>")
    close = ""
    for s in doc.sections:
        if s.level == 2:
            body.append(close)
            head = f"<h2>{escape(s.title)}</h2>"
            body.append(f'<section id="{escape(s.id)}">'
                        + (f"<details><summary>{head}</summary>" if s.folded else head))
            close = "</details></section>" if s.folded else "</section>"
        else:
            body.append(f'<h3 id="{escape(s.id)}">{escape(s.title)}</h3>')
        body += [_block(b) for b in s.blocks]
    body.append(close)
    body = [b for b in body if b]
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<meta name=\"viewport\" content=\"width=device-width,initial-scale=1\">"
            f"<title>{escape(doc.title)}</title><style>{CSS}</style></head>\n<body><main>\n"
            + "\n".join(body) + "\n</main></body></html>\n")
