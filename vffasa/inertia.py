"""Physical validity of rigid-body inertias.

A rigid body's inertia tensor about its centre of mass is symmetric positive definite and its
principal moments obey the triangle inequality (each no larger than the sum of the other two).
Published parameter tables can fail this — the paper's front link does — and engines such as
MuJoCo refuse such a model, so vffasa checks every link it loads and warns, naming the link.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vffasa.urdf_reader import link_inertials

__all__ = ["check_inertia", "check_urdf_inertias"]


def check_inertia(name: str, mass: float, inertia: np.ndarray, rtol: float = 1e-9) -> list[str]:
    """Physical-validity problems of one body.

    Args:
        name: Link name, used in the messages.
        mass: Mass [kg].
        inertia: Inertia tensor about the CoM (3, 3) [kg m^2].
        rtol: Relative tolerance of the triangle inequality.

    Returns:
        One message per problem found (empty when the body is physically valid).
    """
    problems: list[str] = []
    if not np.isfinite(mass) or mass < 0.0:
        problems.append(f"link {name!r}: mass {mass} kg is not a finite non-negative number")
        return problems
    inertia = np.asarray(inertia, dtype=float)
    if mass == 0.0 and not np.any(inertia):
        return problems
    if not np.all(np.isfinite(inertia)):
        return [f"link {name!r}: inertia has non-finite entries"]
    if not np.allclose(inertia, inertia.T, atol=1e-12):
        problems.append(f"link {name!r}: inertia is not symmetric")
    moments = np.linalg.eigvalsh(0.5 * (inertia + inertia.T))
    if moments[0] <= 0.0:
        problems.append(
            f"link {name!r}: inertia is not positive definite "
            f"(principal moments {np.round(moments, 6).tolist()} kg m^2)"
        )
        return problems
    a, b, c = moments  # ascending
    if c > (a + b) * (1.0 + rtol):
        problems.append(
            f"link {name!r}: principal moments {np.round(moments, 6).tolist()} kg m^2 violate the "
            f"triangle inequality ({c:.6g} > {a:.6g} + {b:.6g}); no rigid body has this inertia"
        )
    return problems


def check_urdf_inertias(path: str | Path) -> list[str]:
    """Physical-validity problems of every link inertia in a URDF file.

    Raises:
        URDFError: The file is missing, cannot be read or is not a URDF
            (:func:`vffasa.urdf_reader.read_urdf`).
    """
    return [
        p for i in link_inertials(path).values() for p in check_inertia(i.name, i.mass, i.inertia)
    ]
