"""Noise: draws reserved ahead give the values of the generator's own per-signal draws."""

import numpy as np
import pytest

from vffasa.sim import NoiseModel


def _oracle_tick(rng, model, positions, forces, torques):
    """One tick's noise drawn the plain way: one ``normal(0, σ)`` call per signal, in order."""
    s = model.std
    z_config = rng.standard_normal(8)  # position ×3, attitude ×3, two torso angles
    feet = positions + rng.normal(0.0, s["foot_position"], positions.shape)
    f = forces + rng.normal(0.0, s["contact_force"], forces.shape)
    t = torques + rng.normal(0.0, s["joint_torque"], torques.shape)
    return z_config, feet, f, t


@pytest.mark.parametrize("ahead", [0, 7, 8 + 9 + 12 + 2, 60])
def test_reserved_draws_are_the_streams_next_values(croc, ahead):
    """Reserving too few, exactly enough or too many draws changes no value over three ticks."""
    rng = np.random.default_rng(11)
    model = NoiseModel("high", 11)
    q = croc.standing_configuration()
    positions = croc.nominal_foot_positions()[:3]  # three stance feet
    forces = np.arange(12.0).reshape(4, 3)
    torques = np.array([0.5, -0.25])
    for _ in range(3):
        z, feet, f, t = _oracle_tick(rng, model, positions, forces, torques)
        model.reserve(ahead)
        qm = model.measure_configuration(q)
        np.testing.assert_array_equal(qm[0:3], q[0:3] + model.std["base_position"] * z[0:3])
        np.testing.assert_array_equal(qm[7:], q[7:] + model.std["torso_angle"] * z[6:8])
        np.testing.assert_array_equal(model.measure_feet(positions), feet)
        f_m, t_m = model.actuate(forces, torques)
        np.testing.assert_array_equal(f_m, f)
        np.testing.assert_array_equal(t_m, t)


def test_measure_feet_in_place_and_no_noise(croc):
    positions = croc.nominal_foot_positions()
    mine = positions.copy()
    out = NoiseModel("low", 2).measure_feet(mine, out=mine)
    assert out is mine
    np.testing.assert_array_equal(mine, NoiseModel("low", 2).measure_feet(positions))
    quiet = NoiseModel("none", 2)
    quiet.reserve(40)  # nothing drawn at level none
    assert quiet.measure_feet(positions) is positions
