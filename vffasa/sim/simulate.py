"""The closed loop: measure, control, allocate, apply — one run of a scenario.

Each plant step (``dt``, 0.002 s by default) the plant advances under the last command
(zero-order hold). At each control tick (``control_rate``, 500 Hz by default) the controller sees a
measurement of the state (with the noise of :mod:`vffasa.sim.noise`), the reference of the
scenario, the current weights; it returns û, the allocator maps û to foot forces and torso
torques, and the actuation noise is added. Metrics use the true state.

The loop is the one a robot driver runs — measure, :class:`vffasa.ControlStep`, apply — with the
simulator's named parts around it: the plant (:class:`vffasa.sim.plant.RigidPlant`), the noise
(:mod:`vffasa.sim.noise`), the contact schedule (gait and terrain,
:mod:`vffasa.sim.contact_schedule`), the pushes and weight ramps (:mod:`vffasa.sim.schedules`),
the log recorder (:mod:`vffasa.sim.recorder`) and the fall detector (:mod:`vffasa.sim.falls`).
The reference and the pushes are functions of time alone: they are evaluated for every step up
to the next branch tick at once (:meth:`vffasa.sim.scenario_reference.ScenarioReference.timeline`,
:meth:`vffasa.sim.schedules.PushSchedule.timeline`; the same values bit for bit) and read by step
index.

The run stops cleanly, with the log kept up to that point, when the robot falls (tilt beyond 45°,
or the base below a quarter of its standing height — 50 mm for the crocodile — once it has stood
up), when the state diverges (non-finite), or when the step fails on its inputs; the status says
which.

A scenario with a terrain (:mod:`vffasa.sim.terrain`) sets the plant's μ, puts the feet on its
surface, gives the plant and the allocator each stance foot's terrain normal, measures the fall
height from the ground under the base and writes ``metadata["terrain"]`` in the viewer's format.
A scenario with a gait (:mod:`vffasa.sim.gait`) also sets the start pose, the stance set at each
step (a swing foot leaves it, its anchor follows the swing trajectory from where it lifted off,
and it touches down on its planned foothold) and the foot weights; its logs add ``com`` (N, 3),
the plant's true centre of mass [m]. The controller always sees the stance set the plant
*reports* (:meth:`vffasa.sim.plant.RigidPlant.contacts`), not the plan.

One ground friction μ feeds both sides: the plant's true cone, and — unless the allocator was
built with its own μ — nothing else: the allocator keeps the μ it was built with (the paper's
runs build it with μ = 0.5; :func:`vffasa.experiment.build_allocator` puts its cone inside the
ground's by a stated margin).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from vffasa.allocation.base import Allocator
from vffasa.control_step import ControlStep, StepResult, delivered_force
from vffasa.controllers.base import Controller, Reference
from vffasa.errors import ScenarioError, VFFASAError
from vffasa.option import OptionError
from vffasa.robot import Robot
from vffasa.sim.branch import Brancher
from vffasa.sim.contact_schedule import ContactSchedule
from vffasa.sim.disturbance import DisturbanceTruth
from vffasa.sim.falls import FALL_TILT, FallDetector
from vffasa.sim.health import assess
from vffasa.sim.log import Run, package_versions
from vffasa.sim.noise import NoiseModel, VelocitySource
from vffasa.sim.plant import ExternalForce, RigidPlant
from vffasa.sim.realtime import paused_gc
from vffasa.sim.recorder import STATUS_CODES, RunRecorder, run_metadata
from vffasa.sim.scenario_reference import reference_timeline
from vffasa.sim.scenarios import Scenario
from vffasa.sim.schedules import PushSchedule, WeightSchedule
from vffasa.sim.sensors import Sensors

__all__ = ["FALL_TILT", "STATUS_CODES", "control_period", "simulate"]


def simulate(
    robot: Robot,
    controller: Controller,
    allocator: Allocator,
    scenario: Scenario,
    noise: str | float = "none",
    seed: int = 0,
    plant_robot: Robot | None = None,
    dt: float = 0.002,
    control_rate: float = 500.0,
    velocity: VelocitySource | str = VelocitySource.TRUE,
    velocity_cutoff: float = 20.0,
    mu: float = 0.5,
    ideal_contacts: bool = False,
    progress: Callable[[float], None] | None = None,
    observers: Sequence[Callable[[int, Run], None]] = (),
    branch: Brancher | None = None,
) -> Run:
    """Simulate one run of ``scenario``.

    Args:
        robot: The controller's model.
        controller: Produces û (eq. 6).
        allocator: Maps û to foot forces and torso torques.
        scenario: References, pushes and weight changes over time.
        noise: Noise level "none", "low", "high" (section IV) or a multiplier.
        seed: Seed of the noise.
        plant_robot: The plant's model (default: ``robot``, a perfect model).
        dt: Plant step [s].
        control_rate: Controller rate [Hz]; must divide 1/dt into whole steps.
        velocity: Where the controller's velocity comes from (:class:`VelocitySource`).
        velocity_cutoff: Cut-off of the filtered velocity [Hz].
        mu: Ground friction coefficient of the plant (true circular cone); a scenario's terrain
            brings its own.
        ideal_contacts: The ideal plant (:class:`RigidPlant` ``ideal=True``): every commanded
            foot force applied exactly, no slip, a foot may pull; ``mu`` unused by the plant.
        progress: Called with the completed fraction in [0, 1].
        observers: Called as ``observer(k, partial_run)`` every control tick (live viewers).
        branch: Branch the run into the continuations of its plan (:mod:`vffasa.sim.branch`;
            ``scenario`` is the plan's root scenario): this process returns the run of the leaf
            it ends as, :attr:`Brancher.node`.

    Returns:
        The run log (status "ok", "fell", "diverged", "unconverged" or "failed";
        :mod:`vffasa.sim.health`).
    """
    period = control_period(control_rate, dt)
    velocity = _velocity_source(velocity)
    plant_robot = plant_robot or robot
    mu = scenario.terrain.mu if scenario.terrain is not None else mu
    plant = RigidPlant(plant_robot, mu=mu, dt=dt, terrain=scenario.terrain, ideal=ideal_contacts)
    step = ControlStep(robot, controller, allocator)
    step.reset()
    sensors = Sensors(robot, NoiseModel(noise, seed), velocity, dt * period, velocity_cutoff)
    schedule = ContactSchedule(robot, scenario)
    schedule.start(plant)
    sensors.start(plant)
    n_steps = round(scenario.duration / dt)
    recorder = RunRecorder(robot, n_steps, plant_robot if scenario.gait is not None else None, dt)
    disturbance = _DisturbanceLog(controller, robot, plant_robot, recorder, dt * period)
    falls = FallDetector(robot.standing_height, scenario.terrain)
    reference, pushes = scenario.reference_function(robot), PushSchedule(scenario, plant_robot)
    weights = WeightSchedule(allocator.weights, scenario)
    fork_at = -1 if branch is None else branch.start(scenario, robot, plant_robot, weights.base)
    refs, pushed, first = _timelines(reference, pushes, dt, 0, fork_at, n_steps)
    nv, feet, nj = robot.nv, robot.foot_names, robot.n_torso
    command = (np.zeros(nv), np.zeros(6 + nj), np.zeros((len(feet), 3)), np.zeros(nj))
    actuated = command[2], command[3]
    end_status, message = "ok", ""
    with paused_gc():  # no collector pause on some tick (vffasa.sim.realtime)
        for k in range(n_steps):
            if k == fork_at and branch is not None:  # the continuations' futures start here
                scenario, (reference, pushes, weights), fork_at = branch.fork(k, allocator.weights)
                refs, pushed, first = _timelines(reference, pushes, dt, k, fork_at, n_steps)
            t = k * dt
            q, v = plant.q, plant.v
            if not (math.isfinite(sum(q.tolist())) and math.isfinite(sum(v.tolist()))):
                end_status, message = "diverged", f"non-finite state at t = {t:.3f} s"
                break
            ref = refs[k - first]  # the reference and pushes at t, evaluated for the run at once
            schedule.update(plant, t)
            w = weights.at(t)
            if k % period == 0:
                try:
                    out = step(*sensors.measure(plant), ref, w)
                except VFFASAError as exc:
                    end_status, message = "failed", f"t = {t:.3f} s: {exc}"
                    break
                forces = out.force_map(feet)
                actuated = sensors.actuate(forces, out.torso_torques)
                command = (out.u_hat, out.virtual_force.paper, forces, out.torso_torques)
                recorder.control_tick(k, out.status, out.compute_time)
                if disturbance.observer is not None:
                    disturbance.control_tick(out)
            external = pushed[k - first]
            applied = plant.step(actuated[0], actuated[1], external)
            if disturbance.observer is not None:
                disturbance.record(k, q, v, plant.v, external, applied.generalized, dt)
            up = recorder.record(k, t, q, v, ref, command, applied, plant, w)
            message = falls.check(q, up, t)
            if message:
                end_status = "fell"
                break
            if progress is not None and k % max(1, n_steps // 100) == 0:
                progress(k / n_steps)
            if observers and k % period == 0:
                for obs in observers:
                    obs(k, recorder.run())
    if progress is not None:
        progress(1.0)
    if branch is not None:  # it ended before some branch tick: so does every continuation
        scenario = branch.settle(allocator.weights)
    settings: dict[str, object] = {"noise": noise, "seed": seed, "dt": dt, "mu": mu}
    cutoff = velocity_cutoff if velocity is VelocitySource.FILTERED else None
    settings.update(control_rate=control_rate, velocity=velocity.value, velocity_cutoff=cutoff)
    settings["ideal_contacts"] = plant.ideal
    return _finish(recorder, step, robot, plant_robot, scenario, settings, end_status, message)


def _finish(
    recorder: RunRecorder,
    step: ControlStep,
    robot: Robot,
    plant_robot: Robot,
    scenario: Scenario,
    settings: dict[str, object],
    status: str,
    message: str,
) -> Run:
    """The run log with its metadata; a run that did not fall is first checked for sense.

    A run still "ok" ends ``diverged`` or ``unconverged`` when its state, effort or solver counts
    leave physical sense (:func:`vffasa.sim.health.assess`: counts and sizes, never clocks).
    """
    if status == "ok":
        controller = step.controller
        unconverged, solves = (
            getattr(controller, "unconverged", 0),
            getattr(controller, "solves", 0),
        )
        health = assess(recorder.run().arrays, robot.mass, STATUS_CODES, unconverged, solves)
        status, message = health.status, health.message
    return recorder.run(_metadata(robot, plant_robot, step, scenario, settings, status, message))


class _DisturbanceLog:
    """The disturbance observer's log: its estimate and what the simulator knows of d.

    With an observer it logs ``d_hat`` and the parts of d the simulator knows (``d_push``,
    ``d_model``, ``d_actuation``; :mod:`vffasa.sim.disturbance`), paper order, and sets the
    observer's period to the control period. Without one it does nothing.
    """

    def __init__(
        self,
        controller: Controller,
        robot: Robot,
        plant_robot: Robot,
        recorder: RunRecorder,
        control_dt: float,
    ) -> None:
        self.observer = controller.observer
        self.truth: DisturbanceTruth | None = None
        self.delivered: np.ndarray | None = None
        if self.observer is None:
            return
        self.observer.period = control_dt
        n = 6 + robot.n_torso
        rows = recorder.arrays["t"].shape[0]
        self.arrays = recorder.arrays
        self.arrays["d_hat"] = np.zeros((rows, n))
        if plant_robot.nv == robot.nv:
            self.truth = DisturbanceTruth(robot, plant_robot, self.observer.diagonal_inertia)
            for key in ("d_push", "d_model", "d_actuation"):
                self.arrays[key] = np.zeros((rows, n))
        self.d_hat = np.zeros(n)

    def control_tick(self, out: StepResult) -> None:
        if self.observer is not None:
            self.d_hat = self.observer.paper
            self.delivered = delivered_force(out.dynamics, out.allocation, self.observer.limits)

    def record(
        self,
        k: int,
        q: np.ndarray,
        v: np.ndarray,
        v_next: np.ndarray,
        external: Sequence[ExternalForce],
        generalized: np.ndarray | None,
        dt: float,
    ) -> None:
        if self.observer is None:
            return
        a = self.arrays
        a["d_hat"][k] = self.d_hat
        truth = self.truth
        if truth is not None:
            a["d_push"][k] = truth.push(q, external)
            a["d_model"][k] = truth.model_error(q, v, v_next, dt)
            if generalized is not None:
                a["d_actuation"][k] = truth.actuation(q, generalized, self.delivered)


def _timelines(
    reference: Callable[[float], Reference],
    pushes: PushSchedule,
    dt: float,
    start: int,
    fork_at: int,
    n_steps: int,
) -> tuple[Sequence[Reference], Sequence[Sequence[ExternalForce]], int]:
    """The reference and the pushes from step ``start`` to the next branch tick (−1: none).

    Returns:
        Both timelines (entry ``k - start`` is step ``k``'s) and ``start``.
    """
    stop = n_steps if fork_at < 0 else min(fork_at, n_steps)
    return reference_timeline(reference, dt, start, stop), pushes.timeline(dt, start, stop), start


def _velocity_source(velocity: VelocitySource | str) -> VelocitySource:
    try:
        return VelocitySource.parse(velocity)
    except OptionError as exc:
        raise ScenarioError(str(exc)) from None


def control_period(control_rate: float, dt: float) -> int:
    """Plant steps per control tick, ``1 / (control_rate dt)``.

    Raises:
        ScenarioError: The control rate does not divide the plant rate into whole steps.
    """
    ratio = 1.0 / (control_rate * dt)
    period = round(ratio)
    if period < 1 or abs(ratio - period) > 1e-9:
        raise ScenarioError(
            f"control rate {control_rate} Hz is not a whole divisor of the plant rate {1 / dt} Hz"
        )
    return period


def _metadata(
    robot: Robot,
    plant_robot: Robot,
    step: ControlStep,
    scenario: Scenario,
    settings: dict[str, object],
    status: str,
    message: str,
) -> dict[str, object]:
    """The run's metadata: models, parameters, scenario, settings, end status, versions."""
    metadata = run_metadata(robot, step, scenario, RigidPlant.name, status, message)
    metadata.update(settings, plant_robot=plant_robot.name, versions=package_versions())
    return metadata
