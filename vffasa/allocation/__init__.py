"""Allocation of a virtual force û to foot contact forces and torso torques (eq. 28–38)."""

from vffasa.allocation.base import Allocation, AllocationStatus, Allocator, Weights

__all__ = ["Allocation", "AllocationStatus", "Allocator", "Weights"]
