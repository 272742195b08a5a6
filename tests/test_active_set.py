"""The KKT test of a guessed active set against an independent QP solver (Clarabel)."""

from __future__ import annotations

import numpy as np
import pytest
import qpsolvers
import scipy.sparse

from vffasa.allocation.active_set import (
    ActiveSet,
    KKTTemplates,
    active_set,
    kkt_point,
    solve_with_active_set,
)


def _problem(seed: int, n_eq: int) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    n, n_in = 8, 14
    L = rng.standard_normal((n, n))
    H = L @ L.T + 0.5 * np.eye(n)
    g = 3.0 * rng.standard_normal(n)
    C = rng.standard_normal((n_in, n))
    lower = np.where(rng.random(n_in) < 0.5, -1e20, -rng.random(n_in))
    upper = rng.random(n_in)
    E = rng.standard_normal((n_eq, n)) if n_eq else None
    e = 0.1 * rng.standard_normal(n_eq) if n_eq else None
    return H, g, E, e, C, lower, upper


def _clarabel(H, g, E, e, C, lower, upper) -> tuple[np.ndarray, ActiveSet]:
    """Clarabel's optimum and its active set, read from its multipliers (not from slacks)."""
    fin = np.flatnonzero(lower > -1e19)
    G = np.vstack([C, -C[fin]])
    h = np.concatenate([upper, -lower[fin]])
    sp = scipy.sparse.csc_matrix
    problem = qpsolvers.Problem(sp(H), g, sp(G), h, None if E is None else sp(E), e)
    sol = qpsolvers.solve_problem(problem, solver="clarabel")
    assert sol.found
    z = np.asarray(sol.z)
    z_up, z_lo = z[: C.shape[0]], np.zeros(C.shape[0])
    z_lo[fin] = z[C.shape[0] :]
    up = z_up > 1e-6
    rows = np.flatnonzero(up | (z_lo > 1e-6))
    return np.asarray(sol.x), ActiveSet(rows, up[rows])


@pytest.mark.parametrize("n_eq", [0, 3])
@pytest.mark.parametrize("seed", range(12))
def test_true_active_set_gives_the_optimum(seed: int, n_eq: int) -> None:
    H, g, E, e, C, lower, upper = _problem(seed, n_eq)
    x_ref, guess = _clarabel(H, g, E, e, C, lower, upper)
    u = solve_with_active_set(H, g, E, e, C, lower, upper, guess)
    assert u is not None
    np.testing.assert_allclose(u, x_ref, atol=1e-6)
    assert (C @ u <= upper + 1e-9).all() and (C @ u >= lower - 1e-9).all()
    # active_set() reads the same rows back from the answer's constraint values.
    back = active_set(C @ u, lower, upper, 1e-9)
    assert set(guess.rows.tolist()) <= set(back.rows.tolist())
    if E is not None:
        np.testing.assert_allclose(E @ u, e, atol=1e-9)


@pytest.mark.parametrize("seed", range(12))
def test_wrong_guesses_are_rejected(seed: int) -> None:
    H, g, E, e, C, lower, upper = _problem(seed, 0)
    _, true = _clarabel(H, g, E, e, C, lower, upper)
    inactive = np.setdiff1d(np.arange(C.shape[0]), true.rows)
    # A row strictly inside its bounds at the optimum, forced to a bound: never accepted (the
    # optimum is unique, so an accepted answer would have to be it, where that row is inside).
    for r in inactive:
        for at_upper in (True, False):
            if not at_upper and lower[r] < -1e19:
                continue
            rows = np.append(true.rows, r)
            ups = np.append(true.upper, at_upper)
            order = np.argsort(rows)
            guess = ActiveSet(rows[order], ups[order])
            assert solve_with_active_set(H, g, None, None, C, lower, upper, guess) is None
    # Dropping an active row whose multiplier is not zero lets the answer leave that bound.
    for i in range(true.size):
        keep = np.arange(true.size) != i
        guess = ActiveSet(true.rows[keep], true.upper[keep])
        # Its multiplier is not zero (Clarabel's z > 1e-6 chose it), so without it the KKT
        # point leaves that row's bound: never accepted.
        assert solve_with_active_set(H, g, None, None, C, lower, upper, guess) is None


def test_singular_kkt_system_is_rejected() -> None:
    H, g, _, _, C, lower, upper = _problem(0, 0)
    C = np.vstack([C, C[:1]])  # a repeated row: held at a bound twice, the KKT matrix is singular
    lower, upper = np.append(lower, lower[0]), np.append(upper, upper[0])
    guess = ActiveSet(np.array([0, C.shape[0] - 1]), np.array([True, True]))
    assert solve_with_active_set(H, g, None, None, C, lower, upper, guess) is None


def test_kkt_templates_give_the_same_bits_and_follow_clear() -> None:
    H, g, E, e, C, lower, upper = _problem(5, 3)
    _, guess = _clarabel(H, g, E, e, C, lower, upper)
    templates = KKTTemplates()
    rng = np.random.default_rng(0)
    for _ in range(3):  # the state changes H, g, E, e: the templates hold only C's blocks
        H2 = H + 0.1 * np.diag(rng.random(H.shape[0]))
        g2 = g + 0.1 * rng.standard_normal(g.shape)
        a = kkt_point(H2, g2, E, e, C, lower, upper, guess)
        b = kkt_point(H2, g2, E, e, C, lower, upper, guess, templates)
        assert a is not None and b is not None
        assert a.optimal == b.optimal
        np.testing.assert_array_equal(a.u, b.u)
    # C changed in place (new contact normals): stale blocks until clear().
    C[guess.rows[0]] += 0.5
    fresh = kkt_point(H, g, E, e, C, lower, upper, guess)
    stale = kkt_point(H, g, E, e, C, lower, upper, guess, templates)
    assert fresh is not None and stale is not None
    assert np.abs(fresh.u - stale.u).max() > 1e-3
    templates.clear()
    again = kkt_point(H, g, E, e, C, lower, upper, guess, templates)
    assert again is not None
    np.testing.assert_array_equal(again.u, fresh.u)


def test_active_sets_compare_by_rows_and_bounds() -> None:
    a = ActiveSet(np.array([1, 4]), np.array([True, False]))
    assert a.same_as(ActiveSet(np.array([1, 4]), np.array([True, False])))
    assert not a.same_as(ActiveSet(np.array([1, 4]), np.array([True, True])))
    assert not a.same_as(ActiveSet(np.array([1, 5]), np.array([True, False])))
    assert not a.same_as(ActiveSet(np.array([1]), np.array([True])))
    np.testing.assert_array_equal(a.sign, [1.0, -1.0])
