"""Allocation: B̂ (eq. 29), weighted pseudoinverse (eq. 37-38), friction cones, the eq. 31 QP."""

from __future__ import annotations

import math
import time
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

from vffasa import robots
from vffasa.allocation import (
    ALLOCATORS,
    AllocationStatus,
    FrictionCone,
    QPAllocator,
    WeightedPseudoInverse,
    assemble_input,
    make_allocator,
    mapping_matrix,
    split_input,
    tangent_basis,
)
from vffasa.errors import AllocationError, SingularMappingError, UnknownNameError


@pytest.fixture(scope="module")
def croc():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return robots.load("crocodile")


def standing(robot, dx=0.0, dy=0.0, stance=None):
    q = robot.standing_configuration()
    q[0] += dx
    q[1] += dy
    feet = robot.nominal_foot_positions()
    if stance is not None:
        feet = feet[[robot.foot_names.index(n) for n in stance]]
    return robot.dynamics(q, np.zeros(robot.nv), stance=stance, foot_positions=feet)


# ----------------------------------------------------------------------------- mapping
def test_mapping_matrix_is_virtual_work(croc):
    d = standing(croc, 0.01, -0.02)
    B = mapping_matrix(d)
    assert B.shape == (8, 14)
    rng = np.random.default_rng(1)
    f = rng.normal(size=(4, 3))
    tau = rng.normal(size=2)
    u = assemble_input(f, tau)
    # Generalized force of forces at the stance points: sum J_i^T f_i, plus torques on the
    # torso coordinates (independent evaluation from the Jacobians).
    expected = sum(d.foot_jacobians[i].T @ f[i] for i in range(4))
    expected[6:] += tau
    np.testing.assert_allclose(B @ u, expected, atol=1e-12)
    f2, t2 = split_input(u, 4, 2)
    np.testing.assert_array_equal(f2, f)
    np.testing.assert_array_equal(t2, tau)
    # Base force rows: a vertical force of 1 N on every foot is a 4 N world-z force on the base.
    R = d.rotation
    np.testing.assert_allclose(
        R @ (B @ assemble_input(np.tile([0, 0, 1.0], (4, 1)), [0, 0]))[:3], [0, 0, 4.0], atol=1e-12
    )


def test_swing_feet_get_zero_force(croc):
    d = standing(croc, stance=["rf", "lf", "rh"])
    a = WeightedPseudoInverse(croc).allocate(d, d.gravity)
    assert a.forces.shape == (3, 3)
    np.testing.assert_array_equal(a.force("lh"), 0.0)


# ----------------------------------------------------------------------------- pseudoinverse
def test_pinv_satisfies_kkt(croc):
    d = standing(croc, 0.02, 0.01)
    alloc = WeightedPseudoInverse(croc)
    alloc.set_weights(feet={"rf": [2.0, 3.0, 4.0]}, torso=[5.0, 0.5])
    rng = np.random.default_rng(0)
    u_hat = d.gravity + rng.normal(0, 5, 8)
    a = alloc.allocate(d, u_hat)
    assert a.status is AllocationStatus.UNCONSTRAINED
    B = mapping_matrix(d)
    w = alloc.weights.vector(d.stance)
    # KKT of eq. (32): primal feasibility and W u in the range of B^T (eq. 33).
    np.testing.assert_allclose(B @ a.u, u_hat, atol=1e-9)
    lam, *_ = np.linalg.lstsq(B.T, -w * a.u, rcond=None)
    np.testing.assert_allclose(w * a.u + B.T @ lam, 0.0, atol=1e-9)
    # Independent closed form with explicit matrices.
    Wi = np.diag(1 / w)
    u_ref = Wi @ B.T @ np.linalg.solve(B @ Wi @ B.T, u_hat)
    np.testing.assert_allclose(a.u, u_ref, atol=1e-9)


