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

Failures are rows, not a crashed sweep: a fall or a diverged run has that status; an exception
inside a run (an allocation failure, bad parameters, a bug) is a "failed" row whose message names
the exception. A worker process that dies (killed, out of memory, a crash in native code) costs
its run one retry: on ``local`` the runs it may have been running are re-run one by one in a
fresh process, and a run whose process dies again is recorded "failed"; on ``dask`` the
scheduler re-runs a task lost with its worker (``distributed.scheduler.allowed-failures``, which
the sweep's own local cluster sets to 1) and a task that exhausts it is recorded "failed".
"""

from __future__ import annotations

import csv
import hashlib
import io
import itertools
import json
import math
import os
import socket
import time
import traceback
from collections import Counter, deque
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from vffasa.errors import UnknownNameError, VFFASAError
from vffasa.experiment import RunSpec
from vffasa.progress import ProgressBar
from vffasa.sim.log import atomic_write

__all__ = [
    "BACKENDS",
    "TIMING_COLUMNS",
    "Backend",
    "BackendError",
    "DaskBackend",
    "LocalBackend",
    "SweepError",
    "SweepResult",
    "execute_task",
    "flatten_metrics",
    "grid",
    "make_backend",
    "read_rows",
    "run_id",
    "run_sweep",
    "specs_from_file",
    "summarize",
    "validate_spec",
]

#: Backend names accepted by :func:`make_backend`.
BACKENDS: tuple[str, ...] = ("local", "dask")

#: Columns that measure wall-clock time or name the process; they (and the ``step_time.*``
#: metrics) differ between two executions of the same spec, every other column does not.
TIMING_COLUMNS: tuple[str, ...] = ("wall_time_s", "worker")

#: Key metrics drawn in ``boxplots.png`` and tabulated in ``summary.md``, when present.
KEY_METRICS: tuple[str, ...] = (
    "standing.rise_time_s",
    "standing.final_pz_mm",
    "push.peak_py_mm",
    "push.recovery_s",
    "push.roll_overshoot_deg",
    "tracking.rmse.roll_deg",
    "tracking.rmse.py_mm",
    "tracking.rmse.pz_mm",
)

_INSTALL_DASK = 'pip install "vffasa[dask]"'
_PARAM_COLUMNS = tuple(f.name for f in fields(RunSpec))
_NULLABLE = frozenset(f.name for f in fields(RunSpec) if f.default is None)
_FIXED_COLUMNS = ("index", "run_id", "status", "message", "attempts", *_PARAM_COLUMNS, "push_n")

Row = dict[str, Any]
Runner = Callable[[RunSpec], Mapping[str, Any]]


class SweepError(VFFASAError):
    """A sweep that cannot be posed: an empty or malformed grid, an unknown field, a bad value."""


class BackendError(VFFASAError):
    """A backend that cannot be used: dask not installed, an unreachable scheduler address."""


# ---------------------------------------------------------------------------------------------
# Specs, ids and rows
# ---------------------------------------------------------------------------------------------


def run_id(spec: RunSpec) -> str:
    """A stable identifier of ``spec``: 16 hex digits of the SHA-256 of its canonical JSON.

    Equal specs have equal ids in any process, on any machine, in any Python session.
    """
    text = json.dumps(spec.as_dict(), sort_keys=True, separators=(",", ":"), default=_jsonable)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _jsonable(x: Any) -> Any:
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
    from vffasa.experiment import execute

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


def _failed(message: str, attempts: int) -> Row:
    return {"status": "failed", "message": message, "attempts": attempts}


def _param_value(value: Any) -> Any:
    """A spec field as a table cell: scalars as they are, containers as canonical JSON."""
    if value is None or isinstance(value, (str, int, float, bool)):
        return value
    return json.dumps(value, sort_keys=True, separators=(",", ":"), default=_jsonable)


def _push_magnitude(spec: RunSpec) -> float | None:
    if spec.push_force is not None:
        return float(np.linalg.norm(spec.push_force))
    from vffasa.sim.scenarios import Push, make_scenario

    try:
        comps = make_scenario(spec.scenario).components
    except VFFASAError:
        return None
    pushes = [c for c in comps if isinstance(c, Push)]
    return float(np.linalg.norm(pushes[0].force)) if pushes else None


def _param_columns(index: int, spec: RunSpec) -> Row:
    row: Row = {"index": index, "run_id": run_id(spec)}
    for name in _PARAM_COLUMNS:
        row[name] = _param_value(getattr(spec, name))
    row["push_n"] = _push_magnitude(spec)
    for prefix, params in (
        ("controller", spec.controller_params),
        ("allocator", spec.allocator_params),
    ):
        for key, value in sorted(params.items()):
            row[f"{prefix}.{key}"] = _param_value(value)
    return row


def _order_columns(keys: Iterable[str]) -> list[str]:
    keys = list(dict.fromkeys(keys))
    fixed = [k for k in _FIXED_COLUMNS if k in keys]
    params = sorted(k for k in keys if _is_param_column(k) and k not in fixed)
    timing = [k for k in TIMING_COLUMNS if k in keys]
    rest = sorted(k for k in keys if k not in fixed and k not in timing and k not in params)
    return fixed + params + rest + timing


def _is_param_column(key: str) -> bool:
    return key in _FIXED_COLUMNS or key.startswith(("controller.", "allocator."))


# ---------------------------------------------------------------------------------------------
# Grids
# ---------------------------------------------------------------------------------------------


def _coerce(name: str, value: Any) -> Any:
    """Check and convert one grid value for the RunSpec field ``name``."""
    if value is None:
        if name in _NULLABLE:
            return None
        raise SweepError(f"{name} cannot be null")
    if name in ("seed",):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer, str, float)):
            raise SweepError(f"{name} must be an integer, got {value!r}")
        try:
            f = float(value)
        except ValueError:
            raise SweepError(f"{name} must be an integer, got {value!r}") from None
        if not f.is_integer():
            raise SweepError(f"{name} must be an integer, got {value!r}")
        return int(f)
    if name in ("mu", "duration"):
        if value is None and name == "duration":
            return None
        try:
            f = float(value)
        except (TypeError, ValueError):
            raise SweepError(f"{name} must be a number, got {value!r}") from None
        if not math.isfinite(f) or f <= 0.0:
            raise SweepError(f"{name} must be a positive finite number, got {value!r}")
        return f
    if name == "push_force":
        if value is None:
            return None
        try:
            vec = tuple(float(x) for x in value)
        except (TypeError, ValueError):
            raise SweepError(f"push_force must be 3 numbers [N], got {value!r}") from None
        if len(vec) != 3 or not all(math.isfinite(x) for x in vec):
            raise SweepError(f"push_force must be 3 finite numbers [N], got {value!r}")
        return vec
    if name in ("controller_params", "allocator_params", "feet"):
        if not isinstance(value, Mapping):
            raise SweepError(f"{name} must be a mapping, got {value!r}")
        return dict(value)
    if name == "torso_joints":
        return None if value is None else tuple(str(x) for x in value)
    return str(value)


def validate_spec(spec: RunSpec) -> None:
    """Check a spec's names (controller, allocator, scenario, noise) and parameters.

    Raises:
        UnknownNameError: An unknown name.
        SweepError: A controller or allocator parameter its class does not accept.
    """
    from vffasa.allocation import ALLOCATORS
    from vffasa.controllers import CONTROLLERS
    from vffasa.sim.noise import NOISE_LEVELS
    from vffasa.sim.scenarios import SCENARIOS

    if spec.controller not in CONTROLLERS:
        raise UnknownNameError("controller", spec.controller, sorted(CONTROLLERS))
    if spec.allocator not in ALLOCATORS:
        raise UnknownNameError("allocator", spec.allocator, sorted(ALLOCATORS))
    if spec.scenario not in SCENARIOS:
        raise UnknownNameError("scenario", spec.scenario, SCENARIOS)
    if spec.noise not in NOISE_LEVELS:
        raise UnknownNameError("noise level", spec.noise, list(NOISE_LEVELS))
    if spec.velocity not in ("true", "filtered"):
        raise UnknownNameError("velocity source", spec.velocity, ["true", "filtered"])
    _check_params("controller", spec.controller, spec.controller_params, CONTROLLERS)
    _check_params("allocator", spec.allocator, spec.allocator_params, ALLOCATORS)


def _check_params(kind: str, name: str, params: Mapping[str, Any], registry: Mapping) -> None:
    import inspect

    sig = inspect.signature(registry[name].__init__).parameters
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in sig.values()):
        return
    accepted = [p for p in sig if p not in ("self", "robot")]
    if "observer" in accepted:  # make_controller builds the observer from its name and K
        accepted.append("observer_bandwidth")
    for key in params:
        if key not in accepted:
            raise SweepError(
                f"{kind} {name!r} has no parameter {key!r}; it accepts: {', '.join(accepted)}"
            )


def grid(
    base: RunSpec | None = None,
    *,
    controllers: Sequence[str] | None = None,
    seeds: Sequence[int] | None = None,
    push: Sequence[float] | None = None,
    controller_model: str = "full",
    poles: Sequence[float] | None = None,
    **axes: Sequence[Any],
) -> list[RunSpec]:
    """The product of axes over a base spec, in a fixed order (the seed varies fastest).

    Args:
        base: Spec every run starts from (default :class:`RunSpec()`).
        controllers: Controller names (default: the base's).
        seeds: Noise seeds (default: the base's).
        push: Lateral push magnitudes [N]; each sets ``push_force = (0, F, 0)``.
        controller_model: "full" (the library default) or "diagonal": the paper's controller model,
            the diagonal of M (``diagonal_inertia=True`` for the controllers that take it).
        poles: VF-FASA poles (applied to the ``vf-fasa`` runs only).
        **axes: Any other RunSpec field → its values (``noise=("low", "high")``, ``mu=(0.3, 0.5)``),
            and ``controller.NAME`` / ``allocator.NAME`` → values of one controller or allocator
            keyword argument (pass them as ``**{"allocator.f_max": (200, 300)}``).

    Returns:
        The specs, without duplicates, each validated (names known, parameters accepted).

    Raises:
        SweepError: An unknown field, an empty axis or a bad value.
        UnknownNameError: An unknown controller, allocator, scenario or noise level.
    """
    from vffasa.paper import CONTROLLER_PARAMS as PAPER_CONTROLLER_PARAMS

    base = base or RunSpec()
    if controller_model not in ("full", "diagonal"):
        raise SweepError(f"controller model must be 'full' or 'diagonal', got {controller_model!r}")
    named: list[tuple[str, Sequence[Any]]] = []
    if controllers is not None:
        named.append(("controller", controllers))
    named.extend(axes.items())
    if push is not None:
        named.append(("push", push))
    if seeds is not None:
        named.append(("seed", seeds))
    for name, values in named:
        if isinstance(values, (str, bytes)) or not isinstance(values, Iterable):
            raise SweepError(f"axis {name!r} must be a list of values, got {values!r}")
    named = [(name, list(values)) for name, values in named]
    for name, values in named:
        if not values:
            raise SweepError(f"axis {name!r} has no values")
        head = name.split(".", 1)[0]
        if name == "push" or (head in ("controller", "allocator") and "." in name):
            continue
        if name not in _PARAM_COLUMNS:
            raise SweepError(
                f"unknown sweep field {name!r}; expected one of: "
                + ", ".join([*_PARAM_COLUMNS, "push", "controller.PARAM", "allocator.PARAM"])
            )
    specs: dict[str, RunSpec] = {}
    for combo in itertools.product(*(values for _, values in named)):
        changes: dict[str, Any] = {}
        c_over: dict[str, Any] = {}
        a_over: dict[str, Any] = {}
        for (name, _), value in zip(named, combo, strict=True):
            if name == "push":
                try:
                    f = float(value)
                except (TypeError, ValueError):
                    raise SweepError(
                        f"push magnitude must be a number [N], got {value!r}"
                    ) from None
                changes["push_force"] = _coerce("push_force", (0.0, f, 0.0))
            elif name.startswith("controller."):
                c_over[name.split(".", 1)[1]] = value
            elif name.startswith("allocator."):
                a_over[name.split(".", 1)[1]] = value
            else:
                changes[name] = _coerce(name, value)
        controller = changes.get("controller", base.controller)
        cparams: dict[str, Any] = {}
        if controller_model == "diagonal":
            cparams.update(PAPER_CONTROLLER_PARAMS.get(controller, {}))
        if poles is not None and controller == "vf-fasa":
            cparams["poles"] = [float(p) for p in poles]
        cparams.update(changes.pop("controller_params", base.controller_params))
        cparams.update(c_over)
        aparams = {**changes.pop("allocator_params", base.allocator_params), **a_over}
        spec = replace(base, **changes, controller_params=cparams, allocator_params=aparams)
        validate_spec(spec)
        specs.setdefault(run_id(spec), spec)
    return list(specs.values())


def specs_from_file(path: str | Path) -> list[RunSpec]:
    """Specs from a JSON file: a list of RunSpec dicts, or ``{"runs": [...]}`` (as ``sweep.json``).

    Raises:
        SweepError: An unreadable file, an unknown field or a bad value.
    """
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, ValueError) as exc:
        raise SweepError(f"cannot read runs file {path}: {exc}") from None
    items = data.get("runs") if isinstance(data, dict) else data
    if not isinstance(items, list) or not items:
        raise SweepError(
            f"runs file {path}: expected a non-empty list of runs or {{'runs': [...]}}"
        )
    out: dict[str, RunSpec] = {}
    for i, item in enumerate(items):
        if not isinstance(item, dict):
            raise SweepError(f"runs file {path}: run {i} is not an object")
        unknown = set(item) - set(_PARAM_COLUMNS)
        if unknown:
            raise SweepError(
                f"runs file {path}: run {i} has unknown fields {sorted(unknown)}; "
                f"expected: {', '.join(_PARAM_COLUMNS)}"
            )
        spec = RunSpec(**{k: _coerce(k, v) for k, v in item.items()})
        validate_spec(spec)
        out.setdefault(run_id(spec), spec)
    return list(out.values())


# ---------------------------------------------------------------------------------------------
# Backends
# ---------------------------------------------------------------------------------------------

OnResult = Callable[[int, Row], None]


class Backend(Protocol):
    """Where runs execute. ``run`` calls ``on_result(index, row)`` once per task, in any order."""

    name: str
    workers: int

    def run(
        self, tasks: Sequence[tuple[int, RunSpec]], runner: Runner | None, on_result: OnResult
    ) -> None:
        """Execute every task; a dead worker's task is retried once, then reported failed."""

    def close(self) -> None:
        """Release the workers."""


def _worker_init() -> None:
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides what an interrupt stops


class LocalBackend:
    """Worker processes on this machine.

    At most ``workers`` runs are in flight, so when a worker process dies the runs that may have
    died with it are exactly those in flight; each is re-run alone in a fresh process, and one
    that kills that process too is reported "failed" (``attempts`` 2). The pool is kept between
    calls of :meth:`run` (a tuner's successive batches reuse its processes and their caches).

    Args:
        workers: Number of processes (default: the CPU count).
    """

    name = "local"

    def __init__(self, workers: int | None = None) -> None:
        if workers is not None and (int(workers) != workers or workers < 1):
            raise BackendError(f"workers must be a positive integer, got {workers!r}")
        self.workers = int(workers or os.cpu_count() or 1)
        self._pool: ProcessPoolExecutor | None = None

    def _get_pool(self) -> ProcessPoolExecutor:
        if self._pool is None:
            self._pool = ProcessPoolExecutor(max_workers=self.workers, initializer=_worker_init)
        return self._pool

    def _drop_pool(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def run(
        self, tasks: Sequence[tuple[int, RunSpec]], runner: Runner | None, on_result: OnResult
    ) -> None:
        """Execute ``tasks``; see the class docstring for dead workers."""
        pending = deque(tasks)
        inflight: dict[Future[Row], tuple[int, RunSpec]] = {}
        try:
            while pending or inflight:
                broken = False
                while pending and len(inflight) < self.workers:
                    index, spec = pending[0]
                    try:
                        fut = self._get_pool().submit(execute_task, spec, runner)
                    except BrokenProcessPool:
                        broken = True
                        break
                    pending.popleft()
                    inflight[fut] = (index, spec)
                if not broken:
                    done, _ = wait(inflight, return_when=FIRST_COMPLETED)
                    broken = any(isinstance(f.exception(), BrokenProcessPool) for f in done)
                if broken:
                    wait(inflight)  # every future of a broken pool completes at once
                    done = set(inflight)
                suspects: list[tuple[int, RunSpec]] = []
                for fut in done:
                    index, spec = inflight.pop(fut)
                    exc = fut.exception()
                    if isinstance(exc, BrokenProcessPool):
                        suspects.append((index, spec))
                    elif exc is not None:
                        on_result(index, _failed(f"{type(exc).__name__}: {exc}", 1))
                    else:
                        on_result(index, {**fut.result(), "attempts": 1})
                if broken:
                    self._drop_pool()
                    for index, spec in sorted(suspects, key=lambda t: t[0]):
                        on_result(index, self._run_alone(spec, runner))
        except BaseException:
            for fut in inflight:
                fut.cancel()
            self._drop_pool()
            raise

    def _run_alone(self, spec: RunSpec, runner: Runner | None) -> Row:
        with ProcessPoolExecutor(max_workers=1, initializer=_worker_init) as pool:
            try:
                return {**pool.submit(execute_task, spec, runner).result(), "attempts": 2}
            except BrokenProcessPool:
                return _failed("worker process died twice while running this spec", 2)
            except Exception as exc:
                return _failed(f"{type(exc).__name__}: {exc}", 2)

    def close(self) -> None:
        """Shut the worker processes down."""
        self._drop_pool()

    def __enter__(self) -> LocalBackend:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _import_distributed() -> Any:
    try:
        import distributed
    except ImportError:
        raise BackendError(
            f"the dask backend needs dask and distributed: {_INSTALL_DASK}"
        ) from None
    return distributed


def _check_address(address: str) -> None:
    from distributed.comm import parse_address

    try:
        scheme, loc = parse_address(address)
    except (ValueError, TypeError) as exc:
        raise BackendError(f"bad scheduler address {address!r}: {exc}") from None
    if scheme in ("tcp", "tls", "ws", "wss") and (":" not in loc or not loc.rsplit(":", 1)[1]):
        raise BackendError(
            f"bad scheduler address {address!r}: expected e.g. tcp://HOST:8786 (host and port)"
        )


class DaskBackend:
    """A :mod:`dask.distributed` client: an existing scheduler, or a local cluster of processes.

    The local cluster has ``workers`` single-threaded worker processes, at most one task each at
    a time (``worker-saturation`` 1.0), and re-runs a task once after its worker died
    (``allowed-failures`` 1). On an existing cluster its own configuration decides how often a
    task lost with a worker is re-run before it is reported "failed".

    Args:
        scheduler: Scheduler address (``tcp://host:8786``); None starts a local cluster.
        workers: Worker processes of the local cluster (default: the CPU count).
        timeout: Seconds to wait for the scheduler.

    Raises:
        BackendError: dask/distributed not installed, a malformed or unreachable address.
    """

    name = "dask"

    def __init__(
        self, scheduler: str | None = None, workers: int | None = None, timeout: float = 10.0
    ) -> None:
        distributed = _import_distributed()
        import dask

        self._cluster = None
        if scheduler:
            _check_address(scheduler)
            try:
                self.client = distributed.Client(scheduler, timeout=timeout)
            except (OSError, TimeoutError, ValueError) as exc:
                raise BackendError(f"cannot connect to scheduler {scheduler}: {exc}") from None
        else:
            if workers is not None and (int(workers) != workers or workers < 1):
                raise BackendError(f"workers must be a positive integer, got {workers!r}")
            config = {
                "distributed.scheduler.allowed-failures": 1,
                "distributed.scheduler.worker-saturation": 1.0,
            }
            with dask.config.set(config):
                self._cluster = distributed.LocalCluster(
                    n_workers=int(workers or os.cpu_count() or 1),
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=None,
                )
                self.client = distributed.Client(self._cluster)
        self.workers = max(1, sum(self.client.nthreads().values()))

    def run(
        self, tasks: Sequence[tuple[int, RunSpec]], runner: Runner | None, on_result: OnResult
    ) -> None:
        """Execute ``tasks``; a task lost with its worker is re-run by the scheduler."""
        from distributed import as_completed
        from distributed.scheduler import KilledWorker

        futures = {}
        nonce = os.urandom(4).hex()
        for index, spec in tasks:
            key = f"vffasa-run-{run_id(spec)}-{nonce}-{index}"
            fut = self.client.submit(execute_task, spec, runner, key=key, pure=False, retries=0)
            futures[fut] = index
        try:
            for fut in as_completed(futures):
                index = futures[fut]
                try:
                    row: Row = {**fut.result(), "attempts": 1 + self._deaths(fut.key)}
                except KilledWorker as exc:
                    tries = getattr(exc, "allowed_failures", 0) + 1
                    row = _failed(f"worker died {tries} times while running this spec", tries)
                except Exception as exc:
                    row = _failed(f"{type(exc).__name__}: {exc}", 1)
                fut.release()
                on_result(index, row)
        except BaseException:
            self.client.cancel(list(futures))
            raise

    def _deaths(self, key: str) -> int:
        """How many workers died running ``key`` (the scheduler's count; 0 when unknown)."""

        def count(dask_scheduler: Any, key: str = key) -> int:
            ts = dask_scheduler.tasks.get(key)
            return int(ts.suspicious) if ts is not None else 0

        try:
            return int(self.client.run_on_scheduler(count))
        except Exception:
            return 0

    def close(self) -> None:
        """Close the client and the local cluster, if this backend started one."""
        self.client.close()
        if self._cluster is not None:
            self._cluster.close()

    def __enter__(self) -> DaskBackend:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def make_backend(
    name: str | Backend = "local", workers: int | None = None, scheduler: str | None = None
) -> Backend:
    """A backend by name ("local" or "dask"), or ``name`` itself if it is already a backend.

    Raises:
        UnknownNameError: An unknown backend name.
        BackendError: ``scheduler`` given for the local backend; dask missing; a bad address.
    """
    if not isinstance(name, str):
        return name
    if name == "local":
        if scheduler:
            raise BackendError("--scheduler applies to the dask backend (--backend dask)")
        return LocalBackend(workers)
    if name == "dask":
        return DaskBackend(scheduler, workers)
    raise UnknownNameError("backend", name, BACKENDS)


# ---------------------------------------------------------------------------------------------
# The table
# ---------------------------------------------------------------------------------------------


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else str(value)
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value)


def _csv_bytes(columns: Sequence[str], rows: Iterable[Row]) -> bytes:
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(columns)
    for row in rows:
        writer.writerow([_cell(row.get(c)) for c in columns])
    return buf.getvalue().encode()


class _Table:
    """``runs.csv`` (append per row, header extended by an atomic rewrite) and ``rows.jsonl``."""

    def __init__(self, out: Path, rows: Mapping[int, Row]) -> None:
        self.csv_path = out / "runs.csv"
        self.jsonl_path = out / "rows.jsonl"
        self.rows: dict[int, Row] = dict(rows)
        self.columns = _order_columns(k for r in self.rows.values() for k in r)
        atomic_write(self.csv_path, _csv_bytes(self.columns, self._ordered()))
        self._csv = open(self.csv_path, "a", newline="")  # noqa: SIM115 - closed in close()
        self._jsonl = open(self.jsonl_path, "a")  # noqa: SIM115

    def _ordered(self) -> list[Row]:
        return [self.rows[i] for i in sorted(self.rows)]

    def add(self, row: Row) -> None:
        self.rows[int(row["index"])] = row
        self._jsonl.write(json.dumps(row, default=_jsonable, allow_nan=True) + "\n")
        self._jsonl.flush()
        os.fsync(self._jsonl.fileno())
        if set(row) - set(self.columns):
            self.columns = _order_columns([*self.columns, *row])
            self._csv.close()
            atomic_write(self.csv_path, _csv_bytes(self.columns, self._ordered()))
            self._csv = open(self.csv_path, "a", newline="")  # noqa: SIM115
        else:
            csv.writer(self._csv, lineterminator="\n").writerow(
                [_cell(row.get(c)) for c in self.columns]
            )
            self._csv.flush()

    def close(self) -> None:
        self._csv.close()
        self._jsonl.close()
        atomic_write(self.csv_path, _csv_bytes(self.columns, self._ordered()))


def read_rows(path: str | Path) -> list[Row]:
    """The rows of a sweep, from its ``rows.jsonl`` (or the directory holding it).

    A line cut short by an interruption is skipped; a run recorded twice keeps its last row.
    Rows are returned in grid order.
    """
    path = Path(path)
    if path.is_dir():
        path = path / "rows.jsonl"
    rows: dict[str, Row] = {}
    if not path.exists():
        return []
    for line in path.read_text().splitlines():
        try:
            row = json.loads(line)
        except ValueError:
            continue
        if isinstance(row, dict) and "run_id" in row:
            rows[row["run_id"]] = row
    return sorted(rows.values(), key=lambda r: int(r.get("index", 0)))


def _write_parquet(path: Path, columns: Sequence[str], rows: Sequence[Row]) -> bool:
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return False
    data = {}
    for c in columns:
        values = [r.get(c) for r in rows]
        kinds = {type(v) for v in values if v is not None}
        if kinds <= {int, float} and float in kinds:
            values = [None if v is None else float(v) for v in values]
        elif len(kinds) > 1:
            values = [None if v is None else _cell(v) for v in values]
        data[c] = values
    buf = pa.BufferOutputStream()
    pq.write_table(pa.table(data), buf)
    atomic_write(path, buf.getvalue().to_pybytes())
    return True


# ---------------------------------------------------------------------------------------------
# Summary and plots
# ---------------------------------------------------------------------------------------------


def _group(row: Row) -> str:
    return str(row.get("label") or row.get("controller"))


def _numeric(values: Iterable[Any]) -> np.ndarray:
    out = [
        float(v)
        for v in values
        if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
    ]
    return np.asarray(out, dtype=float)


def _distribution(values: Sequence[Any]) -> dict[str, float | int | None]:
    x = _numeric(values)
    if x.size == 0:
        return {"n": 0, "undefined": len(values)}
    return {
        "n": int(x.size),
        "undefined": len(values) - int(x.size),
        "mean": float(np.mean(x)),
        "std": float(np.std(x, ddof=1)) if x.size > 1 else 0.0,
        "min": float(np.min(x)),
        "p5": float(np.percentile(x, 5)),
        "median": float(np.median(x)),
        "p95": float(np.percentile(x, 95)),
        "max": float(np.max(x)),
    }


_CONTAINER_COLUMNS = {
    "controller_params",
    "allocator_params",
    "push_force",
    "feet",
    "torso_joints",
    "controller.poles",
}
_NOT_SWEPT = {"index", "run_id", "status", "message", "attempts", "seed", "controller", "label"}


def summarize(rows: Sequence[Row]) -> dict[str, Any]:
    """Success rate and metric distributions per controller, success rate per swept parameter.

    A run succeeds when its status is "ok" (it did not fall, diverge or fail). Metric
    distributions (n, mean, std, min, 5th percentile, median, 95th percentile, max) are over the
    successful runs; ``undefined`` counts those where the metric has no value (a time never
    reached). Controllers are grouped by label when a run has one.

    Returns:
        ``{"runs", "status", "success_rate", "controllers": {name: {...}}, "by_parameter":
        {column: {controller: {value: rate}}}}``.
    """
    groups: dict[str, list[Row]] = {}
    for row in rows:
        groups.setdefault(_group(row), []).append(row)
    metric_cols = sorted(
        {
            k
            for r in rows
            for k, v in r.items()
            if not _is_param_column(k)
            and k not in TIMING_COLUMNS
            and isinstance(v, (int, float, type(None)))
        }
    )
    controllers: dict[str, Any] = {}
    for name, members in groups.items():
        ok = [r for r in members if r.get("status") == "ok"]
        controllers[name] = {
            "runs": len(members),
            "success_rate": len(ok) / len(members),
            "status": dict(Counter(str(r.get("status")) for r in members)),
            "metrics": {c: _distribution([r.get(c) for r in ok]) for c in metric_cols},
        }
    by_parameter: dict[str, Any] = {}
    param_cols = [c for c in _order_columns(k for r in rows for k in r) if _is_param_column(c)]
    for col in param_cols:
        if col in _NOT_SWEPT or col in _CONTAINER_COLUMNS:
            continue
        if len({_cell(r.get(col)) for r in rows}) < 2:
            continue
        table: dict[str, dict[str, float]] = {}
        for name, members in groups.items():
            cells: dict[str, list[bool]] = {}
            for r in members:
                cells.setdefault(_cell(r.get(col)) or "unset", []).append(r.get("status") == "ok")
            table[name] = {k: sum(v) / len(v) for k, v in sorted(cells.items(), key=_sort_key)}
        by_parameter[col] = table
    n_ok = sum(1 for r in rows if r.get("status") == "ok")
    return {
        "runs": len(rows),
        "status": dict(Counter(str(r.get("status")) for r in rows)),
        "success_rate": n_ok / len(rows) if rows else None,
        "controllers": controllers,
        "by_parameter": by_parameter,
    }


def _sort_key(item: tuple[str, Any]) -> tuple[int, float, str]:
    try:
        return (0, float(item[0]), "")
    except ValueError:
        return (1, 0.0, item[0])


def _fmt(x: float | int | None, digits: int = 3) -> str:
    return "–" if x is None else f"{x:.{digits}g}"


def summary_markdown(summary: Mapping[str, Any], title: str = "Sweep summary") -> str:
    """``summary.md``: the tables of :func:`summarize` as Markdown."""
    lines = [f"# {title}", ""]
    lines.append(
        f"{summary['runs']} runs; status: "
        + ", ".join(f"{k} {v}" for k, v in sorted(summary["status"].items()))
        + ". A run succeeds when its status is ok (no fall, no divergence, no failure); metric "
        "distributions are over the successful runs (lengths in mm, angles in degrees, times in s)."
    )
    lines += ["", "## Success rate per controller", ""]
    lines += [
        "| controller | runs | success | ok | fell | diverged | failed |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, c in summary["controllers"].items():
        st = c["status"]
        lines.append(
            f"| {name} | {c['runs']} | {100 * c['success_rate']:.1f} % | {st.get('ok', 0)} | "
            f"{st.get('fell', 0)} | {st.get('diverged', 0)} | {st.get('failed', 0)} |"
        )
    for col, table in summary["by_parameter"].items():
        values = list(dict.fromkeys(v for t in table.values() for v in t))
        lines += ["", f"## Success rate per controller and {col}", ""]
        lines.append(f"| controller | {' | '.join(f'{col} = {v}' for v in values)} |")
        lines.append("|---" * (len(values) + 1) + "|")
        for name, t in table.items():
            cells = [f"{100 * t[v]:.0f} %" if v in t else "–" for v in values]
            lines.append(f"| {name} | {' | '.join(cells)} |")
    lines += ["", "## Metrics of the successful runs: mean ± std, median [p5, p95]", ""]
    names = list(summary["controllers"])
    metrics = [
        m
        for m in KEY_METRICS
        if any(summary["controllers"][n]["metrics"].get(m, {}).get("n") for n in names)
    ]
    lines.append(f"| metric | {' | '.join(names)} |")
    lines.append("|---" * (len(names) + 1) + "|")
    for m in metrics:
        cells = []
        for n in names:
            d = summary["controllers"][n]["metrics"].get(m, {})
            if not d.get("n"):
                cells.append("–")
                continue
            extra = f" ({d['undefined']} undefined)" if d.get("undefined") else ""
            cells.append(
                f"{_fmt(d['mean'])} ± {_fmt(d['std'], 2)}, {_fmt(d['median'])} "
                f"[{_fmt(d['p5'])}, {_fmt(d['p95'])}]{extra}"
            )
        lines.append(f"| {m} | {' | '.join(cells)} |")
    return "\n".join(lines) + "\n"


def write_boxplots(path: str | Path, rows: Sequence[Row]) -> Path | None:
    """Box plots of :data:`KEY_METRICS` per controller over the successful runs (atomic PNG).

    Returns:
        The path, or None when no successful run has any of the metrics.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    ok = [r for r in rows if r.get("status") == "ok"]
    names = list(dict.fromkeys(_group(r) for r in rows))
    metrics = [m for m in KEY_METRICS if any(_numeric([r.get(m)]).size for r in ok)]
    if not metrics:
        return None
    ncol = min(4, len(metrics))
    nrow = math.ceil(len(metrics) / ncol)
    fig = Figure(figsize=(3.2 * ncol, 2.8 * nrow), layout="constrained")
    FigureCanvasAgg(fig)
    for i, metric in enumerate(metrics):
        ax = fig.add_subplot(nrow, ncol, i + 1)
        data = [_numeric(r.get(metric) for r in ok if _group(r) == n) for n in names]
        shown = [(n, d) for n, d in zip(names, data, strict=True) if d.size]
        ax.boxplot([d for _, d in shown], tick_labels=[n for n, _ in shown], showfliers=True)
        ax.set_title(metric, fontsize=9)
        ax.tick_params(axis="x", labelrotation=30, labelsize=8)
        ax.tick_params(axis="y", labelsize=8)
        ax.grid(True, axis="y", alpha=0.3)
    fig.suptitle(f"{len(ok)} successful runs of {len(rows)}", fontsize=10)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    atomic_write(path, buf.getvalue())
    return Path(path)


# ---------------------------------------------------------------------------------------------
# The sweep
# ---------------------------------------------------------------------------------------------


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
        json.dumps({"runs": [s.as_dict() for s in ordered]}, indent=1, default=_jsonable).encode(),
    )
    tasks = [(i, s) for i, s in enumerate(ordered) if i not in done]
    start = time.perf_counter()
    own_backend = isinstance(backend, str)
    table = _Table(out, done)
    bar = ProgressBar(len(tasks), label="sweep", enabled=progress and bool(tasks))
    counts: Counter[str] = Counter()

    def on_result(index: int, result: Row) -> None:
        row = {**_param_columns(index, ordered[index]), **result}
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
        if _write_parquet(out / "runs.parquet", table.columns, rows):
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
    atomic_write(out / "summary.json", json.dumps(summary, indent=1, default=_jsonable).encode())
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


# ---------------------------------------------------------------------------------------------
# Command line
# ---------------------------------------------------------------------------------------------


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
