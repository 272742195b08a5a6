"""Range-checked argument types for the command line: a bad number is refused before any work.

Each function is an ``argparse`` ``type=``: it converts the text or raises
:class:`argparse.ArgumentTypeError`, which the CLI's parser prints as one line (``vffasa: error:
argument --seed: ...``) with exit status 2. They hold no state, so they move with the options
that use them.
"""

from __future__ import annotations

import argparse
import math

from vffasa.limits import MAX_SEED

__all__ = [
    "MAX_SEED",
    "finite_float",
    "fraction",
    "nonnegative_float",
    "port",
    "positive_float",
    "positive_int",
    "seed",
]


def _int(text: str, what: str) -> int:
    try:
        value = float(text) if any(c in text for c in ".eE") else int(text, 10)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
    if isinstance(value, float):
        if not (math.isfinite(value) and value.is_integer()):
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}")
        value = int(value)
    return value


def _float(text: str, what: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}")
    return value


def seed(text: str) -> int:
    """A noise seed: an integer in [0, 2**32 - 1]."""
    value = _int(text, f"an integer seed in [0, {MAX_SEED}]")
    if not 0 <= value <= MAX_SEED:
        raise argparse.ArgumentTypeError(f"expected an integer seed in [0, {MAX_SEED}], got {text}")
    return value


def positive_int(text: str) -> int:
    """An integer ≥ 1 (worker counts, budgets, cycles)."""
    value = _int(text, "a positive integer")
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text}")
    return value


def port(text: str) -> int:
    """A TCP port in [1, 65535]."""
    value = _int(text, "a TCP port in [1, 65535]")
    if not 1 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"expected a TCP port in [1, 65535], got {text}")
    return value


def finite_float(text: str) -> float:
    """Any finite number (NaN and ±inf refused)."""
    return _float(text, "a finite number")


def positive_float(text: str) -> float:
    """A finite number > 0 (durations, frame rates, friction coefficients)."""
    value = _float(text, "a finite number > 0")
    if value <= 0.0:
        raise argparse.ArgumentTypeError(f"expected a finite number > 0, got {text}")
    return value


def fraction(text: str) -> float:
    """A number in [0, 1) (a margin as a fraction)."""
    value = _float(text, "a number in [0, 1)")
    if not 0.0 <= value < 1.0:
        raise argparse.ArgumentTypeError(f"expected a number in [0, 1), got {text}")
    return value


def nonnegative_float(text: str) -> float:
    """A finite number ≥ 0 (weights, penalties, times)."""
    value = _float(text, "a finite number >= 0")
    if value < 0.0:
        raise argparse.ArgumentTypeError(f"expected a finite number >= 0, got {text}")
    return value
