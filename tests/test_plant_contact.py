"""Plant contact rule on level ground and on tilted normals, against a vector-algebra oracle."""

import numpy as np
import pytest

from vffasa.sim import Plant


def _cone_oracle(forces, stance, normals, mu):
    """The contact rule in vector algebra: no pulling, the tangential part clipped at μ f_n."""
    applied = np.zeros_like(forces)
    slipping = np.zeros(len(forces), dtype=bool)
    for i, (f, n) in enumerate(zip(forces, normals, strict=True)):
        fn = float(f @ n)
        if not stance[i] or fn <= 0.0:
            continue
        tangential = f - fn * n
        ft = float(np.linalg.norm(tangential))
        if ft > mu * fn:
            tangential *= mu * fn / ft
            slipping[i] = True
        applied[i] = fn * n + tangential
    return applied, slipping


@pytest.mark.parametrize("tilted", [False, True])
def test_realizable_forces_match_the_cone_rule(croc, tilted):
    plant = Plant(croc, mu=0.5)
    rng = np.random.default_rng(8)
    if tilted:
        normals = np.array([0.0, 0.0, 1.0]) + rng.normal(scale=0.2, size=(4, 3))
        plant.normals = normals / np.linalg.norm(normals, axis=1, keepdims=True)
    for _ in range(300):
        forces = rng.normal(scale=40.0, size=(4, 3)) + np.array([0.0, 0.0, 30.0])
        stance = rng.random(4) < 0.8
        applied, slipping = plant.realizable(forces, stance)
        want, want_slip = _cone_oracle(forces, stance, plant.normals, plant.mu)
        np.testing.assert_allclose(applied, want, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(slipping, want_slip)
    assert not tilted or not np.array_equal(plant.normals, np.tile([0.0, 0.0, 1.0], (4, 1)))


def test_level_ground_step_inside_the_cone_copies_the_command(croc):
    """Every foot down inside its cone: the applied forces are the command, in a new array."""
    plant = Plant(croc, mu=0.5)
    forces = np.tile([1.0, -2.0, 60.0], (4, 1))
    out = plant.step(forces, np.zeros(2))
    np.testing.assert_array_equal(out.forces, forces)
    assert out.forces is not forces and not out.slipping.any()
    with pytest.raises(ValueError):
        out.slipping[0] = True  # the shared no-slip mask is read-only


def test_a_normal_set_by_touch_down_or_reset_is_the_one_the_rule_uses(croc):
    """The plant notes a tilted normal however it arrives, and refuses in-place writes."""
    rng = np.random.default_rng(3)
    tilt = np.array([0.3, -0.2, 1.0]) / np.linalg.norm([0.3, -0.2, 1.0])
    for arrive in ("touch_down", "reset", "back to level"):
        plant = Plant(croc, mu=0.5)
        normals = np.tile([0.0, 0.0, 1.0], (4, 1))
        if arrive == "touch_down":
            plant.lift_off(2)
            plant.touch_down(2, np.array([0.1, 0.2, 0.0]), tilt)
            normals[2] = tilt
        elif arrive == "reset":
            normals[1] = tilt
            plant.reset(plant.q, plant.v, plant.anchors, normals=normals)
        else:
            plant.normals = np.vstack([tilt] * 4)
            plant.reset(plant.q, plant.v, plant.anchors, normals=normals)
        np.testing.assert_array_equal(plant.normals, normals)
        for _ in range(50):
            forces = rng.normal(scale=40.0, size=(4, 3)) + np.array([0.0, 0.0, 30.0])
            applied, slipping = plant.realizable(forces)
            want, want_slip = _cone_oracle(forces, np.ones(4, bool), normals, plant.mu)
            np.testing.assert_allclose(applied, want, rtol=0, atol=1e-12)
            np.testing.assert_array_equal(slipping, want_slip)
    with pytest.raises(ValueError):
        plant.normals[0] = tilt  # would bypass the level-ground note: refused
    with pytest.raises(ValueError):
        plant.torque_limit[0] = 1.0
    plant.torque_limit = 1.0  # set whole: every joint
    assert plant.step(np.zeros((4, 3)), np.array([5.0, -5.0])).torques.tolist() == [1.0, -1.0]
