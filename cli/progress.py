"""A dependency-free progress bar on stderr (redrawn in place on a terminal, sparse otherwise)."""
from __future__ import annotations

import sys
import time


class Progress:
    """``with Progress(total, "simulate") as bar: bar.update(done)``; quiet=True prints nothing."""

    def __init__(self, total: float, label: str, quiet: bool = False, stream=None):
        self.total, self.label, self.quiet = float(total), label, quiet
        self.stream = stream or sys.stderr
        self.tty = getattr(self.stream, "isatty", lambda: False)()
        self._last_pct = -1
        self._t0 = time.perf_counter()

    def update(self, done: float) -> None:
        if self.quiet or self.total <= 0:
            return
        pct = int(100 * min(done / self.total, 1.0))
        step = 1 if self.tty else 25
        if pct // step == self._last_pct // step and pct != 100:
            return
        if pct == self._last_pct:
            return
        self._last_pct = pct
        bar = "#" * (pct // 4) + "." * (25 - pct // 4)
        line = f"{self.label} [{bar}] {pct:3d}% {time.perf_counter() - self._t0:6.1f} s"
        self.stream.write(("\r" + line) if self.tty else line + "\n")
        self.stream.flush()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        if not self.quiet and self.tty and self._last_pct >= 0:
            self.stream.write("\n")
            self.stream.flush()
