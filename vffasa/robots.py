"""Built-in robots: the paper's crocodile and the quadrupeds shipped by example-robot-data.

``load("crocodile")`` is the paper's simplified three-link model (``crocodile_torso.urdf``,
Table II); ``load("crocodile-full")`` the whole 21-DoF robot (``crocodile.urdf``) with head, tail
and legs locked and lumped; ``solo12``, ``go2`` and ``anymal`` come from example-robot-data at their
SRDF "standing" configuration, with a 6-DoF base and no torso joint. ``segmented(n_torso)``
builds a salamander-like chain with any number of torso joints (:mod:`vffasa.segmented`).
"""

from __future__ import annotations

import importlib.metadata
import importlib.util
from dataclasses import dataclass
from pathlib import Path

from vffasa.errors import UnknownNameError, URDFError
from vffasa.robot import Robot
from vffasa.segmented import segmented

__all__ = [
    "BUILTIN_ROBOTS",
    "RobotSpec",
    "example_robot_data_dir",
    "load",
    "segmented",
    "urdf_dir",
]


@dataclass(frozen=True)
class RobotSpec:
    """How to load one built-in robot.

    Attributes:
        urdf: URDF path, relative to its collection's directory.
        torso_joints: Torso joints to keep.
        feet: Foot name → URDF frame.
        srdf: SRDF with a "standing" group state (example-robot-data robots), or None.
        hips: Foot name → frame where the leg attaches, or None.
        source: "vffasa" or "example-robot-data".
    """

    urdf: str
    torso_joints: tuple[str, ...]
    feet: dict[str, str]
    srdf: str | None = None
    hips: dict[str, str] | None = None
    source: str = "vffasa"


_CROC_FEET = {"rf": "rf_foot", "lf": "lf_foot", "rh": "rh_foot", "lh": "lh_foot"}

#: The robots :func:`load` knows.
BUILTIN_ROBOTS: dict[str, RobotSpec] = {
    "crocodile": RobotSpec("crocodile_torso.urdf", ("q_f1", "q_h1"), _CROC_FEET),
    "crocodile-full": RobotSpec(
        "crocodile.urdf",
        ("q_f1", "q_h1"),
        _CROC_FEET,
        hips={"rf": "rf_hip", "lf": "lf_hip", "rh": "rh_hip", "lh": "lh_hip"},
    ),
    "solo12": RobotSpec(
        "solo_description/robots/solo12.urdf",
        (),
        {"rf": "FR_FOOT", "lf": "FL_FOOT", "rh": "HR_FOOT", "lh": "HL_FOOT"},
        srdf="solo_description/srdf/solo.srdf",
        source="example-robot-data",
    ),
    "go2": RobotSpec(
        "go2_description/urdf/go2.urdf",
        (),
        {"rf": "FR_foot", "lf": "FL_foot", "rh": "RR_foot", "lh": "RL_foot"},
        srdf="go2_description/srdf/go2.srdf",
        source="example-robot-data",
    ),
    "anymal": RobotSpec(
        "anymal_b_simple_description/robots/anymal.urdf",
        (),
        {"rf": "RF_FOOT", "lf": "LF_FOOT", "rh": "RH_FOOT", "lh": "LH_FOOT"},
        srdf="anymal_b_simple_description/srdf/anymal.srdf",
        source="example-robot-data",
    ),
}


def urdf_dir() -> Path:
    """Directory of vffasa's own URDFs (installed with the package, or the source tree's urdf/)."""
    here = Path(__file__).resolve().parent
    for candidate in (here / "_urdf", here.parent / "urdf"):
        if (candidate / "crocodile_torso.urdf").is_file():
            return candidate
    raise URDFError(f"vffasa's URDF directory is missing (looked in {here / '_urdf'})")


def example_robot_data_dir() -> Path:
    """The ``robots`` directory of the installed example-robot-data package.

    Raises:
        URDFError: example-robot-data is not installed.
    """
    if importlib.util.find_spec("example_robot_data") is not None:  # versions with a Python API
        import example_robot_data

        return Path(example_robot_data.getModelPath("solo_description/robots/solo12.urdf")) / (
            "example-robot-data/robots"
        )
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        raise URDFError(
            "example-robot-data is not installed: pip install example-robot-data"
        ) from None
    path = Path(str(dist.locate_file("cmeel.prefix/share/example-robot-data/robots")))
    if not path.is_dir():
        raise URDFError(f"example-robot-data's robots directory not found at {path}")
    return path


def load(name: str) -> Robot:
    """Load a built-in robot by name.

    Args:
        name: One of :data:`BUILTIN_ROBOTS` ("crocodile", "crocodile-full", "solo12", "go2",
            "anymal").

    Raises:
        UnknownNameError: An unknown robot name.
    """
    if name not in BUILTIN_ROBOTS:
        raise UnknownNameError("robot", name, BUILTIN_ROBOTS)
    spec = BUILTIN_ROBOTS[name]
    base = urdf_dir() if spec.source == "vffasa" else example_robot_data_dir()
    path = base / spec.urdf
    reference = None
    if spec.srdf is not None:
        from vffasa.srdf import reference_configuration

        reference = reference_configuration(path, base / spec.srdf, "standing")
    return Robot.from_urdf(
        path,
        torso_joints=spec.torso_joints,
        feet=spec.feet,
        reference_q=reference,
        name=name,
        hips=spec.hips,
    )
