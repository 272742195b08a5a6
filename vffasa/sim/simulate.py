"""The closed loop: measure, control, allocate, apply — one run of a scenario.

Each plant step (``dt``, 0.002 s by default) the plant advances under the last command
(zero-order hold). At each control tick (``control_rate``, 500 Hz by default) the controller sees a
measurement of the state (with the noise of :mod:`vffasa.sim.noise`), the reference of the
scenario, the current weights; it returns û, the allocator maps û to foot forces and torso
torques, and the actuation noise is added. Metrics use the true state.

The run stops cleanly, with the log kept up to that point, when the robot falls (tilt beyond 45°,
or the base below a quarter of its standing height — 50 mm for the crocodile — once it has stood
up), when the state diverges (non-finite), or when allocation fails; the status says which.

A scenario with a terrain (:mod:`vffasa.sim.terrain`) sets the plant's μ, puts the feet on its
surface, gives the plant and the allocator each stance foot's terrain normal, measures the fall
height from the ground under the base and writes ``metadata["terrain"]`` in the viewer's format.
A scenario with a gait (:mod:`vffasa.sim.gait`) also sets the start pose, the stance set at each
step (a swing foot leaves it, its anchor follows the swing trajectory from where it lifted off,
and it touches down on its planned foothold) and the foot weights; its logs add ``com`` (N, 3),
the plant's true centre of mass [m].
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence

import numpy as np

from vffasa.allocation.base import AllocationStatus, Allocator
from vffasa.controllers.base import Controller
from vffasa.errors import ScenarioError, VFFASAError
from vffasa.observers.limits import delivered_force
from vffasa.robot import Robot
from vffasa.sim.disturbance import DisturbanceTruth
from vffasa.sim.gait import CrawlPlan
from vffasa.sim.log import Run, package_versions
from vffasa.sim.noise import NoiseModel, VelocityFilter
from vffasa.sim.plant import ExternalForce, Plant
from vffasa.sim.scenarios import Push, Scenario, WeightRamp
from vffasa.sim.terrain import Terrain
from vffasa.state import base_rotation, paper_configuration, paper_from_pinocchio, state_names

__all__ = ["STATUS_CODES", "simulate"]

#: Allocation status ↔ the integer code stored in logs (-1: no control tick at that sample).
STATUS_CODES: tuple[str, ...] = tuple(s.value for s in AllocationStatus)

#: Tilt of the base [rad] beyond which the robot has fallen.
FALL_TILT = math.radians(45.0)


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
    velocity: str = "true",
    velocity_cutoff: float = 20.0,
    mu: float = 0.5,
    progress: Callable[[float], None] | None = None,
    observers: Sequence[Callable[[int, Run], None]] = (),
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
        velocity: Where the controller's velocity comes from: "true" (the plant's velocity) or
            "filtered" (backward difference of noisy positions, first-order low-pass).
        velocity_cutoff: Cut-off of the "filtered" velocity [Hz].
        mu: Ground friction coefficient of the plant (true circular cone).
        progress: Called with the completed fraction in [0, 1].
        observers: Called as ``observer(k, partial_run)`` every control tick (live viewers).

    Returns:
        The run log (status "ok", "fell", "diverged" or "failed").
    """
    if velocity not in ("true", "filtered"):
        raise ScenarioError(f"velocity source {velocity!r}: expected 'true' or 'filtered'")
    ratio = 1.0 / (control_rate * dt)
    period = round(ratio)
    if period < 1 or abs(ratio - period) > 1e-9:
        raise ScenarioError(
            f"control rate {control_rate} Hz is not a whole divisor of the plant rate {1 / dt} Hz"
        )
    plant_robot = plant_robot or robot
    terrain, gait = scenario.terrain, scenario.gait
    if terrain is not None:
        mu = terrain.mu
    plant = Plant(plant_robot, mu=mu, dt=dt)
    noise_model = NoiseModel(noise, seed)
    vfilter = VelocityFilter(robot.model, dt * period, velocity_cutoff)
    controller.reset()
    allocator.reset()
    base_weights = allocator.weights.copy()

    n_steps = round(scenario.duration / dt)
    n_feet, nj, nv = len(robot.feet), robot.n_torso, robot.nv
    n = 6 + nj
    feet = robot.foot_names

    q0 = robot.standing_configuration(scenario.start_height)
    anchors0 = robot.nominal_foot_positions()  # on the ground plane z = 0
    normals0 = None
    if gait is not None:
        q0 = gait.initial_configuration()
        anchors0 = gait.initial_anchors.copy()
    if terrain is not None:
        anchors0 = np.array([terrain.on_surface(a[:2]) for a in anchors0])
        normals0 = terrain.normals(anchors0)
    plant.reset(q0, np.zeros(nv), anchors0, normals=normals0)
    liftoff_anchor = anchors0.copy()
    vfilter.reset(q0, np.zeros(nv))

    push_targets: dict[str | None, tuple[int, np.ndarray]] = {}

    def push_forces(t: float) -> list[ExternalForce]:
        out = []
        for p in scenario.pushes_at(t):
            key = p.link
            if key not in push_targets:
                link = p.link or plant_robot.model.frames[2].name
                joint, com = plant_robot.link_com(link)
                push_targets[key] = (joint, com)
            joint, com = push_targets[key]
            point = com if p.point is None else np.asarray(p.point, dtype=float)
            out.append(ExternalForce(joint, point, np.asarray(p.force, dtype=float)))
        return out

    logs: dict[str, np.ndarray] = {
        "t": np.zeros(n_steps),
        "q": np.zeros((n_steps, robot.nq)),
        "v": np.zeros((n_steps, nv)),
        "x": np.zeros((n_steps, n)),
        "xd": np.zeros((n_steps, n)),
        "x_ref": np.zeros((n_steps, n)),
        "xd_ref": np.zeros((n_steps, n)),
        "u_hat": np.zeros((n_steps, nv)),
        "u_hat_paper": np.zeros((n_steps, n)),
        "forces_cmd": np.zeros((n_steps, n_feet, 3)),
        "torques_cmd": np.zeros((n_steps, nj)),
        "forces": np.zeros((n_steps, n_feet, 3)),
        "torques": np.zeros((n_steps, nj)),
        "status": np.full(n_steps, -1, dtype=np.int8),
        "slip": np.zeros((n_steps, n_feet), dtype=bool),
        "stance": np.ones((n_steps, n_feet), dtype=bool),
        "anchors": np.zeros((n_steps, n_feet, 3)),
        "weights": np.ones((n_steps, n_feet + nj)),
        "step_time": np.full(n_steps, np.nan),
    }
    if gait is not None:
        logs["com"] = np.zeros((n_steps, 3))
    # A disturbance observer: its estimate d̂ and the parts of d the simulator knows, paper order.
    observer = controller.observer
    truth = None
    if observer is not None:
        logs["d_hat"] = np.zeros((n_steps, n))
        if plant_robot.nv == nv:
            truth = DisturbanceTruth(robot, plant_robot, observer.diagonal_inertia)
            logs["d_push"] = np.zeros((n_steps, n))
            logs["d_model"] = np.zeros((n_steps, n))
            logs["d_actuation"] = np.zeros((n_steps, n))
    delivered: np.ndarray | None = None
    d_hat_paper = np.zeros(n)
    control_dt = dt * period
    forces_cmd = np.zeros((n_feet, 3))
    torques_cmd = np.zeros(nj)
    forces_act, torques_act = forces_cmd, torques_cmd
    u_hat = np.zeros(nv)
    u_paper = np.zeros(n)
    status_code = -1
    end_status, message = "ok", ""
    stood = False
    h_nominal = robot.standing_height
    steps_done = 0
    report_every = max(1, n_steps // 100)
    run = Run(logs, {})

    # Per-run constants, hoisted out of the loop (the loop is Python-overhead bound).
    reference = scenario.reference_function(robot)
    weight_schedule = gait is not None or bool(scenario.of(WeightRamp))
    push_windows = [(p.start, p.end) for p in scenario.of(Push)]
    status_index = {code: i for i, code in enumerate(STATUS_CODES)}
    cos_fall = math.cos(FALL_TILT)
    stand_height, fall_height = 0.5 * h_nominal, 0.25 * h_nominal
    filtered = velocity == "filtered"
    weights_row = np.ones(n_feet + nj)
    log_t, log_q, log_v, log_x, log_xd = logs["t"], logs["q"], logs["v"], logs["x"], logs["xd"]
    log_x_ref, log_xd_ref = logs["x_ref"], logs["xd_ref"]
    log_u_hat, log_u_paper = logs["u_hat"], logs["u_hat_paper"]
    log_forces_cmd, log_torques_cmd = logs["forces_cmd"], logs["torques_cmd"]
    log_forces, log_torques = logs["forces"], logs["torques"]
    log_status, log_slip, log_stance = logs["status"], logs["slip"], logs["stance"]
    log_anchors, log_weights, log_step_time = logs["anchors"], logs["weights"], logs["step_time"]
    log_com = logs.get("com")

    for k in range(n_steps):
        t = k * dt
        q, v = plant.q, plant.v
        if not (np.isfinite(q).all() and np.isfinite(v).all()):
            end_status, message = "diverged", f"non-finite state at t = {t:.3f} s"
            break
        ref = reference(t)
        if gait is not None:
            _gait_contacts(plant, gait, terrain, t, liftoff_anchor)
        control = k % period == 0
        if control:
            if weight_schedule:
                for target, w in scenario.weights_at(t).items():
                    if target == "torso":
                        allocator.weights.set_torso((base_weights.torso * w).tolist())
                    else:
                        allocator.weights.set_foot(target, (base_weights.feet[target] * w).tolist())
            q_meas = noise_model.measure_configuration(q)
            v_meas = vfilter.update(q_meas) if filtered else v
            stance_mask = plant.stance
            stance = [f for f, s in zip(feet, stance_mask.tolist(), strict=True) if s]
            foot_meas = noise_model.measure_feet(plant.anchors[stance_mask])
            t0 = time.perf_counter()
            try:
                dyn = robot.dynamics(q_meas, v_meas, stance=stance, foot_positions=foot_meas)
                if observer is not None:  # B̂u delivered at the previous tick (never û)
                    d_hat_paper = controller.observe(dyn, delivered, control_dt).paper  # type: ignore[union-attr]
                vf = controller.virtual_force(dyn, ref)
                if terrain is None:
                    alloc = allocator.allocate(dyn, vf.u_hat)
                else:
                    alloc = allocator.allocate(dyn, vf.u_hat, normals=plant.normals[stance_mask])
            except VFFASAError as exc:
                end_status, message = "failed", f"t = {t:.3f} s: {exc}"
                break
            elapsed = time.perf_counter() - t0
            if observer is not None:  # what the contacts can transmit of u (pinv: projected)
                delivered = delivered_force(dyn, alloc, observer.limits)
            u_hat, u_paper = vf.u_hat, vf.paper
            forces_cmd = alloc.force_map(feet)
            torques_cmd = alloc.torques
            status_code = status_index[alloc.status.value]
            forces_act, torques_act = noise_model.actuate(forces_cmd, torques_cmd)
            log_step_time[k] = elapsed
            # The weights change only here (the ramps above, or the allocator itself).
            w_all = allocator.weights
            weights_row[:n_feet] = [w_all.feet[f][2] for f in feet]
            weights_row[n_feet:] = w_all.torso
        pushes: Sequence[ExternalForce] = ()
        for start, end in push_windows:
            if start <= t < end:
                pushes = push_forces(t)
                break
        step = plant.step(forces_act, torques_act, pushes)
        if truth is not None:
            logs["d_push"][k] = truth.push(q, pushes)
            logs["d_model"][k] = truth.model_error(q, v, plant.v, dt)
            if step.generalized is not None:
                logs["d_actuation"][k] = truth.actuation(q, step.generalized, delivered)
        if observer is not None:
            logs["d_hat"][k] = d_hat_paper
        if terrain is not None and step.slipping.any():
            # A sliding foot stays on the ground and takes the normal of where it is.
            for i in np.nonzero(step.slipping)[0]:
                plant.anchors[i] = terrain.on_surface(plant.anchors[i][:2])
                plant.normals[i] = terrain.normal(*plant.anchors[i][:2])

        R = base_rotation(q)  # once per step: the logged state, its rate and the fall check
        log_t[k] = t
        log_q[k] = q
        log_v[k] = v
        log_x[k] = paper_configuration(q, R)
        log_xd[k] = paper_from_pinocchio(R, v)
        log_x_ref[k] = ref.q
        log_xd_ref[k] = ref.v
        log_u_hat[k] = u_hat
        log_u_paper[k] = u_paper
        log_forces_cmd[k] = forces_cmd
        log_torques_cmd[k] = torques_cmd
        log_forces[k] = step.forces
        log_torques[k] = step.torques
        log_status[k] = status_code
        log_slip[k] = step.slipping
        log_stance[k] = plant.stance
        log_anchors[k] = plant.anchors
        if log_com is not None:
            log_com[k] = plant_robot.center_of_mass(q)
        log_weights[k] = weights_row
        steps_done = k + 1

        if R[2, 2] < cos_fall:
            end_status, message = "fell", f"base tilted beyond 45° at t = {t:.3f} s"
            break
        height = q[2] if terrain is None else q[2] - terrain.height(q[0], q[1])
        if height > stand_height:
            stood = True
        elif stood and height < fall_height:
            end_status = "fell"
            message = f"base dropped below {0.25 * h_nominal * 1e3:.0f} mm at t = {t:.3f} s"
            break
        if progress is not None and k % report_every == 0:
            progress(k / n_steps)
        if observers and control:
            run.arrays = {name: arr[: k + 1] for name, arr in logs.items()}
            for obs in observers:
                obs(k, run)

    if progress is not None:
        progress(1.0)
    arrays = {name: arr[:steps_done] for name, arr in logs.items()}
    metadata: dict[str, object] = {
        "robot": robot.name,
        "urdf": str(robot.urdf_path),
        "plant_robot": plant_robot.name,
        "torso_joints": list(robot.torso_joints),
        "foot_names": list(feet),
        "feet": {f.name: f.frame for f in robot.feet},
        "reference_q": robot.reference_configuration[7:].tolist(),
        "state_names": list(state_names(robot.torso_joints)),
        "standing_height": h_nominal,
        "mass": robot.mass,
        "controller": controller.parameters(),
        "allocator": allocator.parameters(),
        "scenario": scenario.describe(),
        "noise": noise,
        "seed": seed,
        "dt": dt,
        "control_rate": control_rate,
        "velocity": velocity,
        "velocity_cutoff": velocity_cutoff if velocity == "filtered" else None,
        "mu": mu,
        "status": end_status,
        "message": message,
        "status_codes": list(STATUS_CODES),
        "versions": package_versions(),
    }
    if terrain is not None:
        metadata["terrain"] = terrain.describe()
    allocator.weights = base_weights
    return Run(arrays, metadata)


def _gait_contacts(
    plant: Plant, gait: CrawlPlan, terrain: Terrain | None, t: float, liftoff: np.ndarray
) -> None:
    """Set the plant's stance set, swing anchors and touchdown points from the gait at ``t``."""
    stance = gait.stance_at(t)
    for i in range(plant.n_feet):
        was = bool(plant.stance[i])
        if was and not stance[i]:
            liftoff[i] = plant.anchors[i]
        if not stance[i]:
            plant.anchors[i] = gait.swing_position(i, t, start=liftoff[i])
        elif not was:
            plant.anchors[i] = gait.ground_point(i, t)
            if terrain is not None:
                plant.normals[i] = terrain.normal(*plant.anchors[i][:2])
    plant.stance = stance
