"""Reference configurations from SRDF files.

Most robot descriptions ship an SRDF whose ``<group_state>`` entries name poses such as
"standing". :func:`reference_configuration` reads one into the joint vector that
:meth:`vffasa.Robot.from_urdf` takes as ``reference_q`` (the pose at which the non-torso joints are
locked).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin

from vffasa.errors import UnknownNameError, URDFError
from vffasa.native_stderr import captured_stderr

__all__ = ["reference_configuration"]


def reference_configuration(
    urdf: str | Path, srdf: str | Path, state: str = "standing"
) -> np.ndarray:
    """The joint positions (without the floating base) of an SRDF group state.

    Args:
        urdf: The robot's URDF.
        srdf: Its SRDF.
        state: Name of the ``<group_state>`` to read.

    Returns:
        The configuration of the URDF's joints, in Pinocchio's order (nq − 7,).

    Raises:
        URDFError: A missing or unreadable URDF or SRDF.
        UnknownNameError: No group state of that name.
    """
    urdf, srdf = Path(urdf), Path(srdf)
    for path in (urdf, srdf):
        if not path.is_file():
            raise URDFError(f"file not found: {path}")
    _check_values(srdf)
    with captured_stderr() as native:  # urdfdom and the SRDF reader print on fd 2
        try:
            model = pin.buildModelFromUrdf(str(urdf), pin.JointModelFreeFlyer())
            pin.loadReferenceConfigurations(model, str(srdf), False)
            error = None
        except (RuntimeError, ValueError) as exc:
            error = exc
    if error is not None:
        text = str(error).strip()
        first = native.first_error() or (text.splitlines()[0] if text else repr(error))
        raise URDFError(f"cannot read {srdf} for {urdf}: {first}") from error
    if native.first_error():  # Pinocchio reports a value it could not use and goes on with 0
        raise URDFError(f"{srdf}: {native.first_error()}")
    states = {
        str(e.key()): np.asarray(e.data(), dtype=float) for e in model.referenceConfigurations
    }
    if state not in states:
        raise UnknownNameError("SRDF group state", state, sorted(states))
    return states[state][7:].copy()


def _check_values(srdf: Path) -> None:
    """Refuse a group state whose joint values are not finite numbers (read as 0 otherwise)."""
    try:
        root = ET.parse(str(srdf)).getroot()
    except (OSError, ET.ParseError) as exc:
        raise URDFError(f"cannot read SRDF {srdf}: {exc}") from None
    for state in root.iter("group_state"):
        for joint in state.iter("joint"):
            text = joint.get("value", "")
            try:
                values = [float(x) for x in text.split()]
            except ValueError:
                values = []
            if not values or not all(math.isfinite(v) for v in values):
                raise URDFError(
                    f"{srdf}: group state {state.get('name')!r}, joint {joint.get('name')!r} has "
                    f"value {text!r}; expected finite numbers [rad or m]"
                )
