"""The state map between MuJoCo and Pinocchio's full model of the same URDF.

The two engines describe the floating base differently (``DESIGN.md``):

=================  ===========================================  ==================================
                   MuJoCo free joint                            Pinocchio free flyer
=================  ===========================================  ==================================
position           ``qpos[0:3]`` root origin in {w}             ``q[0:3]`` the same
orientation        ``qpos[3:7]`` quaternion **(w, x, y, z)**    ``q[3:7]`` quaternion (x, y, z, w)
linear velocity    ``qvel[0:3]`` in **{w}**                     ``v[0:3]`` in {b}: ``Rᵀ v_w``
angular velocity   ``qvel[3:6]`` in {b}                         ``v[3:6]`` in {b}
base force         ``qfrc[0:3]`` in {w} (dual of ``qvel``)      ``τ[0:3]`` in {b}: ``Rᵀ f_w``
joints             MuJoCo's body order                          Pinocchio's depth-first order
=================  ===========================================  ==================================

Joints are matched by name. With ``qvel = T v`` (T = blkdiag(R, I₃, P), P the joint permutation)
the accelerations map as ``qacc = T v̇ + Ṫ v`` with ``Ṫ v = [R (ω × v_b); 0; 0]`` (MuJoCo's linear
acceleration is the classical one of the origin in {w}, Pinocchio's the derivative of the body-frame
velocity), so ``M_pin = Tᵀ M_mj T`` and ``nle_pin = Tᵀ (qfrc_bias + M_mj Ṫ v)``;
``tests/test_mujoco_state`` checks both against Pinocchio's CRBA and RNEA at random states.

:meth:`MuJoCoStateMap.measure` builds the :class:`vffasa.measurement.MeasuredState` and
:class:`vffasa.measurement.Contacts` a control step is given, from MuJoCo's state: the base and
torso with the noise of :mod:`vffasa.sim.noise` where the rigid path applies it (base position,
attitude, torso angles; the legs' encoders are exact as the paper names no leg noise), the stance
feet from MuJoCo's contacts, their positions from MuJoCo's foot frames (with the foot-position
noise) and normals from MuJoCo's contact frames.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import mujoco
import numpy as np
import pinocchio as pin

from vffasa.errors import ConfigurationError
from vffasa.measurement import Contacts, MeasuredState
from vffasa.sim.mujoco_model import MuJoCoModel
from vffasa.sim.noise import NoiseModel

__all__ = ["MuJoCoStateMap"]


class MuJoCoStateMap:
    """Convert states and generalized forces between MuJoCo and Pinocchio's full model.

    Args:
        mj: The MuJoCo model (from :func:`vffasa.sim.mujoco_model.build_mujoco_model`).

    Raises:
        ConfigurationError: A joint of Pinocchio's full model that MuJoCo does not have.
    """

    def __init__(self, mj: MuJoCoModel) -> None:
        self.mj = mj
        robot = mj.robot
        full = robot.full_model
        self.full = full
        names: list[str] = []
        pin_q: list[int] = []
        pin_v: list[int] = []
        for j in range(2, full.njoints):
            if full.joints[j].nq != 1:
                raise ConfigurationError(
                    f"joint {full.names[j]!r} has nq={full.joints[j].nq}; the MuJoCo map "
                    "handles 1-DoF joints below the free flyer"
                )
            names.append(str(full.names[j]))
            pin_q.append(int(full.joints[j].idx_q))
            pin_v.append(int(full.joints[j].idx_v))
        index = {n: i for i, n in enumerate(mj.joint_names)}
        missing = [n for n in names if n not in index]
        if missing:
            raise ConfigurationError(f"joints {missing} of the URDF are not in the MuJoCo model")
        order = [index[n] for n in names]
        #: Joint names in Pinocchio's order.
        self.joint_names = tuple(names)
        self.pin_q = np.array(pin_q, dtype=int)
        self.pin_v = np.array(pin_v, dtype=int)
        self.mj_q = mj.joint_qpos[order]
        self.mj_v = mj.joint_dof[order]
        #: Actuator index of each joint, in Pinocchio's velocity order (nv - 6,).
        self.actuator = np.empty(full.nv - 6, dtype=int)
        self.actuator[self.pin_v - 6] = mj.actuator_of_joint[order]
        #: Effort limit of each joint, in Pinocchio's velocity order (nv - 6,) [N m].
        self.effort_limit = np.empty(full.nv - 6)
        self.effort_limit[self.pin_v - 6] = mj.effort_limit[order]
        red = robot.model
        self._torso_full_q = np.array(
            [full.joints[full.getJointId(n)].idx_q for n in robot.torso_joints], dtype=int
        )
        self._torso_red_q = np.array(
            [red.joints[red.getJointId(n)].idx_q for n in robot.torso_joints], dtype=int
        )
        self._foot_sites = np.array(mj.foot_sites, dtype=int)
        # One gather each way: q[i] = qpos[_q_from[i]] (the quaternion reordered wxyz → xyzw) and
        # v[i] = qvel[_v_from[i]] (the linear part still in {w}, rotated after).
        self._q_from = np.empty(full.nq, dtype=int)
        self._q_from[0:7] = (0, 1, 2, 4, 5, 6, 3)
        self._q_from[self.pin_q] = self.mj_q
        self._v_from = np.arange(full.nv)
        self._v_from[self.pin_v] = self.mj_v
        # The reduced model's q and v as gathers of the full model's.
        self._red_q = np.empty(red.nq, dtype=int)
        self._red_q[:7] = np.arange(7)
        self._red_q[self._torso_red_q] = self._torso_full_q
        torso_full_v = [full.joints[full.getJointId(n)].idx_v for n in robot.torso_joints]
        torso_red_v = [red.joints[red.getJointId(n)].idx_v for n in robot.torso_joints]
        self._red_v = np.empty(red.nv, dtype=int)
        self._red_v[:6] = np.arange(6)
        self._red_v[torso_red_v] = torso_full_v
        #: ^wR_b of the state last read by :meth:`to_pinocchio`.
        self.rotation = np.eye(3)
        self._stance_sets: dict[bytes, tuple[tuple[str, ...], np.ndarray]] = {}

    # ------------------------------------------------------------------ states
    def to_pinocchio(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """Pinocchio full-model ``(q, v)`` of MuJoCo's state (new arrays).

        Also leaves the base rotation ^wR_b of that state in :attr:`rotation`.
        """
        q = data.qpos[self._q_from]
        v = data.qvel[self._v_from]
        x, y, z, w = q[3:7].tolist()
        q[3:7] *= 1.0 / math.sqrt(x * x + y * y + z * z + w * w)
        R = pin.Quaternion(q[3:7]).toRotationMatrix()
        v[0:3] = R.T.dot(v[0:3])  # the same BLAS product as R.T @ v[0:3], with less dispatch
        self.rotation = R
        return q, v

    def to_mujoco(self, q: np.ndarray, v: np.ndarray, data: mujoco.MjData) -> None:
        """Write Pinocchio full-model ``(q, v)`` into MuJoCo's ``qpos``, ``qvel``.

        Raises:
            ConfigurationError: Wrong sizes or non-finite entries.
        """
        q = np.asarray(q, dtype=float)
        v = np.asarray(v, dtype=float)
        if q.shape != (self.full.nq,) or v.shape != (self.full.nv,):
            raise ConfigurationError(
                f"full-model state of shapes {q.shape}, {v.shape}; expected ({self.full.nq},) "
                f"and ({self.full.nv},)"
            )
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
            raise ConfigurationError("full-model state is not finite")
        quat = q[3:7] / np.linalg.norm(q[3:7])
        R = pin.Quaternion(quat).toRotationMatrix()
        data.qpos[0:3] = q[0:3]
        data.qpos[3] = quat[3]
        data.qpos[4:7] = quat[0:3]
        data.qvel[0:3] = R @ v[0:3]
        data.qvel[3:6] = v[3:6]
        data.qpos[self.mj_q] = q[self.pin_q]
        data.qvel[self.mj_v] = v[self.pin_v]

    def velocity_map(self, data: mujoco.MjData) -> np.ndarray:
        """T (nv, nv) with ``qvel = T v`` at MuJoCo's current orientation."""
        nv = self.full.nv
        T = np.zeros((nv, nv))
        w, x, y, z = data.qpos[3:7]
        T[0:3, 0:3] = pin.Quaternion(w, x, y, z).normalized().toRotationMatrix()
        T[3:6, 3:6] = np.eye(3)
        T[self.mj_v, self.pin_v] = 1.0
        return T

    def acceleration_to_pinocchio(
        self, data: mujoco.MjData, v: np.ndarray, rotation: np.ndarray | None = None
    ) -> np.ndarray:
        """Pinocchio's v̇ (nv,) from MuJoCo's ``qacc``: ``T⁻¹ (qacc − Ṫ v)``.

        Args:
            data: MuJoCo's data (its ``qacc``).
            v: Pinocchio full-model velocity (nv,) of the state ``qacc`` was computed at.
            rotation: ^wR_b of that state (default: from ``data.qpos``). After ``mj_step``,
                ``qpos`` has moved on while ``qacc`` is still the step's: pass the rotation of
                the state the step started from.
        """
        if rotation is None:
            w, x, y, z = data.qpos[3:7]
            rotation = pin.Quaternion(w, x, y, z).normalized().toRotationMatrix()
        out = data.qacc[self._v_from]
        w_, v_ = v[3:6].tolist(), v[0:3].tolist()  # ω × v_b, without np.cross's overhead
        cross = (
            w_[1] * v_[2] - w_[2] * v_[1],
            w_[2] * v_[0] - w_[0] * v_[2],
            w_[0] * v_[1] - w_[1] * v_[0],
        )
        out[0:3] = rotation.T @ out[0:3]
        out[0:3] -= cross
        return out

    def accelerations_to_pinocchio(
        self, qacc: np.ndarray, v: np.ndarray, rotations: np.ndarray
    ) -> np.ndarray:
        """:meth:`acceleration_to_pinocchio` of many states at once.

        Args:
            qacc: MuJoCo's ``qacc`` of each state (n, nv).
            v: Pinocchio full-model velocities (n, nv).
            rotations: ^wR_b of each state (n, 3, 3).

        Returns:
            Pinocchio's v̇ of each state (n, nv).
        """
        out = np.asarray(qacc, dtype=float)[:, self._v_from]
        v = np.asarray(v, dtype=float)
        lin = np.einsum("kji,kj->ki", rotations, out[:, 0:3])  # Rᵀ qacc_lin, row by row
        out[:, 0:3] = lin - np.cross(v[:, 3:6], v[:, 0:3])
        return out

    def bias_to_pinocchio(self, data: mujoco.MjData, v: np.ndarray, M_mj: np.ndarray) -> np.ndarray:
        """Pinocchio's ``C v + G`` from MuJoCo's ``qfrc_bias``: ``Tᵀ (qfrc_bias + M_mj Ṫ v)``.

        Args:
            data: MuJoCo's data after ``mj_forward`` (its ``qfrc_bias``).
            v: Pinocchio full-model velocity (nv,).
            M_mj: MuJoCo's dense mass matrix (``mj_fullM``) (nv, nv).
        """
        T = self.velocity_map(data)
        tdot_v = np.zeros(self.full.nv)
        tdot_v[0:3] = T[0:3, 0:3] @ np.cross(v[3:6], v[0:3])
        return np.asarray(T.T @ (data.qfrc_bias + M_mj @ tdot_v))

    def generalized_force_to_mujoco(self, tau: np.ndarray, data: mujoco.MjData) -> np.ndarray:
        """MuJoCo ``qfrc`` (nv,) of a Pinocchio generalized force (the dual map ``T⁻ᵀ τ``)."""
        tau = np.asarray(tau, dtype=float)
        out = np.empty(self.full.nv)
        w, x, y, z = data.qpos[3:7]
        out[0:3] = pin.Quaternion(w, x, y, z).normalized().toRotationMatrix() @ tau[0:3]
        out[3:6] = tau[3:6]
        out[self.mj_v] = tau[self.pin_v]
        return out

    def joint_vector_to_ctrl(self, tau_joints: np.ndarray) -> np.ndarray:
        """MuJoCo ``ctrl`` (nu,) from joint torques in Pinocchio's velocity order (nv - 6,)."""
        ctrl = np.zeros(self.mj.model.nu)
        ctrl[self.actuator] = tau_joints
        return ctrl

    def reduced_configuration(self, q_full: np.ndarray) -> np.ndarray:
        """The controller model's configuration (base and torso joints) of a full one."""
        return q_full[self._red_q]

    def reduced_velocity(self, v_full: np.ndarray) -> np.ndarray:
        """The controller model's velocity (base twist and torso rates) of a full one."""
        return v_full[self._red_v]

    def foot_positions(self, data: mujoco.MjData) -> np.ndarray:
        """World positions (n_feet, 3) [m] of the foot frames (after ``mj_kinematics``)."""
        return np.array(data.site_xpos[self._foot_sites])

    # ------------------------------------------------------------------ measurement
    def measure(
        self,
        data: mujoco.MjData,
        stance: Sequence[bool],
        normals: np.ndarray,
        noise: NoiseModel | None = None,
    ) -> tuple[MeasuredState, Contacts, np.ndarray, np.ndarray]:
        """What a driver measures: the joint state and the stance feet.

        Args:
            data: MuJoCo's data (after ``mj_forward`` or ``mj_step``).
            stance: Whether each robot foot is in contact (from MuJoCo's contacts).
            normals: Each foot's contact normal in {w} (n_feet, 3).
            noise: Measurement noise (default none).

        Returns:
            The measured state (every joint of the URDF) and contacts, and the measured
            full-model ``(q, v)``.
        """
        q, v = self.to_pinocchio(data)
        contacts, q, v = self.measure_arrays(data, q, v, stance, normals, noise)
        return MeasuredState.from_arrays(q, v, self.joint_names), contacts, q, v

    def measure_arrays(
        self,
        data: mujoco.MjData,
        q: np.ndarray,
        v: np.ndarray,
        stance: Sequence[bool],
        normals: np.ndarray,
        noise: NoiseModel | None = None,
    ) -> tuple[Contacts, np.ndarray, np.ndarray]:
        """:meth:`measure` from the full-model ``(q, v)`` :meth:`to_pinocchio` returned.

        The loop's path: it builds no :class:`MeasuredState` of every joint (the control step
        takes the reduced one, the leg layer the arrays).

        Returns:
            The measured contacts and full-model ``(q, v)`` (``q`` a new array when noise is
            drawn; the inputs are never written).
        """
        if noise is not None and noise.active:
            q_red = noise.measure_configuration(q[self._red_q])
            q = q.copy()
            q[self._red_q] = q_red
        mask = np.asarray(stance, dtype=bool)
        key = mask.tobytes()
        entry = self._stance_sets.get(key)
        if entry is None:  # names and sites of this stance set, once
            feet = self.mj.robot.foot_names
            names = tuple(f for f, s in zip(feet, mask.tolist(), strict=True) if s)
            entry = self._stance_sets[key] = (names, self._foot_sites[mask])
        names, sites = entry
        positions = data.site_xpos[sites]
        if noise is not None:
            positions = noise.measure_feet(positions)
        return Contacts(names, positions, np.asarray(normals, dtype=float)[mask]), q, v
