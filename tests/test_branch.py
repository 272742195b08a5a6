"""Branched runs (vffasa.sim.branch, vffasa.branched_runs) against the same specs run alone.

The oracle is the independent run: :func:`vffasa.experiment.execute` of each spec by itself.
A branched group must give every spec the same log bit for bit — every array except the
wall-clock ``step_time`` —, the same metadata and the same metrics (but the step-time ones).
"""

from __future__ import annotations

import math
import os
import signal

import numpy as np
import pytest

from vffasa.allocation.base import Weights
from vffasa.branched_runs import execute_branched, group_key, simulated_fraction
from vffasa.errors import ScenarioError
from vffasa.experiment import RunSpec, build_robot, execute
from vffasa.sim.branch import FORK_AVAILABLE, branch_tick, divergence_time, plan
from vffasa.sim.scenarios import make_scenario
from vffasa.sim.schedules import PushSchedule, WeightSchedule
from vffasa.sweep import TIMING_COLUMNS, run_sweep
from vffasa.sweep.groups import group_tasks

pytestmark = pytest.mark.skipif(not FORK_AVAILABLE, reason="branching needs os.fork (POSIX)")

FAULTS = ("paper", "fault-nominal", "fault-leg", "fault-torso")


def _specs(controller, allocator, scenarios, pushes, duration, **kw):
    params = {"mu": 0.5} if allocator == "qp" else {}
    return [
        RunSpec(
            controller,
            allocator,
            sc,
            "low",
            3,
            push_force=(0.0, float(p), 0.0),
            duration=duration,
            allocator_params=params,
            **kw,
        )
        for p in pushes
        for sc in scenarios
    ]


def _keep(run, metrics):
    return run.arrays, run.metadata, metrics


def _no_step_time(metrics):
    return {k: v for k, v in metrics.items() if k != "step_time"}


def _assert_same_as_alone(specs):
    """Every spec's branched result equals its independent run (arrays, metadata, metrics)."""
    results = execute_branched(specs, lambda spec, run, m: _keep(run, m))
    assert [r.index for r in results] == list(range(len(specs)))
    statuses = []
    for spec, res in zip(specs, results, strict=True):
        assert res.error is None, res.error
        arrays, metadata, metrics = res.value
        run, alone = execute(spec)
        assert set(arrays) == set(run.arrays)
        for key, a in run.arrays.items():
            if key == "step_time":
                continue
            b = arrays[key]
            assert a.dtype == b.dtype and a.shape == b.shape, key
            assert np.array_equal(a, b, equal_nan=True), f"{spec.scenario} {spec.push_force}: {key}"
        assert metadata == run.metadata
        assert _no_step_time(metrics) == _no_step_time(alone)
        statuses.append(run.metadata["status"])
    return statuses


def test_vf_fasa_qp_with_observer_nested_push_then_fault():
    """Two pushes × paper and three fault runs: a push branch at 1.0 s, fault branches at 2.0 s."""
    specs = _specs(
        "vf-fasa", "qp", FAULTS, (50, 100), 2.1, controller_params={"observer": "momentum"}
    )
    root = plan([make_scenario(s.scenario, None, s.duration, s.push_force) for s in specs], 0.002)
    assert root.split == 500 and [len(c.leaves) for c in root.children] == [4, 4]
    assert all(c.split == 1000 and len(c.children) == 4 for c in root.children)
    _assert_same_as_alone(specs)


def test_vf_mpc_and_pinv():
    _assert_same_as_alone(_specs("vf-mpc", "qp", ("paper",), (50, 100), 1.3))
    _assert_same_as_alone(
        _specs("vf-fasa", "pinv", ("paper", "fault-torso"), (75,), 2.2, mu=0.7, ideal_contacts=True)
    )


def test_a_continuation_without_weight_ramps_branched_from_one_with_them():
    """The root runs fault-torso (its first spec); paper and fault-leg branch off it at 2.0 s.

    The QP allocator re-equilibrates its ProxSuite problem on a new weights object: the paper
    continuation must keep the object the allocator holds (equal values), as its run alone does.
    """
    specs = _specs("vf-fasa", "qp", ("fault-torso", "fault-leg", "paper"), (100,), 2.6)
    assert plan([make_scenario(s.scenario) for s in specs], 0.002).scenario.name == "fault-torso"
    _assert_same_as_alone(specs)


def test_a_run_that_falls_after_the_branch_point():
    """Pinv, diagonal model, 100 N: fault-leg falls at 2.3 s, after the 2.0-s branch."""
    specs = _specs(
        "vf-fasa",
        "pinv",
        ("paper", "fault-leg"),
        (100,),
        2.35,
        controller_params={"diagonal_inertia": True},
    )
    assert _assert_same_as_alone(specs) == ["ok", "fell"]


