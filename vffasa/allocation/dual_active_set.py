"""The allocation QP on DAQP, a dual active-set solver, warm-started from the last active set.

For the strictly convex QP of the allocation (eq. 31, and its relaxed form)

    min_u ½ uᵀ H u + gᵀ u   s.t.   B̂ u = û (hard form only),   l ≤ C u ≤ c_u,

DAQP (Arnström, Bemporad & Axehill, "A dual active-set solver for embedded quadratic programming
using recursive LDLᵀ updates", IEEE TAC 67(8), 2022; the ``daqp`` package) starts from the
unconstrained optimum — or from a given active set — and adds the most violated row, dropping
rows whose multipliers would change sign, as Goldfarb and Idnani's method does (*Math.
Programming* 27, 1983), on recursively updated LDLᵀ factors. Every point it visits is dual
feasible, so it ends in one of three ways:

* **optimal**: no row is violated; the answer is the KKT point of the final active set (its
  multipliers, exactly zero off that set, are returned). It is accepted here only when it also
  passes this module's own test — every row within its bounds and B̂u = û to rounding — so a
  caller can rely on the limits holding;
* **infeasible**: a violated row can be neither reached nor freed by dropping a row — the dual is
  unbounded, and no input meets B̂ u = û inside the limits (the relaxed problem, which has no
  equality, is always feasible);
* **unfinished**: the iteration cap, or any other exit (cycling, a singular working set). The
  caller then hands the problem to ProxSuite.

In a control loop the active set changes little from one tick to the next, so the solve is
warm-started from the previous step's active set (DAQP's ``sense`` flags): usually none to
three iterations. A cold start costs about one iteration per active row of the answer; either is
a few microseconds of C (`benchmarks/qp_tail_paths.py`).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import daqp
import numpy as np

from vffasa.allocation.active_set import ActiveSet

__all__ = ["DualOutcome", "DualProblem", "DualResult"]

#: Rounding allowance of the acceptance test, relative to the largest finite bound (as in
#: :mod:`vffasa.allocation.active_set`).
_ROUND = 1e-9
#: Stand-in for −∞ among the lower bounds.
_NEG_INF = -1e19
#: DAQP's exit flags and constraint-sense bits.
_OPTIMAL, _INFEASIBLE = 1, -1
_ACTIVE, _AT_LOWER, _IMMUTABLE = 1, 2, 4


class DualOutcome(enum.Enum):
    """How :meth:`DualProblem.solve` ended."""

    OPTIMAL = "optimal"
    INFEASIBLE = "infeasible"
    UNFINISHED = "unfinished"


@dataclass(slots=True)
class DualResult:
    """The end of a dual active-set solve.

    Attributes:
        outcome: Optimal (``u`` is the QP's optimum: the KKT point of its active set, every limit
            met), infeasible (no point meets the equalities and the limits) or unfinished.
        u: The optimum (n,), None unless optimal.
        Cu: ``C u`` (n_in,), None unless optimal.
        z: The multipliers of all rows in ProxSuite's convention — H u + g (+ B̂ᵀν) + Cᵀz = 0,
            z > 0 at an upper bound, z < 0 at a lower one, 0 off the active set — (n_in,), None
            unless optimal.
        active: The active set of the answer (the rows held at a bound), None unless optimal.
        iterations: DAQP's iterations (rows added or dropped).
    """

    outcome: DualOutcome
    u: np.ndarray | None
    Cu: np.ndarray | None
    z: np.ndarray | None
    active: ActiveSet | None
    iterations: int


class DualProblem:
    """One stance's QP for DAQP: the rows l ≤ C u ≤ c_u, and each step's cost and equality.

    Args:
        C: Inequality rows (n_in, n), kept by reference; call :meth:`set_rows` after changing
            them or the bounds in place.
        lower: Lower bounds (n_in,) (−1e20 or less stands for −∞).
        upper: Upper bounds (n_in,).
    """

    def __init__(self, C: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> None:
        self.C, self.lower, self.upper = C, lower, upper
        self._H = np.eye(C.shape[1])
        self._g = np.zeros(C.shape[1])
        self._n_eq = 0
        self.set_rows()

    def set_rows(self) -> None:
        """Take the rows and bounds again (after the caller changed them in place)."""
        C, lo, hi = self.C, self.lower, self.upper
        # Stacked rows D u ≤ e (upper bounds of every row, then the finite lower bounds): the
        # acceptance test in one product.
        fin = lo > _NEG_INF
        self._D = np.vstack([C, -C[fin]])
        self._e = np.concatenate([hi, -lo[fin]])
        finite = np.abs(np.concatenate([hi, lo[fin]]))
        self._tol = _ROUND * (1.0 + float(finite.max(initial=0.0)))
        self._A = C
        self._bu, self._bl = hi, lo
        self._n_eq = 0
        self._sense_relaxed = np.zeros(C.shape[0], dtype=np.int32)
        self._sense_hard = np.zeros(0, dtype=np.int32)
        self._hard_blocks: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._u_hat = np.zeros(0)
        self._Bt = np.zeros((C.shape[1], 0))
        self._W = np.zeros((C.shape[1], C.shape[1]))  # the hard problem's diagonal W_n
        self._zero = np.zeros(C.shape[1])

    def set_relaxed(self, H: np.ndarray, g: np.ndarray) -> None:
        """Take the problem min ½uᵀHu + gᵀu inside the limits (no equality).

        A Hessian that is not positive definite ends the next :meth:`solve` unfinished.
        """
        self._H, self._g = H, g
        self._A, self._bu, self._bl = self.C, self.upper, self.lower
        self._n_eq = 0

    def set_hard(self, w: np.ndarray, Bt: np.ndarray, u_hat: np.ndarray) -> None:
        """Take the problem min ½uᵀWu subject to B̂u = û (W = diag(w)) inside the limits.

        Args:
            w: Diagonal of W_n (m,), positive.
            Bt: B̂ᵀ (m, nv).
            u_hat: Demand û (nv,).
        """
        nv = Bt.shape[1]
        blocks = self._hard_blocks
        if blocks is None or blocks[0].shape[0] != nv + self.C.shape[0]:
            n_in = self.C.shape[0]
            A = np.empty((nv + n_in, self.C.shape[1]))
            A[nv:] = self.C
            bu = np.concatenate([np.zeros(nv), self.upper])
            bl = np.concatenate([np.zeros(nv), self.lower])
            blocks = self._hard_blocks = (A, bu, bl)
            self._sense_hard = np.zeros(nv + n_in, dtype=np.int32)
            self._sense_hard[:nv] = _ACTIVE | _IMMUTABLE  # the equality rows
        A, bu, bl = blocks
        A[:nv] = Bt.T
        bu[:nv] = u_hat
        bl[:nv] = u_hat
        W = self._W
        W.flat[:: W.shape[0] + 1] = w
        self._H, self._g = W, self._zero
        self._A, self._bu, self._bl = A, bu, bl
        self._n_eq = nv
        self._Bt, self._u_hat = Bt, u_hat

    def solve(self, start: ActiveSet | None = None, max_iter: int = 60) -> DualResult:
        """Solve the QP from ``start`` (an active set guessed from a recent step) or from none.

        Args:
            start: Rows assumed active (DAQP drops those whose multipliers have the wrong sign).
            max_iter: DAQP's iteration cap.

        Returns:
            The result; see :class:`DualOutcome`.
        """
        n_eq = self._n_eq
        sense = self._sense_hard.copy() if n_eq else self._sense_relaxed.copy()
        if start is not None and start.size:
            # ACTIVE at the upper bound, ACTIVE | AT_LOWER at the lower one: 2 − sign.
            sense[n_eq + start.rows] = 2.0 - start.sign
        x, _, flag, info = daqp.solve(
            self._H, self._g, self._A, self._bu, self._bl, sense, iter_limit=max_iter
        )
        iterations = int(info["iterations"])
        if flag == _INFEASIBLE:
            return DualResult(DualOutcome.INFEASIBLE, None, None, None, None, iterations)
        if flag != _OPTIMAL:
            return _unfinished(iterations)
        u = np.asarray(x, dtype=float)
        Du = self._D.dot(u)
        if not float((Du - self._e).max()) <= self._tol or not self._meets_equality(u):
            return _unfinished(iterations)
        z = np.asarray(info["lam"], dtype=float)[n_eq:]
        rows = np.flatnonzero(z)
        upper = z[rows] > 0.0
        if start is not None and rows.tobytes() + b"|" + upper.tobytes() == start.key:
            active = start  # the same set: the caller's object (and its cached KKT blocks)
        else:
            active = ActiveSet(rows, upper)
        return DualResult(DualOutcome.OPTIMAL, u, Du[: z.shape[0]], z, active, iterations)

    def _meets_equality(self, u: np.ndarray) -> bool:
        """Whether B̂u = û to rounding (the hard problem; always true for the relaxed one)."""
        if not self._n_eq:
            return True
        r = self._Bt.T.dot(u) - self._u_hat
        return math.isfinite(float(u.dot(u))) and float(r.dot(r)) <= self._tol * self._tol * (
            1.0 + float(u.dot(u))
        )


def _unfinished(iterations: int) -> DualResult:
    return DualResult(DualOutcome.UNFINISHED, None, None, None, None, iterations)
