"""Controllers: each maps measured dynamics and a reference to a virtual force û (eq. 6).

:data:`CONTROLLERS` names the four controllers of the paper (and the paper-literal VF-MPC);
:func:`make_controller` builds one by name (the names used on the command line and in reports).
"""

from __future__ import annotations

from typing import Any

from vffasa.controllers.base import Controller, Reference, VirtualForce
from vffasa.controllers.pd import DCPD, MFPD
from vffasa.controllers.vf_fasa import VFFASA
from vffasa.controllers.vf_mpc import VFMPC, MPCVirtualForce, PaperVFMPC
from vffasa.errors import UnknownNameError
from vffasa.robot import Robot

__all__ = [
    "CONTROLLERS",
    "DCPD",
    "MFPD",
    "VFFASA",
    "VFMPC",
    "Controller",
    "MPCVirtualForce",
    "PaperVFMPC",
    "Reference",
    "VirtualForce",
    "make_controller",
]

#: The controllers by name: VF-FASA and the paper's three baselines (section IV); VF-MPC with
#: a Riccati terminal cost, and as the paper states it (its horizons, no terminal cost).
CONTROLLERS: dict[str, type[Controller]] = {
    "vf-fasa": VFFASA,
    "mf-pd": MFPD,
    "dc-pd": DCPD,
    "vf-mpc": VFMPC,
    "vf-mpc-paper": PaperVFMPC,
}


def make_controller(name: str, robot: Robot, **params: Any) -> Controller:
    """Build the controller called ``name`` for ``robot``.

    Args:
        name: One of :data:`CONTROLLERS` ("vf-fasa", "mf-pd", "dc-pd", "vf-mpc",
            "vf-mpc-paper").
        robot: The robot model.
        **params: Constructor parameters of that controller (poles, kp, kd, horizon, ...).

    Returns:
        The controller.

    Raises:
        UnknownNameError: An unknown controller name.
        ControllerError: Invalid parameters (see each controller).
    """
    try:
        cls = CONTROLLERS[name]
    except KeyError:
        raise UnknownNameError("controller", name, sorted(CONTROLLERS)) from None
    return cls(robot, **params)
