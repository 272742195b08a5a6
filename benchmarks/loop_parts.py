"""Where a simulator tick goes: µs per plant step of each named part of :func:`vffasa.sim.simulate`.

Runs the ``paper`` scenario (4 s, low noise, seed 0) ``--repeat`` times with each part's method
wrapped in a ``perf_counter`` pair, and prints the parts of the fastest run [µs per tick] and the
run's real-time factor in thread CPU time (unwrapped runs). "rest" is the loop itself, the
reference and push timelines built at the start, the log's bulk-filled columns at the end and
the wrappers' own cost (about 0.3 µs a wrapped call). Compare two trees
by running this script in each, interleaved, on the same machine:

    PYTHONPATH=. python benchmarks/loop_parts.py crocodile-published --allocator qp
"""

from __future__ import annotations

import argparse
import collections
import functools
import time
import warnings
from collections.abc import Callable
from typing import Any

from vffasa import robots
from vffasa.allocation import make_allocator
from vffasa.control_step import ControlStep, StepResult
from vffasa.controllers import make_controller
from vffasa.sim import make_scenario, simulate
from vffasa.sim.contact_schedule import ContactSchedule
from vffasa.sim.falls import FallDetector
from vffasa.sim.plant import RigidPlant
from vffasa.sim.recorder import RunRecorder
from vffasa.sim.schedules import PushSchedule, WeightSchedule
from vffasa.sim.sensors import Sensors

PARTS: tuple[tuple[type, str], ...] = (
    (ControlStep, "__call__"),
    (RigidPlant, "step"),
    (Sensors, "measure"),
    (Sensors, "actuate"),
    (RunRecorder, "record"),
    (RunRecorder, "control_tick"),
    (StepResult, "force_map"),
    (PushSchedule, "at"),
    (WeightSchedule, "at"),
    (ContactSchedule, "update"),
    (FallDetector, "check"),
)


def _wrapped(f: Callable[..., Any], label: str, acc: dict[str, float]) -> Callable[..., Any]:
    @functools.wraps(f)
    def timed(*args: Any, **kwargs: Any) -> Any:
        t0 = time.perf_counter()
        out = f(*args, **kwargs)
        acc[label] += time.perf_counter() - t0
        return out

    return timed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("robot", nargs="?", default="crocodile-published")
    parser.add_argument("--allocator", default="qp", choices=("qp", "pinv"))
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    warnings.simplefilter("ignore")
    robot = robots.load(args.robot)
    scenario = make_scenario("paper", robot)
    ticks = round(scenario.duration / 0.002)

    def run() -> None:
        controller = make_controller("vf-fasa", robot)
        simulate(robot, controller, make_allocator(args.allocator, robot), scenario, "low", 0)

    cpu = []
    for _ in range(args.repeat):  # unwrapped: the real-time factor
        t0 = time.thread_time()
        run()
        cpu.append(time.thread_time() - t0)
    acc: dict[str, float] = collections.defaultdict(float)
    originals = [(cls, name, getattr(cls, name)) for cls, name in PARTS]
    for cls, name, f in originals:
        setattr(cls, name, _wrapped(f, f"{cls.__name__}.{name}", acc))
    best: tuple[float, dict[str, float]] | None = None
    try:
        for _ in range(args.repeat):
            acc.clear()
            t0 = time.perf_counter()
            run()
            total = time.perf_counter() - t0
            if best is None or total < best[0]:
                best = (total, dict(acc))
    finally:
        for cls, name, f in originals:
            setattr(cls, name, f)
    assert best is not None
    total, parts = best
    print(f"{args.robot}, {args.allocator}: real-time factor {scenario.duration / min(cpu):.2f}")
    print(f"  {'total':28s} {total * 1e6 / ticks:7.1f} us/tick")
    for label, seconds in sorted(parts.items(), key=lambda item: -item[1]):
        print(f"  {label:28s} {seconds * 1e6 / ticks:7.1f}")
    print(f"  {'rest (loop, reference)':28s} {(total - sum(parts.values())) * 1e6 / ticks:7.1f}")


if __name__ == "__main__":
    main()
