"""Independent oracles for paths the other tests only compared with themselves.

* The QP allocator's relaxed answer (an infeasible demand) against Clarabel through qpsolvers, on
  the problem ``vffasa.allocation.qp``'s docstring states — min ½ uᵀWu + ½ρ|B̂u − û|² under the
  friction cones, the normal-force bounds and the torso limits — built here from eq. (29) and the
  limits, not from the allocator's own rows. With the inscribed cone (the default) against the
  true circular cone solved by Clarabel as a second-order cone program: a lower bound.
* The FALLBACK path (ProxSuite capped at one iteration) forced, its answer checked against the
  documented rule: the weighted pseudoinverse, each force projected into the cone and the
  normal bounds, the torso torques clipped.
* The filtered-velocity source against signals whose filtered derivative is known in closed
  form: a constant twist (the first-order step response) and a sinusoid (the discrete filter's
  frequency response).
* The plant's slip rule: a slipping anchor moves by dt × the tangential velocity of the link point
  it loads, computed here with Pinocchio's frame velocity; the applied force sits on the true cone.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

clarabel = pytest.importorskip("clarabel")
qpsolvers = pytest.importorskip("qpsolvers")
sparse = pytest.importorskip("scipy.sparse")

MU, F_MIN, F_MAX, TAU_MAX, RHO = 0.5, 1.0, 300.0, 100.0, 1e4


def _demands(croc, n=40):
    """Standing dynamics and a lateral push growing to 250 N (beyond μ m g ≈ 101 N)."""
    q = croc.standing_configuration()
    d = croc.dynamics(q, np.zeros(croc.nv), foot_positions=croc.nominal_foot_positions())
    out = []
    for i in range(n):
        push = np.zeros(croc.nv)
        push[1] = 250.0 * np.sin(np.pi * i / (n - 1))
        push[5] = 30.0 * np.sin(np.pi * i / (n - 1))  # and a yaw moment: the torso limits matter
        out.append((d, d.gravity + push))
    return out


def _mapping(d) -> np.ndarray:
    """B̂ = [J_1ᵀ … J_kᵀ, E_τ] (eq. 29) from the dynamics' foot Jacobians."""
    jac = np.asarray(d.foot_jacobians)
    k, nv, nt = jac.shape[0], d.nv, d.n_torso
    B = np.zeros((nv, 3 * k + nt))
    for i in range(k):
        B[:, 3 * i : 3 * i + 3] = jac[i].T
    B[nv - nt :, 3 * k :] = np.eye(nt)
    return B


def _pyramid_rows(k: int, nt: int) -> tuple[np.ndarray, np.ndarray]:
    """G u ≤ h: |f_x|, |f_y| ≤ μ f_z, F_MIN ≤ f_z ≤ F_MAX per foot (normal +z), |τ| ≤ TAU_MAX."""
    m = 3 * k + nt
    G, h = [], []
    for i in range(k):
        x, y, z = 3 * i, 3 * i + 1, 3 * i + 2
        for axis in (x, y):
            for sign in (1.0, -1.0):
                row = np.zeros(m)
                row[axis], row[z] = sign, -MU
                G.append(row)
                h.append(0.0)
        row = np.zeros(m)
        row[z] = 1.0
        G.append(row)
        h.append(F_MAX)
        G.append(-row)
        h.append(-F_MIN)
    for j in range(nt):
        for sign in (1.0, -1.0):
            row = np.zeros(m)
            row[3 * k + j] = sign
            G.append(row)
            h.append(TAU_MAX)
    return np.array(G), np.array(h)


def _relaxed_objective(B, u_hat):
    P = np.eye(B.shape[1]) + RHO * B.T @ B
    q = -RHO * B.T @ u_hat
    return P, q


def _cost(P, q, u) -> float:
    return float(0.5 * u @ P @ u + q @ u)


def _infeasible(croc, allocator_kwargs):
    from vffasa.allocation import AllocationStatus, QPAllocator

    qp = QPAllocator(croc, mu=MU, f_min=F_MIN, f_max=F_MAX, tau_max=TAU_MAX, **allocator_kwargs)
    out = []
    for d, u_hat in _demands(croc):
        a = qp.allocate(d, u_hat)
        if a.status is AllocationStatus.RELAXED:
            out.append((d, u_hat, a))
    assert len(out) >= 5, "the push sequence should contain infeasible demands"
    return out


