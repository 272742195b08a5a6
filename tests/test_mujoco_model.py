"""The MuJoCo model builder: mass, frames, friction, terrain and the URDFs MuJoCo refuses."""

from __future__ import annotations

import warnings

import mujoco
import numpy as np
import pinocchio as pin
import pytest

import vffasa
from vffasa.sim.mujoco_model import (
    PLACEHOLDER_MASS,
    MuJoCoModelError,
    MuJoCoSettings,
    build_mujoco_model,
)
from vffasa.sim.terrain import Slope, rugged


@pytest.fixture(scope="module")
def croc() -> vffasa.Robot:
    return vffasa.robots.load("crocodile-full")


def test_mass_and_actuators_are_the_urdfs(croc: vffasa.Robot) -> None:
    mj = build_mujoco_model(croc)
    model = mj.model
    assert model.nq == croc.full_model.nq and model.nv == croc.full_model.nv
    assert mj.mass == pytest.approx(pin.computeTotalMass(croc.full_model), rel=1e-12)
    assert model.nu == croc.full_model.nv - 6
    # Every actuator is a motor clipped at the URDF's effort limit of its joint.
    for a in range(model.nu):
        joint = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, model.actuator_trnid[a][0])
        jid = croc.full_model.getJointId(joint)
        limit = croc.full_model.effortLimit[croc.full_model.joints[jid].idx_v]
        assert model.actuator_ctrlrange[a].tolist() == [-limit, limit]
        assert model.actuator_gainprm[a][0] == 1.0 and model.actuator_biastype[a] == 0
    # Joint damping from the URDF (0.007 on the torso joints), elliptic cones, μ on every geom.
    for name in ("q_f1", "q_h1"):
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        assert model.dof_damping[model.jnt_dofadr[jid]] == pytest.approx(0.007)
    assert model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    assert np.all(model.geom_friction[:, 0] == 0.5)
    assert model.opt.timestep == MuJoCoSettings().timestep


def test_foot_frames_survive_and_sit_on_the_ground(croc: vffasa.Robot) -> None:
    mj = build_mujoco_model(croc)
    data = mujoco.MjData(mj.model)
    mujoco.mj_kinematics(mj.model, data)  # qpos0: base at the origin, joints at 0 = reference
    pdata = croc.full_model.createData()
    pin.framesForwardKinematics(croc.full_model, pdata, croc.reference_configuration)
    for foot, site in zip(croc.feet, mj.foot_sites, strict=True):
        fid = croc.full_model.getFrameId(foot.frame)
        np.testing.assert_allclose(data.site_xpos[site], pdata.oMf[fid].translation, atol=1e-12)
    # The crocodile's foot spheres touch the ground at the foot frame: no ground offset.
    assert abs(mj.ground_offset) < 1e-12


@pytest.mark.parametrize("name", ["solo12", "go2", "anymal"])
def test_example_robot_data_quadrupeds_build(name: str) -> None:
    robot = vffasa.robots.load(name)
    mj = build_mujoco_model(robot)
    assert all(len(g) >= 1 for g in mj.foot_geoms)
    # Only placeholder links (< 1e-4 kg, singular inertia) lose their inertial.
    urdf_mass = pin.computeTotalMass(robot.full_model)
    lower = urdf_mass - PLACEHOLDER_MASS * len(mj.dropped_inertials)
    assert lower - 1e-12 <= mj.mass <= urdf_mass + 1e-12


def test_height_field_and_slope_match_the_terrain(croc: vffasa.Robot) -> None:
    rng = np.random.default_rng(3)
    for terrain in (rugged(seed=2), Slope(15.0, "up"), Slope(10.0, "across")):
        mj = build_mujoco_model(croc, terrain)
        data = mujoco.MjData(mj.model)
        data.qpos[2] = 5.0  # robot out of the rays' way
        mujoco.mj_forward(mj.model, data)
        gid = np.array([-1], dtype=np.int32)
        for _ in range(50):
            x, y = rng.uniform(-0.8, 2.5), rng.uniform(-0.8, 0.8)
            d = mujoco.mj_ray(
                mj.model, data, np.array([x, y, 2.0]), np.array([0, 0, -1.0]), None, 1, -1, gid
            )
            assert gid[0] == mj.ground_geom
            assert 2.0 - d == pytest.approx(terrain.height(x, y) - mj.ground_offset, abs=1e-8)


def test_a_urdf_mujoco_refuses_is_one_line_naming_the_link() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        robot = vffasa.robots.load("crocodile-published")
    with pytest.raises(MuJoCoModelError) as info:
        build_mujoco_model(robot)
    message = str(info.value)
    assert "\n" not in message and "'b_f1'" in message and "crocodile-full" in message
    assert info.value.element == "b_f1"
    assert isinstance(info.value, vffasa.errors.VFFASAError)
