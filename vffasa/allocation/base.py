"""The allocator interface: a virtual force û in, foot forces and torso torques u out (eq. 28–30).

Every allocator solves B̂ u = û for u = [f_1 … f_k, τ_torso] — by the weighted pseudoinverse of
eq. (38) or by the friction-cone QP of eq. (31) — and returns an :class:`Allocation`.
"""

from __future__ import annotations

import enum
from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from vffasa.errors import AllocationError, UnknownNameError
from vffasa.robot import Dynamics, Robot

if TYPE_CHECKING:
    from vffasa.legs import LegTorques

__all__ = ["Allocation", "AllocationStatus", "Allocator", "Weights"]


class AllocationStatus(enum.Enum):
    """How an allocation ended."""

    #: B̂ u = û met exactly (to solver tolerance), every limit satisfied.
    SOLVED = "solved"
    #: B̂ u = û cannot be met inside the limits: u is the closest feasible input (weighted least
    #: squares on the residual), see :attr:`Allocation.residual`.
    RELAXED = "relaxed"
    #: The QP solver failed; u is the pseudoinverse clipped into the limits.
    FALLBACK = "fallback"
    #: Closed form without limits (the weighted pseudoinverse); limits are not enforced.
    UNCONSTRAINED = "unconstrained"
    #: The mapping was near singular; a damped (regularized) solution was returned.
    DAMPED = "damped"


@dataclass
class Weights:
    """Diagonal weights W_n of the allocation (eq. 31, 37): one per force component and torso joint.

    Raising a foot's weights unloads it (fault tolerance, gait transitions); raising the torso
    weights lowers the torso torques (section V.C).

    Args:
        foot_names: Names of all feet of the robot.
        n_torso: Number of torso joints.
    """

    foot_names: tuple[str, ...]
    n_torso: int
    feet: dict[str, np.ndarray] = field(default_factory=dict)
    torso: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def __post_init__(self) -> None:
        self.foot_names = tuple(self.foot_names)
        for name in self.foot_names:
            self.feet.setdefault(name, np.ones(3))
        if self.torso.shape != (self.n_torso,):
            self.torso = np.ones(self.n_torso)

    @classmethod
    def for_robot(cls, robot: Robot) -> Weights:
        """Unit weights (W = I) for every foot and torso joint of ``robot``."""
        return cls(robot.foot_names, robot.n_torso)

    def set_foot(self, name: str, weight: float | Sequence[float]) -> None:
        """Set the weights of foot ``name``: one value for x, y, z, or three.

        Raises:
            UnknownNameError: No such foot.
            AllocationError: A weight that is not finite and positive.
        """
        if name not in self.feet:
            raise UnknownNameError("foot", name, self.foot_names)
        w = np.broadcast_to(np.asarray(weight, dtype=float), (3,)).copy()
        _check_positive(w, f"weights of foot {name!r}")
        self.feet[name] = w

    def set_torso(self, weight: float | Sequence[float]) -> None:
        """Set the torso joint weights: one value for all joints, or one per joint.

        Raises:
            AllocationError: A weight that is not finite and positive, or the wrong count.
        """
        try:
            w = np.broadcast_to(np.asarray(weight, dtype=float), (self.n_torso,)).copy()
        except ValueError:
            raise AllocationError(
                f"torso weights {weight!r}: expected one value or {self.n_torso}"
            ) from None
        _check_positive(w, "torso weights")
        self.torso = w

    def vector(self, stance: Sequence[str]) -> np.ndarray:
        """The diagonal of W_n for the given stance feet, in the order of u (eq. 28)."""
        parts = [self.feet[name] for name in stance]
        parts.append(self.torso)
        return np.concatenate(parts)

    def as_dict(self) -> dict[str, list[float]]:
        """JSON-serializable weights."""
        out = {name: w.tolist() for name, w in self.feet.items()}
        out["torso"] = self.torso.tolist()
        return out

    def copy(self) -> Weights:
        """An independent copy."""
        return Weights(
            self.foot_names,
            self.n_torso,
            {k: v.copy() for k, v in self.feet.items()},
            self.torso.copy(),
        )


