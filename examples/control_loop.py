"""The control loop written by hand: measure, ControlStep, apply — as a robot driver runs it."""

import argparse
import gc

import numpy as np

import vffasa
from vffasa.allocation import QPAllocator
from vffasa.controllers import VFFASA, Reference
from vffasa.sim.plant import RigidPlant
from vffasa.sim.realtime import paused_gc


def main(duration: float = 1.0) -> float:
    """Stand the crocodile up from the ground for ``duration`` s; return its final height [m]."""
    robot = vffasa.robots.load("crocodile")
    step = vffasa.ControlStep(robot, VFFASA(robot), QPAllocator(robot, mu=0.5))

    # The plant stands in for the robot: any driver that can measure and apply will do.
    plant = RigidPlant(robot, mu=0.5, dt=0.002)
    feet_on_ground = robot.nominal_foot_positions()  # world points under the feet, z = 0
    plant.reset(robot.standing_configuration(0.0), np.zeros(robot.nv), feet_on_ground)
    target = np.zeros(6 + robot.n_torso)
    target[5] = robot.standing_height  # stand up to 200 mm, level, torso straight
    reference = Reference.hold(target)

    # A real-time loop keeps Python's garbage collector out of its ticks (a full collection takes
    # ~30 ms with these libraries loaded): freeze what start-up made, pause it in the loop.
    gc.freeze()
    with paused_gc():
        for _ in range(round(duration / plant.dt)):
            state = plant.measure()  # MeasuredState: base pose and twist, joints by name
            contacts = plant.contacts()  # Contacts: stance feet, their world points and normals
            out = step(state, contacts, reference)
            plant.step(out.force_map(robot.foot_names), out.torso_torques)  # apply
    gc.unfreeze()

    print(
        f"base height {plant.q[2] * 1e3:.1f} mm; last step {out.status.value}, "
        f"{out.compute_time * 1e6:.0f} µs; B̂u − û = {np.abs(out.delivered - out.u_hat).max():.2e}"
    )
    return float(plant.q[2])


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--duration", type=float, default=1.0, help="simulated time [s]")
    main(parser.parse_args().duration)
