"""A URDF's physical sense, checked before Pinocchio builds a model from it.

urdfdom reads a NaN or infinite mass as "not a float", prints a message and loads the link
*massless*; it takes a negative mass, a negative-definite inertia or a zero joint axis without a
word, and the robot then runs kilograms light or with a CoM kilometres away. :func:`check_urdf`
refuses such a file with the link or joint named:

* duplicate link or joint names;
* a mass that is not a finite number ≥ 0;
* an inertia entry that is not a finite number, or an inertia tensor with a negative principal
  moment (no body has one) on a link with mass;
* a revolute, continuous or prismatic joint whose axis is not a finite non-zero vector, or whose
  lower limit exceeds its upper limit.

The triangle-inequality case (principal moments a ≤ b ≤ c with c > a + b, which the paper's own
Table II has) stays a warning: :func:`vffasa.inertia.check_urdf_inertias`.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections import Counter
from pathlib import Path

import numpy as np

from vffasa.errors import URDFError
from vffasa.urdf_reader import read_xml

__all__ = ["check_urdf"]

_MOVING = ("revolute", "continuous", "prismatic")


def _number(text: str | None, what: str, path: Path) -> float:
    try:
        value = float(text) if text is not None else 0.0
    except ValueError:
        raise URDFError(f"{path}: {what} is {text!r}, not a number") from None
    if not math.isfinite(value):
        raise URDFError(f"{path}: {what} is {text}; expected a finite number")
    return value


def check_urdf(path: str | Path) -> None:
    """Refuse a URDF whose inertial parameters or joints make no physical sense.

    Raises:
        URDFError: The file is not XML, or the first problem found (the link or joint named).
    """
    path = Path(path)
    root = read_xml(path)
    for kind in ("link", "joint"):
        names = Counter(el.get("name", "") for el in root.findall(kind))
        repeated = sorted(n for n, k in names.items() if k > 1)
        if repeated:
            raise URDFError(f"{path}: {kind} names {repeated} are used more than once")
    for link in root.findall("link"):
        _check_inertial(path, link)
    for joint in root.findall("joint"):
        _check_joint(path, joint)


def _check_inertial(path: Path, link: ET.Element) -> None:
    inertial = link.find("inertial")
    if inertial is None:
        return
    name = link.get("name", "?")
    mass_el = inertial.find("mass")
    mass = _number(
        None if mass_el is None else mass_el.get("value"), f"link {name!r}: mass [kg]", path
    )
    if mass < 0.0:
        raise URDFError(f"{path}: link {name!r} has mass {mass:g} kg; expected a mass >= 0")
    el = inertial.find("inertia")
    attrib = el.attrib if el is not None else {}
    c = {
        k: _number(attrib.get(k, "0"), f"link {name!r}: inertia {k} [kg m^2]", path)
        for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
    }
    tensor = np.array(
        [
            [c["ixx"], c["ixy"], c["ixz"]],
            [c["ixy"], c["iyy"], c["iyz"]],
            [c["ixz"], c["iyz"], c["izz"]],
        ]
    )
    scale = float(np.max(np.abs(tensor)))
    if mass > 0.0 and scale > 0.0:
        moments = np.linalg.eigvalsh(tensor / scale) * scale  # scaled: no overflow
        if moments[0] < -1e-12 * max(1.0, float(np.abs(moments).max())):
            raise URDFError(
                f"{path}: link {name!r} has an inertia with a negative principal moment "
                f"({np.round(moments, 6).tolist()} kg m^2); expected a positive definite tensor"
            )


def _check_joint(path: Path, joint: ET.Element) -> None:
    kind = joint.get("type", "")
    name = joint.get("name", "?")
    parent, child = joint.find("parent"), joint.find("child")
    if parent is not None and child is not None and parent.get("link") == child.get("link"):
        raise URDFError(f"{path}: joint {name!r} connects link {parent.get('link')!r} to itself")
    if kind not in _MOVING:
        return
    axis_el = joint.find("axis")
    text = "1 0 0" if axis_el is None else axis_el.get("xyz", "1 0 0")
    parts = text.split()
    if len(parts) != 3:
        raise URDFError(f"{path}: joint {name!r} has axis {text!r}; expected 3 numbers")
    axis = np.array([_number(p, f"joint {name!r}: axis component", path) for p in parts])
    if float(np.max(np.abs(axis))) < 1e-9:  # no norm: huge components would overflow
        raise URDFError(f"{path}: joint {name!r} has a zero axis {text!r}; expected a direction")
    limit = joint.find("limit")
    if limit is not None and kind != "continuous":
        lo = _number(limit.get("lower", "0"), f"joint {name!r}: lower limit", path)
        hi = _number(limit.get("upper", "0"), f"joint {name!r}: upper limit", path)
        if lo > hi:
            raise URDFError(f"{path}: joint {name!r} has lower limit {lo:g} > upper limit {hi:g}")
