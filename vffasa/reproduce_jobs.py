"""The runs of ``vffasa reproduce`` as one job list: shared between sections, longest first.

``reproduce`` has sections — the main grid under each Table II reading, the crawl, the plant
comparison (rigid vs MuJoCo), the claim map (rigid, and its MuJoCo row), the timing table — and
several of them need the same run: the claim map's μ = 0.5, 100-N, paper-model cell *is* the
main grid's low-noise pinv and QP runs and fault runs; its MuJoCo row at μ = 0.5 *is* the plant
comparison's QP runs. This module runs each distinct run once and hands its result to every
section that asked for it:

* :func:`share_key` is a run's identity up to how it is written: two specs with the same key
  simulate the same thing (the label is a report name; the crawl-only fields do not act
  outside the crawl; the QP's μ is the same whether given or derived from the cone margin;
  neither the cone margin nor the allocator's μ acts on the pseudoinverse).
* :class:`Job` is one run (or the crawl section) with the sections that consume it;
  :func:`add_job` merges a request into the job of its key.
* :func:`run_jobs` runs the jobs on one process pool, the most expensive first
  (:func:`estimate_cost`: a VF-MPC run costs about two rigid VF-FASA runs, a MuJoCo run four),
  so both cores stay busy to the end instead of waiting on one long run started last. Each
  result goes to ``on_result`` as it arrives, which may add jobs: ``reproduce`` draws each
  figure in the pool as soon as the runs it shows are done, not all of them here at the end.

The one duplicate kept on purpose is ``reproduce``'s timing pass (Table III): its ten runs are
main-grid runs, run again serially once the pool is done, because a step timed while another
run computes beside it includes that run's preemptions.
"""

from __future__ import annotations

import heapq
import os
import socket
import time
import traceback
from collections.abc import Callable, Iterable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from vffasa.branched_runs import execute_branched, group_key, simulated_fraction
from vffasa.experiment import DEFAULT_CONE_MARGIN, RunSpec, allocator_mu
from vffasa.sweep import run_id, worker_init

__all__ = [
    "BranchedRuns",
    "Job",
    "JobResult",
    "add_claim_jobs",
    "add_job",
    "estimate_cost",
    "run_claim_group",
    "run_job",
    "run_jobs",
    "share_key",
]

_DEFAULTS = {f.name: f.default for f in fields(RunSpec)}
_CRAWL_ONLY = ("terrain", "slope_deg", "slope_direction", "cycles")
#: Rough CPU cost of a run relative to a rigid VF-FASA run of the same simulated length,
#: measured on the 2-core Xeon here (a 4-s rigid VF-FASA run: ~0.5 s of CPU; VF-MPC with the
#: doubling Riccati solve 0.7–1.4 s; a MuJoCo run ~2.3 s).
_CONTROLLER_COST = {"vf-mpc": 2.0, "vf-mpc-paper": 1.3}
_MUJOCO_COST = 4.0
_OBSERVER_COST = 1.3


def share_key(spec: RunSpec) -> str:
    """A run's identity up to how its spec is written (see the module docstring).

    Two specs with equal keys simulate the same run: the same robot, controller, allocator,
    scenario, plant, noise and seed, with the same parameters in effect.
    """
    changes: dict[str, Any] = {"label": ""}
    if spec.scenario != "crawl":
        changes.update({name: _DEFAULTS[name] for name in _CRAWL_ONLY})
    params = dict(spec.allocator_params)
    if spec.allocator == "qp":
        params.setdefault("mu", allocator_mu(spec.mu, spec.cone_margin))
        params["mu"] = float(params["mu"])
    changes.update(allocator_params=params, cone_margin=DEFAULT_CONE_MARGIN)
    return run_id(replace(spec, **changes))


def estimate_cost(spec: RunSpec) -> float:
    """A run's CPU cost in units of a 4-s rigid VF-FASA run (for scheduling only).

    Proportional to the simulated time (the scenario's 4 s, a crawl's cycles of 2.4 s plus its
    standing, transition and closing phases), times the controller's and the plant's factors.
    """
    if spec.duration is not None:
        seconds = float(spec.duration)
    elif spec.scenario == "crawl":
        seconds = 2.4 * (spec.cycles + 2)
    else:
        seconds = 4.0
    cost = seconds / 4.0 * _CONTROLLER_COST.get(spec.controller, 1.0)
    if spec.controller_params.get("observer"):
        cost *= _OBSERVER_COST
    if spec.plant == "mujoco":
        cost *= _MUJOCO_COST
    return cost


