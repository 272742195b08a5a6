"""A MuJoCo model of the whole robot, built with ``mujoco.MjSpec`` from the robot's URDF.

:func:`build_mujoco_model` takes any :class:`vffasa.Robot` whose URDF has legs and returns a
:class:`MuJoCoModel`: the compiled ``mujoco.MjModel`` plus the indices the plant and the state map
need (foot bodies, foot collision geoms, the ground geom, joint and actuator addresses by name).

What the builder does to the URDF, and why:

* **Visual elements and mesh collisions are removed** before MuJoCo reads the file: MuJoCo cannot
  resolve ``package://`` paths nor read ``.dae`` meshes, and only the feet need to touch the ground.
  Primitive collision shapes (box, sphere, cylinder, capsule) are kept; they collide with the
  ground only (``contype``/``conaffinity`` bits), never with each other, so a sprawling leg cannot
  jam against the torso.
* **Static bodies are kept** (``compiler.fusestatic = false``): the importer fuses bodies joined by
  fixed joints by default and the foot frames would vanish.
* **No invented or moved inertia**: ``inertiafromgeom = false`` (the URDF's ``<inertial>`` is the
  only mass; geoms carry none), ``balanceinertia = false`` (a URDF inertia that breaks the triangle
  inequality is refused, not silently changed), ``boundmass = boundinertia = 0`` (no floor on small
  masses), ``alignfree = false`` (the free joint stays at the root link's frame, which is where
  Pinocchio's free flyer is, instead of moving to its centre of mass). The compiled model's total
  mass is the URDF's.
* **A free joint** is added to the root link (the importer would weld it to the world).
* **Feet**: each foot frame gets a site. The primitive collision geoms whose bounding sphere
  reaches the foot frame (within 5 mm) are the foot's contact geoms; a foot without one gets a
  massless sphere of radius ``foot_radius`` centred at the foot frame. The ground is moved down
  (along its normal) by the mean distance from the foot frames to the lowest point of their
  geoms in the reference pose, so that foot *frames* stand on the terrain's surface as in the
  rigid plant and the controller. The move is made in the spec before the last compilation: a
  ``geom_pos`` patched into the compiled model is ignored for a geom MuJoCo compiled as lying
  in its body's frame (``geom_sameframe``), which left the ground 10 mm too high under solo12,
  go2 and ANYmal until this was found (``tests/test_mujoco_model``).
* **Contact sensors**: one MuJoCo ``contact`` sensor per foot geom against the ground
  (``reduce = netforce``: the number of contacts and the ground's net force on the geom in {w},
  i.e. Σ ``mj_contactForce`` rotated to {w}), computed by MuJoCo inside ``mj_step``; the plant
  reads every foot's measured force from one slice of ``sensordata`` on planar ground. Sensors
  are passive: they do not change the physics.
* **Ground**: :class:`~vffasa.sim.terrain.Flat` → a plane, :class:`~vffasa.sim.terrain.Slope` → the
  plane tilted to the slope's normal, :class:`~vffasa.sim.terrain.HeightField` → an ``hfield`` on
  the same grid (rows along y, columns along x; MuJoCo stores elevations as float32, so its
  surface matches :meth:`HeightField.height` to ~1e-9 m, nodes and triangles alike — tested).
* **Friction**: μ on *every* geom (MuJoCo combines two geoms' friction by their maximum), sliding
  only (torsional 0, rolling 0), ``condim = 3``: a point contact with a Coulomb cone, the same
  contact model as the controller's.
* **Actuators**: a ``motor`` on every 1-DoF joint, gear 1, ``ctrlrange`` ± the URDF's effort limit
  (unlimited where the URDF gives none). Joint damping and friction loss are the URDF's
  ``<dynamics>`` (the importer reads them); position limits are the URDF's.

Solver settings (:class:`MuJoCoSettings`, all overridable):

* ``timestep`` 0.002 s — the paper's plant step and control period: one ``mj_step`` per
  control tick, no sub-steps. A finer step is not needed at these settings: the contact's time
  constant (``solref`` 20 ms) spans 10 steps (MuJoCo asks for ≥ 2), and ``implicitfast``
  integrates the joint damping implicitly, so the light ankles are stable at 2 ms; sub-stepping
  would multiply the physics' cost without changing what the controller sees at 500 Hz.
* ``integrator`` ``implicitfast`` — implicit in the joint damping and actuator velocity terms,
  stable at 2 ms with the small leg inertias (the Euler integrator is not, for 0.15-kg ankles).
* ``cone`` elliptic — the true circular Coulomb cone, the plant's friction law.
* ``impratio`` 10 — elliptic cones are soft in the tangential direction; a larger ratio of
  frictional to normal impedance makes static friction stiffer, so a foot inside its cone creeps
  less (MuJoCo's documentation recommends values > 1 with elliptic cones).
* ``solref`` (0.02, 1) and ``solimp`` (0.9, 0.95, 0.001, 0.5, 2) — MuJoCo's defaults: a critically
  damped contact with 20 ms time constant (≥ 2 timesteps, as MuJoCo requires for stability); the
  crocodile sinks ~1–2 mm into the ground under its weight.
* ``solver`` Newton, ``iterations`` 100, ``tolerance`` 1e-10, ``noslip_iterations`` 0 — no post-hoc
  slip removal: the soft-contact creep near the cone's edge is a property of the plant to measure.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field

import mujoco
import numpy as np
import pinocchio as pin

from vffasa.errors import URDFError
from vffasa.robot import Robot
from vffasa.sim.terrain import Flat, HeightField, Slope, Terrain

__all__ = [
    "MuJoCoModel",
    "MuJoCoModelError",
    "MuJoCoSettings",
    "build_mujoco_model",
    "mujoco_urdf",
]

#: Collision bits: robot geoms collide with the ground only.
_ROBOT_CONTYPE, _ROBOT_CONAFFINITY = 2, 1
_GROUND_CONTYPE, _GROUND_CONAFFINITY = 1, 2
_PRIMITIVES = ("box", "sphere", "cylinder", "capsule")
#: A link lighter than this [kg] with a singular inertia is a placeholder (e.g. ANYmal's "base",
#: 1e-6 kg with a rank-one inertia): MuJoCo refuses a singular inertia, so it is dropped.
PLACEHOLDER_MASS = 1e-4


class MuJoCoModelError(URDFError):
    """MuJoCo refuses the robot's URDF (an inertia no rigid body can have, a massless moving body).

    Attributes:
        element: The URDF link MuJoCo names, or "" when it names none.
    """

    def __init__(self, message: str, element: str = "") -> None:
        self.element = element
        super().__init__(message)


@dataclass(frozen=True, slots=True)
class MuJoCoSettings:
    """MuJoCo solver options (see the module docstring for why each value).

    Attributes:
        timestep: Integration step [s].
        integrator: ``"implicitfast"``, ``"implicit"``, ``"euler"`` or ``"rk4"``.
        impratio: Frictional-to-normal impedance ratio (elliptic cones).
        solref: Contact (time constant [s], damping ratio).
        solimp: Contact impedance (d0, d_width, width [m], midpoint, power).
        iterations: Constraint-solver iterations.
        tolerance: Constraint-solver tolerance.
        foot_radius: Radius [m] of the sphere added at a foot frame that has no collision geom.
    """

    timestep: float = 0.002
    integrator: str = "implicitfast"
    impratio: float = 10.0
    solref: tuple[float, float] = (0.02, 1.0)
    solimp: tuple[float, float, float, float, float] = (0.9, 0.95, 0.001, 0.5, 2.0)
    iterations: int = 100
    tolerance: float = 1e-10
    foot_radius: float = 0.01


@dataclass(frozen=True, slots=True)
class MuJoCoModel:
    """A compiled MuJoCo model of a robot and the indices that tie it to the robot's names.

    Attributes:
        model: The compiled model.
        robot: The robot it was built from.
        terrain: The ground it stands on.
        mu: Friction coefficient set on every geom.
        settings: The solver options used.
        joint_names: The 1-DoF joints, in MuJoCo's order.
        joint_qpos: Their ``qpos`` addresses (n,).
        joint_dof: Their ``qvel`` addresses (n,).
        actuator_of_joint: Actuator index of each joint of ``joint_names`` (n,).
        effort_limit: Each joint's effort limit [N m or N] (inf where the URDF gives none) (n,).
        foot_bodies: Body index of each robot foot, in the robot's foot order.
        foot_sites: Site index at each foot frame.
        foot_geoms: Each foot's contact geoms.
        ground_geom: The ground's geom index.
        ground_offset: How far the ground was moved down along its normal [m].
        root_body: The free-floating root body.
        dropped_inertials: Links whose placeholder inertial (< ``PLACEHOLDER_MASS``, singular)
            was dropped, because MuJoCo refuses a singular inertia.
        geom_foot: Foot index of each geom (−1: not a foot's).
        contact_sensor_adr: ``sensordata`` address of each foot geom's contact sensor (number
            of ground contacts, then their net force on the geom in {w} [N]).
        contact_sensor_foot: The foot of each of those sensors.
    """

    model: mujoco.MjModel
    robot: Robot
    terrain: Terrain
    mu: float
    settings: MuJoCoSettings
    joint_names: tuple[str, ...]
    joint_qpos: np.ndarray
    joint_dof: np.ndarray
    actuator_of_joint: np.ndarray
    effort_limit: np.ndarray
    foot_bodies: tuple[int, ...]
    foot_sites: tuple[int, ...]
    foot_geoms: tuple[tuple[int, ...], ...]
    ground_geom: int
    ground_offset: float
    root_body: int
    dropped_inertials: tuple[str, ...]
    geom_foot: np.ndarray = field(repr=False)
    contact_sensor_adr: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0, int))
    contact_sensor_foot: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0, int))

    @property
    def mass(self) -> float:
        """Total mass [kg] of the compiled model."""
        return float(self.model.body_mass.sum())


def _placeholder_inertial(link: ET.Element) -> bool:
    """Whether a link's ``<inertial>`` is a placeholder: < PLACEHOLDER_MASS, singular."""
    inertial = link.find("inertial")
    if inertial is None or inertial.find("mass") is None or inertial.find("inertia") is None:
        return False
    mass = float(inertial.find("mass").get("value", "0"))  # type: ignore[union-attr]
    a = {k: float(v) for k, v in inertial.find("inertia").attrib.items()}  # type: ignore[union-attr]
    inertia = np.array(
        [
            [a.get("ixx", 0.0), a.get("ixy", 0.0), a.get("ixz", 0.0)],
            [a.get("ixy", 0.0), a.get("iyy", 0.0), a.get("iyz", 0.0)],
            [a.get("ixz", 0.0), a.get("iyz", 0.0), a.get("izz", 0.0)],
        ]
    )
    return mass < PLACEHOLDER_MASS and float(np.linalg.eigvalsh(inertia)[0]) <= 0.0


