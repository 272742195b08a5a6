"""MuJoCo ↔ Pinocchio: kinematics, mass matrix and bias forces of the full model agree.

The oracle is the other engine: Pinocchio's CRBA/RNEA of the whole URDF (legs included) against
MuJoCo's ``mj_fullM`` and ``qfrc_bias`` through the state map, at random states, to 1e-8 relative.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest

import vffasa
from vffasa.sim.mujoco_model import build_mujoco_model, mujoco_urdf
from vffasa.sim.mujoco_state import MuJoCoStateMap
from vffasa.sim.noise import NoiseModel


def _random_state(robot: vffasa.Robot, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    full = robot.full_model
    q = pin.randomConfiguration(
        full, -np.ones(full.nq), np.ones(full.nq)
    )  # joint limits for the joints, ±1 m base box
    q[3:7] = pin.Quaternion(pin.exp3(rng.normal(size=3))).coeffs()
    v = rng.normal(size=full.nv)
    return q, v


@pytest.mark.parametrize("name", ["crocodile-full", "solo12", "go2", "anymal"])
def test_full_model_dynamics_agree(name: str) -> None:
    robot = vffasa.robots.load(name)
    mj = build_mujoco_model(robot)
    smap = MuJoCoStateMap(mj)
    model, data = mj.model, mujoco.MjData(mj.model)
    full = robot.full_model
    if mj.dropped_inertials:  # ANYmal's 1e-6-kg placeholder: compare with the URDF MuJoCo read
        full = pin.buildModelFromXML(mujoco_urdf(robot)[0], pin.JointModelFreeFlyer())
        assert [str(n) for n in full.names] == [str(n) for n in robot.full_model.names]
    pdata = full.createData()
    rng = np.random.default_rng(0)
    for _ in range(5):
        q, v = _random_state(robot, rng)
        smap.to_mujoco(q, v, data)
        mujoco.mj_forward(model, data)
        # Round trip.
        q2, v2 = smap.to_pinocchio(data)
        np.testing.assert_allclose(q2, q, atol=1e-14)
        np.testing.assert_allclose(v2, v, atol=1e-13)
        # Forward kinematics: every foot frame and every body origin.
        pin.framesForwardKinematics(full, pdata, q)
        for foot, site in zip(robot.feet, mj.foot_sites, strict=True):
            p_pin = pdata.oMf[full.getFrameId(foot.frame)].translation
            np.testing.assert_allclose(data.site_xpos[site], p_pin, atol=1e-12)
        for b in range(1, model.nbody):
            body = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b)
            if full.existFrame(body):
                p_pin = pdata.oMf[full.getFrameId(body)].translation
                np.testing.assert_allclose(data.xpos[b], p_pin, atol=1e-12)
        # Mass matrix and bias forces: M_pin = Tᵀ M_mj T, nle_pin = Tᵀ (qfrc_bias + M_mj Ṫ v).
        T = smap.velocity_map(data)
        M_mj = np.zeros((model.nv, model.nv))
        mujoco.mj_fullM(model, data, M_mj)
        M_pin = pin.crba(full, pdata, q)
        M_pin = np.triu(M_pin) + np.triu(M_pin, 1).T
        M_map = T.T @ M_mj @ T
        scale_m = np.abs(M_pin).max()
        assert np.abs(M_map - M_pin).max() <= 1e-8 * scale_m
        nle = pin.rnea(full, pdata, q, v, np.zeros(full.nv))
        nle_map = smap.bias_to_pinocchio(data, v, M_mj)
        assert np.abs(nle_map - nle).max() <= 1e-8 * np.abs(nle).max()
        # The force map is the dual of the velocity map: τ · v is the same power.
        tau = rng.normal(size=full.nv)
        assert smap.generalized_force_to_mujoco(tau, data) @ data.qvel == pytest.approx(
            tau @ v, rel=1e-12
        )


def test_measure_reads_mujoco_and_adds_the_rigid_paths_noise() -> None:
    robot = vffasa.robots.load("crocodile-full")
    mj = build_mujoco_model(robot)
    smap = MuJoCoStateMap(mj)
    data = mujoco.MjData(mj.model)
    rng = np.random.default_rng(1)
    q, v = _random_state(robot, rng)
    smap.to_mujoco(q, v, data)
    mujoco.mj_kinematics(mj.model, data)
    stance = [True, False, True, True]
    normals = np.tile([0.0, 0.0, 1.0], (4, 1))
    state, contacts, q_meas, _ = smap.measure(data, stance, normals)
    np.testing.assert_allclose(q_meas, q, atol=1e-14)
    assert state.joint_names == tuple(str(n) for n in robot.full_model.names[2:])
    assert contacts.stance == ("rf", "rh", "lh")
    pdata = robot.full_model.createData()
    pin.framesForwardKinematics(robot.full_model, pdata, q)
    want = [
        pdata.oMf[robot.full_model.getFrameId(f"{f}_foot")].translation for f in contacts.stance
    ]
    np.testing.assert_allclose(contacts.positions, want, atol=1e-12)
    # Noise: base/torso perturbed with the paper's σ, legs exact, the same seed the same draw.
    _, _, q_a, _ = smap.measure(data, stance, normals, NoiseModel("high", seed=4))
    _, c_b, q_b, _ = smap.measure(data, stance, normals, NoiseModel("high", seed=4))
    np.testing.assert_array_equal(q_a, q_b)
    legs = [i for i in range(7, robot.full_model.nq) if i not in smap._torso_full_q]
    np.testing.assert_array_equal(q_a[legs], q[legs])
    assert 1e-4 < np.abs(q_a[:3] - q[:3]).max() < 0.06  # σ = 10 mm
    assert 1e-4 < np.abs(c_b.positions - contacts.positions).max() < 0.03  # σ = 5 mm


def test_acceleration_map_against_finite_differences() -> None:
    """MuJoCo's qacc mapped to Pinocchio's v̇ equals ABA of the full model at the same state."""
    robot = vffasa.robots.load("crocodile-full")
    mj = build_mujoco_model(robot)
    smap = MuJoCoStateMap(mj)
    data = mujoco.MjData(mj.model)
    rng = np.random.default_rng(5)
    q, v = _random_state(robot, rng)
    q[2] = 3.0  # in the air: no contacts
    smap.to_mujoco(q, v, data)
    data.qpos[smap.mj_q] = 0.0  # away from the joint limits
    q[smap.pin_q] = 0.0
    tau = rng.normal(size=robot.full_model.nv - 6)
    data.ctrl[:] = 0.0
    data.qfrc_applied[:] = smap.generalized_force_to_mujoco(np.r_[np.zeros(6), tau], data)
    mujoco.mj_forward(mj.model, data)
    full = robot.full_model
    # MuJoCo adds joint damping as a passive force: give Pinocchio the same.
    tau_total = np.r_[np.zeros(6), tau] - np.asarray(full.damping) * v
    a_pin = pin.aba(full, full.createData(), q, v, tau_total)
    np.testing.assert_allclose(smap.acceleration_to_pinocchio(data, v), a_pin, rtol=1e-8, atol=1e-8)
    # The batched map (the loop's, after a run) on the same state, given its orientation.
    R = pin.Quaternion(q[3:7]).normalized().toRotationMatrix()
    batch = smap.accelerations_to_pinocchio(np.tile(data.qacc, (2, 1)), np.tile(v, (2, 1)), [R, R])
    np.testing.assert_allclose(batch, [a_pin, a_pin], rtol=1e-8, atol=1e-8)
