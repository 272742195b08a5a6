"""Time one ``virtual_force`` call of each controller on the crocodile model, given its dynamics.

Run: ``python benchmarks/bench_controllers.py [--calls N] [--mpc-calls N]``. Prints, per controller,
the median and 99th percentile of single calls (perf_counter_ns around each call), after a warm-up,
and the dynamics call alone for reference. The state and reference change every call (a slow sine),
so caches and warm starts see realistic inputs.
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

from vffasa.controllers import CONTROLLERS, Reference, make_controller
from vffasa.robots import load
from vffasa.state import configuration_from_paper, paper_configuration


def _inputs(robot, n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    x0 = paper_configuration(robot.standing_configuration())
    dyn, refs = [], []
    for k in range(n):
        s = np.sin(2 * np.pi * k / max(n, 1))
        x = x0 + 0.02 * s + rng.normal(scale=1e-3, size=x0.shape)
        q = configuration_from_paper(x)
        v = rng.normal(scale=0.05, size=robot.nv)
        dyn.append(robot.dynamics(q, v))
        xd = x0.copy()
        xd[5] += 0.01 * s
        refs.append(Reference(xd, np.zeros_like(xd), np.zeros_like(xd)))
    return dyn, refs


def _time(fn, args, warmup: int = 200) -> np.ndarray:
    for a in args[:warmup]:
        fn(*a)
    out = np.empty(len(args))
    clock = time.perf_counter_ns
    for i, a in enumerate(args):
        t0 = clock()
        fn(*a)
        out[i] = clock() - t0
    return out / 1e3  # µs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=20000)
    parser.add_argument("--mpc-calls", type=int, default=2000)
    args = parser.parse_args()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        robot = load("crocodile")
    dyn, refs = _inputs(robot, args.calls)
    states = [(d.q, d.v) for d in dyn]
    rows = [("dynamics (reference)", _time(robot.dynamics, states))]
    for name in CONTROLLERS:
        for diag in (False, True):
            if name == "mf-pd" and diag:
                continue
            kwargs = {"diagonal_inertia": True} if diag else {}
            ctrl = make_controller(name, robot, **kwargs)
            n = args.mpc_calls if name == "vf-mpc" else args.calls
            label = name + (" (diagonal M)" if diag else "")
            rows.append(
                (label, _time(ctrl.virtual_force, list(zip(dyn[:n], refs[:n], strict=True))))
            )
    print(f"{'controller':24s} {'calls':>7s} {'median µs':>10s} {'p99 µs':>10s}")
    for label, t in rows:
        print(f"{label:24s} {t.size:7d} {np.median(t):10.2f} {np.percentile(t, 99):10.2f}")


if __name__ == "__main__":
    main()
