"""The full-body plant: MuJoCo with legs, soft contacts and joint torques.

Where :class:`vffasa.sim.plant.Plant` integrates the controller's own reduced model on ideal
point feet, :class:`MuJoCoPlant` steps MuJoCo's model of the whole URDF
(:mod:`vffasa.sim.mujoco_model`): it takes one torque per joint (motors clipped at the URDF's
effort limits), applies pushes through ``xfrc_applied`` and decides contact itself:

* a foot is **in contact** when one of its geoms touches the ground with a normal force above
  ``contact_threshold`` [N] (MuJoCo's soft contacts report micro-forces at first touch);
* its **measured force** is the sum over its contacts of ``mj_contactForce`` rotated to {w} —
  the ground's force on the foot, the quantity the allocator commands (on planar ground read
  from the foot geoms' MuJoCo contact sensors, which compute exactly that sum inside the step;
  on a height field from the contact list);
* it **slips** when its foot frame moves tangentially to the ground faster than
  ``slip_speed`` [m/s] while in contact (its displacement over the step, tangential to the
  contact normal, over dt); the tangential path length while in contact is accumulated as its
  **slip distance** [m].

Touchdown and lift-off therefore come from MuJoCo, not from a plan; the closed loop
(:mod:`vffasa.sim.mujoco_loop`) decides from them which feet the allocator sees.
"""

from __future__ import annotations

import copy
import math
import time
import weakref
from collections.abc import Sequence
from dataclasses import dataclass, replace
from functools import partial
from typing import NamedTuple, cast

import mujoco
import numpy as np

from vffasa.errors import ConfigurationError, ScenarioError
from vffasa.legs import LegKinematics
from vffasa.robot import Robot
from vffasa.sim.mujoco_model import MuJoCoModel, MuJoCoSettings, build_mujoco_model
from vffasa.sim.mujoco_state import MuJoCoStateMap
from vffasa.sim.terrain import Terrain

__all__ = ["FootContacts", "MuJoCoPlant", "MuJoCoPush"]


@dataclass(frozen=True, slots=True)
class MuJoCoPush:
    """A force on a body point of the MuJoCo model.

    Attributes:
        body: MuJoCo body index.
        local_point: Point of application in the body frame [m].
        force: Force in {w} [N].
    """

    body: int
    local_point: np.ndarray
    force: np.ndarray


#: Offsets of a contact's normal and two tangential rows in ``efc_force``.
_EFC_OFFSETS = np.arange(3)
#: The contact frame's normal row, in contact-frame coordinates.
_E0 = np.array([1.0, 0.0, 0.0])


#: The compiled models of plants on the default flat ground, by robot (its id, held weakly) and
#: ``(mu, settings)``: building one reads, cleans and compiles the whole URDF (5-9 ms, as long
#: as 20-40 control steps), and every plant of a robot with the same arguments gets the same
#: model. Each plant takes its own copy of the ``MjModel`` (``mj_copyModel``, ~0.2 ms), so a
#: plant's changes to its model's options stay its own. The entries hold no reference to their
#: robot (it is put back on the way out), so a robot's models go when the robot does.
_FLAT_MODELS: dict[
    int, tuple[weakref.ref[Robot], dict[tuple[float | None, MuJoCoSettings | None], MuJoCoModel]]
] = {}


def _mujoco_model(
    robot: Robot, terrain: Terrain | None, mu: float | None, settings: MuJoCoSettings | None
) -> MuJoCoModel:
    """:func:`build_mujoco_model`, compiled once per robot and arguments on flat default ground.

    A terrain object may change between runs (and a height field is large): with one, the model
    is built each time. The cache reads the URDF once per robot: edits to the file on disk
    after that reach neither Pinocchio's model (read when the robot was loaded) nor MuJoCo's.
    """
    if terrain is not None:
        return build_mujoco_model(robot, terrain, mu, settings)
    key = (None if mu is None else float(mu), settings)
    entry = _FLAT_MODELS.get(id(robot))  # robots compare by value: keyed by identity
    if entry is None or entry[0]() is not robot:
        rid = id(robot)
        forget = partial(_FLAT_MODELS.pop, rid, None)  # bound now: it may run at shutdown
        entry = _FLAT_MODELS[rid] = (weakref.ref(robot, lambda _: forget()), {})
    models = entry[1]
    built = models.get(key)
    if built is None:
        built = build_mujoco_model(robot, None, mu, settings)
        # kept: a copy of the model (the plant may change its own) and no reference back
        models[key] = replace(built, robot=cast(Robot, None), model=copy.copy(built.model))
        return built
    return replace(built, robot=robot, model=copy.copy(built.model))


