"""A quadratic program solved on a guessed active set, accepted only if its KKT conditions hold.

For the convex QP of the allocation (eq. 31 and its relaxed form)

    min_u ½ uᵀ H u + gᵀ u   s.t.   E u = e,   l ≤ C u ≤ c_u,

a point u is *the* optimum when, with multipliers ν (equalities) and λ (the active rows A), the
Karush–Kuhn–Tucker conditions hold (Nocedal & Wright, *Numerical Optimization*, 2nd ed., Thm. 16.4):

    H u + g + Eᵀ ν + C_Aᵀ λ = 0,    E u = e,    C_A u = b_A,                 (stationarity, active)
    λ_i ≥ 0 for a row at its upper bound,  λ_i ≤ 0 for a row at its lower bound,    (dual sign)
    every other row within its bounds.                                             (primal)

Given a guess of A, the first line is one linear (KKT) system. Solving it and checking the other two
lines either *proves* the answer optimal — exactly, not to a solver tolerance — or rejects the
guess. The QP allocator uses it to make ProxSuite's answers exact (ProxSuite stops on its residuals
and does not test complementarity): the rows of ProxSuite's answer at a bound are the guess
(:meth:`vffasa.allocation.qp_problem.StanceProblem.polish`).

The checks are strict (primal rows within their bounds up to rounding, multipliers of the right
sign up to rounding), so an accepted answer satisfies every limit of the problem; a rejected guess
costs one small solve. The allocator's own solver, the dual active-set method
(:mod:`vffasa.allocation.dual_active_set`), keeps its active sets as :class:`ActiveSet` too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import lapack

__all__ = [
    "ActiveSet",
    "KKTPoint",
    "KKTTemplates",
    "active_set",
    "kkt_point",
    "solve_with_active_set",
]

#: Rounding allowance of the checks, relative to the size of the quantities compared.
_ROUND = 1e-9
_dgesv = lapack.dgesv


class ActiveSet:
    """Rows of C u held at a bound.

    Built once and not changed afterwards (the allocator keeps and compares them across steps).

    Args:
        rows: Indices of the rows, increasing (na,).
        upper: Whether each is at its upper bound (else its lower bound) (na,).

    Attributes:
        rows: The row indices, as a contiguous integer array.
        upper: The bounds, as a contiguous boolean array.
        sign: +1 for a row at its upper bound, −1 at its lower bound (na,).
        key: The rows and bounds as bytes: equal keys, same set (see :meth:`same_as`).
    """

    __slots__ = ("key", "rows", "sign", "upper")

    def __init__(self, rows: np.ndarray, upper: np.ndarray) -> None:
        self.rows = np.ascontiguousarray(rows, dtype=np.intp)
        self.upper = np.ascontiguousarray(upper, dtype=bool)
        self.sign = np.where(self.upper, 1.0, -1.0)
        self.key = self.rows.tobytes() + b"|" + self.upper.tobytes()

    def __repr__(self) -> str:
        return f"ActiveSet(rows={self.rows.tolist()}, upper={self.upper.tolist()})"

    @property
    def size(self) -> int:
        """Number of active rows."""
        return int(self.rows.shape[0])

    def same_as(self, other: ActiveSet) -> bool:
        """Whether ``other`` holds the same rows at the same bounds."""
        return self.key == other.key


@dataclass(slots=True)
class KKTPoint:
    """The solution of a guess's KKT system, and whether it passed the optimality test.

    Attributes:
        u: The point (n,).
        Cu: ``C u`` (n_in,), kept so that callers need not recompute it.
        multipliers: Multipliers of the guess's rows, signed so that ≥ 0 means the row pushes
            against its bound (na,) (λ at an upper bound, −λ at a lower bound).
        optimal: Whether every KKT condition holds: then ``u`` is the QP's optimum.
        guess: The active set whose KKT system gave the point.
    """

    u: np.ndarray
    Cu: np.ndarray
    multipliers: np.ndarray
    optimal: bool
    guess: ActiveSet

    def z(self, n_in: int) -> np.ndarray:
        """The multipliers of all n_in rows in ProxSuite's convention.

        H u + g + Cᵀz (+ Eᵀy) = 0, z > 0 at an upper bound, z < 0 at a lower bound, 0 off the
        guess.
        """
        z = np.zeros(n_in)
        z[self.guess.rows] = self.multipliers * self.guess.sign
        return z


class KKTTemplates:
    """The parts of a guess's KKT system that do not change from step to step, kept for reuse.

    For a guess, the rows C_A, their transposed block and the bound values they are held at
    depend only on C and the bounds; only H, g and the equality rows change with the state. The
    templates belong to one C and one set of bounds: :meth:`clear` them when either changes.

    Args:
        capacity: Most guesses kept (the store is emptied when it is full).
    """

    def __init__(self, capacity: int = 16) -> None:
        self.capacity = int(capacity)
        self._store: dict[int, tuple[ActiveSet, int, np.ndarray, np.ndarray]] = {}

    def clear(self) -> None:
        """Forget every template (C or the bounds changed)."""
        self._store.clear()

    def get(
        self,
        guess: ActiveSet,
        n: int,
        n_eq: int,
        C: np.ndarray,
        lower: np.ndarray,
        upper: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """The KKT matrix and right-hand side of ``guess`` with H, g and E left at zero.

        Returns:
            Copies, to be filled in and solved.
        """
        hit = self._store.get(id(guess))
        if hit is None or hit[0] is not guess or hit[1] != n_eq:
            K, rhs = _template(guess, n, n_eq, C, lower, upper)
            if len(self._store) >= self.capacity:
                self._store.clear()
            self._store[id(guess)] = hit = (guess, n_eq, K, rhs)
        return hit[2].copy(), hit[3].copy()


def _template(
    guess: ActiveSet, n: int, n_eq: int, C: np.ndarray, lower: np.ndarray, upper: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    rows = guess.rows
    m0 = n + n_eq
    size = m0 + rows.shape[0]
    K = np.zeros((size, size))
    CA = C.take(rows, 0)
    K[m0:, :n] = CA
    K[:n, m0:] = CA.T
    rhs = np.zeros(size)
    rhs[m0:] = np.where(guess.upper, upper.take(rows), lower.take(rows))
    return K, rhs


def active_set(Cu: np.ndarray, lower: np.ndarray, upper: np.ndarray, tol: float) -> ActiveSet:
    """The rows of ``Cu`` within ``tol`` of a bound (upper bound first when both are)."""
    up = upper - Cu <= tol
    lo = (Cu - lower <= tol) & ~up
    rows = np.flatnonzero(up | lo)
    return ActiveSet(rows, up[rows])


def kkt_point(
    H: np.ndarray,
    g: np.ndarray | None,
    E: np.ndarray | None,
    e: np.ndarray | None,
    C: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    guess: ActiveSet,
    templates: KKTTemplates | None = None,
) -> KKTPoint | None:
    """Solve the KKT system of ``guess`` and test the point for optimality.

    Args:
        H: Hessian (n, n), positive definite on the null space of the equalities.
        g: Linear cost (n,) (None: zero).
        E: Equality rows (n_eq, n) (None: no equality).
        e: Equality right-hand side (n_eq,).
        C: Inequality rows (n_in, n).
        lower: Lower bounds (n_in,) (−1e20 or less stands for −∞).
        upper: Upper bounds (n_in,).
        guess: The rows assumed held at a bound, and which bound.
        templates: Where the guess's constant blocks are kept between calls (for this C and
            these bounds only); None builds them every call.

    Returns:
        The point, with ``optimal`` True when the multipliers have the right signs and every
        other row is within its bounds (then it is the optimum, proven by the KKT conditions);
        None when the KKT system is singular or nearly so (its solve is not to be trusted).
    """
    n = H.shape[0]
    n_eq = 0 if E is None else E.shape[0]
    rows = guess.rows
    m0 = n + n_eq
    size = m0 + rows.shape[0]
    if templates is None:
        K, rhs = _template(guess, n, n_eq, C, lower, upper)
    else:
        K, rhs = templates.get(guess, n, n_eq, C, lower, upper)
    K[:n, :n] = H
    if g is not None:
        np.negative(g, out=rhs[:n])
    if E is not None and e is not None:
        K[n:m0, :n] = E
        K[:n, n:m0] = E.T
        rhs[n:m0] = e
    # LAPACK's LU solve directly (numpy's wrapper costs more than the solve at this size).
    _, _, x, info = _dgesv(K, rhs)
    # The residual of the solve: a NaN or overflow fails the test too (comparisons with NaN are
    # false), and a nearly singular KKT matrix, whose solve is not to be trusted, is rejected.
    # Euclidean norms (one dot product each) bound the largest entry's error from above.
    r = K.dot(x)
    r -= rhs
    scale = _ROUND * size * (1.0 + math.sqrt(float(rhs.dot(rhs))))
    if info != 0 or not float(r.dot(r)) <= scale * scale:
        return None
    u = x[:n]
    lam = x[m0:]
    signed = lam * guess.sign  # ≥ 0 when the row wants to stay at its bound
    Cu = C.dot(u)
    optimal = True
    if rows.shape[0]:
        lam_scale = 1.0 + math.sqrt(float(lam.dot(lam)))
        optimal = min(signed.tolist()) >= -_ROUND * lam_scale
    if optimal:
        # An inactive row outside its bounds: the guess misses it (allowance: the largest |C u|).
        tol = _ROUND * (1.0 + float(np.abs(Cu).max(initial=0.0)))
        optimal = float(np.maximum(Cu - upper, lower - Cu).max()) <= tol
    return KKTPoint(u, Cu, signed, optimal, guess)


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
    """The QP's optimum if ``guess`` is its active set, else None (see :func:`kkt_point`).

    Returns:
        The optimum u (n,), proven by the KKT conditions; None when the guess is not the active
        set (a multiplier of the wrong sign, a row outside its bounds) or the KKT system is
        singular or nearly so.
    """
    point = kkt_point(H, g, E, e, C, lower, upper, guess)
    return point.u if point is not None and point.optimal else None
