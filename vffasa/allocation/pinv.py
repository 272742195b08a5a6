"""The weighted pseudoinverse of eq. (37)–(38): the allocation the paper derives and uses.

Minimizing ½ uᵀ W_n u subject to B̂ u = û alone (the Lagrangian of eq. 32 carries the equality only)
gives

    u = W_n⁻¹ B̂ᵀ (B̂ W_n⁻¹ B̂ᵀ)⁻¹ û.                                                (37)

It enforces none of eq. (31)'s inequalities (friction cone, 0 < f_z < f_max, |τ| < τ_max): a foot
may be asked to pull or to slip. :class:`vffasa.allocation.QPAllocator` enforces them.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence

import numpy as np
from scipy.linalg import lapack

from vffasa.allocation.base import Allocation, AllocationStatus, Allocator, Weights
from vffasa.allocation.mapping import MappingWorkspace
from vffasa.errors import AllocationError, SingularMappingError
from vffasa.robot import Dynamics, Robot

__all__ = [
    "WeightedPseudoInverse",
    "check_demand",
    "finish",
    "weighted_pinv",
]

_F64 = np.dtype(float)
_dposv = lapack.dposv
_dpocon = lapack.dpocon
#: The cheap pivot-ratio check hands over to LAPACK's estimator below sqrt(rcond) times this.
_SQRT_GUARD = 1.0


def check_demand(u_hat: np.ndarray, nv: int) -> np.ndarray:
    """Validate a virtual force û: shape (nv,) and finite entries.

    Raises:
        AllocationError: Wrong shape, or a NaN, infinite or overflowing entry.
    """
    u = u_hat if type(u_hat) is np.ndarray and u_hat.dtype == _F64 else np.asarray(u_hat, float)
    if u.shape != (nv,):
        raise AllocationError(f"u_hat has shape {u.shape}; expected ({nv},), one entry per DoF")
    if not math.isfinite(float(u @ u)):  # a sum of squares: NaN or inf iff an entry is bad
        raise AllocationError(f"u_hat has non-finite (or overflowing) entries: {u.tolist()}")
    return u


def weighted_pinv(
    Bt: np.ndarray,
    w_inv: np.ndarray | None,
    u_hat: np.ndarray,
    rcond: float = 1e-12,
    damping: float | None = None,
    BtW: np.ndarray | None = None,
) -> tuple[np.ndarray, float, bool]:
    """Solve eq. (37) by a Cholesky factorization of B̂ W⁻¹ B̂ᵀ (no explicit inverse).

    The rank check uses the Cholesky pivots: with B̂ W⁻¹ B̂ᵀ = L Lᵀ, the ratio
    (min L_ii / max L_ii)² bounds the reciprocal 2-norm condition number from above, so a value
    below ``rcond`` proves near singularity. When it is below ``sqrt(rcond)`` LAPACK's condition
    estimator (``dpocon``) decides.

    Args:
        Bt: B̂ᵀ (m, nv).
        w_inv: Diagonal of W_n⁻¹ (m,) or (m, 1); None for W_n = I.
        u_hat: Demand û (nv,).
        rcond: Smallest accepted reciprocal condition number of B̂ W⁻¹ B̂ᵀ; below it the mapping
            counts as singular.
        damping: When given, a singular mapping is solved with B̂ W⁻¹ B̂ᵀ + damping² I instead of
            raising (damped least squares).
        BtW: Optional preallocated (m, nv) buffer for W⁻¹ B̂ᵀ.

    Returns:
        (u, reciprocal condition estimate, whether the damped system was used).

    Raises:
        SingularMappingError: The mapping is singular and no damping was given; carries the
            singular values of B̂ W^(-1/2).
    """
    if w_inv is None:  # W = I: no scaling
        BtW = Bt
    else:
        if BtW is None:
            BtW = np.empty_like(Bt)
        w_col = w_inv.reshape(-1, 1)
        np.multiply(Bt, w_col, out=BtW)
    A = Bt.T @ BtW  # B̂ W⁻¹ B̂ᵀ (nv, nv), symmetric positive semidefinite
    c, y, info = _dposv(A, u_hat, lower=1, overwrite_a=1)
    rc = 0.0
    if info == 0:
        dg = c.diagonal().tolist()
        rc = (min(dg) / max(dg)) ** 2
        if rc < _SQRT_GUARD * math.sqrt(rcond) and rc >= rcond:
            A = Bt.T @ BtW
            rc = float(_dpocon(c, float(np.abs(A).sum(axis=0).max()), "L")[0])
    if info == 0 and rc >= rcond:
        return BtW @ y, rc, False
    if damping is None:
        scaled = Bt if w_inv is None else Bt * np.sqrt(w_inv.reshape(-1, 1))
        sv = np.linalg.svd(scaled, compute_uv=False)
        raise SingularMappingError(
            f"mapping matrix B̂ is singular or near singular (reciprocal condition estimate "
            f"{rc:.3g} < rcond = {rcond:.3g}; singular values of B̂ W^(-1/2): "
            f"{np.array2string(sv, precision=4)}): the stance cannot produce every component of "
            "û (e.g. collinear feet or fewer than three feet); change the stance or pass "
            "damping=... for a damped solution",
            sv.tolist(),
        )
    A = Bt.T @ BtW
    A.flat[:: A.shape[0] + 1] += damping * damping
    c, y, info = _dposv(A, u_hat, lower=1, overwrite_a=1)
    if info != 0:  # cannot happen for damping > 0 and finite B̂; keep the error explicit
        raise SingularMappingError("damped mapping is not positive definite", ())
    return BtW @ y, rc, True


class WeightedPseudoInverse(Allocator):
    """The paper's allocation, eq. (37)–(38): u = W_n⁻¹ B̂ᵀ (B̂ W_n⁻¹ B̂ᵀ)⁻¹ û.

    This is what the paper derives (from the Lagrangian of eq. 32, which holds the equality
    constraint only) and what it uses. It enforces **none** of eq. (31)'s limits — friction cone,
    0 < f_z < f_max, |τ| < τ_max — so the status is always UNCONSTRAINED (or DAMPED); a plant must
    apply only realizable forces. Use :class:`vffasa.allocation.QPAllocator` to enforce them.

    Args:
        robot: The robot.
        weights: Initial weights W_n (default identity).
        damping: Damping λ of a regularized solve (B̂ W⁻¹ B̂ᵀ + λ² I) used when the mapping is near
            singular, with status DAMPED. Default None: a near singular mapping raises.
        rcond: Threshold on the reciprocal condition estimate of B̂ W⁻¹ B̂ᵀ below which the mapping
            counts as singular.

    Raises:
        AllocationError: Bad damping or rcond.
    """

    name = "pinv"

    def __init__(
        self,
        robot: Robot,
        weights: Weights | None = None,
        damping: float | None = None,
        rcond: float = 1e-12,
    ) -> None:
        super().__init__(robot, weights)
        if damping is not None and not (math.isfinite(damping) and damping > 0.0):
            raise AllocationError(f"damping = {damping}; expected None or finite and > 0")
        if not (math.isfinite(rcond) and 0.0 <= rcond < 1.0):
            raise AllocationError(f"rcond = {rcond}; expected 0 <= rcond < 1")
        self.damping = damping
        self.rcond = float(rcond)
        self._ws: dict[tuple[str, ...], tuple[MappingWorkspace, np.ndarray]] = {}
        self._w_cache: dict[tuple[str, ...], tuple[Weights, np.ndarray | None]] = {}

    def _workspace(self, stance: tuple[str, ...], nv: int) -> tuple[MappingWorkspace, np.ndarray]:
        ws = self._ws.get(stance)
        if ws is None:
            mw = MappingWorkspace(len(stance), self.robot.n_torso, nv)
            ws = self._ws[stance] = (mw, np.empty_like(mw.Bt))
        return ws

    def _w_inv(self, stance: tuple[str, ...]) -> np.ndarray | None:
        # Weights are immutable: the object the inverse was computed from identifies it.
        cached = self._w_cache.get(stance)
        if cached is not None and cached[0] is self.weights:
            return cached[1]
        w = self.weights.vector(stance)
        w_inv = None if bool(np.all(w == 1.0)) else (1.0 / w).reshape(-1, 1)
        self._w_cache[stance] = (self.weights, w_inv)
        return w_inv

    def allocate(
        self,
        dynamics: Dynamics,
        u_hat: np.ndarray,
        normals: np.ndarray | None = None,
    ) -> Allocation:
        """Allocate û by eq. (37).

        Args:
            dynamics: Robot terms at the measured state (stance feet and their Jacobians).
            u_hat: Virtual generalized force (nv,) [N, N m].
            normals: Unused (the closed form has no friction cone); accepted for the interface.

        Returns:
            The allocation, status UNCONSTRAINED (DAMPED when the damped solve was used).

        Raises:
            AllocationError: Bad û.
            SingularMappingError: A singular stance and no damping.
        """
        t0 = time.perf_counter()
        stance = dynamics.stance
        nv = dynamics.v.shape[0]
        u_hat = check_demand(u_hat, nv)
        mw, BtW = self._workspace(stance, nv)
        Bt = mw.update(dynamics)
        w_inv = self._w_inv(stance)
        u, rc, damped = weighted_pinv(Bt, w_inv, u_hat, self.rcond, self.damping, BtW)
        return finish(
            dynamics,
            u,
            Bt,
            u_hat,
            AllocationStatus.DAMPED if damped else AllocationStatus.UNCONSTRAINED,
            t0,
            message=f"damped solve (rcond estimate {rc:.3g})" if damped else "",
        )

    def parameters(self) -> dict[str, object]:
        """The allocator's parameters, JSON-serializable."""
        out = super().parameters()
        out.update(damping=self.damping, rcond=self.rcond)
        return out


def finish(
    dynamics: Dynamics,
    u: np.ndarray,
    Bt: np.ndarray,
    u_hat: np.ndarray,
    status: AllocationStatus,
    t0: float,
    iterations: int = 0,
    active: Sequence[str] = (),
    message: str = "",
) -> Allocation:
    """Build the :class:`Allocation` of ``u``: its forces, torques, B̂ u and residual."""
    k = len(dynamics.stance)
    gf = Bt.T @ u
    return Allocation(
        u,
        dynamics.stance,
        u[: 3 * k].reshape(k, 3),
        u[3 * k :],
        gf,
        gf - u_hat,
        status,
        iterations,
        time.perf_counter() - t0,
        tuple(active),
        message,
    )
