"""reproduce's job list: what counts as the same run, and the order runs are started in."""

from __future__ import annotations

import os

import pytest

from vffasa.experiment import RunSpec, execute
from vffasa.reproduce_jobs import Job, add_job, estimate_cost, run_jobs, share_key


def _drop_timing(metrics: dict) -> dict:
    return {k: v for k, v in metrics.items() if k != "step_time"}


def test_specs_with_one_share_key_simulate_the_same_run() -> None:
    """The oracle is the simulation: two writings of one run give identical metrics."""
    a = RunSpec(
        "vf-fasa",
        "qp",
        "paper",
        "low",
        3,
        controller_params={"diagonal_inertia": True},
        cone_margin=0.0,
        duration=0.4,
        push_force=(0.0, 100.0, 0.0),
        label="vf-fasa-full-m",
    )
    b = RunSpec(
        "vf-fasa",
        "qp",
        "paper",
        "low",
        3,
        controller_params={"diagonal_inertia": True},
        allocator_params={"mu": 0.5},  # what cone margin 0 gives on mu = 0.5
        cycles=2,  # not a crawl: no effect
        duration=0.4,
        push_force=(0.0, 100.0, 0.0),
    )
    assert share_key(a) == share_key(b)
    ma, mb = execute(a)[1], execute(b)[1]
    assert _drop_timing(ma) == _drop_timing(mb)
    # What does act gives another key: the allocator's mu, the plant's mu, the seed, the model.
    for other in (
        RunSpec(**{**b.as_dict(), "allocator_params": {"mu": 0.45}}),
        RunSpec(**{**a.as_dict(), "cone_margin": 0.1}),
        RunSpec(**{**a.as_dict(), "mu": 0.7}),
        RunSpec(**{**a.as_dict(), "seed": 4}),
        RunSpec(**{**a.as_dict(), "controller_params": {}}),
        RunSpec(**{**a.as_dict(), "plant": "mujoco"}),
    ):
        assert share_key(other) != share_key(a)
    # The crawl's own fields matter on a crawl.
    crawl = RunSpec("vf-fasa", "qp", "crawl", cycles=2)
    assert share_key(crawl) != share_key(RunSpec("vf-fasa", "qp", "crawl", cycles=3))
    # On the pseudoinverse neither the cone margin nor the QP's mu acts.
    pinv = RunSpec("vf-fasa", "pinv", "paper", duration=0.4)
    assert share_key(pinv) == share_key(
        RunSpec("vf-fasa", "pinv", "paper", duration=0.4, cone_margin=0.0)
    )


def test_cost_puts_mujoco_and_vf_mpc_before_rigid_pd_runs() -> None:
    rigid = estimate_cost(RunSpec("mf-pd", "qp", "paper"))
    assert estimate_cost(RunSpec("vf-mpc", "qp", "paper")) > 1.5 * rigid
    assert estimate_cost(RunSpec("vf-fasa", "qp", "paper", plant="mujoco")) > 2 * rigid
    assert estimate_cost(RunSpec("vf-fasa", "qp", "paper", duration=1.0)) == pytest.approx(
        rigid / 4
    )


def _value(x: int) -> int:
    if x < 0:
        raise ValueError(f"negative {x}")
    return 10 * x


def _pid(_: int) -> int:
    return os.getpid()


def test_jobs_run_once_longest_first_and_follow_ups_join_by_cost() -> None:
    jobs: dict[str, Job] = {}
    for key, cost in (("a", 1.0), ("b", 5.0), ("c", 3.0)):
        add_job(jobs, key, f"first {key}", _value, (int(cost),), cost)
    add_job(jobs, "b", "second b", _value, (99,), 99.0)  # shared: the first request's job runs
    assert jobs["b"].consumers == ["first b", "second b"] and jobs["b"].args == (5,)
    order: list[str] = []

    def on_result(job, res):
        order.append(job.key)
        if job.key == "b":  # a follow-up cheaper than c, dearer than a; and a failing one
            return [Job("d", _value, (2,), 2.0), Job("e", _value, (-1,), 0.5)]
        return None

    seen = {}

    def record(job, res):
        seen[job.key] = res
        return on_result(job, res)

    summary = run_jobs(jobs.values(), 1, record)
    assert order == ["b", "c", "d", "a", "e"]
    assert summary["jobs"] == 5 and seen["b"].value == 50 and seen["b"].error is None
    assert seen["e"].value is None and "ValueError: negative -1" in seen["e"].error


def test_pool_runs_every_job_in_worker_processes() -> None:
    jobs = [Job(str(i), _pid, (i,), float(i)) for i in range(8)]
    pids = {}
    summary = run_jobs(jobs, 2, lambda job, res: pids.__setitem__(job.key, res.value))
    assert sorted(pids) == sorted(j.key for j in jobs) and summary["jobs"] == 8
    assert os.getpid() not in pids.values()


def _claim_fn(spec: RunSpec) -> tuple[RunSpec, dict]:
    return spec, execute(spec)[1]


def test_claim_runs_that_share_a_prefix_become_one_branched_job() -> None:
    """A run another section asked for joins its job; the rest of its group is one branched job
    whose per-run metrics equal each run alone; a MuJoCo run stays alone."""
    from vffasa.reproduce_jobs import BranchedRuns, add_claim_jobs, run_claim_group

    specs = [
        RunSpec("mf-pd", "pinv", sc, "low", 1, duration=1.02, push_force=(0.0, p, 0.0))
        for p in (50.0, 100.0)
        for sc in ("paper", "fault-leg")
    ]
    jobs: dict[str, Job] = {}
    add_job(jobs, share_key(specs[0]), ("main", "", specs[0]), _claim_fn, (specs[0],), 1.0)
    mujoco = RunSpec("vf-fasa", "qp", plant="mujoco")
    requests = [(("claim", "m", s, i), s) for i, s in enumerate([*specs, mujoco])]
    add_claim_jobs(jobs, requests, _claim_fn)
    assert len(jobs[share_key(specs[0])].consumers) == 2
    branched = [j for j in jobs.values() if j.fn is run_claim_group]
    assert len(branched) == 1 and branched[0].runs == 3 and len(branched[0].consumers) == 3
    assert jobs[share_key(mujoco)].fn is _claim_fn
    # Simulated: 1.0 s shared, then 0.02 s at each push (the 2.0-s fault branch is never
    # reached): 1.04 s of the 3 x 1.02 s the runs take alone, which scales the group's cost.
    full_cost = sum(estimate_cost(s) for s in specs[1:])
    assert branched[0].cost == pytest.approx(full_cost * (1.0 + 2 * 0.02) / (3 * 1.02))
    value = run_claim_group(*branched[0].args)
    assert isinstance(value, BranchedRuns)
    for s in specs[1:]:
        assert _drop_timing(value.metrics(s)) == _drop_timing(execute(s)[1])
