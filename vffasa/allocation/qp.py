"""The constrained allocation of eq. (31) as a quadratic program, solved exactly every step.

    min_u ½ uᵀ W_n u   s.t.  B̂ u = û,                    (eq. 29–30)
                             A_cone,i f_i ≤ 0            (friction pyramid about normal n_i)
                             f_min ≤ n_iᵀ f_i ≤ f_max     (unilateral, bounded normal force)
                             |τ_j| ≤ τ_max                (torso torques)

The paper states this problem (eq. 31) but solves only its equality-constrained part (eq. 32–38);
this allocator enforces the inequalities too.

Solution strategy per step, every branch bounded in time:

1. The weighted pseudoinverse (eq. 37) is the optimum of the equality-constrained problem. When it
   satisfies every inequality it is also the optimum of eq. (31) (the KKT conditions hold with zero
   inequality multipliers), so it is returned exactly (``shortcut``).
2. Otherwise the hard problem (eq. 31) is solved by DAQP, a dual active-set solver
   (:mod:`vffasa.allocation.dual_active_set`), warm-started from the last step's active set:
   its answer is the KKT point of its active set, every limit met, or a proof that no input
   meets B̂ u = û inside the limits (status SOLVED, or on to 3).
3. An infeasible demand (a push beyond friction, a demand needing a pulling foot, too few feet)
   gets the relaxed problem: a slack s enters the equality, B̂ u − s = û, with cost ½ ρ sᵀ s
   (ρ ≫ W_n), and is eliminated (cost ½ uᵀWu + ½ ρ |B̂ u − û|², inequalities only, so the
   problem is always feasible). DAQP solves it too, from the last relaxed active set. (A guess
   of the set from the cost's gradient, for demands far out of reach, cost more Python time than
   the DAQP iterations it saved: p99 9-13 µs higher on the paper runs, so it is gone.) The
   result is the input inside every limit whose B̂ u comes closest to û in the least-squares
   sense, status RELAXED, with the residual B̂ u − û. A feasible problem never gets the slack.
4. ProxSuite (dense backend, one workspace per stance set and problem, updated in place and
   warm-started) solves a problem only when DAQP cannot finish (its iteration cap
   ``dual_max_iter``, cycling, or an answer that fails the acceptance test); every answer it
   returns is made exact on its own active set (:meth:`polish
   <vffasa.allocation.qp_problem.StanceProblem.polish>`: ProxSuite stops on its primal and dual
   residuals and does not test complementarity, so a warm-started solve can stop short of the
   optimum — measured once, 0.17 N off on a DC-PD run — and is solved again from cold when no
   active set passes). ProxSuite's infeasibility test misfires near the boundary (with the dual
   method off, warm-started solves called demands of the fault-leg run infeasible that HiGHS
   finds feasible): when the relaxed answer's unmet demand does not prove its verdict, the hard
   problem is tried on the relaxed answer's active set (``_second_look``). If ProxSuite fails on
   both problems, the pseudoinverse clipped into the limits is returned, status FALLBACK.

Infeasible demands come in runs. Right after a relaxed step the last unmet demand is tried as a
Farkas certificate (``certifies_infeasible``: the limits' support function in that direction is
below the demand) before anything else: a demand it proves out of reach skips the closed form and
the hard problem. (Solving the relaxed problem first in an infeasible run, to use its own unmet
demand as the certificate, paid when the hard problem cost a ProxSuite solve; with DAQP it raised
the p99 by 10-15 µs, so the hard problem goes first.)

Paper run (VF-FASA + QP, low noise, seed 0, the paper's model ``crocodile``; 2000 steps): the
closed form ends 1,619 steps and DAQP the other 381: it solves 24 hard problems, proves 18
demands infeasible (the other 339 infeasible ones are proven so by the certificate first) and
solves the 357 relaxed problems. ProxSuite runs on none of them, nor on the DC-PD, MF-PD,
VF-MPC, fault-leg and crawl runs. On the paper run's logged inputs
(``benchmarks/qp_tail_paths.py --compare-proxsuite``: thread CPU, best of 5 passes, one run on a
shared 2-core Xeon) the allocation takes 20 µs mean, 78 µs p99 and 198 µs at most; with
ProxSuite in DAQP's place 47, 406 and 1130 µs.

ProxSuite's own closest-feasible mode (``primal_infeasibility_solving``) is not used for step 3:
on the 357 infeasible steps of the paper run it returned status PRIMAL_INFEASIBLE on 354, and on
356 its answer leaves a cone or a limit, by up to 445 N, because it shifts every constraint at
once — the friction cones with the equality — where this path keeps the limits hard and relaxes
only B̂ u = û (``benchmarks/relaxed_vs_proxsuite.py``).

ProxSuite is loaded through :mod:`vffasa._proxsuite` (its SSE build), whose answers are a
deterministic function of the problem, so seeded runs are bit-reproducible.

Inputs are checked before any solver sees them (ProxSuite does not check NaN or bound order),
iterations are capped, and a ProxSuite workspace restarts cold after any non-solved status.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence

import numpy as np

from vffasa.allocation.active_set import active_set, kkt_point
from vffasa.allocation.base import Allocation, AllocationStatus, Allocator, Weights
from vffasa.allocation.dual_active_set import DualOutcome
from vffasa.allocation.friction import ConeKind, FrictionCone
from vffasa.allocation.pinv import (
    check_demand,
    finish,
    weighted_pinv,
)
from vffasa.allocation.qp_problem import StanceProblem, remember
from vffasa.errors import AllocationError, SingularMappingError
from vffasa.robot import Dynamics, Robot

__all__ = ["QPAllocator"]


def _solved(
    p: StanceProblem,
    dynamics: Dynamics,
    x: np.ndarray,
    Cx: np.ndarray,
    Bt: np.ndarray,
    u_hat: np.ndarray,
    t0: float,
    iterations: int,
    tol: float,
) -> Allocation:
    """The SOLVED allocation of the hard problem's optimum ``x`` (C x = ``Cx``)."""
    p.y_prev = None  # no unmet demand to try as the next step's certificate
    return finish(
        dynamics, x, Bt, u_hat, AllocationStatus.SOLVED, t0, iterations, p.active(Cx, tol)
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
            module docstring). False hands every problem to the solvers.
        rcond: Rank threshold of the closed form (see :class:`WeightedPseudoInverse`).
        dual_max_iter: DAQP's iteration cap on one problem, beyond which ProxSuite takes over (0:
            DAQP off, ProxSuite solves every problem the closed form does not).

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
        dual_max_iter: int = 60,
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
        if int(dual_max_iter) < 0:
            raise AllocationError(f"dual_max_iter = {dual_max_iter}: expected >= 0")
        if not (math.isfinite(slack_weight) and slack_weight > 0.0):
            raise AllocationError(f"slack_weight = {slack_weight}; expected finite and > 0")
        self.cone = FrictionCone(float(mu), cone, int(n_facets))  # type: ignore[arg-type]
        self.mu = float(mu)
        self.f_min, self.f_max, self.tau_max = f_min, f_max, tau
        self.eps_abs = float(eps_abs)
        self.max_iter, self.max_iter_in = int(max_iter), int(max_iter_in)
        self.dual_max_iter = int(dual_max_iter)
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
        # demand out of reach, neither the closed form nor the hard problem can meet every
        # limit, and both are skipped.
        y_prev = p.y_prev
        certified = (
            p.last_relaxed and y_prev is not None and p.certifies_infeasible(Bt, u_hat, y_prev)
        )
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
        iterations = 0
        status = "infeasible (certificate)"
        if not certified:
            x, Cx, it, status = self._hard(p, Bt, u_hat)
            iterations += it
            if x is not None and Cx is not None:
                return _solved(p, dynamics, x, Cx, Bt, u_hat, t0, iterations, tol)
        # Relaxed problem: closest feasible input.
        xr, Cur, it, status_r = self._relaxed(p, Bt, u_hat)
        iterations += it
        if xr is not None and Cur is not None and status.startswith("ProxSuite"):
            x = self._second_look(p, Bt, u_hat, xr, Cur)
            if x is not None:
                return _solved(p, dynamics, x, p.C.dot(x), Bt, u_hat, t0, iterations, tol)
        if xr is not None and Cur is not None:
            res = Bt.T.dot(xr) - u_hat
            p.y_prev = -res  # the unmet demand: next step's infeasibility test direction
            p.last_relaxed = True
            return finish(
                dynamics,
                xr,
                Bt,
                u_hat,
                AllocationStatus.RELAXED,
                t0,
                iterations,
                p.active(Cur, tol),
                message=(
                    f"B̂u = û is infeasible inside the limits ({status}); closest feasible "
                    f"input, |B̂u − û| = {math.sqrt(float(res.dot(res))):.4g}"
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
            iterations,
            p.active(p.C.dot(u), tol),
            message=(
                f"no solver finished the hard ({status}) or relaxed ({status_r}) problem; "
                "pseudoinverse clipped into the limits"
            ),
        )

    def _hard(
        self, p: StanceProblem, Bt: np.ndarray, u_hat: np.ndarray
    ) -> tuple[np.ndarray | None, np.ndarray | None, int, str]:
        """Eq. (31): min ½uᵀWu subject to B̂u = û inside the limits.

        The dual active-set method from the hard problem's latest active set; ProxSuite,
        warm-started, only when it cannot finish (its answer then made exact by :meth:`polish
        <vffasa.allocation.qp_problem.StanceProblem.polish>`, or solved again from cold).

        Returns:
            The optimum u and C u (None when infeasible or unsolved), the iterations, and the
            verdict when there is no optimum.
        """
        if self.dual_max_iter:
            p.dual.set_hard(p.w, Bt, u_hat)
            res = p.dual.solve(p.guesses_hard[0] if p.guesses_hard else None, self.dual_max_iter)
            if res.outcome is DualOutcome.OPTIMAL and res.active is not None:
                remember(p.guesses_hard, res.active)
                return res.u, res.Cu, res.iterations, ""
            if res.outcome is DualOutcome.INFEASIBLE:
                return None, None, res.iterations, "infeasible (dual active set)"
        B = Bt.T
        x, iters, status = p.hard.solve(p.H, None, B, u_hat, p.C, p.l, p.ub, p.new_H, p.new_C_hard)
        p.new_H = p.new_C_hard = False
        if x is None:
            return None, None, iters, f"ProxSuite: {status}"
        x, Cx, exact = p.polish(p.guesses_hard, x, p.H, None, B, u_hat)
        if not exact:  # solved again from cold: a warm start can stop short
            p.hard.qp = None
            xc, it, _ = p.hard.solve(p.H, None, B, u_hat, p.C, p.l, p.ub, True, True)
            iters += it
            if xc is not None:
                x, Cx, _ = p.polish(p.guesses_hard, xc, p.H, None, B, u_hat)
        return x, Cx, iters, ""

    def _second_look(
        self, p: StanceProblem, Bt: np.ndarray, u_hat: np.ndarray, xr: np.ndarray, Cur: np.ndarray
    ) -> np.ndarray | None:
        """The hard problem on the relaxed answer's active set, after an unproven ProxSuite verdict.

        Called when ProxSuite called the hard problem infeasible. Its infeasibility test misfires
        near the boundary (on the fault-leg run, with DAQP off, warm-started solves
        called infeasible demands that HiGHS finds feasible); a demand just inside the limits
        shares the relaxed optimum's active set.

        Returns:
            The optimum, proven by its KKT conditions, or None.
        """
        if p.certifies_infeasible(Bt, u_hat, u_hat - Bt.T.dot(xr)):
            return None
        guess = active_set(Cur, p.l, p.ub, self.active_tol)
        point = kkt_point(p.H, None, Bt.T, u_hat, p.C, p.l, p.ub, guess, p.kkt)
        if point is None or not point.optimal:
            return None
        remember(p.guesses_hard, guess)
        return point.u

    def _relaxed(
        self, p: StanceProblem, Bt: np.ndarray, u_hat: np.ndarray
    ) -> tuple[np.ndarray | None, np.ndarray | None, int, str]:
        """The relaxed problem: H_r = W + ρ B̂ᵀB̂, g_r = −ρ B̂ᵀû, inequalities only.

        DAQP from the latest relaxed active set; ProxSuite, warm-started from the latest exact
        answer, only when DAQP cannot finish (the problem is always feasible; when ProxSuite
        still reports a failure, one cold retry follows).

        Returns:
            The answer u (or None), C u, the iterations and the solver's status text on a
            failure.
        """
        rho = self.slack_weight
        Hr, gr, C, lo, hi = p.Hr, p.gr, p.C, p.l, p.ub
        np.matmul(Bt, Bt.T, out=Hr)
        Hr *= rho
        Hr.flat[:: p.m + 1] += p.w
        np.matmul(Bt, u_hat, out=gr)
        gr *= -rho
        if self.dual_max_iter:
            p.dual.set_relaxed(Hr, gr)
            start = p.guesses_relaxed[0] if p.guesses_relaxed else None
            res = p.dual.solve(start, self.dual_max_iter)
            if res.outcome is DualOutcome.OPTIMAL and res.active is not None:
                assert res.u is not None and res.z is not None
                remember(p.guesses_relaxed, res.active)
                p.relaxed_start = (res.u, res.z)
                return res.u, res.Cu, res.iterations, ""
        start_xz, p.relaxed_start = p.relaxed_start, None
        xr, iters, status = p.relaxed.solve(
            Hr, gr, None, None, C, lo, hi, p.new_H_relaxed, p.new_C_relaxed, start_xz
        )
        p.new_C_relaxed = p.new_H_relaxed = False
        if xr is None:  # the workspace was dropped: this solve starts cold
            xr, it, status = p.relaxed.solve(Hr, gr, None, None, C, lo, hi, True, True)
            iters += it
        if xr is None:
            return None, None, iters, status
        x, Cx, exact = p.polish(p.guesses_relaxed, xr, Hr, gr, None, None)
        if not exact:  # solved again from cold: a warm start can stop short of the optimum
            p.relaxed.qp = None
            xc, it, _ = p.relaxed.solve(Hr, gr, None, None, C, lo, hi, True, True)
            iters += it
            if xc is not None:
                x, Cx, _ = p.polish(p.guesses_relaxed, xc, Hr, gr, None, None)
        return x, Cx, iters, ""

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
            dual_max_iter=self.dual_max_iter,
        )
        return out
