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
from vffasa.sim.mujoco_state import MuJoCoStateMap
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


@pytest.mark.parametrize("name", ["solo12", "go2"])
def test_the_ground_is_where_the_foot_spheres_reach(name: str) -> None:
    """MuJoCo's own collision says the lowered ground touches the feet at the reference pose.

    The ground plane is moved down by the foot spheres' clearance below the foot frames, so
    that the frames stand on the terrain as in the controller's model. The oracle is MuJoCo's
    narrow phase: with the root lifted by h, every foot sphere is h above the ground (contact
    distance), i.e. the plane really moved (a compiled geom_pos patched after compilation is
    ignored by MuJoCo for a geom in its body's frame).
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        robot = vffasa.robots.load(name)
    mj = build_mujoco_model(robot)
    assert mj.ground_offset > 1e-3  # spheres centred at the foot frames, radius 10 mm
    model = mj.model
    model.geom_margin[mj.ground_geom] = 0.1  # report contacts up to 10 cm apart
    data = mujoco.MjData(model)
    q = robot.reference_configuration.copy()
    pdata = robot.full_model.createData()
    pin.framesForwardKinematics(robot.full_model, pdata, q)
    frames = [robot.full_model.getFrameId(f.frame) for f in robot.feet]
    q[2] = 0.004 - min(pdata.oMf[f].translation[2] for f in frames)  # lowest frame 4 mm up
    pin.framesForwardKinematics(robot.full_model, pdata, q)
    MuJoCoStateMap(mj).to_mujoco(q, np.zeros(robot.full_model.nv), data)
    mujoco.mj_forward(model, data)
    dist = {int(g): float(c.dist) for c in data.contact[: data.ncon] for g in c.geom}
    for f, geoms in zip(frames, mj.foot_geoms, strict=True):
        # The sphere's clearance below its frame is the ground's offset: dist = frame height.
        assert min(dist[g] for g in geoms) == pytest.approx(pdata.oMf[f].translation[2], abs=1e-9)


def test_contact_sensors_report_the_contact_lists_net_force(croc: vffasa.Robot) -> None:
    """Each foot geom's contact sensor equals the sum of mj_contactForce over its contacts."""
    mj = build_mujoco_model(croc, Slope(10.0, "up", 0.5))
    model, data = mj.model, mujoco.MjData(mj.model)
    data.qpos[2] = 0.19  # dropped on the slope: every foot touches, with friction
    mujoco.mj_forward(model, data)
    for _ in range(60):
        mujoco.mj_step(model, data)
    assert data.ncon >= 4
    f6 = np.zeros(6)
    for adr, foot in zip(mj.contact_sensor_adr, mj.contact_sensor_foot, strict=True):
        want, n = np.zeros(3), 0
        for i in range(data.ncon):
            c = data.contact[i]
            g = int(c.geom[1] if c.geom[0] == mj.ground_geom else c.geom[0])
            if mj.geom_foot[g] != foot:
                continue
            mujoco.mj_contactForce(model, data, i, f6)
            sign = 1.0 if c.geom[0] == mj.ground_geom else -1.0
            want += sign * f6[:3] @ c.frame.reshape(3, 3)
            n += 1
        assert data.sensordata[adr] == n
        np.testing.assert_allclose(data.sensordata[adr + 1 : adr + 4], want, atol=1e-9)
        assert n == 0 or want @ mj.terrain.normal(0.0, 0.0) > 0.0  # the ground pushes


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
