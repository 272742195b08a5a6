"""Allocation of a virtual force û to foot contact forces and torso torques (eq. 28–38).

* :class:`WeightedPseudoInverse` — eq. (37)–(38), what the paper derives and uses; no limits.
* :class:`QPAllocator` — eq. (31) on ProxSuite: friction cones, normal-force and torque limits.

``make_allocator("qp", robot, mu=0.5)`` builds one by name (:data:`ALLOCATORS`).
"""

from __future__ import annotations

from typing import Any

from vffasa.allocation.base import Allocation, AllocationStatus, Allocator, Weights
from vffasa.allocation.friction import (
    CONE_KINDS,
    ConeKind,
    FrictionCone,
    check_normal,
    tangent_basis,
)
from vffasa.allocation.mapping import (
    MappingWorkspace,
    assemble_input,
    input_names,
    input_size,
    mapping_matrix,
    split_input,
)
from vffasa.allocation.pinv import WeightedPseudoInverse, check_demand, weighted_pinv
from vffasa.allocation.qp import QPAllocator
from vffasa.errors import UnknownNameError
from vffasa.robot import Robot

__all__ = [
    "ALLOCATORS",
    "CONE_KINDS",
    "Allocation",
    "AllocationStatus",
    "Allocator",
    "ConeKind",
    "FrictionCone",
    "MappingWorkspace",
    "QPAllocator",
    "WeightedPseudoInverse",
    "Weights",
    "assemble_input",
    "check_demand",
    "check_normal",
    "input_names",
    "input_size",
    "make_allocator",
    "mapping_matrix",
    "split_input",
    "tangent_basis",
    "weighted_pinv",
]

#: Allocators by name, for configuration files and the command line.
ALLOCATORS: dict[str, type[Allocator]] = {"pinv": WeightedPseudoInverse, "qp": QPAllocator}


def make_allocator(name: str, robot: Robot, **params: Any) -> Allocator:
    """Build the allocator called ``name`` ("pinv" or "qp") for ``robot`` with ``params``.

    Raises:
        UnknownNameError: An unknown allocator name.
    """
    if name not in ALLOCATORS:
        raise UnknownNameError("allocator", name, sorted(ALLOCATORS))
    return ALLOCATORS[name](robot, **params)
