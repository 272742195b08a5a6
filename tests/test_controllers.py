"""Controllers VF-FASA, MF-PD, DC-PD, VF-MPC against independent physics and control."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pinocchio as pin
import pytest
import scipy.linalg

from vffasa.controllers import (
    CONTROLLERS,
    DCPD,
    MFPD,
    VFFASA,
    VFMPC,
    Reference,
    make_controller,
)
from vffasa.errors import (
    ControllerError,
    GainError,
    PoleError,
    ReferenceTrajectoryError,
    UnknownNameError,
)
from vffasa.fasa import PAPER_POLES
from vffasa.robots import load
from vffasa.state import configuration_from_paper, paper_configuration


@pytest.fixture(scope="module")
def robot():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load("crocodile")


def _T(R: np.ndarray, nv: int) -> np.ndarray:
    """Pinocchio (linear, angular, torso; LOCAL) -> paper (angular, linear, torso; world)."""
    T = np.zeros((nv, nv))
    T[0:3, 3:6] = R
    T[3:6, 0:3] = R
    T[6:, 6:] = np.eye(nv - 6)
    return T


def _state(robot, seed: int = 0):
    rng = np.random.default_rng(seed)
    x = paper_configuration(robot.standing_configuration())
    x += rng.normal(scale=[0.1, 0.1, 0.3, 0.05, 0.05, 0.05] + [0.2] * robot.n_torso)
    q = configuration_from_paper(x)
    v = rng.normal(size=robot.nv)
    return q, v


def _reference_acceleration_to_pinocchio(R, v, xdd):
    """World-aligned [ω̇, p̈, q̈_t] -> Pinocchio a, from p = R v_lin differentiated by hand."""
    w = v[3:6]
    a = np.empty_like(xdd)
    a[3:6] = R.T @ xdd[0:3]
    a[0:3] = R.T @ xdd[3:6] - np.cross(w, v[0:3])
    a[6:] = xdd[6:]
    return a


def _so3_error(R, Rd):
    # Rotation vector of R Rdᵀ from the angle-axis formula (not pin.log3).
    E = R @ Rd.T
    angle = np.arccos(np.clip((np.trace(E) - 1.0) / 2.0, -1.0, 1.0))
    axis = np.array([E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]])
    return axis * (angle / (2.0 * np.sin(angle))) if angle > 1e-12 else axis / 2.0


# ---------------------------------------------------------------------------- VF-FASA law
def test_vffasa_equals_rnea_minus_damping(robot) -> None:
    rng = np.random.default_rng(1)
    q, v = _state(robot, 1)
    d = robot.dynamics(q, v)
    ref = Reference(
        paper_configuration(robot.standing_configuration()) + rng.normal(scale=0.05, size=8),
        rng.normal(size=8),
        rng.normal(size=8),
    )
    ctrl = VFFASA(robot)
    out = ctrl.virtual_force(d, ref)
    R = d.rotation
    e = np.concatenate([_so3_error(R, ref.rotation), q[0:3] - ref.q_d[3:6], q[7:] - ref.q_d[6:]])
    T = _T(R, robot.nv)
    ed = T @ v - ref.v_d
    A0 = np.array([PAPER_POLES[i] * PAPER_POLES[i + 8] for i in range(8)])
    A1 = -np.array([PAPER_POLES[i] + PAPER_POLES[i + 8] for i in range(8)])
    xdd = ref.a_d - A0 * e - A1 * ed
    a = _reference_acceleration_to_pinocchio(R, v, xdd)
    data = robot.model.createData()
    expected = pin.rnea(robot.model, data, q, v, a) + robot.damping * v
    np.testing.assert_allclose(out.u_hat, expected, rtol=1e-10, atol=1e-9)
    np.testing.assert_allclose(out.error, e, atol=1e-10)
    np.testing.assert_allclose(out.error_rate, ed, atol=1e-12)
    np.testing.assert_allclose(out.paper, T @ out.u_hat, atol=1e-9)
    # Diagonal-inertia option: differs from the full law by exactly (D - M_w) ẍ_ref in {w}.
    Mw = T @ d.M @ T.T
    diag = VFFASA(robot, diagonal_inertia=True).virtual_force(d, ref)
    np.testing.assert_allclose(
        T @ (diag.u_hat - out.u_hat), (np.diag(np.diag(Mw)) - Mw) @ xdd, atol=1e-9
    )


def _simulate(robot, ctrl, q, v, reference_at, t_end, dt):
    """Closed loop on the robot's own forward dynamics (no contacts), explicit midpoint on SE(3)."""
    model, data = robot.model, robot.model.createData()

    def accel(q, v, t):
        d = robot.dynamics(q, v)
        u = ctrl.virtual_force(d, reference_at(t)).u_hat
        return pin.aba(model, data, q, v, u + d.damping_force)  # the plant's own damping -c v

    n = round(t_end / dt)
    errors = []
    for k in range(n):
        t = k * dt
        errors.append(ctrl.virtual_force(robot.dynamics(q, v), reference_at(t)).error)
        a1 = accel(q, v, t)
        qm = pin.integrate(model, q, v * (dt / 2))
        vm = v + a1 * (dt / 2)
        a2 = accel(qm, vm, t + dt / 2)
        q = pin.integrate(model, q, vm * dt)
        v = v + a2 * dt
    return np.arange(n) * dt, np.array(errors)


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_vffasa_closed_loop_follows_the_pole_pairs(robot, axis: int) -> None:
    """With a perfect model each error coordinate is the analytic response of its two poles."""
    x0 = paper_configuration(robot.standing_configuration())
    vd = np.array([0, 0, 0, 0.1, -0.05, 0.02, 0.2, -0.1])  # moving reference (positions, torso)
    ad = np.array([0, 0, 0, 0.3, 0.2, -0.1, -0.5, 0.4])

    def reference_at(t: float) -> Reference:
        return Reference(x0 + vd * t + 0.5 * ad * t * t, vd + ad * t, ad.copy())

    e0 = np.array([0, 0, 0, 0.02, -0.015, 0.01, 0.05, -0.04])
    e0[axis] = 0.05  # one rotation axis at a time: the SO(3) error then stays on it
    de0 = np.array([0, 0, 0, -0.1, 0.2, 0.05, 0.3, 0.1])
    de0[axis] = -0.2
    xq = x0.copy()
    xq[3:] += e0[3:]
    q = configuration_from_paper(xq)
    rot = pin.exp3(e0[0:3]) @ pin.rpy.rpyToMatrix(*x0[0:3])
    q[3:7] = pin.Quaternion(rot).coeffs()
    w_world = de0[0:3]
    pdot = de0[3:6] + vd[3:6]
    v = np.concatenate([rot.T @ pdot, rot.T @ w_world, de0[6:] + vd[6:]])
    ctrl = VFFASA(robot)
    t, err = _simulate(robot, ctrl, q, v, reference_at, 0.4, 5e-4)
    for i in [axis, 3, 4, 5, 6, 7]:
        k1, k2 = PAPER_POLES[i], PAPER_POLES[i + 8]
        c2 = (de0[i] - k1 * e0[i]) / (k2 - k1)
        c1 = e0[i] - c2
        analytic = c1 * np.exp(k1 * t) + c2 * np.exp(k2 * t)
        scale = max(abs(e0[i]), abs(de0[i]) / abs(k1))
        assert np.max(np.abs(err[:, i] - analytic)) < 2e-3 * scale, i
    others = [j for j in range(3) if j != axis]
    assert np.max(np.abs(err[:, others])) < 1e-9