def _check_positive(w: np.ndarray, what: str) -> None:
    if not np.all(np.isfinite(w)) or np.any(w <= 0.0):
        raise AllocationError(f"{what} must be finite and > 0 (W_n positive definite); got {w}")


@dataclass(frozen=True)
class Allocation:
    """The result of one allocation.

    Attributes:
        u: Input vector [f_1 … f_k, τ_torso] (3k + n_torso,) [N, N m] (eq. 28).
        stance: Names of the stance feet, in the order of u.
        forces: World-frame contact forces of the stance feet (k, 3) [N].
        torques: Torso joint torques (n_torso,) [N m].
        generalized_force: B̂ u (nv,), the generalized force u produces [N, N m].
        residual: B̂ u − û (nv,) [N, N m].
        status: How the allocation ended.
        iterations: Solver iterations (0 for the closed form).
        solve_time: Wall-clock time of the allocation [s].
        active: Names of the active inequality constraints (e.g. "rf:friction", "lh:f_max",
            "q_f1:tau_max").
        message: Human-readable detail on a non-SOLVED status.
        legs: Joint torques of the stance legs, when the allocator was asked for them
            (``legs=True``); check :attr:`legs_ok` — a leg over its effort limit or reach is
            flagged there, never clipped.
    """

    u: np.ndarray
    stance: tuple[str, ...]
    forces: np.ndarray
    torques: np.ndarray
    generalized_force: np.ndarray
    residual: np.ndarray
    status: AllocationStatus
    iterations: int = 0
    solve_time: float = 0.0
    active: tuple[str, ...] = ()
    message: str = ""
    legs: LegTorques | None = None

    @property
    def legs_ok(self) -> bool:
        """False when a stance leg exceeds an effort limit or its reach, or its IK failed."""
        return self.legs is None or self.legs.ok

    def force(self, foot: str) -> np.ndarray:
        """Force [N] of a stance foot; zero for a foot in swing."""
        if foot in self.stance:
            return self.forces[self.stance.index(foot)]
        return np.zeros(3)

    def force_map(self, foot_names: Sequence[str]) -> np.ndarray:
        """Forces (len(foot_names), 3) of the named feet, zero for feet in swing."""
        return np.array([self.force(n) for n in foot_names]).reshape(len(foot_names), 3)


class Allocator(ABC):
    """Base class of the allocators.

    Args:
        robot: The robot (feet, torso joints).
        weights: Initial weights W_n (default: identity).
    """

    name: str = "allocator"

    def __init__(self, robot: Robot, weights: Weights | None = None) -> None:
        self.robot = robot
        self.weights = weights.copy() if weights is not None else Weights.for_robot(robot)

    def set_weights(
        self, feet: Mapping[str, float | Sequence[float]] | None = None, torso=None
    ) -> None:
        """Change weights between steps: ``feet={"rf": 100}``, ``torso=100``."""
        for name, w in (feet or {}).items():
            self.weights.set_foot(name, w)
        if torso is not None:
            self.weights.set_torso(torso)

    @abstractmethod
    def allocate(
        self,
        dynamics: Dynamics,
        u_hat: np.ndarray,
        normals: np.ndarray | None = None,
    ) -> Allocation:
        """Allocate ``u_hat`` to the stance feet of ``dynamics`` and the torso joints.

        Args:
            dynamics: Robot terms at the measured state; its stance and foot Jacobians define B̂.
            u_hat: Virtual generalized force (nv,) in Pinocchio's coordinates.
            normals: Unit contact normals (k, 3) in {w} for the stance feet (default: +z).

        Returns:
            The allocation.
        """

    def reset(self) -> None:
        """Forget warm starts before a new run."""

    def parameters(self) -> dict[str, object]:
        """The allocator's parameters, JSON-serializable, for run logs."""
        return {"name": self.name, "weights": self.weights.as_dict()}
