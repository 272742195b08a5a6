"""Monte Carlo sweeps: many seeded runs on this machine or on a Dask cluster, as one table.

A sweep is a list of :class:`vffasa.experiment.RunSpec` — usually the product of a few axes
(:func:`grid`: controllers × noise levels × push magnitudes × any spec field × seeds) — run on a
backend and collected in one table, one row per run:

* ``local`` (:class:`LocalBackend`, the default): worker processes on this machine
  (:class:`concurrent.futures.ProcessPoolExecutor`);
* ``dask`` (:class:`DaskBackend`): a :mod:`dask.distributed` client, connected to an existing
  scheduler or to a :class:`distributed.LocalCluster` started for the sweep. Dask is an optional
  extra: ``pip install "vffasa[dask]"`` (dask, distributed, pyarrow).

:func:`run_sweep` writes into its output directory:

* ``runs.csv`` — the table. Each finished row is appended and flushed at once (the header is
  rewritten, atomically, only when a row brings a column no earlier row had), so an interrupted
  sweep keeps every row it finished; at the end the table is rewritten in grid order, which makes
  it independent of the order rows finished in and of the backend;
* ``rows.jsonl`` — the same rows as typed JSON, one per line, appended and fsynced as rows
  finish: the record ``resume`` reads;
* ``runs.parquet`` — the table again, when :mod:`pyarrow` is installed;
* ``sweep.json`` (the runs), ``summary.json`` and ``summary.md`` (success rate and metric
  distributions per controller, success rate per controller and swept parameter) and
  ``boxplots.png`` (the main metrics per controller).

Columns: ``index`` (position in the grid), ``run_id`` (a hash of the spec, stable across
processes and machines: :func:`run_id`), ``status`` ("ok", "fell", "diverged", "failed"),
``message``, ``attempts``, the spec's fields (dicts and tuples as JSON text), ``push_n`` (the
push's magnitude [N]), the metrics of :func:`vffasa.metrics.run_metrics` flattened with dots
(``push.peak_py_mm``, ``tracking.rmse.roll_deg``, ...; lengths in mm, angles in degrees, times in
s), then the wall-clock columns ``wall_time_s`` and ``worker`` (:data:`TIMING_COLUMNS`; with the
``step_time.*`` metrics they are the only columns that differ between two runs of one spec).

The package, one concept per module: :mod:`~vffasa.sweep.rows` (a run's row and id),
:mod:`~vffasa.sweep.grid` (grids and runs files), :mod:`~vffasa.sweep.backends` (local and Dask),
:mod:`~vffasa.sweep.table` (the row log and the tables), :mod:`~vffasa.sweep.lock` (one sweep
per directory), :mod:`~vffasa.sweep.summary` (summary and plots), :mod:`~vffasa.sweep.parsing`
(the axes' text forms) and :mod:`~vffasa.sweep.run` (:func:`run_sweep`); the ``vffasa sweep``
sub-command is :mod:`vffasa.cli.sweep`.

Failures are rows, not a crashed sweep: a fall or a diverged run has that status; an exception
inside a run (an allocation failure, bad parameters, a bug) is a "failed" row whose message names
the exception. A worker process that dies (killed, out of memory, a crash in native code) costs
its run one retry: on ``local`` the runs it may have been running are re-run one by one in a
fresh process, and a run whose process dies again is recorded "failed"; on ``dask`` the
scheduler re-runs a task lost with its worker (``distributed.scheduler.allowed-failures``, which
the sweep's own local cluster sets to 1) and a task that exhausts it is recorded "failed".
"""

from vffasa.sweep.backends import (
    BACKENDS,
    Backend,
    BackendError,
    DaskBackend,
    LocalBackend,
    make_backend,
    worker_init,
)
from vffasa.sweep.grid import grid, specs_from_file, validate_spec
from vffasa.sweep.parsing import parse_floats, parse_ints, parse_param
from vffasa.sweep.rows import TIMING_COLUMNS, SweepError, execute_task, flatten_metrics, run_id
from vffasa.sweep.run import SweepResult, SweepSession, run_sweep
from vffasa.sweep.summary import KEY_METRICS, summarize, summary_markdown, write_boxplots
from vffasa.sweep.table import read_rows

__all__ = [
    "BACKENDS",
    "KEY_METRICS",
    "TIMING_COLUMNS",
    "Backend",
    "BackendError",
    "DaskBackend",
    "LocalBackend",
    "SweepError",
    "SweepResult",
    "SweepSession",
    "execute_task",
    "flatten_metrics",
    "grid",
    "make_backend",
    "parse_floats",
    "parse_ints",
    "parse_param",
    "read_rows",
    "run_id",
    "run_sweep",
    "specs_from_file",
    "summarize",
    "summary_markdown",
    "validate_spec",
    "worker_init",
    "write_boxplots",
]