def mujoco_urdf(robot: Robot) -> tuple[str, dict[str, float]]:
    """The URDF text MuJoCo is given for ``robot``, and the placeholder inertials dropped [kg]."""
    text, _, dropped = _clean_urdf(robot)
    return text, dropped


def _clean_urdf(robot: Robot) -> tuple[str, ET.Element, dict[str, float]]:
    """The URDF as text without visuals, mesh collisions and placeholder inertials.

    Returns:
        The text (with MuJoCo compiler options), its tree, and the links whose placeholder
        inertial was dropped, with their masses [kg].
    """
    try:
        root = ET.parse(robot.urdf_path).getroot()
    except ET.ParseError as exc:
        raise URDFError(f"cannot parse URDF {robot.urdf_path}: {exc}") from exc
    dropped: dict[str, float] = {}
    for link in root.findall("link"):
        if _placeholder_inertial(link):
            inertial = link.find("inertial")
            assert inertial is not None  # checked by _placeholder_inertial
            mass = inertial.find("mass")
            dropped[str(link.get("name"))] = float(
                mass.get("value", "0") if mass is not None else 0
            )
            link.remove(inertial)
        for vis in link.findall("visual"):
            link.remove(vis)
        for col in link.findall("collision"):
            geom = col.find("geometry")
            if geom is None or len(geom) == 0 or geom[0].tag not in _PRIMITIVES:
                link.remove(col)
    for old in root.findall("mujoco"):
        root.remove(old)
    mj = ET.SubElement(root, "mujoco")
    ET.SubElement(
        mj,
        "compiler",
        {
            "fusestatic": "false",
            "discardvisual": "true",
            "inertiafromgeom": "false",
            "balanceinertia": "false",
            "boundmass": "0",
            "boundinertia": "0",
            "alignfree": "false",
            "strippath": "false",
        },
    )
    return ET.tostring(root, encoding="unicode"), root, dropped


