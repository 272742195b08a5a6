"""The QP allocator's tail path (infeasible and boundary demands) on logged closed-loop runs.

Closed-loop runs (QP allocator, low noise, seed 0) are recorded, every allocation's inputs and
answer: the paper scenario with VF-FASA on Table II as printed for its first 1.2 s (the stand-up
transient, whose demands ask the feet to pull, and the lateral push); DC-PD on the paper's model
for 0.2 s; and, marked slow, the fault-leg scenario for 2.2 s (where, before the allocator's
hot start of the hard problem from the relaxed answer's active set, a warm-started ProxSuite
called feasible demands infeasible). Each answer is then checked against solvers that share no
code with the allocator:

* every RELAXED step is infeasible by HiGHS (an LP: B̂u = û inside the limits has no solution),
  and its answer is the minimizer of the stated relaxed problem, ½uᵀWu + ½ρ|B̂u − û|² inside the
  limits: Clarabel (interior point) solves it, and Clarabel's active set, solved here as one KKT
  system with numpy and checked for the KKT sign conditions, gives the optimum to rounding;
* every SOLVED step meets B̂u = û and is the KKT point of min ½uᵀWu on its active rows;
* every answer keeps every cone facet and limit to 1e-7.
"""

from __future__ import annotations

import types
import warnings

import numpy as np
import pytest

from vffasa import robots
from vffasa.allocation import AllocationStatus, QPAllocator
from vffasa.controllers import make_controller
from vffasa.errors import PhysicalInertiaWarning
from vffasa.sim import make_scenario, simulate

qpsolvers = pytest.importorskip("qpsolvers")
pytest.importorskip("clarabel")
sparse = pytest.importorskip("scipy.sparse")
optimize = pytest.importorskip("scipy.optimize")

RHO = 1e4  # the allocator's default slack weight ρ


class _Recording(QPAllocator):
    """A QP allocator that keeps every step's inputs and answer."""

    def __init__(self, robot) -> None:
        super().__init__(robot)
        self.log: list[tuple] = []
        self.min_relaxed = 0

    def allocate(self, dynamics, u_hat, normals=None):
        a = super().allocate(dynamics, u_hat, normals)
        jac = np.array(dynamics.foot_jacobians, dtype=float)
        w = self.weights.vector(dynamics.stance)
        self.log.append((dynamics.stance, jac, np.array(u_hat, dtype=float), normals, w, a))
        return a


RUNS = [
    pytest.param(("crocodile-published", "paper", "vf-fasa", 1.2, 50), id="vf-fasa"),
    pytest.param(("crocodile", "paper", "dc-pd", 0.2, 20), id="dc-pd"),
    pytest.param(
        ("crocodile", "fault-leg", "vf-fasa", 2.2, 50), id="fault-leg", marks=pytest.mark.slow
    ),
]


@pytest.fixture(scope="module", params=RUNS)
def logged(request):
    robot_name, scenario_name, controller, duration, _ = request.param
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PhysicalInertiaWarning)
        robot = robots.load(robot_name)
    scenario = make_scenario(scenario_name, robot, duration)
    alloc = _Recording(robot)
    simulate(robot, make_controller(controller, robot), alloc, scenario, noise="low", seed=0)
    alloc.min_relaxed = request.param[4]
    return robot, alloc


def _mapping(jac: np.ndarray, nt: int) -> np.ndarray:
    """B̂ = [J_1ᵀ … J_kᵀ, E_τ] (eq. 29) from the stance Jacobians (k, 3, nv)."""
    k, _, nv = jac.shape
    B = np.zeros((nv, 3 * k + nt))
    B[:, : 3 * k] = jac.reshape(3 * k, nv).T
    B[nv - nt :, 3 * k :] = np.eye(nt)
    return B


def _rows(alloc: QPAllocator, stance, nv, normals):
    """G u ≤ h: the allocator's limits as stated (l ≤ C u ≤ u, −1e20 meaning no bound)."""
    C, lo, hi = alloc.problem_rows(stance, nv, normals)
    fin = lo > -1e19
    return np.vstack([C, -C[fin]]), np.concatenate([hi, -lo[fin]])


