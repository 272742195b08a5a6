"""Balance a salamander-like robot with six torso joints under VF-FASA and reject a 100 N push."""

from __future__ import annotations

import numpy as np

from vffasa.allocation import QPAllocator
from vffasa.controllers import VFFASA
from vffasa.robots import segmented
from vffasa.sim import make_scenario, simulate


def main(n_torso: int = 6, six_feet: bool = False) -> None:
    """Stand up, take the push (1.0–1.5 s) and print how far the base went and where it ended."""
    robot = segmented(n_torso, six_feet=six_feet)
    print(f"{robot.name}: {robot.mass:.1f} kg, nv = {robot.nv}, feet {list(robot.foot_names)}")
    run = simulate(robot, VFFASA(robot), QPAllocator(robot), make_scenario("push", robot))
    t, x, x_ref = run.arrays["t"], run.arrays["x"], run.arrays["x_ref"]
    dev = (x[:, 4] - x_ref[:, 4]) * 1e3
    print(
        f"status {run.status}; peak lateral deviation {np.abs(dev).max():.1f} mm at "
        f"t = {t[np.argmax(np.abs(dev))]:.2f} s; at the end {dev[-1]:.2f} mm, height "
        f"{x[-1, 5] * 1e3:.1f} mm (reference {x_ref[-1, 5] * 1e3:.1f} mm)"
    )


if __name__ == "__main__":
    main()
