"""The QP allocator's per-stance problem: its constraint rows, certificates and solver workspaces.

:class:`vffasa.allocation.QPAllocator` (eq. 31) keeps one :class:`StanceProblem` per stance set:
the friction-cone and limit rows of its feet, the Farkas certificate of an unreachable demand,
the last active set of each problem (where the next step's DAQP solve starts,
:mod:`vffasa.allocation.dual_active_set`), and one
:class:`ProxSuiteWorkspace` per problem it may hand to ProxSuite (hard, relaxed), updated in place
and warm-started. The solution strategy is in :mod:`vffasa.allocation.qp`.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from vffasa._proxsuite import proxsuite
from vffasa.allocation.active_set import ActiveSet, KKTTemplates, active_set, kkt_point
from vffasa.allocation.base import Weights
from vffasa.allocation.dual_active_set import DualProblem
from vffasa.allocation.friction import check_normal
from vffasa.allocation.mapping import MappingWorkspace
from vffasa.errors import AllocationError

if TYPE_CHECKING:
    from vffasa.allocation.qp import QPAllocator

__all__ = ["ProxSuiteWorkspace", "StanceProblem", "remember"]

_P = proxsuite.proxqp
_D = _P.dense
_SOLVED = _P.QPSolverOutput.PROXQP_SOLVED
_WARM = _P.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
_COLD = _P.InitialGuess.NO_INITIAL_GUESS
_WARM_GIVEN = _P.InitialGuess.WARM_START
#: Stand-in for an infinite lower bound (ProxSuite is given finite numbers only).
_NEG_INF = -1e20
_UP = np.array([0.0, 0.0, 1.0])
#: Bound on the cache of active-constraint names per stance (one entry per distinct active set).
_NAMES_CACHE = 512
#: Second, wider distance to a bound [N, N m] at which polish counts a row of ProxSuite's
#: answer as active.
_POLISH_WIDE = 1e-4


class ProxSuiteWorkspace:
    """One ProxSuite dense workspace, created on first use, then updated and warm-started."""

    def __init__(
        self,
        n: int,
        n_eq: int,
        n_in: int,
        owner: QPAllocator,
        diagonal: bool,
    ) -> None:
        self.n, self.n_eq, self.n_in = n, n_eq, n_in
        self.owner = owner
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
            s.max_iter = self.owner.max_iter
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
        if status == _SOLVED:
            x = np.array(res.x)
            if math.isfinite(float(x @ x)):
                return x, info.iter, ""
        self.qp = None  # cold restart: a fresh workspace at the next solve
        return None, int(info.iter), str(status).rsplit(".", 1)[-1]


def remember(guesses: list[ActiveSet], guess: ActiveSet) -> None:
    """Make ``guess`` the latest active set in ``guesses`` (in place; one kept)."""
    guesses[:] = [guess]


class StanceProblem:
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
        # The dual active-set method on this stance's rows (vffasa.allocation.dual_active_set).
        self.dual = DualProblem(self.C, self.l, self.ub)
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
        # The last solutions' active sets: where the next step's dual active-set method starts.
        self.guesses_hard: list[ActiveSet] = []
        self.guesses_relaxed: list[ActiveSet] = []
        self._names: dict[bytes, tuple[str, ...]] = {}
        # The latest exact relaxed answer and its multipliers: a ProxSuite solve of the relaxed
        # problem (when DAQP cannot finish) starts from it.
        self.relaxed_start: tuple[np.ndarray, np.ndarray] | None = None
        self.hard = ProxSuiteWorkspace(m, nv, n_in, owner, diagonal=True)
        self.relaxed = ProxSuiteWorkspace(m, 0, n_in, owner, diagonal=False)
        self.new_C_hard = self.new_C_relaxed = True

    def set_normals(self, normals: np.ndarray | None) -> None:
        """Build the cone rows about the stance feet's unit normals (k, 3) (None: +z).

        Raises:
            AllocationError: Normals of the wrong shape, or not unit vectors.
        """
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
        self.new_C_hard = self.new_C_relaxed = True
        self.kkt.clear()  # the guesses' KKT blocks hold rows of the old C
        self.dual.set_rows()
        # Vertices of each foot's admissible set are f_min r_j and f_max r_j for the pyramid's
        # edge rays r_j scaled to n·r_j = 1 (block-diagonal rows, one block per foot).
        cone = self.owner.cone
        self.edges = np.zeros((self.k * nf, 3 * self.k))
        for i in range(self.k):
            e = cone.edges(n[i])
            self.edges[i * nf : (i + 1) * nf, 3 * i : 3 * i + 3] = e / (e @ n[i])[:, None]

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
        """Take the weights W_n (m,) of this stance; ``key`` is the immutable weights they are."""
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
        latest active set.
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