def test_relaxed_answer_matches_clarabel_on_the_stated_problem(croc) -> None:
    cases = _infeasible(croc, {"cone": "pyramid", "slack_weight": RHO})
    for d, u_hat, a in cases:
        B = _mapping(d)
        P, q = _relaxed_objective(B, u_hat)
        G, h = _pyramid_rows(len(d.stance), d.n_torso)
        # ρ = 1e4 makes P ill-conditioned: Clarabel's default tolerances leave ~0.1 N in u
        tight = {"tol_gap_abs": 1e-12, "tol_gap_rel": 1e-12, "tol_feas": 1e-12}
        ref = qpsolvers.solve_qp(
            sparse.csc_matrix(P), q, sparse.csc_matrix(G), h, solver="clarabel", **tight
        )
        assert ref is not None
        # both answers are feasible, and equal (the optimum is unique: P ≻ 0)
        assert np.all(G @ a.u <= h + 1e-6)
        assert _cost(P, q, a.u) == pytest.approx(_cost(P, q, ref), rel=1e-9)
        np.testing.assert_allclose(a.u, ref, atol=1e-4)  # [N, N m]
        np.testing.assert_allclose(a.residual, B @ a.u - u_hat, atol=1e-9)


def _true_cone_optimum(d, u_hat) -> tuple[np.ndarray, float]:
    """min ½uᵀPu + qᵀu under the circular cones |f_t| ≤ μ f_z and the bounds (Clarabel SOCP)."""
    B = _mapping(d)
    P, q = _relaxed_objective(B, u_hat)
    k, nt = len(d.stance), d.n_torso
    m = 3 * k + nt
    rows, b, cones = [], [], []
    for i in range(k):  # bounds: F_MIN ≤ f_z ≤ F_MAX
        for sign, lim in ((1.0, F_MAX), (-1.0, -F_MIN)):
            r = np.zeros(m)
            r[3 * i + 2] = sign
            rows.append(r)
            b.append(lim)
    for j in range(nt):
        for sign in (1.0, -1.0):
            r = np.zeros(m)
            r[3 * k + j] = sign
            rows.append(r)
            b.append(TAU_MAX)
    cones.append(clarabel.NonnegativeConeT(len(rows)))
    for i in range(k):  # (μ f_z, f_x, f_y) ∈ SOC: s = b − A u
        for comp, coef in ((2, MU), (0, 1.0), (1, 1.0)):
            r = np.zeros(m)
            r[3 * i + comp] = -coef
            rows.append(r)
            b.append(0.0)
        cones.append(clarabel.SecondOrderConeT(3))
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    solver = clarabel.DefaultSolver(
        sparse.csc_matrix(np.triu(P)),
        q,
        sparse.csc_matrix(np.array(rows)),
        np.array(b),
        cones,
        settings,
    )
    sol = solver.solve()
    assert str(sol.status) == "Solved"
    u = np.array(sol.x)
    return u, _cost(P, q, u)


def test_inscribed_relaxed_answer_is_inside_the_true_cone_and_bounded_by_it(croc) -> None:
    """The 8-facet inscribed pyramid is inside the circular cone: its optimum costs at least the
    circular one's and at most the optimum on a cone of μ cos(π/8) — itself inside the pyramid."""
    for d, u_hat, a in _infeasible(croc, {"slack_weight": RHO}):
        k = len(d.stance)
        f = a.u[: 3 * k].reshape(k, 3)
        tangential = np.linalg.norm(f[:, :2], axis=1)
        assert np.all(tangential <= MU * f[:, 2] + 1e-5)
        assert np.all(f[:, 2] >= F_MIN - 1e-5) and np.all(f[:, 2] <= F_MAX + 1e-5)
        assert np.all(np.abs(a.u[3 * k :]) <= TAU_MAX + 1e-5)
        _, lower = _true_cone_optimum(d, u_hat)
        P, q = _relaxed_objective(_mapping(d), u_hat)
        assert _cost(P, q, a.u) >= lower - 1e-3 * max(1.0, abs(lower))