def _kkt_from_active(P, q, G, h, E, e, active):
    """Solve min ½uᵀPu + qᵀu s.t. E u = e, G_A u = h_A; None unless the KKT signs hold."""
    n = P.shape[0]
    GA = G[active]
    blocks = [GA] if E is None else [E, GA]
    A = np.vstack(blocks) if blocks else np.zeros((0, n))
    b = np.concatenate([h[active]] if E is None else [e, h[active]])
    K = np.block([[P, A.T], [A, np.zeros((A.shape[0], A.shape[0]))]])
    sol = np.linalg.lstsq(K, np.concatenate([-q, b]), rcond=None)[0]
    u, lam = sol[:n], sol[n + (0 if E is None else E.shape[0]) :]
    if lam.size and lam.min() < -1e-6 * (1.0 + np.abs(lam).max()):
        return None
    if (G @ u - h).max() > 1e-7:
        return None
    return u


def _clarabel(P, q, G, h, E=None, e=None):
    tight = {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10}
    problem = qpsolvers.Problem(
        sparse.csc_matrix(P),
        q,
        sparse.csc_matrix(G),
        h,
        None if E is None else sparse.csc_matrix(E),
        e,
    )
    sol = qpsolvers.solve_problem(problem, solver="clarabel", **tight)
    assert sol.found
    return np.asarray(sol.x), np.asarray(sol.z)


def _cases(robot, alloc, status):
    nt = robot.n_torso
    for stance, jac, u_hat, normals, w, a in alloc.log:
        if a.status is status:
            yield _mapping(jac, nt), u_hat, _rows(alloc, stance, jac.shape[2], normals), w, a


def test_run_has_both_paths(logged):
    _, alloc = logged
    statuses = [a.status for *_, a in alloc.log]
    assert statuses.count(AllocationStatus.RELAXED) >= alloc.min_relaxed
    assert statuses.count(AllocationStatus.SOLVED) >= 20
    assert AllocationStatus.FALLBACK not in statuses


def test_every_answer_keeps_every_limit(logged):
    _, alloc = logged
    for stance, jac, _, normals, _, a in alloc.log:
        G, h = _rows(alloc, stance, jac.shape[2], normals)
        assert (G @ a.u - h).max() <= 1e-7


def test_relaxed_steps_are_infeasible_by_highs(logged):
    robot, alloc = logged
    for B, u_hat, (G, h), _, _ in _cases(robot, alloc, AllocationStatus.RELAXED):
        lp = optimize.linprog(
            np.zeros(B.shape[1]),
            A_ub=G,
            b_ub=h,
            A_eq=B,
            b_eq=u_hat,
            bounds=[(None, None)] * B.shape[1],
            method="highs",
        )
        assert lp.status == 2, "a RELAXED demand that an LP solver finds feasible"


def test_relaxed_answers_are_the_relaxed_minimizer(logged):
    robot, alloc = logged
    n = 0
    for B, u_hat, (G, h), w, a in _cases(robot, alloc, AllocationStatus.RELAXED):
        m = B.shape[1]
        # The stated problem with the slack explicit (well conditioned for Clarabel):
        # min ½uᵀWu + ½ρ|s|²  s.t.  B̂u − s = û, G u ≤ h.
        P = np.diag(np.concatenate([w, RHO * np.ones(B.shape[0])]))
        Gs = np.hstack([G, np.zeros((G.shape[0], B.shape[0]))])
        E = np.hstack([B, -np.eye(B.shape[0])])
        x, z = _clarabel(P, np.zeros(P.shape[0]), Gs, h, E, u_hat)
        ref = x[:m]
        np.testing.assert_allclose(a.u, ref, atol=5e-3)  # Clarabel's own accuracy at ρ = 1e4
        # Clarabel's active set, solved exactly (eliminated slack: P_r = W + ρB̂ᵀB̂).
        active = np.flatnonzero(z > 1e-6 * (1.0 + z.max()))
        exact = _kkt_from_active(
            np.diag(w) + RHO * B.T @ B, -RHO * B.T @ u_hat, G, h, None, None, active
        )
        if exact is None:  # a degenerate active set: the Clarabel comparison above stands
            continue
        n += 1
        np.testing.assert_allclose(a.u, exact, atol=1e-6)
        np.testing.assert_allclose(a.residual, B @ a.u - u_hat, atol=1e-9)
    assert n >= alloc.min_relaxed // 2, "too few relaxed steps compared exactly"


