"""The MuJoCo plant and closed loop: contact forces, standing balance, bad input."""

from __future__ import annotations

from dataclasses import replace

import mujoco
import numpy as np
import pinocchio as pin
import pytest

import vffasa
from vffasa.allocation import QPAllocator
from vffasa.controllers import VFFASA
from vffasa.errors import ConfigurationError
from vffasa.leg_control import LegController, LegGains
from vffasa.sim.mujoco_loop import simulate_mujoco
from vffasa.sim.mujoco_plant import MuJoCoPlant
from vffasa.sim.scenarios import make_scenario

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@pytest.fixture(scope="module")
def croc() -> vffasa.Robot:
    return vffasa.robots.load("crocodile-full")


def test_foot_forces_are_mujocos_contact_forces(croc: vffasa.Robot) -> None:
    plant = MuJoCoPlant(croc)
    plant.reset(croc.standing_configuration(), croc.nominal_foot_positions())
    legs = LegController(croc)
    for _ in range(5):
        q, v = plant.state()
        f = np.tile([0.0, 0.0, 70.0], (4, 1))
        contacts = plant.step(legs.command(q, v, [True] * 4, f, np.zeros(2)).torques)
    model, data = plant.model, plant.data
    f6 = np.zeros(6)
    total = np.zeros(3)
    for i in range(data.ncon):  # MuJoCo's own API, contact by contact
        mujoco.mj_contactForce(model, data, i, f6)
        sign = 1.0 if data.contact[i].geom1 == plant.mj.ground_geom else -1.0
        total += sign * data.contact[i].frame.reshape(3, 3).T @ f6[:3]
    np.testing.assert_allclose(contacts.forces.sum(axis=0), total, rtol=1e-12, atol=1e-9)
    assert contacts.in_contact.all() and contacts.other_contacts == 0


def test_standing_carries_the_weight_and_each_foot_its_command(croc: vffasa.Robot) -> None:
    """Σ measured f_n = weight within 1 %; per foot, |f_meas − f_cmd| within the derived bound.

    Bound: with the null-space posture off, the leg's rows of the equations of motion give
    J_legᵀ (f_meas − f_cmd) = (M v̇)_leg exactly (the leg torque is −J_legᵀ f_cmd + h_leg and
    MuJoCo's bias equals Pinocchio's, tests/test_mujoco_state.py), so
    |f_meas − f_cmd| ≤ ‖(M v̇)_leg‖ / σ_min(J_leg), evaluated at every step from MuJoCo's own
    acceleration.
    """
    scenario = replace(make_scenario("paper", croc, duration=1.0), start_height=0.2)
    gains = LegGains(posture_frequency=0.0)
    run = simulate_mujoco(croc, VFFASA(croc), QPAllocator(croc, mu=0.45), scenario, gains=gains)
    assert run.status == "ok"
    a = run.arrays
    weight = pin.computeTotalMass(croc.full_model) * 9.81
    steady = a["t"] >= 0.3
    fz = a["forces"][steady, :, 2].sum(axis=1)
    assert np.all(np.abs(fz - weight) <= 0.01 * weight)
    lc = LegController(croc, gains)
    model = croc.full_model
    data = model.createData()
    worst = 0.0
    for k in np.nonzero(steady)[0][::25]:
        q, acc = a["q_full"][k], a["a_full"][k]
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        pin.computeJointJacobians(model, data, q)
        pin.framesForwardKinematics(model, data, q)
        for i, fid in enumerate(lc.frame_ids):
            J = pin.getFrameJacobian(model, data, fid, LWA)[:3, lc.leg_v[i]]
            bound = np.linalg.norm((M @ acc)[lc.leg_v[i]]) / np.linalg.svd(J, compute_uv=False)[-1]
            err = np.linalg.norm(a["forces"][k, i] - a["forces_cmd"][k, i])
            assert err <= bound + 1e-6 * weight
            worst = max(worst, err)
    assert worst < 1.0  # [N]: what it comes to standing still (printed in the closing note)


def test_nan_command_never_reaches_mujoco(croc: vffasa.Robot) -> None:
    plant = MuJoCoPlant(croc)
    plant.reset(croc.standing_configuration(), croc.nominal_foot_positions())
    before = plant.data.qpos.copy()
    tau = np.zeros(croc.full_model.nv - 6)
    tau[3] = np.nan
    with pytest.raises(ConfigurationError, match="finite"):
        plant.step(tau)
    np.testing.assert_array_equal(plant.data.qpos, before)
    with pytest.raises(ConfigurationError):
        plant.step(np.zeros(3))


def test_plants_of_one_robot_share_a_compiled_model_but_not_its_options() -> None:
    """A second plant copies the first one's compiled model: the same model, its own options."""
    from vffasa.sim.mujoco_model import build_mujoco_model
    from vffasa.sim.terrain import Flat

    croc = vffasa.robots.load("crocodile-full")  # a robot no plant has used yet
    a, b = MuJoCoPlant(croc, mu=0.5), MuJoCoPlant(croc, mu=0.5)
    fresh = build_mujoco_model(croc, None, 0.5)
    assert a.model is not b.model
    for m in (b.model, fresh.model):  # what a build gives, array for array
        for name in (
            "body_mass",
            "body_inertia",
            "geom_friction",
            "jnt_range",
            "actuator_ctrlrange",
        ):
            assert np.array_equal(getattr(a.model, name), getattr(m, name))
        assert (m.nq, m.nv, m.ngeom, m.nsensor) == (
            a.model.nq,
            a.model.nv,
            a.model.ngeom,
            a.model.nsensor,
        )
    for changed in (a, b):  # the first plant's change and a later one's stay their own
        changed.model.opt.timestep = 0.001
        assert MuJoCoPlant(croc, mu=0.5).model.opt.timestep == 0.002
    assert MuJoCoPlant(croc, mu=0.3).model.geom_friction[0, 0] == 0.3  # another μ: its own
    assert MuJoCoPlant(croc, Flat(0.4)).model.geom_friction[0, 0] == 0.4  # a terrain: built


def test_a_robots_cached_models_go_with_the_robot() -> None:
    """The model cache holds its robots weakly: no entry outlives its robot."""
    import gc

    from vffasa.sim import mujoco_plant

    robot = vffasa.robots.load("crocodile-full")
    MuJoCoPlant(robot)
    MuJoCoPlant(robot)
    assert id(robot) in mujoco_plant._FLAT_MODELS
    rid = id(robot)
    del robot
    gc.collect()
    assert rid not in mujoco_plant._FLAT_MODELS
