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

__all__ = ["DERIVED_FILES", "SweepResult", "SweepSession", "run_sweep"]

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
    branch: bool = False,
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
        branch: On the local backend, run the specs that share a prefix (the same run but for
            the scenario's future: pushes, tracking, fault ramps) as one branched simulation
            (:mod:`vffasa.sim.branch`); every row is the one the spec gives alone.

    Returns:
        The rows, summary and timing. On an interruption (KeyboardInterrupt) the finished rows are
        in the table and the exception propagates.

    Raises:
        SweepError: No specs; ``out`` holds a sweep and neither ``resume`` nor ``overwrite``;
            ``resume`` of another grid without ``allow_grid_change``; another sweep holds ``out``
            (the message names its process).
        BackendError: The backend cannot be used.
    """
    if isinstance(backend, str):
        check_backend_arguments(backend, workers, scheduler)
    session = SweepSession(
        specs,
        out,
        resume=resume,
        overwrite=overwrite,
        rerun_failed=rerun_failed,
        allow_grid_change=allow_grid_change,
        progress=progress,
    )
    n_workers = 0
    try:
        if session.tasks:
            be = make_backend(backend, workers, scheduler, branch)
            n_workers = be.workers
            try:
                be.run(session.tasks, runner, session.add)
            finally:
                if isinstance(backend, str):
                    be.close()
    finally:
        result = session.close(
            plots=plots, workers=n_workers, backend=str(getattr(backend, "name", backend))
        )
    return result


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


class SweepSession:
    """An open sweep directory: its lock, the rows it holds, and the table new rows go to.

    :func:`run_sweep` is a session whose :attr:`tasks` a backend runs. A caller with its own
    scheduler (``vffasa reproduce`` runs the claim map's runs in one pool with its other runs)
    opens a session, runs :attr:`tasks` as it likes, hands each result to :meth:`add` and ends
    with :meth:`close`; the directory is then the same as after :func:`run_sweep` (resumable,
    one row per run).

    Args:
        specs: The runs; duplicates (by :func:`run_id`) are kept once.
        out: The sweep's directory (created).
        resume, overwrite, rerun_failed, allow_grid_change, progress: As :func:`run_sweep`.

    Attributes:
        specs: The runs without duplicates, in grid order.
        index_of: Grid index of each run id.
        tasks: ``(index, spec)`` of the runs still to be run.
        skipped: Rows found done (resume).

    Raises:
        SweepError: As :func:`run_sweep`.
    """

    def __init__(
        self,
        specs: Sequence[RunSpec],
        out: str | Path,
        *,
        resume: bool = False,
        overwrite: bool = False,
        rerun_failed: bool = False,
        allow_grid_change: bool = False,
        progress: bool = True,
    ) -> None:
        if not specs:
            raise SweepError("the sweep has no runs")
        self.out = Path(out)
        if self.out.exists() and not self.out.is_dir():
            raise SweepError(f"{self.out} exists and is not a directory")
        unique: dict[str, RunSpec] = {}
        for spec in specs:
            unique.setdefault(run_id(spec), spec)
        self.specs = list(unique.values())
        self.index_of = {rid: i for i, rid in enumerate(unique)}
        check_writable_directory(self.out, "--out")
        self._lock = DirectoryLock(self.out).acquire()
        try:
            done = self._open(resume, overwrite, rerun_failed, allow_grid_change)
        except BaseException:
            self._lock.release()
            raise
        self.skipped = len(done)
        self.tasks = [(i, s) for i, s in enumerate(self.specs) if i not in done]
        self._start = time.perf_counter()
        self._table = Table(self.out, done, self.index_of)
        self._bar = ProgressBar(
            len(self.tasks), label="sweep", enabled=progress and bool(self.tasks)
        )
        self._counts: Counter[str] = Counter()
        self._closed = False

    def _open(
        self, resume: bool, overwrite: bool, rerun_failed: bool, allow_grid_change: bool
    ) -> dict[int, Row]:
        out = self.out
        has_sweep = any((out / name).exists() for name in ("rows.jsonl", "runs.csv", "sweep.json"))
        if has_sweep and not (resume or overwrite):
            raise SweepError(
                f"{out} already holds a sweep; pass --resume to continue it or --force"
            )
        if resume and has_sweep and not allow_grid_change:
            stored = _stored_grid(out)
            if stored is not None and set(stored) != set(self.index_of):
                common = len(set(stored) & set(self.index_of))
                raise SweepError(
                    f"{out} holds a sweep of another grid ({len(stored)} runs, {common} of them "
                    f"in this grid of {len(self.index_of)}); pass --allow-grid-change to resume "
                    "it with this grid, or --force to start afresh"
                )
        if overwrite and not resume:
            for name in DERIVED_FILES:
                (out / name).unlink(missing_ok=True)
        done: dict[int, Row] = {}
        if resume:
            done = grid_rows(read_rows(out), self.index_of)
            if rerun_failed:
                done = {i: r for i, r in done.items() if r.get("status") != "failed"}
        atomic_write(
            out / "sweep.json",
            json.dumps(
                {"runs": [s.as_dict() for s in self.specs]}, indent=1, default=jsonable
            ).encode(),
        )
        return done

    def add(self, index: int, result: Row) -> None:
        """Record the result of the task at grid ``index`` (its row gets the spec's columns).

        Args:
            index: The task's grid index (:attr:`tasks`).
            result: ``status``, ``message``, ``attempts``, the flat metrics and the timing
                columns (what :func:`vffasa.sweep.execute_task` returns, plus ``attempts``).
        """
        row = {**param_columns(index, self.specs[index]), **result}
        self._table.add(row)
        self._counts[str(row["status"])] += 1
        self._bar.update(1, ", ".join(f"{k} {v}" for k, v in sorted(self._counts.items())))

    def close(self, *, plots: bool = True, workers: int = 0, backend: str = "local") -> SweepResult:
        """Write the tables in grid order, the summary and the plots; release the directory.

        Args:
            plots: Write ``boxplots.png``.
            workers: Workers that ran the tasks (for the summary).
            backend: Name of what ran them (for the summary).
        """
        if self._closed:
            raise SweepError(f"the sweep in {self.out} is already closed")
        self._closed = True
        out = self.out
        try:
            rows = self._table.close()
            files = [self._table.csv_path, self._table.jsonl_path, out / "sweep.json"]
            if write_parquet(out / "runs.parquet", self._table.columns, rows):
                files.append(out / "runs.parquet")
            wall = time.perf_counter() - self._start
            executed = sum(self._counts.values())
            summary = summarize(rows)
            summary["sweep"] = {
                "executed": executed,
                "skipped": self.skipped,
                "wall_time_s": wall,
                "workers": workers,
                "backend": backend,
                "runs_per_second": executed / wall if wall > 0 else None,
            }
            atomic_write(
                out / "summary.json", json.dumps(summary, indent=1, default=jsonable).encode()
            )
            atomic_write(out / "summary.md", summary_markdown(summary).encode())
            files += [out / "summary.json", out / "summary.md"]
            png = write_boxplots(out / "boxplots.png", rows) if plots and rows else None
            if png is not None:
                files.append(png)
            else:
                (out / "boxplots.png").unlink(missing_ok=True)  # a stale plot would disagree
        finally:
            self._lock.release()
        return SweepResult(
            out=out,
            rows=rows,
            summary=summary,
            executed=executed,
            skipped=self.skipped,
            wall_time_s=wall,
            workers=workers,
            backend=backend,
            files=files,
        )
