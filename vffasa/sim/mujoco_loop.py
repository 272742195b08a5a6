"""The closed loop on MuJoCo: measure, control, allocate, map to joints, step the full body.

:func:`simulate_mujoco` runs a :class:`~vffasa.sim.scenarios.Scenario` with the same controller,
allocator, noise and run-log format as :func:`vffasa.sim.simulate`, on
:class:`~vffasa.sim.mujoco_plant.MuJoCoPlant`. Each step (``dt`` = MuJoCo's timestep, the
controller at every step):

1. MuJoCo's state → Pinocchio's full model (:mod:`vffasa.sim.mujoco_state`), with the measurement
   noise of :mod:`vffasa.sim.noise` on the base, the torso angles and the stance feet's positions;
2. the stance set the allocator sees: the feet MuJoCo has in contact, minus a planned swing foot
   in the first half of its swing (it is lifting off); a foot that touches down early enters it,
   one that lands late stays out of it until it touches. When it is empty (the robot jumped or
   bounced) nothing is allocated and every leg reaches for where its foot last touched;
3. reduced model (base + torso, legs locked) → ``controller.virtual_force`` →
   ``allocator.allocate`` (with MuJoCo's contact normals), plus actuation noise on forces and
   torso torques as the rigid path adds it;
4. :class:`vffasa.leg_control.LegController` maps the foot forces, torso torques and swing
   targets to every joint's torque; MuJoCo clips them at the effort limits and steps.

The log has the arrays of :func:`vffasa.sim.simulate` (``forces`` are MuJoCo's measured contact
forces, ``anchors`` the measured foot positions, ``slip`` MuJoCo's slipping feet), plus
``joint_torques`` (N, nv_full − 6) [N m] (after clipping), ``joint_saturated`` (N, nv_full − 6),
``slip_distance`` (N, n_feet) [m] (cumulative), ``in_contact`` (N, n_feet), ``q_full``
(N, nq_full), ``v_full`` and ``a_full`` (N, nv_full) (the full model's state at the start of each
step and the acceleration MuJoCo integrated over it, in Pinocchio's coordinates), ``leg_time``
(N,) [s] (the leg layer's share of ``step_time``) and ``mj_time`` (N,) [s] (one ``mj_step``);
``metadata["plant"] = "mujoco"``.

Start: MuJoCo cannot start a body with legs with its torso in the ground, so a scenario whose start
height is below ``min_start_fraction`` × the standing height (the paper's stand-up from 0 mm)
starts from that fraction instead (the reference rises from there); the legs are put on the
ground by inverse kinematics. ``metadata["start_height"]`` records it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from vffasa.allocation.base import Allocator
from vffasa.controllers.base import Controller
from vffasa.errors import VFFASAError
from vffasa.leg_control import LegController, LegGains, SwingTarget
from vffasa.robot import Robot
from vffasa.sim.log import Run, package_versions
from vffasa.sim.mujoco_model import MuJoCoSettings
from vffasa.sim.mujoco_plant import MuJoCoPlant
from vffasa.sim.noise import NoiseModel
from vffasa.sim.scenarios import Push, Scenario, WeightRamp
from vffasa.sim.simulate import FALL_TILT, STATUS_CODES
from vffasa.state import base_rotation, paper_configuration, paper_from_pinocchio, state_names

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
        settings: MuJoCo solver options (timestep = the plant step).
        gains: Leg layer gains.
        min_start_fraction: Lowest start height as a fraction of the standing height.
        progress: Called with the completed fraction in [0, 1].

    Returns:
        The run log (status "ok", "fell", "diverged" or "failed").
    """
    terrain, gait = scenario.terrain, scenario.gait
    if terrain is not None:
        mu = terrain.mu
    scenario = mujoco_scenario(robot, scenario, min_start_fraction)
    plant = MuJoCoPlant(robot, terrain, mu, settings)
    legs = LegController(robot, gains)
    dt = plant.dt
    noise_model = NoiseModel(noise, seed)
    controller.reset()
    allocator.reset()
    base_weights = allocator.weights.copy()
    feet = robot.foot_names
    n_feet, nj, nv = len(feet), robot.n_torso, robot.nv
    n = 6 + nj
    full = robot.full_model
    n_joints = full.nv - 6

    if gait is not None:
        q0 = gait.initial_configuration()
        anchors0 = gait.initial_anchors.copy()
    else:
        q0 = robot.standing_configuration(scenario.start_height)
        anchors0 = robot.nominal_foot_positions()
    if terrain is not None:
        anchors0 = np.array([terrain.on_surface(a[:2]) for a in anchors0])
    plant.reset(q0, anchors0)
    liftoff = plant.contacts.positions.copy()

    n_steps = round(scenario.duration / dt)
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
    if gait is not None:
        logs["com"] = np.zeros((n_steps, 3))
    reference = scenario.reference_function(robot)
    weight_schedule = gait is not None or bool(scenario.of(WeightRamp))
    push_windows = [(p.start, p.end) for p in scenario.of(Push)]
    status_index = {code: i for i, code in enumerate(STATUS_CODES)}
    cos_fall = math.cos(FALL_TILT)
    h_nominal = robot.standing_height
    stand_height, fall_height = 0.5 * h_nominal, 0.25 * h_nominal
    stood = scenario.start_height > stand_height
    weights_row = np.ones(n_feet + nj)
    end_status, message = "ok", ""
    steps_done = 0
    report_every = max(1, n_steps // 100)
    push_points: dict[str | None, tuple[str | None, np.ndarray]] = {}
    torso_v_red = np.arange(6, nv)
    torso_v_full = np.array(
        [full.joints[full.getJointId(jn)].idx_v for jn in robot.torso_joints], dtype=int
    )
    planned_swing_start = np.full(n_feet, np.nan)
    last_contact = plant.contacts.positions.copy()
    u_hat, u_paper = np.zeros(nv), np.zeros(n)

    for k in range(n_steps):
        t = k * dt
        contacts = plant.contacts
        last_contact[contacts.in_contact] = contacts.positions[contacts.in_contact]
        q_true, v_true = plant.state()
        if not (np.all(np.isfinite(q_true)) and np.all(np.isfinite(v_true))):
            end_status, message = "diverged", f"non-finite state at t = {t:.3f} s"
            break
        ref = reference(t)
        # Which feet the allocator sees: in contact, and not lifting off by plan.
        stance = contacts.in_contact.copy()
        swing: dict[int, SwingTarget] = {}
        if gait is not None:
            planned = gait.stance_at(t)
            for i in range(n_feet):
                if planned[i]:
                    planned_swing_start[i] = np.nan
                    if not stance[i]:  # late: reach down to the foothold
                        p = gait.ground_point(i, t)
                        swing[i] = SwingTarget(
                            p - 0.01 * contacts.normals[i], np.zeros(3), np.zeros(3)
                        )
                    continue
                if math.isnan(planned_swing_start[i]):
                    planned_swing_start[i] = t
                    liftoff[i] = contacts.positions[i]
                step_info = gait._active_step(i, t)
                half = 0.5 * (step_info.liftoff + step_info.touchdown) if step_info else t
                if t < half:
                    stance[i] = False
                swing[i] = _swing_target(gait, i, t, liftoff[i])
        if weight_schedule:
            for target, w in scenario.weights_at(t).items():
                if target == "torso":
                    allocator.weights.set_torso((base_weights.torso * w).tolist())
                else:
                    allocator.weights.set_foot(target, (base_weights.feet[target] * w).tolist())
        t0 = time.perf_counter()
        _, meas, q_meas, v_meas = plant.map.measure(
            plant.data, stance, contacts.normals, noise_model
        )
        q_red = plant.map.reduced_configuration(q_meas)
        v_red = np.empty(nv)
        v_red[:6] = v_meas[:6]
        v_red[torso_v_red] = v_meas[torso_v_full]
        try:
            if meas.stance:
                dyn = robot.dynamics(
                    q_red, v_red, stance=meas.stance, foot_positions=meas.positions
                )
                vf = controller.virtual_force(dyn, ref)
                alloc = allocator.allocate(dyn, vf.u_hat, normals=meas.normals)
                forces_cmd = alloc.force_map(feet)
                torques_cmd = alloc.torques
                status_code = status_index[alloc.status.value]
                u_hat, u_paper = vf.u_hat, vf.paper
            else:  # airborne (a jump, a bounce): nothing to allocate; the legs reach for the ground
                forces_cmd = np.zeros((n_feet, 3))
                torques_cmd = np.zeros(nj)
                status_code = -1
                for i in range(n_feet):
                    if i not in swing:
                        swing[i] = SwingTarget(last_contact[i], np.zeros(3), np.zeros(3))
            forces_act, torques_act = noise_model.actuate(forces_cmd, torques_cmd)
            t1 = time.perf_counter()
            cmd = legs.command(q_meas, v_meas, stance, forces_act, torques_act, swing)
        except VFFASAError as exc:
            end_status, message = "failed", f"t = {t:.3f} s: {exc}"
            break
        t2 = time.perf_counter()
        for start, end in push_windows:
            if start <= t < end:
                for push in scenario.pushes_at(t):
                    if push.link not in push_points:
                        push_points[push.link] = _push_point(robot, push.link)
                    joint, point = push_points[push.link]
                    if push.point is not None:
                        point = np.asarray(push.point, dtype=float)
                    plant.push(joint, point, np.asarray(push.force, dtype=float))
                break
        t3 = time.perf_counter()
        try:
            contacts_next = plant.step(cmd.torques)
        except VFFASAError as exc:
            end_status, message = "failed", f"t = {t:.3f} s: {exc}"
            break
        mj_time = plant.last_step_time
        del t3
        w_all = allocator.weights
        weights_row[:n_feet] = [w_all.feet[f][2] for f in feet]
        weights_row[n_feet:] = w_all.torso
        q_red_true = plant.map.reduced_configuration(q_true)
        v_red_true = np.empty(nv)
        v_red_true[:6] = v_true[:6]
        v_red_true[torso_v_red] = v_true[torso_v_full]
        R = base_rotation(q_red_true)
        logs["t"][k] = t
        logs["q"][k] = q_red_true
        logs["v"][k] = v_red_true
        logs["x"][k] = paper_configuration(q_red_true, R)
        logs["xd"][k] = paper_from_pinocchio(R, v_red_true)
        logs["x_ref"][k] = ref.q
        logs["xd_ref"][k] = ref.v
        logs["u_hat"][k] = u_hat
        logs["u_hat_paper"][k] = u_paper
        logs["forces_cmd"][k] = forces_cmd
        logs["torques_cmd"][k] = torques_cmd
        logs["forces"][k] = contacts_next.forces
        applied = plant.applied_torques()
        logs["torques"][k] = applied[torso_v_full - 6]
        logs["status"][k] = status_code
        logs["slip"][k] = contacts_next.slipping
        logs["stance"][k] = stance
        logs["in_contact"][k] = contacts_next.in_contact
        logs["anchors"][k] = contacts.positions
        logs["weights"][k] = weights_row
        logs["step_time"][k] = t2 - t0
        logs["leg_time"][k] = t2 - t1
        logs["mj_time"][k] = mj_time
        logs["joint_torques"][k] = applied
        logs["joint_saturated"][k] = cmd.saturated
        logs["slip_distance"][k] = plant.slip_distance
        logs["q_full"][k] = q_true
        logs["v_full"][k] = v_true
        logs["a_full"][k] = plant.map.acceleration_to_pinocchio(plant.data, v_true)
        if "com" in logs:
            logs["com"][k] = _com(robot, q_true)
        steps_done = k + 1
        if R[2, 2] < cos_fall:
            end_status, message = "fell", f"base tilted beyond 45° at t = {t:.3f} s"
            break
        height = q_true[2] if terrain is None else q_true[2] - terrain.height(q_true[0], q_true[1])
        if height > stand_height:
            stood = True
        elif stood and height < fall_height:
            end_status = "fell"
            message = f"base dropped below {fall_height * 1e3:.0f} mm at t = {t:.3f} s"
            break
        if progress is not None and k % report_every == 0:
            progress(k / n_steps)
    if progress is not None:
        progress(1.0)
    allocator.weights = base_weights
    arrays = {name: arr[:steps_done] for name, arr in logs.items()}
    metadata: dict[str, object] = {
        "robot": robot.name,
        "urdf": str(robot.urdf_path),
        "plant": "mujoco",
        "plant_robot": robot.name,
        "torso_joints": list(robot.torso_joints),
        "foot_names": list(feet),
        "feet": {f.name: f.frame for f in robot.feet},
        "reference_q": robot.reference_configuration[7:].tolist(),
        "full_joint_names": list(plant.map.joint_names),
        "state_names": list(state_names(robot.torso_joints)),
        "standing_height": h_nominal,
        "start_height": scenario.start_height,
        "mass": robot.mass,
        "controller": controller.parameters(),
        "allocator": allocator.parameters(),
        "scenario": scenario.describe(),
        "noise": noise,
        "seed": seed,
        "dt": dt,
        "control_rate": 1.0 / dt,
        "velocity": "true",
        "velocity_cutoff": None,
        "mu": mu,
        "mujoco": {
            "settings": {
                f: getattr(plant.mj.settings, f) for f in MuJoCoSettings.__dataclass_fields__
            },
            "ground_offset": plant.mj.ground_offset,
            "dropped_inertials": list(plant.mj.dropped_inertials),
        },
        "leg_gains": {f: getattr(legs.gains, f) for f in LegGains.__dataclass_fields__},
        "status": end_status,
        "message": message,
        "status_codes": list(STATUS_CODES),
        "versions": {**package_versions(), "mujoco": _mujoco_version()},
    }
    if terrain is not None:
        metadata["terrain"] = terrain.describe()
    return Run(arrays, metadata)


def _mujoco_version() -> str:
    import mujoco

    return str(mujoco.__version__)


def _swing_target(
    gait: object, i: int, t: float, start: np.ndarray, h: float = 1e-3
) -> SwingTarget:
    """The gait's swing point of foot ``i`` at ``t`` with central-difference rates."""
    f = gait.swing_position  # type: ignore[attr-defined]
    p0, p1, p2 = f(i, t - h, start=start), f(i, t, start=start), f(i, t + h, start=start)
    return SwingTarget(p1, (p2 - p0) / (2 * h), (p2 - 2 * p1 + p0) / (h * h))


def _push_point(robot: Robot, link: str | None) -> tuple[str | None, np.ndarray]:
    """Pinocchio joint name carrying ``link`` (None: the root) and the link's CoM in its frame."""
    name = link or robot.model.frames[2].name
    joint, com = robot.link_com(name)
    jname = None if joint <= 1 else str(robot.model.names[joint])
    return jname, np.asarray(com, dtype=float)


def _com(robot: Robot, q_full: np.ndarray) -> np.ndarray:
    import pinocchio as pin

    data = robot.full_model.createData()
    return np.asarray(pin.centerOfMass(robot.full_model, data, q_full), dtype=float)