def test_pinv_singular_stance_raises_with_singular_values(croc):
    d = standing(croc, stance=["rf", "lh"])  # two feet: the moment about their line is lost
    with pytest.raises(SingularMappingError) as exc:
        WeightedPseudoInverse(croc).allocate(d, d.gravity)
    assert len(exc.value.singular_values) == 8
    assert min(exc.value.singular_values) < 1e-10
    a = WeightedPseudoInverse(croc, damping=1e-3).allocate(d, d.gravity)
    assert a.status is AllocationStatus.DAMPED
    assert np.all(np.isfinite(a.u))


def test_pinv_collinear_feet_raise(croc):
    q = croc.standing_configuration()
    feet = croc.nominal_foot_positions()
    feet[:, 1] = 0.0  # all four feet on the x axis
    d = croc.dynamics(q, np.zeros(croc.nv), foot_positions=feet)
    with pytest.raises(SingularMappingError):
        WeightedPseudoInverse(croc).allocate(d, d.gravity)


def test_bad_demand_raises(croc):
    d = standing(croc)
    u_hat = d.gravity.copy()
    u_hat[2] = np.nan
    for alloc in (WeightedPseudoInverse(croc), QPAllocator(croc)):
        t0 = time.perf_counter()
        with pytest.raises(AllocationError):
            alloc.allocate(d, u_hat)
        assert time.perf_counter() - t0 < 0.05
        with pytest.raises(AllocationError):
            alloc.allocate(d, np.zeros(3))


# ----------------------------------------------------------------------------- friction
@pytest.mark.parametrize("n", [3, 4, 8, 16])
def test_inscribed_cone_inside_true_cone(n):
    cone = FrictionCone(0.5, "inscribed", n)
    edges = cone.edges()
    ratios = np.linalg.norm(edges[:, :2], axis=1) / edges[:, 2]
    np.testing.assert_allclose(ratios, 0.5)  # vertices on the true cone
    # Edges on the axes: the first edge lies along +x.
    assert abs(edges[0, 1]) < 1e-12 and edges[0, 0] > 0
    rng = np.random.default_rng(n)
    f = rng.normal(size=(2000, 3))
    f[:, 2] = np.abs(f[:, 2])
    inside = np.all(f @ cone.rows().T <= 0, axis=1)
    true_ratio = np.linalg.norm(f[inside, :2], axis=1) / f[inside, 2]
    assert np.all(true_ratio <= 0.5 + 1e-12)
    # and it admits the whole inscribed circle mu cos(pi/n)
    th = rng.uniform(0, 2 * np.pi, 500)
    g = np.column_stack(
        [cone.effective_mu * np.cos(th), cone.effective_mu * np.sin(th), np.ones(500)]
    )
    assert np.all(g @ cone.rows().T <= 1e-12)


def test_paper_pyramid_reaches_sqrt2_mu():
    cone = FrictionCone(0.5, "pyramid")
    corner = np.array([0.5, 0.5, 1.0])
    assert cone.contains(corner, tol=1e-12)
    assert math.isclose(np.linalg.norm(corner[:2]) / corner[2], math.sqrt(2) * 0.5)
    assert not FrictionCone(0.5, "inscribed", 8).contains(corner)


@pytest.mark.parametrize("kind", ["inscribed", "pyramid"])
def test_cone_axis_is_tilted_normal(kind):
    n = np.array([0.3, -0.2, 0.9])
    n /= np.linalg.norm(n)
    cone = FrictionCone(0.6, kind, 8)
    np.testing.assert_allclose(cone.axis(n), n, atol=1e-12)
    t1, t2 = tangent_basis(n)
    np.testing.assert_allclose([t1 @ n, t2 @ n, t1 @ t2], 0.0, atol=1e-12)
    np.testing.assert_allclose(np.cross(t1, t2), n, atol=1e-12)
    assert np.all(cone.rows(n) @ n < 0)  # the normal is strictly inside


def test_cone_rejects_bad_parameters():
    with pytest.raises(AllocationError):
        FrictionCone(-0.1)
    with pytest.raises(AllocationError):
        FrictionCone(0.5, "round")
    with pytest.raises(AllocationError):
        FrictionCone(0.5, "inscribed", 2)