# ---------------------------------------------------------------------------- at rest
@pytest.mark.parametrize(
    "ctrl_cls, kwargs",
    [
        (VFFASA, {}),
        (VFFASA, {"diagonal_inertia": True}),
        (DCPD, {}),
        (DCPD, {"diagonal_inertia": True}),
        (VFMPC, {}),
    ],
)
def test_at_rest_in_the_reference_u_is_gravity(robot, ctrl_cls, kwargs) -> None:
    q, _ = _state(robot, 2)
    v = np.zeros(robot.nv)
    d = robot.dynamics(q, v)
    ref = Reference.hold(paper_configuration(q))
    out = ctrl_cls(robot, **kwargs).virtual_force(d, ref)
    G = pin.computeGeneralizedGravity(robot.model, robot.model.createData(), q)
    np.testing.assert_allclose(out.u_hat, G, atol=1e-6)
    np.testing.assert_allclose(out.error, 0.0, atol=1e-12)


def test_mfpd_sags_by_gravity_over_kp(robot) -> None:
    ctrl = MFPD(robot)
    x0 = paper_configuration(robot.standing_configuration())
    ref = Reference.hold(x0)
    q, v = robot.standing_configuration(), np.zeros(robot.nv)
    model, data = robot.model, robot.model.createData()
    dt = 1e-3
    for _ in range(6000):
        d = robot.dynamics(q, v)
        u = ctrl.virtual_force(d, ref).u_hat
        v = v + pin.aba(model, data, q, v, u + d.damping_force) * dt
        q = pin.integrate(model, q, v * dt)
    assert np.max(np.abs(v)) < 1e-5
    out = ctrl.virtual_force(robot.dynamics(q, v), ref)
    R = robot.dynamics(q, v).rotation
    G_paper = _T(R, robot.nv) @ pin.computeGeneralizedGravity(model, data, q)
    np.testing.assert_allclose(out.error, -G_paper / ctrl.kp, atol=1e-6)
    mass = pin.computeTotalMass(model)
    assert out.error[5] == pytest.approx(-mass * 9.81 / 5200.0, rel=1e-3)


