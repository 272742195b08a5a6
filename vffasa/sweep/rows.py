"""One run's row: its stable id, its parameter columns, its metrics flattened, and running it.

A row is a flat dict: ``index`` (position in the grid), ``run_id`` (:func:`run_id`), ``status``,
``message``, ``attempts``, the spec's fields (containers as canonical JSON), ``push_n`` [N], the
flattened metrics (:func:`flatten_metrics`) and the wall-clock columns (:data:`TIMING_COLUMNS`).
"""

from __future__ import annotations

import hashlib
import json
import os
import socket
import time
import traceback
from collections.abc import Callable, Iterable, Mapping
from dataclasses import fields
from pathlib import Path
from typing import Any

import numpy as np

from vffasa.errors import VFFASAError
from vffasa.experiment import RunSpec, execute
from vffasa.sim.scenarios import Push, make_scenario

#: Columns that measure wall-clock time or name the process; they (and the ``step_time.*``
#: metrics) differ between two executions of the same spec, every other column does not.
TIMING_COLUMNS: tuple[str, ...] = ("wall_time_s", "worker")

PARAM_COLUMNS = tuple(f.name for f in fields(RunSpec))
NULLABLE = frozenset(f.name for f in fields(RunSpec) if f.default is None)
FIXED_COLUMNS = ("index", "run_id", "status", "message", "attempts", *PARAM_COLUMNS, "push_n")

Row = dict[str, Any]
Runner = Callable[[RunSpec], Mapping[str, Any]]


class SweepError(VFFASAError):
    """A sweep that cannot be posed: an empty or malformed grid, an unknown field, a bad value."""


def run_id(spec: RunSpec) -> str:
    """A stable identifier of ``spec``: 16 hex digits of the SHA-256 of its canonical JSON.

    Equal specs have equal ids in any process, on any machine, in any Python session.
    """
    text = json.dumps(spec.as_dict(), sort_keys=True, separators=(",", ":"), default=jsonable)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def jsonable(x: Any) -> Any:
    """``json.dumps``'s ``default``: tuples, sets and NumPy values as plain JSON."""
    if isinstance(x, (tuple, set)):
        return list(x)
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    raise TypeError(f"{type(x).__name__} is not JSON-serializable")


def flatten_metrics(metrics: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested metrics as dotted keys: ``{"push": {"peak_py_mm": 1}}`` → ``push.peak_py_mm``.

    Numbers become floats (ints stay ints), ``None`` (a time never reached) stays ``None``.
    """
    out: dict[str, Any] = {}
    for key, value in metrics.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(flatten_metrics(value, name + "."))
        elif isinstance(value, (bool, np.bool_)):
            out[name] = bool(value)
        elif isinstance(value, (int, np.integer)):
            out[name] = int(value)
        elif isinstance(value, (float, np.floating)):
            out[name] = float(value)
        else:
            out[name] = value
    return out


def _default_runner(spec: RunSpec) -> dict[str, Any]:
    _, metrics = execute(spec)
    return flatten_metrics(metrics)


def execute_task(spec: RunSpec, runner: Runner | None = None) -> Row:
    """Run one spec inside a worker and return its row's results (never raises an Exception).

    Args:
        spec: The run.
        runner: ``spec → flat dict`` with at least ``status`` (default: :func:`execute` and
            :func:`flatten_metrics`).

    Returns:
        The runner's dict plus ``status``, ``message``, ``wall_time_s`` and ``worker``; an
        exception becomes status "failed" with the exception and where it was raised as message.
    """
    start = time.perf_counter()
    try:
        out: Row = dict((runner or _default_runner)(spec))
        out.setdefault("status", "ok")
        out.setdefault("message", "")
    except Exception as exc:
        frame = traceback.extract_tb(exc.__traceback__)[-1] if exc.__traceback__ else None
        where = f" ({Path(frame.filename).name}:{frame.lineno})" if frame else ""
        text = " ".join(str(exc).split())
        out = {"status": "failed", "message": f"{type(exc).__name__}: {text}{where}"}
    out["wall_time_s"] = time.perf_counter() - start
    out["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    return out


def failed_row(message: str, attempts: int) -> Row:
    """The results of a run that did not finish: status "failed" and why."""
    return {"status": "failed", "message": message, "attempts": attempts}


def param_value(value: Any) -> Any:
    """A spec field as a table cell: scalars as they are, containers as canonical JSON."""
    if value is None or isinstance(value, (str, int, float, bool)):
        return value
    return json.dumps(value, sort_keys=True, separators=(",", ":"), default=jsonable)


def _push_magnitude(spec: RunSpec) -> float | None:
    if spec.push_force is not None:
        return float(np.linalg.norm(spec.push_force))
    try:
        comps = make_scenario(spec.scenario).components
    except VFFASAError:
        return None
    pushes = [c for c in comps if isinstance(c, Push)]
    return float(np.linalg.norm(pushes[0].force)) if pushes else None


def param_columns(index: int, spec: RunSpec) -> Row:
    """The columns a row takes from its spec: index, id, fields, push [N], parameters."""
    row: Row = {"index": index, "run_id": run_id(spec)}
    for name in PARAM_COLUMNS:
        row[name] = param_value(getattr(spec, name))
    row["push_n"] = _push_magnitude(spec)
    for prefix, params in (
        ("controller", spec.controller_params),
        ("allocator", spec.allocator_params),
    ):
        for key, value in sorted(params.items()):
            row[f"{prefix}.{key}"] = param_value(value)
    return row


def order_columns(keys: Iterable[str]) -> list[str]:
    """Columns in table order: fixed, parameters, metrics (sorted), then timing."""
    keys = list(dict.fromkeys(keys))
    fixed = [k for k in FIXED_COLUMNS if k in keys]
    params = sorted(k for k in keys if is_param_column(k) and k not in fixed)
    timing = [k for k in TIMING_COLUMNS if k in keys]
    rest = sorted(k for k in keys if k not in fixed and k not in timing and k not in params)
    return fixed + params + rest + timing


def is_param_column(key: str) -> bool:
    """Whether ``key`` is a column taken from the spec (not a metric)."""
    return key in FIXED_COLUMNS or key.startswith(("controller.", "allocator."))


# ---------------------------------------------------------------------------------------------
# Grids
# ---------------------------------------------------------------------------------------------