class FootContacts(NamedTuple):
    """The feet's contact with the ground after one MuJoCo step.

    A named tuple (immutable, and built in a third of a frozen dataclass's time: it is made
    every step).

    Attributes:
        in_contact: Whether each foot touches the ground (n_feet,).
        forces: Ground force on each foot in {w} (n_feet, 3) [N] (``mj_contactForce``).
        normals: Contact normal of each foot in {w}, pointing up (n_feet, 3) (+z when none).
        positions: World position of each foot frame (n_feet, 3) [m].
        slip_speed: Tangential speed of each foot frame over the last step while in contact
            (n_feet,) [m/s] (0 for feet not in contact).
        slipping: Whether each foot slips (n_feet,).
        other_contacts: Number of ground contacts of geoms that are not feet (knees, torso).
    """

    in_contact: np.ndarray
    forces: np.ndarray
    normals: np.ndarray
    positions: np.ndarray
    slip_speed: np.ndarray
    slipping: np.ndarray
    other_contacts: int


class MuJoCoPlant:
    """MuJoCo's model of the robot's whole URDF, stepped under joint torques.

    Args:
        robot: The robot (its URDF must have legs).
        terrain: The ground (default flat with friction ``mu``).
        mu: Friction coefficient (default: the terrain's).
        settings: MuJoCo solver options.
        contact_threshold: Normal force above which a foot is in contact [N].
        slip_speed: Tangential foot speed above which a foot in contact slips [m/s].

    Raises:
        MuJoCoModelError: MuJoCo refuses the URDF.
        URDFError: The URDF has no legs.
    """

    def __init__(
        self,
        robot: Robot,
        terrain: Terrain | None = None,
        mu: float | None = None,
        settings: MuJoCoSettings | None = None,
        contact_threshold: float = 0.5,
        slip_speed: float = 0.01,
    ) -> None:
        self.robot = robot
        self.mj: MuJoCoModel = _mujoco_model(robot, terrain, mu, settings)
        self.model = self.mj.model
        self.data = mujoco.MjData(self.model)
        self.map = MuJoCoStateMap(self.mj)
        self.terrain = self.mj.terrain
        self.mu = self.mj.mu
        self.dt = float(self.model.opt.timestep)
        self.contact_threshold = float(contact_threshold)
        self.slip_speed = float(slip_speed)
        #: Depth [m] the feet start in the ground (:meth:`reset`).
        self.start_penetration = 0.001
        self.n_feet = len(robot.feet)
        self.slip_distance = np.zeros(self.n_feet)
        self.last_step_time = float("nan")
        # Every geom pair (g1, g2) as one index g1 · ngeom + g2, and what a contact of that pair
        # is: the foot it belongs to (n_feet: none), the sign that makes MuJoCo's force of g1 on
        # g2 the ground's force on the foot (0: not a foot on the ground) and whether it is a
        # ground contact of a geom that is not a foot (knees, torso).
        ngeom = int(self.model.ngeom)
        geom_foot = np.asarray(self.mj.geom_foot, dtype=int)
        ground = int(self.mj.ground_geom)
        self._ngeom = ngeom
        self._pair_foot = np.full(ngeom * ngeom, self.n_feet, dtype=int)
        self._pair_sign = np.zeros(ngeom * ngeom)
        self._pair_other = np.zeros(ngeom * ngeom, dtype=int)
        for g in range(ngeom):
            if g == ground:
                continue
            for pair, sign in ((ground * ngeom + g, 1.0), (g * ngeom + ground, -1.0)):
                if geom_foot[g] >= 0:
                    self._pair_foot[pair] = geom_foot[g]
                    self._pair_sign[pair] = sign
                else:
                    self._pair_other[pair] = 1
        self._foot_rows = np.arange(self.n_feet + 1)[:, None]
        # On a plane (flat or sloped ground) every contact's normal is the plane's, so the feet's
        # forces come from MuJoCo's contact sensors (one per foot geom: its number of ground
        # contacts and their net force in {w}), summed per foot by one product, and the contact
        # list is not read at all. A height field's normals vary: it reads the contacts.
        self._sensed = bool(
            self.model.geom_type[ground] == mujoco.mjtGeom.mjGEOM_PLANE
            and self.mj.contact_sensor_adr.size
        )
        adr = self.mj.contact_sensor_adr
        self._sensor_rows = (adr[:, None] + np.arange(4)).ravel()
        self._sensor_sum = (self.mj.contact_sensor_foot[None, :] == self._foot_rows[:-1]) * 1.0
        self._no_contact = np.zeros(self.n_feet, dtype=bool)
        self._inv_dt = 1.0 / self.dt
        self._pair_stride = np.array([ngeom, 1])
        self._tau_shape = (robot.full_model.nv - 6,)
        self._push_body: dict[str | None, int] = {}
        self._pushed = False
        self._sites = np.array(self.mj.foot_sites, dtype=int)
        # Views of MuJoCo's buffers, which live as long as the MjData (read each step).
        self._site_xpos = self.data.site_xpos
        self._sensordata = self.data.sensordata
        self._ctrl = self.data.ctrl
        self._actuator = self.map.actuator
        self._up = np.array([0.0, 0.0, 1.0])
        self._last_positions = np.array(self.data.site_xpos[self._sites])
        mujoco.mj_kinematics(self.model, self.data)
        #: The ground plane's unit normal in {w} (its z axis; +z on flat ground).
        self._plane_normal = np.array(self.data.geom_xmat[ground].reshape(3, 3)[:, 2])
        self._normal_rows = np.array([self._up, self._plane_normal])
        self._plane_normal_xyz = tuple(self._plane_normal.tolist())
        self._flat = bool(np.array_equal(self._plane_normal, self._up))
        self._normal_rows.flags.writeable = False
        self._up_normals = np.tile(self._up, (self.n_feet, 1))
        self._up_normals.flags.writeable = False
        self._normals_of: dict[bytes, np.ndarray] = {}
        self.kinematics = LegKinematics(robot)
        self.contacts = self._read_contacts()

    # ------------------------------------------------------------------ state
    @property
    def name(self) -> str:
        """The plant's name in run logs."""
        return "mujoco"

    def reset_full(self, q: np.ndarray, v: np.ndarray) -> None:
        """Set Pinocchio full-model state ``(q, v)`` and recompute the contacts."""
        mujoco.mj_resetData(self.model, self.data)
        self.map.to_mujoco(q, v, self.data)
        mujoco.mj_forward(self.model, self.data)
        self.slip_distance[:] = 0.0
        self._last_positions = np.array(self.data.site_xpos[self._sites])
        self.contacts = self._read_contacts()

    def reset(self, q_reduced: np.ndarray, foot_positions: np.ndarray) -> np.ndarray:
        """Stand the robot: base and torso of ``q_reduced``, legs by IK onto ``foot_positions``.

        Args:
            q_reduced: Configuration of the controller's model (base pose, torso joints).
            foot_positions: World foot targets (n_feet, 3) [m], on the terrain.

        Returns:
            The full-model configuration it starts from.

        Raises:
            ScenarioError: A foot the legs cannot reach from that base pose.
        """
        self.kinematics.reset()
        # Feet placed a little into the ground (a soft contact's static penetration under weight,
        # ~1 mm at the default solref), so MuJoCo's first step already has them in contact.
        targets = np.asarray(foot_positions, dtype=float).copy()
        targets[:, 2] -= self.start_penetration
        sol = self.kinematics.solve(q_reduced, targets)
        if not sol.converged.all():
            bad = [f for f, ok in zip(sol.stance, sol.converged, strict=True) if not ok]
            raise ScenarioError(
                f"MuJoCo plant: feet {bad} cannot reach their start points from base height "
                f"{float(q_reduced[2]):.3f} m (IK residuals {sol.residuals.round(4).tolist()} m)"
            )
        self.reset_full(sol.q, np.zeros(self.robot.full_model.nv))
        return sol.q

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """Pinocchio full-model ``(q, v)`` of MuJoCo's state."""
        return self.map.to_pinocchio(self.data)

    # ------------------------------------------------------------------ stepping
    def push(self, body_of_joint: str | None, local_point: np.ndarray, force: np.ndarray) -> None:
        """Apply a world force [N] at a point [m] of the body carrying a joint for the next step.

        ``body_of_joint`` names the Pinocchio joint whose child body is pushed (None: the root).
        """
        body = self._push_body.get(body_of_joint)
        if body is None:
            body = self.mj.root_body if body_of_joint is None else self.body_of_joint(body_of_joint)
            self._push_body[body_of_joint] = body
        d = self.data
        point = d.xpos[body] + d.xmat[body].reshape(3, 3) @ np.asarray(local_point, dtype=float)
        f = np.asarray(force, dtype=float)
        d.xfrc_applied[body, 0:3] += f
        d.xfrc_applied[body, 3:6] += np.cross(point - d.xipos[body], f)
        self._pushed = True

    def step(self, joint_torques: np.ndarray) -> FootContacts:
        """One MuJoCo step under joint torques (Pinocchio's velocity order without the base).

        Pushes set by :meth:`push` act during this step and are then cleared.

        Raises:
            ConfigurationError: Torques of the wrong size or not finite (nothing is stepped).
        """
        tau = np.asarray(joint_torques, dtype=float)
        # τ · τ is NaN or +inf for a NaN or ±inf entry (without a floating-point flag); a finite
        # τ that overflows it takes the exact test.
        if tau.shape != self._tau_shape or (
            not math.isfinite(tau.dot(tau)) and not np.isfinite(tau).all()
        ):
            raise ConfigurationError(
                f"MuJoCo plant: joint torques of shape {tau.shape} "
                f"(finite: {bool(np.all(np.isfinite(tau)))}); expected "
                f"({self.robot.full_model.nv - 6},) finite [N m]"
            )
        d = self.data
        self._ctrl[self._actuator] = tau
        t0 = time.perf_counter()
        mujoco.mj_step(self.model, d)
        #: Wall time of the last ``mj_step`` [s].
        self.last_step_time = time.perf_counter() - t0
        if self._pushed:
            d.xfrc_applied[:] = 0.0
            self._pushed = False
        contacts = self._read_contacts()
        self.slip_distance += contacts.slip_speed * self.dt  # 0 for feet not in contact
        self.contacts = contacts
        return contacts

    def applied_torques(self) -> np.ndarray:
        """The joint torques the motors applied in the last step (after clipping) [N m]."""
        return self.data.actuator_force[self.map.actuator]

    # ------------------------------------------------------------------ contacts
    def _read_contacts(self) -> FootContacts:
        if self._sensed:
            return self._sensed_contacts()
        d = self.data
        n = self.n_feet
        other = 0
        if d.ncon:
            con = d.contact
            pair = con.geom @ self._pair_stride  # (c,): g1 · ngeom + g2
            addr = con.efc_address
            # A contact outside the constraint set (efc_address −1) transmits nothing.
            sign = self._pair_sign[pair] * (addr >= 0)
            other = int(self._pair_other[pair].sum())
            # Elliptic cones: efc_force at a contact's address is its force in the contact frame
            # (normal, then the two tangents) — what mj_contactForce copies out — the force of
            # geom1 on geom2, with the frame's normal pointing from geom1 to geom2. One batched
            # product gives each contact's world force (local force @ frame) and its normal
            # ([1, 0, 0] @ frame), signed so both are the ground's on the foot (0: not a foot's).
            rows = np.empty((sign.shape[0], 2, 3))
            rows[:, 0] = d.efc_force[np.maximum(addr, 0)[:, None] + _EFC_OFFSETS]
            rows[:, 1] = _E0
            rows *= sign[:, None, None]
            world = (rows @ con.frame.reshape(-1, 3, 3)).reshape(-1, 6)
            acc = ((self._pair_foot[pair] == self._foot_rows) @ world)[:n]  # (n_feet, 6)
        else:
            acc = np.zeros((n, 6))
        forces = acc[:, :3]
        normals = acc[:, 3:]
        norm = np.sqrt(np.einsum("ij,ij->i", normals, normals))
        none = norm == 0.0
        normals /= (norm + none)[:, None]
        normals[none] = self._up
        in_contact = np.einsum("ij,ij->i", forces, normals) > self.contact_threshold
        positions = d.site_xpos[self._sites]
        # Slip: the foot frames' displacement over the step, tangential to the ground.
        step = positions - self._last_positions
        step -= np.einsum("ij,ij->i", step, normals)[:, None] * normals
        speed = np.sqrt(np.einsum("ij,ij->i", step, step)) * self._inv_dt * in_contact
        return self._foot_contacts(in_contact, forces, normals, positions, speed, other)

    def _sensed_contacts(self) -> FootContacts:
        """:meth:`_read_contacts` on a plane, from the foot geoms' contact sensors."""
        d = self.data
        # (n_feet, 4): each foot's number of ground contacts and the ground's net force on it.
        acc = self._sensor_sum.dot(self._sensordata[self._sensor_rows].reshape(-1, 4))
        forces = acc[:, 1:]
        rows = acc.tolist()
        nx, ny, nz = self._plane_normal_xyz
        thr = self.contact_threshold
        if self._flat:  # the plane's normal is +z: the same with or without contact
            normals = self._up_normals
        else:
            touching = acc[:, 0] > 0.0
            key = touching.tobytes()
            cached = self._normals_of.get(key)
            if cached is None:  # each foot: the plane's normal, or +z without contact
                cached = self._normal_rows[touching.view(np.uint8)]
                cached.flags.writeable = False
                self._normals_of[key] = cached
            normals = cached
        positions = self._site_xpos[self._sites]
        # Slip: the foot frames' displacement over the step, tangential to the plane (feet out
        # of contact have speed 0 whatever their normal), per foot in scalar arithmetic (the
        # same IEEE operations as the array form, for 4 feet in a fraction of its calls).
        contact: list[bool] = []
        speed: list[float] = []
        slipping: list[bool] = []
        found = 0.0
        slip, inv_dt = self.slip_speed, self._inv_dt
        for (count, fx, fy, fz), (sx, sy, sz) in zip(
            rows, (positions - self._last_positions).tolist(), strict=True
        ):
            found += count
            touch = fx * nx + fy * ny + fz * nz > thr
            contact.append(touch)
            if touch:
                sn = sx * nx + sy * ny + sz * nz
                tx, ty, tz = sx - sn * nx, sy - sn * ny, sz - sn * nz
                v = math.sqrt(tx * tx + ty * ty + tz * tz) * inv_dt
            else:
                v = 0.0
            speed.append(v)
            slipping.append(touch and v > slip)
        self._last_positions = positions
        # Robot geoms collide with the ground only (contype/conaffinity), so every contact
        # that is not a foot's is another body part on the ground.
        return FootContacts(
            np.array(contact),
            forces,
            normals,
            positions,
            np.array(speed),
            np.array(slipping),
            int(d.ncon) - int(found),
        )

    def _foot_contacts(
        self,
        in_contact: np.ndarray,
        forces: np.ndarray,
        normals: np.ndarray,
        positions: np.ndarray,
        speed: np.ndarray,
        other: int,
    ) -> FootContacts:
        """The reading of one step; the feet's positions are kept for the next step's slip."""
        self._last_positions = positions
        return FootContacts(
            in_contact=in_contact,
            forces=forces,
            normals=normals,
            positions=positions,
            slip_speed=speed,
            slipping=in_contact & (speed > self.slip_speed),
            other_contacts=other,
        )

    def body_of_joint(self, joint: str) -> int:
        """MuJoCo body index moved by a Pinocchio joint name."""
        jid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, joint)
        if jid < 0:
            raise ScenarioError(f"MuJoCo plant: no joint {joint!r}")
        return int(self.model.jnt_bodyid[jid])

    def feet_named(self, stance: Sequence[bool]) -> tuple[str, ...]:
        """Names of the feet flagged in ``stance``."""
        return tuple(f for f, s in zip(self.robot.foot_names, stance, strict=True) if s)
