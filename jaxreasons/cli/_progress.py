"""The one progress bar of the command-line tool (stderr, shown only for long work)."""

from __future__ import annotations

import sys
import time
from typing import TextIO


class ProgressBar:
    """A one-line progress bar on stderr, shown only once the work has taken ``delay`` seconds.

    Called as ``bar(done, total)`` (``total`` may be ``None`` for a stream of unknown length),
    it redraws the line in place; :meth:`close` ends the line if anything was drawn.
    """

    def __init__(
        self, label: str, stream: TextIO | None = None, delay: float = 2.0, width: int = 30
    ):
        self.label, self.delay, self.width = label, delay, width
        self.stream = sys.stderr if stream is None else stream
        self.start = time.perf_counter()
        self.shown = False

    def __call__(self, done: int, total: int | None) -> None:
        elapsed = time.perf_counter() - self.start
        if elapsed < self.delay:
            return
        self.shown = True
        if total:
            frac = min(done / total, 1.0)
            bar = "#" * int(frac * self.width)
            line = (
                f"\r{self.label} [{bar:<{self.width}}] {100 * frac:5.1f}% "
                f"{done:,}/{total:,} {elapsed:6.1f} s"
            )
        else:
            line = f"\r{self.label} {done:,} {elapsed:6.1f} s"
        self.stream.write(line)
        self.stream.flush()

    def close(self) -> None:
        if self.shown:
            self.stream.write("\n")
            self.stream.flush()
