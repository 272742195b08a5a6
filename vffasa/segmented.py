"""A salamander-like robot with any number of lateral torso joints, scaled from the crocodile.

:func:`segmented` writes a URDF (with yourdfpy) of a chain of ``n_torso + 1`` box links joined by
``n_torso`` revolute joints about the vertical axis (lateral bending), with four feet — or six —
on massless legs, and loads it as a :class:`vffasa.robot.Robot`. It is the model behind the
scaling benchmark (``vffasa bench``: step time against the number of torso joints) and a second
robot to run every controller on.

Parameters are scaled from the paper's crocodile (Table II and its standing pose):

* total mass 20.6 kg (the crocodile's reduced model, legs lumped), split evenly over the links;
* body length 0.62 m (the three links' 183.5 + 240 + 196.5 mm), split evenly over the links;
* feet at ±0.22 m lateral, 0.2 m below the body (the standing height); the front pair at
  x = +0.41 L and the rear pair at x = −0.43 L (the crocodile's 256 and −266 mm over 620 mm), on
  the link that contains that point; the optional middle pair at x = 0;
* each link a solid box of its length, 0.25 m wide and 0.08 m high (inertia m/12 (b² + c²) per
  axis, so every inertia is physically valid: positive, and each principal moment at most the sum
  of the other two);
* joint damping 0.007 N m s/rad, effort limit 100 N m, range ±0.6 rad (the crocodile's values).

The root (floating base) is the middle link, so the front and rear halves of the chain hang off it
as in the crocodile.
"""

from __future__ import annotations

import hashlib
import math
import os
import tempfile
import warnings
from pathlib import Path

import numpy as np

from vffasa.errors import ConfigurationError, PhysicalInertiaWarning
from vffasa.robot import Robot

__all__ = ["segmented", "segmented_urdf"]

#: The crocodile's numbers the model is scaled from.
CROCODILE_MASS = 20.6
CROCODILE_LENGTH = 0.62
CROCODILE_HALF_WIDTH = 0.22
CROCODILE_HEIGHT = 0.2
_FRONT_FRACTION = 0.256 / CROCODILE_LENGTH
_REAR_FRACTION = 0.266 / CROCODILE_LENGTH
_WIDTH, _THICKNESS = 0.25, 0.08
_DAMPING, _EFFORT, _RANGE, _VELOCITY = 0.007, 100.0, 0.6, 10.0


def _pose(x: float, y: float = 0.0, z: float = 0.0) -> np.ndarray:
    t = np.eye(4)
    t[:3, 3] = (x, y, z)
    return t


def _box_inertia(mass: float, a: float, b: float, c: float) -> np.ndarray:
    """Inertia [kg m²] of a solid box of sides a (x), b (y), c (z) about its centre."""
    return np.diag([b * b + c * c, a * a + c * c, a * a + b * b]) * (mass / 12.0)


