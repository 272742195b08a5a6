"""What the allocator can produce: a box bound on the generalized force B̂ u (eq. 28–31).

A disturbance estimate larger than anything the feet and torso can exert cannot be cancelled, and
an estimate that grows past it is wind-up. :class:`ForceLimits` holds the allocator's limits —
friction coefficient μ, largest normal force f_max, largest torso torque τ_max (eq. 31) — and
:meth:`ForceLimits.bound` maps them through the mapping matrix B̂ = [J_1ᵀ … J_kᵀ, E_τ] of the
current stance into the world-aligned (paper-order) generalized-force coordinates:

    |w_i| ≤ b_i = Σ_j |(T B̂)_ij| ū_j,   ū = [μ f_max, μ f_max, f_max] per foot, then τ_max,

where T maps Pinocchio's coordinates to the paper's (:mod:`vffasa.controllers._common`). Every u
with |f_x|, |f_y| ≤ μ f_max (inside the friction cone about an upward normal, |f_t| ≤ μ f_n ≤
μ f_max), 0 ≤ f_z ≤ f_max and |τ| ≤ τ_max satisfies it (triangle inequality), so ``b`` is an outer
bound of what any allocation can deliver with that stance. On sloped ground (normals tilted by at
most atan μ) the bound stays outer if each axis takes ``f_max √(1 + μ²)``; :meth:`bound` uses the
flat-ground box, which is the paper's setting.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from vffasa.errors import ObserverError

__all__ = ["ForceLimits"]


@dataclass(frozen=True)
class ForceLimits:
    """The allocator's limits of eq. (31), for bounding a disturbance estimate.

    Attributes:
        mu: Friction coefficient μ of the allocation's cones (paper: 0.5).
        f_max: Largest normal foot force [N] (paper: 300 N).
        tau_max: Largest torso torque magnitude [N m] (paper: 100 N m), one for all joints or one
            per torso joint.
    """

    mu: float = 0.5
    f_max: float = 300.0
    tau_max: float | tuple[float, ...] = 100.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.mu) and self.mu >= 0.0):
            raise ObserverError(
                f"limit mu = {self.mu}; expected a finite friction coefficient >= 0"
            )
        if not (math.isfinite(self.f_max) and self.f_max > 0.0):
            raise ObserverError(f"limit f_max = {self.f_max} N; expected finite and > 0")
        tau = np.atleast_1d(np.asarray(self.tau_max, dtype=float))
        if not (np.all(np.isfinite(tau)) and np.all(tau > 0.0)):
            raise ObserverError(f"limit tau_max = {self.tau_max} N m; expected finite and > 0")

    @classmethod
    def of(cls, allocator: object, mu: float = 0.5) -> ForceLimits:
        """The limits of ``allocator`` (a QP's μ, f_max, τ_max), else the ground's μ.

        The pseudoinverse enforces none: what the contacts can transmit is then the ground's
        friction ``mu`` (the plant's), with the paper's f_max = 300 N and τ_max = 100 N m.
        """
        f_max = getattr(allocator, "f_max", None)
        tau_max = getattr(allocator, "tau_max", None)
        own_mu = getattr(allocator, "mu", None)
        if own_mu is None or f_max is None or tau_max is None:
            return cls(mu=float(mu))
        mu = float(own_mu)
        tau = tuple(float(x) for x in np.atleast_1d(np.asarray(tau_max, dtype=float)))
        return cls(float(mu), float(f_max), tau[0] if len(set(tau)) == 1 else tau)

    def torque_vector(self, n_torso: int) -> np.ndarray:
        """τ_max for each of ``n_torso`` joints (n_torso,) [N m]."""
        tau = np.atleast_1d(np.asarray(self.tau_max, dtype=float))
        if tau.size == 1:
            return np.full(n_torso, float(tau[0]))
        if tau.size != n_torso:
            raise ObserverError(
                f"tau_max has {tau.size} entries; expected 1 or {n_torso} (one per torso joint)"
            )
        return tau

    def bound(
        self, T: np.ndarray, foot_jacobians: np.ndarray, n_torso: int, out: np.ndarray | None = None
    ) -> np.ndarray:
        """The box bound b (m,) of B̂ u in paper coordinates for one stance (see the module).

        Args:
            T: The Pinocchio → paper map (m, nv) at the measured orientation.
            foot_jacobians: The stance feet's world-aligned point Jacobians (k, 3, nv).
            n_torso: Number of torso joints.
            out: Optional buffer to write into.

        Returns:
            b [N m for moments and torso torques, N for forces], paper order.
        """
        jac = foot_jacobians
        b = np.zeros(T.shape[0]) if out is None else out
        k = jac.shape[0]
        if k:
            # (T J_iᵀ)_{a,c} for every foot i and axis c as one product, weighted by ū_c, summed.
            tj = jac.reshape(3 * k, -1).dot(T.T)  # row 3 i + c: (T J_iᵀ)_{:, c}
            np.abs(tj, out=tj)
            lim = np.array([self.mu * self.f_max, self.mu * self.f_max, self.f_max] * k)
            b[:] = lim.dot(tj)
        else:
            b[:] = 0.0
        if n_torso:
            b[T.shape[0] - n_torso :] += self.torque_vector(n_torso)
        return b

    def as_dict(self) -> dict[str, object]:
        """JSON-serializable limits."""
        tau = self.tau_max
        return {
            "mu": self.mu,
            "f_max": self.f_max,
            "tau_max": list(tau) if isinstance(tau, Sequence) else tau,
        }