# ----------------------------------------------------------------------------- QP
def test_qp_equals_closed_form_when_limits_inactive(croc, proxsuite_calls):
    d = standing(croc, 0.01, 0.01)
    rng = np.random.default_rng(3)
    u_hat = d.gravity + rng.normal(0, 2, 8)
    ref = WeightedPseudoInverse(croc).allocate(d, u_hat)
    # The closed form; the dual active-set method (DAQP); ProxSuite.
    calls = proxsuite_calls
    for shortcut, dual_max_iter in ((True, 60), (False, 60), (False, 0)):
        calls.clear()
        qp = QPAllocator(croc, eps_abs=1e-10, shortcut=shortcut, dual_max_iter=dual_max_iter)
        a = qp.allocate(d, u_hat)
        assert a.status is AllocationStatus.SOLVED
        np.testing.assert_allclose(a.u, ref.u, atol=1e-8)
        assert bool(calls) == (dual_max_iter == 0)  # ProxSuite runs only with the dual method off


def _clarabel_reference(B, w, u_hat, C, lo, hi):
    """min ½uᵀWu s.t. B̂u = û, lo ≤ Cu ≤ hi with Clarabel (through qpsolvers): an interior-point
    solver with its own infeasibility certificate, independent of ProxSuite."""
    import qpsolvers
    import scipy.sparse as sp

    fin = lo > -1e19
    problem = qpsolvers.Problem(
        sp.csc_matrix(np.diag(w)),
        np.zeros(B.shape[1]),
        sp.csc_matrix(np.vstack([C, -C[fin]])),
        np.concatenate([hi, -lo[fin]]),
        sp.csc_matrix(B),
        u_hat,
    )
    tight = {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10}
    return qpsolvers.solve_problem(problem, solver="clarabel", **tight)


@settings(
    max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    dx=st.floats(-0.05, 0.05),
    dy=st.floats(-0.05, 0.05),
    fx=st.floats(-40, 40),
    fy=st.floats(-40, 40),
    fz=st.floats(-60, 60),
    mx=st.floats(-10, 10),
    tau=st.floats(-20, 20),
    wrf=st.floats(0.5, 50),
    cone=st.sampled_from(["inscribed", "pyramid"]),
)
def test_qp_random_feasible_instances(croc, dx, dy, fx, fy, fz, mx, tau, wrf, cone):
    d = standing(croc, dx, dy)
    u_hat = d.gravity + np.array([fx, fy, fz, mx, 0.0, 0.0, tau, -tau])
    qp = QPAllocator(
        croc, mu=0.5, f_min=1.0, f_max=300.0, tau_max=15.0, cone=cone, eps_abs=1e-9, shortcut=False
    )
    qp.set_weights(feet={"rf": wrf})
    a = qp.allocate(d, u_hat)
    B = mapping_matrix(d)
    w = qp.weights.vector(d.stance)
    C, lo, hi = qp.problem_rows(d.stance, 8)
    ref = _clarabel_reference(B, w, u_hat, C, lo, hi)
    if not ref.found:  # Clarabel certifies the demand infeasible inside the limits
        assert a.status is AllocationStatus.RELAXED, a.message
        return
    assert a.status is AllocationStatus.SOLVED, a.message
    np.testing.assert_allclose(a.u, ref.x, atol=1e-4)  # unique optimum: W ≻ 0
    np.testing.assert_allclose(B @ a.u, u_hat, atol=1e-6)
    cone_obj = FrictionCone(0.5, cone, 8)
    for f in a.forces:
        assert cone_obj.contains(f, tol=1e-7)
        assert 1.0 - 1e-7 <= f[2] <= 300.0 + 1e-7
    assert np.all(np.abs(a.torques) <= 15.0 + 1e-7)
    obj = 0.5 * a.u @ (w * a.u)
    obj_ref = 0.5 * ref.x @ (w * ref.x)
    assert obj == pytest.approx(obj_ref, rel=1e-6)