def segmented_urdf(
    n_torso: int,
    six_feet: bool = False,
    mass: float = CROCODILE_MASS,
    length: float = CROCODILE_LENGTH,
    half_width: float = CROCODILE_HALF_WIDTH,
    height: float = CROCODILE_HEIGHT,
    directory: str | Path | None = None,
) -> Path:
    """Write the URDF of a segmented robot and return its path (cached by parameters).

    Args:
        n_torso: Number of lateral torso joints (≥ 1); the chain has ``n_torso + 1`` links.
        six_feet: Add a middle pair of feet (x = 0) to the four.
        mass: Total mass [kg].
        length: Body length [m].
        half_width: Lateral distance of the feet from the body axis [m].
        height: Depth of the feet below the body (standing height) [m].
        directory: Where to write (default: a ``vffasa-segmented`` folder in the temp directory).

    Returns:
        Path of the URDF file.

    Raises:
        ConfigurationError: A non-integer or non-positive ``n_torso``, or a non-positive size.
    """
    import yourdfpy  # trimesh and networkx: about 1 s to import; only when a URDF is built

    if int(n_torso) != n_torso or n_torso < 1:
        raise ConfigurationError(f"n_torso = {n_torso}; expected an integer >= 1")
    for label, val in (("mass", mass), ("length", length), ("half_width", half_width)):
        if not (math.isfinite(val) and val > 0.0):
            raise ConfigurationError(f"{label} = {val}; expected finite and > 0")
    if not (math.isfinite(height) and height > 0.01):
        raise ConfigurationError(f"height = {height} m; expected finite and > 0.01 m")
    n = int(n_torso)
    n_links = n + 1
    seg = length / n_links
    m_link = mass / n_links
    root = n // 2
    # Link i (0 = front) spans x in [L/2 - (i + 1) seg, L/2 - i seg]; its centre:
    centre = [length / 2 - (i + 0.5) * seg for i in range(n_links)]

    def frame_x(i: int) -> float:
        """Position along the body of link i's frame: the root's centre, else its joint."""
        if i == root:
            return centre[i]
        return length / 2 - (i + 1) * seg if i < root else length / 2 - i * seg

    def link_of(x: float) -> int:
        return min(max(int((length / 2 - x) // seg), 0), n)

    links, joints = [], []
    inertia = _box_inertia(m_link, seg, _WIDTH, _THICKNESS)
    for i in range(n_links):
        links.append(
            yourdfpy.Link(
                name="base" if i == root else f"seg_{i}",
                inertial=yourdfpy.Inertial(
                    origin=_pose(centre[i] - frame_x(i)), mass=m_link, inertia=inertia
                ),
                visuals=[
                    yourdfpy.Visual(
                        origin=_pose(centre[i] - frame_x(i)),
                        geometry=yourdfpy.Geometry(
                            box=yourdfpy.Box(np.array([seg, _WIDTH, _THICKNESS]))
                        ),
                    )
                ],
            )
        )
    names = [links[i].name for i in range(n_links)]
    for i in range(n_links):
        if i == root:
            continue
        parent = i + 1 if i < root else i - 1
        joints.append(
            yourdfpy.Joint(
                name=f"q_{min(i, parent)}",  # joint j sits between links j and j + 1
                type="revolute",
                parent=names[parent],
                child=names[i],
                origin=_pose(frame_x(i) - frame_x(parent)),
                axis=np.array([0.0, 0.0, 1.0]),
                dynamics=yourdfpy.Dynamics(damping=_DAMPING, friction=0.0),
                limit=yourdfpy.Limit(
                    effort=_EFFORT, velocity=_VELOCITY, lower=-_RANGE, upper=_RANGE
                ),
            )
        )
    feet = [
        ("rf", _FRONT_FRACTION * length, -half_width),
        ("lf", _FRONT_FRACTION * length, half_width),
        ("rh", -_REAR_FRACTION * length, -half_width),
        ("lh", -_REAR_FRACTION * length, half_width),
    ]
    if six_feet:
        feet += [("rm", 0.0, -half_width), ("lm", 0.0, half_width)]
    for foot, x, y in feet:
        i = link_of(x)
        links.append(yourdfpy.Link(name=f"{foot}_foot"))
        joints.append(
            yourdfpy.Joint(
                name=f"{foot}_foot_joint",
                type="fixed",
                parent=names[i],
                child=f"{foot}_foot",
                origin=_pose(x - frame_x(i), y, -height),
            )
        )
    name = f"segmented_{n}" + ("_six" if six_feet else "")
    robot = yourdfpy.Robot(name=name, links=links, joints=joints)
    urdf = yourdfpy.URDF(robot=robot, build_scene_graph=False, load_meshes=False)

    key = hashlib.sha1(repr((n, six_feet, mass, length, half_width, height)).encode()).hexdigest()
    folder = Path(directory) if directory is not None else Path(tempfile.gettempdir())
    folder = folder / "vffasa-segmented" if directory is None else folder
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}_{key[:10]}.urdf"
    if not path.is_file():
        fd, tmp = tempfile.mkstemp(dir=folder, suffix=".urdf")
        os.close(fd)
        urdf.write_xml_file(tmp)
        os.replace(tmp, path)  # atomic: concurrent builders never see a partial file
    return path


def segmented(
    n_torso: int,
    six_feet: bool = False,
    mass: float = CROCODILE_MASS,
    length: float = CROCODILE_LENGTH,
    half_width: float = CROCODILE_HALF_WIDTH,
    height: float = CROCODILE_HEIGHT,
    directory: str | Path | None = None,
) -> Robot:
    """A salamander-like robot: n_torso + 1 links, n_torso lateral torso joints, 4 or 6 feet.

    Args:
        n_torso: Number of lateral torso joints (≥ 1).
        six_feet: Six feet (a middle pair at x = 0) instead of four.
        mass: Total mass [kg] (default the crocodile's 20.6 kg).
        length: Body length [m] (default 0.62 m).
        half_width: Lateral foot offset [m] (default 0.22 m).
        height: Standing height [m] (default 0.2 m).
        directory: Where the URDF is written (default: the temp directory).

    Returns:
        The reduced model: torso joints ``q_0 … q_{n-1}`` (front to rear), feet ``rf lf rh lh``
        (and ``rm lm``).

    Raises:
        ConfigurationError: Bad sizes (see :func:`segmented_urdf`).
    """
    path = segmented_urdf(n_torso, six_feet, mass, length, half_width, height, directory)
    feet = ["rf", "lf", "rh", "lh"] + (["rm", "lm"] if six_feet else [])
    with warnings.catch_warnings():
        warnings.simplefilter("error", PhysicalInertiaWarning)  # our boxes are always valid
        return Robot.from_urdf(
            path,
            torso_joints=[f"q_{j}" for j in range(int(n_torso))],
            feet={f: f"{f}_foot" for f in feet},
            name=f"segmented-{int(n_torso)}" + ("-six" if six_feet else ""),
        )
