"""Plane geometry of support polygons: the convex hull of the feet, margins, inward offsets.

One convex hull for the whole package: the crawl planner (:mod:`vffasa.sim.gait`), the crawl
metrics (:mod:`vffasa.metrics`) and the viewer's support polygon (:mod:`vffasa.viz.frames`) use
:func:`convex_hull` / :func:`hull_polygon`. Points are given as (k, 2) or (k, 3) arrays; only x and
y are used [m]. Polygons are counter-clockwise (CCW) (m, 2) vertex arrays.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from vffasa.errors import ScenarioError

__all__ = ["convex_hull", "hull_polygon", "shrink_polygon", "support_margin"]


def convex_hull(points: np.ndarray | Sequence[Sequence[float]]) -> np.ndarray:
    """Indices of the convex hull's vertices, counter-clockwise (Andrew's monotone chain).

    The chain starts at the point of smallest x (then smallest y). Duplicate points and points on
    an edge are left out. Points that span no area give their distinct extreme points (two for a
    segment, one for a single point, none for none).

    Args:
        points: Points (k, ≥2) [m]; columns after the second are ignored.

    Returns:
        Indices (m,) into ``points``.
    """
    pts = np.asarray(points, dtype=float)
    if len(pts) == 0:
        return np.zeros(0, dtype=int)
    pts = pts.reshape(len(pts), -1)[:, :2]
    first: dict[tuple[float, float], int] = {}
    for i, (x, y) in enumerate(pts.tolist()):
        first.setdefault((x, y), i)
    order = sorted(first)
    if len(order) < 3:
        return np.array([first[p] for p in order], dtype=int)

    def cross(o: tuple[float, float], a: tuple[float, float], b: tuple[float, float]) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list[tuple[float, float]] = []
    for p in order:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0.0:
            lower.pop()
        lower.append(p)
    upper: list[tuple[float, float]] = []
    for p in reversed(order):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0.0:
            upper.pop()
        upper.append(p)
    return np.array([first[p] for p in lower[:-1] + upper[:-1]], dtype=int)


def hull_polygon(points: np.ndarray | Sequence[Sequence[float]]) -> np.ndarray:
    """The convex hull of ``points`` as a CCW polygon (m, 2) [m] (see :func:`convex_hull`)."""
    pts = np.asarray(points, dtype=float)
    if len(pts) == 0:
        return np.zeros((0, 2))
    pts = pts.reshape(len(pts), -1)
    return pts[convex_hull(pts), :2].copy()


def support_margin(point: Sequence[float] | np.ndarray, feet: np.ndarray) -> float:
    """Stability margin [m]: distance from ``point`` (x, y) to the edge of the support polygon.

    The support polygon is the convex hull of the feet's horizontal positions (k ≥ 3). Positive
    inside (the distance to the nearest edge), negative outside (minus the largest distance past
    an edge line). Fewer than three feet, or feet on one line: −inf.
    """
    hull = hull_polygon(np.asarray(feet, dtype=float))
    if hull.shape[0] < 3:
        return -math.inf
    p = np.asarray(point, dtype=float)[:2]
    best = math.inf
    for a, b in zip(hull, np.roll(hull, -1, axis=0), strict=True):
        e = b - a
        # Inward normal of a CCW edge is (−e_y, e_x).
        d = (-(p[0] - a[0]) * e[1] + (p[1] - a[1]) * e[0]) / math.hypot(e[0], e[1])
        best = min(best, d)
    return float(best)


def shrink_polygon(hull: np.ndarray, margin: float) -> np.ndarray:
    """The CCW convex polygon with every edge moved inward by ``margin`` [m] (triangles exact).

    Raises:
        ScenarioError: The margin is larger than the polygon's inradius (nothing is left).
    """
    n = hull.shape[0]
    lines = []
    for i in range(n):
        a, b = hull[i], hull[(i + 1) % n]
        e = (b - a) / np.linalg.norm(b - a)
        nrm = np.array([-e[1], e[0]])
        lines.append((a + margin * nrm, e))
    out = []
    for i in range(n):
        (p1, d1), (p2, d2) = lines[i - 1], lines[i]
        mat = np.column_stack([d1, -d2])
        s = np.linalg.solve(mat, p2 - p1)
        out.append(p1 + s[0] * d1)
    poly = np.array(out)
    for a, b in zip(hull, np.roll(hull, -1, axis=0), strict=True):
        e = b - a
        if np.any(-(poly[:, 0] - a[0]) * e[1] + (poly[:, 1] - a[1]) * e[0] < -1e-12):
            raise ScenarioError(
                f"stability margin {margin * 1e3:.0f} mm is larger than a support triangle's "
                "inradius: no CoM position keeps it"
            )
    return poly
