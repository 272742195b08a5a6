"""Disturbance observers: estimate the lumped disturbance d of the virtual-force model (eq. 7).

:class:`MomentumObserver` (De Luca & Mattone's generalized-momentum residual, in the paper's
world-aligned coordinates) estimates d from the delivered generalized force B̂ u and the measured
state, without acceleration; :class:`vffasa.controllers.VFFASA` and
:class:`vffasa.controllers.DCPD` subtract it from û when given one (``observer=``).
:data:`OBSERVERS` names them for the command line; :func:`make_observer` builds one by name.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from vffasa.errors import UnknownNameError
from vffasa.observers.limits import ForceLimits
from vffasa.observers.momentum import DEFAULT_BANDWIDTH, DisturbanceEstimate, MomentumObserver
from vffasa.robot import Robot

__all__ = [
    "DEFAULT_BANDWIDTH",
    "OBSERVERS",
    "DisturbanceEstimate",
    "ForceLimits",
    "MomentumObserver",
    "make_observer",
]

#: Observer names accepted on the command line ("none": no observer).
OBSERVERS: tuple[str, ...] = ("none", "momentum")


def make_observer(
    name: str | None,
    robot: Robot,
    bandwidth: float | Sequence[float] | np.ndarray | None = None,
    limits: ForceLimits | None = None,
) -> MomentumObserver | None:
    """The observer called ``name`` ("none" or None: no observer; "momentum").

    Raises:
        UnknownNameError: An unknown observer name.
        ObserverError: A bad bandwidth.
    """
    if name is None or name == "none":
        return None
    if name != "momentum":
        raise UnknownNameError("observer", name, OBSERVERS)
    return MomentumObserver(
        robot, DEFAULT_BANDWIDTH if bandwidth is None else bandwidth, limits=limits
    )