def test_fault_tolerance_unloads_right_front(croc):
    d = standing(croc, -0.040, 0.040)
    for alloc in (WeightedPseudoInverse(croc), QPAllocator(croc)):
        before = alloc.allocate(d, d.gravity).force("rf")[2]
        alloc.set_weights(feet={"rf": 100.0})
        after = alloc.allocate(d, d.gravity)
        assert after.status in (AllocationStatus.SOLVED, AllocationStatus.UNCONSTRAINED)
        assert after.force("rf")[2] <= 0.05 * before
        # the others carry the load: vertical forces still balance gravity
        np.testing.assert_allclose(after.forces[:, 2].sum(), croc.mass * 9.81, rtol=1e-6)


def test_torso_weights_lower_torso_torques(croc):
    q = croc.standing_configuration()
    q[7:] = [0.15, -0.1]
    d = croc.dynamics(q, np.zeros(croc.nv), foot_positions=croc.nominal_foot_positions())
    u_hat = d.gravity + np.array([0, 20.0, 0, 3.0, 1.0, 2.0, 8.0, -6.0])
    for alloc in (WeightedPseudoInverse(croc), QPAllocator(croc)):
        t1 = np.abs(alloc.allocate(d, u_hat).torques)
        alloc.set_weights(torso=100.0)
        t100 = np.abs(alloc.allocate(d, u_hat).torques)
        assert np.all(t100 < t1)


def _check_inside(qp, a):
    assert np.all(np.isfinite(a.u))
    for f in a.forces:
        assert qp.cone.contains(f, tol=1e-6)
        assert qp.f_min - 1e-6 <= f[2] <= qp.f_max + 1e-6
    assert np.all(np.abs(a.torques) <= qp.tau_max + 1e-6)


def test_infeasible_lateral_push_is_relaxed_fast(croc):
    d = standing(croc)
    qp = QPAllocator(croc)
    u_hat = d.gravity.copy()
    u_hat[1] = 0.6 * d.gravity[2]  # lateral force above mu * total normal force
    for _ in range(3):  # repeated: the workspace must recover after each failure
        t0 = time.perf_counter()
        a = qp.allocate(d, u_hat)
        assert time.perf_counter() - t0 < 0.05
        assert a.status is AllocationStatus.RELAXED
        _check_inside(qp, a)
        assert any(n.endswith(":friction") for n in a.active)
        assert np.linalg.norm(a.residual) > 1.0
    ok = qp.allocate(d, d.gravity)
    assert ok.status is AllocationStatus.SOLVED
    np.testing.assert_allclose(ok.residual, 0.0, atol=1e-6)


def test_pulling_demand_is_relaxed(croc):
    d = standing(croc)
    qp = QPAllocator(croc)
    u_hat = d.gravity.copy()
    u_hat[2] = -50.0  # the ground would have to pull the robot down
    t0 = time.perf_counter()
    a = qp.allocate(d, u_hat)
    assert time.perf_counter() - t0 < 0.05
    assert a.status is AllocationStatus.RELAXED
    _check_inside(qp, a)
    assert {"rf:f_min", "lf:f_min", "rh:f_min", "lh:f_min"} <= set(a.active)
    # the closest feasible vertical force is every foot at f_min
    np.testing.assert_allclose(a.forces[:, 2], 1.0, atol=1e-4)


def test_too_few_feet_relaxed_not_nan(croc):
    d = standing(croc, stance=["rf", "lh"])
    a = QPAllocator(croc).allocate(d, d.gravity)
    assert a.status in (AllocationStatus.SOLVED, AllocationStatus.RELAXED)
    assert np.all(np.isfinite(a.u))


def test_constructor_checks(croc):
    with pytest.raises(AllocationError):
        QPAllocator(croc, f_min=10.0, f_max=5.0)
    with pytest.raises(AllocationError):
        QPAllocator(croc, tau_max=-1.0)
    with pytest.raises(AllocationError):
        QPAllocator(croc, mu=float("nan"))
    with pytest.raises(AllocationError):
        WeightedPseudoInverse(croc, damping=-1.0)


def test_tau_max_active_is_named(croc):
    d = standing(croc)
    u_hat = d.gravity.copy()
    u_hat[6] = 30.0
    qp = QPAllocator(croc, tau_max=10.0)
    a = qp.allocate(d, u_hat)
    assert "q_f1:tau_max" in a.active
    assert abs(a.torques[0]) <= 10.0 + 1e-6


