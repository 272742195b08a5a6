"""Terrains (vffasa.sim.terrain), terrain normals in the plant and allocator, friction limits."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from vffasa import robots
from vffasa.errors import ScenarioError
from vffasa.sim.terrain import Flat, HeightField, Slope, make_terrain, rugged


@pytest.fixture(scope="module")
def croc():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return robots.load("crocodile")


@pytest.mark.parametrize(
    ("direction", "expected"),
    [("up", (-1, 0)), ("down", (1, 0)), ("across", (0, -1))],
)
def test_slope_plane(direction, expected):
    a = math.radians(20.0)
    s = Slope(20.0, direction, mu=0.5)
    n = s.normal(0.3, -0.2)
    assert n == pytest.approx([expected[0] * math.sin(a), expected[1] * math.sin(a), math.cos(a)])
    # the normal is perpendicular to two surface directions
    p0, px, py = (s.on_surface(xy) for xy in ((0.1, 0.1), (0.4, 0.1), (0.1, 0.5)))
    assert abs(n @ (px - p0)) < 1e-12 and abs(n @ (py - p0)) < 1e-12
    assert s.height(0.0, 0.0) == 0.0  # through the origin, as the viewer draws it
    assert s.describe() == {"type": "slope", "normal": n.tolist()}
    assert s.max_tilt_deg == pytest.approx(20.0)
    assert not Slope(20.0, direction, mu=0.3).friction_feasible()
    assert Slope(20.0, direction, mu=0.37).friction_feasible()


def test_heightfield_matches_viewer_triangles():
    x, y = np.array([0.0, 0.1, 0.2]), np.array([0.0, 0.2])
    h = np.array([[0.0, 0.02], [0.01, -0.01], [0.03, 0.0]])
    hf = HeightField(x, y, h)
    for i in range(3):
        for j in range(2):
            assert hf.height(x[i], y[j]) == pytest.approx(h[i, j])
    # cell (0, 0): triangle (a, b, c) below the diagonal, normal ⟂ to its edges
    a, b, c = (np.array([x[i], y[j], h[i, j]]) for i, j in ((0, 0), (1, 0), (1, 1)))
    p = (a + b + c) / 3
    assert hf.height(p[0], p[1]) == pytest.approx(p[2])
    n = hf.normal(p[0], p[1])
    assert abs(n @ (b - a)) < 1e-12 and abs(n @ (c - a)) < 1e-12 and n[2] > 0
    d = hf.describe()
    assert d["type"] == "heightfield" and np.shape(d["heights"]) == (3, 2)


def test_rugged_is_seeded_and_bounded():
    a, b, c = rugged(seed=4), rugged(seed=4), rugged(seed=5)
    assert np.array_equal(a.heights, b.heights)
    assert not np.array_equal(a.heights, c.heights)
    assert np.max(np.abs(a.heights)) == pytest.approx(0.030)
    assert 0.0 < a.max_tilt_deg < 45.0


def test_bad_terrains():
    with pytest.raises(ScenarioError):
        Slope(70.0)
    with pytest.raises(ScenarioError):
        Slope(20.0, "sideways")
    with pytest.raises(ScenarioError):
        Flat(mu=0.0)
    with pytest.raises(ScenarioError):
        HeightField([0, 1], [0, 1], np.zeros((3, 2)))
    with pytest.raises(ScenarioError):
        make_terrain("ice")


def test_friction_pyramid_axis_is_terrain_normal(croc):
    """The QP's cone rows about a slope normal: axis = normal, facets symmetric about it."""
    from vffasa.allocation import QPAllocator

    s = Slope(20.0, "across")
    n = s.normal(0, 0)
    alloc = QPAllocator(croc, mu=0.5)
    stance = croc.foot_names
    C, _, _ = alloc.problem_rows(stance, croc.nv, np.tile(n, (4, 1)))
    nf = alloc.cone.n_rows
    for i in range(4):
        rows = C[i * (nf + 1) : i * (nf + 1) + nf, 3 * i : 3 * i + 3]
        along = rows @ n
        assert np.allclose(along, along[0]) and along[0] < 0  # every facet tilts equally
        tangential = rows - np.outer(along, n)
        assert np.allclose(tangential.sum(axis=0), 0.0, atol=1e-12)  # symmetric about n
        assert C[i * (nf + 1) + nf, 3 * i : 3 * i + 3] == pytest.approx(n)  # normal-force row
        axis = alloc.cone.axis(n)
        assert axis == pytest.approx(n)


def _crawl_run(croc, mu, duration, direction="up"):
    from vffasa.allocation import QPAllocator
    from vffasa.controllers import VFFASA
    from vffasa.sim import make_scenario, simulate

    sc = make_scenario(
        "crawl",
        croc,
        duration=duration,
        terrain="slope",
        slope_deg=20.0,
        slope_direction=direction,
        mu=mu,
        cycles=1,
    )
    alloc = QPAllocator(croc, mu=mu)
    seen = []
    allocate = alloc.allocate

    def spy(dyn, u_hat, normals=None):
        seen.append(np.array(normals))
        return allocate(dyn, u_hat, normals=normals)

    alloc.allocate = spy  # type: ignore[method-assign]
    run = simulate(croc, VFFASA(croc), alloc, sc, noise="none")
    return sc, run, seen


def test_slope_normals_reach_plant_and_allocator(croc):
    sc, run, seen = _crawl_run(croc, 0.5, 1.2, "across")
    n = sc.terrain.normal(0, 0)
    assert all(np.allclose(s, n) for s in seen)
    assert run.metadata["terrain"] == {"type": "slope", "normal": n.tolist()}
    assert run.metadata["mu"] == 0.5
    # feet start on the slope surface
    a = run["anchors"][0]
    assert np.allclose(a[:, 2], [sc.terrain.height(p[0], p[1]) for p in a])


def test_slope_steeper_than_friction_is_reported_infeasible(croc):
    from vffasa.metrics import crawl_metrics

    _, ok_run, _ = _crawl_run(croc, 0.5, 1.5)
    _, bad_run, _ = _crawl_run(croc, 0.3, 1.5)  # tan 20° = 0.36 > 0.3
    ok, bad = crawl_metrics(ok_run), crawl_metrics(bad_run)
    relaxed = bad_run.metadata["status_codes"].index("relaxed")
    assert np.mean(bad_run["status"] == relaxed) > 0.5
    assert bad["infeasible"] and bad["friction_feasible"] is False
    assert bad["relaxed_pct"] > 50.0
    # at μ = 0.5 (> tan 20°) standing and most of the gait's start are feasible
    assert ok["friction_feasible"] is True and ok["relaxed_pct"] < 20.0
    # the QP kept every commanded force inside the friction cone: no silent sliding
    n = Slope(20.0, "up").normal(0, 0)
    f = bad_run["forces_cmd"][bad_run["stance"]]
    fn = f @ n
    ft = np.linalg.norm(f - np.outer(fn, n), axis=1)
    assert np.all(ft <= 0.3 * fn + 1e-6)
