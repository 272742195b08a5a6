"""A run's reference evaluated at once equals the reference evaluated at each step, bit for bit.

The oracle is :meth:`vffasa.sim.scenarios.Scenario.reference` — a fresh function at each time,
the scalar path with Pinocchio's RPY Jacobians — compared by the bytes of every array (so a
−0.0 for a +0.0 fails too).
"""

import math

import numpy as np
import pytest

from vffasa.sim import make_scenario
from vffasa.sim.scenario_reference import ScenarioReference, reference_timeline
from vffasa.sim.scenarios import BaseShift, HeightStep, Scenario, SineTracking

DT = 0.002


def _same(ref, want) -> bool:
    pairs = zip((ref.q_d, ref.v_d, ref.a_d), (want.q_d, want.v_d, want.a_d), strict=True)
    return all(a.dtype == b.dtype and a.tobytes() == b.tobytes() for a, b in pairs)


def _check(sc: Scenario, robot, start: int = 0, stop: int | None = None) -> list:
    stop = round(sc.duration / DT) if stop is None else stop
    timeline = reference_timeline(sc.reference_function(robot), DT, start, stop)
    assert len(timeline) == stop - start
    bad = [
        k for k in range(start, stop) if not _same(timeline[k - start], sc.reference(k * DT, robot))
    ]
    assert bad == [], f"steps {bad[:5]}... differ from the reference at k dt"
    return list(timeline)


@pytest.mark.parametrize("name", ["paper", "fault-leg", "fault-torso", "paper+fault-nominal"])
def test_timeline_equals_the_reference_at_every_step(croc, name):
    """Standing, push, sine tracking, a base shift, and a shift under way under the sines."""
    parts = [make_scenario(part, croc) for part in name.split("+")]
    sc = parts[0] if len(parts) == 1 else parts[0] + parts[1]
    refs = _check(sc, croc)
    moving = [r for r in refs if np.any(r.v_d[0:3])]
    assert moving or name.startswith("fault")  # the paper's sines turn the base
    assert not any(r.q_d.flags.writeable for r in refs if not np.any(r.v_d[3:6]))


def test_a_timeline_from_a_branch_tick_on(croc):
    """What a continuation builds at its branch tick: steps [start, stop) only."""
    sc = make_scenario("paper", croc)
    _check(sc, croc, start=997, stop=1503)
    _check(sc, croc, start=1999, stop=2000)
    assert reference_timeline(sc.reference_function(croc), DT, 5, 5) == []


def test_random_compositions(croc):
    """Overlapping sines, ramped and instant shifts, several height steps, at random."""
    rng = np.random.default_rng(7)
    n = 6 + croc.n_torso
    for _ in range(12):
        comps = []
        for _ in range(rng.integers(0, 3)):
            comps.append(HeightStep(float(rng.uniform(0, 0.8)), float(rng.uniform(0.1, 0.3))))
        for _ in range(rng.integers(0, 3)):
            ramp = float(rng.choice([0.0, rng.uniform(0.01, 0.5)]))
            offset = tuple(rng.normal(scale=0.05, size=3).tolist())
            comps.append(BaseShift(float(rng.uniform(0, 0.8)), ramp, offset))
        for _ in range(rng.integers(0, 4)):
            s = float(rng.uniform(0, 0.8))
            amp = tuple((rng.normal(size=n) * 0.1).tolist())
            comps.append(
                SineTracking(s, s + float(rng.uniform(0, 0.6)), amp, float(rng.uniform(0.2, 5)))
            )
        sc = Scenario("random", 1.0, tuple(comps), start_height=float(rng.uniform(0, 0.2)))
        _check(sc, croc)


def test_a_function_without_a_timeline_is_evaluated_at_each_step(croc):
    """A gait's (or a user's) reference: entry i is the function at (start + i) dt."""
    calls = []

    def reference(t: float):
        calls.append(t)
        return make_scenario("paper", croc).reference(t, croc)

    timeline = reference_timeline(reference, DT, 10, 20)
    assert not isinstance(reference, ScenarioReference) and len(timeline) == 10
    assert _same(timeline[3], make_scenario("paper", croc).reference(13 * DT, croc))
    assert calls == [13 * DT]
    assert math.isclose(calls[0], 0.026)
