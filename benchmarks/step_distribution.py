"""The control step's thread-CPU time distribution, replayed on one closed-loop run's logged states.

Simulates the ``paper`` scenario once (low noise, seed 0) and feeds every logged control tick to
a fresh :class:`vffasa.ControlStep` three times, as a robot driver would (the true state and
the logged foot points); prints the best of the three passes' mean, median, p90, p99 and
maximum [µs], after 10 warm-up steps. Thread CPU time leaves out other processes' preemptions,
so two trees can be compared on a shared machine by running this script in each.

    python benchmarks/step_distribution.py crocodile vf-fasa
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

from vffasa import Contacts, ControlStep, MeasuredState, robots
from vffasa.allocation import make_allocator
from vffasa.controllers import make_controller
from vffasa.sim import make_scenario, simulate

WARMUP = 10


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("robot", nargs="?", default="crocodile")
    parser.add_argument("controller", nargs="?", default="vf-fasa")
    parser.add_argument("--allocator", default="qp")
    parser.add_argument("--passes", type=int, default=3)
    args = parser.parse_args()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        robot = robots.load(args.robot)
    scenario = make_scenario("paper", robot)
    run = simulate(
        robot,
        make_controller(args.controller, robot),
        make_allocator(args.allocator, robot),
        scenario,
        noise="low",
        seed=0,
    )
    a = run.arrays
    reference = scenario.reference_function(robot)
    inputs = []
    for k in np.flatnonzero(np.isfinite(a["step_time"])):
        mask = a["stance"][k]
        stance = [f for f, s in zip(robot.foot_names, mask, strict=True) if s]
        inputs.append(
            (
                MeasuredState.from_arrays(a["q"][k], a["v"][k], robot.torso_joints),
                Contacts.flat(stance, a["anchors"][k][mask]),
                reference(float(a["t"][k])),
            )
        )
    best: tuple[float, ...] | None = None
    for _ in range(args.passes):
        step = ControlStep(
            robot,
            make_controller(args.controller, robot),
            make_allocator(args.allocator, robot),
        )
        times = []
        for state, contacts, ref in inputs:
            c0 = time.thread_time()
            step(state, contacts, ref)
            times.append(time.thread_time() - c0)
        t = np.array(times[WARMUP:]) * 1e6
        row = (t.mean(), np.median(t), *np.percentile(t, [90, 99]), t.max())
        best = row if best is None or row[0] < best[0] else best
    assert best is not None
    labels = ("mean", "median", "p90", "p99", "max")
    print(
        f"{args.robot} {args.controller} + {args.allocator}, thread CPU [µs]: "
        + ", ".join(f"{n} {x:.1f}" for n, x in zip(labels, best, strict=True))
    )


if __name__ == "__main__":
    main()
