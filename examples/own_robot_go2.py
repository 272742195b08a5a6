"""Balance Unitree's go2 (from example-robot-data) with VF-FASA and push it sideways."""

import argparse

import numpy as np

from vffasa import Robot, robots
from vffasa.allocation import QPAllocator
from vffasa.controllers import VFFASA
from vffasa.metrics import run_metrics
from vffasa.sim import make_scenario, simulate


def main(duration: float = 2.0) -> dict:
    """Load go2 from its URDF, simulate the push and return the metrics."""
    # The same call works for any URDF: name its torso joints (none here) and its foot frames.
    path = robots.example_robot_data_dir() / "go2_description/urdf/go2.urdf"
    reference = robots.load("go2").reference_configuration[7:]  # the SRDF "standing" pose
    robot = Robot.from_urdf(
        path,
        torso_joints=[],
        feet={"rf": "FR_foot", "lf": "FL_foot", "rh": "RR_foot", "lh": "RL_foot"},
        reference_q=reference,
        name="go2",
    )
    print(f"go2: {robot.mass:.2f} kg, standing height {robot.standing_height * 1e3:.0f} mm")
    scenario = make_scenario("push", robot, duration=duration)  # scaled to go2's size and weight
    run = simulate(robot, VFFASA(robot), QPAllocator(robot), scenario, noise="low", seed=0)
    metrics = run_metrics(run)
    print(f"status {run.status}; final p_z {run['x'][-1, 5] * 1e3:.1f} mm")
    if metrics.get("push"):
        print(
            f"peak p_y under a push of {100 * robot.mass / 20.6:.0f} N: "
            f"{metrics['push']['peak_py_mm']:.1f} mm"
        )
    assert np.all(np.isfinite(run["q"]))
    return metrics


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--duration", type=float, default=2.0, help="simulated time [s]")
    main(parser.parse_args().duration)
