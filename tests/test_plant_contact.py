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
