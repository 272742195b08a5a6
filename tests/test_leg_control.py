"""The leg layer against Pinocchio's constrained dynamics of the full model (a KKT solve)."""

from __future__ import annotations

import time
import warnings

import numpy as np
import pinocchio as pin
import pytest

import vffasa
from vffasa.errors import ConfigurationError
from vffasa.leg_control import LegController, LegGains, SwingTarget
from vffasa.legs import LegKinematics

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def _static_allocation(robot: vffasa.Robot, q: np.ndarray, lc: LegController) -> np.ndarray:
    """Foot forces (n_feet, 3) and torso torques balancing gravity on base + torso rows."""
    model, data = robot.full_model, robot.full_model.createData()
    pin.computeJointJacobians(model, data, q)
    pin.framesForwardKinematics(model, data, q)
    G = pin.computeGeneralizedGravity(model, data, q)
    Jc = np.vstack([pin.getFrameJacobian(model, data, f, LWA)[:3] for f in lc.frame_ids])
    rows = np.r_[np.arange(6), lc.torso_v]
    # Unknowns: 3 k forces and the torso torques; rows: base and torso of G = Jcᵀ f + S τ.
    A = np.hstack([Jc[:, rows].T, np.eye(len(rows))[:, 6:]])
    x = np.linalg.lstsq(A, G[rows], rcond=None)[0]
    return x[: 3 * lc.n_feet].reshape(lc.n_feet, 3), x[3 * lc.n_feet :]


@pytest.mark.parametrize("name", ["crocodile-full", "solo12"])
def test_stance_torques_make_the_ground_carry_the_commanded_forces(name: str) -> None:
    robot = vffasa.robots.load(name)
    lc = LegController(robot)
    model = robot.full_model
    q = robot.reference_configuration.copy()
    q[2] = 0.3
    q[3:7] = pin.Quaternion(pin.rpy.rpyToMatrix(0.05, -0.03, 0.1)).coeffs()
    v = np.zeros(model.nv)
    forces, torso = _static_allocation(robot, q, lc)
    cmd = lc.command(q, v, [True] * lc.n_feet, forces, torso)
    assert not cmd.saturated.any()
    # Constrained forward dynamics with every foot a rigid point contact: Pinocchio's KKT solve.
    data = model.createData()
    pin.computeJointJacobians(model, data, q)
    pin.framesForwardKinematics(model, data, q)
    Jc = np.vstack([pin.getFrameJacobian(model, data, f, LWA)[:3] for f in lc.frame_ids])
    tau = np.r_[np.zeros(6), cmd.torques]
    a = pin.forwardDynamics(model, data, q, v, tau, Jc, np.zeros(Jc.shape[0]), 1e-12)
    lam = np.asarray(data.lambda_c).reshape(lc.n_feet, 3)
    np.testing.assert_allclose(lam, forces, atol=1e-6 * np.abs(forces).max())
    assert np.abs(a).max() < 1e-6  # static balance: nothing moves


def test_null_space_posture_does_not_change_the_foot_force() -> None:
    robot = vffasa.robots.load("crocodile-full")
    # An undamped pseudoinverse: with λ = 1e-3 m, N leaks λ²/σ_min² ≈ 2e-3 into range(Jᵀ).
    lc = LegController(robot, LegGains(damping=1e-7))
    q = robot.reference_configuration.copy()
    q[2] = 0.2
    q[lc.leg_q[0]] += np.array([0.1, -0.05, 0.08, 0.1])  # off the posture
    v = np.zeros(robot.full_model.nv)
    f = np.tile([0.0, 0.0, 70.0], (4, 1))
    with_post = lc.command(q, v, [True] * 4, f, np.zeros(2))
    lc0 = LegController(robot, LegGains(posture_frequency=0.0, damping=1e-7))
    without = lc0.command(q, v, [True] * 4, f, np.zeros(2))
    d = with_post.leg_torques[0] - without.leg_torques[0]
    assert np.abs(d).max() > 1e-3  # the posture term acts …
    data = robot.full_model.createData()
    J = pin.computeFrameJacobian(robot.full_model, data, q, lc.frame_ids[0], LWA)[:3, lc.leg_v[0]]
    # … only in the leg's null space: no static foot force Δf has Jᵀ Δf = Δτ.
    df = np.linalg.lstsq(J.T, d, rcond=None)[0]
    assert np.linalg.norm(J.T @ df) < 1e-6 * np.linalg.norm(d)