def test_runs_that_end_before_their_branch_points():
    """A 0.9-s run never reaches the 1.0-s push branch: each spec still gets its own metadata."""
    specs = _specs("dc-pd", "qp", ("paper", "fault-leg"), (50, 100), 0.9)
    _assert_same_as_alone(specs)


def test_a_branch_that_dies_or_raises_loses_only_its_own_runs():
    """Forked: the 50-N branch, and within it paper (the last continuation stays in its process).

    The 1.1-s runs never reach the 2.0-s fault branch: those continuations fork at the end.
    """
    specs = _specs("mf-pd", "pinv", ("paper", "fault-nominal"), (50, 100), 1.1)

    def finish(spec, run, metrics):
        if spec.push_force[1] == 50.0 and spec.scenario == "paper":
            os.kill(os.getpid(), signal.SIGKILL)  # the 50-N branch's process dies
        if spec.scenario == "fault-nominal" and spec.push_force[1] == 100.0:
            raise RuntimeError("boom in one leaf")
        return metrics["status"]

    res = execute_branched(specs, finish)
    by = {(s.scenario, s.push_force[1]): r for s, r in zip(specs, res, strict=True)}
    assert "died (SIGKILL)" in by["paper", 50.0].error
    assert "RuntimeError: boom in one leaf" in by["fault-nominal", 100.0].error
    for ok in (("fault-nominal", 50.0), ("paper", 100.0)):
        assert by[ok].error is None and by[ok].value == "ok"


def test_divergence_time_against_the_schedules():
    """Before the branch tick the reference, pushes and weights are bitwise equal; at it not."""
    robot = build_robot("crocodile")
    dt = 0.002
    robot_weights = Weights.for_robot(robot)
    scen = [make_scenario(n, robot, None, (0.0, p, 0.0)) for p in (50.0, 100.0) for n in FAULTS]
    for a in scen:
        for b in scen:
            t = divergence_time(a, b)
            if a is b:
                assert math.isinf(t)
                continue
            k = branch_tick(t, dt)
            assert k in (500, 1000)

            def inputs(sc, j):
                ref = sc.reference_function(robot)(j * dt)
                push = PushSchedule(sc, robot).at(j * dt)
                w = WeightSchedule(robot_weights, sc).at(j * dt)
                forces = [f.force.tolist() for f in push]
                return ref.q_d.tolist() + ref.v_d.tolist() + ref.a_d.tolist(), forces, w.as_dict()

            exhaustive = a.name == "paper" and b.name in ("fault-leg", "paper")
            for j in range(k) if exhaustive else (0, k - 1):
                assert inputs(a, j) == inputs(b, j)
            later = [inputs(a, j) != inputs(b, j) for j in range(k, k + 3)]
            assert any(later)


def test_group_key_and_bad_groups():
    a, b = _specs("vf-fasa", "qp", ("paper", "fault-leg"), (50,), 1.0)
    assert group_key(a) == group_key(b) is not None
    assert group_key(RunSpec("vf-fasa", "qp", "crawl")) is None
    assert group_key(RunSpec(plant="mujoco")) is None
    with pytest.raises(ScenarioError, match="differ only"):
        execute_branched([a, RunSpec("mf-pd", duration=1.0)])
    fraction = simulated_fraction(_specs("vf-fasa", "qp", FAULTS, (50, 75, 100), None))
    assert fraction == pytest.approx((1 + 3 * 1 + 12 * 2) / (12 * 4))


def test_a_sweep_resumed_with_part_of_a_group_done(tmp_path):
    """Rows of a branched sweep, done in two goes, equal those of the runs alone."""
    specs = _specs("dc-pd", "pinv", ("paper", "fault-leg"), (50, 100), 1.05)
    assert len(group_tasks(list(enumerate(specs)))) == 1  # one branched unit
    alone = run_sweep(specs, tmp_path / "alone", workers=1, progress=False, plots=False)
    part = run_sweep(
        specs[1:3], tmp_path / "b", workers=1, progress=False, plots=False, branch=True
    )
    assert part.executed == 2
    rest = run_sweep(
        specs,
        tmp_path / "b",
        workers=1,
        progress=False,
        plots=False,
        branch=True,
        resume=True,
        allow_grid_change=True,
    )
    assert (rest.executed, rest.skipped) == (2, 2)

    def strip(row):
        return {
            k: v
            for k, v in row.items()
            if k not in TIMING_COLUMNS and not k.startswith("step_time")
        }

    assert [strip(r) for r in rest.rows] == [strip(r) for r in alone.rows]