# ---------------------------------------------------------------------------- VF-MPC vs LQ
def test_vfmpc_long_horizon_approaches_lq(robot) -> None:
    dt, N = 0.02, 60
    limit = VFMPC.default_force_limit(robot)
    ctrl = VFMPC(
        robot,
        horizon=N,
        control_horizon=N,
        dt=dt,
        max_force=limit,
        max_force_change=np.inf,
        force_limit=1e6 * limit,
        eps_abs=1e-10,
        max_iter=1000,
    )
    q, v = _state(robot, 4)
    v *= 0.2
    d = robot.dynamics(q, v)
    x0 = paper_configuration(robot.standing_configuration())
    ref = Reference(x0, np.zeros(8), np.zeros(8))
    out = ctrl.virtual_force(d, ref)
    assert out.status == "solved"
    # Independent LQ: continuous double integrator M_w ë = Δ, ZOH by the matrix exponential.
    m = robot.nv
    T = _T(d.rotation, m)
    Minv = np.linalg.inv(T @ d.M @ T.T)
    Ac = np.block([[np.zeros((m, m)), np.eye(m)], [np.zeros((m, m)), np.zeros((m, m))]])
    Bc = np.vstack([np.zeros((m, m)), Minv])
    big = np.zeros((3 * m, 3 * m))
    big[: 2 * m, : 2 * m] = Ac
    big[: 2 * m, 2 * m :] = Bc
    Phi = scipy.linalg.expm(big * dt)
    A, B = Phi[: 2 * m, : 2 * m], Phi[: 2 * m, 2 * m :]
    emax = np.array([np.radians(1)] * 3 + [0.01] * 3 + [np.radians(1)] * 2)
    Q = np.diag(np.concatenate([1 / emax**2, 1 / (emax / 0.1) ** 2]))
    Rw = np.diag(1 / limit**2)
    P = scipy.linalg.solve_discrete_are(A, B, Q, Rw)
    K = np.linalg.solve(Rw + B.T @ P @ B, B.T @ P @ A)
    s = np.concatenate([out.error, out.error_rate])
    delta_lq = -K @ s
    # Feedforward computed independently: rnea with the reference acceleration, minus f_r.
    a_ff = _reference_acceleration_to_pinocchio(d.rotation, v, ref.a_d)
    ff = pin.rnea(robot.model, robot.model.createData(), q, v, a_ff) + robot.damping * v
    delta_mpc = T @ (out.u_hat - ff)
    np.testing.assert_allclose(delta_mpc, delta_lq, rtol=1e-3, atol=1e-3 * np.abs(delta_lq).max())


def test_vfmpc_respects_the_box_and_stays_real_time_sized(robot) -> None:
    limit = np.full(8, 30.0)
    limit[5] = 400.0  # holds gravity
    ctrl = VFMPC(robot, force_limit=limit)
    q, v = _state(robot, 5)
    d = robot.dynamics(q, v)
    ref = Reference.hold(paper_configuration(robot.standing_configuration()))
    for _ in range(3):
        out = ctrl.virtual_force(d, ref)
        assert out.status == "solved"
        assert np.all(np.abs(out.paper) <= limit * (1 + 1e-6))
    assert out.plan is not None and out.plan.shape == (3, 8)
    ctrl.reset()
    assert ctrl.last_status == "not run"


