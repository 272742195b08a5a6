"""Balance a salamander-like robot with six torso joints under VF-FASA and reject a 100 N push."""

from __future__ import annotations

import argparse

import numpy as np

from vffasa.allocation import QPAllocator
from vffasa.controllers import VFFASA
from vffasa.robots import segmented
from vffasa.sim import make_scenario, simulate


def main() -> None:
    """Stand up, take the push (1.0–1.5 s) and print how far the base went and where it ended."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--n-torso", type=int, default=6, help="number of torso joints")
    parser.add_argument("--six-feet", action="store_true", help="a middle pair of feet too")
    parser.add_argument("--duration", type=float, default=2.0, help="simulated time [s]")
    args = parser.parse_args()
    robot = segmented(args.n_torso, six_feet=args.six_feet)
    print(f"{robot.name}: {robot.mass:.1f} kg, nv = {robot.nv}, feet {list(robot.foot_names)}")
    scenario = make_scenario("push", robot, args.duration)
    run = simulate(robot, VFFASA(robot), QPAllocator(robot), scenario, noise="low")
    t, x, x_ref = run.arrays["t"], run.arrays["x"], run.arrays["x_ref"]
    dev = (x[:, 4] - x_ref[:, 4]) * 1e3
    worst = int(np.argmax(np.abs(dev)))
    print(
        f"status {run.status}; peak lateral deviation {abs(dev[worst]):.1f} mm at "
        f"t = {t[worst]:.2f} s; at the end {dev[-1]:.2f} mm, height {x[-1, 5] * 1e3:.1f} mm "
        f"(reference {x_ref[-1, 5] * 1e3:.1f} mm)"
    )


if __name__ == "__main__":
    main()
