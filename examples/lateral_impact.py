"""Push the standing crocodile sideways with 100 N for 0.5 s and compare the two allocators."""

import argparse

from vffasa import robots
from vffasa.allocation import QPAllocator, WeightedPseudoInverse
from vffasa.controllers import VFFASA
from vffasa.metrics import run_metrics
from vffasa.sim import make_scenario, simulate


def main(duration: float = 2.0) -> dict:
    """Simulate the push with each allocator and return their metrics."""
    robot = robots.load("crocodile")
    scenario = make_scenario("push", robot, duration=duration)  # 100 N in +y over 1.0–1.5 s
    out = {}
    for allocator in (WeightedPseudoInverse(robot), QPAllocator(robot)):
        run = simulate(robot, VFFASA(robot), allocator, scenario, noise="low", seed=0)
        metrics = run_metrics(run)
        out[allocator.name] = metrics
        push = metrics.get("push")
        if push:
            print(
                f"{allocator.name:>4}: {run.status}, peak p_y {push['peak_py_mm']:.1f} mm "
                f"(paper 54.2 mm), back within 2 mm after {push['recovery_s']} s, "
                f"feet slipping in {int(run['slip'].any(axis=1).sum())} steps"
            )
        else:
            print(f"{allocator.name:>4}: {run.status} after {run.t[-1]:.2f} s")
    return out


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--duration", type=float, default=2.0, help="simulated time [s]")
    main(parser.parse_args().duration)
