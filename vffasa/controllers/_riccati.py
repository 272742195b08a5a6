"""The discrete algebraic Riccati equation by a doubling algorithm with a bounded iteration count.

VF-MPC's terminal cost (:mod:`vffasa.controllers.vf_mpc`) is the stabilizing solution ``P`` of

    P = AᵀPA − (AᵀPB + N)(R + BᵀPB)⁻¹(BᵀPA + Nᵀ) + Q,

the infinite-horizon cost-to-go of ``x⁺ = A x + B u`` with stage cost
``xᵀQx + 2 xᵀN u + uᵀRu``. The cross term is removed first (``Ā = A − B R⁻¹ Nᵀ``,
``Q̄ = Q − N R⁻¹ Nᵀ``, ``G = B R⁻¹ Bᵀ``), which leaves ``P = ĀᵀP(I + G P)⁻¹Ā + Q̄``, and that is
solved by the structure-preserving doubling algorithm (SDA; B. D. O. Anderson, 1978; in this form
E. K.-W. Chu, H.-Y. Fan, W.-W. Lin and C.-S. Wang, Int. J. Control 77(8), 2004; reviewed by
F. Poloni, arXiv:2005.08903):

    W_k = I + G_k H_k,
    A_{k+1} = A_k W_k⁻¹ A_k,
    G_{k+1} = G_k + A_k W_k⁻¹ G_k A_kᵀ,
    H_{k+1} = H_k + A_kᵀ H_k W_k⁻¹ A_k,

from ``(A_0, G_0, H_0) = (Ā, G, Q̄)``. ``H_k`` converges to ``P`` quadratically: its error falls
like ``ρ^(2^k)``, ρ the spectral radius of the optimal closed loop, so sweep ``k`` has the
accuracy of ``2^k`` steps of the Riccati difference equation. Each sweep is one LU solve and six
products of n × n matrices; the number of sweeps is capped, so a solve's cost is bounded (for
VF-MPC's 24 × 24 problem, ρ ≈ 0.98: 11 sweeps, a few hundred µs, where scipy's
``solve_discrete_are`` — a QZ decomposition of a 56 × 56 pencil — costs several ms). The result
carries the relative residual of the equation above, computed from the original (A, B, Q, R, N).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from scipy.linalg.lapack import dgesv

__all__ = [
    "DEFAULT_MAX_SWEEPS",
    "DoublingRiccati",
    "RiccatiSolution",
    "dare_residual",
    "solve_dare_doubling",
]

#: Cap on doubling sweeps: sweep k reaches ρ^(2^k), so 40 sweeps converge for any closed loop
#: with ρ ≤ 1 − 1e-10; more means the equation has no stabilizing solution in practice.
DEFAULT_MAX_SWEEPS = 40


class RiccatiSolution(NamedTuple):
    """Outcome of :func:`solve_dare_doubling`.

    Attributes:
        P: The solution (n, n), symmetrized; the last iterate when not converged.
        sweeps: Doubling sweeps made.
        residual: ``max|AᵀPA − P − (AᵀPB + N)(R + BᵀPB)⁻¹(BᵀPA + Nᵀ) + Q| / max|P|``.
        status: "converged" (the relative change of the iterate fell to ``rtol``), "max_sweeps"
            (the cap was reached first) or "breakdown" (a singular W_k or a non-finite iterate:
            no stabilizing solution).
    """

    P: np.ndarray
    sweeps: int
    residual: float
    status: str


def dare_residual(
    P: np.ndarray, A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray, N: np.ndarray
) -> float:
    """Relative residual ``max|AᵀPA − P − Gᵀ(R + BᵀPB)⁻¹G + Q| / max|P|``, ``G = BᵀPA + Nᵀ``."""
    PA = P @ A
    G = B.T @ PA + N.T
    res = A.T @ PA - P - G.T @ np.linalg.solve(R + B.T @ P @ B, G) + Q
    return float(np.abs(res).max() / max(float(np.abs(P).max()), np.finfo(float).tiny))


class DoublingRiccati:
    """One SDA solve that can be advanced a bounded number of sweeps at a time.

    A controller that must not exceed its tick budget calls :meth:`advance` with a few sweeps
    per tick and keeps its previous solution in use until :attr:`status` leaves "running".

    Args:
        A: State matrix (n, n).
        B: Input matrix (n, m).
        Q: State weight (n, n), symmetric, with ``Q − N R⁻¹ Nᵀ`` positive semidefinite.
        R: Input weight (m, m), symmetric positive definite.
        N: Cross weight (n, m) of ``2 xᵀN u`` (default zero).
        rtol: Convergence test: ``max|H_{k+1} − H_k| ≤ rtol max|H_{k+1}|``.
        max_sweeps: Cap on the sweeps of the whole solve.
    """

    __slots__ = (
        "_A",
        "_Ak",
        "_B",
        "_Gk",
        "_Hk",
        "_N",
        "_Q",
        "_R",
        "_eye",
        "_rhs",
        "max_sweeps",
        "rtol",
        "status",
        "sweeps",
    )

    def __init__(
        self,
        A: np.ndarray,
        B: np.ndarray,
        Q: np.ndarray,
        R: np.ndarray,
        N: np.ndarray | None = None,
        rtol: float = 1e-13,
        max_sweeps: int = DEFAULT_MAX_SWEEPS,
    ) -> None:
        n = A.shape[0]
        N = np.zeros(B.shape) if N is None else N
        self._A, self._B, self._Q, self._R, self._N = A, B, Q, R, N
        self.rtol, self.max_sweeps = float(rtol), int(max_sweeps)
        self.sweeps = 0
        #: "running", then "converged", "max_sweeps" or "breakdown".
        self.status = "running"
        self._eye = np.eye(n)
        self._rhs = np.empty((n, 2 * n))
        try:
            RiNt = np.linalg.solve(R, N.T)
            RiBt = np.linalg.solve(R, B.T)
        except np.linalg.LinAlgError:
            self.status = "breakdown"
            RiNt, RiBt = np.full(N.T.shape, math.nan), np.full(B.T.shape, math.nan)
        self._Ak = A - B @ RiNt
        H = Q - N @ RiNt
        self._Hk = 0.5 * (H + H.T)
        G = B @ RiBt
        self._Gk = 0.5 * (G + G.T)

    def advance(self, sweeps: int) -> str:
        """Make at most ``sweeps`` more sweeps (fewer if the solve ends); return the status."""
        n = self._eye.shape[0]
        rhs = self._rhs
        Ak, Gk, Hk = self._Ak, self._Gk, self._Hk
        done = 0
        # A problem without a stabilizing solution overflows: caught as "breakdown" below.
        with np.errstate(over="ignore", invalid="ignore"):
            while self.status == "running" and done < sweeps:
                if self.sweeps >= self.max_sweeps:
                    self.status = "max_sweeps"
                    break
                self.sweeps += 1
                done += 1
                rhs[:, :n] = Ak
                rhs[:, n:] = Gk
                # [W⁻¹A_k, W⁻¹G_k] by LAPACK's LU solve (numpy's wrapper costs a third more here).
                _, _, X, info = dgesv(self._eye + Gk @ Hk, rhs)
                if info != 0:
                    self.status = "breakdown"
                    break
                WA, WG = X[:, :n], X[:, n:]
                H_next = Hk + Ak.T @ (Hk @ WA)
                Gk = Gk + (Ak @ WG) @ Ak.T
                Ak = Ak @ WA
                H_next = 0.5 * (H_next + H_next.T)
                Gk = 0.5 * (Gk + Gk.T)
                scale = float(np.abs(H_next).max())
                change = float(np.abs(H_next - Hk).max())
                Hk = H_next
                if not (math.isfinite(scale) and math.isfinite(change)):
                    self.status = "breakdown"
                elif change <= self.rtol * scale:
                    self.status = "converged"
        self._Ak, self._Gk, self._Hk = Ak, Gk, Hk
        return self.status

    def solution(self) -> RiccatiSolution:
        """The current iterate with its residual (exact once :attr:`status` is "converged")."""
        P = self._Hk
        if self.status == "breakdown":
            return RiccatiSolution(P, self.sweeps, math.inf, self.status)
        try:
            residual = dare_residual(P, self._A, self._B, self._Q, self._R, self._N)
        except np.linalg.LinAlgError:
            return RiccatiSolution(P, self.sweeps, math.inf, "breakdown")
        return RiccatiSolution(P, self.sweeps, residual, self.status)


def solve_dare_doubling(
    A: np.ndarray,
    B: np.ndarray,
    Q: np.ndarray,
    R: np.ndarray,
    N: np.ndarray | None = None,
    rtol: float = 1e-13,
    max_sweeps: int = DEFAULT_MAX_SWEEPS,
) -> RiccatiSolution:
    """Stabilizing solution of the discrete algebraic Riccati equation by doubling (SDA), at once.

    Args:
        A: State matrix (n, n).
        B: Input matrix (n, m).
        Q: State weight (n, n), symmetric, with ``Q − N R⁻¹ Nᵀ`` positive semidefinite.
        R: Input weight (m, m), symmetric positive definite.
        N: Cross weight (n, m) of ``2 xᵀN u`` (default zero).
        rtol: Convergence test: ``max|H_{k+1} − H_k| ≤ rtol max|H_{k+1}|``.
        max_sweeps: Cap on doubling sweeps (bounds the cost of one solve).

    Returns:
        The solution, the sweeps made, the equation's relative residual and the status.
    """
    solver = DoublingRiccati(A, B, Q, R, N, rtol, max_sweeps)
    solver.advance(max_sweeps)
    if solver.status == "running":
        solver.status = "max_sweeps"
    return solver.solution()
