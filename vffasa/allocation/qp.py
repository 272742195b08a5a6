"""The constrained allocation of eq. (31) as a quadratic program on ProxSuite's dense backend.

    min_u ½ uᵀ W_n u   s.t.  B̂ u = û,                    (eq. 29–30)
                             A_cone,i f_i ≤ 0            (friction pyramid about normal n_i)
                             f_min ≤ n_iᵀ f_i ≤ f_max     (unilateral, bounded normal force)
                             |τ_j| ≤ τ_max                (torso torques)

The paper states this problem (eq. 31) but solves only its equality-constrained part (eq. 32–38);
this allocator enforces the inequalities too.

Solution strategy per step, every branch bounded in time:

1. The weighted pseudoinverse (eq. 37) is the optimum of the equality-constrained problem. When it
   satisfies every inequality it is also the optimum of eq. (31) (the KKT conditions hold with zero
   inequality multipliers), so it is returned exactly, without calling the solver (``shortcut``).
2. Otherwise the hard problem (eq. 31) is solved on one workspace per stance set that is updated
   in place (B̂, û; W_n and the cone rows when they change): from a hot start when the last
   active set is still this demand's, else by ProxSuite, warm-started from its previous result.
3. If the hard problem is infeasible (a push beyond friction, a demand needing a pulling foot, too
   few feet), a slack s enters the equality, B̂ u − s = û, with cost ½ ρ sᵀ s (ρ ≫ W_n); the
   slack is eliminated (cost ½ uᵀWu + ½ ρ |B̂ u − û|², inequalities only, so the problem is
   always feasible; ProxSuite's infeasibility test still misfires on it now and then, 2 of the 97
   relaxed solves of the published-table paper run, and a cold retry follows): the result is the
   input inside every limit whose B̂ u comes closest to û in the least-squares sense, status
   RELAXED, with the residual B̂ u − û. A feasible problem never gets the slack. Keeping the
   slack explicit instead (variables (u, s), a diagonal Hessian diag(W, ρI), equality B̂u − s =
   û) was measured on the 373 relaxed steps of that run (before the hot starts below, each solve
   warm-started from the previous one): more ProxSuite iterations (median 7 against 5, p90 23
   against 19) and more misfires (43), so it is not used. Neither is turning the infeasibility
   test off (eps_primal_inf = 1e-14): it raised the iterations of the stand-up transient's solves
   (38 against 17 on one tick).

   Which demands are infeasible is decided by Farkas certificates (``certifies_infeasible``):
   the last unmet demand (right after a relaxed step it is tried before the closed form, which
   cannot succeed on a demand it certifies), the relaxed answer's residual (at the first step
   of a run it is tried before any ProxSuite solve of the hard problem, which on an infeasible
   demand costs 100-300 µs only to report it), and — when those fail, as they do for a demand
   out of reach by a few centinewtons, whose hard problem ProxSuite can neither solve nor
   detect within its iteration cap (2–3 ms) — the residual of the least-squares problem
   min |B̂u − û|² inside the limits (``_least_squares``, 15 iterations at most: any direction
   is a valid certificate, so an unfinished iterate is tried too). A demand no certificate
   proves infeasible is first tried on the hard problem with the relaxed answer's active set
   (a demand just inside the limits shares it): ProxSuite's own infeasibility verdict misfires
   near the boundary (a warm-started solve called demands infeasible that HiGHS finds feasible,
   on the fault-leg run), and this finds them.

   ProxSuite's own closest-feasible mode (``primal_infeasibility_solving``) is not used here: on
   the 357 infeasible steps of the paper run (VF-FASA, low noise, seed 0) it returned status
   PRIMAL_INFEASIBLE on 354, and on 356 its answer leaves a cone or a limit, by up to 445 N,
   because it shifts every constraint at once — the friction cones with the equality — where this
   path keeps the limits hard and relaxes only B̂ u = û (``benchmarks/relaxed_vs_proxsuite.py``).

4. If ProxSuite fails on both, the pseudoinverse clipped into the limits is returned, status
   FALLBACK.

*Hot starts.* Before ProxSuite runs on the hard or the relaxed problem, recent active sets are
tried (:mod:`vffasa.allocation.active_set`): one KKT solve with those rows held at their bounds,
accepted only when the multipliers have the right signs and every other row is within its bounds
— then it is the optimum exactly. Infeasible demands and active limits come in runs, and under
noise the active set flips between two neighbours: the relaxed problem tries the last two
distinct sets, then up to three exchanges (one row out, one in) from the latest when its KKT
point misses by at most two rows each way; right after a step ProxSuite had to solve, only the
latest set (the active set is on the move). When every foot sat at a vertex of its admissible
set at the last relaxed step (a demand far out of reach, as in the stand-up transient, where
the demand asks the feet to pull), the set the cost's gradient predicts is tried too
(:meth:`_Problem.vertex_guess`). The hard problem tries its latest set and, near the
boundary, the relaxed answer's. Paper run (VF-FASA + QP, low noise, seed 0, the paper's model
``crocodile``): 292 of the 357 relaxed steps end without ProxSuite (164 before these guesses),
and 87 of the 2000 steps call ProxSuite (215 before): 89 relaxed, 4 hard and 4 least-squares
solves (before: 203, 31, 11). Of the stand-up transient's 73 relaxed steps (first 0.2 s), 23
still need ProxSuite, at 15-40 iterations, 200-350 µs each on a shared 2-core Xeon. A relaxed
ProxSuite solve starts from the latest hot-started answer and its multipliers (an exact,
complementary KKT point) when there is one since its own last result.

*Polish.* ProxSuite stops on its primal and dual residuals and does not test complementarity, so a
warm-started solve can stop short of the optimum (measured once, on a DC-PD run while this path was
being built: 0.17 N off, objective +0.5, dual residual 9e-8). Every ProxSuite answer that is
returned is therefore solved once more on its own active set (rows within 1e-6, then 1e-4, of a
bound) and replaced by that exact KKT point; when neither passes, ProxSuite solves again from cold.
On the logged runs every returned answer is an exact KKT point.

ProxSuite is loaded through :mod:`vffasa._proxsuite` (its SSE build), whose answers are a
deterministic function of the problem, so seeded runs are bit-reproducible.

Inputs are checked before ProxSuite sees them (it does not check NaN or bound order), iterations
are capped, and a workspace restarts cold after any non-solved status.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from vffasa._proxsuite import proxsuite
from vffasa.allocation.active_set import (
    ActiveSet,
    KKTPoint,
    KKTTemplates,
    active_set,
    exchange,
    kkt_point,
    misses,
)
from vffasa.allocation.base import Allocation, AllocationStatus, Allocator, Weights
from vffasa.allocation.friction import ConeKind, FrictionCone, check_normal
from vffasa.allocation.mapping import MappingWorkspace
from vffasa.allocation.pinv import (
    check_demand,
    finish,
    weighted_pinv,
)
from vffasa.errors import AllocationError, SingularMappingError
from vffasa.robot import Dynamics, Robot

__all__ = ["QPAllocator"]

_P = proxsuite.proxqp
_D = _P.dense
_SOLVED = _P.QPSolverOutput.PROXQP_SOLVED
_WARM = _P.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
_COLD = _P.InitialGuess.NO_INITIAL_GUESS
_WARM_GIVEN = _P.InitialGuess.WARM_START
#: Stand-in for an infinite lower bound (ProxSuite is given finite numbers only).
_NEG_INF = -1e20
_UP = np.array([0.0, 0.0, 1.0])
#: ε of the least-squares certificate problem (QPAllocator._least_squares).
_LS_REGULARIZATION = 1e-8
#: Its iteration cap: any direction is a valid certificate, so an unfinished iterate is tried too.
_LS_MAX_ITER = 15
#: How many of the last distinct active sets are tried as hot starts (per problem: hard, relaxed).
_HISTORY = 2
#: Exchanges (one row out, one in) tried from a rejected hot start ...
_EXCHANGES = 3
#: ... when it misses by at most this many rows each way (wrong-sign multipliers, rows outside
#: their bounds); a guess further off goes to ProxSuite directly.
_EXCHANGE_REACH = 2
#: Bound on the cache of active-constraint names per stance (one entry per distinct active set).
_NAMES_CACHE = 512
#: Second, wider distance to a bound [N, N m] at which polish counts a row of ProxSuite's
#: answer as active.
_POLISH_WIDE = 1e-4


class _Solver:
    """One ProxSuite dense workspace, created on first use, then updated and warm-started."""

    def __init__(
        self,
        n: int,
        n_eq: int,
        n_in: int,
        owner: QPAllocator,
        diagonal: bool,
        max_iter: int | None = None,
        unfinished: bool = False,
    ) -> None:
        self.n, self.n_eq, self.n_in = n, n_eq, n_in
        self.owner = owner
        # An iteration cap of its own, and whether an unfinished (but finite) iterate is returned:
        # for a problem whose answer is only used as a certificate direction.
        self.max_iter = owner.max_iter if max_iter is None else max_iter
        self.unfinished = unfinished
        self.hessian = _D.HessianType.Diagonal if diagonal else _D.HessianType.Dense
        self.qp: Any = None
        self.first = True

    def solve(
        self,
        H: np.ndarray,
        g: np.ndarray | None,
        A: np.ndarray | None,
        b: np.ndarray | None,
        C: np.ndarray,
        lo: np.ndarray,
        hi: np.ndarray,
        new_H: bool,
        new_C: bool,
        start: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> tuple[np.ndarray | None, int, str]:
        """Update the workspace and solve it, warm-started.

        The warm start is the previous result or, when given, ``start`` = (x, z): an exact KKT
        point (optimal, complementary) of a recent step's problem. ProxSuite's stopping test
        does not check complementarity: a start that breaks it can stop at once on a wrong point.
        """
        qp = self.qp
        g0 = np.zeros(self.n) if g is None else g
        if qp is None:
            qp = _D.QP(self.n, self.n_eq, self.n_in, False, self.hessian)
            s = qp.settings
            s.eps_abs = self.owner.eps_abs
            s.eps_rel = 0.0
            s.max_iter = self.max_iter
            s.max_iter_in = self.owner.max_iter_in
            s.verbose = False
            # The first solve starts from zero: "warm start with the previous result" before any
            # result exists reads an uninitialized one.
            s.initial_guess = _COLD
            qp.init(H, g0, A, b, C, lo, hi)
            self.qp = qp
            self.first = True
        elif new_H or new_C:
            qp.update(H=H, g=g0, A=A, b=b, C=C, l=lo, u=hi, update_preconditioner=True)
        elif A is not None:
            qp.update(g=g0, A=A, b=b, update_preconditioner=False)
        else:
            qp.update(H=H, g=g0, update_preconditioner=False)
        if start is not None and not self.first:
            qp.settings.initial_guess = _WARM_GIVEN
            qp.solve(start[0], None, start[1])
            qp.settings.initial_guess = _WARM
        else:
            qp.solve()
        if self.first:
            # Only now is there a previous result to warm-start from (no box constraints here,
            # so switching after the first solve is safe).
            qp.settings.initial_guess = _WARM
            self.first = False
        res = qp.results
        info = res.info
        status = info.status
        if status == _SOLVED or self.unfinished:
            x = np.array(res.x)
            if math.isfinite(float(x @ x)):
                if status != _SOLVED:
                    self.qp = None  # cold restart: never warm-start from an unfinished iterate
                return x, info.iter, ""
        self.qp = None  # cold restart: a fresh workspace at the next solve
        return None, int(info.iter), str(status).rsplit(".", 1)[-1]


def remember(guesses: list[ActiveSet], guess: ActiveSet) -> None:
    """Put ``guess`` first in ``guesses`` (in place; distinct, at most :data:`_HISTORY`)."""
    if guesses and guesses[0] is guess:
        return
    kept = [g for g in guesses if g is not guess and not g.same_as(guess)]
    guesses[:] = [guess, *kept[: _HISTORY - 1]]


class _Problem:
    """Everything that depends on the stance set: sizes, constraint rows, workspaces."""

    def __init__(self, owner: QPAllocator, stance: tuple[str, ...], nv: int) -> None:
        self.owner = owner
        k, nt = len(stance), owner.robot.n_torso
        self.stance, self.k, self.nt, self.nv = stance, k, nt, nv
        self.mw = MappingWorkspace(k, nt, nv)
        self.m = m = self.mw.m
        self.BtW = np.empty_like(self.mw.Bt)
        nf = owner.cone.n_rows
        self.n_in = n_in = k * (nf + 1) + nt
        self.C = np.zeros((n_in, m))
        self.l = np.full(n_in, _NEG_INF)
        self.ub = np.zeros(n_in)
        lo_names: list[str] = []
        hi_names: list[str] = []
        for i, foot in enumerate(stance):
            r0 = i * (nf + 1)
            self.l[r0 + nf], self.ub[r0 + nf] = owner.f_min, owner.f_max
            lo_names += [""] * nf + [f"{foot}:f_min"]
            hi_names += [f"{foot}:friction"] * nf + [f"{foot}:f_max"]
        r0 = k * (nf + 1)
        for j, name in enumerate(owner.robot.torso_joints):
            self.C[r0 + j, 3 * k + j] = 1.0
            self.l[r0 + j], self.ub[r0 + j] = -owner.tau_max[j], owner.tau_max[j]
            lo_names.append(f"{name}:tau_max")
            hi_names.append(f"{name}:tau_max")
        self.lo_names, self.hi_names = lo_names, hi_names
        self.normals = np.tile(_UP, (k, 1))
        self.y_prev: np.ndarray | None = None
        self.last_relaxed = False  # whether the last step ended RELAXED
        self.new_H_relaxed = True
        self._normals_key = b""
        self.kkt = KKTTemplates()  # constant blocks of the guesses' KKT systems, for this C
        self.set_normals(None)
        self.H = np.zeros((m, m))
        self.w_key: Weights | None = None
        self.w = np.ones(m)
        self.w_inv: np.ndarray | None = None
        self.new_H = True
        # Relaxed problem: the slack s = B̂ u − û eliminated, cost ½ uᵀWu + ½ ρ |B̂ u − û|², i.e.
        # H_r = W + ρ B̂ᵀB̂, g_r = −ρ B̂ᵀû, inequalities only (always feasible).
        self.Hr = np.zeros((m, m))
        self.gr = np.zeros(m)
        # Last solutions' active sets (hot starts, :mod:`vffasa.allocation.active_set`): the hard
        # problem's last one; the relaxed problem's last _HISTORY distinct ones, latest first.
        self.guesses_hard: list[ActiveSet] = []
        self.guesses_relaxed: list[ActiveSet] = []
        self._names: dict[bytes, tuple[str, ...]] = {}
        # Whether the last relaxed answer needed ProxSuite (see QPAllocator._relaxed), and
        # whether this step's has yet to be made exact (QPAllocator._exact_relaxed).
        self.relaxed_by_solver = False
        self.relaxed_unpolished = False
        # The latest hot-started relaxed answer and its multipliers, when newer than ProxSuite's
        # last result: the next relaxed solve starts from it.
        self.relaxed_start: tuple[np.ndarray, np.ndarray] | None = None
        self.hard = _Solver(m, nv, n_in, owner, diagonal=True)
        self.relaxed = _Solver(m, 0, n_in, owner, diagonal=False)
        # Least-squares problem of the exact infeasibility certificate (QPAllocator._least_squares).
        self.Hl = np.zeros((m, m))
        self.gl = np.zeros(m)
        self.least_squares = _Solver(
            m, 0, n_in, owner, diagonal=False, max_iter=_LS_MAX_ITER, unfinished=True
        )
        self.new_C_least_squares = True
        self.new_C_hard = self.new_C_relaxed = True

    def set_normals(self, normals: np.ndarray | None) -> None:
        if normals is None:
            if self._normals_key == b"up":
                return
            n = np.tile(_UP, (self.k, 1))
            key = b"up"
        else:
            arr = np.asarray(normals, dtype=float)
            if arr.shape != (self.k, 3):
                raise AllocationError(
                    f"normals has shape {arr.shape}; expected ({self.k}, 3), one unit normal per "
                    f"stance foot {list(self.stance)}"
                )
            key = arr.tobytes()
            if key == self._normals_key:
                return
            n = np.array([check_normal(r) for r in arr])
        nf = self.owner.cone.n_rows
        for i in range(self.k):
            r0 = i * (nf + 1)
            self.C[r0 : r0 + nf, 3 * i : 3 * i + 3] = self.owner.cone.rows(n[i])
            self.C[r0 + nf, 3 * i : 3 * i + 3] = n[i]
        self.normals = n
        self._normals_key = key
        # Stacked rows D u ≥ e: the upper bounds of every row, the finite lower bounds.
        fin = self.l > _NEG_INF
        self.D = np.vstack([-self.C, self.C[fin]])
        self.e = np.concatenate([-self.ub, self.l[fin]])
        self.new_C_hard = self.new_C_relaxed = self.new_C_least_squares = True
        self.kkt.clear()  # the guesses' KKT blocks hold rows of the old C
        # Vertices of each foot's admissible set are f_min r_j and f_max r_j for the pyramid's
        # edge rays r_j scaled to n·r_j = 1 (block-diagonal rows, one block per foot).
        cone = self.owner.cone
        self.edges = np.zeros((self.k * nf, 3 * self.k))
        # For the vertex guess (vertex_guess): the rows of C that hold at each edge ray, per
        # foot and edge — its two facets, found from the rows, so any pyramid kind works.
        self.edge_facets: list[list[list[int]]] = []
        for i in range(self.k):
            e = cone.edges(n[i])
            self.edges[i * nf : (i + 1) * nf, 3 * i : 3 * i + 3] = e / (e @ n[i])[:, None]
            r0 = i * (nf + 1)
            at = self.C[r0 : r0 + nf, 3 * i : 3 * i + 3] @ e.T  # facet rows at each edge
            self.edge_facets.append(
                [[r0 + f for f in np.flatnonzero(np.abs(at[:, j]) <= 1e-9)] for j in range(nf)]
            )
        self.normal_rows = np.array([i * (nf + 1) + nf for i in range(self.k)], dtype=np.intp)

    def at_vertices(self, guess: ActiveSet) -> bool:
        """Whether ``guess`` holds every stance foot's normal force at a bound."""
        return self.k > 0 and bool(np.isin(self.normal_rows, guess.rows).all())

    def vertex_guess(self, H: np.ndarray, g: np.ndarray) -> ActiveSet:
        """An active set with every foot at a vertex of its admissible set, from the gradient.

        At u0 (each foot pushing f_min along its normal, no tangential force, no torso torque),
        each foot takes the vertex v of its set (f_min or f_max times an edge ray r_j) that
        minimizes ∇f(u0)·v: the edge with the least ∇·r_j, at f_min when that is ≥ 0, else at
        f_max; its two facets and its normal row are held. When a demand is far out of reach
        (the stand-up transient's pull: a residual of ~100 N, ρ = 1e4) the gradient dwarfs the
        change a foot's sub-newton tangential force makes to it, and this is the relaxed
        optimum's active set (paper run: 37 of its 73 relaxed steps, 52 with one exchange).
        """
        k, nf = self.k, self.owner.cone.n_rows
        u0 = np.zeros(self.m)
        u0[: 3 * k] = (self.owner.f_min * self.normals).ravel()
        grad = H.dot(u0) + g
        scores = self.edges.dot(grad[: 3 * k]).reshape(k, nf)  # ∇·r_j per foot and edge
        rows: list[int] = []
        upper: list[bool] = []
        for i in range(k):
            j = int(scores[i].argmin())
            facets = self.edge_facets[i][j]
            rows += facets
            upper += [True] * len(facets)
            rows.append(int(self.normal_rows[i]))
            upper.append(bool(scores[i, j] < 0.0))  # f_max when a larger force lowers the cost
        order = np.argsort(rows)
        return ActiveSet(np.array(rows, dtype=np.intp)[order], np.array(upper)[order])

    def certifies_infeasible(self, Bt: np.ndarray, u_hat: np.ndarray, y: np.ndarray) -> bool:
        """Whether B̂ u = û provably has no solution inside the limits (a Farkas certificate).

        For a direction y, every admissible u has yᵀB̂u ≤ h(B̂ᵀy), the support function of the
        limits' polytope — separable: per foot max_j c·r_j times f_max (or f_min when negative),
        per torso joint τ_max |c_j|. If h(B̂ᵀy) < yᵀû (with a rounding margin), no admissible u
        reaches û. A good y is the unmet demand û − B̂u of a relaxed solution. A feasible problem
        is never certified, whatever y.
        """
        c = Bt @ y
        k3 = 3 * self.k
        owner = self.owner
        f_max, f_min = owner.f_max, owner.f_min
        h = float(owner.tau_max @ np.abs(c[k3:]))
        for s in (self.edges @ c[:k3]).reshape(self.k, -1).max(axis=1).tolist():
            h += f_max * s if s > 0.0 else f_min * s
        b = float(y @ u_hat)
        return h < b - 1e-9 * (abs(b) + abs(h)) - 1e-9

    def set_weights(self, w: np.ndarray, key: Weights) -> None:
        self.H.flat[:: self.m + 1] = w
        self.w = w
        self.w_inv = None if bool(np.all(w == 1.0)) else (1.0 / w).reshape(-1, 1)
        self.w_key = key
        self.new_H = self.new_H_relaxed = True

    def active(self, Cu: np.ndarray, tol: float) -> tuple[str, ...]:
        """Names of the limits within ``tol`` of a bound at ``Cu`` (lower bounds first)."""
        lo = Cu - self.l <= tol
        hi = self.ub - Cu <= tol
        key = lo.tobytes() + hi.tobytes()
        names = self._names.get(key)
        if names is None:
            listed = [self.lo_names[i] for i in lo.nonzero()[0]]
            listed += [self.hi_names[i] for i in hi.nonzero()[0]]
            names = tuple(dict.fromkeys(n for n in listed if n))
            if len(self._names) >= _NAMES_CACHE:
                self._names.clear()
            self._names[key] = names
        return names

    def hot_start(
        self,
        guesses: list[ActiveSet],
        H: np.ndarray,
        g: np.ndarray | None,
        E: np.ndarray | None,
        e: np.ndarray | None,
    ) -> KKTPoint | None:
        """The optimum from a recent active set, or None (then ProxSuite solves).

        The guesses (latest first) are tried in turn; then up to :data:`_EXCHANGES` exchanges
        from the latest, when its KKT point misses by at most :data:`_EXCHANGE_REACH` rows each
        way. Every answer is proven optimal by its KKT conditions
        (:func:`vffasa.allocation.active_set.kkt_point`); the guess that gave it moves first.
        """
        return self.hot_start_from(guesses, guesses, H, g, E, e)

    def polish(
        self,
        guesses: list[ActiveSet],
        x: np.ndarray,
        H: np.ndarray,
        g: np.ndarray | None,
        E: np.ndarray | None,
        e: np.ndarray | None,
    ) -> tuple[np.ndarray, np.ndarray, bool]:
        """ProxSuite's answer ``x`` made exact when its active set is found.

        ProxSuite stops on its primal and dual residuals; it does not test complementarity, so
        a warm-started solve can stop short of the optimum (measured: 0.17 N off, objective
        +0.5, on one relaxed step of a DC-PD run, with dual residual 9e-8). The rows within
        ``active_tol`` of a bound at ``x`` are tried as the active set, then those within
        :data:`_POLISH_WIDE` (a hard answer's active rows can sit up to ~1e-5 inside their
        bounds); the first set that passes the KKT test gives the exact optimum and becomes the
        latest hot start.
        (ProxSuite's multipliers are no better a guess: they are rarely exactly zero on the
        inactive rows, and their set mostly gives a singular KKT system.)

        Returns:
            The answer, C times it, and whether it is proven optimal.
        """
        C, lo, hi = self.C, self.l, self.ub
        Cx = C.dot(x)
        first: ActiveSet | None = None
        for tol in (self.owner.active_tol, _POLISH_WIDE):
            guess = active_set(Cx, lo, hi, tol)
            if first is not None and guess.same_as(first):
                continue
            point = kkt_point(H, g, E, e, C, lo, hi, guess, self.kkt)
            if point is not None and point.optimal:
                remember(guesses, guess)
                return point.u, point.Cu, True
            first = first or guess
        assert first is not None
        remember(guesses, first)
        return x, Cx, False

    def hot_start_from(
        self,
        candidates: list[ActiveSet],
        guesses: list[ActiveSet],
        H: np.ndarray,
        g: np.ndarray | None,
        E: np.ndarray | None,
        e: np.ndarray | None,
        exchanges: int = _EXCHANGES,
    ) -> KKTPoint | None:
        """:meth:`hot_start` on ``candidates``; the one accepted goes first in ``guesses``."""
        C, lo, hi = self.C, self.l, self.ub
        first: tuple[ActiveSet, KKTPoint] | None = None
        for guess in candidates:
            point = kkt_point(H, g, E, e, C, lo, hi, guess, self.kkt)
            if point is not None and point.optimal:
                remember(guesses, guess)
                return point
            if first is None and point is not None:
                first = (guess, point)
        if not exchanges or first is None or max(misses(first[1], lo, hi)) > _EXCHANGE_REACH:
            return None
        guess, point = first
        for _ in range(exchanges):
            nxt = exchange(guess, point, lo, hi)
            if nxt is None:
                return None
            found = kkt_point(H, g, E, e, C, lo, hi, nxt, self.kkt)
            if found is None:
                return None
            guess, point = nxt, found
            if point.optimal:
                remember(guesses, guess)
                return point
        return None