def test_efforts_are_clipped_and_reported() -> None:
    robot = vffasa.robots.load("crocodile-full")
    lc = LegController(robot)
    q = robot.reference_configuration.copy()
    q[2] = 0.2
    f = np.tile([0.0, 0.0, 2000.0], (4, 1))
    cmd = lc.command(q, np.zeros(robot.full_model.nv), [True] * 4, f, np.array([500.0, 0.0]))
    assert cmd.saturated.any()
    assert np.all(np.abs(cmd.torques) <= lc.effort_limit)
    sat = cmd.saturated
    np.testing.assert_array_equal(np.abs(cmd.torques[sat]), lc.effort_limit[sat])
    with pytest.raises(ConfigurationError):
        lc.command(q, np.zeros(robot.full_model.nv), [True] * 4, f * np.nan, np.zeros(2))


def test_swing_feed_forward_accelerates_a_free_leg_as_asked() -> None:
    """A leg of a robot whose base is held (all other feet and the base fixed): the ID term."""
    robot = vffasa.robots.load("solo12")
    # No impedance, no posture, an undamped pseudoinverse (λ = 1e-3 m would bias a by λ²/σ²).
    gains = LegGains(swing_frequency=0.0, posture_frequency=0.0, damping=1e-7)
    lc = LegController(robot, gains)
    model = robot.full_model
    q = robot.reference_configuration.copy()
    q[2] = 0.3
    rng = np.random.default_rng(2)
    v = np.zeros(model.nv)
    v[lc.leg_v[0]] = rng.normal(size=3)
    a_d = np.array([1.0, -2.0, 3.0])
    cmd = lc.command(
        q,
        v,
        [False, True, True, True],
        np.zeros((4, 3)),
        np.zeros(0),
        {0: SwingTarget(np.zeros(3), np.zeros(3), a_d)},
    )
    # Oracle: ABA of the leg with the base and the other legs welded (a fixed-base sub-model).
    lock = [j for j in range(1, model.njoints) if model.joints[j].idx_v not in lc.leg_v[0]]
    sub = pin.buildReducedModel(model, lock, q)
    qs = q[lc.leg_q[0]]
    vs = v[lc.leg_v[0]]
    acc = pin.aba(sub, sub.createData(), qs, vs, cmd.torques[lc.leg_v[0] - 6])
    sd = sub.createData()
    fid = sub.getFrameId(model.frames[lc.frame_ids[0]].name)
    pin.forwardKinematics(sub, sd, qs, vs, acc)
    pin.updateFramePlacements(sub, sd)
    foot_acc = pin.getFrameClassicalAcceleration(sub, sd, fid, LWA).linear
    np.testing.assert_allclose(foot_acc, a_d, atol=1e-8)


def test_leg_layer_cost() -> None:
    robot = vffasa.robots.load("crocodile-full")
    lc = LegController(robot)
    q = robot.reference_configuration.copy()
    q[2] = 0.2
    v = np.zeros(robot.full_model.nv)
    f = np.tile([0.0, 0.0, 70.0], (4, 1))
    target = {1: SwingTarget(np.zeros(3), np.zeros(3), np.zeros(3))}
    for _ in range(20):
        lc.command(q, v, [True, False, True, True], f, np.zeros(2), target)
    t0 = time.perf_counter()
    for _ in range(200):
        lc.command(q, v, [True, False, True, True], f, np.zeros(2), target)
    per_call = (time.perf_counter() - t0) / 200
    assert per_call < 2e-3  # generous: ~0.1 ms on a 2-core EPYC; a cap against a per-leg loop


