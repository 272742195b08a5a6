"""The controller interface: measured dynamics and a reference in, a virtual force û out (eq. 6).

Every controller — VF-FASA and its baselines — maps the robot's dynamics at the measured state
(:class:`vffasa.robot.Dynamics`) and a reference (q_d, q̇_d, q̈_d) to a virtual generalized force
û ∈ R^nv, the input of every allocator. This is the paper's architecture (Fig. 2).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from vffasa.errors import ReferenceTrajectoryError
from vffasa.robot import Dynamics, Robot
from vffasa.state import paper_from_pinocchio, pinocchio_from_paper

if TYPE_CHECKING:
    from vffasa.observers import DisturbanceEstimate, MomentumObserver

__all__ = ["Controller", "Reference", "VirtualForce"]


@dataclass(frozen=True)
class Reference:
    """Desired state, in paper order ``[roll, pitch, yaw, px, py, pz, torso...]``.

    Attributes:
        q: Desired configuration (6 + n_torso,): ZYX Euler angles of the base [rad], base position
            in {w} [m], torso joint positions [rad].
        v: Desired velocity (6 + n_torso,): base angular velocity in {w} [rad/s], base linear
            velocity in {w} [m/s], torso rates [rad/s].
        a: Desired acceleration (6 + n_torso,), same frames [rad/s², m/s²].
    """

    q: np.ndarray
    v: np.ndarray
    a: np.ndarray

    @classmethod
    def hold(cls, q: np.ndarray) -> Reference:
        """A constant reference at ``q`` (paper order), with zero velocity and acceleration."""
        q = np.asarray(q, dtype=float)
        return cls(q.copy(), np.zeros_like(q), np.zeros_like(q))

    @property
    def rotation(self) -> np.ndarray:
        """Desired base orientation R_d = Rz(yaw) Ry(pitch) Rx(roll)."""
        return np.asarray(pin.rpy.rpyToMatrix(self.q[0], self.q[1], self.q[2]))

    def check(self, size: int) -> None:
        """Raise :class:`ReferenceTrajectoryError` unless q, v, a have ``size`` finite entries."""
        for label, x in (("q_d", self.q), ("v_d", self.v), ("a_d", self.a)):
            x = np.asarray(x)
            if x.shape != (size,):
                raise ReferenceTrajectoryError(
                    f"reference {label} has shape {x.shape}; expected ({size},) in paper order "
                    "[roll, pitch, yaw, px, py, pz, torso joints]"
                )
            if not np.all(np.isfinite(x)):
                raise ReferenceTrajectoryError(f"reference {label} has non-finite entries: {x}")


@dataclass(frozen=True)
class VirtualForce:
    """A controller's output: the virtual generalized force û and its parts (eq. 6).

    Attributes:
        u_hat: û (nv,) in Pinocchio's coordinates (base force and moment in the base frame,
            then torso torques) [N, N m] — what an allocator consumes: B̂ u = û.
        base_moment: Virtual moment ^wn̂_b about the base origin, in {w} [N m].
        base_force: Virtual force ^wf̂_b, in {w} [N].
        torso_torques: Virtual torso joint torques τ̂ [N m].
        error: Tracking error e (eq. 16), paper order [rad, m].
        error_rate: Its derivative ė, paper order [rad/s, m/s].
    """

    u_hat: np.ndarray
    base_moment: np.ndarray
    base_force: np.ndarray
    torso_torques: np.ndarray
    error: np.ndarray
    error_rate: np.ndarray

    @property
    def paper(self) -> np.ndarray:
        """û in the paper's order and frames, ``[^wn̂_b, ^wf̂_b, τ̂]`` (eq. 6)."""
        return np.concatenate([self.base_moment, self.base_force, self.torso_torques])

    @classmethod
    def from_local(
        cls, rotation: np.ndarray, u_hat: np.ndarray, error: np.ndarray, error_rate: np.ndarray
    ) -> VirtualForce:
        """Build the result from û in Pinocchio's coordinates."""
        world = paper_from_pinocchio(rotation, u_hat)
        return cls(u_hat, world[0:3], world[3:6], world[6:], error, error_rate)

    @classmethod
    def from_paper(
        cls, rotation: np.ndarray, u_paper: np.ndarray, error: np.ndarray, error_rate: np.ndarray
    ) -> VirtualForce:
        """Build the result from û in paper coordinates."""
        u_hat = pinocchio_from_paper(rotation, u_paper)
        return cls(u_hat, u_paper[0:3], u_paper[3:6], u_paper[6:], error, error_rate)


class Controller(ABC):
    """Base class of the controllers. Subclasses implement :meth:`virtual_force` only.

    Args:
        robot: The robot model the controller is built for (sizes, names, damping).
    """

    #: Short name used on the command line and in reports ("vf-fasa", "mf-pd", ...).
    name: str = "controller"
    #: Disturbance observer whose estimate d̂ the law subtracts (VF-FASA, DC-PD), or None.
    observer: MomentumObserver | None = None

    def __init__(self, robot: Robot) -> None:
        self.robot = robot

    @property
    def size(self) -> int:
        """Dimension of the paper-order state (6 + n_torso)."""
        return 6 + self.robot.n_torso

    @abstractmethod
    def virtual_force(self, dynamics: Dynamics, reference: Reference) -> VirtualForce:
        """The virtual generalized force û for the measured state and the reference.

        Args:
            dynamics: Robot terms at the measured state (from :meth:`Robot.dynamics`).
            reference: Desired state, velocity and acceleration in paper order.

        Returns:
            û and its parts.
        """

    def observe(
        self, dynamics: Dynamics, delivered: np.ndarray | None, dt: float
    ) -> DisturbanceEstimate | None:
        """Update the disturbance observer, if any, with the delivered generalized force.

        Call it once per control tick, before :meth:`virtual_force`, with this tick's dynamics and
        the generalized force B̂ u the allocation delivered at the previous tick (None at the
        first tick).

        Args:
            dynamics: Robot terms at this tick's measured state.
            delivered: ``Allocation.generalized_force`` of the previous tick (nv,) [N, N m].
            dt: Time since the previous tick [s].

        Returns:
            The new estimate, or None without an observer.
        """
        if self.observer is None:
            return None
        return self.observer.update(dynamics, delivered, dt)

    def reset(self) -> None:
        """Forget internal state (warm starts, previous inputs) before a new run."""

    def parameters(self) -> dict[str, object]:
        """The controller's parameters, JSON-serializable, for run logs."""
        return {"name": self.name}
