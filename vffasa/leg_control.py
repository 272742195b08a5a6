"""Joint torques for the whole robot: stance legs, swing legs and the joints that are neither.

The controller and the allocator work on the reduced model (legs massless and locked). A robot —
or the MuJoCo plant — has legs with mass and takes joint torques. :class:`LegController` maps the
allocation to every joint of Pinocchio's *full* model, so the same code drives MuJoCo or a robot:

* **Stance leg** (foot force f [N], the ground's force on the foot in {w}, from the allocator):
  ``τ = −J_legᵀ f + h_leg + N M_ll (ω_n² (q_ref − q) − 2 ζ_n ω_n q̇)``. The first term is the
  massless leg of the paper (section II.A); ``h_leg`` (the leg's rows of Pinocchio's
  C(q, v) v + G(q)) holds the leg's own weight and velocity terms, so the ground sees f and not
  f plus the leg's weight; the last term is a posture PD projected on the null space
  N = I − J⁺J of the foot Jacobian, which exists when a leg has more joints than the foot has
  directions (the crocodile's 4-DoF legs): it holds the leg's redundant motion at the reference
  pose without changing the foot force (N τ lies in null(J), orthogonal to range(Jᵀ)).
* **Swing leg** (a target foot position, velocity and acceleration in {w}): a Cartesian impedance
  about the swing trajectory plus the inverse-dynamics feed-forward of the leg,
  ``τ = M_ll J⁺ (a_d + ω_s² (p_d − p) + 2 ζ_s ω_s (ṗ_d − ṗ) − J̇ v) + h_leg + N (posture PD)``,
  with M_ll the leg's block of the mass matrix (the base's acceleration is not known ahead and is
  left out). The impedance is shaped by the leg's inertia (:class:`LegGains`).
* **Other joints** (head, tail; neither torso nor leg):
  ``τ = M_jj (ω_j² (q_ref − q) − 2 ζ_j ω_j q̇) + h_j``, PD to the reference pose plus their
  gravity and bias rows.
* **Torso joints**: the allocator's torques, unchanged.

Every joint torque is then clipped at the URDF's effort limit; :attr:`LegCommand.saturated` says
which were (the plant only ever sees what an actuator can give).

Cost: everything fixed by the model, the gains and the posture is built once in the constructor
(index maps, the PD gains as one matrix on the stacked inputs, the gather of the legs' inertia
blocks, the [[Jᵀ, y], [λI, 0]] buffer, live views of Pinocchio's M, J, nle and foot placements),
so a step is three Pinocchio calls — CRBA in the WORLD convention, which also leaves the joint
placements and Jacobians in {w}, the bias forces, and the frame placements — and ~20 numpy
operations on stacked (n_feet, ...) arrays (one batched LAPACK solve), the same count for any
number of legs: the inputs are one vector z = [q, v, f, τ_torso, 0, 1, τ_pd] (one finiteness
test; the PD accelerations are one product with it; a swing foot's force row reads its 0; the
PD joints' torques are built in its tail, so one gather of z orders every joint's torque). The
legs must have equal joint counts. z lives in one buffer whose parts (q, v, the torques' rows)
are views made once, and the skew blocks −[p]× are one product into a buffer. On the 2-core Xeon
here one call costs ~25 µs in a tight loop over the recorded inputs of the paper run (~27 µs
before the z buffer, 35 µs before these measures; ``bench --plant mujoco`` measures it inside
the loop, where it costs more: the rest of the tick has the caches).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from vffasa.errors import ConfigurationError, URDFError
from vffasa.legs import LegKinematics
from vffasa.measurement import MeasuredState
from vffasa.robot import Dynamics, Robot

__all__ = ["LegCommand", "LegController", "LegGains", "SwingTarget"]

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

try:  # numpy's batched LAPACK solve itself, without np.linalg.solve's ~3 µs of Python checks
    from numpy.linalg import _umath_linalg

    _solve: Callable[[np.ndarray, np.ndarray], np.ndarray] = _umath_linalg.solve
except (ImportError, AttributeError):  # pragma: no cover - a numpy without the private module
    _solve = np.linalg.solve
_WORLD = pin.Convention.WORLD
try:  # the clip ufunc itself, without np.clip's Python dispatch
    from numpy._core.umath import clip as _clip_ufunc  # type: ignore[attr-defined]

    _clip: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray] = _clip_ufunc
except ImportError:  # pragma: no cover - another numpy layout
    _clip = np.clip


def _structural_zero(model: pin.Model, data: pin.Data, q: np.ndarray) -> int | None:
    """Flat index (in M.T's entries) of an entry M[r, c], r < c, zero by the tree's structure.

    Joints r and c on different branches (neither supports the other): CRBA writes only each
    joint's row over its subtree, so the entry stays at its initial zero. Checked after a CRBA
    at ``q``; None when the model has no such pair (a single chain).
    """
    pin.crba(model, data, q, _WORLD)
    M = data.M
    for c in range(2, model.njoints):
        for r in range(1, c):
            if r in model.supports[c] or model.joints[r].nv != 1 or model.joints[c].nv != 1:
                continue
            i, j = model.joints[r].idx_v, model.joints[c].idx_v
            if M[i, j] == 0.0 and M[j, i] == 0.0:
                return int(j * model.nv + i)
    return None


@dataclass(frozen=True, slots=True)
class LegGains:
    """Gains of :class:`LegController`, as natural frequencies shaped by the legs' own inertia.

    A PD on a 0.15-kg ankle with fixed N m/rad gains is either too soft for a 1-kg knee or
    unstable at a 2-ms control period (an explicit damping gain above 2 I / dt diverges). Every
    PD here is therefore written as an acceleration, ω² e + 2 ζ ω ė, multiplied by the inertia it
    acts on (the leg's block M_ll of the mass matrix, or a joint's diagonal entry), so each loop
    has the stated frequency whatever the link masses, and stays stable while ω dt ≪ 1.

    Attributes:
        swing_frequency: Natural frequency of a swing foot's Cartesian impedance [Hz].
        swing_damping: Its damping ratio.
        posture_frequency: Natural frequency of the null-space posture PD [Hz].
        posture_damping: Its damping ratio.
        joint_frequency: Natural frequency of the head/tail joints' PD [Hz].
        joint_damping: Its damping ratio.
        damping: Damping λ of the pseudoinverse J⁺ = Jᵀ (J Jᵀ + λ² I)⁻¹ [m].
    """

    swing_frequency: float = 8.0
    swing_damping: float = 1.0
    posture_frequency: float = 3.0
    posture_damping: float = 1.0
    joint_frequency: float = 4.0
    joint_damping: float = 1.0
    damping: float = 1e-3

    def pd(self, which: str) -> tuple[float, float]:
        """(ω², 2 ζ ω) of ``"swing"``, ``"posture"`` or ``"joint"`` [1/s², 1/s]."""
        w = 2.0 * np.pi * float(getattr(self, f"{which}_frequency"))
        return w * w, 2.0 * float(getattr(self, f"{which}_damping")) * w


@dataclass(frozen=True, slots=True)
class SwingTarget:
    """Where a swing foot should be.

    Attributes:
        position: World position (3,) [m].
        velocity: World velocity (3,) [m/s].
        acceleration: World acceleration (3,) [m/s²].
    """

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray


class LegCommand(NamedTuple):
    """Joint torques of the whole robot for one control step.

    A named tuple (immutable, and built in a third of a frozen dataclass's time: it is made
    every control step).

    Attributes:
        torques: Every joint's torque after clipping, in Pinocchio's velocity order without the
            base (nv − 6,) [N m].
        unclipped: The same before clipping [N m].
        saturated: Which joints hit their effort limit (nv − 6,).
        leg_torques: Each foot's leg joint torques after clipping (n_feet, n_leg) [N m]
            (legs of different sizes: padded with NaN).
        foot_positions: World foot positions the torques were computed at (n_feet, 3) [m].
        elapsed: Wall time of :meth:`LegController.command` [s].
    """

    torques: np.ndarray
    unclipped: np.ndarray
    saturated: np.ndarray
    leg_torques: np.ndarray
    foot_positions: np.ndarray
    elapsed: float


class LegController:
    """Joint torques of every joint of a robot's full model from the allocation (module docstring).

    Args:
        robot: A robot whose URDF has legs (crocodile-full, solo12, go2, anymal, ...).
        gains: Gains (default :class:`LegGains`).
        posture: Reference joint positions by name (default: the robot's reference
            configuration) for the null-space posture and the other joints.

    Raises:
        URDFError: A foot without leg joints.
        ConfigurationError: Non-finite or negative gains.
    """

    def __init__(
        self,
        robot: Robot,
        gains: LegGains | None = None,
        posture: Mapping[str, float] | None = None,
    ) -> None:
        self.robot = robot
        self.gains = gains or LegGains()
        for name in LegGains.__slots__:
            value = getattr(self.gains, name)
            if not (np.isfinite(value) and value >= 0):
                raise ConfigurationError(f"leg gain {name} = {value}; expected finite and >= 0")
        self.kinematics = LegKinematics(robot)
        model = robot.full_model
        self.model = model
        self.data = model.createData()
        legs = self.kinematics.legs
        sizes = {len(leg.idx_v) for leg in legs}
        if len(sizes) != 1:
            raise URDFError(
                f"legs of {robot.name} have {sorted(sizes)} joints; the leg layer needs legs of "
                "equal joint count"
            )
        self.n_leg = sizes.pop()
        self.n_feet = len(legs)
        self.frame_ids = [leg.frame_id for leg in legs]
        self.leg_v = np.array([leg.idx_v for leg in legs], dtype=int)  # (n_feet, n_leg)
        self.leg_q = np.array([leg.idx_q for leg in legs], dtype=int)
        torso = {model.getJointId(n) for n in robot.torso_joints}
        self.torso_v = np.array([model.joints[j].idx_v for j in sorted(torso)], dtype=int)
        self._torso_order = np.array(
            [model.joints[model.getJointId(n)].idx_v for n in robot.torso_joints], dtype=int
        )
        in_leg = set(self.leg_v.ravel().tolist())
        other = [
            j
            for j in range(2, model.njoints)
            if j not in torso and model.joints[j].idx_v not in in_leg
        ]
        self.other_v = np.array([model.joints[j].idx_v for j in other], dtype=int)
        self.other_q = np.array([model.joints[j].idx_q for j in other], dtype=int)
        #: Names of the joints neither torso nor leg (head, tail).
        self.other_joints = tuple(str(model.names[j]) for j in other)
        q_ref = np.asarray(robot.reference_configuration, dtype=float).copy()
        for name, value in (posture or {}).items():
            if not model.existJointName(name):
                raise ConfigurationError(f"posture names an unknown joint {name!r}")
            q_ref[model.joints[model.getJointId(name)].idx_q] = float(value)
        self.q_ref = q_ref
        eff = np.asarray(model.effortLimit, dtype=float)[6:].copy()
        eff[~(eff > 0) | (eff > 1e300)] = np.inf
        #: Effort limit of every joint (nv − 6,) [N m].
        self.effort_limit = eff
        # Everything below is fixed by the model, the gains and the posture, so one step is a
        # handful of array operations on preallocated buffers (no per-leg Python loop).
        nv, nq = model.nv, model.nq
        k, nl = self.n_feet, self.n_leg
        self._kn = k * nl
        frames = [model.frames[f] for f in self.frame_ids]
        # Each foot's Jacobian on the joints that move it (its supports), for a swing foot's ṗ.
        self._foot_mask = np.zeros((k, 1, nv))
        for i, fr in enumerate(frames):
            for s_ in model.supports[fr.parentJoint]:
                if s_ > 0:
                    jm = model.joints[s_]
                    self._foot_mask[i, 0, jm.idx_v : jm.idx_v + jm.nv] = 1.0
        # The "PD joints": every leg joint (foot-major, the rows of leg_v), then the head/tail.
        # Their acceleration command ω² (q_ref − q) − 2 ζ ω q̇ is  Kq (q_ref − q) − Kv v  (each
        # row has one gain), and the torque  M_sel a + h_sel  with M_sel the leg blocks M_ll and
        # the head/tail diagonal entries of M, gathered from CRBA's upper triangle.
        sel_v = np.r_[self.leg_v.ravel(), self.other_v].astype(int)
        sel_q = np.r_[self.leg_q.ravel(), self.other_q].astype(int)
        n_sel = sel_v.size
        kp_p, kd_p = self.gains.pd("posture")
        kp_j, kd_j = self.gains.pd("joint")
        kp = np.r_[np.full(self._kn, kp_p), np.full(self.other_v.size, kp_j)]
        kd = np.r_[np.full(self._kn, kd_p), np.full(self.other_v.size, kd_j)]
        self._sel_v = sel_v
        self._sel_out = sel_v - 6
        # The inputs as one vector z = [q, v, f (3 k), τ_torso, 0, 1]: one finiteness test, and
        # the accelerations as one product  a = [−Kq  −Kv  0  0  0  Kq q_ref] z  (the
        # quaternion's columns are zero); the trailing 0 is the row of a swing foot's force.
        kq = np.zeros((n_sel, nq))
        kq[np.arange(n_sel), sel_q] = kp
        kv = np.zeros((n_sel, nv))
        kv[np.arange(n_sel), sel_v] = kd
        nt = robot.n_torso
        self._f0 = nq + nv
        self._nq = nq
        self._nz = nq + nv + 3 * k + nt
        # z ends with room for the PD joints' torques (n_sel,), written in place, so that one
        # gather of z puts them and the torso torques in velocity order.
        self._kz = np.hstack(
            [-kq, -kv, np.zeros((n_sel, 3 * k + nt + 1)), (kq @ self.q_ref)[:, None]]
        )
        self._kz = np.hstack([self._kz, np.zeros((n_sel, n_sel))])
        self._z_tail = np.r_[0.0, 1.0, np.zeros(n_sel)]
        self._w0 = self._nz + 2  # the torques' slice of z
        self._z_size = self._w0 + n_sel
        # z lives in one buffer, so its parts are views made once: q, v, the PD joints' torques
        # y, and the legs' rows of y flat and per foot (k, n_leg).
        self._z = np.zeros(self._z_size)
        self._z_q, self._z_v = self._z[:nq], self._z[nq : nq + nv]
        self._z_y = self._z[self._w0 :]
        self._z_y_leg_flat = self._z_y[: self._kn]
        self._z_y_legs = self._z_y_leg_flat.reshape(k, nl)
        self._jts = np.empty((k, nl, 1))  # Jᵀ s of each leg
        self._jts_flat = self._jts.reshape(-1)
        self._f_shape = (k, 3)
        self._force_rows: dict[bytes, np.ndarray] = {}
        # M[r, c] with r ≤ c (CRBA fills the upper triangle) is entry c · nv + r of M.T's rows.
        a, b = sel_v[:, None], sel_v[None, :]
        self._m_index = np.maximum(a, b) * nv + np.minimum(a, b)
        block = np.zeros((n_sel, n_sel), dtype=bool)
        for i in range(k):
            block[i * nl : (i + 1) * nl, i * nl : (i + 1) * nl] = True
        block[np.arange(self._kn, n_sel), np.arange(self._kn, n_sel)] = True
        # Entries outside the blocks read an entry of M that is zero by the tree's structure
        # (two joints on different branches: CRBA never writes it), checked here after a CRBA,
        # so the gather needs no mask; without one, the gather is masked each step.
        self._m_block: np.ndarray | None = block.astype(float)
        zero = _structural_zero(model, self.data, q_ref)
        if zero is not None:
            self._m_index[~block] = zero
            self._m_block = None
        # Leg Jacobians: the world-aligned point Jacobian  [I, −[p]×] J_world  of each foot on its
        # leg's columns; _x holds [I, −[p]×] per foot (its identity block is constant).
        # Index of each leg's columns of J (6, nv) in J.T's row-major entries: (k, 6, n_leg).
        self._j_index = self.leg_v[:, None, :] * 6 + np.arange(6)[None, :, None]
        self._x = np.zeros((k, 3, 6))
        self._x[:, :, :3] = np.eye(3)
        self._neg_skew = np.zeros((3, 9))  # p @ _neg_skew = −[p]×, row-major
        self._neg_skew[2, 1], self._neg_skew[1, 2], self._neg_skew[2, 3] = 1.0, -1.0, -1.0
        self._neg_skew[0, 5], self._neg_skew[1, 6], self._neg_skew[0, 7] = 1.0, 1.0, -1.0
        self._skew = np.empty((k, 9))  # feet @ _neg_skew
        self._skew_blocks = self._skew.reshape(k, 3, 3)
        # B = [[Jᵀ, y_leg], [λ I, 0]] (k, n_leg + 3, 4), so that one product [J | λ I] B gives
        # [A | J y] with A = J Jᵀ + λ² I; J, Jᵀ and [J | λ I] are views of it.
        self._b = np.zeros((k, nl + 3, 4))
        self._b[:, nl:, :3] = self.gains.damping * np.eye(3)
        self._j_leg_t = self._b[:, :nl, :3]  # (k, n_leg, 3)
        self._j_leg = self._j_leg_t.transpose(0, 2, 1)  # (k, 3, n_leg)
        self._j_aug = self._b[:, :, :3].transpose(0, 2, 1)  # (k, 3, n_leg + 3)
        self._b_y = self._b[:, :nl, 3]  # (k, n_leg)
        self._c = np.empty((k, 3, 4))
        self._c_a, self._c_jy = self._c[:, :, :3], self._c[:, :, 3:]
        self._swing_pd = self.gains.pd("swing")
        self._zero_nv = np.zeros(nv)
        self._out_leg = self.leg_v - 6
        covered = np.r_[sel_v, self._torso_order] - 6
        if sorted(covered.tolist()) != list(range(nv - 6)):
            raise URDFError(
                f"the leg layer needs 1-DoF joints below the free flyer; {robot.name} has "
                f"{nv - 6} joint velocities and {covered.size} leg, head/tail and torso joints"
            )
        # Every joint is a PD joint (z's torque slice) or a torso joint (z's torso torques).
        self._out_order = np.empty(nv - 6, dtype=int)
        self._out_order[covered] = np.r_[self._w0 + np.arange(n_sel), self._nz - nt + np.arange(nt)]
        self._neg_limit = -self.effort_limit
        self._views_of: pin.Data | None = None
        # For the LegMapping interface: the full model's 1-DoF joints in q/v order.
        self._joint_names = tuple(str(model.names[j]) for j in range(2, model.njoints))
        torso_set = set(self.torso_v.tolist())
        self._non_torso = np.array(
            [i for i in range(model.nv - 6) if i + 6 not in torso_set], dtype=int
        )
        self._non_torso_names = tuple(self._joint_names[i] for i in self._non_torso)
        self._state_maps: dict[tuple[str, ...], np.ndarray] = {}
        self._stance_layouts: dict[tuple[str, ...], tuple[list[bool], np.ndarray]] = {}
        self._no_torso_torque = np.zeros(robot.n_torso)
        self._no_torso_torque.flags.writeable = False
        self._swing: dict[int, SwingTarget] = {}

    # ---------------------------------------------------------- ControlStep's LegMapping
    def set_swing(self, swing: Mapping[int, SwingTarget] | None) -> None:
        """Swing targets :meth:`joint_torques` uses from now on (by foot index; None: none)."""
        self._swing = dict(swing or {})

    def reset(self) -> None:
        """Forget swing targets (a :class:`vffasa.control_step.LegMapping` method)."""
        self._swing = {}

    def joint_torques(
        self, state: MeasuredState, dynamics: Dynamics, forces: np.ndarray
    ) -> tuple[tuple[str, ...], np.ndarray]:
        """Every joint's torque except the torso's, as a control step's leg layer.

        Implements :class:`vffasa.control_step.LegMapping`: ``state`` must measure every joint of
        the URDF (a robot driver does), ``forces`` are the stance feet's (rows of
        ``dynamics.stance``); the swing feet follow :meth:`set_swing`'s targets.

        Raises:
            ConfigurationError: A joint of the URDF that the measurement lacks.
        """
        q, v = self._full_state(state)
        layout = self._stance_layouts.get(dynamics.stance)
        if layout is None:  # per stance set: the feet's mask and the rows of the stance feet
            names = self.robot.foot_names
            layout = (
                [f in dynamics.stance for f in names],
                np.array([names.index(f) for f in dynamics.stance], dtype=int),
            )
            self._stance_layouts[dynamics.stance] = layout
        stance, rows = layout
        f_all = np.zeros((self.n_feet, 3))
        f_all[rows] = forces
        cmd = self.command(q, v, stance, f_all, self._no_torso_torque, self._swing)
        return self._non_torso_names, cmd.torques[self._non_torso]

    def _full_state(self, state: MeasuredState) -> tuple[np.ndarray, np.ndarray]:
        index = self._state_maps.get(state.joint_names)
        if index is None:
            position = {n: i for i, n in enumerate(state.joint_names)}
            missing = [n for n in self._joint_names if n not in position]
            if missing:
                raise ConfigurationError(
                    f"the leg layer needs every joint of the URDF measured; missing {missing}"
                )
            index = np.array([position[n] for n in self._joint_names], dtype=int)
            self._state_maps[state.joint_names] = index
        q = np.empty(self.model.nq)
        v = np.empty(self.model.nv)
        q[0:3], q[3:7] = state.base_position, state.base_quaternion
        v[0:3], v[3:6] = state.base_linear_velocity, state.base_angular_velocity
        q[7:] = np.asarray(state.joint_positions, dtype=float)[index]
        v[6:] = np.asarray(state.joint_velocities, dtype=float)[index]
        return q, v

    def command(
        self,
        q: np.ndarray,
        v: np.ndarray,
        stance: Sequence[bool],
        forces: np.ndarray,
        torso_torques: np.ndarray,
        swing: Mapping[int, SwingTarget] | None = None,
    ) -> LegCommand:
        """Joint torques for one step.

        Args:
            q: Measured full-model configuration (nq,).
            v: Measured full-model velocity (nv,).
            stance: Whether each robot foot is in stance (n_feet,).
            forces: World ground forces on the feet (n_feet, 3) [N]; rows of swing feet ignored.
            torso_torques: The allocator's torso torques (n_torso,) [N m], in the robot's order.
            swing: Targets of swing feet by foot index; a swing foot without one holds its
                posture (null-space PD and bias compensation only).

        Returns:
            The clipped torques of every joint and which saturated.

        Raises:
            ConfigurationError: Non-finite inputs or wrong shapes.
        """
        t0 = time.perf_counter()
        model, data = self.model, self.data
        k, nq = self.n_feet, self._nq
        forces = np.asarray(forces, dtype=float)
        if forces.shape != self._f_shape:
            raise ConfigurationError(f"forces has shape {forces.shape}; expected ({k}, 3) [N]")
        # z = [q, v, f, τ_torso, 0, 1, room for torques]: one test of every input before any
        # arithmetic, so a bad input raises without numpy's warnings on the way.
        z = self._z  # written whole: the inputs, then the tail's 0, 1 and zeroed torque room
        try:
            np.concatenate((q, v, forces.reshape(-1), torso_torques, self._z_tail), out=z)
        except ValueError:  # not one vector of z's size
            raise ConfigurationError(
                f"q, v, torso_torques of shapes {np.shape(q)}, {np.shape(v)}, "
                f"{np.shape(torso_torques)}; expected ({nq},), ({model.nv},), "
                f"({self.robot.n_torso},)"
            ) from None
        # z · z is finite when every entry is (a NaN or ±inf makes it NaN or +inf without a
        # floating-point flag: no warning); only a finite z that overflows it takes the exact
        # test.
        if not math.isfinite(z.dot(z)) and not np.isfinite(z).all():
            self._raise_non_finite(*self._split(z))
        q, v = self._z_q, self._z_v
        if data is not self._views_of:
            self._bind(data)
        m_flat, nle, J6, j_flat, foot_t = self._views
        # CRBA in the WORLD convention also leaves data.oMi and data.J (the joint Jacobians in
        # {w}), so two Pinocchio calls give M (upper triangle), C v + G and every Jacobian; one
        # more places the frames, whose foot translations are live views (:meth:`_bind`).
        pin.crba(model, data, q, _WORLD)
        pin.nonLinearEffects(model, data, q, v)
        pin.updateFramePlacements(model, data)
        feet = np.array(foot_t)
        x = self._x
        np.dot(feet, self._neg_skew, out=self._skew)  # −[p]× of each foot, row-major
        x[:, :, 3:] = self._skew_blocks
        # (k, 3, n_leg), world-aligned: [I, −[p]×] times each leg's columns of J (k, 6, n_leg),
        # written into B's Jᵀ block.
        np.matmul(x, j_flat[self._j_index], out=self._j_leg)
        J_t = self._j_leg_t
        # PD accelerations of every leg and head/tail joint, shaped by their inertia: y = M_sel a.
        M_sel = m_flat[self._m_index]  # upper-triangle entries (column-major M)
        if self._m_block is not None:
            M_sel *= self._m_block
        y = self._z_y  # the PD joints' torques, built in place: M_sel a, then + h − Jᵀ s
        M_sel.dot(self._kz.dot(z), out=y)
        # The null-space posture term N M_ll a = y − Jᵀ A⁻¹ J y, so neither J⁺ nor N is formed:
        # one product [J | λ I] B = [A | J y], one batched solve of A against J y (and the swing
        # accelerations).
        self._b_y[...] = self._z_y_legs
        np.matmul(self._j_aug, self._b, out=self._c)
        A = self._c_a
        idx = [i for i in swing if not stance[i]] if swing else ()
        if idx:
            rhs = np.zeros((k, 3, 2))
            rhs[:, :, 0:1] = self._c_jy
            pin.forwardKinematics(model, data, q, v, self._zero_nv)
            kp, kd = self._swing_pd
            for i in idx:
                target = swing[i]  # type: ignore[index]
                pos = np.asarray(target.position, dtype=float)
                vel = np.asarray(target.velocity, dtype=float)
                acc = np.asarray(target.acceleration, dtype=float)
                if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(vel))):
                    raise ConfigurationError(f"swing target of foot {i} is not finite")
                p_dot = ((x[i] @ J6) * self._foot_mask[i]) @ v
                drift = pin.getFrameClassicalAcceleration(
                    model, data, self.frame_ids[i], _LWA
                ).linear
                rhs[i, :, 1] = acc + kp * (pos - feet[i]) + kd * (vel - p_dot) - drift
            sol = _solve(A, rhs)  # (k, 3, 2)
            s = sol[:, :, 0:1]
            # Swing: M_ll J⁺ a_cmd = M_ll Jᵀ A⁻¹ a_cmd (zero for the other legs).
            y[: self._kn] += M_sel[: self._kn, : self._kn] @ (J_t @ sol[:, :, 1:2]).reshape(-1)
        else:
            s = _solve(A, self._c_jy)  # (k, 3, 1)
        # Stance: −Jᵀ f (the stance feet's rows of z, a swing foot's the trailing 0); posture:
        # y − Jᵀ A⁻¹ J y; plus the bias rows h of every PD joint.
        mask = np.asarray(stance, dtype=bool)
        rows = self._force_rows.get(mask.tobytes())
        s += z[self._stance_force_rows(mask) if rows is None else rows]
        y += nle[self._sel_v]
        np.matmul(J_t, s, out=self._jts)
        self._z_y_leg_flat -= self._jts_flat
        full = z[self._out_order]  # PD joints' and torso torques in velocity order
        if not math.isfinite(full.dot(full)) and not np.isfinite(full).all():
            self._raise_non_finite(*self._split(z))  # finite inputs: a singular leg Jacobian
        clipped = _clip(full, self._neg_limit, self.effort_limit)
        return LegCommand(
            clipped,
            full,
            clipped != full,  # saturated: |τ| > limit (τ is finite)
            clipped[self._out_leg],
            feet,
            time.perf_counter() - t0,
        )

    def _bind(self, data: pin.Data) -> None:
        """Views of ``data`` that Pinocchio writes in place: M, nle, J and the foot translations.

        M and J are column-major, so their transposes' flat views index M[r, c] as c · nv + r and
        J[r, c] as c · 6 + r; ``data.oMf[f].translation`` is a view of the frame's placement.
        """
        foot_t = tuple(data.oMf[f].translation for f in self.frame_ids)
        self._views = (data.M.T.reshape(-1), data.nle, data.J, data.J.T.reshape(-1), foot_t)
        self._views_of = data

    def _stance_force_rows(self, mask: np.ndarray) -> np.ndarray:
        """Rows of z (k, 3, 1) holding each foot's force, or the trailing 0 for a swing foot.

        Cached by the stance set (``mask.tobytes()``).
        """
        if mask.shape != (self.n_feet,):
            raise ConfigurationError(
                f"stance has shape {mask.shape}; expected ({self.n_feet},) booleans"
            )
        rows = self._f0 + np.arange(3 * self.n_feet).reshape(self.n_feet, 3, 1)
        rows[~mask] = self._nz
        self._force_rows[mask.tobytes()] = rows
        return rows

    def _split(self, z: np.ndarray) -> tuple[np.ndarray, ...]:
        """The parts of z (q, v, forces, torso torques), for the error message."""
        nq, f0 = self.model.nq, self._f0
        f1 = f0 + 3 * self.n_feet
        return z[:nq], z[nq:f0], z[f0:f1].reshape(self.n_feet, 3), z[f1 : self._nz]

    @staticmethod
    def _raise_non_finite(*inputs: np.ndarray) -> None:
        """Name the non-finite input of :meth:`command` (or say none was)."""
        for label, x in zip(("q", "v", "forces", "torso"), inputs, strict=True):
            if not np.all(np.isfinite(x)):
                raise ConfigurationError(f"leg layer input {label} is not finite: {x}")
        raise ConfigurationError(
            "leg layer: finite inputs gave non-finite joint torques (a singular leg Jacobian "
            "with LegGains.damping = 0?)"
        )
