"""vffasa: virtual-force fully-actuated-system control with weighted force allocation.

An implementation of VF-FASA (Zhuo, Huang, Wu, Jiang: "Force Allocation Control for
Redundant-Torso Biomimetic Quadrupeds via Virtual Force and Fully Actuated System Approach"):
a FASA law on a simplified torso model produces a virtual generalized force û (eq. 18–21), which a
weighted pseudoinverse (eq. 38) or a friction-cone QP (eq. 31) maps to foot contact forces and
torso joint torques — with its baselines, a simulator of the paper's experiments and a viewer,
over any URDF, on Pinocchio and ProxSuite.

* :mod:`vffasa.robot` / :mod:`vffasa.robots` — the reduced model of any URDF, built-in robots;
* :mod:`vffasa.fasa`, :mod:`vffasa.controllers` — FASA design, VF-FASA and the baselines;
* :mod:`vffasa.allocation` — the mapping matrix, the weighted pseudoinverse, the QP;
* :mod:`vffasa.observers` — the generalized-momentum disturbance observer;
* :class:`vffasa.ControlStep` — one real-time step (measured state in, forces and torques out);
  :mod:`vffasa.leg_mapping`, :mod:`vffasa.leg_control` — its leg layers (massless, full body);
* :mod:`vffasa.sim`, :mod:`vffasa.metrics`, :mod:`vffasa.experiment` — simulation (the rigid
  plant and MuJoCo) and metrics; :mod:`vffasa.table2` — the Table II readings' measures;
* :mod:`vffasa.reproduce`, :mod:`vffasa.claim_map`, :mod:`vffasa.claims`, :mod:`vffasa.sweep`,
  :mod:`vffasa.tune`, :mod:`vffasa.bench` — studies;
* :mod:`vffasa.viz` — the meshcat viewer and the figures (imported on first use);
* :mod:`vffasa.cli` — the ``vffasa`` command (every argparse line);
* :mod:`vffasa.paper` — the paper's numbers; :mod:`vffasa.poles_io` — poles files;
  :mod:`vffasa.urdf_reader` — link inertials from a URDF; :mod:`vffasa.geometry` — support
  polygons.

Layers, lowest first (``lint-imports`` checks them, ``pyproject.toml``): core (robot, fasa,
controllers, allocation, the control step, ...) ← sim, metrics ← viz ← experiment ← studies ←
cli; controllers and allocation never import each other.
"""

from vffasa import (
    allocation,
    controllers,
    errors,
    experiment,
    fasa,
    legs,
    metrics,
    robots,
    sim,
    srdf,
    state,
)
from vffasa.control_step import ControlStep, StepResult
from vffasa.errors import VFFASAError
from vffasa.measurement import Contacts, MeasuredState
from vffasa.robot import Dynamics, Foot, Robot

__version__ = "0.1.0.dev0"

__all__ = [
    "Contacts",
    "ControlStep",
    "Dynamics",
    "Foot",
    "MeasuredState",
    "Robot",
    "StepResult",
    "VFFASAError",
    "__version__",
    "allocation",
    "controllers",
    "errors",
    "experiment",
    "fasa",
    "legs",
    "metrics",
    "robots",
    "sim",
    "srdf",
    "state",
]
