"""Plant: conservation laws, statics, contact realizability and slip; noise; scenarios; logs."""

import math

import numpy as np
import pinocchio as pin
import pytest

from vffasa.errors import LogError, ScenarioError, UnknownNameError
from vffasa.sim import NoiseModel, Plant, Run, make_scenario
from vffasa.sim.plant import ExternalForce


def _spin_up(plant, rng):
    q = plant.robot.standing_configuration()
    q[3:7] = pin.Quaternion(pin.exp3(rng.normal(scale=0.3, size=3))).coeffs()
    v = rng.normal(scale=1.0, size=plant.robot.nv)
    plant.reset(q, v, plant.robot.nominal_foot_positions(), stance=np.zeros(4, bool))


def test_free_floating_conserves_energy_and_momentum(croc):
    plant = Plant(croc, dt=0.0005, gravity=False, damping=False, integrator="rk4")
    _spin_up(plant, np.random.default_rng(0))
    e0, h0 = plant.energy(), plant.momentum()
    for _ in range(2000):  # 1 s
        plant.step(np.zeros((4, 3)), np.zeros(2))
    assert plant.energy() == pytest.approx(e0, rel=1e-6)
    np.testing.assert_allclose(plant.momentum(), h0, atol=1e-6 * max(1.0, np.abs(h0).max()))


def test_semi_implicit_energy_drift_is_first_order(croc):
    drifts = []
    for dt in (0.002, 0.001):
        plant = Plant(croc, dt=dt, gravity=False, damping=False)
        _spin_up(plant, np.random.default_rng(1))
        e0 = plant.energy()
        worst = 0.0
        for _ in range(int(0.5 / dt)):
            plant.step(np.zeros((4, 3)), np.zeros(2))
            worst = max(worst, abs(plant.energy() - e0))
        drifts.append(worst / e0)
    assert drifts[0] < 0.05
    assert drifts[1] < 0.7 * drifts[0]  # halving dt shrinks the error


def _static_forces(robot):
    """Least-norm foot forces and torques that balance gravity at the reference stance."""
    q = robot.standing_configuration()
    dyn = robot.dynamics(q, np.zeros(robot.nv), foot_positions=robot.nominal_foot_positions())
    E = np.vstack([np.zeros((6, robot.n_torso)), np.eye(robot.n_torso)])
    B = np.hstack([*(j.T for j in dyn.foot_jacobians), E])
    u = np.linalg.lstsq(B, dyn.gravity, rcond=None)[0]
    return q, u[: 3 * len(robot.feet)].reshape(-1, 3), u[3 * len(robot.feet) :]


def test_standing_still_under_balancing_forces(croc):
    q, forces, torques = _static_forces(croc)
    assert np.all(forces[:, 2] > 0)
    assert forces[:, 2].sum() == pytest.approx(croc.mass * 9.81, rel=1e-3)
    plant = Plant(croc)
    plant.reset(q, np.zeros(croc.nv), croc.nominal_foot_positions())
    for _ in range(500):
        plant.step(forces, torques)
    np.testing.assert_allclose(plant.q, q, atol=1e-9)
    np.testing.assert_allclose(plant.v, 0.0, atol=1e-9)


def test_pulling_demand_applies_zero_and_body_falls(croc):
    plant = Plant(croc)
    q = croc.standing_configuration()
    plant.reset(q, np.zeros(croc.nv), croc.nominal_foot_positions())
    pull = np.tile([0.0, 0.0, -50.0], (4, 1))
    step = plant.step(pull, np.zeros(2))
    np.testing.assert_array_equal(step.forces, 0.0)
    for _ in range(49):
        plant.step(pull, np.zeros(2))
    # Free fall for 0.1 s: the pull did nothing.
    assert plant.q[2] == pytest.approx(q[2] - 0.5 * 9.81 * 0.1**2, abs=2e-3)