def test_fallback_is_forced_and_follows_its_documented_rule(croc) -> None:
    from vffasa.allocation import AllocationStatus, QPAllocator

    # ProxSuite alone (the dual active-set method off), capped at one iteration.
    qp = QPAllocator(
        croc, max_iter=1, max_iter_in=1, eps_abs=1e-12, shortcut=False, dual_max_iter=0
    )
    d, u_hat = _demands(croc)[len(_demands(croc)) // 2]  # the 250 N push: infeasible
    a = qp.allocate(d, u_hat)
    assert a.status is AllocationStatus.FALLBACK, a.message
    B = _mapping(d)
    u = np.linalg.pinv(B) @ u_hat  # W = I: the weighted pseudoinverse is the pseudoinverse
    k = len(d.stance)
    mu_eff = MU * math.cos(math.pi / 8)  # the inscribed circle of the 8-facet pyramid
    expected = u.copy()
    for i in range(k):
        f = u[3 * i : 3 * i + 3]
        fn = max(f[2], 0.0)
        ft = f[:2] * min(1.0, mu_eff * fn / max(np.linalg.norm(f[:2]), 1e-300))
        g = np.array([ft[0], ft[1], fn])
        if g[2] < F_MIN:
            g[2] = F_MIN
        elif g[2] > F_MAX:
            g *= F_MAX / g[2]
        expected[3 * i : 3 * i + 3] = g
    expected[3 * k :] = np.clip(u[3 * k :], -TAU_MAX, TAU_MAX)
    np.testing.assert_allclose(a.u, expected, atol=1e-6)
    f = a.u[: 3 * k].reshape(k, 3)
    assert np.all(np.linalg.norm(f[:, :2], axis=1) <= MU * f[:, 2] + 1e-9)


# --- the filtered velocity --------------------------------------------------------------------


def test_filtered_velocity_of_a_constant_twist_is_the_first_order_step_response(croc) -> None:
    from vffasa.sim.noise import VelocityFilter

    dt, cutoff = 0.002, 20.0
    vf = VelocityFilter(croc.model, dt, cutoff)
    v = np.zeros(croc.nv)
    v[:6] = [0.3, -0.1, 0.05, 0.4, -0.2, 0.7]  # a body twist with rotation
    v[6:] = 0.5
    q = croc.standing_configuration()
    vf.reset(q, np.zeros(croc.nv))
    alpha = dt / (1.0 / (2 * math.pi * cutoff) + dt)
    for k in range(1, 200):
        q = pin.integrate(croc.model, q, v * dt)
        est = vf.update(q)
        np.testing.assert_allclose(est, v * (1.0 - (1.0 - alpha) ** k), atol=1e-9)


def test_filtered_velocity_of_a_sinusoid_has_the_filters_gain_and_phase(croc) -> None:
    from vffasa.sim.noise import VelocityFilter

    dt, cutoff, f_sig, amp = 0.002, 20.0, 5.0, 0.2
    w = 2 * math.pi * f_sig
    vf = VelocityFilter(croc.model, dt, cutoff)
    q0 = croc.standing_configuration()
    vf.reset(q0, np.zeros(croc.nv))
    alpha = dt / (1.0 / (2 * math.pi * cutoff) + dt)
    z = np.exp(1j * w * dt)
    H = alpha / (1 - (1 - alpha) / z) * (1 - 1 / z) / dt  # backward difference, then low-pass
    n = 2000
    est = np.empty(n)
    for k in range(1, n + 1):
        q = q0.copy()
        q[7] += amp * math.sin(w * k * dt)  # the first torso joint
        est[k - 1] = vf.update(q)[6]
    t = np.arange(1, n + 1) * dt
    expected = amp * abs(H) * np.sin(w * t + np.angle(H))
    tail = t > 0.5  # after the transient (time constant 8 ms)
    np.testing.assert_allclose(est[tail], expected[tail], atol=1e-6 * amp * w)
    assert abs(H) == pytest.approx(w / math.sqrt(1 + (f_sig / cutoff) ** 2), rel=0.02)


# --- the slip rule ------------------------------------------------------------------------------


def test_slipping_anchor_moves_with_the_tangential_velocity_of_its_link_point(croc) -> None:
    from vffasa.sim.plant import RigidPlant as Plant

    plant = Plant(croc, mu=MU, dt=0.002)
    q = croc.standing_configuration()
    v = np.zeros(croc.nv)
    v[:3] = [0.2, -0.1, 0.0]
    v[3:6] = [0.0, 0.0, 0.5]
    plant.reset(q, v, croc.nominal_foot_positions())
    forces = np.tile([0.0, 0.0, 50.0], (len(croc.feet), 1))
    forces[0] = [60.0, 20.0, 50.0]  # |f_t| = 63 N > μ f_z = 25 N: slips
    anchors = plant.anchors.copy()
    step = plant.step(forces, np.zeros(croc.n_torso))
    assert step.slipping.tolist() == [True] + [False] * (len(croc.feet) - 1)
    f = step.forces[0]
    assert math.hypot(f[0], f[1]) == pytest.approx(MU * f[2])
    np.testing.assert_allclose(f[:2] / np.linalg.norm(f[:2]), [60, 20] / np.hypot(60, 20))
    # the link point at the anchor, moving with the new velocity at the old configuration
    model, data = croc.model, croc.model.createData()
    pin.forwardKinematics(model, data, q, plant.v)
    joint = croc.feet[0].joint_id
    vel = pin.getVelocity(model, data, joint, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
    r = anchors[0] - data.oMi[joint].translation
    point_vel = vel.linear + np.cross(vel.angular, r)
    point_vel[2] = 0.0  # flat ground: the normal is z
    np.testing.assert_allclose(plant.anchors[0] - anchors[0], point_vel * plant.dt, atol=1e-12)
    np.testing.assert_array_equal(plant.anchors[1:], anchors[1:])
