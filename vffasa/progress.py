"""A dependency-free progress bar for long commands (reproduce, sweeps, benchmarks)."""

from __future__ import annotations

import sys
import time
from typing import TextIO

__all__ = ["ProgressBar"]


class ProgressBar:
    """A one-line progress bar on stderr: ``label [#####-----] 12/22 0:08 detail``.

    On a terminal the line is redrawn in place; otherwise one line is printed per tenth of the
    work, so logs stay short.

    Args:
        total: Number of units of work.
        label: Text before the bar.
        stream: Where to draw (default stderr).
        enabled: Draw nothing when False.
    """

    def __init__(
        self, total: int, label: str = "", stream: TextIO | None = None, enabled: bool = True
    ) -> None:
        self.total = max(int(total), 1)
        self.label = label
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled
        self.done = 0
        self.start = time.perf_counter()
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._last_decile = -1

    def update(self, n: int = 1, detail: str = "") -> None:
        """Mark ``n`` more units done."""
        self.done = min(self.total, self.done + n)
        if not self.enabled:
            return
        frac = self.done / self.total
        width = 30
        filled = round(width * frac)
        elapsed = time.perf_counter() - self.start
        line = (
            f"{self.label} [{'#' * filled}{'-' * (width - filled)}] {self.done}/{self.total} "
            f"{int(elapsed) // 60}:{int(elapsed) % 60:02d} {detail}"
        )
        if self._tty:
            self.stream.write("\r" + line[:120].ljust(120))
            if self.done == self.total:
                self.stream.write("\n")
        else:
            decile = int(frac * 10)
            if decile != self._last_decile or self.done == self.total:
                self._last_decile = decile
                self.stream.write(line + "\n")
        self.stream.flush()