def test_as_a_control_steps_leg_layer_on_mujoco() -> None:
    """ControlStep(..., legs=LegController): the driver's loop, measured joints in, torques out."""
    from vffasa.allocation import QPAllocator
    from vffasa.control_step import ControlStep
    from vffasa.controllers import VFFASA, Reference
    from vffasa.sim.mujoco_plant import MuJoCoPlant

    robot = vffasa.robots.load("crocodile-full")
    plant = MuJoCoPlant(robot)
    plant.reset(robot.standing_configuration(), robot.nominal_foot_positions())
    step = ControlStep(robot, VFFASA(robot), QPAllocator(robot, mu=0.45), legs=LegController(robot))
    ref = Reference.hold(np.r_[np.zeros(5), robot.standing_height, robot.torso_reference()])
    smap = plant.map
    for _ in range(250):  # 0.5 s
        contacts = plant.contacts
        state, meas, _, _ = smap.measure(plant.data, contacts.in_contact, contacts.normals)
        out = step(state, meas, ref)
        tau = np.zeros(robot.full_model.nv - 6)
        names = list(smap.joint_names)
        tau[[names.index(n) for n in out.joint_names]] = out.joint_torques
        tau[[names.index(n) for n in robot.torso_joints]] = out.torso_torques
        contacts = plant.step(tau)
    weight = pin.computeTotalMass(robot.full_model) * 9.81
    assert contacts.in_contact.all()
    assert abs(contacts.forces[:, 2].sum() - weight) < 0.01 * weight
    assert abs(plant.state()[0][2] - robot.standing_height) < 1e-3


def test_every_non_finite_input_entry_is_refused_by_name() -> None:
    """NaN or inf in any entry of q, v, a force (a swing foot's too) or a torso torque raises."""
    robot = vffasa.robots.load("crocodile-full")
    lc = LegController(robot)
    model = robot.full_model
    q0 = robot.reference_configuration.copy()
    q0[2] = 0.2
    v0, f0, t0 = np.zeros(model.nv), np.tile([0.0, 0.0, 70.0], (4, 1)), np.zeros(2)
    swing = [False, True, True, True]
    cases = []
    for bad in (np.nan, np.inf, -np.inf):
        for i in range(model.nq):
            cases.append(("q", (np.where(np.arange(model.nq) == i, bad, q0), v0, f0, t0)))
        for i in range(model.nv):
            cases.append(("v", (q0, np.where(np.arange(model.nv) == i, bad, v0), f0, t0)))
        for i in range(12):
            f = f0.copy()
            f.ravel()[i] = bad
            cases.append(("forces", (q0, v0, f, t0)))
        cases.append(("torso", (q0, v0, f0, np.array([0.0, bad]))))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # refused before any arithmetic: no numpy warning
        for label, (q, v, f, t) in cases:
            with pytest.raises(ConfigurationError, match=f"input {label} is not finite"):
                lc.command(q, v, swing, f, t)


def test_huge_finite_inputs_are_not_taken_for_non_finite() -> None:
    """A finite torso torque of 1e200 N m (its square overflows) is clipped, not refused."""
    robot = vffasa.robots.load("crocodile-full")
    lc = LegController(robot)
    model = robot.full_model
    q0 = robot.reference_configuration.copy()
    q0[2] = 0.2
    f0 = np.tile([0.0, 0.0, 70.0], (4, 1))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # the overflow of the fast test
        cmd = lc.command(q0, np.zeros(model.nv), [True] * 4, f0, np.array([0.0, 1e200]))
    torso = [model.joints[model.getJointId(n)].idx_v - 6 for n in robot.torso_joints]
    assert cmd.unclipped[torso[1]] == 1e200
    assert cmd.torques[torso[1]] == lc.effort_limit[torso[1]]
    assert cmd.saturated[torso[1]] and not cmd.saturated[torso[0]]


