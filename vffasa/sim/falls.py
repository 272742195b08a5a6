"""When a run is over: the fall detector.

The robot has fallen when its base tilts beyond 45° (``FALL_TILT``), or — once it has stood up
(base above half its standing height) — when the base drops below a quarter of its standing
height (50 mm for the crocodile), measured from the ground under the base on a terrain.
"""

from __future__ import annotations

import math

import numpy as np

from vffasa.sim.terrain import Terrain

__all__ = ["FALL_TILT", "FallDetector"]

#: Tilt of the base [rad] beyond which the robot has fallen.
FALL_TILT = math.radians(45.0)


class FallDetector:
    """Watches the true base pose for a fall.

    Args:
        standing_height: The robot's nominal standing height [m].
        terrain: The ground (default: the plane z = 0).
    """

    def __init__(self, standing_height: float, terrain: Terrain | None = None) -> None:
        self.terrain = terrain
        self.stand_height = 0.5 * standing_height
        self.fall_height = 0.25 * standing_height
        self._cos_fall = math.cos(FALL_TILT)
        self.stood = False

    def check(self, q: np.ndarray, up: float, t: float) -> str:
        """An empty string while standing; otherwise why the robot fell at ``t`` [s].

        Args:
            q: The true configuration (the base position, for the height).
            up: ^wR_b[2, 2], the z component of the base's up axis in {w} (the cosine of its
                tilt; :meth:`vffasa.sim.recorder.RunRecorder.record` returns it).
            t: Time [s].
        """
        if up < self._cos_fall:
            return f"base tilted beyond 45° at t = {t:.3f} s"
        height = q[2] if self.terrain is None else q[2] - self.terrain.height(q[0], q[1])
        if height > self.stand_height:
            self.stood = True
        elif self.stood and height < self.fall_height:
            return f"base dropped below {self.fall_height * 1e3:.0f} mm at t = {t:.3f} s"
        return ""
