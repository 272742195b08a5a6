"""Controllers: each maps measured dynamics and a reference to a virtual force û (eq. 6)."""

from vffasa.controllers.base import Controller, Reference, VirtualForce

__all__ = ["Controller", "Reference", "VirtualForce"]
