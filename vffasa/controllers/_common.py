"""Shared machinery of the controllers: paper-frame errors, frame maps and gain validation.

All controllers work in the paper's world-aligned coordinates (:mod:`vffasa.state`) and return û
in Pinocchio's. With ``T = blockdiag(R, R, I)`` reordered to the paper order (angular first),
a Pinocchio velocity v maps to ``T v`` and a paper-frame generalized force ``w`` to ``Tᵀ w``.

A paper-frame acceleration ẍ = [ω̇_w, p̈_w, q̈_torso] maps to Pinocchio's ``a`` by
``ω̇_local = Rᵀ ω̇_w`` and ``v̇_lin = Rᵀ p̈_w - ω × v_lin`` (Pinocchio's linear acceleration is the
spatial one in the base frame: ``p̈_w = R (v̇_lin + ω × v_lin)``), i.e. ``a = Tᵀ ẍ - c`` with
``c = [ω × v_lin, 0, 0]``.

The per-call code is written for speed (one numpy call costs about a microsecond): buffers and
index maps are built once in the constructor.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from vffasa.controllers.base import Controller, Reference, VirtualForce
from vffasa.errors import ControllerError, GainError
from vffasa.robot import Dynamics, Robot
from vffasa.state import state_names

if TYPE_CHECKING:
    from vffasa.observers import MomentumObserver

__all__ = ["PaperFrameController", "validate_gains"]


def validate_gains(
    name: str,
    values: Sequence[float] | np.ndarray,
    size: int,
    names: Sequence[str],
    unit: str,
) -> np.ndarray:
    """Check a per-coordinate gain vector: length, finiteness, non-negativity.

    Args:
        name: Gain name for messages ("kp", "kd", ...).
        values: The gains, in paper order.
        size: Expected length (6 + n_torso).
        names: Coordinate names (paper order).
        unit: Unit string for messages.

    Returns:
        A read-only float copy.

    Raises:
        GainError: Wrong length, non-finite or negative entries.
    """
    try:
        arr = np.array(values, dtype=float).ravel()
    except (TypeError, ValueError) as exc:
        raise GainError(f"{name} is not a vector of numbers: {values!r}") from exc
    if arr.shape != (size,):
        raise GainError(
            f"{name} has {arr.shape[0]} entries; expected {size}, one per coordinate "
            f"{list(names)} [{unit}]"
        )
    bad = np.flatnonzero(~np.isfinite(arr))
    if bad.size:
        i = int(bad[0])
        raise GainError(f"{name}[{i}] ({names[i]}) is {arr[i]}; expected a finite gain [{unit}]")
    neg = np.flatnonzero(arr < 0.0)
    if neg.size:
        i = int(neg[0])
        raise GainError(
            f"{name}[{i}] ({names[i]}) is {arr[i]}; expected a non-negative gain [{unit}]"
        )
    arr.setflags(write=False)
    return arr


def torso_repeat(base: Sequence[float], torso: Sequence[float], n_torso: int) -> np.ndarray:
    """Per-coordinate defaults: six base values, then torso value j mod len(torso) for joint j."""
    return np.array(list(base) + [torso[j % len(torso)] for j in range(n_torso)], dtype=float)


class PaperFrameController(Controller):
    """Base of the controllers here: errors on R³ × SO(3) and the paper/Pinocchio frame maps.

    Args:
        robot: The robot model.
    """

    def __init__(self, robot: Robot) -> None:
        super().__init__(robot)
        m = self.size
        nv = robot.nv
        if nv != m:
            raise ControllerError(f"robot has nv = {nv}; expected 6 + n_torso = {m}")
        self.coordinate_names: tuple[str, ...] = state_names(robot.torso_joints)
        self._m = m
        self._shape = (m,)
        # T maps Pinocchio velocities / forces to paper coordinates: T[0:3, 3:6] and T[3:6, 0:3]
        # hold ^wR_b (angular first in the paper's order), the torso block is the identity.
        T = np.zeros((nv, nv))
        T[6:, 6:] = np.eye(nv - 6)
        self._T = T
        self._TT = T.T
        # e = q[_qidx] - q_d, then its first three entries replaced by the SO(3) error.
        self._qidx = np.array([0, 0, 0, 0, 1, 2, *range(7, 7 + robot.n_torso)])
        self._rd_key: list[float] | None = None
        self._rd_t = np.eye(3)

    # ------------------------------------------------------------------ observer
    def _attach_observer(self, observer: MomentumObserver | None, diagonal: bool) -> None:
        """Keep ``observer`` and make it observe d for this controller's model (full/diagonal)."""
        if observer is not None:
            if observer.robot.nv != self._m:
                raise ControllerError(
                    f"observer is built for a robot with nv = {observer.robot.nv}; expected "
                    f"{self._m} ({self.robot.name!r})"
                )
            observer.diagonal_inertia = diagonal
        self.observer = observer
        self._delivered: np.ndarray | None = None

    def feedback(self, dynamics: Dynamics, delivered: np.ndarray) -> None:
        """Keep the delivered B̂ u [N, N m] for the observer's next update.

        The observer updates at the start of the next :meth:`virtual_force`, with that tick's
        measured dynamics: the force delivered now acts on the robot until then.
        """
        if self.observer is not None:
            self._delivered = delivered

    def _observe(self, dynamics: Dynamics) -> None:
        """One observer update at this tick (before û), with the force delivered since the last."""
        observer = self.observer
        if observer is not None:
            delivered, self._delivered = self._delivered, None
            observer.update(dynamics, delivered, observer.period)

    def reset(self) -> None:
        """Forget the observer's state before a new run."""
        self._delivered = None
        if self.observer is not None:
            self.observer.reset()

    def _observer_parameters(self, out: dict[str, object]) -> dict[str, object]:
        out["observer"] = None if self.observer is None else self.observer.parameters()
        return out

    # ------------------------------------------------------------------ per-call pieces
    def _reference_arrays(self, reference: Reference) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q_d, q̇_d, q̈_d as float arrays of the right size (finiteness is checked on û)."""
        rq, rv, ra = reference.q_d, reference.v_d, reference.a_d
        shape = self._shape
        if (
            type(rq) is not np.ndarray
            or type(rv) is not np.ndarray
            or type(ra) is not np.ndarray
            or rq.shape != shape
            or rv.shape != shape
            or ra.shape != shape
        ):
            reference.check(self._m)
            rq, rv, ra = (np.asarray(x, dtype=float) for x in (rq, rv, ra))
        return rq, rv, ra

    def _errors(
        self, dynamics: Dynamics, rq: np.ndarray, rv: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Set T from ^wR_b and return ``(e, ė)`` in paper order (eq. 16).

        ``e = [log3(R R_dᵀ), p - p_d, q_t - q_td]`` and ``ė = T v - q̇_d``.
        """
        R = dynamics.rotation
        T = self._T
        T[0:3, 3:6] = R
        T[3:6, 0:3] = R
        key = rq.tolist()[:3]
        if key != self._rd_key:
            self._rd_t = np.asarray(pin.rpy.rpyToMatrix(*key)).T.copy()
            self._rd_key = key
        e = dynamics.q[self._qidx]
        e -= rq
        e[0:3] = pin.log3(R.dot(self._rd_t))
        ed = self._T.dot(dynamics.v)
        ed -= rv
        return e, ed

    @staticmethod
    def _subtract_velocity_product(a: np.ndarray, v: np.ndarray) -> None:
        """``a[0:3] -= ω × v_lin`` (the map of a world linear acceleration to Pinocchio's)."""
        v0, v1, v2, w0, w1, w2 = v[:6].tolist()
        a[0] -= w1 * v2 - w2 * v1
        a[1] -= w2 * v0 - w0 * v2
        a[2] -= w0 * v1 - w1 * v0

    def _world_diagonal_inertia(self, M: np.ndarray) -> np.ndarray:
        """Diagonal of the world-aligned inertia ``M_w = T M Tᵀ`` (m,) [kg, kg m²]."""
        T = self._T
        return (T.dot(M) * T).sum(axis=1)

    def _result(
        self, reference: Reference, u: np.ndarray, e: np.ndarray, ed: np.ndarray
    ) -> VirtualForce:
        """Check û and wrap it with its paper-frame parts and the errors."""
        if not math.isfinite(sum(u.tolist())):
            reference.check(self._m)  # names the bad reference entry, if that is the cause
            raise ControllerError(
                f"{self.name}: the virtual force is not finite ({u.tolist()}); expected finite "
                "dynamics terms (M, nle, damping) and reference"
            )
        w = self._T.dot(u)
        return VirtualForce(u, w[0:3], w[3:6], w[6:], e, ed)

    def _check_dynamics(self, dynamics: Dynamics) -> None:
        if dynamics.nv != self._m:
            raise ControllerError(
                f"dynamics has nv = {dynamics.nv}; expected {self._m} for robot {self.robot.name!r}"
            )