def _foot_body_name(robot: Robot, frame: str, urdf: ET.Element) -> str:
    """The URDF link of a foot frame (a link, or the child link of a fixed joint)."""
    links = {link.get("name") for link in urdf.findall("link")}
    if frame in links:
        return frame
    for joint in urdf.findall("joint"):
        if joint.get("name") == frame and joint.find("child") is not None:
            return str(joint.find("child").get("link"))  # type: ignore[union-attr]
    raise URDFError(
        f"foot frame {frame!r} of {robot.urdf_path.name} is neither a link nor a joint of "
        "the URDF; "
        "expected a link at each foot's contact point"
    )


def _compile_error(robot: Robot, exc: Exception) -> MuJoCoModelError:
    text = str(exc).strip()
    m = re.search(r"Element name '([^']*)'", text)
    element = m.group(1) if m else ""
    first = text.splitlines()[0].removeprefix("Error: ") if text else type(exc).__name__
    first = first.split(";")[0]  # drop MuJoCo's "use 'balanceinertia' to fix": we do not
    hint = ""
    if "A + B >= C" in text:
        hint = (
            " (the triangle inequality, which every rigid body satisfies); give the link a "
            "physically valid inertia — for the paper's robot with legs use 'crocodile-full'"
        )
    where = f" at link {element!r}" if element else ""
    return MuJoCoModelError(
        f"MuJoCo refuses {robot.urdf_path.name}{where}: {first}{hint}", element=element
    )


