"""Timing of the allocators on the crocodile model (one run, all cases side by side).

Cases: warm steady state (a standing robot, û = G plus small noise, slowly varying state) and
the step right after a stance change, for the weighted pseudoinverse, the QP allocator (with its
exact closed-form shortcut, and with ProxSuite forced on every step), and a bare ProxSuite solve
of the same QP (update + solve only). Times exclude the dynamics call.

Run: python benchmarks/bench_allocation.py [--steps N]
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np
import proxsuite

from vffasa import robots
from vffasa.allocation import QPAllocator, WeightedPseudoInverse, mapping_matrix


def stats(ts: list[float]) -> str:
    a = np.asarray(ts) * 1e6
    return f"median {np.median(a):7.1f} us   p99 {np.percentile(a, 99):7.1f} us   (n={a.size})"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=5000)
    ap.add_argument("--eps-abs", type=float, default=1e-7)
    args = ap.parse_args()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        robot = robots.load("crocodile")
    rng = np.random.default_rng(0)
    q0 = robot.standing_configuration()
    feet = robot.nominal_foot_positions()
    states = []
    for i in range(args.steps):
        q = q0.copy()
        q[:3] += 0.002 * np.sin(0.01 * i + np.arange(3))
        q[7:] += 0.01 * np.sin(0.013 * i + np.arange(robot.n_torso))
        d = robot.dynamics(q, np.zeros(robot.nv), foot_positions=feet)
        states.append((d, d.gravity + rng.normal(0, 1.0, robot.nv)))

    allocs = {
        "pinv (eq. 38)": WeightedPseudoInverse(robot),
        "qp (shortcut)": QPAllocator(robot, eps_abs=args.eps_abs),
        "qp (ProxSuite every step)": QPAllocator(robot, eps_abs=args.eps_abs, shortcut=False),
    }
    print(
        f"crocodile nv={robot.nv}, u has 14 entries, eps_abs={args.eps_abs:g}, {args.steps} steps"
    )
    for name, alloc in allocs.items():
        alloc.allocate(*states[0])
        ts = []
        for d, u_hat in states:
            t0 = time.perf_counter()
            alloc.allocate(d, u_hat)
            ts.append(time.perf_counter() - t0)
        print(f"steady  {name:28s} {stats(ts)}")

    # Bare ProxSuite: the same QP, update (A, b) + warm solve, no Python around it.
    qa = QPAllocator(robot)
    C, lo, hi = qa.problem_rows(states[0][0].stance, robot.nv)
    P = proxsuite.proxqp
    qp = P.dense.QP(14, robot.nv, C.shape[0], False, P.dense.HessianType.Diagonal)
    qp.settings.eps_abs = args.eps_abs
    qp.settings.eps_rel = 0.0
    qp.settings.verbose = False
    qp.settings.initial_guess = P.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
    Bs = [mapping_matrix(d) for d, _ in states]
    qp.init(np.eye(14), np.zeros(14), Bs[0], states[0][1], C, lo, hi)
    qp.solve()
    ts = []
    for B, (_, u_hat) in zip(Bs, states, strict=True):
        t0 = time.perf_counter()
        qp.update(A=B, b=u_hat, update_preconditioner=False)
        qp.solve()
        ts.append(time.perf_counter() - t0)
    print(f"steady  {'bare ProxSuite update+solve':28s} {stats(ts)}")

    # Right after a stance change: alternate four feet / three feet (base over the triangle).
    q3 = q0.copy()
    q3[0] += 0.06
    q3[1] -= 0.06
    tri = ["rf", "lf", "rh"]
    d4 = robot.dynamics(q3, np.zeros(robot.nv), foot_positions=feet)
    d3 = robot.dynamics(q3, np.zeros(robot.nv), stance=tri, foot_positions=feet[:3])
    for name, alloc in allocs.items():
        ts = []
        for i in range(400):
            alloc.reset()  # a stance set met for the first time: new workspace, cold
            d = d3 if i % 2 else d4
            t0 = time.perf_counter()
            alloc.allocate(d, d.gravity + rng.normal(0, 1.0, robot.nv))
            ts.append(time.perf_counter() - t0)
        print(f"switch  {name:28s} {stats(ts)}")
    for name, alloc in allocs.items():
        ts = []
        for i in range(2000):  # stance sets seen before: cached workspaces, warm
            d = d3 if i % 2 else d4
            t0 = time.perf_counter()
            alloc.allocate(d, d.gravity + rng.normal(0, 1.0, robot.nv))
            ts.append(time.perf_counter() - t0)
        print(f"revisit {name:28s} {stats(ts)}")


if __name__ == "__main__":
    main()
