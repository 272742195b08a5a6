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
from vffasa.sim.log import atomic_write, check_writable_directory
from vffasa.sweep.backends import Backend, check_backend_arguments, make_backend
from vffasa.sweep.lock import DirectoryLock
from vffasa.sweep.rows import Row, Runner, SweepError, jsonable, param_columns, run_id
from vffasa.sweep.summary import summarize, summary_markdown, write_boxplots
from vffasa.sweep.table import Table, grid_rows, read_rows, write_parquet

__all__ = ["DERIVED_FILES", "SweepResult", "run_sweep"]

#: Every file a sweep writes into its directory; ``--force`` removes them all before it starts.
DERIVED_FILES: tuple[str, ...] = (
    "rows.jsonl",
    "runs.csv",
    "runs.parquet",
    "sweep.json",
    "summary.json",
    "summary.md",
    "boxplots.png",
)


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
    allow_grid_change: bool = False,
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
        allow_grid_change: With ``resume``, accept a grid other than the one ``out`` holds (its
            rows of runs in this grid are kept; the tables then show this grid only).
        progress: Draw a progress bar on stderr.
        plots: Write ``boxplots.png``.
        runner: ``spec → flat dict`` run in the workers instead of :func:`execute` (must be
            picklable; used by the tuner and by tests).

    Returns:
        The rows, summary and timing. On an interruption (KeyboardInterrupt) the finished rows are
        in the table and the exception propagates.

    Raises:
        SweepError: No specs; ``out`` holds a sweep and neither ``resume`` nor ``overwrite``;
            ``resume`` of another grid without ``allow_grid_change``; another sweep holds ``out``
            (the message names its process).
        BackendError: The backend cannot be used.
    """
    if not specs:
        raise SweepError("the sweep has no runs")
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise SweepError(f"{out} exists and is not a directory")
    if isinstance(backend, str):
        check_backend_arguments(backend, workers, scheduler)
    unique: dict[str, RunSpec] = {}
    for spec in specs:
        unique.setdefault(run_id(spec), spec)
    ordered = list(unique.values())
    index_of = {rid: i for i, rid in enumerate(unique)}
    check_writable_directory(out, "--out")
    lock = DirectoryLock(out).acquire()
    try:
        return _run_locked(
            ordered,
            index_of,
            out,
            backend=backend,
            workers=workers,
            scheduler=scheduler,
            resume=resume,
            overwrite=overwrite,
            rerun_failed=rerun_failed,
            allow_grid_change=allow_grid_change,
            progress=progress,
            plots=plots,
            runner=runner,
        )
    finally:
        lock.release()


def _stored_grid(out: Path) -> list[str] | None:
    """The run ids of the sweep ``out`` holds (from ``sweep.json``, else from its row log)."""
    try:
        data = json.loads((out / "sweep.json").read_text())
        return [run_id(RunSpec(**item)) for item in data["runs"]]
    except FileNotFoundError:
        pass
    except (ValueError, KeyError, TypeError) as exc:
        raise SweepError(f"{out / 'sweep.json'} is not a sweep's grid: {exc}") from None
    logged = read_rows(out)
    return [str(r["run_id"]) for r in logged] if logged else None


def _run_locked(
    ordered: list[RunSpec],
    index_of: dict[str, int],
    out: Path,
    *,
    backend: str | Backend,
    workers: int | None,
    scheduler: str | None,
    resume: bool,
    overwrite: bool,
    rerun_failed: bool,
    allow_grid_change: bool,
    progress: bool,
    plots: bool,
    runner: Runner | None,
) -> SweepResult:
    has_sweep = any((out / name).exists() for name in ("rows.jsonl", "runs.csv", "sweep.json"))
    if has_sweep and not (resume or overwrite):
        raise SweepError(f"{out} already holds a sweep; pass --resume to continue it or --force")
    if resume and has_sweep and not allow_grid_change:
        stored = _stored_grid(out)
        if stored is not None and set(stored) != set(index_of):
            common = len(set(stored) & set(index_of))
            raise SweepError(
                f"{out} holds a sweep of another grid ({len(stored)} runs, {common} of them in "
                f"this grid of {len(index_of)}); pass --allow-grid-change to resume it with this "
                "grid, or --force to start afresh"
            )
    if overwrite and not resume:
        for name in DERIVED_FILES:
            (out / name).unlink(missing_ok=True)
    done: dict[int, Row] = {}
    if resume:
        done = grid_rows(read_rows(out), index_of)
        if rerun_failed:
            done = {i: r for i, r in done.items() if r.get("status") != "failed"}
    atomic_write(
        out / "sweep.json",
        json.dumps({"runs": [s.as_dict() for s in ordered]}, indent=1, default=jsonable).encode(),
    )
    tasks = [(i, s) for i, s in enumerate(ordered) if i not in done]
    start = time.perf_counter()
    own_backend = isinstance(backend, str)
    table = Table(out, done, index_of)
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
        rows = table.close()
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
    png = write_boxplots(out / "boxplots.png", rows) if plots and rows else None
    if png is not None:
        files.append(png)
    else:
        (out / "boxplots.png").unlink(missing_ok=True)  # a stale plot would disagree with the log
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