def _ground_quat(normal: np.ndarray) -> np.ndarray:
    """Quaternion (w, x, y, z) of the rotation taking +z to ``normal``."""
    z = np.array([0.0, 0.0, 1.0])
    n = np.asarray(normal, dtype=float) / np.linalg.norm(normal)
    quat = pin.Quaternion.FromTwoVectors(z, n)
    return np.array([quat.w, quat.x, quat.y, quat.z])


def build_mujoco_model(
    robot: Robot,
    terrain: Terrain | None = None,
    mu: float | None = None,
    settings: MuJoCoSettings | None = None,
) -> MuJoCoModel:
    """Build the MuJoCo model of ``robot``'s whole URDF standing on ``terrain``.

    Args:
        robot: A robot whose URDF has legs (e.g. crocodile-full, solo12, go2, anymal).
        terrain: The ground (default flat, μ = ``mu``).
        mu: Friction coefficient on every geom (default: the terrain's μ).
        settings: Solver options (default :class:`MuJoCoSettings`).

    Returns:
        The compiled model and its name maps.

    Raises:
        MuJoCoModelError: MuJoCo refuses the URDF (one line naming the link).
        URDFError: A foot frame that is not in the URDF, a URDF without legs.
    """
    settings = settings or MuJoCoSettings()
    terrain = terrain if terrain is not None else Flat(0.5 if mu is None else mu)
    mu = float(terrain.mu if mu is None else mu)
    text, urdf, dropped = _clean_urdf(robot)
    foot_links = [_foot_body_name(robot, f.frame, urdf) for f in robot.feet]
    try:
        spec = mujoco.MjSpec.from_string(text)
    except ValueError as exc:
        raise _compile_error(robot, exc) from exc
    spec.compiler.fusestatic = False
    spec.compiler.balanceinertia = False
    spec.compiler.alignfree = False
    root = spec.worldbody.first_body()
    if root is None:
        raise URDFError(f"{robot.urdf_path.name} has no link MuJoCo can use as a root")
    root.add_freejoint(name="root")

    opt = spec.option
    opt.timestep = settings.timestep
    integrators = {
        "euler": mujoco.mjtIntegrator.mjINT_EULER,
        "rk4": mujoco.mjtIntegrator.mjINT_RK4,
        "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
        "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
    }
    if settings.integrator not in integrators:
        raise URDFError(
            f"MuJoCo integrator {settings.integrator!r}; expected one of {', '.join(integrators)}"
        )
    opt.integrator = integrators[settings.integrator]
    opt.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    opt.impratio = settings.impratio
    opt.solver = mujoco.mjtSolver.mjSOL_NEWTON
    opt.iterations = settings.iterations
    opt.tolerance = settings.tolerance
    opt.noslip_iterations = 0

    _add_actuators(spec, robot)
    bodies = {b.name: b for b in spec.bodies}
    missing = [n for n in foot_links if n not in bodies]
    if missing:
        raise URDFError(f"foot links {missing} are not bodies of the MuJoCo model")
    for foot, link in zip(robot.feet, foot_links, strict=True):
        bodies[link].add_site(name=f"vffasa_foot_{foot.name}", pos=[0.0, 0.0, 0.0])
    for g in spec.geoms:  # the URDF's primitive collision geoms: ground only, μ, point contact
        g.contype, g.conaffinity, g.condim = _ROBOT_CONTYPE, _ROBOT_CONAFFINITY, 3
        g.friction = [mu, 0.0, 0.0]
        g.mass = 0.0
        g.density = 0.0
    # Ground (its pose is set after the feet are known).
    ground_kwargs: dict[str, object] = {"name": "vffasa_ground"}
    if isinstance(terrain, HeightField):
        h = terrain.heights
        lo, hi = float(h.min()), float(h.max())
        span = max(hi - lo, 1e-6)
        # MuJoCo's hfield: rows along y, columns along x, elevations in [0, 1] × size[2].
        spec.add_hfield(
            name="vffasa_terrain",
            nrow=terrain.y.size,
            ncol=terrain.x.size,
            size=[
                0.5 * (terrain.x[-1] - terrain.x[0]),
                0.5 * (terrain.y[-1] - terrain.y[0]),
                span,
                0.1,
            ],
            userdata=((h.T - lo) / span).ravel().tolist(),
        )
        ground_kwargs.update(type=mujoco.mjtGeom.mjGEOM_HFIELD, hfieldname="vffasa_terrain")
        centre = [0.5 * (terrain.x[0] + terrain.x[-1]), 0.5 * (terrain.y[0] + terrain.y[-1]), lo]
    else:
        ground_kwargs.update(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0.0, 0.0, 0.05])
        centre = [0.0, 0.0, 0.0]
    ground = spec.worldbody.add_geom(**ground_kwargs)
    ground.contype, ground.conaffinity, ground.condim = _GROUND_CONTYPE, _GROUND_CONAFFINITY, 3
    ground.friction = [mu, 0.0, 0.0]
    ground.pos = centre
    normal = np.array([0.0, 0.0, 1.0])
    if isinstance(terrain, Slope):
        normal = terrain.normal(0.0, 0.0)
        ground.quat = _ground_quat(normal)

    model = _compile(spec, robot)
    data = mujoco.MjData(model)
    # Which geoms reach each foot frame; feet without one get a massless sphere.
    q_ref = np.asarray(robot.reference_configuration, dtype=float)
    _set_reference(model, data, robot, q_ref)
    mujoco.mj_kinematics(model, data)
    added = False
    foot_geom_ids: list[list[int]] = []
    for link in foot_links:
        bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, link)
        p = data.xpos[bid]
        group = _rigid_group(model, bid)
        ids = [
            g
            for g in range(model.ngeom)
            if model.geom_bodyid[g] in group
            and np.linalg.norm(data.geom_xpos[g] - p) <= model.geom_rbound[g] + 0.005
        ]
        if not ids:
            sphere = bodies[link].add_geom(
                name=f"vffasa_foot_sphere_{link}",
                type=mujoco.mjtGeom.mjGEOM_SPHERE,
                size=[settings.foot_radius, 0.0, 0.0],
            )
            sphere.contype, sphere.conaffinity, sphere.condim = (
                _ROBOT_CONTYPE,
                _ROBOT_CONAFFINITY,
                3,
            )
            sphere.friction = [mu, 0.0, 0.0]
            sphere.mass = 0.0
            sphere.density = 0.0
            added = True
        foot_geom_ids.append(ids)
    if added:
        model = _compile(spec, robot)
        data = mujoco.MjData(model)
        _set_reference(model, data, robot, q_ref)
        mujoco.mj_kinematics(model, data)
    # Foot geoms again (indices moved if spheres were added) and their clearance below the frame.
    feet_geoms: list[tuple[int, ...]] = []
    clearances: list[float] = []
    for link in foot_links:
        bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, link)
        p = data.xpos[bid]
        group = _rigid_group(model, bid)
        found = tuple(
            g
            for g in range(model.ngeom)
            if model.geom_bodyid[g] in group
            and model.geom_type[g] != mujoco.mjtGeom.mjGEOM_PLANE
            and np.linalg.norm(data.geom_xpos[g] - p) <= model.geom_rbound[g] + 0.005
        )
        feet_geoms.append(found)
        lowest = min(_lowest_point(model, data, g) for g in found)
        clearances.append(float(p[2] - lowest))
    offset = float(np.mean(clearances))
    ground.pos = np.asarray(centre) - offset * normal
    model = _add_contact_sensors(spec, robot, model, feet_geoms)
    gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "vffasa_ground")
    urdf_mass = float(pin.computeTotalMass(robot.full_model)) - sum(dropped.values())
    if abs(float(model.body_mass.sum()) - urdf_mass) > 1e-9 * max(1.0, urdf_mass):
        raise MuJoCoModelError(
            f"MuJoCo's model of {robot.urdf_path.name} weighs {model.body_mass.sum():.6f} kg, "
            f"the URDF {urdf_mass:.6f} kg"
        )
    return _index(
        model, robot, terrain, mu, settings, foot_links, feet_geoms, gid, offset, tuple(dropped)
    )


