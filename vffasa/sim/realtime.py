"""Control loops without garbage-collector pauses.

Python's cyclic garbage collector runs when enough container objects have been allocated, in
whatever code is running then. A full (generation-2) collection walks every tracked object of
the process — about 90 000 once Pinocchio, ProxSuite, SciPy and MuJoCo are imported — and takes
about 30 ms on the 2-core Xeon this project is measured on: fifteen 2-ms control periods. The
control loop creates no reference cycles (its arrays and results are freed by reference
counting), so the loops of :func:`vffasa.sim.simulate` and
:func:`vffasa.sim.mujoco_loop.simulate_mujoco` pause the collector while they run and restore
its state afterwards; the pause that would have fallen on some tick then never happens.

A robot driver that calls :class:`vffasa.ControlStep` in its own loop should do the same — or
call :func:`gc.freeze` once after start-up, which moves every object existing then out of the
collector's reach so a later collection only walks what the loop itself allocated.
"""

from __future__ import annotations

import gc
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["paused_gc"]


@contextmanager
def paused_gc() -> Iterator[None]:
    """Disable the cyclic garbage collector inside the block; restore its state on exit.

    Reference counting still frees everything that is not part of a cycle, and a collection
    that was due runs at the next allocation after the block.
    """
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()
