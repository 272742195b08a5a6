"""A quadratic program solved from a guessed active set, accepted only if its KKT conditions hold.

For the convex QP of the allocation (eq. 31 and its relaxed form)

    min_u ½ uᵀ H u + gᵀ u   s.t.   E u = e,   l ≤ C u ≤ c_u,

a point u is *the* optimum when, with multipliers ν (equalities) and λ (the active rows A), the
Karush–Kuhn–Tucker conditions hold (Nocedal & Wright, *Numerical Optimization*, 2nd ed., Thm. 16.4):

    H u + g + Eᵀ ν + C_Aᵀ λ = 0,    E u = e,    C_A u = b_A,                 (stationarity, active)
    λ_i ≥ 0 for a row at its upper bound,  λ_i ≤ 0 for a row at its lower bound,    (dual sign)
    every other row within its bounds.                                             (primal)

Given a guess of A, the first line is one linear (KKT) system. Solving it and checking the other two
lines either *proves* the answer optimal — exactly, not to a solver tolerance — or rejects the
guess. This is the hot start of active-set methods (Nocedal & Wright §16.5; qpOASES' online active
set strategy, Ferreau et al. 2008, rests on the same observation): in a control loop the active set
rarely changes from one tick to the next. Infeasible demands (a push beyond friction) and steps with
a limit at its bound come in runs, so last tick's active set is the guess, and the QP allocator
calls ProxSuite only when the guess is rejected.

The checks are strict (primal rows within their bounds up to rounding, multipliers of the right
sign up to rounding), so an accepted answer satisfies every limit of the problem; a rejected guess
costs one small solve.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import lapack

__all__ = ["ActiveSet", "active_set", "solve_with_active_set"]

#: Rounding allowance of the checks, relative to the size of the quantities compared.
_ROUND = 1e-9
_dgesv = lapack.dgesv


@dataclass(frozen=True, slots=True)
class ActiveSet:
    """Rows of C u held at a bound.

    Attributes:
        rows: Indices of the rows (na,).
        upper: Whether each is at its upper bound (else its lower bound) (na,).
    """

    rows: np.ndarray
    upper: np.ndarray

    @property
    def size(self) -> int:
        """Number of active rows."""
        return int(self.rows.shape[0])


def active_set(Cu: np.ndarray, lower: np.ndarray, upper: np.ndarray, tol: float) -> ActiveSet:
    """The rows of ``Cu`` within ``tol`` of a bound (upper bound first when both are)."""
    up = upper - Cu <= tol
    lo = (Cu - lower <= tol) & ~up
    rows = np.flatnonzero(up | lo)
    return ActiveSet(rows, up[rows])


def solve_with_active_set(
    H: np.ndarray,
    g: np.ndarray | None,
    E: np.ndarray | None,
    e: np.ndarray | None,
    C: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    guess: ActiveSet,
) -> np.ndarray | None:
    """The QP's optimum if ``guess`` is its active set, else None.

    Args:
        H: Hessian (n, n), positive definite on the null space of the equalities.
        g: Linear cost (n,) (None: zero).
        E: Equality rows (n_eq, n) (None: no equality).
        e: Equality right-hand side (n_eq,).
        C: Inequality rows (n_in, n).
        lower: Lower bounds (n_in,) (−1e20 or less stands for −∞).
        upper: Upper bounds (n_in,).
        guess: The rows assumed held at a bound, and which bound.

    Returns:
        The optimum u (n,), proven by the KKT conditions; None when the guess is not the active
        set (a multiplier of the wrong sign, a row outside its bounds) or the KKT system is
        singular or nearly so.
    """
    n = H.shape[0]
    n_eq = 0 if E is None else E.shape[0]
    rows = guess.rows
    size = n + n_eq + rows.shape[0]
    K = np.zeros((size, size))
    K[:n, :n] = H
    rhs = np.zeros(size)
    if g is not None:
        rhs[:n] = -g
    if E is not None and e is not None:
        K[n : n + n_eq, :n] = E
        K[:n, n : n + n_eq] = E.T
        rhs[n : n + n_eq] = e
    CA = C[rows]
    K[n + n_eq :, :n] = CA
    K[:n, n + n_eq :] = CA.T
    rhs[n + n_eq :] = np.where(guess.upper, upper[rows], lower[rows])
    # LAPACK's LU solve directly (numpy's wrapper costs more than the solve at this size).
    _, _, x, info = _dgesv(K, rhs)
    # The residual of the solve: a NaN or overflow fails the test too (comparisons with NaN are
    # false), and a nearly singular KKT matrix, whose solve is not to be trusted, is rejected.
    res = float(np.abs(K.dot(x) - rhs).max())
    if info != 0 or not res <= _ROUND * (1.0 + float(np.abs(rhs).max())) * size:
        return None
    u = x[:n]
    lam = x[n + n_eq :]
    if rows.shape[0]:  # ≥ 0 when the row wants to stay at its bound
        signed = np.where(guess.upper, lam, -lam)
        if float(signed.min()) < -_ROUND * (1.0 + float(np.abs(lam).max())):
            return None
    Cu = C.dot(u)
    slack_tol = _ROUND * (1.0 + float(np.abs(Cu).max(initial=0.0)))
    if max(float((Cu - upper).max()), float((lower - Cu).max())) > slack_tol:
        return None  # an inactive row outside its bounds: the guess misses it
    return u
