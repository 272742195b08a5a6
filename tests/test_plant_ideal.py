"""The ideal plant option: every commanded foot force applied exactly, checked against ABA."""

import numpy as np
import pinocchio as pin
import pytest

from vffasa.robot import point_jacobians
from vffasa.sim import Plant


def _commanded(n_feet: int) -> np.ndarray:
    """Forces no real contact transmits: two pulling feet, two far outside μ = 0.5."""
    f = np.zeros((n_feet, 3))
    f[0] = [0.0, 0.0, -20.0]  # pulls
    f[1] = [30.0, -10.0, -5.0]  # pulls and pushes sideways
    f[2] = [60.0, 40.0, 50.0]  # |f_t| = 72 N > μ f_n = 25 N
    f[3] = [-80.0, 0.0, 60.0]
    return f


def test_ideal_plant_applies_every_commanded_foot_force(croc) -> None:
    forces = _commanded(len(croc.feet))
    torques = np.array([60.0, -180.0])  # the second beyond the URDF's 100 N m effort limit
    applied_torques = np.array([60.0, -100.0])  # actuators saturate in both plants
    q0 = croc.standing_configuration()
    anchors = croc.nominal_foot_positions()
    ideal = Plant(croc, ideal=True)
    real = Plant(croc)
    for p in (ideal, real):
        p.reset(q0, np.zeros(croc.nv), anchors)
    out = ideal.step(forces, torques)
    np.testing.assert_array_equal(out.forces, forces)
    np.testing.assert_array_equal(out.torques, applied_torques)
    assert not out.slipping.any()
    np.testing.assert_array_equal(out.saturated, [False, True])
    np.testing.assert_array_equal(ideal.anchors, anchors)  # no slip moves an anchor

    # Oracle: ABA with τ = Σ J_iᵀ f_i + E τ, J_i the Jacobian of the link point at anchor i.
    model = croc.model
    data = model.createData()
    pin.computeJointJacobians(model, data, q0)
    joints = tuple(f.joint_id for f in croc.feet)
    jac = point_jacobians(data.J, anchors, croc.support_mask(joints))
    tau = np.einsum("kin,ki->n", jac, forces)
    tau[6:] += applied_torques
    a = pin.aba(model, data, q0, np.zeros(croc.nv), tau)
    np.testing.assert_allclose(ideal.v, a * ideal.dt, rtol=1e-12, atol=1e-12)

    # The default plant transmits none of the pulls and clips the torques: a different motion.
    out_real = real.step(forces, torques)
    np.testing.assert_array_equal(out_real.forces[0], 0.0)
    assert out_real.slipping[2]
    np.testing.assert_array_equal(out_real.torques, applied_torques)
    assert np.abs(real.v - ideal.v).max() > 1e-3


def test_ideal_plant_ignores_swing_feet(croc) -> None:
    plant = Plant(croc, ideal=True)
    stance = np.array([True, False, True, True])
    plant.reset(
        croc.standing_configuration(), np.zeros(croc.nv), croc.nominal_foot_positions(), stance
    )
    out = plant.step(_commanded(4), np.zeros(2))
    np.testing.assert_array_equal(out.forces[1], 0.0)
    np.testing.assert_array_equal(out.forces[~stance], 0.0)
    assert out.forces[0, 2] == pytest.approx(-20.0)
