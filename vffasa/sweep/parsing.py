"""The text forms of a grid's axes: integer ranges, number lists and ``NAME=V1,V2`` axes."""

from __future__ import annotations

import json
import math
from typing import Any

from vffasa.sweep.rows import SweepError

__all__ = ["parse_floats", "parse_ints", "parse_param"]


def parse_ints(text: str) -> list[int]:
    """``"0-4,10,12-13"`` → ``[0, 1, 2, 3, 4, 10, 12, 13]`` (ranges inclusive).

    Raises:
        SweepError: A malformed item or an empty list.
    """
    out: list[int] = []
    for item in (x.strip() for x in text.split(",")):
        if not item:
            continue
        try:
            if "-" in item[1:]:
                a, b = item[0] + item[1:].split("-", 1)[0], item[1:].split("-", 1)[1]
                lo, hi = int(a), int(b)
                if hi < lo:
                    raise ValueError
                out.extend(range(lo, hi + 1))
            else:
                out.append(int(item))
        except ValueError:
            raise SweepError(f"bad integer list {text!r}: expected e.g. 0-24 or 1,2,5") from None
    if not out:
        raise SweepError(f"bad integer list {text!r}: no values")
    return out


def parse_floats(text: str) -> list[float]:
    """``"50,100,150"`` → ``[50.0, 100.0, 150.0]``.

    Raises:
        SweepError: A value that is not a finite number.
    """
    try:
        out = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise SweepError(f"bad number list {text!r}: expected e.g. 50,100,150") from None
    if not out or not all(math.isfinite(x) for x in out):
        raise SweepError(f"bad number list {text!r}: expected finite numbers")
    return out


def parse_param(text: str) -> tuple[str, list[Any]]:
    """``"mu=0.3,0.5"`` → ``("mu", [0.3, 0.5])``; each value is read as JSON when it parses.

    Raises:
        SweepError: No ``=``, no name or no values.
    """
    if "=" not in text:
        raise SweepError(f"bad --param {text!r}: expected NAME=VALUE[,VALUE...]")
    name, values = (s.strip() for s in text.split("=", 1))
    items = [v.strip() for v in values.split(",") if v.strip()]
    if not name or not items:
        raise SweepError(f"bad --param {text!r}: expected NAME=VALUE[,VALUE...]")
    parsed: list[Any] = []
    for v in items:
        try:
            parsed.append(json.loads(v))
        except ValueError:
            parsed.append(v)
    return name, parsed
