"""Poles files: the one reader and the one writer of VF-FASA's pole sets (JSON).

A poles file is a JSON list of the 2m real poles κ_1..κ_2m [1/s] of eq. (14), or an object whose
``"poles"`` key holds that list (``vffasa tune`` writes the object, with its tuning record beside
the poles). Pair i of the paper's state order is (κ_i, κ_{i+m}), as
:data:`vffasa.paper.POLES`. ``vffasa simulate --poles``, ``vffasa sweep --poles``,
``vffasa reproduce --poles`` and ``vffasa tune --start`` read it with :func:`read_poles`;
``VFFASA(robot, poles=read_poles(path))`` does the same in Python.

Both functions check what they read or write: a non-empty list of an even number of finite,
strictly negative numbers (a stable pole of a second-order system). The closed-loop check of the
whole set (a nonsingular V(Z, F), eq. 15) is :class:`vffasa.controllers.VFFASA`'s, on its robot.
"""

from __future__ import annotations

import json
import math
import numbers
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from vffasa.errors import PoleError
from vffasa.sim.log import atomic_write

__all__ = ["check_pole_list", "read_poles", "write_poles"]


def check_pole_list(poles: Any, source: str = "poles") -> list[float]:
    """The poles as floats, checked: a non-empty, even-length list of finite negative numbers.

    Args:
        poles: The candidate list (from JSON or from Python).
        source: What to name in an error (a file path, an option).

    Returns:
        The poles [1/s] as a list of floats.

    Raises:
        PoleError: Not a list of numbers (``index`` -1), an odd or zero count, or a pole that is
            not finite or not strictly negative (``index`` and ``pole`` name it).
    """
    if isinstance(poles, np.ndarray):
        poles = poles.tolist()
    if not isinstance(poles, (list, tuple)) or not all(
        isinstance(p, numbers.Real) and not isinstance(p, bool) for p in poles
    ):
        raise PoleError(f"{source}: expected a JSON list of numbers or {{'poles': [...]}}")
    if not poles or len(poles) % 2:
        raise PoleError(
            f"{source}: {len(poles)} poles; expected an even number 2m > 0 "
            "(two per coordinate, eq. 14)"
        )
    out = [float(p) for p in poles]
    for i, p in enumerate(out):
        if not math.isfinite(p) or p >= 0.0:
            raise PoleError(
                f"{source}: pole {i} is {p}; expected a finite pole < 0 [1/s] (a stable one)",
                index=i,
                pole=p,
            )
    return out


def read_poles(path: str | Path) -> list[float]:
    """Poles from a JSON file: a list of numbers or ``{"poles": [...]}`` (as :func:`write_poles`).

    Returns:
        The poles [1/s].

    Raises:
        PoleError: An unreadable file, invalid JSON, or poles that :func:`check_pole_list`
            rejects.
    """
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, ValueError) as exc:
        raise PoleError(f"cannot read poles file {path}: {exc}") from None
    poles = data.get("poles") if isinstance(data, dict) else data
    return check_pole_list(poles, f"poles file {path}")


def _jsonable(x: Any) -> Any:
    if isinstance(x, tuple):
        return list(x)
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    raise TypeError(f"{type(x).__name__} is not JSON-serializable")


def write_poles(
    path: str | Path, poles: Sequence[float], record: Mapping[str, Any] | None = None
) -> Path:
    """Write a poles file atomically: ``{"poles": [...], **record}``.

    Args:
        path: The file to write (its directory is created).
        poles: The poles [1/s], checked as :func:`check_pole_list` does.
        record: Other keys to store beside the poles (e.g. the tuning record); a ``"poles"`` key
            in it is ignored.

    Returns:
        ``path``.

    Raises:
        PoleError: Poles that :func:`check_pole_list` rejects (nothing is written).
    """
    data: dict[str, Any] = {"poles": check_pole_list(list(poles), str(path))}
    data.update((k, v) for k, v in (record or {}).items() if k != "poles")
    atomic_write(path, (json.dumps(data, indent=1, default=_jsonable) + "\n").encode())
    return Path(path)
