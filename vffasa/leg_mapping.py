"""The paper's leg model as a control-step leg layer: massless legs, τ_leg = −J_legᵀ f.

:class:`MasslessLegs` maps the allocated stance-foot forces to leg joint torques the way section
II.A states ("foot contact forces are mapped to joint torques via kinematic transformations"): at
the leg angles that put each foot on its measured world point (inverse kinematics on the full
URDF model, :class:`vffasa.legs.LegKinematics`), τ_leg = −J_legᵀ f. The legs' own weight and
dynamics are neglected, as in the paper; a full-body plant needs their compensation on top.
"""

from __future__ import annotations

import numpy as np

from vffasa.legs import LegKinematics, LegTorques
from vffasa.measurement import MeasuredState
from vffasa.robot import Dynamics, Robot

__all__ = ["MasslessLegs"]


class MasslessLegs:
    """Leg joint torques of massless stance legs (a :class:`vffasa.control_step.LegMapping`).

    Args:
        robot: The reduced model; its URDF must have legs between the torso links and the feet.

    Attributes:
        last: The last result with its checks (effort limits, reach, IK convergence).
    """

    def __init__(self, robot: Robot) -> None:
        self.kinematics = LegKinematics(robot)
        self.last: LegTorques | None = None

    def joint_torques(
        self, state: MeasuredState, dynamics: Dynamics, forces: np.ndarray
    ) -> tuple[tuple[str, ...], np.ndarray]:
        """Joint names and torques [N m] of the stance legs, legs in stance order."""
        res = self.kinematics.evaluate(dynamics, forces)
        self.last = res
        names = tuple(n for foot in res.stance for n in res.joint_names[foot])
        parts = [res.torques[foot] for foot in res.stance]
        return names, np.concatenate(parts) if parts else np.zeros(0)

    def reset(self) -> None:
        """Forget the IK warm starts."""
        self.kinematics.reset()
        self.last = None