def test_stance_change_rebuilds_workspace(croc):
    qp = QPAllocator(croc, shortcut=False)
    # Three-leg stances with the base shifted into their support triangle.
    cases = [
        (None, 0, 0),
        (["rf", "lf", "rh"], 0.06, -0.06),
        (None, 0, 0),
        (["lf", "rh", "lh"], -0.06, 0.06),
    ]
    for stance, dx, dy in cases:
        d = standing(croc, dx, dy, stance=stance)
        a = qp.allocate(d, d.gravity)
        assert a.status is AllocationStatus.SOLVED
        np.testing.assert_allclose(a.residual, 0.0, atol=1e-5)


def test_tilted_normals(croc):
    d = standing(croc)
    n = np.array([0.0, np.sin(0.2), np.cos(0.2)])
    normals = np.tile(n, (4, 1))
    qp = QPAllocator(croc, mu=0.3, shortcut=False)
    u_hat = d.gravity.copy()
    u_hat[1] = 0.25 * d.gravity[2]  # feasible only thanks to the tilt (tan 0.2 + 0.3 margin)
    a = qp.allocate(d, u_hat, normals=normals)
    assert a.status is AllocationStatus.SOLVED
    for f in a.forces:
        assert qp.cone.contains(f, n, tol=1e-6)
    with pytest.raises(AllocationError):
        qp.allocate(d, u_hat, normals=np.ones((3, 3)))


def test_registry(croc):
    assert set(ALLOCATORS) == {"pinv", "qp"}
    assert isinstance(make_allocator("qp", croc, mu=0.4), QPAllocator)
    with pytest.raises(UnknownNameError):
        make_allocator("lp", croc)


def test_demand_out_of_reach_by_a_hair_is_certified_not_chased(croc, proxsuite_calls):
    """A lateral demand 50 mN beyond what the limits reach (an LP says so) is relaxed at once.

    ProxSuite can neither solve nor detect such a problem (it runs to its iteration cap); DAQP
    proves it infeasible (or the last unmet demand's certificate does), so the hard problem never
    reaches ProxSuite, and the answer is the closest input inside the limits.
    """
    d = standing(croc)
    qp = QPAllocator(croc)
    B = mapping_matrix(d)
    C, lo, hi = qp.problem_rows(d.stance, d.nv)
    m = B.shape[1]
    # LP (HiGHS): the largest lateral force t with B u = G + t e_y inside the limits.
    e_y = np.zeros(d.nv)
    e_y[1] = 1.0
    fin = lo > -1e19
    res = linprog(
        np.r_[np.zeros(m), -1.0],
        A_ub=np.vstack([np.c_[C, np.zeros(len(C))], np.c_[-C[fin], np.zeros(fin.sum())]]),
        b_ub=np.r_[hi, -lo[fin]],
        A_eq=np.c_[B, -e_y],
        b_eq=d.gravity,
        bounds=[(None, None)] * (m + 1),
        method="highs",
    )
    assert res.status == 0
    hair = d.gravity + (res.x[-1] + 0.05) * e_y
    check = linprog(
        np.zeros(m),
        A_ub=np.vstack([C, -C[fin]]),
        b_ub=np.r_[hi, -lo[fin]],
        A_eq=B,
        b_eq=hair,
        bounds=[(None, None)] * m,
        method="highs",
    )
    assert check.status == 2  # infeasible, by an independent solver

    calls = proxsuite_calls
    pull = d.gravity.copy()
    pull[2] = -50.0
    assert qp.allocate(d, pull).status is AllocationStatus.RELAXED  # leaves an unmet demand
    calls.clear()
    a = qp.allocate(d, hair)
    assert a.status is AllocationStatus.RELAXED
    _check_inside(qp, a)
    assert all(n_eq == 0 for n_eq in calls), "the hard problem went to ProxSuite"
    assert np.linalg.norm(a.residual) < 0.05
