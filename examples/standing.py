"""Stand the paper's crocodile up from the ground with VF-FASA and print the rise time."""

import argparse

from vffasa import robots
from vffasa.allocation import QPAllocator
from vffasa.controllers import VFFASA
from vffasa.metrics import run_metrics
from vffasa.sim import make_scenario, simulate


def main(duration: float = 1.0) -> dict:
    """Simulate the stand-up and return its metrics."""
    robot = robots.load("crocodile")
    run = simulate(
        robot,
        VFFASA(robot),  # the paper's poles, full inertia matrix
        QPAllocator(robot, mu=0.5, f_max=300.0, tau_max=100.0),
        make_scenario("standing", robot, duration=duration),
        noise="low",
        seed=0,
    )
    metrics = run_metrics(run)
    standing = metrics.get("standing", {})
    print(f"status {run.status}; p_z at the end {run['x'][-1, 5] * 1e3:.1f} mm")
    if standing:
        print(f"rise time to within 1 mm of 200 mm: {standing['rise_time_s']} s (paper: 0.436 s)")
    return metrics


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--duration", type=float, default=1.0, help="simulated time [s]")
    main(parser.parse_args().duration)
