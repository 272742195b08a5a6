"""The one URDF reader of vffasa's own code (on yourdfpy), for what Pinocchio's model loses.

Pinocchio builds the dynamics from the URDF (``pin.buildModelFromUrdf``), but merges the links
attached by fixed joints, so a link's own inertial — its mass, centre of mass and inertia tensor —
is no longer in the model. :func:`link_inertials` reads them with yourdfpy, once per file version
(cached on path, size and modification time), for the inertia check
(:mod:`vffasa.inertia`) and :meth:`vffasa.Robot.link_com`.

:func:`read_xml` parses the file strictly (it exists, is well-formed XML, has a ``<robot>`` root);
:mod:`vffasa.urdf_checks` reads the text as written from it. :func:`read_urdf` runs that check
(yourdfpy itself falls back to a recovering parser and returns an empty robot on broken XML),
then parses the file with yourdfpy without loading meshes (yourdfpy is imported then: about 1 s).
Every failure is a :class:`~vffasa.errors.URDFError` that names the file.
"""

from __future__ import annotations

import functools
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from vffasa.errors import URDFError

if TYPE_CHECKING:
    import yourdfpy

__all__ = ["LinkInertial", "link_inertials", "read_urdf", "read_xml"]


@dataclass(frozen=True, slots=True)
class LinkInertial:
    """One link's ``<inertial>`` as the URDF states it (arrays read-only).

    Attributes:
        name: Link name.
        mass: Mass [kg] (0 when the URDF gives none).
        com: Centre of mass in the link frame (3,) [m]: the inertial origin's translation.
        rotation: Orientation of the inertial frame in the link frame (3, 3).
        inertia: Inertia tensor about the centre of mass in the inertial frame (3, 3) [kg m²]
            (zeros when the URDF gives none).
    """

    name: str
    mass: float
    com: np.ndarray
    rotation: np.ndarray
    inertia: np.ndarray


def _existing(path: str | Path) -> Path:
    path = Path(path)
    if not path.is_file():
        raise URDFError(f"URDF file not found: {path}")
    return path


def read_xml(path: str | Path) -> ET.Element:
    """The URDF's XML root, parsed strictly (for checks that need the text as written).

    Raises:
        URDFError: A missing or unreadable file, XML that is not well-formed, or a root element
            other than ``<robot>``.
    """
    path = _existing(path)
    try:
        root = ET.parse(str(path)).getroot()
    except (OSError, ET.ParseError) as exc:
        raise URDFError(f"cannot read URDF {path}: {exc}") from exc
    if root.tag != "robot":
        raise URDFError(f"{path} is not a URDF: root element is <{root.tag}>, expected <robot>")
    return root


def read_urdf(path: str | Path) -> yourdfpy.URDF:
    """Parse a URDF with yourdfpy (no meshes, no scene graph).

    Raises:
        URDFError: A missing or unreadable file, XML that is not well-formed, a root element other
            than ``<robot>``, or content yourdfpy cannot parse (a malformed number, a missing
            name).
    """
    # yourdfpy brings trimesh and networkx: about 1 s to import (measured on the 2-core CI
    # machine), so it is loaded on the first URDF read, not by ``import vffasa``.
    import yourdfpy

    path = Path(path)
    read_xml(path)
    try:
        return yourdfpy.URDF.load(
            str(path), build_scene_graph=False, load_meshes=False, load_collision_meshes=False
        )
    except (ValueError, KeyError, TypeError, AttributeError, IndexError) as exc:
        raise URDFError(f"cannot parse URDF {path}: {type(exc).__name__}: {exc}") from exc


def link_inertials(path: str | Path) -> dict[str, LinkInertial]:
    """The ``<inertial>`` of every link that has one, by link name, in file order.

    Raises:
        URDFError: As :func:`read_urdf`, or an inertial with a non-finite or malformed entry.
    """
    path = _existing(path)
    stat = path.stat()
    return dict(_link_inertials(str(path.resolve()), stat.st_size, stat.st_mtime_ns))


@functools.lru_cache(maxsize=32)
def _link_inertials(path: str, size: int, mtime_ns: int) -> tuple[tuple[str, LinkInertial], ...]:
    urdf = read_urdf(path)
    out: list[tuple[str, LinkInertial]] = []
    for link in urdf.robot.links:
        inertial = link.inertial
        if inertial is None:
            continue
        origin = np.eye(4) if inertial.origin is None else np.asarray(inertial.origin, float)
        mass = 0.0 if inertial.mass is None else float(inertial.mass)
        tensor = (
            np.zeros((3, 3)) if inertial.inertia is None else np.asarray(inertial.inertia, float)
        )
        if origin.shape != (4, 4) or tensor.shape != (3, 3):
            raise URDFError(f"{path}: link {link.name!r} has a malformed <inertial>")
        com, rotation = origin[:3, 3].copy(), origin[:3, :3].copy()
        for array in (com, rotation, tensor):
            array.setflags(write=False)
        out.append((link.name, LinkInertial(link.name, mass, com, rotation, tensor)))
    return tuple(out)
