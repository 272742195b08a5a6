"""What the controller measures and what the actuators deliver: the plant's sensors and motors.

:class:`Sensors` turns the plant's true state into what a driver would hand the control step — a
:class:`vffasa.MeasuredState` and :class:`vffasa.Contacts` with the section IV noise
(:class:`vffasa.sim.noise.NoiseModel`) and the chosen velocity source — and adds the actuation
noise to the step's commands. The draws come in a fixed order per control tick (configuration,
foot points, then forces and torques), so a seed gives a bit-identical run; the tick's draws are
taken from the generator in one call (:meth:`vffasa.sim.noise.NoiseModel.reserve`), which
changes no value.
"""

from __future__ import annotations

import numpy as np

from vffasa.measurement import Contacts, MeasuredState
from vffasa.robot import Robot
from vffasa.sim.noise import NoiseModel, VelocityFilter, VelocitySource
from vffasa.sim.plant import RigidPlant

__all__ = ["Sensors"]


class Sensors:
    """Noisy measurement of a plant, and noisy actuation of a command.

    Args:
        robot: The controller's model (the velocity filter differences its configurations).
        noise: The noise model (level and seed).
        velocity: Where the controller's velocity comes from.
        period: Control period [s] (the velocity filter's sampling time).
        cutoff: Cut-off of the filtered velocity [Hz].
    """

    def __init__(
        self,
        robot: Robot,
        noise: NoiseModel,
        velocity: VelocitySource,
        period: float,
        cutoff: float,
    ) -> None:
        self.noise = noise
        self.velocity = velocity
        self.filter = VelocityFilter(robot.model, period, cutoff)
        self._joints = robot.torso_joints
        self._fits = False  # whether the plant's q, v fit the robot (set by start)
        # draws a tick takes besides the feet's: configuration (nq - 1), then the actuation of
        # every foot's force and of the torso torques
        self._draws = robot.nq - 1 + 3 * len(robot.feet) + robot.n_torso

    def start(self, plant: RigidPlant) -> None:
        """Start the velocity filter from the plant's state."""
        self.filter.reset(plant.q, plant.v)
        n = len(self._joints)
        self._fits = plant.q.shape == (7 + n,) and plant.v.shape == (6 + n,)

    def measure(self, plant: RigidPlant) -> tuple[MeasuredState, Contacts]:
        """The measured joint state and the stance feet at their measured world points."""
        noise = self.noise
        contacts = plant.contacts()  # fresh arrays: the feet's noise is added in place
        noise.reserve(self._draws + contacts.positions.size)  # this tick's draws, in one call
        q = noise.measure_configuration(plant.q)
        v = self.filter.update(q) if self.velocity is VelocitySource.FILTERED else plant.v
        if self._fits:  # sizes checked once in start(): the fields directly
            state = MeasuredState(q[0:3], q[3:7], v[0:3], v[3:6], self._joints, q[7:], v[6:])
        else:
            state = MeasuredState.from_arrays(q, v, self._joints)  # raises, names the sizes
        noise.measure_feet(contacts.positions, out=contacts.positions)
        return state, contacts

    def actuate(self, forces: np.ndarray, torques: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Foot forces (n_feet, 3) and torso torques with actuation noise (what the plant gets)."""
        return self.noise.actuate(forces, torques)
