"""The QP allocator's step time by path, on a paper run's logged allocation inputs (thread CPU).

Runs the paper scenario (VF-FASA + QP, low noise, seed 0) and records every ``allocate`` call's
inputs: those of the closed loop itself (noisy measured states, as the bench's ``step_time``),
or, with ``--true-states``, those of a :class:`vffasa.ControlStep` replayed on the run's logged
true states (as the bench's replay and ``vffasa bench``'s ``replay_cpu_p99_us``). Each input is
then allocated again by a fresh :class:`vffasa.allocation.QPAllocator`, in order, ``--passes``
times; per step the least thread CPU time over the passes is kept (the machine's other load
only adds). Reports the mean, median, p99 and the 20th-slowest step (the p99 of 2000), and the
steps by path: final status and the number of ProxSuite solves (0: the closed form or a hot
start, each proven optimal by its KKT conditions).

    python benchmarks/qp_tail_paths.py [--robot crocodile-published] [--true-states]
"""

from __future__ import annotations

import argparse
import collections
import time
import types
import warnings

import numpy as np

import vffasa.allocation.qp_problem as qp_problem
from vffasa import Contacts, ControlStep, MeasuredState, robots
from vffasa.allocation import QPAllocator, make_allocator
from vffasa.controllers import make_controller
from vffasa.errors import PhysicalInertiaWarning
from vffasa.sim import make_scenario, simulate

WARMUP = 10


def record(robot, true_states: bool) -> list[tuple]:
    """(stance, foot Jacobians, v, û, normals) of every allocation of one paper run."""
    scenario = make_scenario("paper", robot)
    log: list[tuple] = []
    allocate = QPAllocator.allocate

    def recording(self, dynamics, u_hat, normals=None):
        log.append(
            (
                dynamics.stance,
                np.array(dynamics.foot_jacobians),
                np.array(dynamics.v),
                np.array(u_hat, dtype=float),
                None if normals is None else np.array(normals),
            )
        )
        return allocate(self, dynamics, u_hat, normals)

    if not true_states:
        QPAllocator.allocate = recording  # type: ignore[method-assign]
    try:
        run = simulate(
            robot,
            make_controller("vf-fasa", robot),
            make_allocator("qp", robot),
            scenario,
            noise="low",
            seed=0,
        )
        if true_states:
            QPAllocator.allocate = recording  # type: ignore[method-assign]
            a = run.arrays
            controller = make_controller("vf-fasa", robot)
            step = ControlStep(robot, controller, make_allocator("qp", robot))
            reference = scenario.reference_function(robot)
            feet = robot.foot_names
            for k in np.flatnonzero(np.isfinite(a["step_time"])):
                mask = a["stance"][k]
                contacts = Contacts.flat(
                    [f for f, s in zip(feet, mask, strict=True) if s], a["anchors"][k][mask]
                )
                state = MeasuredState.from_arrays(a["q"][k], a["v"][k], robot.torso_joints)
                step(state, contacts, reference(float(a["t"][k])))
    finally:
        QPAllocator.allocate = allocate  # type: ignore[method-assign]
    return log


def replay(robot, log: list[tuple], passes: int) -> tuple[np.ndarray, list[tuple[str, int]]]:
    """Least thread CPU time [µs] per step over ``passes``, and each step's (status, solves)."""
    solves = [0]
    solve = qp_problem.ProxSuiteWorkspace.solve

    def counting(self, *args, **kwargs):
        solves[0] += 1
        return solve(self, *args, **kwargs)

    qp_problem.ProxSuiteWorkspace.solve = counting  # type: ignore[method-assign]
    best = np.full(len(log), np.inf)
    paths: list[tuple[str, int]] = []
    try:
        for _ in range(passes):
            alloc = QPAllocator(robot)
            paths = []
            for i, (stance, jac, v, u_hat, normals) in enumerate(log):
                d = types.SimpleNamespace(stance=stance, v=v, foot_jacobians=jac)
                solves[0] = 0
                c0 = time.thread_time()
                out = alloc.allocate(d, u_hat, normals)  # type: ignore[arg-type]
                best[i] = min(best[i], time.thread_time() - c0)
                paths.append((out.status.value, solves[0]))
    finally:
        qp_problem.ProxSuiteWorkspace.solve = solve  # type: ignore[method-assign]
    return best * 1e6, paths


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--robot", default="crocodile-published")
    p.add_argument("--true-states", action="store_true", help="the ControlStep replay's inputs")
    p.add_argument("--passes", type=int, default=5)
    args = p.parse_args()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PhysicalInertiaWarning)
        robot = robots.load(args.robot)
    log = record(robot, args.true_states)
    t, paths = replay(robot, log, args.passes)
    t, paths = t[WARMUP:], paths[WARMUP:]
    print(
        f"{len(t)} steps: mean {t.mean():.1f} µs, median {np.median(t):.1f}, "
        f"p99 {np.percentile(t, 99):.1f}, 20th slowest {np.sort(t)[-20]:.1f}, max {t.max():.1f}"
    )
    groups: dict[tuple[str, int], list[float]] = collections.defaultdict(list)
    for dt, key in zip(t.tolist(), paths, strict=True):
        groups[key].append(dt)
    print(f"{'steps':>6} {'median':>8} {'p90':>8} {'max':>8}  status, ProxSuite solves")
    for (status, n), v in sorted(groups.items(), key=lambda kv: -len(kv[1])):
        a = np.array(v)
        print(
            f"{a.size:6d} {np.median(a):8.1f} {np.percentile(a, 90):8.1f} {a.max():8.1f}"
            f"  {status}, {n}"
        )


if __name__ == "__main__":
    main()
