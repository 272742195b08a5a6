"""Where a sweep's runs execute: worker processes on this machine, or a Dask cluster.

* ``local`` (:class:`LocalBackend`, the default): worker processes on this machine
  (:class:`concurrent.futures.ProcessPoolExecutor`);
* ``dask`` (:class:`DaskBackend`): a :mod:`dask.distributed` client, connected to an existing
  scheduler or to a :class:`distributed.LocalCluster` started for the sweep. Dask is an optional
  extra: ``pip install "vffasa[dask]"`` (dask, distributed, pyarrow), imported only when used.
"""

from __future__ import annotations

import os
import signal
from collections import deque
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Protocol

from vffasa.errors import UnknownNameError, VFFASAError
from vffasa.experiment import RunSpec
from vffasa.orphans import exit_when_parent_dies
from vffasa.sweep.groups import Unit, group_tasks, run_unit
from vffasa.sweep.lock import close_inherited_locks
from vffasa.sweep.rows import Row, Runner, execute_task, failed_row, run_id

__all__ = [
    "BACKENDS",
    "Backend",
    "BackendError",
    "DaskBackend",
    "LocalBackend",
    "check_backend_arguments",
    "check_workers",
    "make_backend",
    "worker_init",
]

#: Backend names accepted by :func:`make_backend`.
BACKENDS: tuple[str, ...] = ("local", "dask")

_INSTALL_DASK = 'pip install "vffasa[dask]"'

#: ``on_result(index, row)``: called once per finished task.
OnResult = Callable[[int, Row], None]


class BackendError(VFFASAError):
    """A backend that cannot be used: dask not installed, an unreachable scheduler address."""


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


def worker_init() -> None:
    """Initializer of a sweep's worker processes (also of ``reproduce``'s pool).

    Workers ignore SIGINT (the parent decides what an interrupt stops), exit when the parent
    dies, and close the directory locks inherited from it.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides what an interrupt stops
    exit_when_parent_dies()  # no worker outlives a killed sweep
    close_inherited_locks()  # the sweep's directory lock belongs to the sweep, not its workers


def check_workers(workers: int | None) -> None:
    """Check a worker count (None: the CPU count).

    Raises:
        BackendError: Not a positive integer.
    """
    if workers is None:
        return
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise BackendError(f"--workers must be a positive integer, got {workers!r}")


def check_backend_arguments(name: str, workers: int | None, scheduler: str | None) -> None:
    """Check a backend's name and arguments without starting anything.

    Raises:
        UnknownNameError: An unknown backend name.
        BackendError: A bad worker count, or a scheduler given for the local backend.
    """
    if name not in BACKENDS:
        raise UnknownNameError("backend", name, BACKENDS)
    check_workers(workers)
    if name == "local" and scheduler:
        raise BackendError("--scheduler applies to the dask backend (--backend dask)")


class LocalBackend:
    """Worker processes on this machine.

    At most ``workers`` units are in flight, so when a worker process dies the runs that may
    have died with it are exactly those in flight; each is re-run alone in a fresh process, and
    one that kills that process too is reported "failed" (``attempts`` 2). The pool is kept
    between calls of :meth:`run` (a tuner's successive batches reuse its processes and their
    caches).

    With ``branch``, runs that share a prefix (:func:`vffasa.sweep.groups.group_tasks`) are one
    unit, run as one branched simulation in one worker (:mod:`vffasa.sim.branch`); their rows
    are the rows they would have alone. Units are started largest first.

    Args:
        workers: Number of processes (default: the CPU count).
        branch: Run the tasks that share a prefix as one branched simulation.
    """

    name = "local"

    def __init__(self, workers: int | None = None, branch: bool = False) -> None:
        check_workers(workers)
        self.workers = int(workers or os.cpu_count() or 1)
        self.branch = branch
        self._pool: ProcessPoolExecutor | None = None

    def _get_pool(self) -> ProcessPoolExecutor:
        if self._pool is None:
            self._pool = ProcessPoolExecutor(max_workers=self.workers, initializer=worker_init)
        return self._pool

    def _drop_pool(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def run(
        self, tasks: Sequence[tuple[int, RunSpec]], runner: Runner | None, on_result: OnResult
    ) -> None:
        """Execute ``tasks``; see the class docstring for dead workers."""
        units = group_tasks(tasks, self.branch and runner is None)
        units.sort(key=len, reverse=True)  # stable: grid order among units of one size
        pending = deque(units)
        inflight: dict[Future[list[tuple[int, Row]]], Unit] = {}
        try:
            while pending or inflight:
                broken = False
                while pending and len(inflight) < self.workers:
                    unit = pending[0]
                    try:
                        fut = self._get_pool().submit(run_unit, unit, runner)
                    except BrokenProcessPool:
                        broken = True
                        break
                    pending.popleft()
                    inflight[fut] = unit
                if not broken:
                    done, _ = wait(inflight, return_when=FIRST_COMPLETED)
                    broken = any(isinstance(f.exception(), BrokenProcessPool) for f in done)
                if broken:
                    wait(inflight)  # every future of a broken pool completes at once
                    done = set(inflight)
                suspects: list[tuple[int, RunSpec]] = []
                for fut in done:
                    unit = inflight.pop(fut)
                    exc = fut.exception()
                    if isinstance(exc, BrokenProcessPool):
                        suspects.extend(unit)
                    elif exc is not None:
                        for index, _ in unit:
                            on_result(index, failed_row(f"{type(exc).__name__}: {exc}", 1))
                    else:
                        for index, row in fut.result():
                            on_result(index, {**row, "attempts": 1})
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
        with ProcessPoolExecutor(max_workers=1, initializer=worker_init) as pool:
            try:
                return {**pool.submit(execute_task, spec, runner).result(), "attempts": 2}
            except BrokenProcessPool:
                return failed_row("worker process died twice while running this spec", 2)
            except Exception as exc:
                return failed_row(f"{type(exc).__name__}: {exc}", 2)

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
            check_workers(workers)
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
                    preload=["vffasa.sweep.dask_preload"],  # workers end with this process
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
                    row = failed_row(f"worker died {tries} times while running this spec", tries)
                except Exception as exc:
                    row = failed_row(f"{type(exc).__name__}: {exc}", 1)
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
    name: str | Backend = "local",
    workers: int | None = None,
    scheduler: str | None = None,
    branch: bool = False,
) -> Backend:
    """A backend by name ("local" or "dask"), or ``name`` itself if it is already a backend.

    ``branch`` runs tasks that share a prefix as one branched simulation on the local backend
    (:class:`LocalBackend`); the dask backend runs every task alone (its workers run tasks in
    threads, where forking a branch is not safe).

    Raises:
        UnknownNameError: An unknown backend name.
        BackendError: ``scheduler`` given for the local backend; dask missing; a bad address.
    """
    if not isinstance(name, str):
        return name
    if name == "local":
        if scheduler:
            raise BackendError("--scheduler applies to the dask backend (--backend dask)")
        return LocalBackend(workers, branch=branch)
    if name == "dask":
        return DaskBackend(scheduler, workers)
    raise UnknownNameError("backend", name, BACKENDS)


# ---------------------------------------------------------------------------------------------
# The table