def _reference_torques(
    robot: vffasa.Robot,
    lc: LegController,
    q: np.ndarray,
    v: np.ndarray,
    stance: np.ndarray,
    forces: np.ndarray,
    torso: np.ndarray,
    swing: dict[int, SwingTarget],
) -> np.ndarray:
    """The module docstring's equations leg by leg, with dense linear algebra (no batching).

    Pinocchio's public API only: the symmetric CRBA, nle, LWA frame Jacobians and the frame's
    classical acceleration at v̇ = 0 (J̇ v); J⁺ = Jᵀ (J Jᵀ + λ² I)⁻¹ and N = I − J⁺ J formed.
    """
    model = robot.full_model
    data = model.createData()
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    h = pin.nonLinearEffects(model, data, q, v)
    pin.computeJointJacobians(model, data, q)
    pin.framesForwardKinematics(model, data, q)
    q_ref = robot.reference_configuration
    g = lc.gains
    kp_p, kd_p = g.pd("posture")
    kp_j, kd_j = g.pd("joint")
    kp_s, kd_s = g.pd("swing")
    tau = np.full(model.nv, np.nan)
    for i, leg in enumerate(LegKinematics(robot).legs):
        iv, iq = leg.idx_v, leg.idx_q
        J6 = pin.getFrameJacobian(model, data, leg.frame_id, LWA)
        J = J6[:3, iv]
        J_pinv = J.T @ np.linalg.inv(J @ J.T + g.damping**2 * np.eye(3))
        N = np.eye(len(iv)) - J_pinv @ J
        M_ll = M[np.ix_(iv, iv)]
        t = h[iv] + N @ M_ll @ (kp_p * (q_ref[iq] - q[iq]) - kd_p * v[iv])
        if stance[i]:
            t -= J.T @ forces[i]
        elif i in swing:
            target = swing[i]
            p = data.oMf[leg.frame_id].translation.copy()
            p_dot = J6[:3] @ v
            d2 = model.createData()
            pin.forwardKinematics(model, d2, q, v, np.zeros(model.nv))
            drift = pin.getFrameClassicalAcceleration(model, d2, leg.frame_id, LWA).linear
            a_cmd = (
                target.acceleration
                + kp_s * (target.position - p)
                + kd_s * (target.velocity - p_dot)
                - drift
            )
            t += M_ll @ J_pinv @ a_cmd
        tau[iv] = t
    torso_ids = [model.getJointId(n) for n in robot.torso_joints]
    for n, jid in zip(robot.torso_joints, torso_ids, strict=True):
        tau[model.joints[jid].idx_v] = torso[robot.torso_joints.index(n)]
    for j in range(2, model.njoints):
        iv, iq = model.joints[j].idx_v, model.joints[j].idx_q
        if np.isnan(tau[iv]):  # neither leg nor torso: PD on its own inertia plus its bias row
            tau[iv] = M[iv, iv] * (kp_j * (q_ref[iq] - q[iq]) - kd_j * v[iv]) + h[iv]
    assert not np.isnan(tau[6:]).any()
    return tau[6:]


@pytest.mark.parametrize("name", ["crocodile-full", "solo12"])
def test_torques_equal_the_equations_leg_by_leg(name: str) -> None:
    """Random states, stance sets and swing targets: the batched layer equals a per-leg loop."""
    robot = vffasa.robots.load(name)
    lc = LegController(robot)
    model = robot.full_model
    rng = np.random.default_rng(7)
    k = lc.n_feet
    for trial in range(12):
        q = robot.reference_configuration.copy()
        q[2] = 0.3
        q[3:7] = pin.Quaternion(pin.exp3(0.2 * rng.normal(size=3))).coeffs()
        q[7:] += 0.2 * rng.normal(size=model.nq - 7)
        v = rng.normal(size=model.nv)
        stance = rng.random(k) < 0.6
        stance[trial % k] = True
        forces = rng.normal(size=(k, 3)) * 20.0
        torso = rng.normal(size=robot.n_torso)
        swing = {
            i: SwingTarget(rng.normal(size=3) * 0.2, rng.normal(size=3), rng.normal(size=3))
            for i in range(k)
            if rng.random() < 0.7  # some swing feet have no target: posture only
        }
        cmd = lc.command(q, v, stance, forces, torso, swing)
        ref = _reference_torques(robot, lc, q, v, stance, forces, torso, swing)
        np.testing.assert_allclose(cmd.unclipped, ref, rtol=1e-9, atol=1e-9 * np.abs(ref).max())


@pytest.mark.parametrize("part", ["q", "v", "torso"])
def test_inputs_of_the_wrong_size_are_refused(part: str) -> None:
    """One entry too many or too few in q, v or the torso torques raises, naming the shapes."""
    robot = vffasa.robots.load("crocodile-full")
    lc = LegController(robot)
    model = robot.full_model
    q0 = robot.reference_configuration.copy()
    q0[2] = 0.2
    args = {"q": q0, "v": np.zeros(model.nv), "torso": np.zeros(2)}
    f0 = np.tile([0.0, 0.0, 70.0], (4, 1))
    for extra in (1, -1):
        bad = dict(args)
        bad[part] = np.zeros(args[part].shape[0] + extra)
        with pytest.raises(ConfigurationError, match="expected"):
            lc.command(bad["q"], bad["v"], [True] * 4, f0, bad["torso"])
    with pytest.raises(ConfigurationError, match="expected"):  # a matrix, not a vector
        lc.command(q0[None, :], args["v"], [True] * 4, f0, args["torso"])
