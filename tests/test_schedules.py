"""Push schedule: the forces of each set of pushes built once equal the scenario's, every step."""

import numpy as np

from vffasa.sim import make_scenario
from vffasa.sim.scenarios import Push
from vffasa.sim.schedules import PushSchedule


def test_cached_push_forces_are_the_scenarios_at_every_step(croc):
    sc = make_scenario("paper", croc)
    sc = sc + type(sc)("extra", 4.0, (Push(1.2, 1.3, (5.0, 0.0, -2.0), point=(0.0, 0.01, 0.0)),))
    schedule = PushSchedule(sc, croc)
    joint, com = croc.link_com(croc.model.frames[2].name)
    for k in range(0, 2000, 3):
        t = k * 0.002
        got = schedule.at(t)
        want = sc.pushes_at(t)  # the scenario's own list, forces scaled to the robot
        assert len(got) == len(want)
        for e, p in zip(got, want, strict=True):
            np.testing.assert_array_equal(e.force, p.force)
            np.testing.assert_array_equal(e.local_point, com if p.point is None else p.point)
            assert e.joint_id == joint and not e.force.flags.writeable
    assert schedule.at(1.25) is schedule.at(1.26)  # one tuple per set of pushes
    assert len(schedule.at(1.25)) == 2 and schedule.at(0.5) == ()


def test_push_timeline_is_the_scenarios_pushes_at_every_step(croc):
    """Overlapping windows, from a branch tick on: entry k - start holds the pushes at k dt."""
    sc = make_scenario("paper", croc)
    sc = sc + type(sc)("extra", 4.0, (Push(1.2, 1.3, (5.0, 0.0, -2.0)), Push(0.999, 1.0)))
    schedule = PushSchedule(sc, croc)
    for start in (0, 601):
        timeline = schedule.timeline(0.002, start, 2000)
        assert len(timeline) == 2000 - start
        for k in range(start, 2000):
            want = sc.pushes_at(k * 0.002)  # the scenario's own comparisons
            got = timeline[k - start]
            assert [tuple(e.force) for e in got] == [p.force for p in want], k
