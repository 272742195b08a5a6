"""VF-MPC's Riccati terminal cost against an independently built LQ problem and scipy's DARE."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from vffasa.controllers import VFMPC, Reference, make_controller
from vffasa.controllers._riccati import DoublingRiccati, solve_dare_doubling
from vffasa.errors import ControllerError
from vffasa.experiment import RunSpec, execute
from vffasa.state import configuration_from_paper, paper_configuration


def _T(R: np.ndarray, nv: int) -> np.ndarray:
    """Pinocchio (linear, angular, torso; LOCAL) -> paper (angular, linear, torso; world)."""
    T = np.zeros((nv, nv))
    T[0:3, 3:6] = R
    T[3:6, 0:3] = R
    T[6:, 6:] = np.eye(nv - 6)
    return T


def _small_error_state(robot, seed: int):
    """A state near the standing pose: errors small enough that no box constraint is active."""
    rng = np.random.default_rng(seed)
    x = paper_configuration(robot.standing_configuration())
    x += rng.normal(scale=[0.01, 0.01, 0.01, 0.002, 0.002, 0.002] + [0.01] * robot.n_torso)
    return configuration_from_paper(x), 0.01 * rng.normal(size=robot.nv)


def _augmented_lq(ctrl: VFMPC, M: np.ndarray, R: np.ndarray, full: bool):
    """The LQ problem of ξ = [e, ė, Δ_prev] built from the module docstring's rule, not the code.

    ZOH of the continuous double integrator M_w ë = Δ by the matrix exponential; Bryson weights
    from the controller's stated maxima.
    """
    return _augmented_lq_of(ctrl, _model_inverse(M, R, full))


def _model_inverse(M: np.ndarray, R: np.ndarray, full: bool) -> np.ndarray:
    """M_w⁻¹ in the paper's world-aligned coordinates (only its diagonal kept unless full)."""
    T = _T(R, M.shape[0])
    Mw = T @ M @ T.T
    return np.linalg.inv(Mw) if full else np.diag(1.0 / np.diag(Mw))


def _augmented_lq_of(ctrl: VFMPC, Minv: np.ndarray):
    """The augmented LQ problem (as :func:`_augmented_lq`) of the inverse inertia Minv."""
    m = Minv.shape[0]
    big = np.zeros((3 * m, 3 * m))
    big[:m, m : 2 * m] = np.eye(m)
    big[m : 2 * m, 2 * m :] = Minv
    Phi = scipy.linalg.expm(big * ctrl.dt)
    A, B = Phi[: 2 * m, : 2 * m], Phi[: 2 * m, 2 * m :]
    Q = np.diag(np.concatenate([1 / ctrl.max_error**2, 1 / ctrl.max_error_rate**2]))
    Rw = np.diag(1 / ctrl.max_force**2)
    S = np.diag(1 / ctrl.max_force_change**2)
    Aa = np.zeros((3 * m, 3 * m))
    Aa[: 2 * m, : 2 * m] = A
    Ba = np.vstack([B, np.eye(m)])
    Qa = scipy.linalg.block_diag(Q, S)
    Ra = Rw + S
    Na = np.vstack([np.zeros((2 * m, m)), -S])  # cross term: -2 Δ_prevᵀ S Δ
    return Aa, Ba, Qa, Ra, Na


def _dare_residual(P, A, B, Q, R, N) -> float:
    G = B.T @ P @ A + N.T
    res = A.T @ P @ A - P - G.T @ np.linalg.solve(R + B.T @ P @ B, G) + Q
    return float(np.abs(res).max() / np.abs(P).max())


@pytest.mark.parametrize("full", [True, False])
def test_terminal_cost_solves_the_riccati_equation(croc, full) -> None:
    ctrl = VFMPC(croc, diagonal_inertia=not full)
    q, v = _small_error_state(croc, 1)
    d = croc.dynamics(q, v)
    ctrl.virtual_force(d, Reference.hold(paper_configuration(croc.standing_configuration())))
    P = ctrl.terminal_cost_matrix
    assert P is not None
    A, B, Q, R, N = _augmented_lq(ctrl, d.M, d.rotation, full)
    assert _dare_residual(P, A, B, Q, R, N) < 1e-9
    # The stabilizing solution: the closed loop of its gain is Schur stable.
    K = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A + N.T)
    assert np.max(np.abs(np.linalg.eigvals(A - B @ K))) < 1.0


