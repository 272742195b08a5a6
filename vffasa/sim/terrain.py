"""Ground shapes for walking: flat, a seeded rugged height field, and a plane slope of any angle.

A terrain gives the ground height z(x, y) [m], the unit contact normal n(x, y) in {w} and the
friction coefficient μ of its surface. The plant's contact normals and the allocator's friction
cones follow n at each stance foot; the plant's true cone uses μ.

* :class:`Flat`: z = 0, n = +z.
* :class:`Slope`: a plane through the origin tilted by ``angle_deg`` so that it rises along the
  walking direction (+x, ``"up"``), falls along it (``"down"``) or rises to the robot's left (+y,
  ``"across"``).
* :class:`HeightField`: heights on a regular grid, interpolated on the same triangles the viewer
  draws (each cell split along its (i, j)–(i+1, j+1) diagonal), so a foot stands exactly on the
  drawn surface; the normal of a foot is the normal of its triangle. :func:`rugged` makes a seeded
  field of peak amplitude ±30 mm by default.

:meth:`Terrain.describe` writes the viewer's format (``metadata["terrain"]``):
``{"type": "flat"}``, ``{"type": "slope", "normal": [...]}`` or
``{"type": "heightfield", "x": [...], "y": [...], "heights": [[...]]}``.

Static friction feasibility: a foot standing still on ground tilted by θ needs μ ≥ tan θ (a 20°
slope needs μ ≥ 0.364); :attr:`Terrain.max_tilt_deg` and :meth:`Terrain.friction_feasible` state it.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Sequence

import numpy as np

from vffasa.errors import ScenarioError
from vffasa.paper import MU

__all__ = [
    "SLOPE_DIRECTIONS",
    "TERRAINS",
    "Flat",
    "HeightField",
    "Slope",
    "Terrain",
    "make_terrain",
    "rugged",
]

#: Terrain kinds accepted by :func:`make_terrain`.
TERRAINS: tuple[str, ...] = ("flat", "rugged", "slope")
#: Walking directions relative to a slope.
SLOPE_DIRECTIONS: tuple[str, ...] = ("up", "down", "across")

_UP = np.array([0.0, 0.0, 1.0])


def _check_mu(mu: float) -> float:
    mu = float(mu)
    if not (math.isfinite(mu) and mu > 0.0):
        raise ScenarioError(f"friction coefficient mu = {mu}; expected finite and > 0")
    return mu


class Terrain(ABC):
    """A ground surface z = height(x, y) with its normals and friction coefficient.

    Args:
        mu: Friction coefficient of the surface (true Coulomb cone).
    """

    kind: str = "terrain"

    def __init__(self, mu: float = MU) -> None:
        self.mu = _check_mu(mu)

    @abstractmethod
    def height(self, x: float, y: float) -> float:
        """Ground height [m] at the horizontal point (x, y) [m]."""

    @abstractmethod
    def normal(self, x: float, y: float) -> np.ndarray:
        """Unit upward contact normal (3,) in {w} at (x, y)."""

    @abstractmethod
    def describe(self) -> dict[str, object]:
        """The viewer's terrain format (JSON-serializable)."""

    @property
    @abstractmethod
    def max_tilt_deg(self) -> float:
        """Steepest tilt of the surface from horizontal [deg]."""

    def normals(self, points: np.ndarray) -> np.ndarray:
        """Normals (k, 3) at the horizontal positions of ``points`` (k, ≥2) [m]."""
        pts = np.asarray(points, dtype=float).reshape(-1, np.shape(points)[-1])
        return np.array([self.normal(float(p[0]), float(p[1])) for p in pts]).reshape(-1, 3)

    def on_surface(self, xy: Sequence[float]) -> np.ndarray:
        """The surface point (3,) [m] above or below the horizontal point ``xy``."""
        x, y = float(xy[0]), float(xy[1])
        return np.array([x, y, self.height(x, y)])

    def friction_feasible(self) -> bool:
        """Whether a foot can stand still on the steepest part: μ ≥ tan(max tilt)."""
        return self.mu >= math.tan(math.radians(self.max_tilt_deg))

    def info(self) -> dict[str, object]:
        """Kind, μ, steepest tilt [deg], the friction it needs and whether μ is enough."""
        tilt = self.max_tilt_deg
        return {
            "kind": self.kind,
            "mu": self.mu,
            "max_tilt_deg": tilt,
            "mu_required": math.tan(math.radians(tilt)),
            "friction_feasible": self.friction_feasible(),
        }


class Flat(Terrain):
    """Flat ground z = 0 with normal +z."""

    kind = "flat"

    def height(self, x: float, y: float) -> float:
        """Ground height [m]: 0."""
        return 0.0

    def normal(self, x: float, y: float) -> np.ndarray:
        """Normal: +z."""
        return _UP.copy()

    def describe(self) -> dict[str, object]:
        """``{"type": "flat"}``."""
        return {"type": "flat"}

    @property
    def max_tilt_deg(self) -> float:
        """0°."""
        return 0.0


