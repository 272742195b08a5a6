"""VF-FASA: the paper's virtual-force fully-actuated-system controller (section III.B, eq. 16–21).

The virtual-force dynamics (eq. 7) ``M q̈ + C q̇ + G - f_r = û`` are written for the tracking error
(eq. 17), the feedforward of eq. (18) cancels the reference's dynamics and the FASA feedback of
eq. (21) places the poles of ``ë = -A0 e - A1 ė``. Together they collapse to

    û = M (q̈_d - A0 e - A1 ė) + C q̇ + G - f_r,

with ``A0 = diag(κ_i κ_{i+m})``, ``A1 = -diag(κ_i + κ_{i+m})`` from the poles (eq. 14 with
Z = [I I], :func:`vffasa.fasa.paper_design`). Coordinates are the paper's, world-aligned: the
reference acceleration ``ẍ_ref = q̈_d - A0 e - A1 ė`` is mapped to Pinocchio's acceleration
``a`` (:mod:`vffasa.controllers._common`) and ``û = M a + nle - f_r`` — the same as
``pin.rnea(q, v, a) - f_r``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from vffasa.controllers._common import PaperFrameController
from vffasa.controllers.base import Reference, VirtualForce
from vffasa.errors import PoleError
from vffasa.fasa import SecondOrderDesign, default_poles, paper_design
from vffasa.robot import Dynamics, Robot

if TYPE_CHECKING:
    from vffasa.observers import MomentumObserver

__all__ = ["VFFASA"]


class VFFASA(PaperFrameController):
    """VF-FASA virtual-force law (eq. 18 + eq. 21).

    Args:
        robot: The robot model.
        poles: The 2m closed-loop poles [1/s] (m = 6 + n_torso): coordinate i of the paper order
            gets (poles[i], poles[i + m]). Default :func:`vffasa.fasa.default_poles` — the
            paper's 16 poles (:data:`vffasa.fasa.PAPER_POLES`) on the crocodile.
        diagonal_inertia: Use only the diagonal of the inertia matrix in the controller's model,
            as the paper's simulation does ("the non-diagonal elements of the inertia matrix are
            neglected in the controller's dynamic model", section IV). The diagonal is taken in
            the paper's world-aligned coordinates, ``D = diag(T M Tᵀ)``, so that each paper
            coordinate keeps its own inertia; the velocity-product and gravity terms stay exact.
            Then ``û = Tᵀ D ẍ_ref - M c + nle - f_r`` (``c = [ω × v_lin, 0, 0]``, the frame term of
            the acceleration map; with ``D = T M Tᵀ`` this is the full-model law). Default
            False: the full M (then the closed loop on a perfect model is exactly linear).
        observer: A disturbance observer (:class:`vffasa.observers.MomentumObserver`) whose
            estimate d̂ of the lumped disturbance of eq. (7), M q̈ + C q̇ + G − f_r = û + d, the law
            cancels: û = M (q̈_d − A0 e − A1 ė) + C q̇ + G − f_r − d̂. d̂ is bounded by what the
            allocator's limits can produce (:class:`vffasa.observers.ForceLimits`). The
            observer is set to this controller's model (full or diagonal inertia). Each
            :meth:`virtual_force` first updates it with this tick's dynamics and the B̂ u the
            allocation delivered at the previous tick (given through :meth:`feedback`, which
            :class:`vffasa.ControlStep` calls after every allocation) — so call
            :meth:`virtual_force` once per tick. Default None: the paper's law.

    Attributes:
        design: The pole placement (A0, A1, poles).

    Raises:
        PoleError: Wrong number of poles, an unstable pole, a pair of equal poles, or a complex
            pole without its conjugate as partner.
    """

    name = "vf-fasa"

    def __init__(
        self,
        robot: Robot,
        poles: Sequence[complex] | np.ndarray | None = None,
        diagonal_inertia: bool = False,
        observer: MomentumObserver | None = None,
    ) -> None:
        super().__init__(robot)
        m = self._m
        k = default_poles(robot.n_torso) if poles is None else np.asarray(poles)
        if k.ndim != 1 or k.shape[0] != 2 * m:
            raise PoleError(
                f"got {k.shape} poles; expected {2 * m} poles for {m} coordinates "
                f"{list(self.coordinate_names)}: (κ_i, κ_i+{m}) for coordinate i"
            )
        self.design: SecondOrderDesign = paper_design(k, self.coordinate_names)
        self.diagonal_inertia = bool(diagonal_inertia)
        self._a0 = np.array(self.design.A0)
        self._a1 = np.array(self.design.A1)
        self._attach_observer(observer, self.diagonal_inertia)

    @property
    def A0(self) -> np.ndarray:
        """Diagonal of A_0 (m,) [1/s²], paper order."""
        return self.design.A0

    @property
    def A1(self) -> np.ndarray:
        """Diagonal of A_1 (m,) [1/s], paper order."""
        return self.design.A1

    def virtual_force(self, dynamics: Dynamics, reference: Reference) -> VirtualForce:
        """û = M (q̈_d - A0 e - A1 ė) + C q̇ + G - f_r [- d̂] (eq. 18 + 21), Pinocchio's coordinates.

        Args:
            dynamics: Robot terms at the measured state.
            reference: q_d, q̇_d, q̈_d in paper order [rad, m, rad/s, m/s, rad/s², m/s²].

        Returns:
            û [N, N m] with its world-frame parts and the errors e, ė.

        Raises:
            ReferenceTrajectoryError: A reference of the wrong size or with non-finite entries.
            ControllerError: Dynamics of the wrong size or a non-finite result.
        """
        if dynamics.v.shape != self._shape:
            self._check_dynamics(dynamics)
        rq, rv, ra = self._reference_arrays(reference)
        self._observe(dynamics)  # with an observer: its update for this tick, before û
        e, ed = self._errors(dynamics, rq, rv)
        x = ra - self._a0 * e  # ẍ_ref = q̈_d - A0 e - A1 ė, paper order (world-aligned)
        x -= self._a1 * ed
        if self.diagonal_inertia:
            M = dynamics.M
            d = self._world_diagonal_inertia(M)
            c = np.zeros(self._m)
            self._subtract_velocity_product(c, dynamics.v)  # c holds -[ω × v_lin, 0]
            u = self._TT.dot(d * x)
            u += M.dot(c)
        else:
            a = self._TT.dot(x)
            self._subtract_velocity_product(a, dynamics.v)
            u = dynamics.M.dot(a)
        u += dynamics.nle
        u -= dynamics.damping_force
        if self.observer is not None:
            u -= self.observer.d_hat
        return self._result(reference, u, e, ed)

    def parameters(self) -> dict[str, object]:
        """Name, poles [1/s] (real, or [re, im] pairs), gains A0 [1/s²], A1 [1/s], options."""
        p = self.design.poles
        poles: list[object] = (
            [[float(z.real), float(z.imag)] for z in p] if np.iscomplexobj(p) else p.tolist()
        )
        return self._observer_parameters(
            {
                "name": self.name,
                "poles": poles,
                "A0": self.design.A0.tolist(),
                "A1": self.design.A1.tolist(),
                "diagonal_inertia": self.diagonal_inertia,
                "coordinates": list(self.coordinate_names),
            }
        )
