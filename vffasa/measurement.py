"""What a control step is given each tick: the robot's measured joint state and its stance feet.

These are the inputs a robot driver has — the base pose and twist from a state estimator, every
joint's position and velocity by name, and which feet are on the ground with their measured world
positions and surface normals. :class:`vffasa.ControlStep` reduces them to its controller's model
(joints that are neither base nor torso are dropped: the reduced model locks them), so the same
step runs behind the rigid plant, MuJoCo or a real robot.

Frames follow Pinocchio's free-flyer convention (``DESIGN.md``): base position in {w}, orientation
as a unit quaternion ``(x, y, z, w)``, linear and angular velocity in the base frame {b}.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from vffasa.errors import ConfigurationError, StanceError

__all__ = ["Contacts", "MeasuredState"]


@dataclass(frozen=True, slots=True)
class MeasuredState:
    """The robot's joint state as a driver measures it.

    Attributes:
        base_position: Base origin in {w} (3,) [m].
        base_quaternion: Base orientation ^wR_b as a unit quaternion ``(x, y, z, w)`` (4,).
        base_linear_velocity: Velocity of the base origin, in {b} (3,) [m/s].
        base_angular_velocity: Angular velocity of the base, in {b} (3,) [rad/s].
        joint_names: Names of the measured joints (any order, any superset of the torso joints).
        joint_positions: Their positions (n,) [rad or m].
        joint_velocities: Their velocities (n,) [rad/s or m/s].
    """

    base_position: np.ndarray
    base_quaternion: np.ndarray
    base_linear_velocity: np.ndarray
    base_angular_velocity: np.ndarray
    joint_names: tuple[str, ...]
    joint_positions: np.ndarray
    joint_velocities: np.ndarray

    @classmethod
    def from_arrays(cls, q: np.ndarray, v: np.ndarray, joint_names: Sequence[str]) -> MeasuredState:
        """From a free-flyer configuration ``q = [p, quat xyzw, joints]`` and ``v = [v_b, ω_b, q̇]``.

        Raises:
            ConfigurationError: Sizes that do not match ``joint_names``.
        """
        q = np.asarray(q, dtype=float)
        v = np.asarray(v, dtype=float)
        n = len(joint_names)
        if q.shape != (7 + n,) or v.shape != (6 + n,):
            raise ConfigurationError(
                f"free-flyer state of shapes {q.shape}, {v.shape} for {n} joints; "
                f"expected ({7 + n},) and ({6 + n},)"
            )
        return cls(q[0:3], q[3:7], v[0:3], v[3:6], tuple(joint_names), q[7:], v[6:])


@dataclass(frozen=True, slots=True)
class Contacts:
    """The stance feet and where the robot measures them.

    Attributes:
        stance: Names of the feet in contact, in the order of the rows below.
        positions: Their world positions (k, 3) [m].
        normals: Unit contact normals in {w} (k, 3) (the ground's, pointing up).
        level: Whether every normal is +z (level ground): the allocator then builds its cones
            about +z without reading ``normals``.
    """

    stance: tuple[str, ...]
    positions: np.ndarray
    normals: np.ndarray
    level: bool = False

    @classmethod
    def flat(cls, stance: Sequence[str], positions: np.ndarray) -> Contacts:
        """Contacts on level ground (every normal +z)."""
        positions = np.asarray(positions, dtype=float).reshape(len(stance), 3)
        return cls(tuple(stance), positions, np.tile([0.0, 0.0, 1.0], (len(stance), 1)), True)

    def check(self) -> None:
        """Raise :class:`StanceError` on repeated feet, wrong shapes or non-finite entries."""
        k = len(self.stance)
        if len(set(self.stance)) != k:
            raise StanceError(f"stance names a foot twice: {self.stance}")
        for label, x in (("positions", self.positions), ("normals", self.normals)):
            if np.shape(x) != (k, 3):
                raise StanceError(f"contact {label} have shape {np.shape(x)}; expected ({k}, 3)")
            if not np.all(np.isfinite(x)):
                raise StanceError(f"contact {label} are not finite: {x}")
