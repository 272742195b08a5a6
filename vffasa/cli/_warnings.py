"""Warnings on the command line: one line each, each shown once per command.

Python's default warning display takes two lines (the message, then the source line that
warned) and repeats a warning raised from another place; a robot's inertia warning then appears
once per load. Inside :func:`one_line_warnings` every warning is printed as ``vffasa: warning:
MESSAGE`` (its first line), the first time its text appears, on stderr.
"""

from __future__ import annotations

import contextlib
import sys
import warnings
from collections.abc import Iterator
from typing import Any, TextIO

__all__ = ["one_line_warnings"]


@contextlib.contextmanager
def one_line_warnings(stream: TextIO | None = None) -> Iterator[set[str]]:
    """Show each distinct warning once, as one line; yields the set of texts shown."""
    seen: set[str] = set()

    def show(message: Any, category: type[Warning], *args: Any, **kwargs: Any) -> None:
        text = " ".join(str(message).split())
        if text in seen:
            return
        seen.add(text)
        print(f"vffasa: warning: {text}", file=stream or sys.stderr)

    with warnings.catch_warnings():  # the filters stay as they are; only the display changes
        warnings.showwarning = show
        yield seen
