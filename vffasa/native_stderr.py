"""Messages that native libraries print on file descriptor 2, caught instead of shown.

urdfdom (inside Pinocchio's URDF parser) writes its diagnostics straight to the process's stderr,
several lines each, bypassing Python: they would break the CLI's one-line errors. Inside
:func:`captured_stderr` they go to a temporary file; the caller decides what to report.
"""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass

__all__ = ["CapturedStderr", "captured_stderr"]


@dataclass(slots=True)
class CapturedStderr:
    """What was written to fd 2 inside the block (filled when the block ends)."""

    text: str = ""

    def first_error(self) -> str | None:
        """The first non-empty line, without urdfdom's ``Error:`` prefix."""
        for line in self.text.splitlines():
            line = line.strip()
            if line:
                return line.removeprefix("Error:").strip()
        return None


@contextlib.contextmanager
def captured_stderr() -> Iterator[CapturedStderr]:
    """Redirect file descriptor 2 to a temporary file for the block."""
    out = CapturedStderr()
    with contextlib.suppress(AttributeError, ValueError):
        sys.stderr.flush()
    try:
        saved = os.dup(2)
    except OSError:  # no fd 2 at all: nothing to protect
        yield out
        return
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield out
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            out.text = tmp.read().decode("utf-8", "replace")
