"""The allocator interface: a virtual force û in, foot forces and torso torques u out (eq. 28–30).

Every allocator solves B̂ u = û for u = [f_1 … f_k, τ_torso] — by the weighted pseudoinverse of
eq. (38) or by the friction-cone QP of eq. (31) — and returns an :class:`Allocation`.
"""

from __future__ import annotations

import enum
from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from vffasa.errors import AllocationError, UnknownNameError
from vffasa.robot import Dynamics, Robot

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


class Weights:
    """Diagonal weights W_n of the allocation (eq. 31, 37): one per force component and torso joint.

    Raising a foot's weights unloads it (fault tolerance, gait transitions); raising the torso
    weights lowers the torso torques (section V.C).

    Weights are immutable: :meth:`with_foot` and :meth:`with_torso` return new weights, which an
    allocator takes through :meth:`Allocator.set_weights` (or its ``weights`` attribute, or the
    ``weights`` argument of :class:`vffasa.ControlStep`). Their arrays are read-only, so a change
    made in place (``weights.feet["rf"][:] = 100``) raises instead of being silently ignored by
    an allocator's cache.

    Args:
        foot_names: Names of all feet of the robot.
        n_torso: Number of torso joints.
        feet: Per-foot weights: one value for x, y, z or three (default 1).
        torso: Torso weights: one value or one per joint (default 1).

    Raises:
        UnknownNameError: A weight for a foot the robot does not have.
        AllocationError: A weight that is not finite and positive, or the wrong count.
    """

    __slots__ = ("feet", "foot_names", "n_torso", "torso")

    foot_names: tuple[str, ...]
    n_torso: int
    feet: Mapping[str, np.ndarray]
    torso: np.ndarray

    def __init__(
        self,
        foot_names: Sequence[str],
        n_torso: int,
        feet: Mapping[str, float | Sequence[float] | np.ndarray] | None = None,
        torso: float | Sequence[float] | np.ndarray | None = None,
    ) -> None:
        names = tuple(foot_names)
        given = dict(feet or {})
        for name in given:
            if name not in names:
                raise UnknownNameError("foot", name, names)
        table = {
            name: _frozen(_foot_vector(name, given[name]) if name in given else np.ones(3))
            for name in names
        }
        tq = np.ones(n_torso) if torso is None else _torso_vector(torso, n_torso)
        object.__setattr__(self, "foot_names", names)
        object.__setattr__(self, "n_torso", int(n_torso))
        object.__setattr__(self, "feet", MappingProxyType(table))
        object.__setattr__(self, "torso", _frozen(tq))

    def __setattr__(self, name: str, value: object) -> None:
        raise AttributeError(f"Weights are immutable; use with_foot/with_torso (tried {name!r})")

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Weights):
            return NotImplemented
        return self.as_dict() == other.as_dict() and self.foot_names == other.foot_names

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return f"Weights({self.as_dict()})"

    @classmethod
    def for_robot(cls, robot: Robot) -> Weights:
        """Unit weights (W = I) for every foot and torso joint of ``robot``."""
        return cls(robot.foot_names, robot.n_torso)

    def with_foot(self, name: str, weight: float | Sequence[float] | np.ndarray) -> Weights:
        """New weights with foot ``name`` set: one value for x, y, z, or three.

        Raises:
            UnknownNameError: No such foot.
            AllocationError: A weight that is not finite and positive.
        """
        if name not in self.feet:
            raise UnknownNameError("foot", name, self.foot_names)
        return Weights(self.foot_names, self.n_torso, {**self.feet, name: weight}, self.torso)

    def with_torso(self, weight: float | Sequence[float] | np.ndarray) -> Weights:
        """New weights with the torso joints set: one value for all joints, or one per joint.

        Raises:
            AllocationError: A weight that is not finite and positive, or the wrong count.
        """
        return Weights(self.foot_names, self.n_torso, self.feet, weight)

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


def _frozen(w: np.ndarray) -> np.ndarray:
    w = np.array(w, dtype=float)
    w.setflags(write=False)
    return w


def _foot_vector(name: str, weight: object) -> np.ndarray:
    try:
        w = np.broadcast_to(np.asarray(weight, dtype=float), (3,)).copy()
    except (TypeError, ValueError):
        raise AllocationError(
            f"weights of foot {name!r}: {weight!r}; expected one value or three (x, y, z)"
        ) from None
    _check_positive(w, f"weights of foot {name!r}")
    return w


def _torso_vector(weight: object, n_torso: int) -> np.ndarray:
    try:
        w = np.broadcast_to(np.asarray(weight, dtype=float), (n_torso,)).copy()
    except (TypeError, ValueError):
        raise AllocationError(
            f"torso weights {weight!r}: expected one value or {n_torso}"
        ) from None
    _check_positive(w, "torso weights")
    return w


def _check_positive(w: np.ndarray, what: str) -> None:
    if not np.all(np.isfinite(w)) or np.any(w <= 0.0):
        raise AllocationError(f"{what} must be finite and > 0 (W_n positive definite); got {w}")


@dataclass(slots=True)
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
        self.weights: Weights = Weights.for_robot(robot) if weights is None else weights

    def set_weights(
        self,
        feet: Mapping[str, float | Sequence[float]] | None = None,
        torso: float | Sequence[float] | None = None,
    ) -> Weights:
        """Change weights between steps: ``feet={"rf": 100}``, ``torso=100``.

        Returns:
            The new weights (also the allocator's :attr:`weights` from now on).
        """
        w = self.weights
        for name, value in (feet or {}).items():
            w = w.with_foot(name, value)
        if torso is not None:
            w = w.with_torso(torso)
        self.weights = w
        return w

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
