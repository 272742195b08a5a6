"""The closed loop on MuJoCo: measure, control, allocate, map to joints, step the full body.

:func:`simulate_mujoco` runs a :class:`~vffasa.sim.scenarios.Scenario` with the same controller,
allocator, noise and run-log format as :func:`vffasa.sim.simulate`, on
:class:`~vffasa.sim.mujoco_plant.MuJoCoPlant`. Each step (``dt`` = MuJoCo's timestep, the
controller at every step):

1. MuJoCo's state → Pinocchio's full model (:mod:`vffasa.sim.mujoco_state`), with the measurement
   noise of :mod:`vffasa.sim.noise` on the base, the torso angles and the stance feet's positions;
2. the stance set the allocator sees: the feet MuJoCo has in contact, minus a planned swing foot
   in the first half of its swing (it is lifting off); a foot that touches down early enters it,
   one that lands late stays out of it until it touches (its leg reaching 10 mm below the
   foothold), and a foot that leaves the ground at the end of its unload ramp is held where it
   last touched until its swing starts. When it is empty (the robot jumped or
   bounced) nothing is allocated and every leg reaches for where its foot last touched;
3. reduced model (base + torso, legs locked) → ``controller.virtual_force`` →
   ``allocator.allocate`` (with MuJoCo's contact normals), plus actuation noise on forces and
   torso torques as the rigid path adds it;
4. :class:`vffasa.leg_control.LegController` maps the foot forces, torso torques and swing
   targets to every joint's torque; MuJoCo clips them at the effort limits and steps.

The reference and the pushes are read by step index from the timelines
:func:`vffasa.sim.simulate` reads (evaluated for the whole run at once; a crawl, whose start is
off the dt grid, evaluates them at each step's time when the step reads them).

The log has the arrays of :func:`vffasa.sim.simulate` (``forces`` are MuJoCo's measured contact
forces, ``anchors`` the measured foot positions, ``slip`` MuJoCo's slipping feet), plus
``joint_torques`` (N, nv_full − 6) [N m] (after clipping), ``joint_saturated`` (N, nv_full − 6),
``slip_distance`` (N, n_feet) [m] (cumulative), ``in_contact`` (N, n_feet), ``q_full``
(N, nq_full), ``v_full`` and ``a_full`` (N, nv_full) (the full model's state at the start of each
step and the acceleration MuJoCo integrated over it, in Pinocchio's coordinates; ``a_full`` is
filled when the run ends, so live observers see zeros), ``leg_time``
(N,) [s] (the leg layer's share of ``step_time``) and ``mj_time`` (N,) [s] (one ``mj_step``;
these clocks and ``step_time`` are also written when the run ends);
``metadata["plant"] = "mujoco"``.

Start: MuJoCo cannot start a body with legs with its torso in the ground, so a scenario whose start
height is below ``min_start_fraction`` × the standing height (the paper's stand-up from 0 mm)
starts from that fraction instead (the reference rises from there); a crawl starts at the first
instant its planned stand-up reaches that height (the log's time starts there). The legs are put
on the ground by inverse kinematics. ``metadata["start_height"]`` records it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import replace
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from vffasa.allocation.base import Allocator
from vffasa.control_step import ControlStep
from vffasa.controllers.base import Controller, Reference
from vffasa.errors import VFFASAError
from vffasa.leg_control import LegController, LegGains, SwingTarget
from vffasa.measurement import MeasuredState
from vffasa.robot import Robot
from vffasa.sim.falls import FallDetector
from vffasa.sim.gait import CrawlPlan
from vffasa.sim.log import Run, package_versions
from vffasa.sim.mujoco_model import MuJoCoSettings
from vffasa.sim.mujoco_plant import MuJoCoPlant
from vffasa.sim.noise import NoiseModel
from vffasa.sim.plant import ExternalForce, PlantStep
from vffasa.sim.realtime import paused_gc
from vffasa.sim.recorder import RunRecorder, run_metadata
from vffasa.sim.scenario_reference import AtTimes, reference_timeline
from vffasa.sim.scenarios import Scenario
from vffasa.sim.schedules import PushSchedule, WeightSchedule

__all__ = ["mujoco_scenario", "simulate_mujoco"]


def mujoco_scenario(robot: Robot, scenario: Scenario, min_start_fraction: float = 0.8) -> Scenario:
    """The scenario with its start height raised to what a body with legs can start from."""
    h0 = max(float(scenario.start_height), min_start_fraction * robot.standing_height)
    if scenario.gait is not None or h0 == scenario.start_height:
        return scenario
    return replace(scenario, start_height=h0)


def simulate_mujoco(
    robot: Robot,
    controller: Controller,
    allocator: Allocator,
    scenario: Scenario,
    noise: str | float = "none",
    seed: int = 0,
    mu: float = 0.5,
    settings: MuJoCoSettings | None = None,
    gains: LegGains | None = None,
    min_start_fraction: float = 0.8,
    progress: Callable[[float], None] | None = None,
    observers: Sequence[Callable[[int, Run], None]] = (),
) -> Run:
    """Simulate one run of ``scenario`` on MuJoCo (module docstring).

    Args:
        robot: The controller's model; its URDF (with legs) is MuJoCo's model.
        controller: Produces û.
        allocator: Maps û to foot forces and torso torques.
        scenario: References, pushes, weight changes, gait, terrain.
        noise: Noise level "none", "low", "high" or a multiplier.
        seed: Seed of the noise.
        mu: Ground friction (a scenario's terrain overrides it).
        settings: MuJoCo solver options (timestep = the plant step; the controller runs every
            step).
        gains: Leg layer gains.
        min_start_fraction: Lowest start height as a fraction of the standing height.
        progress: Called with the completed fraction in [0, 1].
        observers: Called as ``observer(k, partial_run)`` every step (live viewers).

    Returns:
        The run log (status "ok", "fell", "diverged" or "failed").

    Raises:
        MuJoCoModelError: MuJoCo refuses the robot's URDF.
        URDFError: The URDF has no legs.
        ScenarioError: Feet that cannot reach the ground at the start.
    """
    terrain, gait = scenario.terrain, scenario.gait
    if terrain is not None:
        mu = terrain.mu
    scenario = mujoco_scenario(robot, scenario, min_start_fraction)
    plant = MuJoCoPlant(robot, terrain, mu, settings)
    legs = LegController(robot, gains)
    step = ControlStep(robot, controller, allocator)
    step.reset()
    dt = plant.dt
    noise_model = NoiseModel(noise, seed)
    feet = robot.foot_names
    n_feet, nj, nv = len(feet), robot.n_torso, robot.nv
    full = robot.full_model
    n_joints = full.nv - 6

    t_start = 0.0
    if gait is not None:
        t_start = _gait_start(gait, min_start_fraction * robot.standing_height)
        q0 = gait.configuration(t_start)
        anchors0 = gait.initial_anchors.copy()
    else:
        q0 = robot.standing_configuration(scenario.start_height)
        anchors0 = robot.nominal_foot_positions()
    if terrain is not None:
        anchors0 = np.array([terrain.on_surface(a[:2]) for a in anchors0])
    plant.reset(q0, anchors0)
    liftoff = plant.contacts.positions.copy()
    last_contact = plant.contacts.positions.copy()

    n_steps = round((scenario.duration - t_start) / dt)
    recorder = RunRecorder(robot, n_steps, robot if gait is not None else None)
    extra = {
        "joint_torques": np.zeros((n_steps, n_joints)),
        "joint_saturated": np.zeros((n_steps, n_joints), dtype=bool),
        "slip_distance": np.zeros((n_steps, n_feet)),
        "in_contact": np.zeros((n_steps, n_feet), dtype=bool),
        "q_full": np.zeros((n_steps, full.nq)),
        "v_full": np.zeros((n_steps, full.nv)),
        "a_full": np.zeros((n_steps, full.nv)),
        "leg_time": np.full(n_steps, np.nan),
        "mj_time": np.full(n_steps, np.nan),
    }
    recorder.arrays.update(extra)
    logs = recorder.arrays
    observer = controller.observer
    if observer is not None:  # the controller runs every plant step; log its estimate d̂
        observer.period = dt
        logs["d_hat"] = np.zeros((n_steps, 6 + nj))
    if gait is not None:
        recorder.com_of = None  # the full model's CoM is logged below instead of the reduced one
        logs["com"] = np.zeros((n_steps, 3))
    falls = FallDetector(robot.standing_height, terrain)
    falls.stood = scenario.start_height > falls.stand_height
    times = (t_start + np.arange(n_steps) * dt).tolist()  # t_start + k dt, as floats
    reference, pushes = scenario.reference_function(robot), PushSchedule(scenario, robot)
    refs, pushed = _timelines(reference, pushes, dt, t_start, times)
    weights = WeightSchedule(allocator.weights, scenario)
    push_joint = {
        j: (None if j <= 1 else str(robot.model.names[j])) for j in range(robot.model.njoints)
    }
    torso_v_full = np.array(
        [full.joints[full.getJointId(jn)].idx_v for jn in robot.torso_joints], dtype=int
    )
    com_data = full.createData()
    planned_swing_start = np.full(n_feet, np.nan)
    landing = np.zeros(n_feet, dtype=bool)  # swung and not yet touched down
    zero3 = np.zeros(3)
    command = (np.zeros(nv), np.zeros(6 + nj), np.zeros((n_feet, 3)), np.zeros(nj))
    end_status, message = "ok", ""
    report_every = max(1, n_steps // 100)
    smap = plant.map
    torso_out = torso_v_full - 6
    log_step_time, log_leg_time, log_mj_time = (
        logs[n] for n in ("step_time", "leg_time", "mj_time")
    )
    log_tau, log_sat, log_slip = (
        logs[n] for n in ("joint_torques", "joint_saturated", "slip_distance")
    )
    log_rot = np.zeros((n_steps, 3, 3))
    qacc = plant.data.qacc  # a view of MuJoCo's buffer, valid as long as plant.data
    log_contact, log_q, log_v, log_a = (
        logs[n] for n in ("in_contact", "q_full", "v_full", "a_full")
    )

    # The clocks of each step, written into their columns when the run ends.
    step_times: list[float] = []
    leg_times: list[float] = []
    mj_times: list[float] = []
    with paused_gc():  # no collector pause on some tick (vffasa.sim.realtime)
        for k, t in enumerate(times):
            contacts = plant.contacts
            np.copyto(last_contact, contacts.positions, where=contacts.in_contact[:, None])
            q_true, v_true = plant.state()
            R_true = smap.rotation  # ^wR_b of (q_true, v_true)
            # q · q + v · v is NaN or +inf for a NaN or ±inf entry (no floating-point flag); a
            # finite state that overflows it takes the exact test.
            if not math.isfinite(q_true.dot(q_true) + v_true.dot(v_true)) and not (
                np.isfinite(q_true).all() and np.isfinite(v_true).all()
            ):
                end_status, message = "diverged", f"non-finite state at t = {t:.3f} s"
                break
            ref = refs[k]  # the reference and pushes at t, evaluated for the run at once
            w = weights.at(t)
            # Which feet the allocator sees: in contact, and not lifting off by plan.
            stance = contacts.in_contact.copy()
            swing: dict[int, SwingTarget] = {}
            if gait is not None:
                planned = gait.stance_at(t)
                for i in range(n_feet):
                    if planned[i]:
                        planned_swing_start[i] = np.nan
                        if stance[i]:
                            landing[i] = False
                        elif landing[i]:  # a late touchdown: reach down to the foothold
                            p = gait.ground_point(i, t) - 0.01 * contacts.normals[i]
                            swing[i] = SwingTarget(p, zero3, zero3)
                        else:  # unloaded before its swing and off the ground: hold it there
                            swing[i] = SwingTarget(last_contact[i], zero3, zero3)
                        continue
                    landing[i] = True
                    if math.isnan(planned_swing_start[i]):
                        planned_swing_start[i] = t
                        liftoff[i] = contacts.positions[i]
                    if t < planned_swing_start[i] + 0.5 * gait.t_swing:  # still lifting off
                        stance[i] = False
                    swing[i] = _swing_target(gait, i, t, liftoff[i])
            t0 = time.perf_counter()
            meas, q_meas, v_meas = smap.measure_arrays(
                plant.data, q_true, v_true, stance, contacts.normals, noise_model
            )
            state = MeasuredState.from_arrays(
                smap.reduced_configuration(q_meas),
                smap.reduced_velocity(v_meas),
                robot.torso_joints,
            )
            try:
                if meas.stance:
                    out = step(state, meas, ref, w)
                    forces_cmd = out.force_map(feet)
                    torques_cmd = out.torso_torques
                    command = (out.u_hat, out.virtual_force.paper, forces_cmd, torques_cmd)
                    recorder.control_tick(k, out.status, 0.0)
                    if observer is not None:
                        logs["d_hat"][k] = observer.paper
                else:  # airborne (a jump, a bounce): nothing to allocate; the legs reach down
                    forces_cmd = np.zeros((n_feet, 3))
                    torques_cmd = np.zeros(nj)
                    command = (command[0], command[1], forces_cmd, torques_cmd)
                    for i in range(n_feet):
                        if i not in swing:
                            swing[i] = SwingTarget(last_contact[i], zero3, zero3)
                forces_act, torques_act = noise_model.actuate(forces_cmd, torques_cmd)
                t1 = time.perf_counter()
                cmd = legs.command(q_meas, v_meas, stance, forces_act, torques_act, swing)
            except VFFASAError as exc:
                end_status, message = "failed", f"t = {t:.3f} s: {exc}"
                break
            t2 = time.perf_counter()
            for push in pushed[k]:
                plant.push(push_joint[push.joint_id], push.local_point, push.force)
            try:
                contacts_next = plant.step(cmd.torques)
            except VFFASAError as exc:
                end_status, message = "failed", f"t = {t:.3f} s: {exc}"
                break
            applied = plant.applied_torques()
            q_red_true = smap.reduced_configuration(q_true)
            v_red_true = smap.reduced_velocity(v_true)
            R = recorder.record(
                k,
                t,
                q_red_true,
                v_red_true,
                ref,
                command,
                PlantStep(
                    contacts_next.forces,
                    applied[torso_out],
                    contacts_next.slipping,
                    cmd.saturated[torso_out],
                ),
                _Feet(stance, contacts.positions),
                w,
            )
            step_times.append(t2 - t0)
            leg_times.append(t2 - t1)
            mj_times.append(plant.last_step_time)
            log_tau[k] = applied
            log_sat[k] = cmd.saturated
            log_slip[k] = plant.slip_distance
            log_contact[k] = contacts_next.in_contact
            log_q[k] = q_true
            log_v[k] = v_true
            # MuJoCo's qacc of this step and the orientation it was computed at (qpos has moved
            # on): mapped to Pinocchio's v̇ for every step at once after the loop.
            log_a[k] = qacc
            log_rot[k] = R_true
            if gait is not None:
                logs["com"][k] = pin.centerOfMass(full, com_data, q_true)
            message = falls.check(q_red_true, R, t)
            if message:
                end_status = "fell"
                break
            if progress is not None and k % report_every == 0:
                progress(k / n_steps)
            if observers:
                for obs in observers:
                    obs(k, recorder.run())
    if progress is not None:
        progress(1.0)
    done = recorder.steps
    for column, clocks in ((log_step_time, step_times), (log_leg_time, leg_times)):
        column[: len(clocks)] = clocks
    log_mj_time[: len(mj_times)] = mj_times
    log_a[:done] = smap.accelerations_to_pinocchio(log_a[:done], log_v[:done], log_rot[:done])
    return recorder.run(
        _metadata(robot, step, scenario, plant, legs, noise, seed, dt, mu, end_status, message)
    )


def _timelines(
    reference: Callable[[float], Reference],
    pushes: PushSchedule,
    dt: float,
    t_start: float,
    times: Sequence[float],
) -> tuple[Sequence[Reference], Sequence[Sequence[ExternalForce]]]:
    """The reference and the pushes of every step ``k``, at ``times[k]`` = t_start + k dt [s].

    A run that starts at 0 (every scenario without a gait) reads the timelines
    :func:`vffasa.sim.simulate` reads (:func:`vffasa.sim.scenario_reference.reference_timeline`,
    :meth:`PushSchedule.timeline`: evaluated for the whole run at once, the values of
    ``reference(k dt)`` and ``pushes.at(k dt)`` bit for bit, and 0 + k dt is k dt). A crawl starts
    at its stand-up's first instant at the start height, not on the dt grid, so its times are
    not k dt: both are evaluated at ``times[k]`` when step ``k`` reads them, as before.
    """
    if t_start == 0.0:
        n = len(times)
        return reference_timeline(reference, dt, 0, n), pushes.timeline(dt, 0, n)
    return AtTimes(reference, times), AtTimes(pushes.at, times)


def _gait_start(gait: CrawlPlan, height: float) -> float:
    """First time [s] (1-ms grid) at which the planned base is ``height`` above the ground."""
    t, end = 0.0, gait.params.stand_time
    while t < end:
        q = gait.configuration(t)
        if q[2] - gait.terrain.height(q[0], q[1]) >= height:
            return t
        t += 1e-3
    return end


class _Feet(NamedTuple):
    """The stance set the allocator saw and the measured foot points, for the recorder."""

    stance: np.ndarray
    anchors: np.ndarray


def _metadata(
    robot: Robot,
    step: ControlStep,
    scenario: Scenario,
    plant: MuJoCoPlant,
    legs: LegController,
    noise: str | float,
    seed: int,
    dt: float,
    mu: float,
    status: str,
    message: str,
) -> dict[str, object]:
    metadata = run_metadata(robot, step, scenario, plant.name, status, message)
    metadata.update(
        {
            "plant_robot": robot.name,
            "full_joint_names": list(plant.map.joint_names),
            "start_height": scenario.start_height,
            "noise": noise,
            "seed": seed,
            "dt": dt,
            "control_rate": 1.0 / dt,
            "velocity": "true",
            "velocity_cutoff": None,
            "mu": mu,
            "mujoco": {
                "settings": {f: getattr(plant.mj.settings, f) for f in MuJoCoSettings.__slots__},
                "ground_offset": plant.mj.ground_offset,
                "dropped_inertials": list(plant.mj.dropped_inertials),
            },
            "leg_gains": {f: getattr(legs.gains, f) for f in LegGains.__slots__},
            "versions": {**package_versions(), "mujoco": _mujoco_version()},
        }
    )
    return metadata


def _mujoco_version() -> str:
    import mujoco

    return str(mujoco.__version__)


def _swing_target(
    gait: CrawlPlan, i: int, t: float, start: np.ndarray, h: float = 1e-3
) -> SwingTarget:
    """The gait's swing point of foot ``i`` at ``t`` with forward-difference rates.

    Forward differences stay inside the swing: at lift-off the planned point jumps from the
    planned foothold to where the foot really was (``start``), and a central difference across
    that step would ask for an acceleration of thousands of m/s².
    """
    f = gait.swing_position
    p0, p1, p2 = f(i, t, start=start), f(i, t + h, start=start), f(i, t + 2 * h, start=start)
    return SwingTarget(p0, (4 * p1 - 3 * p0 - p2) / (2 * h), (p2 - 2 * p1 + p0) / (h * h))
