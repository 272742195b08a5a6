"""Support-polygon geometry (vffasa.geometry) against Qhull (scipy.spatial.ConvexHull)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import ConvexHull

from vffasa.errors import ScenarioError
from vffasa.geometry import convex_hull, hull_polygon, shrink_polygon, support_margin

coords = st.floats(-1.0, 1.0, allow_nan=False).map(lambda x: round(x, 3))
point_sets = st.lists(st.tuples(coords, coords, coords), min_size=3, max_size=12)


def _qhull(pts: np.ndarray) -> ConvexHull | None:
    xy = np.unique(pts[:, :2], axis=0)
    if len(xy) < 3 or np.linalg.matrix_rank(xy[1:] - xy[0], tol=1e-9) < 2:
        return None
    return ConvexHull(xy)


def _signed_area(poly: np.ndarray) -> float:
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


@settings(max_examples=100, deadline=None)
@given(point_sets)
def test_hull_is_qhulls_and_counter_clockwise(points: list[tuple[float, float, float]]) -> None:
    pts = np.array(points)
    ref = _qhull(pts)
    if ref is None:
        return
    poly = hull_polygon(pts)
    # Qhull keeps exactly the extreme points; so do we (no duplicates, no points on edges).
    assert {tuple(p) for p in poly} == {tuple(ref.points[i]) for i in ref.vertices}
    assert len(poly) == len(ref.vertices)
    assert _signed_area(poly) == pytest.approx(ref.volume, rel=1e-9, abs=1e-12)  # CCW: > 0
    np.testing.assert_array_equal(poly, pts[convex_hull(pts), :2])


@settings(max_examples=100, deadline=None)
@given(point_sets, st.tuples(coords, coords))
def test_support_margin_is_the_signed_distance_of_qhulls_facets(
    points: list[tuple[float, float, float]], p: tuple[float, float]
) -> None:
    pts = np.array(points)
    ref = _qhull(pts)
    if ref is None:
        assert support_margin(p, pts) == -math.inf
        return
    # Qhull's facets: unit outward normal n and offset c, n·x + c <= 0 inside.
    expected = -float(np.max(ref.equations @ np.array([p[0], p[1], 1.0])))
    assert support_margin(p, pts) == pytest.approx(expected, abs=1e-9)


def test_shrunk_triangle_is_margin_inside_every_edge() -> None:
    tri = np.array([[0.0, 0.0], [0.4, 0.05], [0.1, 0.3]])
    margin = 0.02
    inner = shrink_polygon(hull_polygon(tri), margin)
    eq = ConvexHull(tri).equations
    for v in inner:
        d = np.sort(eq @ np.append(v, 1.0))
        # on the two edges' offset lines, strictly inside the third
        np.testing.assert_allclose(d[1:], [-margin, -margin], atol=1e-12)
        assert d[0] < -margin
    with pytest.raises(ScenarioError, match="inradius"):
        shrink_polygon(hull_polygon(tri), 1.0)


def test_degenerate_sets() -> None:
    assert convex_hull(np.zeros((0, 2))).tolist() == []
    assert convex_hull([[1.0, 2.0], [1.0, 2.0]]).tolist() == [0]
    line = np.array([[0.0, 0.0], [2.0, 2.0], [1.0, 1.0]])
    assert convex_hull(line).tolist() == [0, 1]  # the two ends
    assert support_margin([0.5, 0.5], line) == -math.inf