class Slope(Terrain):
    """A plane through the origin tilted by ``angle_deg`` relative to the walking direction +x.

    Args:
        angle_deg: Tilt from horizontal [deg], in [0, 60].
        direction: ``"up"`` (the plane rises along +x), ``"down"`` (it falls along +x) or
            ``"across"`` (it rises toward +y, the robot's left, while the robot walks along +x).
        mu: Friction coefficient.

    Raises:
        ScenarioError: An angle outside [0°, 60°] or an unknown direction.
    """

    kind = "slope"

    def __init__(self, angle_deg: float = 20.0, direction: str = "up", mu: float = MU) -> None:
        super().__init__(mu)
        a = float(angle_deg)
        if not (math.isfinite(a) and 0.0 <= a <= 60.0):
            raise ScenarioError(f"slope angle {angle_deg}°; expected within [0, 60]°")
        if direction not in SLOPE_DIRECTIONS:
            raise ScenarioError(
                f"slope direction {direction!r}; expected one of {', '.join(SLOPE_DIRECTIONS)}"
            )
        self.angle_deg = a
        self.direction = direction
        t = math.tan(math.radians(a))
        # Height gradient (dz/dx, dz/dy) of the plane.
        self.gradient = {"up": (t, 0.0), "down": (-t, 0.0), "across": (0.0, t)}[direction]
        g = np.array([-self.gradient[0], -self.gradient[1], 1.0])
        self._normal = g / np.linalg.norm(g)

    def height(self, x: float, y: float) -> float:
        """Plane height [m] at (x, y)."""
        return self.gradient[0] * x + self.gradient[1] * y

    def normal(self, x: float, y: float) -> np.ndarray:
        """The plane's unit normal."""
        return self._normal.copy()

    def describe(self) -> dict[str, object]:
        """``{"type": "slope", "normal": [nx, ny, nz]}`` (the plane passes through the origin)."""
        return {"type": "slope", "normal": self._normal.tolist()}

    @property
    def max_tilt_deg(self) -> float:
        """The slope angle [deg]."""
        return self.angle_deg


class HeightField(Terrain):
    """Heights on a regular grid, piecewise linear on the viewer's triangles.

    Args:
        x: Grid x coordinates [m] (increasing, evenly spaced, ≥ 2).
        y: Grid y coordinates [m] (increasing, evenly spaced, ≥ 2).
        heights: Heights (len(x), len(y)) [m].
        mu: Friction coefficient.

    Outside the grid the height and normal of the nearest border point are used.

    Raises:
        ScenarioError: Bad grid or heights.
    """

    kind = "heightfield"

    def __init__(
        self,
        x: Sequence[float] | np.ndarray,
        y: Sequence[float] | np.ndarray,
        heights: np.ndarray,
        mu: float = MU,
    ) -> None:
        super().__init__(mu)
        self.x = np.asarray(x, dtype=float)
        self.y = np.asarray(y, dtype=float)
        self.heights = np.asarray(heights, dtype=float)
        if self.x.ndim != 1 or self.y.ndim != 1 or self.x.size < 2 or self.y.size < 2:
            raise ScenarioError("height field grid: x and y need at least 2 coordinates each")
        if self.heights.shape != (self.x.size, self.y.size):
            raise ScenarioError(
                f"height field heights {self.heights.shape}; expected ({self.x.size}, "
                f"{self.y.size})"
            )
        if not np.all(np.isfinite(self.heights)):
            raise ScenarioError("height field heights must be finite")
        dx, dy = np.diff(self.x), np.diff(self.y)
        if np.any(dx <= 0) or np.any(dy <= 0) or np.ptp(dx) > 1e-9 or np.ptp(dy) > 1e-9:
            raise ScenarioError("height field grid must be increasing and evenly spaced")
        self.dx, self.dy = float(dx[0]), float(dy[0])

    def _cell(self, x: float, y: float) -> tuple[int, int, float, float]:
        """Cell (i, j) and local coordinates (u, w) in [0, 1] of the clamped point."""
        u = (min(max(x, self.x[0]), self.x[-1]) - self.x[0]) / self.dx
        w = (min(max(y, self.y[0]), self.y[-1]) - self.y[0]) / self.dy
        i = min(int(u), self.x.size - 2)
        j = min(int(w), self.y.size - 2)
        return i, j, u - i, w - j

    def _plane(self, x: float, y: float) -> tuple[float, float, float]:
        """Height and gradient (dz/dx, dz/dy) of the triangle under (x, y)."""
        i, j, u, w = self._cell(x, y)
        h = self.heights
        za, zb, zc, zd = h[i, j], h[i + 1, j], h[i + 1, j + 1], h[i, j + 1]
        if u >= w:  # triangle (a, b, c)
            gu, gw = zb - za, zc - zb
        else:  # triangle (a, c, d)
            gu, gw = zc - zd, zd - za
        return float(za + u * gu + w * gw), float(gu / self.dx), float(gw / self.dy)

    def height(self, x: float, y: float) -> float:
        """Height [m] on the triangle under (x, y)."""
        return self._plane(x, y)[0]

    def normal(self, x: float, y: float) -> np.ndarray:
        """Unit normal of the triangle under (x, y)."""
        _, gx, gy = self._plane(x, y)
        n = np.array([-gx, -gy, 1.0])
        return n / np.linalg.norm(n)

    def describe(self) -> dict[str, object]:
        """``{"type": "heightfield", "x": [...], "y": [...], "heights": [[...]]}``."""
        return {
            "type": "heightfield",
            "x": self.x.tolist(),
            "y": self.y.tolist(),
            "heights": self.heights.tolist(),
        }

    @property
    def max_tilt_deg(self) -> float:
        """Steepest triangle's tilt [deg]."""
        h = self.heights
        best = 0.0
        for tri in (0, 1):
            if tri == 0:
                gu, gw = h[1:, :-1] - h[:-1, :-1], h[1:, 1:] - h[1:, :-1]
            else:
                gu, gw = h[1:, 1:] - h[:-1, 1:], h[:-1, 1:] - h[:-1, :-1]
            g = np.hypot(gu / self.dx, gw / self.dy)
            best = max(best, float(np.max(g)))
        return math.degrees(math.atan(best))


