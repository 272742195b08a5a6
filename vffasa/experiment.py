"""One simulated run described as data.

A run described as data can be executed anywhere (a process pool, a cluster) and reproduced from
its description.

A :class:`RunSpec` names the robot, controller, allocator and scenario with their parameters, the
noise level and seed; :func:`execute` builds everything from it, simulates and returns the run and
its metrics. Everything in a spec is JSON-serializable.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

from vffasa import robots
from vffasa.allocation import make_allocator
from vffasa.allocation.base import Allocator
from vffasa.controllers import make_controller
from vffasa.controllers.base import Controller
from vffasa.errors import (
    ArgumentRangeError,
    PhysicalInertiaWarning,
    ScenarioError,
    UnknownNameError,
    VFFASAError,
)
from vffasa.limits import check_positive, check_seed
from vffasa.metrics import run_metrics
from vffasa.observers import ForceLimits
from vffasa.option import OptionError
from vffasa.robot import Robot
from vffasa.sim import Scenario, make_scenario, simulate
from vffasa.sim.log import check_writable_file
from vffasa.sim.plant_kind import PlantKind
from vffasa.srdf import reference_configuration

__all__ = [
    "DEFAULT_CONE_MARGIN",
    "RunSpec",
    "allocator_mu",
    "build_parts",
    "build_robot",
    "build_scenario",
    "execute",
    "simulate_options",
]

#: How far inside the ground's friction cone the QP allocator's cone is, as a fraction of μ: the
#: allocator uses (1 − margin) μ, so commanded forces keep 10 % from the edge, where a
#: soft-contact plant (MuJoCo) creeps or slips. The paper's runs use the paper's μ = 0.5 in the
#: allocator (margin 0) instead.
DEFAULT_CONE_MARGIN = 0.1


@dataclass(frozen=True)
class RunSpec:
    """Everything that defines one run.

    Attributes:
        controller: Controller name ("vf-fasa", "mf-pd", "dc-pd", "vf-mpc").
        allocator: Allocator name ("pinv", "qp").
        scenario: Scenario name (:data:`vffasa.sim.scenarios.SCENARIOS`).
        noise: Noise level ("none", "low", "high").
        seed: Noise seed.
        robot: Built-in robot name or URDF path.
        torso_joints: Torso joints (URDF path only).
        feet: Foot name → frame (URDF path only).
        srdf: SRDF whose group state gives the reference pose (URDF path only).
        srdf_state: Name of that group state.
        controller_params: Keyword arguments of the controller.
        allocator_params: Keyword arguments of the allocator.
        duration: Override of the scenario duration [s].
        push_force: The push force [N] in {w}, applied as given (default: the scenario's
            per-robot push, :func:`vffasa.sim.scenarios.make_scenario`).
        scale_push: Scale the push to the robot (default: only the scenario's own push, not a
            given ``push_force``).
        mu: Ground friction coefficient μ: the plant's true cone, and — reduced by
            ``cone_margin`` — the QP allocator's, unless ``allocator_params`` sets its own μ.
        cone_margin: How far inside the ground's cone the QP allocator's is, as a fraction of
            μ (0 ≤ margin < 1): the allocator uses (1 − margin) μ.
        ideal_contacts: The ideal plant: every commanded foot force applied exactly (no slip, a
            foot may pull); ``mu`` then still sets the allocator's cone.
        velocity: Controller velocity source ("true" or "filtered").
        label: Free text identifying the run in reports.
        terrain: ``crawl`` only: "flat", "rugged" or "slope" (its μ is ``mu``; with the QP
            allocator and no ``mu`` in ``allocator_params``, the allocator's cones use it too).
        slope_deg: ``crawl`` on a slope: angle [deg].
        slope_direction: ``crawl`` on a slope: "up", "down" or "across".
        cycles: ``crawl``: number of gait cycles.
        plant: "rigid" (the reduced model on point feet) or "mujoco" (the whole URDF on MuJoCo,
            :mod:`vffasa.sim.mujoco_loop`).
        start_fraction: Raise the scenario's start height to at least this fraction of the
            standing height (not ``crawl``). MuJoCo raises it to 0.8 by itself (a body with legs
            cannot start with its torso in the ground); give 0.8 to a rigid run to start both
            plants from the same height.
    """

    controller: str = "vf-fasa"
    allocator: str = "qp"
    scenario: str = "paper"
    noise: str = "low"
    seed: int = 0
    robot: str = "crocodile"
    torso_joints: tuple[str, ...] | None = None
    feet: dict[str, str] | None = None
    srdf: str | None = None
    srdf_state: str = "standing"
    controller_params: dict[str, Any] = field(default_factory=dict)
    allocator_params: dict[str, Any] = field(default_factory=dict)
    duration: float | None = None
    push_force: tuple[float, float, float] | None = None
    scale_push: bool | None = None
    mu: float = 0.5
    cone_margin: float = DEFAULT_CONE_MARGIN
    ideal_contacts: bool = False
    velocity: str = "true"
    label: str = ""
    terrain: str = "flat"
    slope_deg: float = 20.0
    slope_direction: str = "up"
    cycles: int = 3
    plant: str = "rigid"
    start_fraction: float | None = None

    def __post_init__(self) -> None:
        check_seed(self.seed, "seed")
        if self.duration is not None:
            check_positive(self.duration, "duration [s]")
        check_positive(self.mu, "friction coefficient mu")
        if self.start_fraction is not None:
            check_positive(self.start_fraction, "start_fraction")
        if isinstance(self.cycles, bool) or not isinstance(self.cycles, int) or self.cycles < 1:
            raise ArgumentRangeError(f"cycles must be a positive integer, got {self.cycles!r}")

    def as_dict(self) -> dict[str, Any]:
        """JSON-serializable form."""
        return asdict(self)

    @property
    def key(self) -> str:
        """Short identifier "controller/allocator/noise" (plus the scenario if not "paper").

        The label, when given, stands for the controller (variants of one controller).
        """
        base = f"{self.label or self.controller}/{self.allocator}/{self.noise}"
        if self.plant != "rigid":
            base = f"{base}@{self.plant}"
        return base if self.scenario == "paper" else f"{self.scenario}/{base}"


_ROBOTS: dict[tuple[object, ...], Robot] = {}


def build_robot(
    name: str,
    torso_joints: Sequence[str] | None = None,
    feet: dict[str, str] | None = None,
    srdf: str | None = None,
    srdf_state: str = "standing",
) -> Robot:
    """A built-in robot by name, or a URDF path with its torso joints, feet and SRDF (cached).

    Raises:
        UnknownNameError: Neither a built-in robot nor a ``.urdf`` path.
        VFFASAError: Options that apply to a URDF path given with a built-in name.
    """
    torso = tuple(torso_joints) if torso_joints is not None else None
    key = (name, torso, tuple(sorted(feet.items())) if feet else None, srdf, srdf_state)
    if key not in _ROBOTS:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", PhysicalInertiaWarning)
            if name in robots.BUILTIN_ROBOTS:
                if torso is not None or feet is not None or srdf is not None:
                    raise VFFASAError(
                        "--torso-joints, --feet and --srdf apply to a URDF path, not the "
                        f"built-in {name!r}"
                    )
                _ROBOTS[key] = robots.load(name)
            elif name.lower().endswith((".urdf", ".xml")):
                reference = (
                    None if srdf is None else reference_configuration(name, srdf, srdf_state)
                )
                _ROBOTS[key] = Robot.from_urdf(
                    name, torso_joints=torso or (), feet=feet, reference_q=reference
                )
            else:
                raise UnknownNameError(
                    "robot", name, [*robots.BUILTIN_ROBOTS, "or a path to a .urdf file"]
                )
    return _ROBOTS[key]


def allocator_mu(mu: float, cone_margin: float = DEFAULT_CONE_MARGIN) -> float:
    """The QP allocator's μ for ground friction ``mu``: ``(1 − cone_margin) mu``.

    Raises:
        ScenarioError: μ not finite and positive, or a margin outside [0, 1).
    """
    if not (math.isfinite(mu) and mu > 0.0):
        raise ScenarioError(f"ground friction mu = {mu}; expected finite and > 0")
    if not (math.isfinite(cone_margin) and 0.0 <= cone_margin < 1.0):
        raise ScenarioError(
            f"cone margin {cone_margin}; expected 0 <= margin < 1 (a fraction of the ground's mu)"
        )
    return (1.0 - cone_margin) * mu


def execute(
    spec: RunSpec,
    log_path: str | Path | None = None,
    observers: Sequence[Callable[[int, Any], None]] = (),
) -> tuple[Any, dict[str, Any]]:
    """Build and simulate ``spec``.

    Args:
        spec: The run.
        log_path: Where to save the run log (atomically), if given.
        observers: Called every control tick with the partial run (e.g. a live viewer).

    Returns:
        The :class:`vffasa.sim.log.Run` and its metrics (:func:`vffasa.metrics.run_metrics`).
    """
    if log_path is not None:
        check_writable_file(log_path, "run log")  # before the run, not after it
    robot, controller, allocator = build_parts(spec)
    scenario = build_scenario(spec, robot)
    try:
        plant = PlantKind.parse(spec.plant)
    except OptionError as exc:
        raise ScenarioError(str(exc)) from None
    if plant is PlantKind.MUJOCO:
        if spec.ideal_contacts:
            raise ScenarioError("ideal_contacts is a rigid-plant option; MuJoCo decides contact")
        # Imported here: no rigid-plant run or command should pay for importing MuJoCo.
        from vffasa.sim.mujoco_loop import simulate_mujoco

        if spec.velocity != "true":
            raise ScenarioError(
                f"velocity source {spec.velocity!r} on the MuJoCo plant; it measures MuJoCo's "
                "joint velocities (expected 'true')"
            )
        run = simulate_mujoco(
            robot,
            controller,
            allocator,
            scenario,
            noise=spec.noise,
            seed=spec.seed,
            mu=spec.mu,
            observers=observers,
        )
    else:
        run = simulate(
            robot, controller, allocator, scenario, observers=observers, **simulate_options(spec)
        )
    run.metadata["spec"] = spec.as_dict()
    metrics = run_metrics(run)
    if log_path is not None:
        run.save(log_path)
    return run, metrics


def simulate_options(spec: RunSpec) -> dict[str, Any]:
    """The keyword arguments of :func:`vffasa.sim.simulate` that ``spec`` sets.

    They are the noise, the seed, μ, the ideal contacts and the velocity source.
    """
    return {
        "noise": spec.noise,
        "seed": spec.seed,
        "mu": spec.mu,
        "ideal_contacts": spec.ideal_contacts,
        "velocity": spec.velocity,
    }


def build_parts(spec: RunSpec) -> tuple[Robot, Controller, Allocator]:
    """The robot, controller and allocator of ``spec`` (the observer bounded by the allocator).

    Raises:
        VFFASAError: An unknown name or bad parameters.
    """
    robot = build_robot(spec.robot, spec.torso_joints, spec.feet, spec.srdf, spec.srdf_state)
    controller = make_controller(spec.controller, robot, **spec.controller_params)
    params = dict(spec.allocator_params)
    if spec.allocator == "qp":
        params.setdefault("mu", allocator_mu(spec.mu, spec.cone_margin))
    allocator = make_allocator(spec.allocator, robot, **params)
    if controller.observer is not None:  # bound d̂ by what this allocator can produce
        controller.observer.limits = ForceLimits.of(allocator, mu=spec.mu)
    return robot, controller, allocator


def build_scenario(spec: RunSpec, robot: Robot) -> Scenario:
    """The scenario of ``spec`` for ``robot`` (its push, duration, start height, terrain).

    Raises:
        VFFASAError: Bad scenario options.
    """
    if spec.scenario == "crawl":
        return make_scenario(
            "crawl",
            robot,
            spec.duration,
            terrain=spec.terrain,
            slope_deg=spec.slope_deg,
            slope_direction=spec.slope_direction,
            mu=spec.mu,
            cycles=spec.cycles,
            terrain_seed=spec.seed,
        )
    scenario = make_scenario(
        spec.scenario, robot, spec.duration, spec.push_force, scale_push=spec.scale_push
    )
    if spec.start_fraction is not None:
        h0 = spec.start_fraction * robot.standing_height
        scenario = replace(scenario, start_height=max(scenario.start_height, h0))
    return scenario