class QPAllocator(Allocator):
    """Eq. (31) on ProxSuite: weighted least-norm input inside the friction cones and limits.

    Args:
        robot: The robot.
        mu: Friction coefficient μ (paper: 0.5).
        f_min: Smallest normal force of a stance foot [N] (default 1 N: low enough for an unloaded
            foot to reach the paper's 2.45 N, above 0 so a stance foot keeps contact).
        f_max: Largest normal force [N] (paper: 300 N).
        tau_max: Largest torso torque magnitude [N m], one value or one per torso joint (paper:
            100 N m).
        cone: ``"inscribed"`` (n facets inside the true cone) or ``"pyramid"`` (the paper's
            |f_x|, |f_y| ≤ μ f_z, which reaches √2 μ at its corners); see
            :mod:`vffasa.allocation.friction`.
        n_facets: Facets of the inscribed pyramid.
        weights: Initial weights W_n (default identity).
        eps_abs: ProxSuite's absolute tolerance (equality residual and KKT conditions) [N, N m].
        max_iter: Iteration cap of each ProxSuite solve.
        max_iter_in: Inner iteration cap of each ProxSuite solve.
        slack_weight: Weight ρ of the equality slack in the relaxed problem (much larger than W_n).
        shortcut: Return the closed form when it already satisfies every limit (exact; see the
            module docstring). False always calls ProxSuite.
        rcond: Rank threshold of the closed form (see :class:`WeightedPseudoInverse`).

    Raises:
        AllocationError: A limit that is not finite, f_min < 0, f_min > f_max, τ_max ≤ 0, a bad
            cone, tolerance or iteration cap.
    """

    name = "qp"

    def __init__(
        self,
        robot: Robot,
        mu: float = 0.5,
        f_min: float = 1.0,
        f_max: float = 300.0,
        tau_max: float | Sequence[float] = 100.0,
        cone: ConeKind | str = ConeKind.INSCRIBED,
        n_facets: int = 8,
        weights: Weights | None = None,
        eps_abs: float = 1e-7,
        max_iter: int = 200,
        max_iter_in: int = 200,
        slack_weight: float = 1e4,
        shortcut: bool = True,
        rcond: float = 1e-12,
    ) -> None:
        super().__init__(robot, weights)
        f_min, f_max = float(f_min), float(f_max)
        if not (math.isfinite(f_min) and math.isfinite(f_max)):
            raise AllocationError(f"f_min = {f_min}, f_max = {f_max}: expected finite values [N]")
        if f_min < 0.0:
            raise AllocationError(f"f_min = {f_min} N; expected >= 0 (a foot cannot pull)")
        if f_min > f_max:
            raise AllocationError(
                f"f_min = {f_min} N > f_max = {f_max} N: no normal force satisfies both"
            )
        try:
            tau = np.broadcast_to(np.asarray(tau_max, dtype=float), (robot.n_torso,)).copy()
        except ValueError:
            raise AllocationError(
                f"tau_max = {tau_max!r}: expected one value or {robot.n_torso}"
            ) from None
        if not np.all(np.isfinite(tau)) or np.any(tau <= 0.0):
            raise AllocationError(f"tau_max = {tau.tolist()} N m; expected finite and > 0")
        if not (math.isfinite(eps_abs) and eps_abs > 0.0):
            raise AllocationError(f"eps_abs = {eps_abs}; expected finite and > 0")
        if int(max_iter) < 1 or int(max_iter_in) < 1:
            raise AllocationError(
                f"max_iter = {max_iter}, max_iter_in = {max_iter_in}: expected >= 1"
            )
        if not (math.isfinite(slack_weight) and slack_weight > 0.0):
            raise AllocationError(f"slack_weight = {slack_weight}; expected finite and > 0")
        self.cone = FrictionCone(float(mu), cone, int(n_facets))  # type: ignore[arg-type]
        self.mu = float(mu)
        self.f_min, self.f_max, self.tau_max = f_min, f_max, tau
        self.eps_abs = float(eps_abs)
        self.max_iter, self.max_iter_in = int(max_iter), int(max_iter_in)
        self.slack_weight = float(slack_weight)
        self.shortcut = bool(shortcut)
        self.rcond = float(rcond)
        self.active_tol = max(1e-6, 10.0 * self.eps_abs)
        self._problems: dict[tuple[str, ...], _Problem] = {}

    def reset(self) -> None:
        """Drop every workspace (the next step starts cold)."""
        self._problems.clear()

    def problem_rows(
        self, stance: Sequence[str], nv: int, normals: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The inequality rows (C, l, u) of the QP for a stance: l ≤ C u ≤ u_bound.

        Per stance foot: the cone facets, then the normal-force row; then the torso rows. A lower
        bound of −1e20 stands for −∞.
        """
        p = _Problem(self, tuple(stance), nv)
        p.set_normals(normals)
        return p.C.copy(), p.l.copy(), p.ub.copy()

    def _problem(self, stance: tuple[str, ...], nv: int) -> _Problem:
        p = self._problems.get(stance)
        if p is None:
            p = self._problems[stance] = _Problem(self, stance, nv)
        return p

    def allocate(
        self,
        dynamics: Dynamics,
        u_hat: np.ndarray,
        normals: np.ndarray | None = None,
    ) -> Allocation:
        """Allocate û under eq. (31)'s limits.

        Args:
            dynamics: Robot terms at the measured state (stance feet and their Jacobians).
            u_hat: Virtual generalized force (nv,) [N, N m].
            normals: Unit contact normals (k, 3) in {w} of the stance feet (default +z).

        Returns:
            The allocation: SOLVED (B̂ u = û, every limit met), RELAXED (the closest input inside
            the limits; see ``residual``) or FALLBACK (the clipped pseudoinverse).

        Raises:
            AllocationError: A non-finite û or Jacobian, or normals of the wrong shape.
        """
        t0 = time.perf_counter()
        stance = dynamics.stance
        nv = dynamics.v.shape[0]
        u_hat = check_demand(u_hat, nv)
        p = self._problem(stance, nv)
        p.set_normals(normals)
        Bt = p.mw.update(dynamics)
        if p.w_key is not self.weights:  # immutable weights: identity is the version
            p.set_weights(self.weights.vector(stance), self.weights)
        tol = self.active_tol
        # Infeasible demands come in runs (a push, a noisy stretch). Right after a relaxed step,
        # the last unmet demand is tried as a Farkas certificate first: when it proves this
        # demand out of reach, the closed form cannot meet every limit either, and is skipped.
        # (After other steps the closed form goes first: it is what usually ends the step.)
        y_prev = p.y_prev
        early = p.last_relaxed and y_prev is not None
        certified = early and y_prev is not None and p.certifies_infeasible(Bt, u_hat, y_prev)
        p.last_relaxed = False
        if self.shortcut and p.k > 0 and not certified:
            try:
                u, _, _ = weighted_pinv(Bt, p.w_inv, u_hat, self.rcond, None, p.BtW)
            except SingularMappingError:
                u = None
            # A non-finite B̂ᵀ entry makes u non-finite (every entry of B̂ᵀ enters u).
            if u is not None and math.isfinite(sum(u.tolist())):
                slack = min((p.D.dot(u) - p.e).tolist())  # every row of l ≤ C u ≤ u_bound
                if slack >= 0.0:
                    active = p.active(p.C.dot(u), tol) if slack <= tol else ()
                    return finish(dynamics, u, Bt, u_hat, AllocationStatus.SOLVED, t0, 0, active)
        if not math.isfinite(float(Bt.sum())):
            raise AllocationError("foot Jacobians of the dynamics have non-finite entries")
        # Failing that, the relaxed problem is solved first and its own unmet demand tried.
        # Only a demand not proven infeasible goes to the hard problem, so a feasible one is
        # always solved exactly and the hard workspace stays warm through an infeasible run.
        B = Bt.T
        xr: np.ndarray | None = None
        Cur: np.ndarray | None = None
        iters_r, status_r = 0, ""
        if not early and y_prev is not None:
            certified = p.certifies_infeasible(Bt, u_hat, y_prev)
        status = "infeasible (certificate)" if certified else "not solved"
        if y_prev is not None and not certified:
            xr, Cur, iters_r, status_r = self._relaxed(p, Bt, u_hat)
            if xr is not None and p.certifies_infeasible(Bt, u_hat, u_hat - B.dot(xr)):
                status = "infeasible (certificate)"
        if status == "not solved" and (p.guesses_hard or xr is not None):
            # The hard problem's latest active set; when this step solved the relaxed problem
            # without proving the demand infeasible, also that answer's active set (a demand
            # just inside the limits shares it). Only these: the hard problem comes up on the
            # few steps near the feasible boundary, where older sets and exchanges rarely pay
            # for their KKT solves (a larger system: 8 more rows).
            candidates = p.guesses_hard[:1]
            if xr is not None and p.guesses_relaxed:
                candidates = candidates + p.guesses_relaxed[:1]
            hot = p.hot_start_from(candidates, p.guesses_hard, p.H, None, B, u_hat, 0)
            if hot is not None:  # a recent solution's active set is this one's
                p.y_prev = None
                return finish(
                    dynamics,
                    hot.u,
                    Bt,
                    u_hat,
                    AllocationStatus.SOLVED,
                    t0,
                    iters_r,
                    p.active(hot.Cu, tol),
                )
        after_relaxed_run = xr is not None
        if status == "not solved" and xr is None:
            # The first step of what may be an infeasible run: the relaxed problem (usually a
            # hot start) and its certificate before any ProxSuite solve of the hard problem,
            # which on an infeasible demand costs 100-300 µs only to report it.
            xr, Cur, it, status_r = self._relaxed(p, Bt, u_hat)
            iters_r += it
            if xr is not None and p.certifies_infeasible(Bt, u_hat, u_hat - B.dot(xr)):
                status = "infeasible (certificate)"
            elif xr is not None and p.guesses_relaxed:
                hot = p.hot_start_from(
                    p.guesses_relaxed[:1], p.guesses_hard, p.H, None, B, u_hat, 0
                )
                if hot is not None:
                    p.y_prev = None
                    return finish(
                        dynamics,
                        hot.u,
                        Bt,
                        u_hat,
                        AllocationStatus.SOLVED,
                        t0,
                        iters_r,
                        p.active(hot.Cu, tol),
                    )
        if status == "not solved" and after_relaxed_run:
            # The relaxed residual is a Farkas direction only up to W u / ρ; the residual of the
            # least-squares problem (no input cost) is an exact one when û is out of reach, and
            # costs one small solve instead of a hard solve that can neither finish nor detect
            # an infeasibility by a hair (2-3 ms, max_iter reached).
            xl, it = self._least_squares(p, Bt, u_hat)
            iters_r += it
            if xl is not None and p.certifies_infeasible(Bt, u_hat, u_hat - B.dot(xl)):
                status = "infeasible (certificate)"
        if status == "not solved":
            x, iters, status = p.hard.solve(
                p.H, None, B, u_hat, p.C, p.l, p.ub, p.new_H, p.new_C_hard
            )
            p.new_H = p.new_C_hard = False
            if x is None:
                # ProxSuite's infeasibility test misfires near the boundary (fault-leg run: a
                # warm-started solve called infeasible a demand HiGHS finds feasible). The
                # relaxed answer (needed next anyway) is tried as a certificate first; only a
                # demand it does not prove infeasible gets a second look.
                if xr is None:
                    xr, Cur, it, status_r = self._relaxed(p, Bt, u_hat)
                    iters_r += it
                if xr is None or not p.certifies_infeasible(Bt, u_hat, u_hat - B.dot(xr)):
                    x, it, status = self._hard_again(p, B, u_hat)
                    iters += it
            if x is not None:
                p.y_prev = None
                x, Cx, exact = p.polish(p.guesses_hard, x, p.H, None, B, u_hat)
                if not exact:  # solved again from cold: a warm start can stop short
                    p.hard.qp = None
                    xc, it, _ = p.hard.solve(p.H, None, B, u_hat, p.C, p.l, p.ub, True, True)
                    iters += it
                    if xc is not None:
                        x, Cx, _ = p.polish(p.guesses_hard, xc, p.H, None, B, u_hat)
                return finish(
                    dynamics,
                    x,
                    Bt,
                    u_hat,
                    AllocationStatus.SOLVED,
                    t0,
                    iters + iters_r,
                    p.active(Cx, tol),
                )
            iters_r += iters
        # Relaxed problem: closest feasible input.
        if xr is None:
            xr, Cur, it, status_r = self._relaxed(p, Bt, u_hat)
            iters_r += it
        if xr is not None and Cur is not None:
            xr, Cur, it = self._exact_relaxed(p, xr, Cur)
            iters_r += it
            res = B.dot(xr) - u_hat
            p.y_prev = -res  # the unmet demand: next step's infeasibility test direction
            p.last_relaxed = True
            return finish(
                dynamics,
                xr,
                Bt,
                u_hat,
                AllocationStatus.RELAXED,
                t0,
                iters_r,
                p.active(Cur, tol),
                message=(
                    f"B̂u = û is infeasible inside the limits (ProxSuite: {status}); closest "
                    f"feasible input, |B̂u − û| = {math.sqrt(float(res.dot(res))):.4g}"
                ),
            )
        p.y_prev = None
        u = self._fallback(p, Bt, u_hat)
        return finish(
            dynamics,
            u,
            Bt,
            u_hat,
            AllocationStatus.FALLBACK,
            t0,
            iters_r,
            p.active(p.C.dot(u), tol),
            message=(
                f"ProxSuite failed on the hard ({status}) and relaxed ({status_r}) problems; "
                "pseudoinverse clipped into the limits"
            ),
        )

    def _hard_again(
        self, p: _Problem, B: np.ndarray, u_hat: np.ndarray
    ) -> tuple[np.ndarray | None, int, str]:
        """A second look at the hard problem, after ProxSuite called it infeasible, unproven.

        The relaxed answer's active set is tried as a hot start of the hard problem: one KKT
        solve, where a cold ProxSuite re-solve costs ~200 µs. A demand just inside the limits
        shares the relaxed optimum's active set: on the logged runs this finds the four steps
        a warm-started ProxSuite called infeasible although HiGHS finds them feasible.
        """
        if p.guesses_relaxed:
            hot = p.hot_start_from(p.guesses_relaxed[:1], p.guesses_hard, p.H, None, B, u_hat, 0)
            if hot is not None:
                return hot.u, 0, ""
        return None, 0, "PROXQP_PRIMAL_INFEASIBLE"

    def _relaxed(
        self, p: _Problem, Bt: np.ndarray, u_hat: np.ndarray
    ) -> tuple[np.ndarray | None, np.ndarray | None, int, str]:
        """The relaxed problem: H_r = W + ρ B̂ᵀB̂, g_r = −ρ B̂ᵀû, inequalities only.

        Hot starts first (the last :data:`_HISTORY` distinct active sets, then up to
        :data:`_EXCHANGES` exchanges from the latest; each answer proven by its KKT
        conditions), then ProxSuite. The problem is always feasible; when ProxSuite still
        reports a failure, one cold retry on a fresh workspace follows.

        Returns:
            The answer u (or None), C u, ProxSuite's iterations (0 for a hot start) and its
            status text on a failure.
        """
        rho = self.slack_weight
        p.relaxed_unpolished = False
        Hr, gr, C, lo, hi = p.Hr, p.gr, p.C, p.l, p.ub
        np.matmul(Bt, Bt.T, out=Hr)
        Hr *= rho
        Hr.flat[:: p.m + 1] += p.w
        np.matmul(Bt, u_hat, out=gr)
        gr *= -rho
        # Right after a step ProxSuite had to solve, the active set is on the move (paper run:
        # 21 of 101 such steps hot-started, against 274 of 296 after a hot-started one): only
        # the latest set is tried then, with no exchanges.
        if p.relaxed_by_solver:
            hot = p.hot_start_from(p.guesses_relaxed[:1], p.guesses_relaxed, Hr, gr, None, None, 0)
        else:
            hot = p.hot_start(p.guesses_relaxed, Hr, gr, None, None)
        if hot is None and p.guesses_relaxed and p.at_vertices(p.guesses_relaxed[0]):
            # Every foot at a vertex at the last relaxed step: a demand far out of reach, whose
            # active set the gradient predicts (vertex_guess).
            candidate = [p.vertex_guess(Hr, gr)]
            exchanges = 0 if p.relaxed_by_solver else _EXCHANGES
            hot = p.hot_start_from(candidate, p.guesses_relaxed, Hr, gr, None, None, exchanges)
        if hot is not None:
            p.relaxed_by_solver = False
            p.relaxed_start = (hot.u, hot.z(C.shape[0]))
            return hot.u, hot.Cu, 0, ""
        p.relaxed_by_solver = True
        # H_r changes every step with B̂, but slowly: the equilibration is recomputed only when
        # the weights or the cone rows change (or on a fresh workspace), not on every update.
        # From the latest hot-started answer when there is one since ProxSuite's last solve:
        # the workspace's own last result can be many steps old by then (measured: a stand-up
        # transient's solves take twice as long from it).
        start, p.relaxed_start = p.relaxed_start, None
        xr, iters, status = p.relaxed.solve(
            Hr, gr, None, None, C, lo, hi, p.new_H_relaxed, p.new_C_relaxed, start
        )
        p.new_C_relaxed = p.new_H_relaxed = False
        if xr is None:  # the workspace was dropped: this solve starts cold
            xr, it, status = p.relaxed.solve(Hr, gr, None, None, C, lo, hi, True, True)
            iters += it
        if xr is None:
            return None, None, iters, status
        # Made exact only if it is returned (_exact_relaxed): on most steps that solve the
        # relaxed problem and then the hard one, it serves only as a certificate direction.
        p.relaxed_unpolished = True
        Cx = C.dot(xr)
        remember(p.guesses_relaxed, active_set(Cx, lo, hi, self.active_tol))
        return xr, Cx, iters, status

    def _exact_relaxed(
        self, p: _Problem, xr: np.ndarray, Cx: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, int]:
        """The relaxed answer of this step made exact, if ProxSuite gave it (see polish).

        Returns:
            The answer, C times it, and ProxSuite's iterations spent here.
        """
        if not p.relaxed_unpolished:
            return xr, Cx, 0
        p.relaxed_unpolished = False
        x, Cx, exact = p.polish(p.guesses_relaxed, xr, p.Hr, p.gr, None, None)
        if exact:
            return x, Cx, 0
        # Solved again from cold: a warm start can stop short of the optimum.
        p.relaxed.qp = None
        xc, iters, _ = p.relaxed.solve(p.Hr, p.gr, None, None, p.C, p.l, p.ub, True, True)
        if xc is not None:
            x, Cx, _ = p.polish(p.guesses_relaxed, xc, p.Hr, p.gr, None, None)
        return x, Cx, iters

    def _least_squares(
        self, p: _Problem, Bt: np.ndarray, u_hat: np.ndarray
    ) -> tuple[np.ndarray | None, int]:
        """The least-squares problem: min ½|B̂u − û|² + ½ε|u|² inside the limits (ε = 1e-8).

        At its optimum u*, every admissible u has yᵀB̂(u − u*) ≤ ε u*ᵀ(u − u*) with
        y = û − B̂u*, so yᵀB̂u ≤ yᵀû − |y|² + ε u*ᵀ(u − u*): y certifies an unreachable û
        once |y|² exceeds the ε term, i.e. for a demand out of reach by more than about
        √ε |u| (3 cN at 300 N). :meth:`_Problem.certifies_infeasible` decides, exactly.

        Returns:
            The (possibly unfinished) iterate, or None, and the iterations used.
        """
        np.matmul(Bt, Bt.T, out=p.Hl)
        p.Hl.flat[:: p.m + 1] += _LS_REGULARIZATION
        np.matmul(Bt, u_hat, out=p.gl)
        p.gl *= -1.0
        x, iters, _ = p.least_squares.solve(
            p.Hl, p.gl, None, None, p.C, p.l, p.ub, p.new_C_least_squares, p.new_C_least_squares
        )
        p.new_C_least_squares = False
        return x, iters

    def _fallback(self, p: _Problem, Bt: np.ndarray, u_hat: np.ndarray) -> np.ndarray:
        """The (damped) pseudoinverse clipped into the cones and limits."""
        u, _, _ = weighted_pinv(Bt, p.w_inv, u_hat, self.rcond, 1e-3, p.BtW)
        for i in range(p.k):
            n = p.normals[i]
            f = self.cone.project(u[3 * i : 3 * i + 3], n)
            fn = float(f @ n)
            if fn < self.f_min:
                f = f + (self.f_min - fn) * n
            elif fn > self.f_max:
                f = f * (self.f_max / fn)
            u[3 * i : 3 * i + 3] = f
        np.clip(u[3 * p.k :], -self.tau_max, self.tau_max, out=u[3 * p.k :])
        return u

    def parameters(self) -> dict[str, object]:
        """The allocator's parameters, JSON-serializable."""
        out = super().parameters()
        out.update(
            mu=self.mu,
            f_min=self.f_min,
            f_max=self.f_max,
            tau_max=self.tau_max.tolist(),
            cone=self.cone.kind.value,
            n_facets=self.cone.n_facets,
            eps_abs=self.eps_abs,
            max_iter=self.max_iter,
            max_iter_in=self.max_iter_in,
            slack_weight=self.slack_weight,
            shortcut=self.shortcut,
        )
        return out
