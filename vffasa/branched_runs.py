"""Runs that share a prefix, executed as one branched simulation (:mod:`vffasa.sim.branch`).

The claim map (:mod:`vffasa.claim_map`) runs, for each controller, allocator, controller model,
plant friction and seed, the ``paper`` scenario and the three ``fault-*`` scenarios at three push
magnitudes: twelve runs (three for the baselines, which only run ``paper``) that are the same
run until the push starts at 1.0 s, and four of them the same until 2.0 s. :func:`group_key`
says which specs can be branched from one another — every field equal but the scenario's name,
the push force and the label, on the rigid plant, outside the crawl — and
:func:`execute_branched` simulates such a group once along its branch tree and returns one
result per spec, **bit-identical to** :func:`vffasa.experiment.execute` **of each spec alone**
(every log array but the wall-clock ``step_time``, the metadata, hence the metrics; the tests
compare them). Where ``os.fork`` is missing it runs each spec alone, with the same results.

Each result is a :class:`vffasa.sim.branch.LeafResult`: an exception in one branch, or a branch
process that dies, fails that branch's runs only; an exception in the shared prefix fails the
runs below it, which is what each of them alone would have done.
"""

from __future__ import annotations

import json
import time
import traceback
import warnings
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from vffasa.errors import ScenarioError
from vffasa.experiment import RunSpec, build_parts, build_scenario, execute, simulate_options
from vffasa.metrics import run_metrics
from vffasa.sim import Run, simulate
from vffasa.sim.branch import FORK_AVAILABLE, Brancher, LeafResult, plan
from vffasa.sim.scenarios import SCENARIOS, make_scenario

__all__ = ["Finish", "execute_branched", "group_key", "simulated_fraction"]

#: ``finish(spec, run, metrics)`` → the (picklable) value a branched run returns.
Finish = Callable[[RunSpec, Run, dict[str, Any]], Any]
_BRANCHABLE = frozenset(s for s in SCENARIOS if s != "crawl")


def group_key(spec: RunSpec) -> str | None:
    """The key of the specs ``spec`` can share a branched simulation with (None: none).

    Specs with one key are equal but for the scenario's name, the push force and the label; a
    MuJoCo run or a crawl is never branched (None).
    """
    if spec.plant != "rigid" or spec.scenario not in _BRANCHABLE:
        return None
    common = replace(spec, scenario="paper", push_force=None, label="").as_dict()
    return json.dumps(common, sort_keys=True, default=list)


def _metrics(spec: RunSpec, run: Run, metrics: dict[str, Any]) -> dict[str, Any]:
    return metrics


def _error(exc: BaseException) -> str:
    """The exception, and where it was raised (as :func:`vffasa.sweep.execute_task` writes it)."""
    frame = traceback.extract_tb(exc.__traceback__)[-1] if exc.__traceback__ else None
    where = f" ({Path(frame.filename).name}:{frame.lineno})" if frame else ""
    return f"{type(exc).__name__}: {' '.join(str(exc).split())}{where}"


def execute_branched(
    specs: Sequence[RunSpec], finish: Finish | None = None, *, quiet: bool = False
) -> list[LeafResult]:
    """Simulate specs of one :func:`group_key` as one branch tree; one result per spec.

    Args:
        specs: The runs (one group key).
        finish: ``finish(spec, run, metrics)`` → each result's value, computed in the process
            that ran it (default: the metrics of :func:`vffasa.metrics.run_metrics`).
        quiet: Silence warnings (as the claim map's runs do).

    Returns:
        One :class:`LeafResult` per spec, in the order of ``specs`` (``index`` is the position).

    Raises:
        ScenarioError: Specs of different group keys, or none.
    """
    if not specs:
        raise ScenarioError("execute_branched: no specs")
    keys = {group_key(s) for s in specs}
    if len(keys) != 1 or None in keys:
        raise ScenarioError(
            "execute_branched: the specs must differ only in scenario, push force and label, on "
            f"the rigid plant outside the crawl (got {len(keys)} groups)"
        )
    finish = finish or _metrics
    with warnings.catch_warnings():
        if quiet:
            warnings.simplefilter("ignore")
        if not FORK_AVAILABLE or len(specs) == 1:
            out = [_alone(i, s, finish) for i, s in enumerate(specs)]
        else:
            out = _branched(specs, finish)
    return sorted(out, key=lambda r: r.index)


def _alone(index: int, spec: RunSpec, finish: Finish) -> LeafResult:
    c0, t0 = time.process_time(), time.perf_counter()
    try:
        run, metrics = execute(spec)
        value, error = finish(spec, run, metrics), None
    except Exception as exc:
        value, error = None, _error(exc)
    return LeafResult(index, value, error, time.perf_counter() - t0, time.process_time() - c0)


def _branched(specs: Sequence[RunSpec], finish: Finish) -> list[LeafResult]:
    brancher: Brancher | None = None
    results: list[LeafResult] = []
    try:
        try:
            spec0 = specs[0]
            robot, controller, allocator = build_parts(spec0)
            scenarios = [build_scenario(s, robot) for s in specs]
            brancher = Brancher(plan(scenarios, 0.002))
            run = simulate(
                robot,
                controller,
                allocator,
                brancher.root.scenario,
                branch=brancher,
                **simulate_options(spec0),
            )
        except Exception as exc:  # in the shared part: every run below it fails alike
            mine = brancher.node.leaves if brancher is not None else range(len(specs))
            wall, cpu = brancher.path_times() if brancher is not None else (0.0, 0.0)
            results = [LeafResult(i, None, _error(exc), wall, cpu) for i in mine]
        else:
            for i in brancher.node.leaves:
                results.append(_leaf(i, specs[i], run, finish, brancher))
    finally:
        if brancher is not None and brancher.is_child:
            brancher.deliver(results)  # ends this branch's process; never returns
    return results if brancher is None else [*brancher.collected, *results]


def _leaf(index: int, spec: RunSpec, run: Run, finish: Finish, brancher: Brancher) -> LeafResult:
    """One leaf's result: the run with its spec's metadata, its metrics, ``finish``."""
    try:
        leaf = Run(arrays=dict(run.arrays), metadata=dict(run.metadata))
        leaf.metadata["spec"] = spec.as_dict()
        value, error = finish(spec, leaf, run_metrics(leaf)), None
    except Exception as exc:
        value, error = None, _error(exc)
    wall, cpu = brancher.path_times()
    return LeafResult(index, value, error, wall, cpu)


def simulated_fraction(specs: Sequence[RunSpec], dt: float = 0.002) -> float:
    """Simulated plant steps of a branched group over those of its runs alone (≤ 1).

    For scheduling: built from the scenarios without a robot (the robot scales lengths and
    forces alike across a group, not the times at which its scenarios diverge).
    """
    try:
        scenarios = [make_scenario(s.scenario, None, s.duration, s.push_force) for s in specs]
    except Exception:
        return 1.0
    n = round(scenarios[0].duration / dt)
    return plan(scenarios, dt).simulated_steps(n) / (n * len(specs))