#: The contact sensor's data fields and reduction (``mjtConDataField`` bits, MuJoCo's reduce
#: codes): the number of contacts and their net force, in {w}.
_CONTACT_FOUND_FORCE = (1 << int(mujoco.mjtConDataField.mjCONDATA_FOUND)) | (
    1 << int(mujoco.mjtConDataField.mjCONDATA_FORCE)
)
_REDUCE_NETFORCE = 3


def _add_contact_sensors(
    spec: mujoco.MjSpec, robot: Robot, model: mujoco.MjModel, feet_geoms: list[tuple[int, ...]]
) -> mujoco.MjModel:
    """Recompile with a contact sensor on each foot geom against the ground.

    Each sensor (``geom1`` = the ground, ``geom2`` = the foot geom, ``reduce = netforce``)
    reports the number of their contacts and the net force of the ground on the geom in {w} —
    the sum over those contacts of ``mj_contactForce`` rotated to {w} — computed by MuJoCo in
    the step, so the plant reads every foot's force with one slice of ``sensordata``. Sensors
    are passive: the physics is unchanged. Unnamed foot geoms get a name (``vffasa_geom_<id>``).
    """
    by_id = {int(g.id): g for g in spec.geoms}
    for ids in feet_geoms:
        for g in ids:
            if not by_id[g].name:
                by_id[g].name = f"vffasa_geom_{g}"
            spec.add_sensor(
                name=f"vffasa_contact_{by_id[g].name}",
                type=mujoco.mjtSensor.mjSENS_CONTACT,
                objtype=mujoco.mjtObj.mjOBJ_GEOM,
                objname="vffasa_ground",
                reftype=mujoco.mjtObj.mjOBJ_GEOM,
                refname=by_id[g].name,
                intprm=[_CONTACT_FOUND_FORCE, _REDUCE_NETFORCE, 1],
            )
    sensed = _compile(spec, robot)
    if sensed.ngeom != model.ngeom or not np.array_equal(sensed.geom_bodyid, model.geom_bodyid):
        raise MuJoCoModelError(f"MuJoCo's geoms of {robot.urdf_path.name} moved when sensed")
    return sensed


