"""A sweep's tasks grouped by shared prefix, each group run as one branched simulation.

Runs of one :func:`vffasa.branched_runs.group_key` (equal but for the scenario's name and the
push force) are the same run until their scenarios diverge; :func:`group_tasks` gathers them
and :func:`run_unit` runs a group in one worker with :func:`vffasa.branched_runs.execute_branched`
and returns one row per run, each what :func:`vffasa.sweep.execute_task` would have returned for
that run alone (bit-identical metrics; ``wall_time_s`` is the time of the run's own path, its
shared prefix included, and ``worker`` the process that ran it).

A sweep stays resumable run by run: a group is made of the tasks still to run, so a group whose
runs are partly done runs only the missing ones, and every run of a group is a row of its own.
"""

from __future__ import annotations

import os
import socket
from collections.abc import Sequence

from vffasa.branched_runs import execute_branched, group_key
from vffasa.experiment import RunSpec
from vffasa.sweep.rows import Row, Runner, execute_task, flatten_metrics

__all__ = ["Unit", "group_tasks", "run_unit"]

#: Tasks ``(index, spec)`` run together in one worker.
Unit = list[tuple[int, RunSpec]]


def group_tasks(tasks: Sequence[tuple[int, RunSpec]], branch: bool = True) -> list[Unit]:
    """The tasks as units: each group of one :func:`group_key` together, others alone.

    Units keep the order of their first task; with ``branch`` false every task is its own unit.
    """
    units: list[Unit] = []
    by_key: dict[str, Unit] = {}
    for index, spec in tasks:
        key = group_key(spec) if branch else None
        if key is None:
            units.append([(index, spec)])
        elif key in by_key:
            by_key[key].append((index, spec))
        else:
            by_key[key] = unit = [(index, spec)]
            units.append(unit)
    return units


def run_unit(unit: Unit, runner: Runner | None = None) -> list[tuple[int, Row]]:
    """Run a unit in this worker: one row per task, never an exception (as ``execute_task``).

    A unit of one task, or with a custom ``runner``, runs its tasks one by one.
    """
    if len(unit) == 1 or runner is not None:
        return [(index, execute_task(spec, runner)) for index, spec in unit]
    results = execute_branched(
        [spec for _, spec in unit], lambda spec, run, metrics: flatten_metrics(metrics)
    )
    worker = f"{socket.gethostname()}:{os.getpid()}"
    rows = []
    for res in results:
        if res.error is None:
            row: Row = dict(res.value)
            row.setdefault("status", "ok")
            row.setdefault("message", "")
        else:
            row = {"status": "failed", "message": res.error}
        row["wall_time_s"] = res.wall_s
        row["worker"] = worker
        rows.append((unit[res.index][0], row))
    return rows
