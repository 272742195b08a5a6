"""Polyhedral friction cones about any contact normal (the friction constraints of eq. 31).

The true Coulomb cone about a unit normal n is ``‖f_t‖ ≤ μ f_n`` with ``f_n = n·f`` and
``f_t = f − f_n n``. A QP needs linear rows, so the cone is replaced by a pyramid:

* ``"inscribed"`` (default): n facets whose edges (the pyramid's vertices on the circle of radius
  μ f_n) lie at the angles ``2πj/n`` from the first tangent axis — edges on the tangent axes. Every
  force the pyramid admits is inside the true cone, so what the QP calls feasible does not slip in a
  plant that applies the true cone. The largest tangential force it allows in every direction is
  ``μ cos(π/n) f_n`` (92.4 % of μ f_n for n = 8).
* ``"pyramid"``: the paper's 4-sided ``|f_t1| ≤ μ f_n, |f_t2| ≤ μ f_n`` (eq. 31). Its corners reach
  ``√2 μ f_n``: forces near them slip in the true cone.

The tangent basis (t1, t2) is the projection of the world x axis onto the contact plane (the world
y axis when the normal is near x), so for a level floor t1 = x, t2 = y.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vffasa.errors import AllocationError
from vffasa.option import Option, OptionError

__all__ = ["CONE_KINDS", "ConeKind", "FrictionCone", "check_normal", "tangent_basis"]


class ConeKind(Option):
    """Friction cone kind: how the Coulomb cone is made linear."""

    #: n facets whose edges touch the true cone: inside it everywhere (the default).
    INSCRIBED = "inscribed"
    #: The paper's 4-sided box |f_t1|, |f_t2| ≤ μ f_n (reaches √2 μ at its corners).
    PYRAMID = "pyramid"


#: The cone kinds' string values.
CONE_KINDS = tuple(ConeKind.values())


def check_normal(normal: np.ndarray) -> np.ndarray:
    """A contact normal as a unit 3-vector.

    Raises:
        AllocationError: Not a finite, non-zero 3-vector.
    """
    n = np.asarray(normal, dtype=float).reshape(-1)
    if n.shape != (3,) or not np.all(np.isfinite(n)):
        raise AllocationError(f"contact normal {normal!r}: expected a finite 3-vector")
    norm = math.sqrt(float(n @ n))
    if norm < 1e-9:
        raise AllocationError(f"contact normal {normal!r} has zero length")
    return n / norm


def tangent_basis(normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Orthonormal tangent axes (t1, t2) of the contact plane, with (t1, t2, n) right-handed.

    t1 is the world x axis projected onto the plane (world y when n is within ~45° of x).

    Args:
        normal: Contact normal (3,) in {w}; normalized here.

    Returns:
        t1, t2 (3,) each.
    """
    n = check_normal(normal)
    ref = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.7071 else np.array([0.0, 1.0, 0.0])
    t1 = ref - (ref @ n) * n
    t1 /= math.sqrt(float(t1 @ t1))
    t2 = np.cross(n, t1)
    return t1, t2