@dataclass
class Job:
    """One run to execute, and who needs its result.

    Attributes:
        key: :func:`share_key` of its spec (or a name, for a job that is no single run).
        fn: Picklable function run in a worker: ``fn(*args)`` returns the result.
        args: Its arguments.
        cost: :func:`estimate_cost` (larger first).
        consumers: What each section needs to know to take the result (opaque here).
        runs: Distinct runs it executes (a branched group, :func:`add_claim_jobs`: several).
    """

    key: str
    fn: Callable[..., Any]
    args: tuple[Any, ...]
    cost: float
    consumers: list[Any] = field(default_factory=list)
    runs: int = 1


def add_job(
    jobs: dict[str, Job],
    key: str,
    consumer: Any,
    fn: Callable[..., Any],
    args: tuple[Any, ...],
    cost: float,
) -> Job:
    """Add a consumer to the job of ``key``; a new key makes a job that runs ``fn(*args)``.

    The first request of a key decides what its job runs: a section that needs more of a run
    than the others (its log, its extra metrics) asks first.

    Args:
        jobs: Jobs by key.
        key: The run's :func:`share_key`.
        consumer: What the section needs to take the result.
        fn: The job's function, if the key is new (picklable, module level).
        args: Its arguments.
        cost: Its :func:`estimate_cost`.

    Returns:
        The job.
    """
    job = jobs.get(key)
    if job is None:
        job = jobs[key] = Job(key, fn, args, cost)
    job.consumers.append(consumer)
    return job


@dataclass(frozen=True)
class BranchedRuns:
    """What a branched group's job returns: each run's metrics (or error) by :func:`share_key`.

    Attributes:
        results: ``share_key → (metrics or None, error or None, wall time of its path [s])``.
    """

    results: dict[str, tuple[dict[str, Any] | None, str | None, float]]

    def metrics(self, spec: RunSpec) -> dict[str, Any]:
        """The run's metrics, or status "failed" with the error."""
        metrics, error, _ = self.results[share_key(spec)]
        return dict(metrics) if metrics is not None else {"status": "failed", "message": error}

    def wall_s(self, spec: RunSpec) -> float:
        """Wall time of the run's own path [s] (its shared prefix included)."""
        return self.results[share_key(spec)][2]


def run_claim_group(specs: tuple[RunSpec, ...]) -> BranchedRuns:
    """A group of claim-map runs as one branched simulation (metrics only, warnings silenced)."""
    results = execute_branched(specs, quiet=True)
    return BranchedRuns(
        {share_key(s): (r.value, r.error, r.wall_s) for s, r in zip(specs, results, strict=True)}
    )


def add_claim_jobs(
    jobs: dict[str, Job],
    requests: Iterable[tuple[Any, RunSpec]],
    fn: Callable[[RunSpec], Any],
    *,
    branch: bool = True,
) -> None:
    """Add runs that need only their metrics, those that share a prefix as branched groups.

    A run another section already asked for (its key in ``jobs``) joins that job. The others
    are grouped by :func:`vffasa.branched_runs.group_key`: a group of several distinct runs is
    one job of :func:`run_claim_group` (its cost the runs' :func:`estimate_cost` times the
    share of plant steps the branch tree simulates), a run alone a job of ``fn(spec)``.

    Args:
        jobs: Jobs by key.
        requests: ``(consumer, spec)`` pairs (a consumer per run, as :func:`add_job`).
        fn: The single-run job function (picklable, module level).
        branch: Group runs that share a prefix (false: every run its own job).
    """
    groups: dict[str, dict[str, list[tuple[Any, RunSpec]]]] = {}
    for consumer, spec in requests:
        key = share_key(spec)
        if key in jobs:
            jobs[key].consumers.append(consumer)
            continue
        group = group_key(spec) if branch else None
        groups.setdefault(group or f"alone:{key}", {}).setdefault(key, []).append((consumer, spec))
    for name, members in groups.items():
        specs = tuple(reqs[0][1] for reqs in members.values())
        consumers = [c for reqs in members.values() for c, _ in reqs]
        if len(specs) == 1:
            job = add_job(
                jobs, share_key(specs[0]), consumers[0], fn, specs, estimate_cost(specs[0])
            )
            job.consumers.extend(consumers[1:])
            continue
        cost = sum(estimate_cost(s) for s in specs) * simulated_fraction(specs)
        key = f"branched:{name}"
        jobs[key] = Job(key, run_claim_group, (specs,), cost, consumers, runs=len(specs))


