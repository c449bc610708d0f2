"""Reading a rendered report page back: section ids, headings, figures, tables (html.parser)."""
from __future__ import annotations

import base64
import struct
from html.parser import HTMLParser
from pathlib import Path


class ReportParser(HTMLParser):
    """Collects section ids (in order), headings, figures with their images, table cells."""

    def __init__(self):
        super().__init__()
        self.sections, self.headings, self.figures, self.imgs = [], [], {}, []
        self.external = []
        self.tables = []  # list of rows; row = list of (text, class)
        self.figure_captions = {}  # figure id -> its <figcaption> text
        self._caption = None
        self._fig = None
        self._h = None
        self._cell = None
        self.text = []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "section":
            self.sections.append(a.get("id"))
        if tag in ("h2", "h3"):
            self._h = [tag, a.get("id"), ""]
        if tag == "figure":
            self._fig = a.get("id")
        if tag == "img":
            self.imgs.append(a.get("src", ""))
            if self._fig:
                self.figures[self._fig] = a.get("src", "")
        if tag in ("link", "script") or (tag == "img" and not a.get("src", "").startswith("data:")):
            self.external.append((tag, a))
        if tag == "table":
            self.tables.append([])
        if tag == "tr" and self.tables:
            self.tables[-1].append([])
        if tag in ("td", "th"):
            self._cell = ["", a.get("class") or ""]
        if tag == "figcaption" and self._fig:
            self._caption = self._fig
            self.figure_captions[self._fig] = ""

    def handle_endtag(self, tag):
        if tag in ("h2", "h3") and self._h:
            self.headings.append(tuple(self._h))
            self._h = None
        if tag == "figure":
            self._fig = None
        if tag == "figcaption":
            self._caption = None
        if tag in ("td", "th") and self._cell is not None:
            self.tables[-1][-1].append(tuple(self._cell))
            self._cell = None

    def handle_data(self, data):
        self.text.append(data)
        if self._h is not None:
            self._h[2] += data
        if self._cell is not None:
            self._cell[0] += data
        if self._caption is not None:
            self.figure_captions[self._caption] += data


def parse(path) -> ReportParser:
    p = ReportParser()
    p.feed(Path(path).read_text())
    return p


def png_size(data: bytes) -> tuple[int, int]:
    """(width, height) from a PNG's IHDR chunk; AssertionError if not a PNG."""
    assert data[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG"
    assert data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24])


def decode_data_uri(src: str) -> bytes:
    assert src.startswith("data:image/png;base64,"), src[:40]
    return base64.b64decode(src.split(",", 1)[1], validate=True)
