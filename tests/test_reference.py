"""The reference's angular part is the world angular velocity of its rotation, not Euler rates."""

import numpy as np
import pinocchio as pin
import pytest

import vffasa
from vffasa.controllers import Reference
from vffasa.sim.scenarios import make_scenario


def _world_rate(R_prev: np.ndarray, R_next: np.ndarray, h: float) -> np.ndarray:
    """ω in {w} from a central difference on SO(3): R(t+h) = exp(2h [ω]) R(t-h)."""
    return np.asarray(pin.log3(R_next @ R_prev.T)) / (2 * h)


@pytest.mark.parametrize("t", [2.3, 2.9, 3.55])
def test_scenario_angular_velocity_matches_rotation_difference(t: float) -> None:
    robot = vffasa.robots.load("crocodile")
    ref = make_scenario("paper", robot).reference_function(robot)
    h = 1e-5
    omega_fd = _world_rate(ref(t - h).rotation, ref(t + h).rotation, h)
    np.testing.assert_allclose(ref(t).v_d[0:3], omega_fd, rtol=1e-6, atol=1e-9)
    # ...and ω̇ against a central difference of ω itself.
    alpha_fd = (ref(t + h).v_d[0:3] - ref(t - h).v_d[0:3]) / (2 * h)
    np.testing.assert_allclose(ref(t).a_d[0:3], alpha_fd, rtol=1e-5, atol=1e-7)
    # The Euler-angle rates are not ω here: the conversion is not a no-op.
    euler_rates = (ref(t + h).q_d[0:3] - ref(t - h).q_d[0:3]) / (2 * h)
    assert np.linalg.norm(euler_rates - omega_fd) > 1e-3 * np.linalg.norm(omega_fd)


def test_from_euler_rates_is_identity_at_zero_rates() -> None:
    q = np.array([0.1, -0.2, 0.3, 0, 0, 0.2, 0.05, -0.05])
    ref = Reference.from_euler_rates(q, np.zeros(8), np.zeros(8))
    np.testing.assert_array_equal(ref.v_d, np.zeros(8))
    np.testing.assert_array_equal(ref.a_d, np.zeros(8))


def test_from_euler_rates_random_trajectory() -> None:
    rng = np.random.default_rng(3)
    c0, c1, c2 = rng.normal(size=(3, 3)) * 0.4

    def rpy(t: float) -> np.ndarray:
        return c0 + c1 * t + c2 * t * t

    t, h = 0.7, 1e-5
    q = np.concatenate([rpy(t), np.zeros(3)])
    ref = Reference.from_euler_rates(
        q, np.concatenate([c1 + 2 * c2 * t, np.zeros(3)]), np.concatenate([2 * c2, np.zeros(3)])
    )
    R = [pin.rpy.rpyToMatrix(*rpy(s)) for s in (t - h, t + h)]
    np.testing.assert_allclose(ref.v_d[0:3], _world_rate(R[0], R[1], h), rtol=1e-6)
