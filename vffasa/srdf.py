"""Reference configurations from SRDF files.

Most robot descriptions ship an SRDF whose ``<group_state>`` entries name poses such as
"standing". :func:`reference_configuration` reads one into the joint vector that
:meth:`vffasa.Robot.from_urdf` takes as ``reference_q`` (the pose at which the non-torso joints are
locked).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin

from vffasa.errors import UnknownNameError, URDFError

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
    try:
        model = pin.buildModelFromUrdf(str(urdf), pin.JointModelFreeFlyer())
        pin.loadReferenceConfigurations(model, str(srdf), False)
    except (RuntimeError, ValueError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise URDFError(f"cannot read {srdf} for {urdf}: {first}") from exc
    states = {
        str(e.key()): np.asarray(e.data(), dtype=float) for e in model.referenceConfigurations
    }
    if state not in states:
        raise UnknownNameError("SRDF group state", state, sorted(states))
    return states[state][7:].copy()