@pytest.mark.parametrize("full", [True, False])
def test_full_control_horizon_first_move_is_the_infinite_horizon_lqr(croc, full) -> None:
    limit = VFMPC.default_force_limit(croc)
    ctrl = VFMPC(
        croc,
        horizon=8,
        control_horizon=8,
        force_limit=1e6 * limit,  # no active constraint
        max_force=limit,
        diagonal_inertia=not full,
        terminal_update_tol=0.0,
        eps_abs=1e-12,
        max_iter=1000,
    )
    q, v = _small_error_state(croc, 2)
    d = croc.dynamics(q, v)
    ref = Reference.hold(paper_configuration(croc.standing_configuration()))
    A, B, Q, R, N = _augmented_lq(ctrl, d.M, d.rotation, full)
    # Infinite-horizon LQR by the Riccati difference equation iterated to its fixed point (an
    # oracle independent of the controller's solve_discrete_are call and condensed QP).
    # Iterated in Bryson-scaled units ξ̃ = D ξ, Δ = Du z (the raw weights span 1e-7 … 1e4).
    D = np.concatenate([1 / ctrl.max_error, 1 / ctrl.max_error_rate, 1 / ctrl.max_force])
    Du = ctrl.max_force
    As, Bs = A * D[:, None] / D[None, :], B * D[:, None] * Du[None, :]
    Qs, Rs, Ns = Q / D[:, None] / D[None, :], R * Du[:, None] * Du[None, :], N / D[:, None] * Du
    P = Qs.copy()
    for _ in range(100000):
        G = Bs.T @ P @ As + Ns.T
        P_next = As.T @ P @ As - G.T @ np.linalg.solve(Rs + Bs.T @ P @ Bs, G) + Qs
        P_next = 0.5 * (P_next + P_next.T)  # the recursion amplifies asymmetric round-off
        converged = np.abs(P_next - P).max() <= 1e-14 * np.abs(P).max()
        P = P_next
        if converged:
            break
    assert converged
    Ks = np.linalg.solve(Rs + Bs.T @ P @ Bs, Bs.T @ P @ As + Ns.T)
    K = Du[:, None] * Ks * D[None, :]
    delta_prev = np.zeros(croc.nv)
    for _ in range(2):  # the second call has Δ_prev ≠ 0 (the rate term's state)
        out = ctrl.virtual_force(d, ref)
        assert out.status == "solved"
        assert out.plan is not None
        xi = np.concatenate([out.error, out.error_rate, delta_prev])
        delta_lqr = -K @ xi
        np.testing.assert_allclose(
            out.plan[0], delta_lqr, rtol=0, atol=1e-8 * np.abs(delta_lqr).max()
        )
        delta_prev = out.plan[0]
    # Without the terminal cost the same problem is myopic: a different first move.
    myopic = VFMPC(
        croc,
        horizon=8,
        control_horizon=8,
        force_limit=1e6 * limit,
        max_force=limit,
        diagonal_inertia=not full,
        terminal_cost=False,
        eps_abs=1e-12,
        max_iter=1000,
    ).virtual_force(d, ref)
    first = -K @ np.concatenate([myopic.error, myopic.error_rate, np.zeros(croc.nv)])
    assert myopic.plan is not None
    assert np.abs(myopic.plan[0] - first).max() > 1e-3 * np.abs(first).max()


def test_paper_literal_vfmpc_is_registered_without_terminal_cost(croc) -> None:
    paper = make_controller("vf-mpc-paper", croc)
    assert isinstance(paper, VFMPC) and not paper.terminal_cost
    assert paper.parameters()["name"] == "vf-mpc-paper"
    assert make_controller("vf-mpc", croc).parameters()["terminal_cost"] is True


def test_default_vfmpc_stands_within_one_second_on_the_paper_scenario() -> None:
    # The target: 200 ± 1 mm within 1.0 s (paper's VF-MPC: 0.942 s), paper's diagonal
    # controller model, pseudoinverse, low noise, seed 0. Weights are the Bryson rule's.
    params = {"diagonal_inertia": True}
    spec = RunSpec("vf-mpc", "pinv", "paper", "low", 0, controller_params=params, duration=1.0)
    _, metrics = execute(spec)
    standing = metrics["standing"]
    assert standing["rise_time_s"] is not None and standing["rise_time_s"] <= 1.0
    assert abs(standing["final_pz_mm"] - 200.0) <= 1.0


def _random_lq(rng: np.random.Generator, n: int, m: int):
    """A stabilizable LQ problem with an unstable A and a cross term keeping Q − N R⁻¹ Nᵀ ≻ 0."""
    A = rng.normal(size=(n, n))
    A *= 1.3 / np.max(np.abs(np.linalg.eigvals(A)))  # spectral radius 1.3: open loop unstable
    B = rng.normal(size=(n, m))
    L = rng.normal(size=(m, m))
    R = L @ L.T + m * np.eye(m)
    N = 0.3 * rng.normal(size=(n, m))
    C = rng.normal(size=(n, n))
    Q = C @ C.T + 0.1 * np.eye(n) + N @ np.linalg.solve(R, N.T)
    return A, B, Q, R, N


