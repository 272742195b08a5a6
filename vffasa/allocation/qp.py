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
(:meth:`StanceProblem.vertex_guess`). The hard problem tries its latest set and, near the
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

import numpy as np

from vffasa.allocation.active_set import KKTPoint, active_set
from vffasa.allocation.base import Allocation, AllocationStatus, Allocator, Weights
from vffasa.allocation.friction import ConeKind, FrictionCone
from vffasa.allocation.pinv import (
    check_demand,
    finish,
    weighted_pinv,
)
from vffasa.allocation.qp_problem import EXCHANGES, StanceProblem, remember
from vffasa.errors import AllocationError, SingularMappingError
from vffasa.robot import Dynamics, Robot

__all__ = ["QPAllocator"]

#: ε of the least-squares certificate problem (QPAllocator._least_squares).
_LS_REGULARIZATION = 1e-8


def _hot_solved(
    p: StanceProblem,
    dynamics: Dynamics,
    hot: KKTPoint,
    Bt: np.ndarray,
    u_hat: np.ndarray,
    t0: float,
    iterations: int,
    tol: float,
) -> Allocation:
    """The SOLVED allocation of a hard-problem hot start proven optimal (its KKT point)."""
    p.y_prev = None
    return finish(
        dynamics, hot.u, Bt, u_hat, AllocationStatus.SOLVED, t0, iterations, p.active(hot.Cu, tol)
    )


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
        self._problems: dict[tuple[str, ...], StanceProblem] = {}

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
        p = StanceProblem(self, tuple(stance), nv)
        p.set_normals(normals)
        return p.C.copy(), p.l.copy(), p.ub.copy()

    def _problem(self, stance: tuple[str, ...], nv: int) -> StanceProblem:
        p = self._problems.get(stance)
        if p is None:
            p = self._problems[stance] = StanceProblem(self, stance, nv)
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
                return _hot_solved(p, dynamics, hot, Bt, u_hat, t0, iters_r, tol)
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
                    return _hot_solved(p, dynamics, hot, Bt, u_hat, t0, iters_r, tol)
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
        self, p: StanceProblem, B: np.ndarray, u_hat: np.ndarray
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
        self, p: StanceProblem, Bt: np.ndarray, u_hat: np.ndarray
    ) -> tuple[np.ndarray | None, np.ndarray | None, int, str]:
        """The relaxed problem: H_r = W + ρ B̂ᵀB̂, g_r = −ρ B̂ᵀû, inequalities only.

        Hot starts first (the last :data:`HISTORY` distinct active sets, then up to
        :data:`EXCHANGES` exchanges from the latest; each answer proven by its KKT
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
            exchanges = 0 if p.relaxed_by_solver else EXCHANGES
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
        self, p: StanceProblem, xr: np.ndarray, Cx: np.ndarray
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
        self, p: StanceProblem, Bt: np.ndarray, u_hat: np.ndarray
    ) -> tuple[np.ndarray | None, int]:
        """The least-squares problem: min ½|B̂u − û|² + ½ε|u|² inside the limits (ε = 1e-8).

        At its optimum u*, every admissible u has yᵀB̂(u − u*) ≤ ε u*ᵀ(u − u*) with
        y = û − B̂u*, so yᵀB̂u ≤ yᵀû − |y|² + ε u*ᵀ(u − u*): y certifies an unreachable û
        once |y|² exceeds the ε term, i.e. for a demand out of reach by more than about
        √ε |u| (3 cN at 300 N). :meth:`StanceProblem.certifies_infeasible` decides, exactly.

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

    def _fallback(self, p: StanceProblem, Bt: np.ndarray, u_hat: np.ndarray) -> np.ndarray:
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