def _add_actuators(spec: mujoco.MjSpec, robot: Robot) -> None:
    """A torque motor on every 1-DoF joint, clipped at the URDF's effort limit."""
    full = robot.full_model
    effort = np.asarray(full.effortLimit, dtype=float)
    for joint in spec.joints:
        if joint.type not in (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE):
            continue
        act = spec.add_actuator(
            name=f"vffasa_motor_{joint.name}",
            target=joint.name,
            trntype=mujoco.mjtTrn.mjTRN_JOINT,
        )
        act.gear = [1.0, 0, 0, 0, 0, 0]
        limit = np.inf
        if full.existJointName(joint.name):
            jid = full.getJointId(joint.name)
            if full.joints[jid].nv == 1:
                limit = float(effort[full.joints[jid].idx_v])
        if 0.0 < limit < 1e300:
            act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
            act.ctrlrange = [-limit, limit]
        else:
            act.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE


def _compile(spec: mujoco.MjSpec, robot: Robot) -> mujoco.MjModel:
    try:
        return spec.compile()
    except ValueError as exc:
        raise _compile_error(robot, exc) from None


def _rigid_group(model: mujoco.MjModel, bid: int) -> set[int]:
    """Bodies rigidly attached to body ``bid``: up the tree through joint-less bodies."""
    group = {bid}
    b = bid
    while model.body_jntnum[b] == 0 and model.body_parentid[b] != 0:
        b = int(model.body_parentid[b])
        group.add(b)
    return group


