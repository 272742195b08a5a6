"""The QP allocator's step time by path, on a paper run's logged allocation inputs (thread CPU).

Runs the paper scenario (VF-FASA + QP, low noise, seed 0) and records every ``allocate`` call's
inputs: those of the closed loop itself (noisy measured states, as the bench's ``step_time``),
or, with ``--true-states``, those of a :class:`vffasa.ControlStep` replayed on the run's logged
true states (as the bench's replay and ``vffasa bench``'s ``replay_cpu_p99_us``). Each input is
then allocated again by a fresh :class:`vffasa.allocation.QPAllocator`, in order, ``--passes``
times; per step the least thread CPU time over the passes is kept (the machine's other load
only adds). Reports the mean, median, p99 and the 20th-slowest step (the p99 of 2000), and the
steps by path: final status, the dual active-set solves (0: the closed form) with their
iterations, and the ProxSuite solves (taken only when the dual method cannot finish).

    python benchmarks/qp_tail_paths.py [--robot crocodile-published] [--true-states]
        [--compare-proxsuite]

``--compare-proxsuite`` replays the same inputs a second time with the dual active-set method off
(``dual_max_iter=0``: ProxSuite solves every problem the closed form does not, each answer made
exact on its active set), for a before/after in one run.
"""

from __future__ import annotations

import argparse
import collections
import time
import types
import warnings

import numpy as np

import vffasa.allocation.dual_active_set as dual_active_set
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


def replay(
    robot, log: list[tuple], passes: int, dual_max_iter: int = 60
) -> tuple[np.ndarray, list[tuple[str, int, int, int]]]:
    """Least thread CPU time [µs] per step over ``passes``, and each step's path.

    The path: (status, dual active-set solves, their iterations, ProxSuite solves).
    """
    counts = [0, 0, 0]
    solve = qp_problem.ProxSuiteWorkspace.solve
    dual_solve = dual_active_set.DualProblem.solve

    def counting(self, *args, **kwargs):
        counts[2] += 1
        return solve(self, *args, **kwargs)

    def dual_counting(self, *args, **kwargs):
        res = dual_solve(self, *args, **kwargs)
        counts[0] += 1
        counts[1] += res.iterations
        return res

    qp_problem.ProxSuiteWorkspace.solve = counting  # type: ignore[method-assign]
    dual_active_set.DualProblem.solve = dual_counting  # type: ignore[method-assign]
    best = np.full(len(log), np.inf)
    paths: list[tuple[str, int, int, int]] = []
    try:
        for _ in range(passes):
            alloc = QPAllocator(robot, dual_max_iter=dual_max_iter)
            paths = []
            for i, (stance, jac, v, u_hat, normals) in enumerate(log):
                d = types.SimpleNamespace(stance=stance, v=v, foot_jacobians=jac)
                counts[:] = [0, 0, 0]
                c0 = time.thread_time()
                out = alloc.allocate(d, u_hat, normals)  # type: ignore[arg-type]
                best[i] = min(best[i], time.thread_time() - c0)
                paths.append((out.status.value, counts[0], counts[1], counts[2]))
    finally:
        qp_problem.ProxSuiteWorkspace.solve = solve  # type: ignore[method-assign]
        dual_active_set.DualProblem.solve = dual_solve  # type: ignore[method-assign]
    return best * 1e6, paths


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--robot", default="crocodile-published")
    p.add_argument("--true-states", action="store_true", help="the ControlStep replay's inputs")
    p.add_argument("--passes", type=int, default=5)
    p.add_argument(
        "--compare-proxsuite",
        action="store_true",
        help="also replay with the dual method off (ProxSuite alone), in the same run",
    )
    args = p.parse_args()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PhysicalInertiaWarning)
        robot = robots.load(args.robot)
    log = record(robot, args.true_states)
    for dual_max_iter in (60, 0) if args.compare_proxsuite else (60,):
        if args.compare_proxsuite:
            print(
                "dual active-set method" if dual_max_iter else "ProxSuite alone (dual_max_iter=0)"
            )
        t, paths = replay(robot, log, args.passes, dual_max_iter)
        report(t[WARMUP:], paths[WARMUP:])


def report(t: np.ndarray, paths: list[tuple[str, int, int, int]]) -> None:
    """Print the summary and the table by path."""
    print(
        f"{len(t)} steps: mean {t.mean():.1f} µs, median {np.median(t):.1f}, "
        f"p99 {np.percentile(t, 99):.1f}, 20th slowest {np.sort(t)[-20]:.1f}, max {t.max():.1f}"
    )
    groups: dict[tuple[str, int, int], list[float]] = collections.defaultdict(list)
    iterations: dict[tuple[str, int, int], int] = collections.defaultdict(int)
    for dt, (status, n_dual, n_iter, n_prox) in zip(t.tolist(), paths, strict=True):
        groups[(status, n_dual, n_prox)].append(dt)
        iterations[(status, n_dual, n_prox)] += n_iter
    print(
        f"{'steps':>6} {'median':>8} {'p90':>8} {'max':>8} {'iter/step':>9}"
        "  status, dual active-set solves, ProxSuite solves"
    )
    for key, v in sorted(groups.items(), key=lambda kv: -len(kv[1])):
        a = np.array(v)
        print(
            f"{a.size:6d} {np.median(a):8.1f} {np.percentile(a, 90):8.1f} {a.max():8.1f}"
            f" {iterations[key] / a.size:9.2f}  {key[0]}, {key[1]}, {key[2]}"
        )


if __name__ == "__main__":
    main()
