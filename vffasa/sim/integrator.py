"""The plant's time integrators."""

from __future__ import annotations

from vffasa.option import Option

__all__ = ["Integrator"]


class Integrator(Option):
    """Integrator: how the rigid plant advances one step."""

    #: Semi-implicit (symplectic) Euler: ``v ← v + a dt``, ``q ← q ⊕ v dt`` (the default).
    SEMI_IMPLICIT = "semi-implicit"
    #: Classical fourth-order Runge–Kutta (for accuracy studies).
    RK4 = "rk4"
