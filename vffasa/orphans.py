"""Child processes that end with their parent: no worker or server outlives a killed command.

A process pool's workers block on their task queue and a meshcat server serves forever; after a
``kill -9`` of the process that started them they live on with parent 1, holding memory and
ports. :func:`exit_when_parent_dies`, called in the child, ends it soon after its parent is gone:
on Linux the kernel sends the child SIGKILL the moment the parent exits (``PR_SET_PDEATHSIG``);
everywhere a daemon thread also polls the parent's process id and exits the child when it
changes (the child has been re-parented).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import signal
import sys
import threading
import time

__all__ = ["exit_when_parent_dies", "parent_death_signal"]

_PR_SET_PDEATHSIG = 1


def exit_when_parent_dies(parent_pid: int | None = None, interval_s: float = 0.2) -> None:
    """End this process when its parent ends.

    Args:
        parent_pid: The process to outlive no longer than ``interval_s`` (default: the current
            parent). If it is already gone, this process exits at once.
        interval_s: Polling period of the watch thread [s].
    """
    parent = os.getppid() if parent_pid is None else int(parent_pid)
    parent_death_signal()
    if os.getppid() != parent:
        os._exit(1)

    def watch() -> None:
        while True:
            time.sleep(interval_s)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, name="vffasa-parent-watch", daemon=True).start()


def parent_death_signal() -> None:
    """On Linux, ask the kernel for SIGKILL when the thread that forked this process exits."""
    if not sys.platform.startswith("linux"):
        return
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
    except (OSError, AttributeError):
        pass  # the watch thread still ends the process
