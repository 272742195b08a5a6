"""What the controller measures and what the actuators deliver: the plant's sensors and motors.

:class:`Sensors` turns the plant's true state into what a driver would hand the control step — a
:class:`vffasa.MeasuredState` and :class:`vffasa.Contacts` with the section IV noise
(:class:`vffasa.sim.noise.NoiseModel`) and the chosen velocity source — and adds the actuation
noise to the step's commands. The draws come in a fixed order per control tick (configuration,
foot points, then forces and torques), so a seed gives a bit-identical run; the tick's draws are
taken from the generator in one call (:meth:`vffasa.sim.noise.NoiseModel.draw`), which changes
no value.
"""

from __future__ import annotations

import numpy as np

from vffasa.measurement import Contacts, MeasuredState
from vffasa.robot import Robot
from vffasa.sim.noise import NoiseModel, VelocityFilter, VelocitySource, perturbed_configuration
from vffasa.sim.plant import RigidPlant

__all__ = ["Sensors"]


class Sensors:
    """Noisy measurement of a plant, and noisy actuation of a command.

    Each control tick's draws are taken in one call, in the order the noise model documents
    (configuration, stance feet's points, every foot's force, the torso torques), and scaled by
    one product with their σ; :meth:`actuate` uses the tick's last draws. The values are those
    of the model's own methods (:meth:`NoiseModel.measure_configuration`, ``measure_feet``,
    ``actuate``) called in that order.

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
        self._n_config = robot.nq - 1
        self._n_feet = len(robot.feet)
        self._n_torso = robot.n_torso
        self._tick_std: dict[int, np.ndarray] = {}  # σ of a tick's draws, per stance count
        self._actuation: tuple[np.ndarray, np.ndarray] | None = None  # (z, σ z) of actuate

    def start(self, plant: RigidPlant) -> None:
        """Start the velocity filter from the plant's state."""
        self.filter.reset(plant.q, plant.v)
        n = len(self._joints)
        self._fits = plant.q.shape == (7 + n,) and plant.v.shape == (6 + n,)

    def measure(self, plant: RigidPlant) -> tuple[MeasuredState, Contacts]:
        """The measured joint state and the stance feet at their measured world points."""
        noise = self.noise
        contacts = plant.contacts()  # fresh arrays: the feet's noise is added in place
        if noise.active:
            positions = contacts.positions
            k = positions.shape[0]
            std = self._tick_std.get(k)
            if std is None:
                std = self._tick_std[k] = self._std(k)
            if self._actuation is not None:  # a tick whose command was never actuated
                noise.put_back(self._actuation[0])
            z = noise.draw(std.shape[0])
            d = std * z  # normal(0, σ) of each draw (bar the sign of a zero)
            n, m = self._n_config, self._n_config + 3 * k
            q = perturbed_configuration(plant.q, d[:n].tolist())
            positions += d[n:m].reshape(k, 3)
            self._actuation = (z[m:], d[m:])
        else:
            q = plant.q
        v = self.filter.update(q) if self.velocity is VelocitySource.FILTERED else plant.v
        if self._fits:  # sizes checked once in start(): the fields directly
            state = MeasuredState(q[0:3], q[3:7], v[0:3], v[3:6], self._joints, q[7:], v[6:])
        else:
            state = MeasuredState.from_arrays(q, v, self._joints)  # raises, names the sizes
        return state, contacts

    def actuate(self, forces: np.ndarray, torques: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Foot forces (n_feet, 3) [N] and torso torques [N m] with actuation noise."""
        pending, self._actuation = self._actuation, None
        if pending is None:  # no tick measured: the model draws
            return self.noise.actuate(forces, torques)
        z, d = pending
        m = forces.size
        if d.shape[0] != m + torques.size:  # not every foot's force: the model draws
            self.noise.put_back(z)
            return self.noise.actuate(forces, torques)
        return forces + d[:m].reshape(forces.shape), torques + d[m:].reshape(torques.shape)

    def _std(self, k: int) -> np.ndarray:
        """σ of a tick's draws with ``k`` stance feet, in their order."""
        s = self.noise.std
        return np.concatenate(
            [
                self.noise.configuration_std(self._n_config),
                np.full(3 * k, s["foot_position"]),
                np.full(3 * self._n_feet, s["contact_force"]),
                np.full(self._n_torso, s["joint_torque"]),
            ]
        )
