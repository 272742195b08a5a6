"""vffasa: virtual-force fully-actuated-system control with weighted force allocation.

An implementation of VF-FASA (Zhuo, Huang, Wu, Jiang: "Force Allocation Control for
Redundant-Torso Biomimetic Quadrupeds via Virtual Force and Fully Actuated System Approach"):
a FASA law on a simplified torso model produces a virtual generalized force û (eq. 18–21), which a
weighted pseudoinverse (eq. 38) or a friction-cone QP (eq. 31) maps to foot contact forces and
torso joint torques — with its baselines, a simulator of the paper's experiments and a viewer,
over any URDF, on Pinocchio and ProxSuite.
"""

from vffasa import errors, robots, state
from vffasa.errors import VFFASAError
from vffasa.robot import Dynamics, Foot, Robot

__version__ = "0.1.0.dev0"

__all__ = ["Dynamics", "Foot", "Robot", "VFFASAError", "__version__", "errors", "robots", "state"]
