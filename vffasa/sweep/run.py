"""Running a sweep: the runs on a backend, their rows in the table, then the summary and plots."""

from __future__ import annotations

import json
import math
import time
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from vffasa.experiment import RunSpec
from vffasa.progress import ProgressBar
from vffasa.sim.log import atomic_write
from vffasa.sweep.backends import Backend, make_backend
from vffasa.sweep.rows import Row, Runner, SweepError, jsonable, param_columns, run_id
from vffasa.sweep.summary import summarize, summary_markdown, write_boxplots
from vffasa.sweep.table import Table, read_rows, write_parquet

__all__ = ["SweepResult", "run_sweep"]


@dataclass
class SweepResult:
    """What :func:`run_sweep` did.

    Attributes:
        out: Output directory.
        rows: The table's rows in grid order (only runs that finished, if interrupted).
        summary: :func:`summarize` of the rows.
        executed: Runs executed by this call.
        skipped: Runs skipped because ``resume`` found them done.
        wall_time_s: Wall time of this call [s].
        workers: Workers of the backend.
        backend: Backend name.
        files: Files written.
    """

    out: Path
    rows: list[Row]
    summary: dict[str, Any]
    executed: int
    skipped: int
    wall_time_s: float
    workers: int
    backend: str
    files: list[Path] = field(default_factory=list)

    @property
    def runs_per_second(self) -> float:
        """Runs executed per second of wall time."""
        return self.executed / self.wall_time_s if self.wall_time_s > 0 else math.nan


def run_sweep(
    specs: Sequence[RunSpec],
    out: str | Path,
    *,
    backend: str | Backend = "local",
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    overwrite: bool = False,
    rerun_failed: bool = False,
    progress: bool = True,
    plots: bool = True,
    runner: Runner | None = None,
) -> SweepResult:
    """Run ``specs`` on a backend and write the table, summary and plots into ``out``.

    Args:
        specs: The runs (e.g. from :func:`grid`); duplicates are run once.
        out: Output directory (see the module docstring for its files).
        backend: "local", "dask", or a :class:`Backend` (left open for the caller to close).
        workers: Worker processes (local, or the dask local cluster).
        scheduler: Dask scheduler address (None: a local cluster).
        resume: Keep the rows ``out`` already has (by :func:`run_id`) and run only the others.
        overwrite: Start afresh even though ``out`` holds a sweep.
        rerun_failed: With ``resume``, run again the rows whose status is "failed".
        progress: Draw a progress bar on stderr.
        plots: Write ``boxplots.png``.
        runner: ``spec → flat dict`` run in the workers instead of :func:`execute` (must be
            picklable; used by the tuner and by tests).

    Returns:
        The rows, summary and timing. On an interruption (KeyboardInterrupt) the finished rows are
        in the table and the exception propagates.

    Raises:
        SweepError: No specs, or ``out`` holds a sweep and neither ``resume`` nor ``overwrite``.
        BackendError: The backend cannot be used.
    """
    if not specs:
        raise SweepError("the sweep has no runs")
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise SweepError(f"{out} exists and is not a directory")
    has_sweep = (out / "rows.jsonl").exists() or (out / "runs.csv").exists()
    if has_sweep and not (resume or overwrite):
        raise SweepError(f"{out} already holds a sweep; pass --resume to continue it or --force")
    unique: dict[str, RunSpec] = {}
    for spec in specs:
        unique.setdefault(run_id(spec), spec)
    ordered = list(unique.values())
    if overwrite and not resume:
        for name in ("rows.jsonl", "runs.csv", "runs.parquet"):
            (out / name).unlink(missing_ok=True)
    out.mkdir(parents=True, exist_ok=True)
    index_of = {rid: i for i, rid in enumerate(unique)}
    done: dict[int, Row] = {}
    if resume:
        for row in read_rows(out):
            i = index_of.get(row["run_id"])
            if i is None or (rerun_failed and row.get("status") == "failed"):
                continue
            done[i] = {**row, "index": i}
    atomic_write(
        out / "sweep.json",
        json.dumps({"runs": [s.as_dict() for s in ordered]}, indent=1, default=jsonable).encode(),
    )
    tasks = [(i, s) for i, s in enumerate(ordered) if i not in done]
    start = time.perf_counter()
    own_backend = isinstance(backend, str)
    table = Table(out, done)
    bar = ProgressBar(len(tasks), label="sweep", enabled=progress and bool(tasks))
    counts: Counter[str] = Counter()

    def on_result(index: int, result: Row) -> None:
        row = {**param_columns(index, ordered[index]), **result}
        table.add(row)
        counts[str(row["status"])] += 1
        bar.update(1, ", ".join(f"{k} {v}" for k, v in sorted(counts.items())))

    n_workers = 0
    try:
        if tasks:
            be = make_backend(backend, workers, scheduler)
            n_workers = be.workers
            try:
                be.run(tasks, runner, on_result)
            finally:
                if own_backend:
                    be.close()
    finally:
        table.close()
        rows = [table.rows[i] for i in sorted(table.rows)]
        files = [table.csv_path, table.jsonl_path, out / "sweep.json"]
        if write_parquet(out / "runs.parquet", table.columns, rows):
            files.append(out / "runs.parquet")
    wall = time.perf_counter() - start
    summary = summarize(rows)
    summary["sweep"] = {
        "executed": len(tasks),
        "skipped": len(done),
        "wall_time_s": wall,
        "workers": n_workers,
        "backend": getattr(backend, "name", backend),
        "runs_per_second": len(tasks) / wall if wall > 0 else None,
    }
    atomic_write(out / "summary.json", json.dumps(summary, indent=1, default=jsonable).encode())
    atomic_write(out / "summary.md", summary_markdown(summary).encode())
    files += [out / "summary.json", out / "summary.md"]
    if plots and rows:
        png = write_boxplots(out / "boxplots.png", rows)
        if png is not None:
            files.append(png)
    return SweepResult(
        out=out,
        rows=rows,
        summary=summary,
        executed=len(tasks),
        skipped=len(done),
        wall_time_s=wall,
        workers=n_workers,
        backend=str(getattr(backend, "name", backend)),
        files=files,
    )
