"""Time Robot.dynamics (M, nle, G, 4 foot Jacobians) next to the bare Pinocchio call it makes.

    python benchmarks/bench_dynamics.py [--calls 20000] [--robot crocodile]

Both are timed in the same run, interleaved in blocks, on a slowly varying state; the medians
and their ratio are printed.
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np
import pinocchio as pin

from vffasa import robots
from vffasa.errors import PhysicalInertiaWarning


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--calls", type=int, default=20000)
    p.add_argument("--robot", default="crocodile")
    args = p.parse_args()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PhysicalInertiaWarning)
        robot = robots.load(args.robot)
    rng = np.random.default_rng(0)
    q0 = robot.standing_configuration()
    feet = robot.nominal_foot_positions()
    model, data = robot.model, robot.model.createData()
    states = []
    for i in range(256):
        q = q0.copy()
        q[:3] += 0.01 * np.sin(0.1 * i + np.arange(3))
        q[3:7] = pin.Quaternion(pin.exp3(0.02 * rng.normal(size=3))).coeffs()
        q[7:] += 0.05 * rng.normal(size=robot.n_torso)
        states.append((q, 0.1 * rng.normal(size=robot.nv)))
    ours, bare = [], []
    perf = time.perf_counter_ns
    for i in range(args.calls):
        q, v = states[i % 256]
        t0 = perf()
        robot.dynamics(q, v, foot_positions=feet)
        t1 = perf()
        pin.computeAllTerms(model, data, q, v)  # M, nle, G, joint Jacobians: what dynamics calls
        t2 = perf()
        ours.append(t1 - t0)
        bare.append(t2 - t1)
    o, b = np.median(ours) / 1e3, np.median(bare) / 1e3
    p99 = np.percentile(ours, 99) / 1e3
    print(f"{args.robot}: Robot.dynamics median {o:.1f} µs, p99 {p99:.1f} µs")
    print(f"bare pin.computeAllTerms median {b:.1f} µs; ratio {o / b:.2f} ({args.calls} calls)")


if __name__ == "__main__":
    main()
