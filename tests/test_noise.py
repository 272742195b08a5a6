"""Noise: a tick's draws taken at once give the values of the generator's per-signal draws."""

import numpy as np
import pytest

from vffasa.sim import NoiseModel, Plant
from vffasa.sim.noise import VelocitySource
from vffasa.sim.sensors import Sensors


def _oracle_tick(rng, std, q, positions, forces, torques):
    """One tick drawn the plain way: ``normal(0, σ)`` calls per signal, in the documented order."""
    sigma = [std["base_position"]] * 3 + [std["base_attitude"]] * 3 + [std["torso_angle"]] * 2
    dq = rng.normal(0.0, sigma)
    feet = positions + rng.normal(0.0, std["foot_position"], positions.shape)
    f = forces + rng.normal(0.0, std["contact_force"], forces.shape)
    t = torques + rng.normal(0.0, std["joint_torque"], torques.shape)
    return q[0:3] + dq[0:3], q[7:] + dq[6:], feet, f, t


def test_sensors_tick_equals_the_per_signal_draws(croc):
    """Over ticks with 4 and then 3 stance feet, and an actuation of other sizes."""
    plant = Plant(croc)
    sensors = Sensors(croc, NoiseModel("high", 11), VelocitySource.TRUE, 0.002, 20.0)
    sensors.start(plant)
    rng = np.random.default_rng(11)
    std = sensors.noise.std
    forces = np.arange(12.0).reshape(4, 3)
    torques = np.array([0.5, -0.25])
    for tick in range(5):
        if tick == 2:
            plant.lift_off(1)
        true = plant.contacts()
        p, torso, feet, f, t = _oracle_tick(rng, std, plant.q, true.positions, forces, torques)
        state, contacts = sensors.measure(plant)
        np.testing.assert_array_equal(state.base_position, p)
        np.testing.assert_array_equal(state.joint_positions, torso)
        np.testing.assert_array_equal(contacts.positions, feet)
        assert contacts.stance == true.stance
        if tick == 4:  # forces of two feet only: the model draws them, in the same stream
            f2, _ = sensors.actuate(forces[:2], torques)
            np.testing.assert_array_equal(f2, f[:2])
            continue
        f_m, t_m = sensors.actuate(forces, torques)
        np.testing.assert_array_equal(f_m, f)
        np.testing.assert_array_equal(t_m, t)


def _oracle_actuate(rng, std, forces, torques):
    f = forces + rng.normal(0.0, std["contact_force"], forces.shape)
    return f, torques + rng.normal(0.0, std["joint_torque"], torques.shape)


@pytest.mark.parametrize("block_ticks", [1, 3, 256])
def test_blocks_of_ticks_keep_the_stream_order(croc, block_ticks):
    """Many ticks across block ends, stance changes, skipped, repeated and odd actuations."""
    plant = Plant(croc)
    sensors = Sensors(croc, NoiseModel("high", 5), VelocitySource.TRUE, 0.002, 20.0, block_ticks)
    sensors.start(plant)
    rng = np.random.default_rng(5)
    std = sensors.noise.std
    forces = np.arange(12.0).reshape(4, 3)
    torques = np.array([0.5, -0.25])
    for tick in range(40):
        if tick in (7, 22):
            plant.lift_off(tick % 4)
        if tick in (13, 31):
            plant.touch_down((tick - 6) % 4, np.array([0.1, 0.2, 0.0]))
        true = plant.contacts()
        p, torso, feet, _, _ = _oracle_tick(
            rng, std, plant.q, true.positions, forces[:0], torques[:0]
        )
        state, contacts = sensors.measure(plant)
        np.testing.assert_array_equal(state.base_position, p)
        np.testing.assert_array_equal(state.joint_positions, torso)
        np.testing.assert_array_equal(contacts.positions, feet)
        if tick in (17, 18):  # measured and never actuated (a failed step)
            continue
        sizes = (forces[:2], torques) if tick == 9 else (forces, torques)  # two feet only
        for _ in range(2 if tick == 30 else 1):  # a command actuated twice
            want = _oracle_actuate(rng, std, *sizes)
            for got, w in zip(sensors.actuate(*sizes), want, strict=True):
                np.testing.assert_array_equal(got, w)


@pytest.mark.parametrize("split", [0, 3, 10, 40])
def test_draws_put_back_come_first(split):
    plain = np.random.default_rng(4).standard_normal(40)
    model = NoiseModel("low", 4)
    first = model.draw(split)
    model.put_back(first[split // 2 :])
    rest = model.draw(40 - split // 2)
    np.testing.assert_array_equal(np.concatenate((first[: split // 2], rest)), plain)


def test_measure_feet_in_place_and_no_noise(croc):
    positions = croc.nominal_foot_positions()
    mine = positions.copy()
    out = NoiseModel("low", 2).measure_feet(mine, out=mine)
    assert out is mine
    np.testing.assert_array_equal(mine, NoiseModel("low", 2).measure_feet(positions))
    plant = Plant(croc)
    quiet = Sensors(croc, NoiseModel("none", 2), VelocitySource.TRUE, 0.002, 20.0)
    quiet.start(plant)
    state, contacts = quiet.measure(plant)
    np.testing.assert_array_equal(contacts.positions, plant.anchors)
    np.testing.assert_array_equal(state.base_position, plant.q[0:3])
    f = np.ones((4, 3))
    assert quiet.actuate(f, np.zeros(2))[0] is f