def test_solved_steps_are_exact_optima(logged):
    robot, alloc = logged
    n = 0
    for B, u_hat, (G, h), w, a in _cases(robot, alloc, AllocationStatus.SOLVED):
        np.testing.assert_allclose(B @ a.u, u_hat, atol=1e-6)
        slack = h - G @ a.u
        if slack.min() > 1e-6:
            continue  # no limit active: the closed form (test_allocation covers it)
        m = B.shape[1]
        x, z = _clarabel(np.diag(w), np.zeros(m), G, h, B, u_hat)
        np.testing.assert_allclose(a.u, x, atol=1e-3)  # Clarabel's own accuracy here
        active = np.flatnonzero(z > 1e-6 * (1.0 + z.max()))
        exact = _kkt_from_active(np.diag(w), np.zeros(m), G, h, B, u_hat, active)
        if exact is not None:
            n += 1
            np.testing.assert_allclose(a.u, exact, atol=1e-6)
    assert n >= 1


def test_proxsuite_path_gives_the_same_answers(logged):
    """The same inputs through ProxSuite alone (``dual_max_iter=0``: the path taken when the dual
    active-set method cannot finish), each answer made exact on its active set: the same status
    and, the optima being unique, the same input."""
    robot, alloc = logged
    proxsuite_only = QPAllocator(robot, dual_max_iter=0)
    n_solver = 0
    for stance, jac, u_hat, normals, w, a in alloc.log:
        k = len(stance)
        feet = {f: w[3 * i : 3 * i + 3].tolist() for i, f in enumerate(stance)}
        proxsuite_only.set_weights(feet=feet, torso=w[3 * k :].tolist())  # the run's schedule
        d = types.SimpleNamespace(stance=stance, v=np.zeros(jac.shape[2]), foot_jacobians=jac)
        b = proxsuite_only.allocate(d, u_hat, normals)  # type: ignore[arg-type]
        assert b.status is a.status
        np.testing.assert_allclose(b.u, a.u, atol=1e-6)
        n_solver += b.iterations > 0
    assert n_solver >= alloc.min_relaxed  # ProxSuite did run


def test_turning_pulling_demands_are_relaxed_minimizers_without_proxsuite(croc, proxsuite_calls):
    """A demand asking the feet to pull (every foot then at f_min, its force on a pyramid edge),
    its lateral part turning from tick to tick, so that the last step's active set is often not
    this one's: DAQP ends every step without ProxSuite, at the relaxed minimizer (Clarabel's
    active set, solved exactly)."""
    q = croc.standing_configuration()
    d = croc.dynamics(q, np.zeros(croc.nv), foot_positions=croc.nominal_foot_positions())
    alloc = QPAllocator(croc)
    calls = proxsuite_calls
    B = _mapping(np.asarray(d.foot_jacobians), d.n_torso)
    G, h = _rows(alloc, d.stance, d.nv, None)
    m = B.shape[1]
    steps = 12
    for i in range(steps):
        a = 2.0 * np.pi * i / steps
        u_hat = d.gravity.copy()
        u_hat[:3] = [40.0 * np.cos(a), 40.0 * np.sin(a), -150.0]  # pull down, lateral turning
        calls.clear()
        out = alloc.allocate(d, u_hat)
        assert out.status is AllocationStatus.RELAXED
        assert not calls
        _, z = _clarabel(
            np.diag(np.concatenate([np.ones(m), RHO * np.ones(B.shape[0])])),
            np.zeros(m + B.shape[0]),
            np.hstack([G, np.zeros((G.shape[0], B.shape[0]))]),
            h,
            np.hstack([B, -np.eye(B.shape[0])]),
            u_hat,
        )
        active = np.flatnonzero(z > 1e-6 * (1.0 + z.max()))
        exact = _kkt_from_active(
            np.eye(m) + RHO * B.T @ B, -RHO * B.T @ u_hat, G, h, None, None, active
        )
        assert exact is not None
        np.testing.assert_allclose(out.u, exact, atol=1e-6)
        fz = out.forces[:, 2]
        np.testing.assert_allclose(fz, alloc.f_min, atol=1e-9)  # every foot at f_min