@pytest.mark.parametrize("seed", range(5))
def test_doubling_matches_scipys_dare(seed) -> None:
    # Oracle: scipy's solve_discrete_are (a QZ of the extended pencil), an unrelated algorithm.
    A, B, Q, R, N = _random_lq(np.random.default_rng(seed), 7, 3)
    sol = solve_dare_doubling(A, B, Q, R, N)
    ref = scipy.linalg.solve_discrete_are(A, B, Q, R, s=N)
    assert sol.status == "converged"
    assert sol.sweeps <= 40
    np.testing.assert_allclose(sol.P, ref, rtol=0, atol=1e-9 * np.abs(ref).max())
    assert sol.residual < 1e-12
    assert _dare_residual(sol.P, A, B, Q, R, N) < 1e-12


def test_doubling_advanced_in_steps_is_the_same_solve() -> None:
    A, B, Q, R, N = _random_lq(np.random.default_rng(7), 6, 2)
    whole = solve_dare_doubling(A, B, Q, R, N)
    solver = DoublingRiccati(A, B, Q, R, N)
    calls = 0
    while solver.advance(2) == "running":
        calls += 1
        assert solver.sweeps == 2 * calls  # never more than the budget per call
    assert solver.status == "converged"
    np.testing.assert_array_equal(solver.solution().P, whole.P)


def test_doubling_reports_a_problem_without_stabilizing_solution() -> None:
    # An unstable mode (eigenvalue 2) that the input cannot reach: no stabilizing solution,
    # where scipy raises; the doubling must not report convergence.
    A = np.diag([2.0, 0.5])
    B = np.array([[0.0], [1.0]])
    with pytest.raises((np.linalg.LinAlgError, ValueError)):
        scipy.linalg.solve_discrete_are(A, B, np.eye(2), np.eye(1))
    sol = solve_dare_doubling(A, B, np.eye(2), np.eye(1))
    assert sol.status in ("breakdown", "max_sweeps")


@pytest.mark.parametrize("full", [True, False])
def test_terminal_cost_in_use_solves_a_recent_model_while_the_inertia_drifts(croc, full) -> None:
    # The torso joints and the roll move 0.5 rad over 120 ticks, so M_w⁻¹ drifts ~5 % per 10
    # ticks and the 2 % rule starts new solves. Each tick may make at most 4 doubling sweeps;
    # the terminal weight in use must solve the Riccati equation (< 1e-9, against the LQ built
    # independently from the model it reports), that model must be the controller's own model
    # of one of the last 3 ticks when it is put in use, and stay within 2 tolerances of the
    # current model.
    ctrl = VFMPC(croc, diagonal_inertia=not full)
    x0 = paper_configuration(croc.standing_configuration())
    ref = Reference.hold(x0)
    models: list[np.ndarray] = []
    solves = 0
    for k in range(120):
        x = x0.copy()
        x[0] += 0.5 * k / 120  # roll
        x[6:] += 0.5 * k / 120  # torso joints
        d = croc.dynamics(configuration_from_paper(x), np.zeros(croc.nv))
        models.append(_model_inverse(d.M, d.rotation, full))
        out = ctrl.virtual_force(d, ref)
        assert out.status == "solved"
        if k > 0:
            assert ctrl.riccati_sweeps_last <= 4
        model = ctrl.terminal_model_inverse
        assert model is not None
        if ctrl.terminal_solves != solves:  # a new solution went into use this tick
            solves = ctrl.terminal_solves
            back = [np.abs(model - mk).max() <= 1e-12 * np.abs(mk).max() for mk in models[-3:]]
            assert any(back)
            P = ctrl.terminal_cost_matrix
            assert P is not None
            assert _dare_residual(P, *_augmented_lq_of(ctrl, model)) < 1e-9
        drift = np.linalg.norm(models[-1] - model) / np.linalg.norm(model)
        assert drift <= 2 * ctrl.terminal_update_tol
    assert solves >= 3  # the drift did start new solves
    assert ctrl.riccati_sweeps_max >= 11  # the first call's solve, at once


def test_riccati_sweeps_per_step_must_be_a_positive_integer(croc) -> None:
    for bad in (0, -1, 2.5):
        with pytest.raises(ControllerError, match="riccati_sweeps_per_step"):
            VFMPC(croc, riccati_sweeps_per_step=bad)
