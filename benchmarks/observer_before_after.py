"""The observer's update before and after this round, in one process, against the bench floor.

Run: ``git show 8f28d92:vffasa/observers/momentum.py > /tmp/old_momentum.py`` then
``python benchmarks/observer_before_after.py /tmp/old_momentum.py``.

The previous release's ``MomentumObserver`` (loaded from the given file) and this one, both full
and diagonal model, timed by :func:`vffasa.bench._floor` on the same VF-FASA + QP run of the 4-s
paper timeline (each observer's update on every tick, right after the floor's loop); prints each
median and its ratio to the floor's median.
"""

from __future__ import annotations

import importlib.util
import sys
import warnings

import numpy as np


def main() -> None:
    from vffasa import bench, robots
    from vffasa.observers import ForceLimits, MomentumObserver

    warnings.simplefilter("ignore")
    if len(sys.argv) != 2 or sys.argv[1].startswith("-"):
        usage = f"usage: python {sys.argv[0]} OLD_MOMENTUM_PY (the old observer's path)"
        print(usage, file=sys.stderr)
        sys.exit(2)
    spec = importlib.util.spec_from_file_location("old_momentum", sys.argv[1])
    assert spec is not None and spec.loader is not None
    old = importlib.util.module_from_spec(spec)
    sys.modules["old_momentum"] = old
    spec.loader.exec_module(old)
    robot = robots.load("crocodile")
    scenario = bench.make_scenario("paper", robot)
    run, _, alloc = bench._run(robot, "vf-fasa", "qp", scenario, "low", 0, "momentum")
    limits = ForceLimits.of(alloc)
    observers = {}
    for model in ("full", "diagonal"):
        diagonal = model == "diagonal"
        observers[f"this/{model}"] = MomentumObserver(
            robot, limits=limits, diagonal_inertia=diagonal
        )
        observers[f"before/{model}"] = old.MomentumObserver(
            robot, limits=limits, diagonal_inertia=diagonal
        )
    res = bench._floor(robot, run, alloc, observers)
    floor = res["floor_us"]
    print(f"floor {floor:.2f} µs ({res['steps']} ticks); {bench.machine_info()['cpu']}")
    for key, times in res["observer_us"].items():
        median = float(np.median(times))
        print(
            f"{key:16s} update median {median:6.2f} µs, {100 * median / floor:5.1f} % of the floor"
        )


if __name__ == "__main__":
    main()
