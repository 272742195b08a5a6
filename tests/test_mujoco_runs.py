"""Closed-loop runs on MuJoCo: pushes on both plants, four robots, slip at the cone edge, crawl.

Default runs stay at ≤ 1.8 s of simulated time; the 3-cycle crawl is marked slow.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

import vffasa
from vffasa.allocation import QPAllocator
from vffasa.cli import main
from vffasa.control_step import ControlStep
from vffasa.controllers import VFFASA, Reference
from vffasa.experiment import DEFAULT_CONE_MARGIN, allocator_mu
from vffasa.leg_control import LegController
from vffasa.measurement import MeasuredState
from vffasa.metrics import crawl_metrics, run_metrics
from vffasa.sim import make_scenario, simulate
from vffasa.sim.mujoco_loop import mujoco_scenario, simulate_mujoco
from vffasa.sim.mujoco_plant import MuJoCoPlant


@pytest.fixture(scope="module")
def croc() -> vffasa.Robot:
    return vffasa.robots.load("crocodile-full")


@pytest.mark.parametrize("force", [50.0, 100.0])
def test_literal_pushes_are_survived_on_both_plants(croc: vffasa.Robot, force: float) -> None:
    """A lateral push of 50 / 100 N (as given) at μ = 0.5, from standing: both plants stay up."""
    scenario = make_scenario("paper", croc, duration=2.0, push_force=(0.0, force, 0.0))
    scenario = replace(scenario, start_height=0.2)  # already standing: the push is the test
    peaks = {}
    for plant in ("rigid", "mujoco"):
        alloc = QPAllocator(croc, mu=allocator_mu(0.5))
        if plant == "rigid":
            run = simulate(croc, VFFASA(croc), alloc, scenario, mu=0.5)
        else:
            run = simulate_mujoco(croc, VFFASA(croc), alloc, scenario, mu=0.5)
        assert run.status == "ok", run.metadata["message"]
        push = run_metrics(run)["push"]
        peaks[plant] = push["peak_py_mm"]
        assert push["peak_py_mm"] > 0.0  # pushed toward +y, and back
    print(f"peak p_y at {force:.0f} N: rigid {peaks['rigid']:.2f} mm, mujoco {peaks['mujoco']:.2f}")
    # Two engines, one controller: the legs' 8 kg and the soft contact move the peak, not 2x.
    assert 0.5 < peaks["mujoco"] / peaks["rigid"] < 2.0


@pytest.mark.parametrize("name", ["crocodile-full", "solo12", "go2", "anymal"])
def test_robots_stand_and_take_a_push_on_mujoco(name: str) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        robot = vffasa.robots.load(name)
    scenario = make_scenario("paper", robot, duration=1.8)  # push from 1.0 s
    run = simulate_mujoco(robot, VFFASA(robot), QPAllocator(robot, mu=allocator_mu(0.5)), scenario)
    assert run.status == "ok", run.metadata["message"]
    a = run.arrays
    weight = pin.computeTotalMass(robot.full_model) * 9.81
    quiet = (a["t"] > 0.7) & (a["t"] < 1.0)
    fz = a["forces"][quiet, :, 2].sum(axis=1)
    assert np.all(np.abs(fz - weight) < 0.01 * weight)
    assert run.metadata["plant"] == "mujoco"
    assert any(c["type"] == "Push" for c in run.metadata["scenario"]["components"])


def _edge_run(robot: vffasa.Robot, fraction: float, duration: float = 1.0) -> tuple[float, float]:
    """Stand on MuJoCo with rf loaded at ``fraction`` of μ = 0.5 by an internal squeeze.

    The squeeze is a pair of equal and opposite tangential forces on the diagonal feet rf and lh,
    along the line between them: zero net force and zero net moment, so the torso's balance is
    the controller's allocation; the squeeze is sized so that rf's commanded |f_t| / f_n (the
    allocation's own tangential force plus the squeeze) is exactly ``fraction`` × μ.

    Returns:
        rf's slip distance [mm] and its largest commanded |f_t| / f_n.
    """
    plant = MuJoCoPlant(robot, mu=0.5)
    plant.reset(robot.standing_configuration(), robot.nominal_foot_positions())
    step = ControlStep(robot, VFFASA(robot), QPAllocator(robot, mu=allocator_mu(0.5)))
    legs = LegController(robot)
    ref = Reference.hold(np.r_[np.zeros(5), robot.standing_height, robot.torso_reference()])
    full = robot.full_model
    torso_v = [full.joints[full.getJointId(j)].idx_v for j in robot.torso_joints]
    rf, lh = robot.foot_names.index("rf"), robot.foot_names.index("lh")
    worst = 0.0
    for _ in range(round(duration / plant.dt)):
        contacts = plant.contacts
        _, meas, q, v = plant.map.measure(plant.data, contacts.in_contact, contacts.normals)
        state = MeasuredState.from_arrays(
            plant.map.reduced_configuration(q), np.r_[v[:6], v[torso_v]], robot.torso_joints
        )
        out = step(state, meas, ref)
        f = out.force_map(robot.foot_names)
        d = contacts.positions[rf, :2] - contacts.positions[lh, :2]
        d /= np.linalg.norm(d)
        # |f_t,rf + T d| = fraction μ f_n,rf: the squeeze T on top of the allocation's own f_t.
        a_t, r = f[rf, :2], fraction * 0.5 * f[rf, 2]
        ad = float(a_t @ d)
        squeeze = -ad + math.sqrt(max(ad * ad - float(a_t @ a_t) + r * r, 0.0))
        f[rf, :2] += squeeze * d
        f[lh, :2] -= squeeze * d
        worst = max(worst, float(np.hypot(*f[rf, :2]) / f[rf, 2]))
        plant.step(legs.command(q, v, contacts.in_contact, f, out.torso_torques).torques)
    return float(plant.slip_distance[rf]) * 1e3, worst


def test_slip_of_a_foot_at_the_cone_edge_with_and_without_margin(croc: vffasa.Robot) -> None:
    """rf at the edge of the true cone (margin 0) and at the default margin (0.9 μ), 1 s each."""
    slip_edge, ratio_edge = _edge_run(croc, 1.0)
    slip_margin, ratio_margin = _edge_run(croc, 1.0 - DEFAULT_CONE_MARGIN)
    print(
        f"rf slip in 1 s: at the cone's edge {slip_edge:.2f} mm, "
        f"{DEFAULT_CONE_MARGIN:.0%} inside it {slip_margin:.2f} mm"
    )
    assert ratio_edge == pytest.approx(0.5) and ratio_margin == pytest.approx(0.45)
    # MuJoCo's soft friction creeps under any tangential load, more the nearer the edge.
    assert 0.0 < slip_margin < slip_edge


@pytest.mark.slow
def test_three_cycle_crawl_walks_the_commanded_distance(croc: vffasa.Robot) -> None:
    scenario = make_scenario("crawl", croc, cycles=3)
    alloc = QPAllocator(croc, mu=allocator_mu(0.5))
    run = simulate_mujoco(croc, VFFASA(croc), alloc, scenario, mu=0.5)
    assert run.status == "ok", run.metadata["message"]
    crawl = crawl_metrics(run)
    assert crawl["distance_mm"] >= 0.9 * crawl["distance_commanded_mm"]


def test_bad_input_is_one_line_and_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    cases = [
        ["--robot", "crocodile-published"],  # MuJoCo refuses the printed b_f1 inertia
        [
            "--robot",
            str(vffasa.robots.urdf_dir() / "crocodile.urdf"),
            "--torso-joints",
            "q_f1,q_h1",
            "--feet",
            "rf=rf_foot,lf=no_such_foot,rh=rh_foot,lh=lh_foot",
        ],
        ["--robot", "crocodile-full", "--push", "nan"],  # a NaN command
    ]
    expect = ["b_f1", "no_such_foot", "nan"]
    for argv, word in zip(cases, expect, strict=True):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                code = main(["simulate", "--plant", "mujoco", "--duration", "0.1", *argv])
            except SystemExit as exc:  # argparse rejects some values itself, also with exit 2
                code = exc.code
        err = capsys.readouterr().err.strip()
        assert code == 2, argv
        assert len(err.splitlines()) == 1 and word in err.lower(), err


def test_mujoco_start_height(croc: vffasa.Robot) -> None:
    paper = make_scenario("paper", croc)
    assert mujoco_scenario(croc, paper).start_height == pytest.approx(0.8 * croc.standing_height)


@pytest.mark.parametrize("t_start", [0.0, 0.137])
def test_the_loops_timelines_are_the_reference_and_pushes_at_each_steps_time(
    croc: vffasa.Robot, t_start: float
) -> None:
    """Entry k of the loop's timelines is reference(t) and the pushes at t, t = t_start + k dt.

    From 0 they are simulate()'s timelines (evaluated at once); from an off-grid start (a
    crawl's) each entry is evaluated at its own time. The oracle calls the scenario's
    reference and push schedule at the loop's own times, one by one.
    """
    from vffasa.sim.mujoco_loop import _timelines
    from vffasa.sim.schedules import PushSchedule

    scenario = make_scenario("paper", croc, duration=2.5, push_force=(0.0, 100.0, 0.0))
    dt, n = 0.002, 1250
    times = (t_start + np.arange(n) * dt).tolist()
    assert times == [t_start + k * dt for k in range(n)]  # the loop's t, bit for bit
    pushes = PushSchedule(scenario, croc)
    refs, pushed = _timelines(scenario.reference_function(croc), pushes, dt, t_start, times)
    assert len(refs) == len(pushed) == n
    oracle_ref, oracle_pushes = scenario.reference_function(croc), PushSchedule(scenario, croc)
    n_pushed = 0
    for k, t in enumerate(times):
        expected = oracle_ref(t)
        got_r, want_r = refs[k], expected
        for got, want in zip(
            (got_r.q_d, got_r.v_d, got_r.a_d), (want_r.q_d, want_r.v_d, want_r.a_d), strict=True
        ):
            assert np.array_equal(got.view(np.uint64), want.view(np.uint64))
        got_f, want_f = pushed[k], oracle_pushes.at(t)
        assert len(got_f) == len(want_f)
        for a, b in zip(got_f, want_f, strict=True):
            assert a.joint_id == b.joint_id
            assert np.array_equal(a.force, b.force) and np.array_equal(a.local_point, b.local_point)
        n_pushed += bool(want_f)
    assert n_pushed == 250  # the 100 N push acts from 1.0 to 1.5 s
