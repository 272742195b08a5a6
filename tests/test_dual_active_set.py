"""The allocation's dual active-set solves (DAQP) against solvers that share no code with it.

Random strictly convex QPs of the allocation's two forms — the relaxed one (a dense positive
definite H, inequalities only) and the hard one (diagonal W, equality rows B u = û) — are solved
through :class:`vffasa.allocation.dual_active_set.DualProblem` (its warm starts, its reading of
DAQP's multipliers and exit flags, its acceptance test) and by Clarabel (interior point, through
qpsolvers); each hard instance's feasibility is decided by HiGHS (an LP).
"""

from __future__ import annotations

import numpy as np
import pytest
import qpsolvers
import scipy.sparse
from scipy.optimize import linprog

from vffasa.allocation.active_set import ActiveSet
from vffasa.allocation.dual_active_set import DualOutcome, DualProblem

N, N_IN, N_EQ = 10, 18, 4


def _rows(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    C = rng.standard_normal((N_IN, N))
    lower = np.where(rng.random(N_IN) < 0.5, -1e20, -rng.random(N_IN))
    upper = rng.random(N_IN)
    return C, lower, upper


def _stacked(C, lower, upper):
    fin = np.flatnonzero(lower > -1e19)
    return np.vstack([C, -C[fin]]), np.concatenate([upper, -lower[fin]]), fin


def _clarabel(H, g, E, e, C, lower, upper) -> tuple[np.ndarray, ActiveSet]:
    """Clarabel's optimum and its active set, read from its multipliers."""
    G, h, fin = _stacked(C, lower, upper)
    sp = scipy.sparse.csc_matrix
    problem = qpsolvers.Problem(sp(H), g, sp(G), h, None if E is None else sp(E), e)
    sol = qpsolvers.solve_problem(problem, solver="clarabel")
    assert sol.found
    z = np.asarray(sol.z)
    z_lo = np.zeros(N_IN)
    z_lo[fin] = z[N_IN:]
    up = z[:N_IN] > 1e-6
    rows = np.flatnonzero(up | (z_lo > 1e-6))
    return np.asarray(sol.x), ActiveSet(rows, up[rows])


def _feasible_by_highs(E, e, C, lower, upper) -> bool:
    G, h, _ = _stacked(C, lower, upper)
    res = linprog(
        np.zeros(N), A_ub=G, b_ub=h, A_eq=E, b_eq=e, bounds=[(None, None)] * N, method="highs"
    )
    assert res.status in (0, 2)
    return bool(res.status == 0)


def _relaxed(seed: int):
    rng = np.random.default_rng(seed)
    L = rng.standard_normal((N, N))
    H = L @ L.T + 0.5 * np.eye(N)
    g = 3.0 * rng.standard_normal(N)
    return (H, g, *_rows(rng))


def _hard(seed: int, scale: float):
    rng = np.random.default_rng(1000 + seed)
    w = rng.uniform(0.5, 100.0, N)
    B = rng.standard_normal((N_EQ, N))
    u_hat = scale * rng.standard_normal(N_EQ)
    return (w, B, u_hat, *_rows(rng))


def _inside(u, C, lower, upper, tol=1e-9):
    Cu = C @ u
    assert (Cu <= upper + tol).all() and (Cu >= lower - tol).all()


@pytest.mark.parametrize("seed", range(20))
def test_relaxed_problems_match_clarabel_from_cold_and_from_any_start(seed: int) -> None:
    H, g, C, lower, upper = _relaxed(seed)
    x_ref, true_set = _clarabel(H, g, None, None, C, lower, upper)
    dual = DualProblem(C, lower, upper)
    dual.set_relaxed(H, g)
    rng = np.random.default_rng(seed)
    rows = np.sort(rng.choice(N_IN, size=6, replace=False))
    wrong = ActiveSet(rows, rng.random(6) < 0.5)
    for start in (None, true_set, wrong):
        res = dual.solve(start)
        assert res.outcome is DualOutcome.OPTIMAL
        assert res.u is not None and res.active is not None and res.z is not None
        np.testing.assert_allclose(res.u, x_ref, atol=1e-6)
        _inside(res.u, C, lower, upper)
        assert res.active.same_as(true_set)
        # Stationarity with the returned multipliers: H u + g + Cᵀ z = 0.
        np.testing.assert_allclose(H @ res.u + g + C.T @ res.z, 0.0, atol=1e-8)
    assert dual.solve(true_set).iterations <= 1  # at once (DAQP counts the step that checks it)


@pytest.mark.parametrize("seed", range(30))
def test_hard_problems_agree_with_highs_on_feasibility_and_clarabel_on_the_optimum(
    seed: int,
) -> None:
    w, B, u_hat, C, lower, upper = _hard(seed, scale=0.3 + 0.2 * (seed % 10))
    dual = DualProblem(C, lower, upper)
    dual.set_hard(w, B.T, u_hat)
    res = dual.solve()
    feasible = _feasible_by_highs(B, u_hat, C, lower, upper)
    assert (res.outcome is DualOutcome.OPTIMAL) == feasible
    if not feasible:
        assert res.outcome is DualOutcome.INFEASIBLE
        return
    x_ref, true_set = _clarabel(np.diag(w), np.zeros(N), B, u_hat, C, lower, upper)
    assert res.u is not None and res.active is not None and res.z is not None
    np.testing.assert_allclose(res.u, x_ref, atol=1e-6)
    np.testing.assert_allclose(B @ res.u, u_hat, atol=1e-9)
    _inside(res.u, C, lower, upper)
    # Stationarity up to the equality multipliers: W u + Cᵀ z lies in the row space of B.
    r = w * res.u + C.T @ res.z
    nu, *_ = np.linalg.lstsq(B.T, r, rcond=None)
    np.testing.assert_allclose(B.T @ nu, r, atol=1e-7)
    warm = dual.solve(true_set)
    assert warm.outcome is DualOutcome.OPTIMAL and warm.iterations <= 1


def test_both_feasibility_verdicts_occur_in_the_hard_sample() -> None:
    verdicts = set()
    for seed in range(30):
        _, B, u_hat, C, lower, upper = _hard(seed, scale=0.3 + 0.2 * (seed % 10))
        verdicts.add(_feasible_by_highs(B, u_hat, C, lower, upper))
    assert verdicts == {True, False}


def test_iteration_cap_ends_unfinished_and_a_repeated_row_does_not_break_it() -> None:
    H, g, C, lower, upper = _relaxed(3)
    dual = DualProblem(C, lower, upper)
    dual.set_relaxed(H, g)
    full = dual.solve()
    assert full.outcome is DualOutcome.OPTIMAL and full.iterations >= 2
    capped = dual.solve(max_iter=1)
    assert capped.outcome is DualOutcome.UNFINISHED and capped.u is None
    # Every row twice: the second copy is a combination of the first (degenerate), same optimum.
    C2, lo2, up2 = np.vstack([C, C]), np.concatenate([lower, lower]), np.concatenate([upper, upper])
    twice = DualProblem(C2, lo2, up2)
    twice.set_relaxed(H, g)
    res = twice.solve()
    assert res.outcome is DualOutcome.OPTIMAL and res.u is not None
    np.testing.assert_allclose(res.u, full.u, atol=1e-8)


def test_inconsistent_equalities_and_an_indefinite_hessian_never_end_optimal() -> None:
    w, B, u_hat, C, lower, upper = _hard(0, 0.3)
    dual = DualProblem(C, lower, upper)
    B_bad = np.vstack([B[:-1], B[0]])  # B's first row twice, with a different right-hand side
    dual.set_hard(w, B_bad.T, u_hat)
    assert dual.solve().outcome is not DualOutcome.OPTIMAL
    H, g, *_ = _relaxed(0)
    dual.set_relaxed(H - 100.0 * np.eye(N), g)
    assert dual.solve().outcome is DualOutcome.UNFINISHED


def test_rows_changed_in_place_are_taken_by_set_rows() -> None:
    H, g, C, lower, upper = _relaxed(5)
    dual = DualProblem(C, lower, upper)
    C[:] = np.random.default_rng(9).standard_normal(C.shape)  # the owner rebuilds its rows
    upper[:] = 0.2
    dual.set_rows()
    dual.set_relaxed(H, g)
    res = dual.solve()
    x_ref, _ = _clarabel(H, g, None, None, C, lower, upper)
    assert res.u is not None
    np.testing.assert_allclose(res.u, x_ref, atol=1e-6)