def _lowest_point(model: mujoco.MjModel, data: mujoco.MjData, g: int) -> float:
    """World z [m] of the lowest point of geom ``g`` (exact for spheres, else its bounding box)."""
    c = data.geom_xpos[g]
    if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE:
        return float(c[2] - model.geom_size[g][0])
    R = data.geom_xmat[g].reshape(3, 3)
    half = model.geom_aabb[g][3:]
    return float(c[2] - np.abs(R[2]) @ half)


def _set_reference(
    model: mujoco.MjModel, data: mujoco.MjData, robot: Robot, q_ref: np.ndarray
) -> None:
    """Put MuJoCo at the URDF's reference configuration (base at the origin)."""
    full = robot.full_model
    data.qpos[:] = 0.0
    data.qpos[3] = 1.0
    for j in range(2, full.njoints):
        if full.joints[j].nq != 1:
            continue
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, str(full.names[j]))
        if jid >= 0:
            data.qpos[model.jnt_qposadr[jid]] = q_ref[full.joints[j].idx_q]


def _index(
    model: mujoco.MjModel,
    robot: Robot,
    terrain: Terrain,
    mu: float,
    settings: MuJoCoSettings,
    foot_links: list[str],
    foot_geoms: list[tuple[int, ...]],
    ground: int,
    offset: float,
    dropped: tuple[str, ...],
) -> MuJoCoModel:
    names, qadr, dadr, act, eff = [], [], [], [], []
    for j in range(model.njnt):
        if int(model.jnt_type[j]) not in (
            int(mujoco.mjtJoint.mjJNT_HINGE),
            int(mujoco.mjtJoint.mjJNT_SLIDE),
        ):
            continue
        names.append(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j))
        qadr.append(int(model.jnt_qposadr[j]))
        dadr.append(int(model.jnt_dofadr[j]))
        act.append(-1)
        eff.append(np.inf)
    actuator = np.array(act, dtype=int)
    for a in range(model.nu):
        j = int(model.actuator_trnid[a][0])
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j)
        k = names.index(name)
        actuator[k] = a
        if model.actuator_ctrllimited[a]:
            eff[k] = float(model.actuator_ctrlrange[a][1])
    geom_foot = np.full(model.ngeom, -1, dtype=int)
    for i, ids in enumerate(foot_geoms):
        geom_foot[list(ids)] = i
    # The foot geoms' contact sensors, in foot order (:func:`_add_contact_sensors`).
    sensed = [(i, g) for i, ids in enumerate(foot_geoms) for g in ids]
    adr = [
        int(model.sensor_adr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, name)])
        for name in (f"vffasa_contact_{model.geom(g).name}" for _, g in sensed)
    ]
    return MuJoCoModel(
        model=model,
        robot=robot,
        terrain=terrain,
        mu=mu,
        settings=settings,
        joint_names=tuple(names),
        joint_qpos=np.array(qadr, dtype=int),
        joint_dof=np.array(dadr, dtype=int),
        actuator_of_joint=actuator,
        effort_limit=np.array(eff, dtype=float),
        foot_bodies=tuple(
            mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, link) for link in foot_links
        ),
        foot_sites=tuple(
            mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, f"vffasa_foot_{f.name}")
            for f in robot.feet
        ),
        foot_geoms=tuple(foot_geoms),
        ground_geom=ground,
        ground_offset=offset,
        root_body=1,
        dropped_inertials=dropped,
        geom_foot=geom_foot,
        contact_sensor_adr=np.array(adr, dtype=int),
        contact_sensor_foot=np.array([i for i, _ in sensed], dtype=int),
    )
