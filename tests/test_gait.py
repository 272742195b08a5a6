"""The crawl planner (vffasa.sim.gait) and the crawl in closed loop."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from vffasa import robots
from vffasa.errors import ScenarioError
from vffasa.sim.gait import CrawlParams, CrawlPlan
from vffasa.sim.terrain import Flat, Slope, rugged


@pytest.fixture(scope="module")
def croc():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return robots.load("crocodile")


@pytest.fixture(scope="module")
def croc_full():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return robots.load("crocodile-full")


def _triangle_margin(p: np.ndarray, tri: np.ndarray) -> float:
    """Signed distance of p to the edges of a triangle (any vertex order), by cross products."""
    a, b, c = tri[:, :2]
    area2 = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
    sign = 1.0 if area2 > 0 else -1.0
    out = math.inf
    for u, v in ((a, b), (b, c), (c, a)):
        cross = (v[0] - u[0]) * (p[1] - u[1]) - (v[1] - u[1]) * (p[0] - u[0])
        out = min(out, sign * cross / math.hypot(v[0] - u[0], v[1] - u[1]))
    return out


@pytest.mark.parametrize(
    "terrain",
    [Flat(), rugged(seed=1), Slope(20.0, "up"), Slope(20.0, "across")],
    ids=["flat", "rugged", "slope-up", "slope-across"],
)
def test_com_inside_support_triangle_with_margin(croc, terrain):
    plan = CrawlPlan(croc, terrain, cycles=2)
    margin = plan.params.margin
    assert len(plan.steps) >= 8
    for s in plan.steps:
        others = [j for j in range(4) if j != s.index]
        for t in np.linspace(s.liftoff, s.touchdown - 1e-6, 7):
            assert not plan.in_stance(s.index, t)
            feet = np.array([plan.ground_point(j, t) for j in others])
            com = croc.center_of_mass(plan.configuration(t))  # the whole body, torso bent
            m = _triangle_margin(com, feet)
            assert m >= margin - 5e-4, (s.foot, t, m)


def test_commanded_distance_and_footholds_on_terrain(croc):
    terrain = rugged(seed=2)
    plan = CrawlPlan(croc, terrain, cycles=3)
    assert plan.distance_commanded == pytest.approx(3 * 0.22)
    for s in plan.steps:
        assert s.end[2] == pytest.approx(terrain.height(s.end[0], s.end[1]))
    # every foot ends at its nominal offset moved by the commanded distance
    shift = plan.final_anchors[:, 0] - plan.initial_anchors[:, 0]
    assert np.allclose(shift, 0.66, atol=1e-9)
    # steady-state steps are exactly one stride
    mid = [s for s in plan.steps if plan.t0 + 2.4 <= s.liftoff < plan.t0 + 4.8]
    assert len(mid) == 4
    assert all(abs(s.end[0] - s.start[0] - 0.22) < 1e-9 for s in mid)


@pytest.mark.parametrize(
    "terrain", [Flat(), rugged(seed=3), Slope(20.0, "down")], ids=["flat", "rugged", "slope-down"]
)
def test_footholds_within_leg_reach(croc_full, terrain):
    from vffasa.legs import LegKinematics

    plan = CrawlPlan(croc_full, terrain, cycles=2)
    legs = LegKinematics(croc_full)
    worst = 0.0
    for t in np.arange(plan.t0, plan.duration, 0.05):
        q_full = legs.full_configuration(plan.configuration(t))
        for i, f in enumerate(croc_full.foot_names):
            if not plan.in_stance(i, t):
                continue
            d = np.linalg.norm(plan.ground_point(i, t) - legs.hip_position(q_full, f))
            worst = max(worst, d / legs.leg(f).reach)
    assert worst < 1.0, worst


def test_weights_reach_targets_on_schedule(croc):
    plan = CrawlPlan(croc, cycles=1)
    w_max = plan.params.weight_max
    r = plan.t_ramp
    for s in plan.steps:
        assert plan.weight(s.index, s.liftoff - r - 1e-6) == pytest.approx(1.0)
        assert plan.weight(s.index, s.liftoff - 1e-9) == pytest.approx(w_max, rel=1e-6)
        assert plan.weight(s.index, s.touchdown) == pytest.approx(w_max)
        assert plan.weight(s.index, s.touchdown + r) == pytest.approx(1.0)
        ramp = [plan.weight(s.index, t) for t in np.linspace(s.liftoff - r, s.liftoff, 20)]
        assert np.all(np.diff(ramp) >= 0)
        # only the swinging foot is unloaded, never two at once
        others = [plan.weight(j, s.liftoff) for j in range(4) if j != s.index]
        assert others == [1.0, 1.0, 1.0]
    assert all(plan.stance_at(plan.t0 - 1e-3))


def test_bad_parameters(croc):
    with pytest.raises(ScenarioError, match="duty factor"):
        CrawlPlan(croc, params=CrawlParams(duty_factor=0.7))
    with pytest.raises(ScenarioError, match="order"):
        CrawlPlan(croc, params=CrawlParams(order=("lh", "lf", "rh", "rh")))
    with pytest.raises(ScenarioError, match="cycles"):
        CrawlPlan(croc, cycles=0)
    with pytest.raises(ScenarioError, match="margin"):
        CrawlPlan(croc, params=CrawlParams(margin=0.2))


def test_flat_crawl_three_cycles(croc):
    """3 cycles on flat ground: 3 × 0.22 m within 10 %, no fall, smooth load transfer."""
    from vffasa.experiment import RunSpec, execute

    run, metrics = execute(
        RunSpec(controller="vf-fasa", allocator="qp", scenario="crawl", noise="none", cycles=3)
    )
    c = metrics["crawl"]
    assert run.status == "ok" and not c["fell"]
    assert c["distance_mm"] == pytest.approx(660.0, rel=0.10)
    assert c["min_margin_mm"] > 0.0
    assert c["transitions"] == 2 * 14
    assert c["max_transition_jump_n"] <= c["transition_bound_n"]
    # the logged (z) weight of a foot is W_max at its lift-off sample, 1 once reloaded
    plan_steps = run.metadata["scenario"]["gait"]["steps"]
    feet = run.foot_names
    t = run["t"]
    for s in plan_steps[:4]:
        k = int(np.searchsorted(t, s["liftoff"] - 1e-9)) - 1
        assert run["weights"][k, feet.index(s["foot"])] == pytest.approx(1000.0, rel=0.05)
        k1 = int(np.searchsorted(t, s["touchdown"] + 0.081))
        assert run["weights"][k1, feet.index(s["foot"])] == pytest.approx(1.0)
        assert not run["stance"][k + 2, feet.index(s["foot"])]
    # a swing foot carries no force; the support forces carry the weight on average
    assert np.all(run["forces"][~run["stance"]] == 0.0)
    sel = run.window(5.0, 8.0)
    fz = run["forces"][sel, :, 2].sum(axis=1).mean()
    assert fz == pytest.approx(croc.mass * 9.81, rel=0.03)
