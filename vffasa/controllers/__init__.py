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
from vffasa.errors import ControllerError, UnknownNameError
from vffasa.observers import make_observer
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
            ``observer`` may be a name ("none", "momentum"; VF-FASA and DC-PD only), with
            ``observer_bandwidth`` its K [1/s] (one value or one per coordinate) — the
            JSON-serializable form used by run specs and the command line.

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
    params = dict(params)
    bandwidth = params.pop("observer_bandwidth", None)
    observer = params.get("observer")
    if observer is None or isinstance(observer, str):
        if observer not in (None, "none") and name not in ("vf-fasa", "dc-pd"):
            raise ControllerError(f"an observer applies to vf-fasa and dc-pd, not {name!r}")
        if bandwidth is not None and observer in (None, "none"):
            raise ControllerError("observer_bandwidth given without an observer")
        built = make_observer(observer, robot, bandwidth)
        params.pop("observer", None)
        if built is not None:
            params["observer"] = built
    return cls(robot, **params)