# ---------------------------------------------------------------------------- registry, misc
def test_registry_and_parameters(robot) -> None:
    assert set(CONTROLLERS) == {"vf-fasa", "mf-pd", "dc-pd", "vf-mpc", "vf-mpc-paper"}
    q, v = _state(robot, 6)
    d = robot.dynamics(q, v)
    ref = Reference.hold(paper_configuration(robot.standing_configuration()))
    for name in CONTROLLERS:
        ctrl = make_controller(name, robot)
        assert ctrl.name == name
        json.dumps(ctrl.parameters())
        out = ctrl.virtual_force(d, ref)
        assert out.u_hat.shape == (8,) and np.all(np.isfinite(out.u_hat))
        ctrl.reset()
    with pytest.raises(UnknownNameError, match="vf-fasa"):
        make_controller("lqr", robot)


def test_paper_pd_gains(robot) -> None:
    mf, dc = MFPD(robot), DCPD(robot)
    np.testing.assert_array_equal(mf.kp, [120, 120, 140, 3000, 2800, 5200, 110, 110])
    np.testing.assert_array_equal(mf.kd, [10, 10, 10, 300, 300, 800, 10, 10])
    np.testing.assert_array_equal(dc.kd, [10, 10, 10, 300, 300, 400, 10, 10])


def test_robot_without_torso_joints() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        solo = load("solo12")
    assert solo.n_torso == 0
    q = solo.standing_configuration()
    d = solo.dynamics(q, np.zeros(6))
    ref = Reference.hold(paper_configuration(q))
    G = pin.computeGeneralizedGravity(solo.model, solo.model.createData(), q)
    for name in CONTROLLERS:
        ctrl = make_controller(name, solo)
        out = ctrl.virtual_force(d, ref)
        if name != "mf-pd":
            np.testing.assert_allclose(out.u_hat, G, atol=1e-6)
    assert MFPD(solo).kp.shape == (6,)


# ---------------------------------------------------------------------------- bad inputs
@pytest.mark.parametrize("cls", [MFPD, DCPD])
def test_bad_gains(robot, cls) -> None:
    with pytest.raises(GainError, match="expected 8"):
        cls(robot, kp=[1.0] * 7)
    with pytest.raises(GainError, match="pz"):
        cls(robot, kd=[10, 10, 10, 300, 300, -1, 10, 10])
    with pytest.raises(GainError, match="finite"):
        cls(robot, kp=[np.nan] + [1.0] * 7)


def test_bad_poles(robot) -> None:
    k = PAPER_POLES.copy()
    k[2] = 1.0
    with pytest.raises(PoleError, match="pole 2"):
        VFFASA(robot, poles=k)
    with pytest.raises(PoleError, match="16 poles"):
        VFFASA(robot, poles=PAPER_POLES[:12])
    k = PAPER_POLES.copy()
    k[8] = k[0]
    with pytest.raises(PoleError, match="roll"):
        VFFASA(robot, poles=k)


def test_bad_mpc_parameters(robot) -> None:
    with pytest.raises(ControllerError):
        VFMPC(robot, horizon=3, control_horizon=4)
    with pytest.raises(ControllerError):
        VFMPC(robot, dt=0.0)
    with pytest.raises(ControllerError):
        VFMPC(robot, max_error=0.0)
    with pytest.raises(GainError):
        VFMPC(robot, force_limit=[1.0] * 5)


@pytest.mark.parametrize("name", sorted(CONTROLLERS))
def test_bad_references(robot, name) -> None:
    ctrl = make_controller(name, robot)
    d = robot.dynamics(*_state(robot, 7))
    good = paper_configuration(robot.standing_configuration())
    with pytest.raises(ReferenceTrajectoryError, match="expected"):
        ctrl.virtual_force(d, Reference.hold(good[:7]))
    for field in range(3):
        arrays = [good.copy(), np.zeros(8), np.zeros(8)]
        arrays[field][4] = np.nan
        with pytest.raises(ReferenceTrajectoryError, match="non-finite"):
            ctrl.virtual_force(d, Reference(*arrays))
    arrays = [list(good), [0.0] * 8, [0.0] * 8]
    out = ctrl.virtual_force(d, Reference(*arrays))  # sequences are accepted
    assert np.all(np.isfinite(out.u_hat))
