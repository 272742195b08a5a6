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
    from vffasa.observers import MomentumObserver

__all__ = ["Controller", "Reference", "VirtualForce"]


@dataclass(frozen=True, slots=True)
class Reference:
    """Desired state q_d, q̇_d, q̈_d (eq. 16), in the paper's order and world-aligned frames.

    The paper orders the state ``[roll, pitch, yaw, px, py, pz, torso...]`` (eq. 1); these fields
    are in that order, *not* in Pinocchio's coordinates of :class:`vffasa.robot.Dynamics`
    (whose ``q``/``v`` carry a quaternion and body-frame velocities) — hence the ``_d`` names.

    Attributes:
        q_d: Desired configuration (6 + n_torso,): ZYX Euler angles of the base (roll, pitch,
            yaw) [rad], base position in {w} [m], torso joint positions [rad].
        v_d: Desired velocity (6 + n_torso,): the base's *angular velocity* ω in {w} [rad/s]
            (not the Euler-angle rates: see :meth:`from_euler_rates`), base linear velocity in
            {w} [m/s], torso rates [rad/s].
        a_d: Desired acceleration (6 + n_torso,): ω̇ in {w} [rad/s²], p̈ in {w} [m/s²], torso
            accelerations [rad/s²].
    """

    q_d: np.ndarray
    v_d: np.ndarray
    a_d: np.ndarray

    @classmethod
    def hold(cls, q_d: np.ndarray) -> Reference:
        """A constant reference at ``q_d`` (paper order), with zero velocity and acceleration."""
        q_d = np.asarray(q_d, dtype=float)
        return cls(q_d.copy(), np.zeros_like(q_d), np.zeros_like(q_d))

    @classmethod
    def from_euler_rates(
        cls, q_d: np.ndarray, q_d_dot: np.ndarray, q_d_ddot: np.ndarray
    ) -> Reference:
        """A reference from a trajectory of the paper's coordinates and its time derivatives.

        The paper's state (eq. 1) holds ZYX Euler angles, so a planner's derivatives of it hold
        Euler-angle rates. The angular part becomes the world angular velocity
        ω = J_w(rpy) d(rpy)/dt and ω̇ = J_w d²(rpy)/dt² + J̇_w d(rpy)/dt, with Pinocchio's RPY
        Jacobian in the world frame (``pin.rpy.computeRpyJacobian`` and its time derivative).

        Args:
            q_d: Configuration (6 + n_torso,), paper order [rad, m].
            q_d_dot: Its time derivative, Euler-angle rates first [rad/s, m/s].
            q_d_ddot: Its second derivative [rad/s², m/s²].
        """
        q_d = np.asarray(q_d, dtype=float)
        v_d = np.array(q_d_dot, dtype=float)
        a_d = np.array(q_d_ddot, dtype=float)
        rates = v_d[0:3].tolist() + a_d[0:3].tolist()
        if any(rates):  # level, non-turning references (most of a run) need no conversion
            rpy, rpy_dot = q_d[0:3], v_d[0:3].copy()
            J = pin.rpy.computeRpyJacobian(rpy, pin.ReferenceFrame.WORLD)
            J_dot = pin.rpy.computeRpyJacobianTimeDerivative(rpy, rpy_dot, pin.ReferenceFrame.WORLD)
            v_d[0:3] = J @ rpy_dot
            a_d[0:3] = J @ a_d[0:3] + J_dot @ rpy_dot
        return cls(q_d, v_d, a_d)

    @property
    def rotation(self) -> np.ndarray:
        """Desired base orientation R_d = Rz(yaw) Ry(pitch) Rx(roll)."""
        return np.asarray(pin.rpy.rpyToMatrix(self.q_d[0], self.q_d[1], self.q_d[2]))

    def check(self, size: int) -> None:
        """Raise :class:`ReferenceTrajectoryError` unless q_d, v_d, a_d are finite of ``size``."""
        for label, x in (("q_d", self.q_d), ("v_d", self.v_d), ("a_d", self.a_d)):
            x = np.asarray(x)
            if x.shape != (size,):
                raise ReferenceTrajectoryError(
                    f"reference {label} has shape {x.shape}; expected ({size},) in paper order "
                    "[roll, pitch, yaw, px, py, pz, torso joints]"
                )
            if not np.all(np.isfinite(x)):
                raise ReferenceTrajectoryError(f"reference {label} has non-finite entries: {x}")


@dataclass(slots=True)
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

    def feedback(self, dynamics: Dynamics, delivered: np.ndarray) -> None:
        """Take the generalized force B̂ u the allocation delivered at this tick [N, N m].

        :class:`vffasa.ControlStep` calls it after every allocation. A controller with a
        disturbance observer updates its estimate from it (never from the demanded û, which
        differs from B̂ u whenever the allocation is relaxed); the others ignore it.
        """

    def reset(self) -> None:
        """Forget internal state (warm starts, previous inputs) before a new run."""

    def parameters(self) -> dict[str, object]:
        """The controller's parameters, JSON-serializable, for run logs."""
        return {"name": self.name}
