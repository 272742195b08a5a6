"""The segmented (salamander-like) robot: a valid model for any torso size, balanced by VF-FASA."""

from __future__ import annotations

import warnings

import numpy as np
import pinocchio as pin
import pytest

from vffasa.allocation import QPAllocator
from vffasa.controllers import VFFASA
from vffasa.errors import ConfigurationError, PhysicalInertiaWarning
from vffasa.inertia import check_urdf_inertias
from vffasa.robots import segmented
from vffasa.segmented import segmented_urdf
from vffasa.sim import make_scenario, simulate


@pytest.mark.parametrize("n_torso", [1, 2, 6, 32])
@pytest.mark.parametrize("six_feet", [False, True])
def test_sizes_mass_and_feet_scale_from_the_crocodile(n_torso, six_feet) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error", PhysicalInertiaWarning)
        robot = segmented(n_torso, six_feet=six_feet)
    assert robot.n_torso == n_torso and robot.nv == 6 + n_torso
    assert robot.mass == pytest.approx(20.6)
    assert len(robot.feet) == (6 if six_feet else 4)
    assert robot.standing_height == pytest.approx(0.2)
    feet = robot.nominal_foot_positions()
    np.testing.assert_allclose(np.abs(feet[:, 1]), 0.22)
    # Front and rear pairs 0.522 m apart, as the crocodile's (256 and -266 mm); the base frame is
    # the middle link's centre, at the body's midpoint for an odd number of links.
    assert feet[:4, 0].max() - feet[:4, 0].min() == pytest.approx(0.522)
    if n_torso % 2 == 0:
        assert feet[:4, 0].max() == pytest.approx(0.256)
    assert check_urdf_inertias(robot.urdf_path) == []
    # Every link's inertia is physically valid: positive definite, triangle inequality.
    for inertia in robot.full_model.inertias[1:]:
        moments = np.linalg.eigvalsh(inertia.inertia)
        assert moments.min() > 0 and 2 * moments.max() <= moments.sum() + 1e-12
    # The chain: each torso joint bends about the vertical axis.
    data = robot.model.createData()
    q = robot.standing_configuration()
    pin.computeJointJacobians(robot.model, data, q)
    np.testing.assert_allclose(data.J[3:5, 6:], 0.0, atol=1e-12)
    np.testing.assert_allclose(np.abs(data.J[5, 6:]), 1.0)


def test_urdf_is_cached_by_parameters(tmp_path) -> None:
    a = segmented_urdf(3, directory=tmp_path)
    assert a == segmented_urdf(3, directory=tmp_path)
    assert a != segmented_urdf(3, six_feet=True, directory=tmp_path)
    assert a != segmented_urdf(3, mass=10.0, directory=tmp_path)


@pytest.mark.parametrize("bad", [0, -1, 2.5])
def test_bad_sizes_are_rejected(bad) -> None:
    with pytest.raises(ConfigurationError, match="n_torso"):
        segmented(bad)
    with pytest.raises(ConfigurationError, match="length"):
        segmented(2, length=-1.0)


def test_vffasa_balances_six_segments_and_rejects_a_push() -> None:
    robot = segmented(6)
    scenario = make_scenario("push", robot)
    run = simulate(robot, VFFASA(robot), QPAllocator(robot), scenario, noise="low", seed=0)
    assert run.status == "ok"
    t, x, x_ref = run.arrays["t"], run.arrays["x"], run.arrays["x_ref"]
    dev_y = x[:, 4] - x_ref[:, 4]
    during = (t >= 1.0) & (t <= 1.6)
    # The push moves it (it is felt), but not far: well within the stance half-width.
    assert 0.01 < np.abs(dev_y[during]).max() < 0.15
    # Back near the reference at the end, standing at its height, level.
    assert abs(dev_y[-1]) < 0.005
    assert x[-1, 5] == pytest.approx(0.2, abs=0.005)
    assert np.abs(x[-1, :3]).max() < np.radians(2.0)
