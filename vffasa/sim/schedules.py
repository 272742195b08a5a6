"""What the scenario does to the run over time, besides the reference: pushes and weight changes.

* :class:`PushSchedule` — the scenario's pushes as forces on the plant's bodies (at the pushed
  link's own CoM unless a point is given), only inside their time windows.
* :class:`WeightSchedule` — the allocation weights W_n at each control tick: the run's base
  weights times the scenario's ramps (fault tolerance) or the gait's load transfer. Weights are
  immutable; a new :class:`vffasa.allocation.Weights` is made only when a multiplier changes.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from vffasa.allocation.base import Weights
from vffasa.robot import Robot
from vffasa.sim.plant import ExternalForce
from vffasa.sim.scenarios import Push, Scenario, WeightRamp

__all__ = ["PushSchedule", "WeightSchedule"]


class PushSchedule:
    """The pushes of a scenario, as external forces on the plant.

    Args:
        scenario: The scenario (its :class:`vffasa.sim.scenarios.Push` components).
        plant_robot: The plant's model (which body each pushed link is on).
    """

    def __init__(self, scenario: Scenario, plant_robot: Robot) -> None:
        self.scenario = scenario
        self.robot = plant_robot
        self.windows = [(p.start, p.end) for p in scenario.of(Push)]
        self._targets: dict[str | None, tuple[int, np.ndarray]] = {}
        # The forces of each set of pushes acting together, built the first time it acts;
        # their arrays are read-only, shared by every step of the set.
        self._sets: dict[tuple[bool, ...], tuple[ExternalForce, ...]] = {}

    def at(self, t: float) -> Sequence[ExternalForce]:
        """The forces acting at ``t`` [s] (none outside every push window)."""
        for start, end in self.windows:  # a plain loop: no generator per step
            if start <= t < end:
                break
        else:
            return ()
        key = tuple([start <= t < end for start, end in self.windows])
        forces = self._sets.get(key)
        if forces is None:
            forces = tuple(self._build(t))
            self._sets[key] = forces
        return forces

    def timeline(self, dt: float, start: int, stop: int) -> list[Sequence[ExternalForce]]:
        """:meth:`at` at every plant step ``k`` in [start, stop), ``t = k dt``: entry ``k - start``.

        The windows are compared for all steps at once (the same comparisons as :meth:`at`),
        and each set of pushes acting together is the same tuple :meth:`at` returns.
        """
        t = np.arange(start, stop) * dt  # k dt: float(k) * dt, as the loop's times
        code = np.zeros(t.shape[0], dtype=np.int64)
        for bit, (s, e) in enumerate(self.windows):
            code |= ((s <= t) & (t < e)).astype(np.int64) << bit
        codes = code.tolist()
        sets: dict[int, Sequence[ExternalForce]] = {}
        for i, c in enumerate(codes):
            if c not in sets:  # the first step of this set of pushes
                sets[c] = self.at(float(t[i]))
        return [sets[c] for c in codes]

    def _build(self, t: float) -> list[ExternalForce]:
        out = []
        for p in self.scenario.pushes_at(t):
            if p.link not in self._targets:
                link = p.link or self.robot.model.frames[2].name
                self._targets[p.link] = self.robot.link_com(link)
            joint, com = self._targets[p.link]
            point = com if p.point is None else np.asarray(p.point, dtype=float)
            force = np.asarray(p.force, dtype=float)
            point.flags.writeable = force.flags.writeable = False
            out.append(ExternalForce(joint, point, force))
        return out


class WeightSchedule:
    """The allocation weights over a run.

    Args:
        base: The run's starting weights (the allocator's when the run starts).
        scenario: The scenario (its :class:`vffasa.sim.scenarios.WeightRamp` components and
            gait).
    """

    def __init__(self, base: Weights, scenario: Scenario) -> None:
        self.base = base
        self.scenario = scenario
        self.active = scenario.gait is not None or bool(scenario.of(WeightRamp))
        self._key: tuple[tuple[str, float], ...] = ()
        self._current = base

    def at(self, t: float) -> Weights:
        """The weights at ``t`` [s]: base weights times each ramped target's multiplier."""
        if not self.active:
            return self.base
        key = tuple(self.scenario.weights_at(t).items())
        if key == self._key:
            return self._current
        w = self.base
        for target, m in key:
            if target == "torso":
                w = w.with_torso(self.base.torso * m)
            else:
                w = w.with_foot(target, self.base.feet[target] * m)
        self._key, self._current = key, w
        return w
