"""Benchmark output that lands in the docs: a script collects what it prints and writes it into
its own block of ``docs/benchmarks.md`` (between ``<!-- BEGIN <script> -->`` and
``<!-- END <script> -->``), so the tables in the docs are always the ones a script measured.

    out = DocTable("bench_ekf.py")
    out.print("| a | b |")         # printed at once and kept
    out.publish()                  # rewrites the block (skipped with --no-docs)
"""
from __future__ import annotations

import os
import re
import sys
import tempfile
from pathlib import Path

DOC = Path(__file__).resolve().parent.parent / "docs" / "benchmarks.md"


class DocTable:
    def __init__(self, script: str, doc: Path = DOC):
        self.script = Path(script).name
        self.doc = Path(doc)
        self.lines: list[str] = []

    def print(self, text: str = "") -> None:
        print(text, flush=True)
        self.lines.append(str(text))

    def publish(self, argv=None) -> bool:
        """Write the collected text into the script's block of the doc (False with --no-docs)."""
        argv = sys.argv[1:] if argv is None else argv
        if "--no-docs" in argv:
            return False
        write_block(self.doc, self.script, "\n".join(self.lines).strip() + "\n")
        print(f"\n(written to {self.doc.relative_to(self.doc.parent.parent)}, block {self.script})")
        return True


def write_block(doc: Path, name: str, body: str) -> None:
    """Replace the text between the markers of ``name`` in ``doc`` (appended when absent)."""
    text = doc.read_text()
    begin, end = f"<!-- BEGIN {name} -->", f"<!-- END {name} -->"
    block = f"{begin}\n{body}{end}"
    pat = re.compile(re.escape(begin) + r".*?" + re.escape(end), re.S)
    text = pat.sub(lambda m: block, text, count=1) if pat.search(text) else text.rstrip() + f"\n\n{block}\n"
    fd, tmp = tempfile.mkstemp(dir=doc.parent, prefix=f".{doc.name}.")
    with os.fdopen(fd, "w") as fh:
        fh.write(text)
    os.replace(tmp, doc)