@dataclass(frozen=True)
class FrictionCone:
    """A polyhedral approximation of the Coulomb cone ``‖f_t‖ ≤ μ f_n``.

    Args:
        mu: Friction coefficient μ (> 0).
        kind: ``"inscribed"`` (n facets inside the true cone) or ``"pyramid"`` (the paper's
            4-sided box |f_t1|, |f_t2| ≤ μ f_n, which reaches √2 μ at its corners).
        n_facets: Number of facets of the inscribed pyramid (≥ 3; ignored for ``"pyramid"``).

    Raises:
        AllocationError: μ not finite and positive, fewer than 3 facets, or an unknown kind.
    """

    mu: float = 0.5
    kind: ConeKind = ConeKind.INSCRIBED
    n_facets: int = 8

    def __post_init__(self) -> None:
        if not (math.isfinite(self.mu) and self.mu > 0.0):
            raise AllocationError(f"friction coefficient mu = {self.mu}; expected finite and > 0")
        try:
            object.__setattr__(self, "kind", ConeKind.parse(self.kind))
        except OptionError as exc:
            raise AllocationError(str(exc)) from None
        if self.kind is ConeKind.INSCRIBED and int(self.n_facets) < 3:
            raise AllocationError(f"n_facets = {self.n_facets}; a pyramid needs at least 3")

    @property
    def n_rows(self) -> int:
        """Number of linear rows (facets)."""
        return 4 if self.kind is ConeKind.PYRAMID else int(self.n_facets)

    @property
    def effective_mu(self) -> float:
        """Largest μ' such that ‖f_t‖ ≤ μ' f_n lies inside the pyramid (its inscribed circle)."""
        if self.kind is ConeKind.PYRAMID:
            return self.mu
        return self.mu * math.cos(math.pi / self.n_facets)

    @property
    def max_mu(self) -> float:
        """Largest tangential-to-normal ratio the pyramid admits (at its edges)."""
        return self.mu * math.sqrt(2.0) if self.kind is ConeKind.PYRAMID else self.mu

    def _planar(self) -> tuple[np.ndarray, float]:
        """Facet directions (rows, 2) in the tangent plane and the offset per unit f_n."""
        if self.kind is ConeKind.PYRAMID:
            d = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])
            return d, self.mu
        n = int(self.n_facets)
        phi = (np.arange(n) + 0.5) * (2.0 * math.pi / n)  # facet normals between the edges
        return np.column_stack([np.cos(phi), np.sin(phi)]), self.mu * math.cos(math.pi / n)

    def rows(self, normal: np.ndarray | None = None) -> np.ndarray:
        """Rows A (n_rows, 3) of the cone about ``normal``: the force f is inside iff A f ≤ 0.

        Each row is ``d1 t1 + d2 t2 − c n`` for a facet direction (d1, d2) in the tangent plane;
        c is μ cos(π/n) for the inscribed pyramid and μ for the paper's pyramid.

        Args:
            normal: Contact normal (3,) in {w} (default +z).
        """
        n = np.array([0.0, 0.0, 1.0]) if normal is None else check_normal(normal)
        t1, t2 = tangent_basis(n)
        d, c = self._planar()
        return np.outer(d[:, 0], t1) + np.outer(d[:, 1], t2) - c * n

    def edges(self, normal: np.ndarray | None = None) -> np.ndarray:
        """Unit edge rays (n_rows, 3) of the pyramid about ``normal`` (its generators)."""
        n = np.array([0.0, 0.0, 1.0]) if normal is None else check_normal(normal)
        t1, t2 = tangent_basis(n)
        if self.kind is ConeKind.PYRAMID:
            a = np.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]]) * self.mu
        else:
            th = np.arange(int(self.n_facets)) * (2.0 * math.pi / self.n_facets)
            a = self.mu * np.column_stack([np.cos(th), np.sin(th)])
        e = n + np.outer(a[:, 0], t1) + np.outer(a[:, 1], t2)
        return e / np.linalg.norm(e, axis=1, keepdims=True)

    def axis(self, normal: np.ndarray | None = None) -> np.ndarray:
        """The pyramid's axis: the normalized mean of its edge rays (equals the normal)."""
        m = self.edges(normal).mean(axis=0)
        return m / np.linalg.norm(m)

    def contains(
        self, force: np.ndarray, normal: np.ndarray | None = None, tol: float = 0.0
    ) -> bool:
        """Whether ``force`` [N] satisfies every facet, ``A f ≤ tol``."""
        return bool(np.all(self.rows(normal) @ np.asarray(force, dtype=float) <= tol))

    def project(self, force: np.ndarray, normal: np.ndarray | None = None) -> np.ndarray:
        """Scale the tangential part of ``force`` into the pyramid's inscribed circle.

        A pushing normal component is kept; a pulling one is set to zero (and the tangential
        part with it). Used by the fallback path, not by the QP.
        """
        n = np.array([0.0, 0.0, 1.0]) if normal is None else check_normal(normal)
        f = np.asarray(force, dtype=float)
        fn = max(float(f @ n), 0.0)
        ft = f - float(f @ n) * n
        norm_t = math.sqrt(float(ft @ ft))
        limit = self.effective_mu * fn
        if norm_t > limit:
            ft = ft * (limit / norm_t) if norm_t > 0.0 else ft
        return fn * n + ft