@dataclass(frozen=True)
class JobResult:
    """What a worker returns for a job.

    Attributes:
        value: ``fn(*args)``, or ``None`` when it raised.
        error: ``None``, or the exception's type, message and where it was raised.
        wall_s: Wall time of the job [s].
        cpu_s: CPU time of the worker process on it [s] (with a branched job's forks).
        worker: ``host:pid`` of the worker.
    """

    value: Any
    error: str | None
    wall_s: float
    cpu_s: float
    worker: str


def run_job(job: Job) -> JobResult:
    """Run one job in this process, as a worker would (timed; an exception becomes ``error``)."""
    return _run(job.fn, job.args)


def _cpu() -> float:
    """CPU time [s] of this process and of its children reaped so far (a branched run's forks)."""
    t = os.times()
    return time.process_time() + t.children_user + t.children_system


def _run(fn: Callable[..., Any], args: tuple[Any, ...]) -> JobResult:
    """Run one job in a worker, timing it; an exception becomes ``error`` (never raised)."""
    c0, t0 = _cpu(), time.perf_counter()
    try:
        value, error = fn(*args), None
    except Exception as exc:
        frame = traceback.extract_tb(exc.__traceback__)[-1] if exc.__traceback__ else None
        where = f" ({Path(frame.filename).name}:{frame.lineno})" if frame else ""
        value, error = None, f"{type(exc).__name__}: {' '.join(str(exc).split())}{where}"
    return JobResult(
        value,
        error,
        time.perf_counter() - t0,
        _cpu() - c0,
        f"{socket.gethostname()}:{os.getpid()}",
    )


def run_jobs(
    jobs: Iterable[Job],
    workers: int,
    on_result: Callable[[Job, JobResult], Iterable[Job] | None],
) -> dict[str, float]:
    """Run every job once, the most expensive first, and pass each result to ``on_result``.

    The jobs wait in a queue ordered by decreasing :attr:`Job.cost`; ``workers`` processes take
    them from its head (one more job than workers is handed to the pool at a time, so a worker
    never waits for this process). ``on_result`` may return more jobs — work that the results
    so far make possible, e.g. a figure of runs that are now all done — which join the queue by
    their cost. With ``workers`` = 1 the jobs run here, in the same order.

    Args:
        jobs: The jobs (each key once).
        workers: Worker processes.
        on_result: Called in this process as each job finishes; returns follow-up jobs or None.

    Returns:
        ``wall_s`` (of the whole list), ``cpu_s`` (summed over the jobs), ``jobs`` (count),
        ``runs`` (the runs they executed: a branched group counts each of its runs),
        ``busy_fraction`` (the jobs' summed wall time over ``workers`` × ``wall_s``: 1 when
        every worker ran a job all the time) and ``tail_s`` (from the moment a worker first
        found nothing left to start, to the end).
    """
    queue: list[tuple[float, int, Job]] = []
    counter = runs = 0

    def push(more: Iterable[Job] | None) -> None:
        nonlocal counter, runs
        for job in more or ():
            heapq.heappush(queue, (-job.cost, counter, job))
            counter += 1
            runs += job.runs

    push(jobs)
    start = time.perf_counter()
    cpu = busy = 0.0
    idle_from: float | None = None  # when a worker first found the queue empty
    if workers <= 1:
        while queue:
            job = heapq.heappop(queue)[2]
            res = _run(job.fn, job.args)
            cpu += res.cpu_s
            busy += res.wall_s
            push(on_result(job, res))
    else:
        with ProcessPoolExecutor(max_workers=workers, initializer=worker_init) as pool:
            inflight: dict[Future[JobResult], Job] = {}
            try:
                while queue or inflight:
                    while queue and len(inflight) <= workers:
                        job = heapq.heappop(queue)[2]
                        inflight[pool.submit(_run, job.fn, job.args)] = job
                    done, _ = wait(inflight, return_when=FIRST_COMPLETED)
                    for fut in done:
                        job = inflight.pop(fut)
                        res = fut.result()
                        cpu += res.cpu_s
                        busy += res.wall_s
                        push(on_result(job, res))
                    if idle_from is None and not queue and len(inflight) < workers:
                        idle_from = time.perf_counter()
            except BaseException:
                for fut in inflight:
                    fut.cancel()
                raise
    end = time.perf_counter()
    wall = end - start
    return {
        "wall_s": wall,
        "cpu_s": cpu,
        "jobs": float(counter),
        "runs": float(runs),
        "busy_fraction": busy / (max(workers, 1) * wall) if wall > 0 else 0.0,
        "tail_s": 0.0 if idle_from is None else end - idle_from,
    }