def test_tangential_demand_beyond_cone_saturates_and_slips(croc):
    q, forces, torques = _static_forces(croc)
    plant = Plant(croc, mu=0.5)
    plant.reset(q, np.zeros(croc.nv), croc.nominal_foot_positions())
    demand = forces.copy()
    demand[:, 1] += 0.8 * demand[:, 2]  # beyond mu = 0.5 on every foot
    start = plant.anchors.copy()
    slipped = False
    for _ in range(100):
        step = plant.step(demand, torques)
        tangential = np.linalg.norm(step.forces[:, :2], axis=1)
        assert np.all(tangential <= 0.5 * step.forces[:, 2] + 1e-9)
        slipped |= bool(step.slipping.any())
    assert slipped
    assert plant.v[1] != 0.0 or plant.q[1] != 0.0
    assert np.all(np.abs(plant.anchors[:, 1] - start[:, 1]) > 1e-4)  # the feet slid


def test_inside_cone_demand_sticks(croc):
    q, forces, torques = _static_forces(croc)
    plant = Plant(croc, mu=0.5)
    plant.reset(q, np.zeros(croc.nv), croc.nominal_foot_positions())
    demand = forces.copy()
    demand[:, 0] += 0.3 * demand[:, 2]
    start = plant.anchors.copy()
    for _ in range(50):
        step = plant.step(demand, torques)
        assert not step.slipping.any()
    np.testing.assert_array_equal(plant.anchors, start)


def test_push_accelerates_as_newton_says(croc):
    plant = Plant(croc, gravity=False, damping=False)
    plant.reset(croc.standing_configuration(), np.zeros(croc.nv), croc.nominal_foot_positions())
    joint, com = croc.link_com("b")
    assert joint == 1
    np.testing.assert_allclose(com, [-0.00099, 0, 0.01146])
    push = ExternalForce(joint, com, np.array([0.0, 100.0, 0.0]))
    com0 = croc.center_of_mass(plant.q)
    for _ in range(50):
        plant.step(np.zeros((4, 3)), np.zeros(2), [push])
    com1 = croc.center_of_mass(plant.q)
    # Linear momentum: the whole-body CoM accelerates at F / m.
    assert com1[1] - com0[1] == pytest.approx(0.5 * 100.0 / croc.mass * 0.1**2, rel=0.03)


def test_torso_torques_saturate(croc):
    plant = Plant(croc, torque_limit=5.0)
    step = plant.step(np.zeros((4, 3)), np.array([10.0, -1.0]))
    np.testing.assert_allclose(step.torques, [5.0, -1.0])
    np.testing.assert_array_equal(step.saturated, [True, False])


def test_bad_plant_parameters(croc):
    with pytest.raises(ScenarioError):
        Plant(croc, mu=0.0)
    with pytest.raises(ScenarioError):
        Plant(croc, dt=-1)
    with pytest.raises(ScenarioError):
        Plant(croc, integrator="euler-forward")


# ------------------------------------------------------------------ noise


def test_noise_is_seeded_and_scaled(croc):
    q = croc.standing_configuration()
    a = NoiseModel("high", 3).measure_configuration(q)
    b = NoiseModel("high", 3).measure_configuration(q)
    c = NoiseModel("high", 4).measure_configuration(q)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert np.linalg.norm(a[3:7]) == pytest.approx(1.0)
    np.testing.assert_array_equal(NoiseModel("none", 3).measure_configuration(q), q)
    # Standard deviations: base position 10 mm at high, 1 mm at low.
    for level, sigma in (("high", 0.010), ("low", 0.001)):
        model = NoiseModel(level, 0)
        samples = np.array([model.measure_configuration(q)[0] for _ in range(4000)])
        assert np.std(samples) == pytest.approx(sigma, rel=0.06)
    with pytest.raises(ScenarioError):
        NoiseModel("medium")


# ------------------------------------------------------------------ scenarios


def test_paper_timeline(croc):
    sc = make_scenario("paper", croc)
    assert sc.duration == 4.0
    assert sc.reference(0.0, croc).q_d[5] == pytest.approx(0.2)  # the step at t = 0
    assert sc.start_height == 0.0
    assert [p.force for p in sc.pushes_at(1.2)] == [(0.0, 100.0, 0.0)]
    assert sc.pushes_at(0.99) == [] and sc.pushes_at(1.5) == []
    r2 = sc.reference(2.5, croc)  # a quarter period of the 0.5 Hz sine
    assert r2.q_d[3] == pytest.approx(0.020)
    assert r2.v_d[3] == pytest.approx(0.0, abs=1e-12)
    assert r2.a_d[3] == pytest.approx(-0.020 * (2 * math.pi * 0.5) ** 2)
    # Finite differences of the positions and torso angles are their rates (the angular part,
    # the world angular velocity, is checked on SO(3) in test_reference.py).
    h = 1e-6
    r_a, r_b = sc.reference(2.3, croc), sc.reference(2.3 + h, croc)
    np.testing.assert_allclose((r_b.q_d - r_a.q_d)[3:] / h, r_a.v_d[3:], atol=1e-4)
    np.testing.assert_allclose((r_b.v_d - r_a.v_d)[3:] / h, r_a.a_d[3:], atol=1e-3)
    assert sc.reference(4.0 + 1e-9, croc).q_d[3] == 0.0


