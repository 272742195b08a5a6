"""The ranges runs accept, checked at the API boundary before any work.

A seed outside NumPy's range, a duration whose log cannot fit in memory, a friction coefficient
that is not a positive number: each is an :class:`~vffasa.errors.ArgumentRangeError` naming the
value and the range, raised before a robot is loaded or a file is written.
"""

from __future__ import annotations

import math
import os
from numbers import Integral, Real

from vffasa.errors import ArgumentRangeError

__all__ = [
    "LOG_MEMORY_FRACTION",
    "MAX_SEED",
    "available_memory_bytes",
    "check_log_fits",
    "check_positive",
    "check_seed",
]

#: Largest seed (32 bits: every generator and every log records it as such).
MAX_SEED = 2**32 - 1

#: Share of the machine's physical memory one run's log may take.
LOG_MEMORY_FRACTION = 0.5


def check_seed(seed: object, what: str = "seed") -> int:
    """An integer seed in [0, :data:`MAX_SEED`].

    Raises:
        ArgumentRangeError: Not an integer, or out of range.
    """
    if isinstance(seed, bool) or not isinstance(seed, Integral):
        raise ArgumentRangeError(f"{what} must be an integer in [0, {MAX_SEED}], got {seed!r}")
    if not 0 <= int(seed) <= MAX_SEED:
        raise ArgumentRangeError(f"{what} must be in [0, {MAX_SEED}], got {seed}")
    return int(seed)


def check_positive(value: object, what: str) -> float:
    """A finite number > 0.

    Raises:
        ArgumentRangeError: Not a number, not finite, or ≤ 0.
    """
    if isinstance(value, bool) or not isinstance(value, Real):
        raise ArgumentRangeError(f"{what} must be a finite number > 0, got {value!r}")
    if not (math.isfinite(float(value)) and float(value) > 0.0):
        raise ArgumentRangeError(f"{what} must be a finite number > 0, got {value}")
    return float(value)


def available_memory_bytes() -> int | None:
    """Physical memory of this machine [bytes], or None where the OS does not say."""
    try:
        return int(os.sysconf("SC_PHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return None


def check_log_fits(duration_s: float, dt_s: float, bytes_per_step: int) -> None:
    """Refuse a run whose log would take more than :data:`LOG_MEMORY_FRACTION` of the memory.

    Args:
        duration_s: Simulated time [s].
        dt_s: Logging step [s].
        bytes_per_step: Size of one logged step [bytes].

    Raises:
        ArgumentRangeError: The log would not fit.
    """
    memory = available_memory_bytes()
    if memory is None:
        return
    need = duration_s / dt_s * bytes_per_step
    limit = LOG_MEMORY_FRACTION * memory
    if need > limit:
        longest = limit / bytes_per_step * dt_s
        raise ArgumentRangeError(
            f"duration {duration_s:g} s needs a {need / 2**30:.1f} GiB log, more than "
            f"{LOG_MEMORY_FRACTION:.0%} of this machine's {memory / 2**30:.1f} GiB; expected at "
            f"most {longest:.0f} s"
        )
