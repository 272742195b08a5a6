"""Where the feet start and when they change contact: the scenario's contact schedule.

Without a gait every foot stands for the whole run on the ground under its nominal position
(on a terrain: on its surface, with its normal). With a gait (:class:`vffasa.sim.gait.CrawlPlan`)
the schedule lifts a foot off at the planned time, carries it along the swing trajectory from
where it lifted off, and touches it down on its planned foothold — through the plant's contact
methods (:meth:`vffasa.sim.plant.RigidPlant.lift_off`, ``move_swing_foot``, ``touch_down``), so
the plant, not the schedule, holds the contact state and reports it.
"""

from __future__ import annotations

import numpy as np

from vffasa.robot import Robot
from vffasa.sim.plant import RigidPlant
from vffasa.sim.scenarios import Scenario

__all__ = ["ContactSchedule"]


class ContactSchedule:
    """The start pose, the feet's starting points and the gait's contact changes of a scenario.

    Args:
        robot: The controller's model (the start pose and nominal feet).
        scenario: The scenario (its gait and terrain, if any).
    """

    def __init__(self, robot: Robot, scenario: Scenario) -> None:
        self.gait = scenario.gait
        self.terrain = scenario.terrain
        if self.gait is not None:
            q0 = self.gait.initial_configuration()
            anchors = self.gait.initial_anchors.copy()
        else:
            q0 = robot.standing_configuration(scenario.start_height)
            anchors = robot.nominal_foot_positions()  # on the ground plane z = 0
        normals = None
        if self.terrain is not None:
            anchors = np.array([self.terrain.on_surface(a[:2]) for a in anchors])
            normals = self.terrain.normals(anchors)
        self.q0 = q0
        self.anchors0 = anchors
        self.normals0 = normals
        self._liftoff = anchors.copy()

    def start(self, plant: RigidPlant) -> None:
        """Put the plant at the start pose, at rest, with every foot on the ground."""
        plant.reset(self.q0, np.zeros(plant.robot.nv), self.anchors0, normals=self.normals0)
        self._liftoff = self.anchors0.copy()

    def update(self, plant: RigidPlant, t: float) -> None:
        """Apply the gait's contact changes at ``t`` [s] (nothing without a gait)."""
        gait = self.gait
        if gait is None:
            return
        planned = gait.stance_at(t)
        now = plant.stance.tolist()
        for i, (was, on) in enumerate(zip(now, planned.tolist(), strict=True)):
            if was and not on:
                self._liftoff[i] = plant.anchors[i]
                plant.lift_off(i)
            if not on:
                plant.move_swing_foot(i, gait.swing_position(i, t, start=self._liftoff[i]))
            elif not was:
                point = gait.ground_point(i, t)
                normal = None if self.terrain is None else self.terrain.normal(*point[:2])
                plant.touch_down(i, point, normal)
