"""Progress on stderr for the commands, drawn by tqdm.

Shown only on a terminal (silent when stderr is redirected) and only for work that takes longer
than ``delay`` seconds (default 2 s); ``quiet`` hides it always. The library never prints: it
calls the ``update(done)`` / ``stage(what)`` callbacks of a :class:`Progress`.
"""
from __future__ import annotations

import sys

from tqdm import tqdm


class Progress:
    """``with Progress(total, "simulate") as bar: bar.update(done)``; quiet=True prints nothing."""

    def __init__(self, total: float, label: str, quiet: bool = False, stream=None,
                 delay: float = 2.0, unit: str = "it", mininterval: float = 0.1):
        self.label = label
        stream = stream or sys.stderr
        self.bar = tqdm(total=total, desc=label, file=stream, delay=delay, leave=False,
                        unit=unit, dynamic_ncols=True, mininterval=mininterval,
                        disable=True if quiet else None)  # None: off when not a terminal

    def steps(self, done: int, total: int, what: str) -> None:
        """A library callback ``progress(done, total, what)`` (total known only as work starts)."""
        if self.bar.total != total:
            self.bar.total = total
        self.stage(what, done)

    def update(self, done: float) -> None:
        """Absolute progress: ``done`` of ``total``."""
        self.bar.update(done - self.bar.n)

    def stage(self, what: str, done: float | None = None) -> None:
        """Name the step now running (and optionally the progress so far)."""
        self.bar.set_description_str(f"{self.label}: {what}", refresh=False)
        if done is not None:
            self.update(done)
        else:
            self.bar.refresh()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.bar.close()
