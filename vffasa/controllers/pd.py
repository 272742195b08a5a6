"""The paper's PD baselines (section IV): model-free PD (MF-PD) and PD with dynamic compensation.

Both act in the paper's world-aligned coordinates on the errors of eq. (16), taken on R³ × SO(3):

* MF-PD: ``û = -Kp e - Kd ė`` — no model term, so under gravity its steady state sags by
  ``Kp^{-1} G`` (in paper coordinates).
* DC-PD: ``û = -Kp e - Kd ė + M q̈_d + C q̇ + G - f_r`` — the PD plus the feedforward of eq. (18)
  (with the measured q̇ in the velocity-product term), so at rest in the reference û = G.

Default gains are the paper's (section IV), in paper order
``[roll, pitch, yaw, px, py, pz, q_f1, q_h1]``; for another number of torso joints, every torso
joint gets the paper's torso gain (110 N m/rad, 10 N m s/rad; the two torso joints of the paper
share their values) and a robot without torso joints keeps the six base gains.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from vffasa.controllers._common import PaperFrameController, torso_repeat, validate_gains
from vffasa.controllers.base import Reference, VirtualForce
from vffasa.paper import DCPD_KD, MFPD_KD, PD_KP
from vffasa.robot import Dynamics, Robot

if TYPE_CHECKING:
    from vffasa.observers import MomentumObserver

__all__ = [
    "DCPD",
    "DCPD_KD",
    "MFPD",
    "MFPD_KD",
    "PAPER_KP",
    "paper_pd_gains",
]

#: The paper's gains (:mod:`vffasa.paper`): kp of both PDs, kd of MF-PD and of DC-PD.
PAPER_KP = PD_KP

_UNITS_KP = "N m/rad for angles, N/m for positions"
_UNITS_KD = "N m s/rad for angles, N s/m for positions"


def paper_pd_gains(controller: str, n_torso: int) -> tuple[np.ndarray, np.ndarray]:
    """Default (kp, kd) for "mf-pd" or "dc-pd" and ``n_torso`` torso joints (paper order)."""
    kd = MFPD_KD if controller == "mf-pd" else DCPD_KD
    return (
        torso_repeat(PAPER_KP[:6], PAPER_KP[6:], n_torso),
        torso_repeat(kd[:6], kd[6:], n_torso),
    )


class _PD(PaperFrameController):
    """Shared PD part: ``-Kp e - Kd ė`` in paper coordinates."""

    def __init__(
        self,
        robot: Robot,
        kp: Sequence[float] | np.ndarray | None = None,
        kd: Sequence[float] | np.ndarray | None = None,
    ) -> None:
        super().__init__(robot)
        dkp, dkd = paper_pd_gains(self.name, robot.n_torso)
        names = self.coordinate_names
        self.kp = validate_gains("kp", dkp if kp is None else kp, self._m, names, _UNITS_KP)
        self.kd = validate_gains("kd", dkd if kd is None else kd, self._m, names, _UNITS_KD)
        self._nkp = -np.asarray(self.kp)
        self._nkd = -np.asarray(self.kd)

    def parameters(self) -> dict[str, object]:
        """Name and gains (paper order)."""
        return {
            "name": self.name,
            "kp": self.kp.tolist(),
            "kd": self.kd.tolist(),
            "coordinates": list(self.coordinate_names),
        }


class MFPD(_PD):
    """Model-free PD: ``û = -Kp e - Kd ė`` in paper coordinates (section IV).

    Args:
        robot: The robot model.
        kp: Proportional gains (6 + n_torso,) in paper order [N m/rad, N/m]. Default: the paper's.
        kd: Derivative gains (6 + n_torso,) [N m s/rad, N s/m]. Default: the paper's MF-PD ones.

    Raises:
        GainError: A gain vector of the wrong length, or with negative or non-finite entries.
    """

    name = "mf-pd"

    def virtual_force(self, dynamics: Dynamics, reference: Reference) -> VirtualForce:
        """û = Tᵀ (-Kp e - Kd ė) [N, N m].

        Raises:
            ReferenceTrajectoryError: A reference of the wrong size or with non-finite entries.
        """
        if dynamics.v.shape != self._shape:
            self._check_dynamics(dynamics)
        rq, rv, ra = self._reference_arrays(reference)
        if not math.isfinite(sum(ra.tolist())):  # unused by the law, but still a bad reference
            reference.check(self._m)
        e, ed = self._errors(dynamics, rq, rv)
        w = self._nkp * e
        w += self._nkd * ed
        return self._result(reference, self._TT.dot(w), e, ed)


class DCPD(_PD):
    """PD with dynamic compensation: ``û = -Kp e - Kd ė + M q̈_d + C q̇ + G - f_r`` (section IV).

    The compensation is eq. (18)'s feedforward with the measured velocity in C q̇; q̈_d (paper
    coordinates) is mapped to Pinocchio's acceleration as in VF-FASA, so the compensation equals
    ``pin.rnea(q, v, a_d) - f_r``.

    Args:
        robot: The robot model.
        kp: Proportional gains (6 + n_torso,) in paper order [N m/rad, N/m]. Default: the paper's.
        kd: Derivative gains (6 + n_torso,) [N m s/rad, N s/m]. Default: the paper's DC-PD ones.
        diagonal_inertia: Use only the diagonal of the world-aligned inertia ``diag(T M Tᵀ)`` in
            the compensation, as the paper's simulation does (see :class:`VFFASA`).
        observer: A disturbance observer whose estimate d̂ the law subtracts, as in
            :class:`VFFASA` (for a comparison of the two laws with the same compensation).

    Raises:
        GainError: A gain vector of the wrong length, or with negative or non-finite entries.
    """

    name = "dc-pd"

    def __init__(
        self,
        robot: Robot,
        kp: Sequence[float] | np.ndarray | None = None,
        kd: Sequence[float] | np.ndarray | None = None,
        diagonal_inertia: bool = False,
        observer: MomentumObserver | None = None,
    ) -> None:
        super().__init__(robot, kp, kd)
        self.diagonal_inertia = bool(diagonal_inertia)
        self._attach_observer(observer, self.diagonal_inertia)

    def virtual_force(self, dynamics: Dynamics, reference: Reference) -> VirtualForce:
        """û = Tᵀ (-Kp e - Kd ė) + M a_d + nle - f_r [N, N m].

        Raises:
            ReferenceTrajectoryError: A reference of the wrong size or with non-finite entries.
        """
        if dynamics.v.shape != self._shape:
            self._check_dynamics(dynamics)
        rq, rv, ra = self._reference_arrays(reference)
        self._observe(dynamics)  # with an observer: its update for this tick, before û
        e, ed = self._errors(dynamics, rq, rv)
        w = self._nkp * e
        w += self._nkd * ed
        M = dynamics.M
        if self.diagonal_inertia:
            w += self._world_diagonal_inertia(M) * ra
            c = np.zeros(self._m)
            self._subtract_velocity_product(c, dynamics.v)
            u = self._TT.dot(w)
            u += M.dot(c)
        else:
            a = self._TT.dot(ra)
            self._subtract_velocity_product(a, dynamics.v)
            u = M.dot(a)
            u += self._TT.dot(w)
        u += dynamics.nle
        u -= dynamics.damping_force
        if self.observer is not None:
            u -= self.observer.d_hat
        return self._result(reference, u, e, ed)

    def parameters(self) -> dict[str, object]:
        """Name, gains (paper order) and the inertia option."""
        out = super().parameters()
        out["diagonal_inertia"] = self.diagonal_inertia
        return self._observer_parameters(out)
