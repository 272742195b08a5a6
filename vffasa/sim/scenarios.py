"""The paper's experiments (section IV, V.A–C) as data.

A :class:`Scenario` is a duration, a start height, and a list of components that are summed:
reference changes (:class:`HeightStep`, :class:`SineTracking`, :class:`BaseShift`), pushes
(:class:`Push`) and weight changes (:class:`WeightRamp`). Components compose: the paper's timeline
is the standing, push and tracking components together.

Choices the paper leaves open, stated here and in the README:

* **Standing.** The base starts level at height 0 with its feet on the ground (every foot at its
  nominal x, y, z = 0); the height reference steps to the standing height (200 mm for the
  crocodile) at t = 0. (The paper's text says standing starts at 0.25 s, its Fig. 4 at 0 s.)
* **Push.** 100 N in world +y at the base link's CoM from 1.0 to 1.5 s.
* **Tracking.** From 2 to 4 s every state follows ``A sin(2π f (t − 2))`` about its standing value
  with f = 0.5 Hz (one period in the window) and amplitudes roll 2°, pitch 2°, yaw 3°, px 20 mm,
  py 20 mm, pz 10 mm and 5° on each torso joint — about a tenth of the crocodile's stance
  dimensions, slow enough for a crawling robot. The paper gives neither amplitude nor frequency.
* **Fault tolerance** (section V.C): stand and push as above, then from 2 to 4 s no sine; the base
  reference moves by (−40, +40) mm in x, y and the right-front (``fault-leg``) or torso
  (``fault-torso``) weights go from 1 to 100, both with a smooth (C¹) ramp over 2.0–2.5 s;
  ``fault-nominal`` is the same run at W = I.
* **Crawl** (section V.C, Fig. 7(e)): ``crawl`` carries a :class:`vffasa.sim.gait.CrawlPlan`
  (references, stance schedule, swing feet, weight schedule) and a
  :class:`vffasa.sim.terrain.Terrain` (heights, normals, μ); see :mod:`vffasa.sim.gait` for its
  choices. Its options (terrain, slope angle and direction, μ, cycles) are keyword arguments of
  :func:`make_scenario`.
* **Other robots.** Lengths scale with the robot's standing height (relative to 200 mm) and
  pushes with its weight (100 N is 49.5 % of the crocodile's 20.6 kg × g) — reduced, for a robot
  taller relative to its stance than the crocodile, so that the push's tipping moment relative to
  the gravity moment that resists it (push × height vs weight × half the lateral foot spread) is
  the crocodile's (0.45). Without that reduction a 49.5 %-of-weight push at base height tips go2
  (ratio 0.95) and anymal (1.19) over on its own.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from vffasa import robots
from vffasa.controllers.base import Reference
from vffasa.errors import ScenarioError, UnknownNameError
from vffasa.paper import MU
from vffasa.robot import Robot
from vffasa.sim.gait import CrawlParams, CrawlPlan
from vffasa.sim.scenario_reference import ScenarioReference, smoothstep
from vffasa.sim.terrain import Terrain, make_terrain

__all__ = [
    "SCENARIOS",
    "BaseShift",
    "HeightStep",
    "Push",
    "Scenario",
    "SineTracking",
    "WeightRamp",
    "make_scenario",
    "push_scale",
]

#: The paper's crocodile: standing height [m] and mass [kg] the scenarios are written for.
NOMINAL_HEIGHT = 0.2
NOMINAL_MASS = 20.6
#: The crocodile's standing height over half its lateral foot spread (0.2 m / 0.2204 m).
NOMINAL_ASPECT = 0.2 / ((0.219 + 0.2218) / 2)
GRAVITY = 9.81


@dataclass(frozen=True)
class HeightStep:
    """The base height reference steps to ``height`` [m] at ``time`` [s] (None: standing height)."""

    time: float = 0.0
    height: float | None = None


@dataclass(frozen=True)
class SineTracking:
    """Every state follows ``amplitude sin(2π frequency (t − start))`` on [start, end].

    Attributes:
        start: Start time [s].
        end: End time [s].
        amplitude: Paper-order amplitudes (6 + n_torso, or 8: torso values repeat) [rad, m].
        frequency: Frequency [Hz].
    """

    start: float = 2.0
    end: float = 4.0
    amplitude: tuple[float, ...] = (
        math.radians(2.0),
        math.radians(2.0),
        math.radians(3.0),
        0.020,
        0.020,
        0.010,
        math.radians(5.0),
        math.radians(5.0),
    )
    frequency: float = 0.5


@dataclass(frozen=True)
class BaseShift:
    """The base position reference moves by ``offset`` [m] in {w} over ``ramp`` s."""

    start: float = 2.0
    ramp: float = 0.5
    offset: tuple[float, float, float] = (-0.040, 0.040, 0.0)


@dataclass(frozen=True)
class Push:
    """A force on a link from ``start`` to ``end``.

    Attributes:
        start: Start time [s].
        end: End time [s].
        force: World force [N].
        link: URDF link pushed (default the base link ``b``; the root link when absent).
        point: Point of application in the link frame [m] (default: the link's own CoM).
    """

    start: float = 1.0
    end: float = 1.5
    force: tuple[float, float, float] = (0.0, 100.0, 0.0)
    link: str | None = None
    point: tuple[float, float, float] | None = None


@dataclass(frozen=True)
class WeightRamp:
    """Allocation weights of ``target`` (a foot name, or "torso") ramp from 1 to ``value``.

    The ramp is smooth (C¹) over ``ramp`` seconds from ``start``.
    """

    target: str = "rf"
    value: float = 100.0
    start: float = 2.0
    ramp: float = 0.5


Component = HeightStep | SineTracking | BaseShift | Push | WeightRamp


@dataclass(frozen=True)
class Scenario:
    """A timeline of references, pushes and weight changes.

    Attributes:
        name: Scenario name.
        duration: Length of the run [s].
        components: The parts, summed.
        start_height: Initial base height [m] (0: level with its feet on the ground).
        phases: Named time windows [s] used by the metrics and plots.
        scale_length: Multiplier applied to lengths (robot standing height / 0.2 m).
        scale_force: Multiplier applied to the pushes' forces (1 for literal pushes; see
            :func:`push_scale`).
        gait: A planned crawl: when given, it supplies the reference, the stance schedule, the
            swing feet and the foot weights (other reference components are then ignored).
        terrain: The ground (heights, normals, μ); None: flat ground z = 0 with normal +z.
    """

    name: str
    duration: float
    components: tuple[Component, ...] = ()
    start_height: float = 0.0
    phases: dict[str, tuple[float, float]] = field(default_factory=dict)
    scale_length: float = 1.0
    scale_force: float = 1.0
    gait: CrawlPlan | None = None
    terrain: Terrain | None = None

    def __post_init__(self) -> None:
        if not (math.isfinite(self.duration) and self.duration > 0):
            raise ScenarioError(f"scenario duration must be > 0 s, got {self.duration}")

    def __add__(self, other: Scenario) -> Scenario:
        """Compose two scenarios: components summed, the longer duration."""
        return replace(
            self,
            name=f"{self.name}+{other.name}",
            duration=max(self.duration, other.duration),
            components=self.components + other.components,
            phases={**self.phases, **other.phases},
        )

    # -------------------------------------------------------------- queries
    def of(self, kind: type) -> list:
        """The components of one kind."""
        return [c for c in self.components if isinstance(c, kind)]

    def reference(self, t: float, robot: Robot) -> Reference:
        """The reference (paper order) at time ``t`` [s] for ``robot``."""
        return self.reference_function(robot)(t)

    def reference_function(self, robot: Robot) -> Callable[[float], Reference]:
        """``t ↦ reference(t, robot)``, with what does not depend on t computed once.

        The standing height, the torso reference, the shift offsets and the sine amplitudes are
        per-run constants; the simulator asks for the reference every step. The returned
        function gives exactly the values of :meth:`reference` (same operations, same order).
        Where the reference is constant — no sine in its window, each shift not started or
        done, the same height steps passed (most of a run: standing, pushes) — it is computed
        once per such segment and the same :class:`Reference` returned, its arrays read-only;
        elsewhere every call returns fresh arrays. Without a gait it is a
        :class:`vffasa.sim.scenario_reference.ScenarioReference`, which also gives the reference
        at every step of a run at once (:meth:`~ScenarioReference.timeline`).
        """
        if self.gait is not None:
            return self.gait.reference
        n = 6 + robot.n_torso
        q0 = np.zeros(n)
        q0[6:] = robot.torso_reference()
        q0[5] = self.start_height
        heights = tuple(
            (step.time, robot.standing_height if step.height is None else step.height)
            for step in self.of(HeightStep)
        )
        shifts = tuple(
            (shift.start, shift.ramp, np.asarray(shift.offset) * self.scale_length)
            for shift in self.of(BaseShift)
        )
        sines = []
        for sine in self.of(SineTracking):
            amp = self._amplitude(sine, n)
            w = 2 * math.pi * sine.frequency
            # (amp w) cos and ((-amp) w w) sin are what reference() evaluates, left to right.
            sines.append((sine.start, sine.end, w, amp, amp * w, -amp * w * w))

        return ScenarioReference(q0, heights, shifts, sines)

    def _amplitude(self, sine: SineTracking, n: int) -> np.ndarray:
        base = np.asarray(sine.amplitude[:6], dtype=float).copy()
        base[3:6] *= self.scale_length
        torso_src = sine.amplitude[6:] or (0.0,)
        torso = [torso_src[i % len(torso_src)] for i in range(n - 6)]
        return np.concatenate([base, torso])

    def pushes_at(self, t: float) -> list[Push]:
        """The pushes acting at ``t`` (forces already scaled to the robot)."""
        out = []
        for p in self.of(Push):
            if p.start <= t < p.end:
                out.append(replace(p, force=tuple(np.asarray(p.force) * self.scale_force)))
        return out

    def push_forces(self) -> list[tuple[float, ...]]:
        """The world force [N] each push applies (after any scaling to the robot)."""
        return [tuple(float(x) * self.scale_force for x in p.force) for p in self.of(Push)]

    def weights_at(self, t: float) -> dict[str, float]:
        """The allocation weight of each ramped target at ``t`` (targets not ramped: absent)."""
        out: dict[str, float] = {} if self.gait is None else self.gait.weights_at(t)
        for w in self.of(WeightRamp):
            s, _, _ = smoothstep((t - w.start) / w.ramp if w.ramp > 0 else 1.0)
            out[w.target] = 1.0 + s * (w.value - 1.0)
        return out

    def describe(self) -> dict[str, object]:
        """JSON-serializable description for run logs."""

        def comp(c: Component) -> dict[str, object]:
            d: dict[str, object] = {"type": type(c).__name__}
            d.update({k: getattr(c, k) for k in c.__dataclass_fields__})
            return d

        out: dict[str, object] = {
            "name": self.name,
            "duration": self.duration,
            "start_height": self.start_height,
            "scale_length": self.scale_length,
            "scale_force": self.scale_force,
            "push_forces_applied": self.push_forces(),
            "phases": {k: list(v) for k, v in self.phases.items()},
            "components": [comp(c) for c in self.components],
        }
        if self.gait is not None:
            out["gait"] = self.gait.describe()
        if self.terrain is not None:
            out["terrain"] = self.terrain.info()
        return out


# ------------------------------------------------------------------ the paper's scenarios
STAND = (HeightStep(0.0),)
PUSH = (Push(1.0, 1.5, (0.0, 100.0, 0.0)),)
TRACK = (SineTracking(),)
SHIFT = (BaseShift(2.0, 0.5, (-0.040, 0.040, 0.0)),)

_PHASES = {"standing": (0.0, 1.0), "push": (1.0, 2.0), "tracking": (2.0, 4.0)}
_FAULT_PHASES = {"standing": (0.0, 1.0), "push": (1.0, 2.0), "fault": (2.0, 4.0)}

_DEFS: dict[str, tuple[float, tuple[Component, ...], dict[str, tuple[float, float]]]] = {
    "standing": (1.0, STAND, {"standing": (0.0, 1.0)}),
    "push": (2.0, STAND + PUSH, {"standing": (0.0, 1.0), "push": (1.0, 2.0)}),
    "tracking": (4.0, STAND + TRACK, {"standing": (0.0, 1.0), "tracking": (2.0, 4.0)}),
    "paper": (4.0, STAND + PUSH + TRACK, _PHASES),
    "fault-nominal": (4.0, STAND + PUSH + SHIFT, _FAULT_PHASES),
    "fault-leg": (4.0, STAND + PUSH + SHIFT + (WeightRamp("rf", 100.0),), _FAULT_PHASES),
    "fault-torso": (4.0, STAND + PUSH + SHIFT + (WeightRamp("torso", 100.0),), _FAULT_PHASES),
}

#: Names accepted by :func:`make_scenario`.
SCENARIOS: tuple[str, ...] = (*_DEFS, "crawl")


def push_scale(robot: Robot) -> float:
    """The factor that carries the paper's push to ``robot``: weight times tipping ratio.

    A push of F on the crocodile becomes F · (m / 20.6 kg) · min(1, a₀ / a) on ``robot``, with
    a = standing height over half the lateral foot spread (a₀ the crocodile's): a heavier robot
    takes a proportionally larger push, a taller-and-narrower one a smaller push.
    """
    half_width = float(np.mean(np.abs(robot.nominal_foot_positions()[:, 1])))
    aspect = robot.standing_height / max(half_width, 1e-6)
    return robot.mass / NOMINAL_MASS * min(1.0, NOMINAL_ASPECT / aspect)


def make_scenario(
    name: str,
    robot: Robot | None = None,
    duration: float | None = None,
    push_force: Sequence[float] | None = None,
    *,
    scale_push: bool | None = None,
    terrain: str | Terrain = "flat",
    slope_deg: float = 20.0,
    slope_direction: str = "up",
    mu: float = MU,
    cycles: int = 3,
    terrain_seed: int = 0,
    gait: CrawlParams | None = None,
) -> Scenario:
    """One of the paper's scenarios, scaled to ``robot``.

    Args:
        name: One of :data:`SCENARIOS`.
        robot: The robot (default: the crocodile's dimensions; ``crawl``: the crocodile).
        duration: Override the duration [s] (e.g. a short test run).
        push_force: The push force [N] in {w}, applied as given (literal newtons). Without it,
            each scenario keeps its per-robot default: the paper's 100 N lateral push scaled to
            ``robot`` by its weight and tipping ratio (:attr:`Scenario.scale_force`; 100 N on
            the crocodile).
        scale_push: Scale the push to the robot (default: only when ``push_force`` is not
            given); ``True`` with ``push_force`` scales the given force the same way.
        terrain: ``crawl`` only: "flat", "rugged", "slope" or a :class:`Terrain`.
        slope_deg: ``crawl`` on a slope: its angle [deg].
        slope_direction: ``crawl`` on a slope: "up", "down" or "across" (walking direction
            relative to the slope).
        mu: ``crawl``: friction coefficient of the terrain.
        cycles: ``crawl``: number of gait cycles.
        terrain_seed: ``crawl`` on rugged ground: seed of the height field.
        gait: ``crawl``: gait parameters (default :class:`CrawlParams`, lengths scaled to the
            robot).

    Raises:
        UnknownNameError: An unknown scenario name.
        ScenarioError: Bad crawl or terrain options.
    """
    if name == "crawl":
        return _crawl(
            robot, duration, terrain, slope_deg, slope_direction, mu, cycles, terrain_seed, gait
        )
    if name not in _DEFS:
        raise UnknownNameError("scenario", name, SCENARIOS)
    dur, comps, phases = _DEFS[name]
    if push_force is not None:
        f = tuple(float(x) for x in push_force)
        if len(f) != 3 or not all(math.isfinite(x) for x in f):
            raise ScenarioError(f"push force must be 3 finite numbers [N], got {push_force}")
        comps = tuple(replace(c, force=f) if isinstance(c, Push) else c for c in comps)
    scale_length = 1.0
    scale_force = 1.0
    if scale_push is None:
        scale_push = push_force is None
    if robot is not None:
        scale_length = robot.standing_height / NOMINAL_HEIGHT
        if scale_push:
            scale_force = push_scale(robot)
    return Scenario(
        name=name,
        duration=dur if duration is None else float(duration),
        components=comps,
        start_height=0.0,
        phases=dict(phases),
        scale_length=scale_length,
        scale_force=scale_force,
    )


def _crawl(
    robot: Robot | None,
    duration: float | None,
    terrain: str | Terrain,
    slope_deg: float,
    slope_direction: str,
    mu: float,
    cycles: int,
    terrain_seed: int,
    params: CrawlParams | None,
) -> Scenario:
    """The crawl scenario of section V.C (see :mod:`vffasa.sim.gait`)."""
    if robot is None:
        robot = robots.load("crocodile")
    scale = robot.standing_height / NOMINAL_HEIGHT
    if params is None:
        base = CrawlParams()
        params = replace(
            base,
            stride=base.stride * scale,
            margin=base.margin * scale,
            clearance=base.clearance * scale,
        )
    if isinstance(terrain, str):
        reach = params.stride * (int(cycles) + 2) + 2.0
        terrain = make_terrain(
            terrain, mu, slope_deg, slope_direction, terrain_seed, x_range=(-1.0, reach)
        )
    plan = CrawlPlan(robot, terrain, cycles, params)
    start = float(plan.initial_configuration()[2])
    return Scenario(
        name="crawl",
        duration=plan.duration if duration is None else float(duration),
        components=(),
        start_height=start,
        phases=dict(plan.phases),
        scale_length=scale,
        scale_force=robot.mass / NOMINAL_MASS,
        gait=plan,
        terrain=terrain,
    )
