"""The format-neutral report document that html.py and markdown.py render."""
from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class Table:
    """A table; ``classes[r][c]`` is an optional CSS band class (green/orange/red/best)."""

    columns: list[str]
    rows: list[list[str]]
    classes: list[list[str]] | None = None
    caption: str = ""
    collapsed: bool = False  # HTML: folded into <details> (long, secondary tables)
    colors: list[str | None] | None = None  # per row: the colour of its pipeline (HTML swatch)


@dataclass
class Figure:
    """One PNG figure; ``id`` is its HTML id and file stem under figures/."""

    id: str
    title: str
    png: bytes
    caption: str = ""


@dataclass
class Verdict:
    """The one-line result a reader sees first; ``band`` green/orange/red colours it."""

    text: str
    band: str = ""


@dataclass
class Section:
    """A (sub)section: ``level`` 2 for the numbered parts, 3 below them."""

    id: str
    title: str
    level: int = 2
    blocks: list = field(default_factory=list)  # str (paragraph) | Table | Figure | Verdict
    folded: bool = False  # HTML: the section and its subsections folded into <details>

    def add(self, block):
        self.blocks.append(block)
        return block


@dataclass
class Document:
    title: str
    subtitle: str = ""
    sections: list[Section] = field(default_factory=list)

    def section(self, id: str, title: str, level: int = 2, folded: bool = False) -> Section:
        s = Section(id, title, level, folded=folded)
        self.sections.append(s)
        return s

    def figures(self) -> list[Figure]:
        return [b for s in self.sections for b in s.blocks if isinstance(b, Figure)]
