"""What the controller measures and what the actuators deliver: the plant's sensors and motors.

:class:`Sensors` turns the plant's true state into what a driver would hand the control step — a
:class:`vffasa.MeasuredState` and :class:`vffasa.Contacts` with the section IV noise
(:class:`vffasa.sim.noise.NoiseModel`) and the chosen velocity source — and adds the actuation
noise to the step's commands. The draws come in a fixed order per control tick (configuration,
foot points, then forces and torques), so a seed gives a bit-identical run. The draws of many
ticks are taken from the generator at once and scaled by their σ in one product
(:class:`_Block`), which changes no value: ``standard_normal(n)`` then ``standard_normal(m)`` is
``standard_normal(n + m)`` split (:meth:`vffasa.sim.noise.NoiseModel.draw`), and what the ticks
do not use goes back to the stream (:meth:`~vffasa.sim.noise.NoiseModel.put_back`) before
anything else is drawn from it.
"""

from __future__ import annotations

import numpy as np

from vffasa.measurement import Contacts, MeasuredState
from vffasa.robot import Robot
from vffasa.sim.noise import NoiseModel, VelocityFilter, VelocitySource, perturbed_configuration
from vffasa.sim.plant import RigidPlant

__all__ = ["BLOCK_TICKS", "Sensors"]

#: Control ticks whose draws are taken from the generator at once.
BLOCK_TICKS = 256


class _Block:
    """The draws of ``ticks`` control ticks with ``k`` stance feet, one row a tick.

    A row holds one tick's draws in their order — configuration (``n_config``), the stance
    feet's points (3k), every foot's force (3 n_feet), the torso torques (n_torso) — as standard
    normals (:attr:`z`) and scaled by σ, split into each signal's part (views, and lists for
    :func:`vffasa.sim.noise.perturbed_configuration`).
    """

    def __init__(
        self,
        noise: NoiseModel,
        std: np.ndarray,
        k: int,
        n_config: int,
        n_feet: int,
        ticks: int,
    ) -> None:
        width = std.shape[0]
        self.k = k
        self.z = noise.draw(ticks * width).reshape(ticks, width)
        d = self.z * std  # normal(0, σ) of each draw (bar the sign of a zero)
        feet, forces = n_config + 3 * k, n_config + 3 * k + 3 * n_feet
        self.actuation = feet  # the column where a row's actuation draws start
        self.configuration = d[:, :n_config].tolist()
        self.feet = d[:, n_config:feet].reshape(ticks, k, 3)
        self.forces = d[:, feet:forces].reshape(ticks, n_feet, 3)
        self.torques = d[:, forces:]
        self.ticks = ticks
        self.next = 0  # the next tick's row

    def give_back(self, noise: NoiseModel, row: int, column: int) -> None:
        """Return the draws from (``row``, ``column``) on to the stream; the block is spent."""
        z = self.z
        if row < z.shape[0]:
            noise.put_back(np.concatenate((z[row, column:], z[row + 1 :].ravel())))
        self.next = z.shape[0]


class Sensors:
    """Noisy measurement of a plant, and noisy actuation of a command.

    Each control tick's draws are taken in the order the noise model documents (configuration,
    stance feet's points, every foot's force, the torso torques), :data:`BLOCK_TICKS` ticks at
    a time, and scaled by one product with their σ; :meth:`actuate` uses the tick's last
    draws. The values are those of the model's own methods
    (:meth:`NoiseModel.measure_configuration`, ``measure_feet``, ``actuate``) called in that
    order, tick after tick: a block taken for one stance count is given back to the stream
    when the count changes, and a tick whose actuation was skipped or had other sizes gives
    back the rest of its block before the model draws again. The generator itself runs up to
    a block ahead of the ticks: code that draws from the same noise model between ticks gets
    the draws after the block, not the next tick's.

    Args:
        robot: The controller's model (the velocity filter differences its configurations).
        noise: The noise model (level and seed).
        velocity: Where the controller's velocity comes from.
        period: Control period [s] (the velocity filter's sampling time).
        cutoff: Cut-off of the filtered velocity [Hz].
        block_ticks: Ticks whose draws are taken at once.
    """

    def __init__(
        self,
        robot: Robot,
        noise: NoiseModel,
        velocity: VelocitySource,
        period: float,
        cutoff: float,
        block_ticks: int = BLOCK_TICKS,
    ) -> None:
        self.noise = noise
        self.velocity = velocity
        self.filter = VelocityFilter(robot.model, period, cutoff)
        self._joints = robot.torso_joints
        self._fits = False  # whether the plant's q, v fit the robot (set by start)
        self._n_config = robot.nq - 1
        self._n_feet = len(robot.feet)
        self._n_torso = robot.n_torso
        self._block_ticks = max(1, int(block_ticks))
        self._tick_std: dict[int, np.ndarray] = {}  # σ of a tick's draws, per stance count
        self._block: _Block | None = None
        self._pending = -1  # the block row whose actuation draws actuate() takes (-1: none)

    def start(self, plant: RigidPlant) -> None:
        """Start the velocity filter from the plant's state."""
        self.filter.reset(plant.q, plant.v)
        n = len(self._joints)
        self._fits = plant.q.shape == (7 + n,) and plant.v.shape == (6 + n,)

    def measure(self, plant: RigidPlant) -> tuple[MeasuredState, Contacts]:
        """The measured joint state and the stance feet at their measured world points."""
        contacts = plant.contacts()  # fresh arrays: the feet's noise is added in place
        if self.noise.active:
            positions = contacts.positions
            k = positions.shape[0]
            block = self._block
            if block is None or self._pending >= 0 or block.next == block.ticks or block.k != k:
                block = self._new_block(k)
            row = block.next
            block.next = row + 1
            self._pending = row
            q = perturbed_configuration(plant.q, block.configuration[row])
            positions += block.feet[row]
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
        row, self._pending = self._pending, -1
        block = self._block
        if block is None:  # no tick measured: the model draws
            return self.noise.actuate(forces, torques)
        if row < 0:  # this tick's draws are used: the model draws after the block's rows
            block.give_back(self.noise, block.next, 0)
            return self.noise.actuate(forces, torques)
        if forces.shape != block.forces.shape[1:] or torques.shape != block.torques.shape[1:]:
            # not every foot's force: this tick's actuation draws and the rest go back
            block.give_back(self.noise, row, block.actuation)
            return self.noise.actuate(forces, torques)
        return forces + block.forces[row], torques + block.torques[row]

    def _new_block(self, k: int) -> _Block:
        """A new block for ticks with ``k`` stance feet; the old one's unused draws go back first.

        Called when the block is used up, the stance count changed, or the last tick measured
        was never actuated (its actuation draws are the next tick's first).
        """
        block = self._block
        if block is not None:
            if self._pending >= 0:  # a tick whose command was never actuated
                block.give_back(self.noise, self._pending, block.actuation)
                self._pending = -1
            else:  # used up (nothing to give back), or another stance count
                block.give_back(self.noise, block.next, 0)
        std = self._tick_std.get(k)
        if std is None:
            std = self._tick_std[k] = self._std(k)
        n_config, n_feet = self._n_config, self._n_feet
        block = _Block(self.noise, std, k, n_config, n_feet, self._block_ticks)
        self._block = block
        return block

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
