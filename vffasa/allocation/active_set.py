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
    updates: int = 0,
    groups: np.ndarray | None = None,
) -> tuple[np.ndarray, ActiveSet] | None:
    """The QP's optimum if ``guess`` (or one of ``updates`` corrections of it) is its active set.

    A rejected guess is corrected in the manner of active-set methods (Nocedal & Wright §16.5;
    Hintermüller, Ito & Kunisch, SIAM J. Optim. 13(3), 2002): every row whose multiplier has the
    wrong sign leaves, and the most violated row of each group enters at the bound it crosses
    (one per group: a foot's cone facets and normal bounds span only three directions, so adding
    all of a foot's violated rows at once makes the KKT matrix singular). The corrections are a
    heuristic — only the KKT check decides — so a wrong turn costs a solve, never a wrong answer.

    Args:
        H: Hessian (n, n), positive definite on the null space of the equalities.
        g: Linear cost (n,) (None: zero).
        E: Equality rows (n_eq, n) (None: no equality).
        e: Equality right-hand side (n_eq,).
        C: Inequality rows (n_in, n).
        lower: Lower bounds (n_in,) (−1e20 or less stands for −∞).
        upper: Upper bounds (n_in,).
        guess: The rows assumed held at a bound, and which bound.
        updates: How many corrected guesses to try after the first.
        groups: Group of each inequality row (n_in,), e.g. the foot it belongs to; at most one
            row per group enters per correction. Default: one group (one row per correction).

    Returns:
        The optimum u (n,), proven by the KKT conditions, with the active set that proved it; or
        None when no guess tried is the active set (or a KKT system is singular).
    """
    n = H.shape[0]
    n_eq = 0 if E is None else E.shape[0]
    for left in range(updates, -1, -1):
        verdict = _try(H, g, E, e, C, lower, upper, guess, n, n_eq, groups, left > 0)
        if isinstance(verdict, np.ndarray):
            return verdict, guess
        if verdict is None:
            return None
        guess = verdict
    return None


def _try(
    H: np.ndarray,
    g: np.ndarray | None,
    E: np.ndarray | None,
    e: np.ndarray | None,
    C: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    guess: ActiveSet,
    n: int,
    n_eq: int,
    groups: np.ndarray | None = None,
    correct: bool = True,
) -> np.ndarray | ActiveSet | None:
    """One KKT solve: the optimum, a corrected guess, or None (singular or not finite).

    Without ``correct``, a rejected guess comes back unchanged.
    """
    rows = guess.rows
    CA = C[rows]
    bA = np.where(guess.upper, upper[rows], lower[rows])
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
    K[n + n_eq :, :n] = CA
    K[:n, n + n_eq :] = CA.T
    rhs[n + n_eq :] = bA
    # LAPACK's LU solve directly (numpy's wrapper costs more than the solve at this size).
    _, _, x, info = _dgesv(K, rhs)
    # The residual of the solve: a NaN or overflow fails the test too (comparisons with NaN are
    # false), and a nearly singular KKT matrix, whose solve is not to be trusted, is rejected.
    res = float(np.abs(K.dot(x) - rhs).max())
    if info != 0 or not res <= _ROUND * (1.0 + float(np.abs(rhs).max())) * size:
        return None
    u = x[:n]
    lam = x[n + n_eq :]
    signed = np.where(guess.upper, lam, -lam)  # ≥ 0 when the row wants to stay at its bound
    Cu = C.dot(u)
    slack_tol = _ROUND * (1.0 + float(np.abs(Cu).max(initial=0.0)))
    worst = max(float((Cu - upper).max()), float((lower - Cu).max()))
    lam_ok = not rows.shape[0] or float(signed.min()) >= -_ROUND * (1.0 + float(np.abs(lam).max()))
    if lam_ok and worst <= slack_tol:
        return u
    if not correct:
        return guess  # rejected, no correction asked for
    wrong = signed < -_ROUND * (1.0 + float(np.abs(lam).max(initial=0.0)))
    above = Cu > upper + slack_tol
    below = Cu < lower - slack_tol
    keep = np.zeros(C.shape[0], dtype=bool)
    keep[rows[~wrong]] = True
    at_upper = np.zeros(C.shape[0], dtype=bool)
    at_upper[rows] = guess.upper
    # Violated rows enter, the most violated of each group, while the KKT matrix can stay
    # regular (at most n − n_eq rows held at a bound).
    violation = np.maximum(Cu - upper, lower - Cu)
    entering = np.flatnonzero(above | below)
    entering = entering[np.argsort(-violation[entering])]
    if groups is None:
        entering = entering[:1]
    else:
        _, first = np.unique(groups[entering], return_index=True)
        entering = entering[np.sort(first)]
    entering = entering[: max(0, n - n_eq - int(keep.sum()))]
    keep[entering] = True
    at_upper[entering] = above[entering]
    new = np.flatnonzero(keep)
    return ActiveSet(new, at_upper[new])
