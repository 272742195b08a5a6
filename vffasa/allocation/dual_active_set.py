"""The allocation QP solved exactly by the dual active-set method of Goldfarb and Idnani (1983).

For the strictly convex QP of the allocation (eq. 31, and its relaxed form)

    min_u ½ uᵀ H u + gᵀ u   s.t.   E u = e,   l ≤ C u ≤ c_u,

let u₀ be the optimum without the inequalities (the weighted pseudoinverse of eq. 37 for the hard
problem, −H⁻¹g for the relaxed one) and P the inverse of H on the equalities' null space
(P = H⁻¹ − H⁻¹Eᵀ(E H⁻¹ Eᵀ)⁻¹E H⁻¹; H⁻¹ without equalities). With multipliers z of the rows
(ProxSuite's sign: z > 0 at an upper bound, z < 0 at a lower one) the stationary point is

    u = u₀ − P Cᵀ z,      C u = C u₀ − G z,      G = C P Cᵀ,

so the whole method works on the n_in × n_in matrix G and the vector C u₀, computed once per step
(one Cholesky factorization and a few products; :class:`DualProblem`). Every point it visits is the
optimum of the problem with only its active rows — dual feasible — and each iteration adds the most
violated row, dropping active rows whose multipliers would change sign on the way (Goldfarb &
Idnani, *Math. Programming* 27, 1983, the method of ``quadprog``; Nocedal & Wright, *Numerical
Optimization*, 2nd ed., §16.8). It ends in one of three ways, each exact up to rounding:

* **optimal**: no row is violated; the last active set's KKT system is solved once more from
  scratch and the point is accepted only when its multipliers have the right signs and every row
  is within its bounds — the same test as :func:`vffasa.allocation.active_set.kkt_point`;
* **infeasible**: a violated row can be neither reached (it is a combination of the active rows
  on the equalities' null space) nor freed by dropping a row — the dual is unbounded, and the
  constraints have no common point (for the relaxed problem, which has no equality, this cannot
  happen);
* **unfinished**: the iteration cap, or a KKT system too ill-conditioned to trust. The caller
  then hands the problem to ProxSuite.

In a control loop the active set changes little from one tick to the next, so the method starts
from the previous step's active set (:meth:`DualProblem.solve` ``start``): its KKT point, with the
rows whose multipliers have the wrong sign dropped, is dual feasible, and only the rows that
became violated are added — usually none to three iterations. A cold start (no active row) costs
one iteration per active row of the answer.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import lapack

from vffasa.allocation.active_set import ActiveSet

__all__ = ["DualOutcome", "DualProblem", "DualResult"]

_dpotrf = lapack.dpotrf
_dpotrs = lapack.dpotrs
_dposv = lapack.dposv
_dtrtri = lapack.dtrtri
#: Rounding allowance of the checks, relative to the size of the quantities compared (as in
#: :mod:`vffasa.allocation.active_set`).
_ROUND = 1e-9
#: A violated row whose Schur complement in G is below this fraction of its diagonal is a
#: combination of the active rows (on the equalities' null space): it cannot be reached by a step.
_DEPENDENT = 1e-10
#: Stand-in for −∞ among the lower bounds.
_NEG_INF = -1e19


class DualOutcome(enum.Enum):
    """How :meth:`DualProblem.solve` ended."""

    OPTIMAL = "optimal"
    INFEASIBLE = "infeasible"
    UNFINISHED = "unfinished"


@dataclass(slots=True)
class DualResult:
    """The end of a dual active-set solve.

    Attributes:
        outcome: Optimal (``u`` is the QP's optimum, proven by its KKT conditions), infeasible
            (no point meets the equalities and the limits) or unfinished.
        u: The optimum (n,), None unless optimal.
        Cu: ``C u`` (n_in,), None unless optimal.
        z: The multipliers of all rows in ProxSuite's convention (n_in,), None unless optimal.
        active: The active set of the answer (the rows held at a bound), None unless optimal.
        iterations: Rows added or dropped.
    """

    outcome: DualOutcome
    u: np.ndarray | None
    Cu: np.ndarray | None
    z: np.ndarray | None
    active: ActiveSet | None
    iterations: int


class DualProblem:
    """One step's QP in its dual form (G, C u₀), for the rows l ≤ C u ≤ c_u.

    Args:
        C: Inequality rows (n_in, n), kept by reference; call :meth:`set_rows` after changing
            them or the bounds in place.
        lower: Lower bounds (n_in,) (−1e20 or less stands for −∞).
        upper: Upper bounds (n_in,).
    """

    def __init__(self, C: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> None:
        self.C, self.lower, self.upper = C, lower, upper
        self.set_rows()
        n, n_in = C.shape[1], C.shape[0]
        self.u0 = np.zeros(n)
        self.G = np.zeros((n_in, n_in))
        self.Cu0 = np.zeros(n_in)
        self._Ui = np.eye(n)  # relaxed: U⁻¹ of the Cholesky factor, H = UᵀU
        self._GS: np.ndarray | None = None  # G's rows stacked as D's, built when first needed
        self._Bt = np.zeros((n, 0))  # hard: B̂ᵀ and û, for the final test of B̂u = û
        self._u_hat = np.zeros(0)
        self._Y = np.zeros((n, n_in))  # relaxed: (C U⁻¹)ᵀ; hard: P Cᵀ
        self._hard = False

    def set_rows(self) -> None:
        """Take the rows and bounds again (after the caller changed them in place)."""
        C, lo, hi = self.C, self.lower, self.upper
        self._Ct = np.asfortranarray(C.T)
        self._lo = lo.tolist()
        self._hi = hi.tolist()
        # Stacked rows D u ≤ e (upper bounds of every row, then the finite lower bounds): the
        # final primal test in one product.
        fin = lo > _NEG_INF
        self._D = np.vstack([C, -C[fin]])
        self._e = np.concatenate([hi, -lo[fin]])
        # Stacked row k: row k of C at its upper bound (k < n_in), else row _lower_rows[k − n_in]
        # at its lower bound.
        self._lower_rows: list[int] = np.flatnonzero(fin).tolist()
        self._stack = np.concatenate([np.arange(C.shape[0]), np.flatnonzero(fin)])
        finite = np.abs(np.concatenate([hi, lo[fin]]))
        self._tol = _ROUND * (1.0 + float(finite.max(initial=0.0)))

    def set_relaxed(self, H: np.ndarray, g: np.ndarray) -> bool:
        """Take the problem min ½uᵀHu + gᵀu inside the limits (no equality).

        With H = UᵀU (Cholesky) and U⁻¹ by a triangular inverse: G = (C U⁻¹)(C U⁻¹)ᵀ and
        u₀ = −U⁻¹U⁻ᵀg. (No triangular solve with many right-hand sides: OpenBLAS threads that
        one, and a thread waiting for a busy core costs milliseconds.)

        Returns:
            False when H is not numerically positive definite (then do not :meth:`solve`).
        """
        c, info = _dpotrf(H, lower=0, clean=1)
        if info != 0:
            return False
        Ui, info = _dtrtri(c, lower=0)
        if info != 0:
            return False
        CUi = self.C.dot(Ui)
        w = Ui.T.dot(g)
        self._Ui, self._Y, self._hard = Ui, CUi.T, False
        self.u0 = -Ui.dot(w)
        self.G = CUi.dot(CUi.T)
        self.Cu0 = -CUi.dot(w)
        self._GS = None
        return True

    def set_hard(self, w: np.ndarray, Bt: np.ndarray, u_hat: np.ndarray) -> bool:
        """Take the problem min ½uᵀWu subject to B̂u = û (W = diag(w)) inside the limits.

        Args:
            w: Diagonal of W_n (m,), positive.
            Bt: B̂ᵀ (m, nv).
            u_hat: Demand û (nv,).

        Returns:
            False when B̂ W⁻¹ B̂ᵀ is not numerically positive definite (B̂ rank-deficient).
        """
        wi = (1.0 / w)[:, None]
        WiBt = Bt * wi
        c, info = _dpotrf(Bt.T.dot(WiBt), lower=0, clean=1)
        if info != 0:
            return False
        diag = np.abs(c.diagonal())
        if not float(diag.min()) > 1e-7 * float(diag.max()):
            return False
        PCt = self._Ct * wi
        X, info = _dpotrs(c, Bt.T.dot(PCt), lower=0)  # (B̂W⁻¹B̂ᵀ)⁻¹ B̂ W⁻¹ Cᵀ
        y, info2 = _dpotrs(c, u_hat, lower=0)
        if info != 0 or info2 != 0:
            return False
        PCt -= WiBt.dot(X)
        self._Y, self._hard = PCt, True
        self._Bt, self._u_hat = Bt, u_hat
        self.u0 = WiBt.dot(y)
        self.G = self.C.dot(PCt)
        self.Cu0 = self.C.dot(self.u0)
        self._GS = None
        return True

    def solve(self, start: ActiveSet | None = None, max_iter: int = 60) -> DualResult:
        """Solve the QP from ``start`` (an active set guessed from a recent step) or from none.

        Args:
            start: Rows assumed active; the rows whose multipliers come out with the wrong sign
                are dropped until the start is dual feasible.
            max_iter: Most rows added or dropped.

        Returns:
            The result; see :class:`DualOutcome`.
        """
        G = self.G
        rows: list[int] = []
        sides: list[float] = []  # +1: at the upper bound, −1: at the lower bound
        lam: list[float] = []  # oriented multipliers (z times the side), ≥ 0
        z: np.ndarray | None = None  # the exact multipliers of ``rows`` (until a step)
        iterations = 0
        if start is not None and start.size:
            rows = start.rows.tolist()
            sides = start.sign.tolist()
            while rows:
                z = self._multipliers(rows, sides)
                if z is None:
                    rows, sides = [], []
                    break
                lam = [zi * si for zi, si in zip(z.tolist(), sides, strict=True)]
                worst = min(lam)
                if worst >= -_ROUND * (1.0 + max(map(abs, lam))):
                    lam = [x if x > 0.0 else 0.0 for x in lam]
                    break
                j = lam.index(worst)
                del rows[j], sides[j]
                iterations += 1
            if not rows:
                lam, z = [], None
        kept = start if start is not None and len(rows) == start.size else None
        tol = self._tol
        # The start's own point, solved exactly: in a control loop most steps end here.
        u, Du = self._point(rows, z)
        V = Du - self._e  # stacked violations: C u − c_u, then l − C u of the bounded rows
        if not float(V.max()) > tol:
            if self._meets_equality(u):
                return self._optimal(u, Du, rows, sides, z, iterations, kept)
            return _unfinished(iterations)
        # Columns of G signed as the stacked rows: a step changes V by −t s_q GS(G_q − G_A y).
        n_in = self.Cu0.shape[0]
        GS = self._GS
        if GS is None:
            GS = self._GS = G.take(self._stack, 0)
            GS[n_in:] *= -1.0
        while iterations < max_iter:
            k = int(V.argmax())
            vq = float(V[k])
            q, sq = (k, 1.0) if k < n_in else (self._lower_rows[k - n_in], -1.0)
            if not vq > tol or q in rows:  # done (an active row off its bound: rounding)
                return self._finish(rows, sides, iterations, kept)
            kept = None
            lq = 0.0
            GSq = GS[:, q]
            gqq = float(G[q, q])
            while True:
                iterations += 1
                if rows:
                    GSA = GS.take(rows, 1)
                    _, y, info = _dposv(GSA.take(rows, 0), GSA[q], lower=0)
                    if info != 0:
                        return _unfinished(iterations)
                    dS = GSq - GSA.dot(y)
                    r = [yi * si * sq for yi, si in zip(y.tolist(), sides, strict=True)]
                else:
                    dS = GSq
                    r = []
                dq = float(dS[q])  # the Schur complement of G_AA in G (row q is unsigned)
                t2 = vq / dq if dq > _DEPENDENT * gqq else math.inf
                t1, j = math.inf, -1
                for i, ri in enumerate(r):
                    if ri > 1e-12 and lam[i] < t1 * ri:
                        t1, j = lam[i] / ri, i
                if t1 == math.inf and t2 == math.inf:
                    return DualResult(DualOutcome.INFEASIBLE, None, None, None, None, iterations)
                t = t2 if t2 <= t1 else t1
                if r:
                    lam = [li - t * ri for li, ri in zip(lam, r, strict=True)]
                lq += t
                V -= dS * (t * sq)
                vq -= t * dq
                if t2 <= t1:
                    rows.append(q)
                    sides.append(sq)
                    lam.append(lq)
                    break
                del rows[j], sides[j], lam[j]
                if iterations >= max_iter:
                    break
        return _unfinished(iterations)

    def _multipliers(self, rows: list[int], sides: list[float]) -> np.ndarray | None:
        """The multipliers z of ``rows`` at their bounds: G_AA z = C_A u₀ − b_A (None: singular)."""
        lo, hi = self._lo, self._hi
        b = [hi[r] if s > 0.0 else lo[r] for r, s in zip(rows, sides, strict=True)]
        rhs = self.Cu0.take(rows)
        rhs -= b
        _, z, info = _dposv(self.G.take(rows, 0).take(rows, 1), rhs, lower=0)
        return z if info == 0 else None

    def _point(self, rows: list[int], z: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """The point u = u₀ − P C_Aᵀ z, and D u (stacked rows: C u − c_u ≤ 0, l − C u ≤ 0)."""
        if rows and z is not None:
            v = self._Y.take(rows, 1).dot(z)
            if not self._hard:  # P C_Aᵀ z = H⁻¹ C_Aᵀ z = U⁻¹ (Y_A z), Y = (C U⁻¹)ᵀ
                v = self._Ui.dot(v)
            u = self.u0 - v
        else:
            u = self.u0.copy()
        return u, self._D.dot(u)

    def _meets_equality(self, u: np.ndarray) -> bool:
        """Whether B̂u = û (the hard problem; it holds by construction, and is checked)."""
        if not self._hard:
            return True
        r = self._Bt.T.dot(u) - self._u_hat
        return float(r.dot(r)) <= self._tol * self._tol * (1.0 + float(u.dot(u)))

    def _optimal(
        self,
        u: np.ndarray,
        Du: np.ndarray,
        rows: list[int],
        sides: list[float],
        z: np.ndarray | None,
        iterations: int,
        kept: ActiveSet | None,
    ) -> DualResult:
        """The optimal result (``kept``: the start, when it is this active set)."""
        n_in = self.Cu0.shape[0]
        z_all = np.zeros(n_in)
        if rows and z is not None:
            z_all[rows] = z
        if kept is None:
            order = sorted(range(len(rows)), key=rows.__getitem__)
            kept = ActiveSet(
                np.array([rows[i] for i in order], dtype=np.intp),
                np.array([sides[i] > 0.0 for i in order], dtype=bool),
            )
        return DualResult(DualOutcome.OPTIMAL, u, Du[:n_in], z_all, kept, iterations)

    def _finish(
        self, rows: list[int], sides: list[float], iterations: int, kept: ActiveSet | None
    ) -> DualResult:
        """The last active set's KKT point, solved from scratch and tested (see kkt_point)."""
        z = None
        if rows:
            z = self._multipliers(rows, sides)
            if z is None:
                return _unfinished(iterations)
            signed = [zi * si for zi, si in zip(z.tolist(), sides, strict=True)]
            if min(signed) < -_ROUND * (1.0 + max(map(abs, signed))):
                return _unfinished(iterations)
        u, Du = self._point(rows, z)
        if not float((Du - self._e).max()) <= self._tol or not self._meets_equality(u):
            return _unfinished(iterations)
        return self._optimal(u, Du, rows, sides, z, iterations, kept)


def _unfinished(iterations: int) -> DualResult:
    return DualResult(DualOutcome.UNFINISHED, None, None, None, None, iterations)
