"""One control step: measured state in, foot forces, torso torques and leg torques out (Fig. 2).

:class:`ControlStep` is the object a real-time loop calls every tick — the simulator, the MuJoCo
plant or a robot driver::

    step = vffasa.ControlStep(robot, VFFASA(robot), QPAllocator(robot))
    while running:
        state, contacts = driver.measure()            # MeasuredState, Contacts
        out = step(state, contacts, reference)        # StepResult
        driver.apply(out.forces, out.torso_torques, out.joint_torques)

Each call runs the paper's pipeline once:

1. reduce the measured joint state to the controller's model (the base and the torso joints,
   picked by name; other joints are locked in the reduced model) and validate it;
2. :meth:`vffasa.Robot.dynamics` — M, C q̇ + G, f_r and the stance feet's point Jacobians at the
   measured foot positions (eq. 7, 22–24);
3. the controller's virtual force û (eq. 18–21, or a baseline's);
4. the allocator's u = [f_1 … f_k, τ_torso] with B̂ u = û (eq. 37–38, or the QP of eq. 31);
5. the controller's feedback hook with the generalized force the allocation *delivers*, B̂ u
   (what a disturbance observer must see — never the demanded û);
6. optionally the leg joint torques of the stance legs (``legs``, :mod:`vffasa.legs`).

The step owns the workspaces of its parts (Pinocchio data of the robot, the allocator's mapping
and QP workspaces per stance set, the leg solver's warm starts); results are fresh arrays.
Inputs are validated at this boundary with the library's errors (:mod:`vffasa.errors`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from vffasa.allocation.base import Allocation, AllocationStatus, Allocator, Weights
from vffasa.controllers.base import Controller, Reference, VirtualForce
from vffasa.errors import ConfigurationError, ControllerError, UnknownNameError
from vffasa.measurement import Contacts, MeasuredState
from vffasa.observers.limits import ForceLimits
from vffasa.robot import Dynamics, Robot

__all__ = ["ControlStep", "LegMapping", "StepResult", "delivered_force"]


class LegMapping(Protocol):
    """What :class:`ControlStep` needs of a leg layer: foot forces to leg joint torques."""

    def joint_torques(
        self, state: MeasuredState, dynamics: Dynamics, forces: np.ndarray
    ) -> tuple[tuple[str, ...], np.ndarray]:
        """Leg joint names and torques [N m] that make the stance feet exert ``forces``."""
        ...

    def reset(self) -> None:
        """Forget warm starts before a new run."""
        ...


@dataclass(slots=True)
class StepResult:
    """What one control step commands, and how it got there.

    Attributes:
        stance: Stance feet, in the order of :attr:`forces`.
        forces: Commanded world foot forces (k, 3) [N] — the ground's force on each foot.
        torso_torques: Commanded torso joint torques (n_torso,) [N m].
        joint_names: Leg joints of :attr:`joint_torques` (empty without a leg layer).
        joint_torques: Leg joint torques [N m] (empty without a leg layer).
        u_hat: The virtual force û (nv,) in Pinocchio's coordinates [N, N m].
        delivered: The generalized force B̂ u the allocation delivers (nv,) [N, N m].
        status: How the allocation ended (``solved``, ``relaxed``, ...).
        virtual_force: The controller's full output (û in the paper's frames, errors).
        allocation: The allocator's full output (residual, active constraints, iterations).
        dynamics: The reduced model's terms at the measured state.
        compute_time: Wall-clock time of the whole step [s].
    """

    stance: tuple[str, ...]
    forces: np.ndarray
    torso_torques: np.ndarray
    joint_names: tuple[str, ...]
    joint_torques: np.ndarray
    u_hat: np.ndarray
    delivered: np.ndarray
    status: AllocationStatus
    virtual_force: VirtualForce
    allocation: Allocation
    dynamics: Dynamics
    compute_time: float

    def force_map(self, foot_names: Sequence[str]) -> np.ndarray:
        """Forces (len(foot_names), 3) [N] of the named feet, zero for feet not in stance."""
        if self.stance == tuple(foot_names):  # every foot in stance, in order: a copy
            return self.forces.copy()
        out = np.zeros((len(foot_names), 3))
        index = {name: i for i, name in enumerate(foot_names)}
        for row, name in enumerate(self.stance):
            out[index[name]] = self.forces[row]
        return out


class ControlStep:
    """The real-time step of VF-FASA (or a baseline): measure → û → allocate → legs.

    Args:
        robot: The controller's reduced model (:meth:`vffasa.Robot.from_urdf`).
        controller: Produces û (eq. 6): :class:`vffasa.controllers.VFFASA` or a baseline.
        allocator: Maps û to foot forces and torso torques (eq. 37–38 or 31).
        legs: Optional leg layer mapping the stance feet's forces to leg joint torques.

    Raises:
        ControllerError: Parts built for different robots.
    """

    def __init__(
        self,
        robot: Robot,
        controller: Controller,
        allocator: Allocator,
        legs: LegMapping | None = None,
    ) -> None:
        for part, name in ((controller, "controller"), (allocator, "allocator")):
            if part.robot.nv != robot.nv or part.robot.foot_names != robot.foot_names:
                raise ControllerError(
                    f"the {name} was built for robot {part.robot.name!r} (nv = {part.robot.nv}, "
                    f"feet {part.robot.foot_names}); expected {robot.name!r} (nv = {robot.nv}, "
                    f"feet {robot.foot_names})"
                )
        self.robot = robot
        self.controller = controller
        self.allocator = allocator
        self.legs = legs
        self._torso = robot.torso_joints
        self._joint_maps: dict[tuple[str, ...], np.ndarray | slice] = {}
        self._q_shape = (robot.nq,)
        self._v_shape = (robot.nv,)

    def reset(self) -> None:
        """Forget every warm start (controller, allocator, legs) before a new run."""
        self.controller.reset()
        self.allocator.reset()
        if self.legs is not None:
            self.legs.reset()

    def __call__(
        self,
        state: MeasuredState,
        contacts: Contacts,
        reference: Reference,
        weights: Weights | None = None,
    ) -> StepResult:
        """Run one control step.

        Args:
            state: The measured joint state (base pose and twist, every joint by name).
            contacts: The stance feet with their measured world positions and normals.
            reference: Desired q_d, v_d, a_d in the paper's order.
            weights: Allocation weights W_n from now on (default: the allocator's current ones).

        Returns:
            The commanded forces and torques, û, B̂ u and the allocation status.

        Raises:
            ConfigurationError: A non-finite or malformed state.
            UnknownNameError: A missing torso joint or an unknown foot.
            VFFASAError: Any other invalid input (reference, contacts, weights).
        """
        t0 = time.perf_counter()
        q, v = self.reduce(state)
        stance = contacts.stance
        positions = contacts.positions
        dyn = self.robot.dynamics(q, v, stance=stance, foot_positions=positions)
        vf = self.controller.virtual_force(dyn, reference)
        allocator = self.allocator
        if weights is not None and weights is not allocator.weights:
            allocator.weights = weights
        normals = None if contacts.level else contacts.normals
        alloc = allocator.allocate(dyn, vf.u_hat, normals=normals)
        delivered = alloc.generalized_force
        observer = self.controller.observer
        if observer is not None:  # what the contacts can transmit (a pinv command may pull)
            delivered = delivered_force(dyn, alloc, observer.limits)
        self.controller.feedback(dyn, delivered)
        names: tuple[str, ...] = ()
        torques = np.zeros(0)
        if self.legs is not None:
            names, torques = self.legs.joint_torques(state, dyn, alloc.forces)
        return StepResult(
            alloc.stance,
            alloc.forces,
            alloc.torques,
            names,
            torques,
            vf.u_hat,
            alloc.generalized_force,
            alloc.status,
            vf,
            alloc,
            dyn,
            time.perf_counter() - t0,
        )

    def reduce(self, state: MeasuredState) -> tuple[np.ndarray, np.ndarray]:
        """The reduced model's (q, v) of a measured state: the base and the torso joints.

        The configuration is validated (finite, unit quaternion) by :meth:`vffasa.Robot.dynamics`.

        Raises:
            ConfigurationError: Wrong sizes.
            UnknownNameError: A torso joint the measurement does not have.
        """
        index = self._joint_maps.get(state.joint_names)
        if index is None:
            index = self._joint_index(state.joint_names)
        try:
            q = np.concatenate(
                (state.base_position, state.base_quaternion, state.joint_positions[index])
            )
            v = np.concatenate(
                (
                    state.base_linear_velocity,
                    state.base_angular_velocity,
                    state.joint_velocities[index],
                )
            )
        except (ValueError, IndexError, TypeError) as exc:
            raise ConfigurationError(f"measured state does not fit the robot: {exc}") from None
        if q.shape != self._q_shape or v.shape != self._v_shape:
            raise ConfigurationError(
                f"measured state gives q of shape {q.shape} and v of shape {v.shape}; expected "
                f"base position (3), quaternion xyzw (4), linear and angular velocity (3 each) "
                f"and one position and velocity per name in joint_names "
                f"({len(state.joint_names)})"
            )
        return q, v

    def _joint_index(self, names: tuple[str, ...]) -> np.ndarray | slice:
        position = {name: i for i, name in enumerate(names)}
        if len(position) != len(names):
            raise ConfigurationError(f"measured joint names repeat a joint: {names}")
        missing = [j for j in self._torso if j not in position]
        if missing:
            raise UnknownNameError("measured joint", missing[0], names)
        order = [position[j] for j in self._torso]
        index: np.ndarray | slice = (
            slice(None) if order == list(range(len(names))) else np.array(order, dtype=int)
        )
        self._joint_maps[names] = index
        return index


#: Statuses whose u already satisfies the allocator's limits (the QP's answers).
_WITHIN_LIMITS = (AllocationStatus.SOLVED, AllocationStatus.RELAXED, AllocationStatus.FALLBACK)


def delivered_force(dynamics: Dynamics, allocation: Allocation, limits: ForceLimits) -> np.ndarray:
    """The generalized force B̂ u of what the contacts can transmit of ``allocation`` (nv,).

    A QP allocation already lies inside the limits: its B̂ u is returned as is. An allocation that
    enforces none (the pseudoinverse: UNCONSTRAINED, DAMPED) may command a pulling foot or a
    force outside the cone; each foot force is first projected as a point contact on flat ground
    transmits it — f_n = f_z clipped to [0, f_max], the tangential part scaled into μ f_n — and
    each torso torque clipped to ±τ_max. An observer fed with the unprojected B̂ u would read the
    part no contact applies as a disturbance and demand it again (wind-up through the plant).

    Args:
        dynamics: The dynamics the allocation was computed for (its foot Jacobians give B̂).
        allocation: The allocation.
        limits: μ, f_max, τ_max.

    Returns:
        B̂ u_transmitted in Pinocchio's coordinates [N, N m].
    """
    if allocation.status in _WITHIN_LIMITS:
        return allocation.generalized_force
    mu, f_max = limits.mu, limits.f_max
    rows = []
    for fx, fy, fz in allocation.forces.tolist():
        fn = min(max(fz, 0.0), f_max)
        ft = math.hypot(fx, fy)
        scale = 1.0 if ft <= mu * fn else (mu * fn / ft)
        rows.append((scale * fx, scale * fy, fn))
    forces = np.array(rows, dtype=float).reshape(-1, 3)
    out = np.einsum("kin,ki->n", dynamics.foot_jacobians, forces)
    n_torso = allocation.torques.shape[0]
    if n_torso:
        tau = limits.torque_vector(n_torso)
        out[out.shape[0] - n_torso :] += np.clip(allocation.torques, -tau, tau)
    return out
