"""The simulated robot: forward dynamics with only the forces a contact can transmit.

The plant integrates Pinocchio's articulated-body algorithm (``pin.aba``) of its own
:class:`vffasa.Robot` — which may differ from the controller's model (full inertia vs the
controller's diagonal one, parameter errors) — at a fixed step (0.002 s, as the paper).

Contact model, the paper's massless legs made explicit:

* A stance foot is a point fixed in the world (its *anchor*). The commanded foot force acts at the
  anchor on the torso link that carries the leg, through that link point's Jacobian (eq. 23, 27).
* A foot cannot pull: a commanded force with a normal component ≤ 0 applies zero.
* Friction: a tangential force beyond the true (circular) cone μ f_n saturates at μ f_n in the
  commanded direction and the foot **slips**: while slipping, its anchor follows the tangential
  velocity of the link point it loads; it sticks again as soon as the command returns inside
  the cone. Each slip is logged.
* Torso torques saturate at the joint effort limits (URDF, or a given limit).
* Joint damping f_r = −c q̇ acts on the torso joints (eq. 7).

``ideal=True`` makes explicit the contact assumption the paper leaves unstated (its MATLAB plant
applies the allocation as computed): every commanded force of a stance foot is applied exactly —
no slip and a foot may pull. The allocator is unaffected (it keeps its own μ). Torso torques
still saturate at the joints' effort limits: those are the robot's actuators, not the ground
(with them removed too, the paper's diagonal controller model diverges within 0.1 s on the
``paper`` scenario: the torque saturation is what bounds it).

The integrator is semi-implicit Euler (``v ← v + a dt``, ``q ← q ⊕ v dt``) by default, or
classical RK4 for accuracy studies.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from vffasa.errors import ScenarioError
from vffasa.measurement import Contacts, MeasuredState
from vffasa.option import OptionError
from vffasa.robot import PointJacobians, Robot, point_jacobians
from vffasa.sim.integrator import Integrator
from vffasa.sim.terrain import Terrain

__all__ = ["ExternalForce", "Plant", "PlantStep", "RigidPlant"]

# The ufunc np.clip dispatches to, and the C function np.einsum calls when not asked to optimize:
# the same results without their Python dispatch, a few microseconds a step (NumPy >= 2, 1.x).
try:
    from numpy._core.multiarray import c_einsum as _einsum
    from numpy._core.umath import clip as _clip  # type: ignore[attr-defined]
except ImportError:  # pragma: no cover
    from numpy.core.multiarray import c_einsum as _einsum  # type: ignore[no-redef]
    from numpy.core.umath import clip as _clip  # type: ignore[no-redef]


@dataclass(frozen=True)
class ExternalForce:
    """A force applied to a body point, e.g. a push.

    Attributes:
        joint_id: Reduced-model joint whose body is pushed.
        local_point: Point of application in that joint's frame [m].
        force: Force in the world frame [N].
    """

    joint_id: int
    local_point: np.ndarray
    force: np.ndarray


@dataclass(slots=True)
class PlantStep:
    """What the plant applied during one step.

    Attributes:
        forces: Applied world foot forces (n_feet, 3) [N]; zero for swing feet.
        torques: Applied torso torques (n_torso,) [N m].
        slipping: Whether each foot slipped (n_feet,).
        saturated: Whether each torso torque hit its limit (n_torso,).
        generalized: The generalized force of the applied foot forces and torso torques,
            B̂_true u_applied (nv,) at the step's start, Pinocchio's coordinates [N, N m]
            (pushes and damping not included).
    """

    forces: np.ndarray
    torques: np.ndarray
    slipping: np.ndarray
    saturated: np.ndarray
    generalized: np.ndarray | None = None


class RigidPlant:
    """Forward dynamics of a robot standing on point feet.

    The plant decides nothing about contact by itself: a contact schedule (the gait) changes its
    stance set through :meth:`lift_off`, :meth:`move_swing_foot` and :meth:`touch_down`, and it
    reports the stance set it then has through :meth:`contacts`. A foot slips by the rule above;
    on a terrain a sliding foot stays on the surface and takes its normal.

    Args:
        robot: The plant's model.
        mu: Friction coefficient of the ground (true circular cone).
        dt: Integration step [s].
        torque_limit: Torso torque limits [N m] (default: the URDF's effort limits).
        gravity: Whether gravity acts (switch off for conservation tests).
        damping: Whether joint damping acts.
        integrator: Semi-implicit Euler (default) or RK4 (:class:`vffasa.sim.Integrator`, or
            its value "semi-implicit" / "rk4").
        terrain: The ground a sliding foot stays on (default: the plane z = 0).
        ideal: Apply every commanded stance-foot force exactly (no slip, a foot may pull);
            ``mu`` is then unused. Torso torques still saturate at ``torque_limit``.
    """

    #: The plant's name in run logs and on the command line (``--plant rigid``).
    name = "rigid"

    def __init__(
        self,
        robot: Robot,
        mu: float = 0.5,
        dt: float = 0.002,
        torque_limit: float | Sequence[float] | None = None,
        gravity: bool = True,
        damping: bool = True,
        integrator: Integrator | str = Integrator.SEMI_IMPLICIT,
        terrain: Terrain | None = None,
        ideal: bool = False,
    ) -> None:
        if not (np.isfinite(mu) and mu > 0):
            raise ScenarioError(f"friction coefficient mu must be > 0, got {mu}")
        if not (np.isfinite(dt) and dt > 0):
            raise ScenarioError(f"time step dt must be > 0, got {dt}")
        try:
            integrator = Integrator.parse(integrator)
        except OptionError as exc:
            raise ScenarioError(str(exc)) from None
        self.robot = robot
        self.terrain = terrain
        self._foot_names = robot.foot_names
        self._stance_names: dict[tuple[bool, ...], tuple[str, ...]] = {}
        self.model = robot.model.copy()
        if not gravity:
            self.model.gravity = pin.Motion.Zero()
        self.data = self.model.createData()
        self.mu = float(mu)
        self.dt = float(dt)
        self.integrator = integrator
        self.ideal = bool(ideal)
        self.damping = robot.damping if damping else np.zeros(robot.nv)
        self.n_feet = len(robot.feet)
        self._foot_joints = tuple(f.joint_id for f in robot.feet)
        self._up = [[0.0, 0.0, 1.0]] * self.n_feet  # every normal +z: level ground
        self.torque_limit = robot.torso_effort_limits if torque_limit is None else torque_limit
        self.normals = np.tile([0.0, 0.0, 1.0], (self.n_feet, 1))
        self.q = robot.standing_configuration()
        self.v = np.zeros(robot.nv)
        self.anchors = robot.nominal_foot_positions()
        self.stance = np.ones(self.n_feet, dtype=bool)
        self._foot_jacobians = PointJacobians(robot.support_mask(self._foot_joints))
        self._no_slip = np.zeros(self.n_feet, dtype=bool)
        self._no_slip.flags.writeable = False  # shared by the steps where no foot slips
        self._no_saturation = np.zeros(robot.n_torso, dtype=bool)
        self._no_saturation.flags.writeable = False  # shared by the steps where none saturates

    # ------------------------------------------------------------------ settings
    @property
    def normals(self) -> np.ndarray:
        """Each foot's unit ground normal in {w} (n_feet, 3), read-only.

        Set it whole (``plant.normals = ...``) or through :meth:`touch_down` and :meth:`reset`:
        the plant then notes once whether the ground is level (every normal +z), which its
        contact rule checks every step. An in-place write raises instead of being missed.
        """
        return self._normals_view

    @normals.setter
    def normals(self, normals: np.ndarray) -> None:
        self._normals = np.array(normals, dtype=float).reshape(self.n_feet, 3)
        self._normals_changed()

    def _normals_changed(self) -> None:
        self._level = self._normals.tolist() == self._up
        self._normals_view = self._normals.view()
        self._normals_view.flags.writeable = False

    @property
    def torque_limit(self) -> np.ndarray:
        """Torso torque limits (n_torso,) [N m], read-only (set it whole)."""
        return self._torque_limit

    @torque_limit.setter
    def torque_limit(self, limit: float | Sequence[float] | np.ndarray) -> None:
        n = self.robot.n_torso
        values = np.broadcast_to(np.asarray(limit, dtype=float), (n,)).copy()
        values.flags.writeable = False
        self._torque_limit, self._limits = values, values.tolist()

    # ------------------------------------------------------------------ state
    def reset(
        self,
        q: np.ndarray,
        v: np.ndarray,
        anchors: np.ndarray,
        stance: np.ndarray | None = None,
        normals: np.ndarray | None = None,
    ) -> None:
        """Set the state, the feet's world anchor points and which feet are in stance."""
        self.q = self.robot.check_configuration(q).copy()
        self.v = self.robot.check_velocity(v).copy()
        self.anchors = np.array(anchors, dtype=float).reshape(self.n_feet, 3)
        self.stance = (
            np.ones(self.n_feet, dtype=bool) if stance is None else np.asarray(stance, bool).copy()
        )
        if normals is not None:
            self.normals = normals

    # ------------------------------------------------------------------ measurement
    def measure(self) -> MeasuredState:
        """The true joint state, as a perfect sensor would give it to a driver."""
        return MeasuredState.from_arrays(self.q, self.v, self.robot.torso_joints)

    def contacts(self) -> Contacts:
        """The stance feet the plant has now, with their true world points and normals.

        The arrays are fresh copies, the caller's to keep or change.
        """
        mask = self.stance
        flags = tuple(mask.tolist())
        names = self._stance_names.get(flags)
        if names is None:
            names = tuple(f for f, s in zip(self._foot_names, flags, strict=True) if s)
            self._stance_names[flags] = names
        if len(names) == self.n_feet:  # every foot down: copies, cheaper than a mask's gather
            return Contacts(names, self.anchors.copy(), self.normals.copy(), self.terrain is None)
        return Contacts(names, self.anchors[mask], self.normals[mask], self.terrain is None)

    # ------------------------------------------------------------------ contact changes
    def lift_off(self, foot: int) -> None:
        """Foot ``foot`` (index into the robot's feet) leaves the ground."""
        self.stance[foot] = False

    def move_swing_foot(self, foot: int, position: np.ndarray) -> None:
        """Where a swing foot is now [m] (logged and shown; it carries no force)."""
        self.anchors[foot] = position

    def touch_down(self, foot: int, point: np.ndarray, normal: np.ndarray | None = None) -> None:
        """Foot ``foot`` lands on the world point ``point`` with surface normal ``normal``."""
        self.anchors[foot] = point
        if normal is not None:
            self._normals[foot] = normal
            self._normals_changed()
        self.stance[foot] = True

    def link_points(self, q: np.ndarray | None = None) -> np.ndarray:
        """World positions (n_feet, 3) of the link points that carry the feet in the reference."""
        return self.robot.foot_positions(self.q if q is None else q)

    # ------------------------------------------------------------------ contact
    def realizable(
        self, forces: np.ndarray, stance: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """The forces the contacts can transmit, and which feet slip.

        Args:
            forces: Commanded world foot forces (n_feet, 3) [N].
            stance: Stance mask (default: the plant's).

        Returns:
            Applied forces (n_feet, 3) and the slip mask (n_feet,).
        """
        applied, slipping, _ = self._realizable(forces, self.stance if stance is None else stance)
        return applied, slipping

    def _realizable(
        self, forces: np.ndarray, stance: np.ndarray | Sequence[bool]
    ) -> tuple[np.ndarray, np.ndarray, bool]:
        """:meth:`realizable`, and whether any foot slips."""
        flags = stance.tolist() if isinstance(stance, np.ndarray) else list(stance)
        if self.ideal:  # every stance force exactly as commanded
            on = np.asarray(flags, dtype=bool)[:, None]
            applied = np.where(on, np.asarray(forces, dtype=float).reshape(self.n_feet, 3), 0.0)
            return applied, np.zeros(self.n_feet, dtype=bool), False
        if self._level:
            return self._realizable_level(forces, flags)
        mu = self.mu
        normals = self._normals.tolist()
        rows: list[tuple[float, float, float]] = []
        slips: list[bool] = []
        # A few feet: scalar arithmetic is cheaper than a dozen small-array numpy calls.
        for on, f, nrm in zip(flags, forces.tolist(), normals, strict=True):
            slip = False
            row = (0.0, 0.0, 0.0)
            if on:
                fn = f[0] * nrm[0] + f[1] * nrm[1] + f[2] * nrm[2]
                if fn > 0.0:  # a foot cannot pull
                    t0, t1, t2 = f[0] - fn * nrm[0], f[1] - fn * nrm[1], f[2] - fn * nrm[2]
                    ft = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
                    scale = 1.0
                    if ft > mu * fn:
                        scale = mu * fn / ft
                        slip = True
                    row = (
                        fn * nrm[0] + scale * t0,
                        fn * nrm[1] + scale * t1,
                        fn * nrm[2] + scale * t2,
                    )
            rows.append(row)
            slips.append(slip)
        applied = np.array(rows, dtype=float).reshape(self.n_feet, 3)
        return applied, np.array(slips, dtype=bool), any(slips)

    def _realizable_level(
        self, forces: np.ndarray, flags: list[bool]
    ) -> tuple[np.ndarray, np.ndarray, bool]:
        """:meth:`_realizable` with every normal +z: f_n = f_z, the tangential part (f_x, f_y, 0).

        The general rule's products with the normal's 0 and 1 are exact, so this gives its
        values (up to the sign of a zero); a foot in stance that neither pulls nor slips
        applies its command as it is, and when every foot does, the command is copied whole.
        """
        mu = self.mu
        rows = forces.tolist()
        slips = None
        for i, on in enumerate(flags):
            f = rows[i]
            fz = f[2]
            if not (on and fz > 0.0):  # a swing foot, or a foot that would pull
                rows[i] = [0.0, 0.0, 0.0]
                if slips is None:
                    slips = [False] * len(flags)
                continue
            fx, fy = f[0], f[1]
            ft = math.sqrt(fx * fx + fy * fy)
            if ft > mu * fz:  # beyond the cone: saturate at μ f_n, in the commanded direction
                scale = mu * fz / ft
                rows[i] = [scale * fx, scale * fy, fz]
                if slips is None:
                    slips = [False] * len(flags)
                slips[i] = True
        if slips is None:  # every foot down, inside its cone
            return forces.copy(), self._no_slip, False
        applied = np.array(rows, dtype=float).reshape(self.n_feet, 3)
        return applied, np.array(slips, dtype=bool), any(slips)

    # ------------------------------------------------------------------ dynamics
    def _generalized_force(
        self,
        q: np.ndarray,
        v: np.ndarray,
        forces: np.ndarray,
        torques: np.ndarray,
        external: Sequence[ExternalForce],
    ) -> tuple[np.ndarray, np.ndarray]:
        """τ = E_τ τ + Σ J_iᵀ f_i + Σ J_pushᵀ f_push − c q̇, and the feet's link-point Jacobians."""
        tau, jac, _ = self._forces(q, v, forces, torques, external)
        return tau, jac

    def _forces(
        self,
        q: np.ndarray,
        v: np.ndarray,
        forces: np.ndarray,
        torques: np.ndarray,
        external: Sequence[ExternalForce],
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """:meth:`_generalized_force`, and the generalized force of the feet and torso alone.

        Without pushes that is E_τ τ + Σ J_iᵀ f_i, from which τ subtracts the damping (one
        product for both); with pushes None (the caller forms it).
        """
        model, data = self.model, self.data
        pin.computeJointJacobians(model, data, q)  # also the forward kinematics
        if not external:  # the feet alone: their buffers are kept between steps
            jac = self._foot_jacobians(data.J, self.anchors)
            generalized = _einsum("kin,ki->n", jac, forces)  # B̂ u of the feet and torso alone
            generalized[6:] += torques
            return generalized - self.damping * v, jac, generalized
        joints = self._foot_joints + tuple(e.joint_id for e in external)
        pushed = [data.oMi[e.joint_id].act(e.local_point) for e in external]
        points = np.vstack([self.anchors, *pushed])
        jac = point_jacobians(data.J, points, self.robot.support_mask(joints))
        all_forces = np.vstack([forces, *(e.force for e in external)])
        tau = _einsum("kin,ki->n", jac, all_forces)
        tau[6:] += torques
        tau -= self.damping * v
        return tau, jac[: self.n_feet], None  # with pushes: the caller forms B̂ u

    def _acceleration(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        return np.array(pin.aba(self.model, self.data, q, v, tau), dtype=float)  # a copy

    def step(
        self,
        forces: np.ndarray,
        torques: np.ndarray,
        external: Sequence[ExternalForce] = (),
    ) -> PlantStep:
        """Advance one step under commanded foot forces and torso torques (zero-order hold).

        Args:
            forces: Commanded world foot forces (n_feet, 3) [N] (rows of swing feet ignored).
            torques: Commanded torso torques (n_torso,) [N m].
            external: Other forces (pushes).

        Returns:
            What was applied.
        """
        applied, slipping, slips = self._realizable(np.asarray(forces, dtype=float), self.stance)
        tq = np.asarray(torques, dtype=float)
        limit = self._torque_limit
        # A few joints: the comparison in scalars; the arrays only when a torque saturates.
        if any([abs(x) > lim for x, lim in zip(tq.tolist(), self._limits, strict=True)]):
            saturated = np.abs(tq) > limit
            tq = _clip(tq, -limit, limit)  # np.clip's ufunc, without its Python dispatch
        else:
            saturated = self._no_saturation
            tq = tq.copy()
        q, v, dt = self.q, self.v, self.dt
        tau, jac, generalized = self._forces(q, v, applied, tq, external)
        if self.integrator is Integrator.SEMI_IMPLICIT:
            a = pin.aba(self.model, self.data, q, v, tau)  # read once, before the next call
            v_next = v + a * dt
            q_next = pin.integrate(self.model, q, v_next * dt)
        else:
            v_next, q_next = self._rk4(q, v, applied, tq, external)
        if slips:
            # A slipping foot follows the tangential velocity of the link point it loads.
            point_vel = _einsum("kin,n->ki", jac, v_next)
            n = self._normals
            tangential = point_vel - _einsum("ki,ki->k", point_vel, n)[:, None] * n
            self.anchors = self.anchors + np.where(slipping[:, None], tangential * dt, 0.0)
            if self.terrain is not None:
                # A sliding foot stays on the ground and takes the normal of where it is.
                for i in np.nonzero(slipping)[0]:
                    self.anchors[i] = self.terrain.on_surface(self.anchors[i][:2])
                    self._normals[i] = self.terrain.normal(*self.anchors[i][:2])
                self._normals_changed()
        self.q, self.v = q_next, v_next
        if generalized is None:  # with pushes: the feet's and torso's part on its own
            generalized = _einsum("kin,ki->n", jac, applied)
            generalized[6:] += tq
        return PlantStep(applied, tq, slipping, saturated, generalized)

    def _rk4(
        self,
        q: np.ndarray,
        v: np.ndarray,
        forces: np.ndarray,
        torques: np.ndarray,
        external: Sequence[ExternalForce],
    ) -> tuple[np.ndarray, np.ndarray]:
        model, dt = self.model, self.dt

        def deriv(qi: np.ndarray, vi: np.ndarray) -> np.ndarray:
            tau, _ = self._generalized_force(qi, vi, forces, torques, external)
            return self._acceleration(qi, vi, tau)

        a1 = deriv(q, v)
        v2 = v + 0.5 * dt * a1
        q2 = pin.integrate(model, q, 0.5 * dt * v)
        a2 = deriv(q2, v2)
        v3 = v + 0.5 * dt * a2
        q3 = pin.integrate(model, q, 0.5 * dt * v2)
        a3 = deriv(q3, v3)
        v4 = v + dt * a3
        q4 = pin.integrate(model, q, dt * v3)
        a4 = deriv(q4, v4)
        dq = dt / 6.0 * (v + 2 * v2 + 2 * v3 + v4)
        v_next = v + dt / 6.0 * (a1 + 2 * a2 + 2 * a3 + a4)
        return v_next, pin.integrate(model, q, dq)

    # ------------------------------------------------------------------ diagnostics
    def energy(self) -> float:
        """Kinetic plus potential energy [J] of the current state."""
        kinetic = pin.computeKineticEnergy(self.model, self.data, self.q, self.v)
        potential = pin.computePotentialEnergy(self.model, self.data, self.q)
        return float(kinetic + potential)

    def momentum(self) -> np.ndarray:
        """Spatial momentum (linear, angular about the world origin) in {w} (6,)."""
        pin.computeCentroidalMomentum(self.model, self.data, self.q, self.v)
        com = self.data.com[0]
        h = self.data.hg
        lin = np.asarray(h.linear, dtype=float)
        ang = np.asarray(h.angular, dtype=float) + np.cross(com, lin)
        return np.concatenate([lin, ang])


#: The rigid plant's former name.
Plant = RigidPlant
