"""Built-in robots: the paper's crocodile and the quadrupeds shipped by example-robot-data.

``load("crocodile")`` is the paper's simplified three-link model (``crocodile_torso.urdf``,
Table II, with the front link's I_zz read as 128.845e-3 kg m² — the printed 1288.45e-3 is a ×10
misprint that no rigid body can have, see ``urdf/README.md``); ``load("crocodile-published")`` is
the same model with every number as printed (``crocodile_torso_published.urdf``; it warns),
so results can be shown under both readings; ``load("crocodile-full")`` the whole 21-DoF robot
(``crocodile.urdf``, the adopted reading) with head, tail and legs locked and lumped;
``solo12``, ``go2`` and ``anymal`` come from example-robot-data at their
SRDF "standing" configuration, with a 6-DoF base and no torso joint. ``segmented(n_torso)``
builds a salamander-like chain with any number of torso joints (:mod:`vffasa.segmented`).
"""

from __future__ import annotations

import importlib
import importlib.metadata
import importlib.util
from dataclasses import dataclass
from pathlib import Path

from vffasa.errors import UnknownNameError, URDFError
from vffasa.robot import Robot
from vffasa.segmented import segmented
from vffasa.srdf import reference_configuration

__all__ = [
    "BUILTIN_ROBOTS",
    "TABLE2_READINGS",
    "RobotSpec",
    "example_robot_data_dir",
    "load",
    "note",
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
        note: What the model is, when that needs saying (``vffasa info`` prints it once).
    """

    urdf: str
    torso_joints: tuple[str, ...]
    feet: dict[str, str]
    srdf: str | None = None
    hips: dict[str, str] | None = None
    source: str = "vffasa"
    note: str | None = None


_CROC_FEET = {"rf": "rf_foot", "lf": "lf_foot", "rh": "rh_foot", "lh": "lh_foot"}

#: The robots :func:`load` knows.
BUILTIN_ROBOTS: dict[str, RobotSpec] = {
    "crocodile": RobotSpec(
        "crocodile_torso.urdf",
        ("q_f1", "q_h1"),
        _CROC_FEET,
        note="Table II with b_f1's I_zz read as 128.845e-3 kg m^2 (the printed 1288.45e-3 is a "
        "x10 misprint; urdf/README.md); 'crocodile-published' keeps the printed value",
    ),
    "crocodile-published": RobotSpec(
        "crocodile_torso_published.urdf",
        ("q_f1", "q_h1"),
        _CROC_FEET,
        note="Table II exactly as printed, b_f1's I_zz = 1288.45e-3 kg m^2 included (no rigid "
        "body has it); 'crocodile' is the same model with the x10-misprint reading 128.845e-3, "
        "the one vffasa adopts (urdf/README.md)",
    ),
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


#: The two readings of Table II's front-link I_zz: reading name → built-in robot.
TABLE2_READINGS: dict[str, str] = {"corrected": "crocodile", "published": "crocodile-published"}


def note(robot_or_path: Robot | str | Path) -> str | None:
    """What a built-in model is, when that needs saying (the Table II readings), else None.

    Args:
        robot_or_path: A loaded robot, or a URDF path; matched by file against vffasa's own URDFs,
            so a path to ``crocodile_torso_published.urdf`` gets its note too.
    """
    path = robot_or_path.urdf_path if isinstance(robot_or_path, Robot) else robot_or_path
    try:
        resolved = Path(path).resolve()
        base = urdf_dir()
    except (OSError, URDFError):
        return None
    for spec in BUILTIN_ROBOTS.values():
        if spec.source == "vffasa" and spec.note and (base / spec.urdf).resolve() == resolved:
            return spec.note
    return None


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
        example_robot_data = importlib.import_module("example_robot_data")  # optional package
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
        name: One of :data:`BUILTIN_ROBOTS` ("crocodile", "crocodile-published",
            "crocodile-full", "solo12", "go2", "anymal").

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
        reference = reference_configuration(path, base / spec.srdf, "standing")
    return Robot.from_urdf(
        path,
        torso_joints=spec.torso_joints,
        feet=spec.feet,
        reference_q=reference,
        name=name,
        hips=spec.hips,
    )
