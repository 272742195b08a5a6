"""Physical validity of rigid-body inertias.

A rigid body's inertia tensor about its centre of mass is symmetric positive definite and its
principal moments obey the triangle inequality (each no larger than the sum of the other two).
Published parameter tables can fail this — the paper's front link does — and engines such as
MuJoCo refuse such a model, so vffasa checks every link it loads and warns, naming the link.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from vffasa.errors import URDFError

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
        URDFError: The file cannot be read or is not XML.
    """
    try:
        root = ET.parse(str(path)).getroot()
    except (OSError, ET.ParseError) as exc:
        raise URDFError(f"cannot read URDF {path}: {exc}") from exc
    if root.tag != "robot":
        raise URDFError(f"{path} is not a URDF: root element is <{root.tag}>, expected <robot>")
    problems: list[str] = []
    for link in root.iter("link"):
        inertial = link.find("inertial")
        if inertial is None:
            continue
        name = link.get("name", "?")
        try:
            mass_el = inertial.find("mass")
            mass = float(mass_el.get("value", "0")) if mass_el is not None else 0.0
            el = inertial.find("inertia")
            attrib = el.attrib if el is not None else {}
            c = {k: float(attrib.get(k, "0")) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
            tensor = np.array(
                [
                    [c["ixx"], c["ixy"], c["ixz"]],
                    [c["ixy"], c["iyy"], c["iyz"]],
                    [c["ixz"], c["iyz"], c["izz"]],
                ]
            )
        except ValueError as exc:
            raise URDFError(f"{path}: link {name!r} has a malformed <inertial>: {exc}") from exc
        problems.extend(check_inertia(name, mass, tensor))
    return problems
