"""Leg kinematics: IK to the world foot points, τ_leg = −J_legᵀ f checked by virtual work."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import vffasa
from vffasa import robots
from vffasa.allocation import AllocationStatus, QPAllocator
from vffasa.controllers import VFFASA, Reference
from vffasa.errors import URDFError
from vffasa.leg_mapping import MasslessLegs
from vffasa.legs import LegKinematics
from vffasa.state import paper_configuration

ROBOTS = ["solo12", "go2", "crocodile-full"]


def _load(name):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return robots.load(name)


@pytest.fixture(scope="module", params=ROBOTS)
def robot(request):
    return _load(request.param)


def _state(robot):
    q = robot.standing_configuration()
    q[0] += 0.01
    q[1] -= 0.015
    q[2] -= 0.01
    feet = robot.nominal_foot_positions()
    return q, feet, robot.dynamics(q, np.zeros(robot.nv), foot_positions=feet)


def test_ik_puts_feet_on_targets(robot):
    lk = LegKinematics(robot)
    q, feet, _ = _state(robot)
    sol = lk.solve(q, feet)
    assert np.all(sol.converged)
    for i, foot in enumerate(robot.foot_names):
        np.testing.assert_allclose(lk.foot_position(sol.q, foot), feet[i], atol=1e-6)
    np.testing.assert_allclose(sol.q[:7], q[:7])


def test_leg_torques_by_virtual_work(robot):
    lk = LegKinematics(robot)
    _, feet, d = _state(robot)
    rng = np.random.default_rng(0)
    forces = rng.normal(0, 20, (len(feet), 3)) + np.array([0.0, 0.0, 60.0])
    res = lk.evaluate(d, forces)
    h = 1e-6
    for i, foot in enumerate(res.stance):
        leg = lk.leg(foot)
        tau = res.torques[foot]
        for j, iq in enumerate(leg.idx_q):
            qp, qm = res.q.copy(), res.q.copy()
            qp[iq] += h
            qm[iq] -= h
            dp = (lk.foot_position(qp, foot) - lk.foot_position(qm, foot)) / (2 * h)
            # virtual work: tau · dq + f · dp = 0 for a massless leg in balance
            assert tau[j] == pytest.approx(-forces[i] @ dp, abs=1e-6)


def test_control_step_reports_leg_torques(robot):
    """ControlStep's leg layer: τ_leg balances the allocated foot force by virtual work."""
    q, _, d = _state(robot)
    step = vffasa.ControlStep(robot, VFFASA(robot), QPAllocator(robot), legs=MasslessLegs(robot))
    state = vffasa.MeasuredState.from_arrays(q, np.zeros(robot.nv), robot.torso_joints)
    contacts = vffasa.Contacts.flat(d.stance, d.foot_positions)
    out = step(state, contacts, Reference.hold(paper_configuration(q)))
    assert out.status in (AllocationStatus.SOLVED, AllocationStatus.RELAXED)
    res = step.legs.last
    assert res is not None and res.ok
    lk, h, col = step.legs.kinematics, 1e-6, 0
    for i, foot in enumerate(out.stance):
        for iq in lk.leg(foot).idx_q:
            qp, qm = res.q.copy(), res.q.copy()
            qp[iq] += h
            qm[iq] -= h
            dp = (lk.foot_position(qp, foot) - lk.foot_position(qm, foot)) / (2 * h)
            assert out.joint_torques[col] == pytest.approx(-out.forces[i] @ dp, abs=1e-6)
            col += 1
    assert col == len(out.joint_names) == len(out.joint_torques)


def test_effort_and_reach_violations_are_flagged():
    robot = _load("go2")
    lk = LegKinematics(robot)
    _, feet, d = _state(robot)
    res = lk.evaluate(d, np.tile([0, 0, 2000.0], (4, 1)))
    assert "rf:effort" in res.violations and not res.ok
    far = feet.copy()
    far[0, 2] -= 1.0
    d2 = robot.dynamics(robot.standing_configuration(), np.zeros(robot.nv), foot_positions=far)
    res2 = lk.evaluate(d2, np.tile([0, 0, 10.0], (4, 1)))
    assert "rf:reach" in res2.violations and "rf:ik" in res2.violations
    assert res2.hip_distance[0] > res2.reach[0]


def test_no_legs_raises():
    with pytest.raises(URDFError):
        LegKinematics(_load("crocodile"))
