"""The reduced rigid-body model the controller works on: a floating base, torso joints and feet.

:class:`Robot` loads any URDF into Pinocchio with a free-flyer root, keeps the named torso joints,
locks every other joint (legs, head, tail) at a reference configuration and lumps its mass into its
parent body (Pinocchio's ``buildReducedModel``). This is the paper's simplification of section
II.A: the legs are massless force sources, only their contact forces are modelled.

Coordinates are Pinocchio's: ``q = [p (3), quaternion xyzw (4), torso joints]``,
``v = [linear (3), angular (3), torso rates]`` with the base velocity in the base (LOCAL) frame.
:mod:`vffasa.state` converts to and from the paper's ordering
``[roll, pitch, yaw, px, py, pz, q_f1, q_h1]``.

During stance a foot is a point fixed in the world. Its Jacobian (eq. 22–24) is that of the point of
its torso link that coincides with the world foot position, not of a frame fixed in the URDF: the
massless leg keeps the foot still while the link moves.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from vffasa.errors import (
    ConfigurationError,
    JointTypeError,
    PhysicalInertiaWarning,
    StanceError,
    UnknownNameError,
    URDFError,
)
from vffasa.inertia import check_urdf_inertias
from vffasa.native_stderr import captured_stderr
from vffasa.urdf_checks import check_urdf
from vffasa.urdf_reader import link_inertials

__all__ = ["Dynamics", "Foot", "PointJacobians", "Robot", "point_jacobians"]

#: Largest base distance from the world origin [m] a configuration may have (far beyond any
#: run; beyond ~1e150 m Pinocchio's inertia products overflow into NaN).
MAX_BASE_POSITION = 1e6
#: Largest speed [m/s or rad/s] a velocity may have (beyond ~1e150 the Coriolis terms overflow).
MAX_SPEED = 1e6

#: Largest quaternion-norm drift that is silently normalized; anything further is rejected.
QUATERNION_TOLERANCE = 1e-3


@dataclass(frozen=True)
class Foot:
    """A foot of the reduced model.

    Attributes:
        name: Short name used in the API ("rf", "lf", ...).
        frame: Name of the URDF frame (link) at the contact point.
        frame_id: Frame index in the reduced model.
        joint_id: Index of the reduced-model joint that carries the foot (its torso link).
        nominal_position: Position [m] in the base frame at the reference configuration.
        hip_frame: Name of the frame where the leg attaches, when the URDF has a leg.
    """

    name: str
    frame: str
    frame_id: int
    joint_id: int
    nominal_position: np.ndarray
    hip_frame: str | None = None


@dataclass(slots=True)
class Dynamics:
    """Rigid-body terms of the reduced model at one state (eq. 7 and 22–24).

    All arrays are in Pinocchio's coordinates (base velocity in the LOCAL frame) and in SI units.

    Attributes:
        q: Configuration (nq,).
        v: Velocity (nv,).
        M: Joint-space inertia matrix (nv, nv) [kg, kg m, kg m^2] (CRBA).
        nle: Nonlinear effects C(q, v) v + G(q) (nv,) [N, N m] (RNEA with zero acceleration).
        gravity: Generalized gravity G(q) (nv,) [N, N m].
        damping_force: Joint damping force f_r = -c v (nv,) [N m].
        rotation: Base orientation ^wR_b (3, 3).
        stance: Names of the stance feet, in the order of the rows below.
        foot_positions: World positions of the stance feet (k, 3) [m].
        foot_jacobians: World-aligned linear Jacobians (k, 3, nv) of the link points that coincide
            with the stance feet, so that ``foot_jacobians[i] @ v`` is that point's velocity [m/s].
        n_torso: Number of torso joints (the last ``n_torso`` entries of v).
    """

    q: np.ndarray
    v: np.ndarray
    M: np.ndarray
    nle: np.ndarray
    gravity: np.ndarray
    damping_force: np.ndarray
    rotation: np.ndarray
    stance: tuple[str, ...]
    foot_positions: np.ndarray
    foot_jacobians: np.ndarray
    n_torso: int

    @property
    def nv(self) -> int:
        """Dimension of the velocity space."""
        return int(self.v.shape[0])


# Maps p (3,) to the row-major entries of its skew matrix [p]x (9,): skew(p).ravel() = p @ _SKEW.
_SKEW = np.zeros((3, 9))
_SKEW[2, 1], _SKEW[1, 2], _SKEW[2, 3] = -1.0, 1.0, 1.0
_SKEW[0, 5], _SKEW[1, 6], _SKEW[0, 7] = -1.0, -1.0, 1.0

# The point Jacobian J_lin − [p]× J_ang is linear in [1, p]: stacking Y = _POINT_MAP @ J (12, nv),
# rows (r, a) = (1, p_x, p_y, p_z) × (x, y, z), gives all k Jacobians as one product
# [1, p_i] (k, 4) @ Y (4, 3 nv), so one step costs two small matrix products for every foot.
_POINT_MAP_3D = np.zeros((4, 3, 6))
_POINT_MAP_3D[0, :, :3] = np.eye(3)
for _c in range(3):
    _POINT_MAP_3D[1 + _c, :, 3:] = -_SKEW[_c].reshape(3, 3)
_POINT_MAP = _POINT_MAP_3D.reshape(12, 6)
_F64 = np.dtype(float)


def point_jacobians(J: np.ndarray, points: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """World-aligned linear Jacobians (k, 3, nv) of body points at world positions ``points``.

    The velocity of the body point at p is v_O + ω × p = J_lin − [p]× J_ang in Pinocchio's WORLD
    convention (``data.J`` after ``computeJointJacobians``), masked to the joints that move it.
    """
    k = points.shape[0]
    nv = J.shape[1]
    x = np.empty((k, 4))
    x[:, 0] = 1.0
    x[:, 1:] = points
    jac = (x @ (_POINT_MAP @ J[:6]).reshape(4, 3 * nv)).reshape(k, 3, nv)
    jac *= mask
    return jac


class PointJacobians:
    """:func:`point_jacobians` for a fixed set of bodies, its buffers kept between calls.

    The same products as :func:`point_jacobians` (bit for bit), without its per-call allocation
    of the ``[1, p]`` rows and with the mask stored flat, like the product it masks.

    Args:
        mask: 0/1 mask (k, 1, nv) of the velocity entries that move each body
            (:meth:`Robot.support_mask`).
    """

    def __init__(self, mask: np.ndarray) -> None:
        k, _, nv = mask.shape
        self._x = np.ones((k, 4))
        self._mask = np.repeat(mask, 3, axis=1).reshape(k, 3 * nv)
        self._shape = (k, 3, nv)

    def __call__(self, J: np.ndarray, points: np.ndarray) -> np.ndarray:
        """Fresh world-aligned linear Jacobians (k, 3, nv) of the bodies' points at ``points``.

        Args:
            J: Pinocchio's WORLD joint Jacobians (6, nv) (``data.J``).
            points: World positions (k, 3) [m].
        """
        x = self._x
        x[:, 1:] = points
        jac = x @ (_POINT_MAP @ J).reshape(4, -1)
        jac *= self._mask
        jac.shape = self._shape
        return jac


@dataclass
class Robot:
    """Reduced model of a legged robot: free-flyer base, torso joints, feet.

    Build one with :meth:`from_urdf` or :func:`vffasa.robots.load`. The constructor is internal.

    Attributes:
        name: Robot name.
        model: Reduced Pinocchio model (free-flyer + torso joints).
        full_model: Pinocchio model of the whole URDF with a free-flyer root (legs included).
        reference_configuration: Configuration of ``full_model`` at which the other joints are
            locked (base at the origin, level).
        torso_joints: Names of the kept torso joints, in velocity order.
        feet: The feet, in a fixed order.
        urdf_path: Path of the URDF the model was read from.
        inertia_problems: Physical-validity problems found in the URDF's inertias.
    """

    name: str
    model: pin.Model
    full_model: pin.Model
    reference_configuration: np.ndarray
    torso_joints: tuple[str, ...]
    feet: tuple[Foot, ...]
    urdf_path: Path
    inertia_problems: tuple[str, ...] = ()
    data: pin.Data = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self.data = self.model.createData()
        self._foot_index = {f.name: i for i, f in enumerate(self.feet)}
        self._damping = np.asarray(self.model.damping, dtype=float).copy()
        self._mass = float(pin.computeTotalMass(self.model))
        self._joint_mask_cache: dict[tuple[int, ...], np.ndarray] = {}
        # Columns of v that move each foot's link (its joint's support), as a 0/1 mask.
        self._support_mask = self.support_mask(tuple(f.joint_id for f in self.feet))
        self._stance_cache: dict[
            tuple[str, ...] | None,
            tuple[tuple[str, ...], tuple[int, ...], np.ndarray, np.ndarray],
        ] = {}
        self._neg_damping = -self._damping
        self._nv = int(self.model.nv)
        self._n_torso = len(self.torso_joints)
        self._q_shape = (int(self.model.nq),)
        self._v_shape = (self._nv,)
        self._bind_views()

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_urdf(
        cls,
        path: str | Path,
        torso_joints: Sequence[str] = (),
        feet: Mapping[str, str] | None = None,
        reference_q: np.ndarray | Mapping[str, float] | None = None,
        name: str | None = None,
        hips: Mapping[str, str] | None = None,
    ) -> Robot:
        """Load a URDF as a reduced model.

        Args:
            path: URDF file.
            torso_joints: Names of the 1-DoF joints to keep (the actuated torso). Every other joint
                is locked at ``reference_q`` and its subtree's mass lumped into its parent.
            feet: Map from a short foot name to the URDF frame at the contact point, e.g.
                ``{"rf": "rf_foot", ...}``. Default: the four frames ``rf_foot lf_foot rh_foot
                lh_foot``.
            reference_q: Configuration of the URDF's joints at which the others are locked: either
                a full configuration vector of the URDF's model without its floating base (nq - 7)
                or a map from joint name to position [rad or m]. Default: all zeros. The feet must
                be below the base there.
            name: Robot name (default: the URDF's).
            hips: Optional map from foot name to the frame where its leg attaches, used for the
                legs' reach and joint torques.

        Returns:
            The reduced robot model.

        Raises:
            URDFError: The file is missing or not a valid URDF.
            UnknownNameError: A torso joint or foot frame that the URDF does not have.
            JointTypeError: A torso joint that is not a 1-DoF joint.
            StanceError: The feet are not below the base at the reference configuration.
        """
        path = Path(path)
        if not path.is_file():
            raise URDFError(f"URDF file not found: {path}")
        check_urdf(path)  # non-physical masses, inertias and joints are errors, named
        problems = check_urdf_inertias(path)
        for problem in problems:
            warnings.warn(problem, PhysicalInertiaWarning, stacklevel=2)
        with captured_stderr() as native:  # urdfdom prints multi-line diagnostics on fd 2
            try:
                full = pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer())
            except (RuntimeError, ValueError) as exc:
                full, error = None, exc
        if full is None:
            text = str(error).strip()
            first = native.first_error() or (text.splitlines()[0] if text else repr(error))
            raise URDFError(f"cannot parse URDF {path}: {first}") from error
        if full.nv < 6:
            raise URDFError(f"URDF {path} produced no floating base")
        feet = (
            dict(feet) if feet is not None else {n: f"{n}_foot" for n in ("rf", "lf", "rh", "lh")}
        )
        if not feet:
            raise StanceError("a robot needs at least one foot; expected feet={'rf': 'frame', ...}")

        joint_names = [str(n) for n in full.names[2:]]  # skip universe and the free flyer
        torso_ids: list[int] = []
        for jn in torso_joints:
            if not full.existJointName(jn):
                raise UnknownNameError("joint", jn, joint_names)
            jid = full.getJointId(jn)
            if full.joints[jid].nq != 1 or full.joints[jid].nv != 1:
                raise JointTypeError(
                    f"torso joint {jn!r} is a {full.joints[jid].shortname()} with "
                    f"nq={full.joints[jid].nq}; expected a 1-DoF revolute or prismatic joint"
                )
            torso_ids.append(jid)
        if len(set(torso_ids)) != len(torso_ids):
            raise JointTypeError(f"torso joints repeat a name: {list(torso_joints)}")

        q_ref = cls._reference_configuration(full, reference_q, joint_names)
        lock = [j for j in range(2, full.njoints) if j not in torso_ids]
        reduced = pin.buildReducedModel(full, lock, q_ref) if lock else full.copy()
        frame_names = [f.name for f in reduced.frames]
        # Joint order of the reduced model may differ from the order given: use the model's.
        kept = tuple(str(n) for n in reduced.names[2:])

        data = reduced.createData()
        q0 = pin.neutral(reduced)
        for jn in kept:
            jid_full = full.getJointId(jn)
            q0[reduced.joints[reduced.getJointId(jn)].idx_q] = q_ref[full.joints[jid_full].idx_q]
        pin.framesForwardKinematics(reduced, data, q0)
        foot_list: list[Foot] = []
        seen: set[str] = set()
        for fname, frame in feet.items():
            if not reduced.existFrame(frame):
                raise UnknownNameError("frame", frame, frame_names)
            if frame in seen:
                raise StanceError(f"foot frame {frame!r} is named for two feet")
            seen.add(frame)
            fid = reduced.getFrameId(frame)
            pos = data.oMf[fid].translation.copy()
            hip = None if hips is None else hips.get(fname)
            if hip is not None and not reduced.existFrame(hip):
                raise UnknownNameError("frame", hip, frame_names)
            foot_list.append(
                Foot(fname, frame, fid, int(reduced.frames[fid].parentJoint), pos, hip)
            )
        zs = np.array([f.nominal_position[2] for f in foot_list])
        if np.any(zs > -0.01):
            bad = [f.name for f in foot_list if f.nominal_position[2] > -0.01]
            raise StanceError(
                f"feet {bad} are not below the base at the reference configuration "
                f"(foot z = {zs.round(4).tolist()} m in the base frame); expected every foot at "
                "least 10 mm below the base: pass a reference_q that puts the robot in stance"
            )
        return cls(
            name=name or str(full.name) or path.stem,
            model=reduced,
            full_model=full,
            reference_configuration=q_ref,
            torso_joints=kept,
            feet=tuple(foot_list),
            urdf_path=path,
            inertia_problems=tuple(problems),
        )

    @staticmethod
    def _reference_configuration(
        full: pin.Model,
        reference_q: np.ndarray | Mapping[str, float] | None,
        joint_names: list[str],
    ) -> np.ndarray:
        q = pin.neutral(full)
        if reference_q is None:
            return q
        if isinstance(reference_q, Mapping):
            for jn, val in reference_q.items():
                if not full.existJointName(jn) or jn not in joint_names:
                    raise UnknownNameError("joint", jn, joint_names)
                joint = full.joints[full.getJointId(jn)]
                if joint.nq != 1:
                    raise JointTypeError(f"reference for {jn!r} needs {joint.nq} values")
                if not np.isfinite(val):
                    raise ConfigurationError(f"reference position of {jn!r} is {val}")
                q[joint.idx_q] = float(val)
            return q
        arr = np.asarray(reference_q, dtype=float).ravel()
        if arr.shape[0] == full.nq:
            arr = arr[7:]
        if arr.shape[0] != full.nq - 7:
            raise ConfigurationError(
                f"reference_q has {arr.shape[0]} entries; expected {full.nq - 7} (the URDF's "
                f"joints without the floating base) or a map from joint name to value"
            )
        if not np.all(np.isfinite(arr)):
            raise ConfigurationError("reference_q has non-finite entries")
        q[7:] = arr
        return q

    # ------------------------------------------------------------------ sizes and names
    @property
    def nq(self) -> int:
        """Dimension of the configuration vector (7 + n_torso)."""
        return int(self.model.nq)

    @property
    def nv(self) -> int:
        """Dimension of the velocity vector (6 + n_torso)."""
        return int(self.model.nv)

    @property
    def n_torso(self) -> int:
        """Number of torso joints."""
        return len(self.torso_joints)

    @property
    def foot_names(self) -> tuple[str, ...]:
        """Names of the feet, in order."""
        return tuple(f.name for f in self.feet)

    @property
    def mass(self) -> float:
        """Total mass [kg] (legs lumped in)."""
        return self._mass

    @property
    def damping(self) -> np.ndarray:
        """Joint damping coefficients c (nv,) [N m s/rad]; zero on the base."""
        return self._damping.copy()

    @property
    def torso_effort_limits(self) -> np.ndarray:
        """URDF effort limits of the torso joints (n_torso,) [N m]."""
        return np.asarray(self.model.effortLimit[6:], dtype=float).copy()

    @property
    def torso_position_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """URDF lower and upper position limits of the torso joints [rad]."""
        return (
            np.asarray(self.model.lowerPositionLimit[7:], dtype=float).copy(),
            np.asarray(self.model.upperPositionLimit[7:], dtype=float).copy(),
        )

    @property
    def standing_height(self) -> float:
        """Base height [m] above flat ground at the reference stance (mean foot depth)."""
        return float(-np.mean([f.nominal_position[2] for f in self.feet]))

    def foot(self, name: str) -> Foot:
        """The foot called ``name``.

        Raises:
            UnknownNameError: No such foot.
        """
        try:
            return self.feet[self._foot_index[name]]
        except KeyError:
            raise UnknownNameError("foot", name, self.foot_names) from None

    # ------------------------------------------------------------------ configurations
    def torso_reference(self) -> np.ndarray:
        """Torso joint positions at the reference configuration (n_torso,) [rad]."""
        ref = self.__dict__.get("_torso_reference")
        if ref is None:  # computed once: scenarios ask for it every step
            ref = np.zeros(self.n_torso)
            for i, jn in enumerate(self.torso_joints):
                j = self.full_model.joints[self.full_model.getJointId(jn)]
                ref[i] = self.reference_configuration[j.idx_q]
            self._torso_reference = ref
        return ref.copy()

    def standing_configuration(self, height: float | None = None) -> np.ndarray:
        """Configuration with the base level at ``height`` [m] (default: the standing height)."""
        q = pin.neutral(self.model)
        q[2] = self.standing_height if height is None else float(height)
        q[7:] = self.torso_reference()
        return q

    def nominal_foot_positions(self, height: float | None = None) -> np.ndarray:
        """World foot positions (n_feet, 3) [m] of the reference stance, base at (0, 0, height).

        With the default height the feet are on the ground plane z = 0.
        """
        h = self.standing_height if height is None else float(height)
        pos = np.array([f.nominal_position for f in self.feet])
        pos[:, 2] += h
        return pos

    def check_configuration(self, q: np.ndarray) -> np.ndarray:
        """Validate ``q``: size, finiteness and quaternion norm.

        A quaternion within ``QUATERNION_TOLERANCE`` of unit norm is normalized (integration
        drift); anything else is rejected, because Pinocchio would silently use it unnormalized.

        Returns:
            The configuration as a float array, quaternion normalized (a copy when changed).

        Raises:
            ConfigurationError: Wrong size, non-finite entries or a far-from-unit quaternion.
        """
        q = np.asarray(q, dtype=float)
        if q.shape != (self.nq,):
            raise ConfigurationError(
                f"q has shape {q.shape}; expected ({self.nq},) = [position (3), quaternion xyzw "
                f"(4), torso joints ({self.n_torso})]"
            )
        if not np.all(np.isfinite(q)):
            raise ConfigurationError(f"q has non-finite entries: {q.tolist()}")
        if float(np.max(np.abs(q[:3]))) > MAX_BASE_POSITION:
            raise ConfigurationError(
                f"base position {q[:3].tolist()} m is beyond {MAX_BASE_POSITION:g} m from the "
                "origin; Pinocchio's products overflow there"
            )
        quat = q[3:7]
        norm = math.sqrt(float(quat @ quat))
        if abs(norm - 1.0) > QUATERNION_TOLERANCE:
            raise ConfigurationError(
                f"base quaternion {quat.tolist()} has norm {norm:.6g}; expected a unit "
                f"quaternion (xyzw) within {QUATERNION_TOLERANCE}"
            )
        if norm != 1.0:
            q = q.copy()
            q[3:7] /= norm
        return q

    def check_velocity(self, v: np.ndarray) -> np.ndarray:
        """Validate ``v``: size and finiteness.

        Raises:
            ConfigurationError: Wrong size or non-finite entries.
        """
        v = np.asarray(v, dtype=float)
        if v.shape != (self.nv,):
            raise ConfigurationError(
                f"v has shape {v.shape}; expected ({self.nv},) = [linear (3), angular (3) in the "
                f"base frame, torso rates ({self.n_torso})]"
            )
        if not np.all(np.isfinite(v)):
            raise ConfigurationError(f"v has non-finite entries: {v.tolist()}")
        if float(np.max(np.abs(v), initial=0.0)) > MAX_SPEED:
            raise ConfigurationError(
                f"v has entries beyond {MAX_SPEED:g} m/s or rad/s: {v.tolist()}; Pinocchio's "
                "products overflow there"
            )
        return v

    def stance_indices(self, stance: Sequence[str] | None) -> list[int]:
        """Indices into :attr:`feet` of the named stance feet (all feet when ``None``).

        Raises:
            UnknownNameError: A name that is not a foot.
            StanceError: A foot named twice.
        """
        if stance is None:
            return list(range(len(self.feet)))
        idx = []
        for name in stance:
            if name not in self._foot_index:
                raise UnknownNameError("foot", name, self.foot_names)
            idx.append(self._foot_index[name])
        if len(set(idx)) != len(idx):
            raise StanceError(f"stance names a foot twice: {list(stance)}")
        return idx

    # ------------------------------------------------------------------ kinematics
    def foot_positions(self, q: np.ndarray) -> np.ndarray:
        """World positions (n_feet, 3) [m] of the foot frames as attached to their links at q."""
        q = self.check_configuration(q)
        pin.forwardKinematics(self.model, self.data, q)
        out = np.empty((len(self.feet), 3))
        for i, f in enumerate(self.feet):
            out[i] = pin.updateFramePlacement(self.model, self.data, f.frame_id).translation
        return out

    def center_of_mass(self, q: np.ndarray) -> np.ndarray:
        """World position [m] of the whole-body centre of mass at q."""
        q = self.check_configuration(q)
        return np.asarray(pin.centerOfMass(self.model, self.data, q), dtype=float).copy()

    def point_jacobians(
        self, q: np.ndarray, links: Sequence[int], points: np.ndarray
    ) -> np.ndarray:
        """World-aligned linear Jacobians (k, 3, nv) of body points (eq. 23).

        Args:
            q: Configuration (nq,), assumed valid (no checks: this is the plant's hot path).
            links: For each point, the index of the reduced-model joint whose body carries it.
            points: World positions (k, 3) [m] of the points at q.
        """
        pin.computeJointJacobians(self.model, self.data, q)
        mask = self.support_mask(tuple(links))
        return point_jacobians(self.data.J, np.asarray(points, dtype=float), mask)

    def support_mask(self, links: tuple[int, ...]) -> np.ndarray:
        """0/1 mask (k, 1, nv) of the velocity entries that move each given joint's body."""
        mask = self._joint_mask_cache.get(links)
        if mask is None:
            mask = np.zeros((len(links), 1, self.nv))
            for i, j in enumerate(links):
                for s in self.model.supports[j]:
                    if s == 0:
                        continue
                    jm = self.model.joints[s]
                    mask[i, 0, jm.idx_v : jm.idx_v + jm.nv] = 1.0
            self._joint_mask_cache[links] = mask
        return mask

    def link_com(self, link: str) -> tuple[int, np.ndarray]:
        """Where a URDF link's own centre of mass is, on the reduced model.

        Returns:
            The index of the reduced-model joint carrying the link, and the link's CoM in that
            joint's frame [m] (from the URDF's ``<inertial>``; the link origin if it has none).

        Raises:
            UnknownNameError: No such link.
        """
        if not self.model.existFrame(link):
            raise UnknownNameError("link", link, [f.name for f in self.model.frames])
        frame = self.model.frames[self.model.getFrameId(link)]
        inertial = link_inertials(self.urdf_path).get(link)
        local = np.zeros(3) if inertial is None else inertial.com
        return int(frame.parentJoint), np.asarray(frame.placement.act(local), dtype=float)

    # ------------------------------------------------------------------ dynamics
    def dynamics(
        self,
        q: np.ndarray,
        v: np.ndarray,
        stance: Sequence[str] | None = None,
        foot_positions: np.ndarray | None = None,
    ) -> Dynamics:
        """Rigid-body terms at (q, v) for the given stance feet.

        Args:
            q: Configuration (nq,).
            v: Velocity (nv,), base part in the LOCAL frame.
            stance: Names of the feet in contact (default: all feet).
            foot_positions: World positions (k, 3) [m] of the stance feet, in ``stance`` order —
                the fixed world points where they stand. Default: where the foot frames are at q
                (the link-attached frames).

        Returns:
            M (CRBA), nle (RNEA), G, f_r, and the world-aligned point Jacobians of eq. (23).

        Raises:
            ConfigurationError: Bad q, v or foot positions.
            UnknownNameError: A stance name that is not a foot.
        """
        q, v = self._checked_state(q, v)
        key = None if stance is None else tuple(stance)
        cached = self._stance_cache.get(key)
        if cached is None:
            cached = self._stance_cache[key] = self._stance_entry(stance)
        names, frame_ids, x, mask = cached
        k = len(names)
        model, data = self.model, self.data
        if data is not self._views_of:
            self._bind_views()
        # One pass: forward kinematics, data.J (WORLD), M (CRBA), nle (RNEA) and G.
        pin.computeAllTerms(model, data, q, v)
        M, nle, g, J = self._views
        if foot_positions is None:
            pos = np.empty((k, 3))
            for row, fid in enumerate(frame_ids):
                pos[row] = pin.updateFramePlacement(model, data, fid).translation
        else:
            pos = np.array(foot_positions, dtype=float)
            if pos.shape != (k, 3):
                raise ConfigurationError(
                    f"foot_positions has shape {pos.shape}; expected ({k}, 3), one world "
                    "point per stance foot"
                )
            if not math.isfinite(sum(pos.ravel().tolist())):
                raise ConfigurationError("foot_positions has non-finite entries")
        # Point Jacobians of eq. (23) for every stance foot at once (see point_jacobians).
        x[:, 1:] = pos
        jac = x @ (_POINT_MAP @ J).reshape(4, -1)
        jac *= mask
        jac.shape = (k, 3, self._nv)
        return Dynamics(
            q,
            v,
            M.copy(),
            nle.copy(),
            g.copy(),
            self._neg_damping * v,
            J[:3, :3].copy(),  # the free flyer's linear block is ^wR_b
            names,
            pos,
            jac,
            self._n_torso,
        )

    def _bind_views(self) -> None:
        """Keep numpy views of data.M, nle, g, J (live: Pinocchio writes them in place)."""
        data = self.data
        self._views = (data.M, data.nle, data.g, data.J)
        self._views_of = data

    def _checked_state(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`check_configuration` and :meth:`check_velocity` with a fast path for arrays."""
        if (
            type(q) is not np.ndarray
            or type(v) is not np.ndarray
            or q.dtype != _F64
            or v.dtype != _F64
            or q.shape != self._q_shape
            or v.shape != self._v_shape
        ):
            return self.check_configuration(q), self.check_velocity(v)
        ql, vl = q.tolist(), v.tolist()
        # One pass per vector: a sum of magnitudes within the bound proves every entry finite
        # and within it (NaN fails the comparison); anything else takes the full checks, which
        # raise and name the cause (or pass: several entries each below the bound).
        if not math.isfinite(sum(ql)) or not sum(map(abs, vl)) <= MAX_SPEED:
            return self.check_configuration(q), self.check_velocity(v)
        if max(abs(ql[0]), abs(ql[1]), abs(ql[2])) > MAX_BASE_POSITION:
            self.check_configuration(q)  # raises
        qx, qy, qz, qw = ql[3:7]
        norm = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
        if norm != 1.0:
            if abs(norm - 1.0) > QUATERNION_TOLERANCE:
                self.check_configuration(q)  # raises
            ql[3:7] = [qx / norm, qy / norm, qz / norm, qw / norm]
            q = np.array(ql)
        return q, v

    def _stance_entry(
        self, stance: Sequence[str] | None
    ) -> tuple[tuple[str, ...], tuple[int, ...], np.ndarray, np.ndarray]:
        """Per-stance constants of :meth:`dynamics`: names, frames, [1, p] buffer, 0/1 mask."""
        idx = self.stance_indices(stance)
        names = tuple(self.feet[i].name for i in idx)
        frame_ids = tuple(self.feet[i].frame_id for i in idx)
        x = np.ones((len(idx), 4))
        # Mask (k, 1, nv) of the joints moving each foot's link, repeated over x, y, z rows.
        mask = np.repeat(self._support_mask[idx], 3, axis=1).reshape(len(idx), 3 * self.nv)
        return names, frame_ids, x, mask
