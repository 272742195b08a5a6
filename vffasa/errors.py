"""Exceptions and warnings raised by vffasa.

Every error the library raises on bad input derives from :class:`VFFASAError`, so a caller can
catch one type. Each subclass says what was wrong and what was expected, and carries the data a
program needs to react (the valid names, the offending pole, the solver status).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

__all__ = [
    "AllocationError",
    "ArgumentRangeError",
    "ConfigurationError",
    "ControllerError",
    "GainError",
    "JointTypeError",
    "LogError",
    "ObserverError",
    "OutputPathError",
    "PhysicalInertiaWarning",
    "PoleError",
    "ReferenceTrajectoryError",
    "ScenarioError",
    "SingularMappingError",
    "StanceError",
    "URDFError",
    "UnknownNameError",
    "VFFASAError",
]


class VFFASAError(Exception):
    """Root of every error raised by vffasa on bad input or an impossible request."""


class URDFError(VFFASAError):
    """A robot description is missing, unreadable or malformed."""


class UnknownNameError(VFFASAError, KeyError):
    """A joint, frame, foot or other name that the model does not have.

    Attributes:
        kind: What kind of name it is ("joint", "frame", "foot", ...).
        name: The name asked for.
        valid: The names that would have been accepted.
    """

    def __init__(self, kind: str, name: str, valid: Iterable[str]) -> None:
        self.kind = kind
        self.name = name
        self.valid = tuple(valid)
        shown = ", ".join(self.valid[:40]) + (" ..." if len(self.valid) > 40 else "")
        super().__init__(f"unknown {kind} {name!r}; expected one of: {shown}")

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0])


class JointTypeError(VFFASAError):
    """A joint named as a torso joint is not a one-degree-of-freedom joint."""


class ConfigurationError(VFFASAError):
    """A configuration or velocity of the wrong size, non-finite, or with a bad quaternion."""


class StanceError(VFFASAError):
    """A stance that cannot be used: feet not below the base, unknown or repeated stance feet."""


class SingularMappingError(VFFASAError):
    """The mapping matrix B̂ (eq. 29) has lost rank, so eq. (38) has no unique solution.

    Attributes:
        singular_values: Singular values of the (weighted) mapping matrix.
    """

    def __init__(self, message: str, singular_values: Sequence[float] = ()) -> None:
        self.singular_values = tuple(float(s) for s in singular_values)
        super().__init__(message)


class AllocationError(VFFASAError):
    """A force allocation request that cannot be posed (NaN demand, f_min > f_max, ...)."""


class ControllerError(VFFASAError):
    """A controller constructed or called with invalid parameters."""


class GainError(ControllerError):
    """A gain vector of the wrong length, a negative or non-finite gain."""


class PoleError(ControllerError):
    """A FASA pole set that violates eq. (15): an unstable pole or a singular V(Z, F).

    Attributes:
        index: Index of the offending pole (or -1 when the whole set is at fault).
        pole: The offending pole value.
    """

    def __init__(self, message: str, index: int = -1, pole: complex | float | None = None) -> None:
        self.index = index
        self.pole = pole
        super().__init__(message)


class ObserverError(ControllerError):
    """A disturbance observer was given a bad bandwidth, limit or input."""


class ReferenceTrajectoryError(ControllerError):
    """A reference (q_d, q̇_d, q̈_d) of the wrong size or with non-finite entries."""


class ScenarioError(VFFASAError):
    """A scenario, gait or terrain description that is inconsistent or unknown."""


class LogError(VFFASAError):
    """A run log that is missing, truncated or not a vffasa log."""


class OutputPathError(VFFASAError):
    """An output path that cannot be written: a file where a directory is needed, no permission."""


class ArgumentRangeError(VFFASAError):
    """A number outside the range an option or parameter accepts (checked before any work)."""


class PhysicalInertiaWarning(UserWarning):
    """A link inertia that no rigid body can have.

    Either not positive definite, or a principal moment larger than the sum of the other two.
    Other engines (MuJoCo, Gazebo) refuse such a model.
    """