def rugged(
    seed: int = 0,
    amplitude: float = 0.030,
    spacing: float = 0.1,
    x_range: tuple[float, float] = (-1.0, 4.0),
    y_range: tuple[float, float] = (-1.0, 1.0),
    mu: float = MU,
) -> HeightField:
    """A seeded rugged height field with peak heights ±``amplitude``.

    Uniform random heights on the grid, smoothed once by a 3 × 3 box filter (so a foot does not
    stand on a spike), then scaled so that the largest |height| is ``amplitude``.

    Args:
        seed: Random seed (the same seed gives the same field).
        amplitude: Peak |height| [m] (default 30 mm).
        spacing: Grid spacing [m].
        x_range: Extent along x [m] (walking direction).
        y_range: Extent along y [m].
        mu: Friction coefficient.

    Raises:
        ScenarioError: A non-positive amplitude or spacing, or an empty range.
    """
    if not (math.isfinite(amplitude) and amplitude > 0 and math.isfinite(spacing) and spacing > 0):
        raise ScenarioError(f"rugged terrain: amplitude {amplitude} m and spacing {spacing} m > 0")
    if not (x_range[1] > x_range[0] and y_range[1] > y_range[0]):
        raise ScenarioError(f"rugged terrain: empty range x {x_range}, y {y_range}")
    x = np.arange(x_range[0], x_range[1] + 0.5 * spacing, spacing)
    y = np.arange(y_range[0], y_range[1] + 0.5 * spacing, spacing)
    rng = np.random.default_rng(seed)
    raw = rng.uniform(-1.0, 1.0, (x.size + 2, y.size + 2))
    smooth = sum(
        raw[1 + a : raw.shape[0] - 1 + a, 1 + b : raw.shape[1] - 1 + b]
        for a in (-1, 0, 1)
        for b in (-1, 0, 1)
    )
    smooth = np.asarray(smooth) / 9.0
    heights = amplitude * smooth / float(np.max(np.abs(smooth)))
    return HeightField(x, y, heights, mu)


def make_terrain(
    kind: str = "flat",
    mu: float = MU,
    slope_deg: float = 20.0,
    slope_direction: str = "up",
    seed: int = 0,
    amplitude: float = 0.030,
    x_range: tuple[float, float] = (-1.0, 4.0),
) -> Terrain:
    """A terrain by name.

    Args:
        kind: ``"flat"``, ``"rugged"`` or ``"slope"``.
        mu: Friction coefficient of its surface.
        slope_deg: Slope angle [deg] (``"slope"``).
        slope_direction: ``"up"``, ``"down"`` or ``"across"`` (``"slope"``).
        seed: Seed of the rugged field.
        amplitude: Peak height of the rugged field [m].
        x_range: Extent of the rugged field along x [m].

    Raises:
        ScenarioError: An unknown kind or bad parameters.
    """
    if kind == "flat":
        return Flat(mu)
    if kind == "rugged":
        return rugged(seed, amplitude, x_range=x_range, mu=mu)
    if kind == "slope":
        return Slope(slope_deg, slope_direction, mu)
    raise ScenarioError(f"terrain {kind!r}; expected one of {', '.join(TERRAINS)}")