def test_fault_scenarios_ramp_weights_and_shift(croc):
    sc = make_scenario("fault-leg", croc)
    assert sc.weights_at(1.9) == {"rf": 1.0}
    assert sc.weights_at(2.25) == {"rf": pytest.approx(50.5)}
    assert sc.weights_at(3.0) == {"rf": 100.0}
    ref = sc.reference(3.0, croc)
    np.testing.assert_allclose(ref.q_d[3:5], [-0.040, 0.040])
    assert make_scenario("fault-torso", croc).weights_at(3.0) == {"torso": 100.0}
    assert make_scenario("fault-nominal", croc).weights_at(3.0) == {}


def test_scenarios_scale_to_other_robots(solo, croc):
    sc = make_scenario("push", solo)
    assert sc.reference(0.5, solo).q_d[5] == pytest.approx(solo.standing_height)
    (push,) = sc.pushes_at(1.2)

    # Same tipping ratio push * height / (weight * half spread) as the crocodile's.
    def tipping(robot, force):
        half = np.mean(np.abs(robot.nominal_foot_positions()[:, 1]))
        return force * robot.standing_height / (robot.mass * 9.81 * half)

    assert tipping(solo, push.force[1]) == pytest.approx(tipping(croc, 100.0))
    assert tipping(croc, 100.0) == pytest.approx(0.45, abs=0.01)
    assert push.force[1] < 100.0 * solo.mass / 20.6  # solo12 is taller for its width


def test_unknown_scenario():
    with pytest.raises(UnknownNameError, match="paper"):
        make_scenario("moonwalk")
    with pytest.raises(ScenarioError):
        make_scenario("push", push_force=(0, float("nan"), 0))


# ------------------------------------------------------------------ logs


def _tiny_run(n=5):
    rng = np.random.default_rng(0)
    arrays = {
        "t": np.arange(n) * 0.002,
        "q": rng.normal(size=(n, 9)),
        "v": rng.normal(size=(n, 8)),
        "x": rng.normal(size=(n, 8)),
        "x_ref": rng.normal(size=(n, 8)),
        "forces": rng.normal(size=(n, 4, 3)),
        "slip": rng.integers(0, 2, size=(n, 4)).astype(bool),
    }
    return Run(arrays, {"controller": {"name": "vf-fasa"}, "seed": 7})


def test_log_round_trip(tmp_path):
    run = _tiny_run()
    path = run.save(tmp_path / "run")
    assert path.name == "run.npz"
    back = Run.load(path)
    assert back.metadata["seed"] == 7
    for k, arr in run.arrays.items():
        np.testing.assert_array_equal(back.arrays[k], arr)
    assert list(tmp_path.iterdir()) == [path]  # no temporary file left behind
    csv_path = run.to_csv(tmp_path / "run.csv")
    header = csv_path.read_text().splitlines()[0].split(",")
    assert header[0] == "t" and "forces[11]" in header
    assert len(csv_path.read_text().splitlines()) == 6


def test_corrupt_or_missing_logs(tmp_path):
    with pytest.raises(LogError, match="not found"):
        Run.load(tmp_path / "missing.npz")
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip file")
    with pytest.raises(LogError):
        Run.load(bad)
    good = _tiny_run().save(tmp_path / "good.npz")
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(good.read_bytes()[:200])
    with pytest.raises(LogError):
        Run.load(truncated)
    np.savez(tmp_path / "other.npz", a=np.zeros(3))
    with pytest.raises(LogError, match="not a vffasa"):
        Run.load(tmp_path / "other.npz")
