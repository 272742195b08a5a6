"""A sweep's hold on its output directory: one sweep at a time per directory.

The lock is an advisory ``flock`` on ``OUT/.lock``, so the kernel releases it when the holding
process ends however it ends (``kill -9`` included): a lock never outlives its sweep. The file
names the holder (process id, host, start time, command line), which a second sweep reports.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import socket
import sys
import time
from pathlib import Path
from typing import Any

from vffasa.sweep.rows import SweepError

__all__ = ["DirectoryLock", "close_inherited_locks"]

# Descriptors of the locks this process holds: a forked worker inherits them (and with them the
# flock), so it closes its copies first thing (close_inherited_locks), leaving the lock to the
# sweep alone — a worker that is slow to die never blocks the next sweep.
_HELD: set[int] = set()


def close_inherited_locks() -> None:
    """In a forked child: close the copies of the parent's lock descriptors."""
    for fd in list(_HELD):
        with contextlib.suppress(OSError):
            os.close(fd)
    _HELD.clear()


class DirectoryLock:
    """An exclusive, non-blocking lock on a sweep's output directory.

    Args:
        out: The directory (created if missing).

    Raises:
        SweepError: (on :meth:`acquire`) another process holds the directory; the message names it.
    """

    def __init__(self, out: Path) -> None:
        self.path = Path(out) / ".lock"
        self._fd: int | None = None

    def acquire(self) -> DirectoryLock:
        """Take the lock or raise :class:`SweepError` naming its holder."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _describe(_read_holder(fd))
            os.close(fd)
            raise SweepError(
                f"{self.path.parent} is in use by another sweep ({holder}); wait for it to end "
                "or choose another --out"
            ) from None
        info = {
            "pid": os.getpid(),
            "host": socket.gethostname(),
            "started": time.strftime("%Y-%m-%d %H:%M:%S %z"),
            "argv": sys.argv,
        }
        os.ftruncate(fd, 0)
        os.pwrite(fd, json.dumps(info).encode(), 0)
        self._fd = fd
        _HELD.add(fd)
        return self

    def release(self) -> None:
        """Release the lock (idempotent); the file stays, unlocked."""
        if self._fd is not None:
            with contextlib.suppress(OSError):
                os.ftruncate(self._fd, 0)
            _HELD.discard(self._fd)
            os.close(self._fd)  # closing the descriptor releases the flock
            self._fd = None

    def __enter__(self) -> DirectoryLock:
        return self.acquire()

    def __exit__(self, *exc: object) -> None:
        self.release()


def _read_holder(fd: int) -> dict[str, Any]:
    try:
        data = json.loads(os.pread(fd, 65536, 0) or b"{}")
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


def _describe(info: dict[str, Any]) -> str:
    if not info:
        return "holder unknown: it is still starting"
    text = f"pid {info.get('pid')} on {info.get('host')}, started {info.get('started')}"
    argv = info.get("argv")
    if isinstance(argv, list) and argv:
        text += f": {' '.join(str(a) for a in argv)[:120]}"
    return text
