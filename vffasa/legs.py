"""Leg kinematics: joint angles that put each stance foot on its world point, and leg joint torques.

The controller treats the legs as massless force sources (section II.A): the allocation gives each
stance foot a contact force f [N] (the ground's force on the foot, in {w}). The paper maps these
"foot contact forces to joint torques via kinematic transformations"; for a massless leg in static
balance that mapping is

    τ_leg = −J_legᵀ f,

with J_leg (3 × n_leg) the world-aligned linear Jacobian of the foot with respect to the leg's own
joints. J_leg is evaluated at the leg angles that put the foot at its world stance point given the
base and torso configuration — found here by damped least-squares inverse kinematics on the full
URDF model, warm-started from the previous solution.

Each result is checked against the URDF's effort limits and the foot's distance from its hip
against the leg's reach (the sum of its segment lengths); a violation is reported in
:attr:`LegTorques.violations`, never clipped away.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from vffasa.errors import ConfigurationError, JointTypeError, URDFError
from vffasa.robot import Dynamics, Robot

__all__ = ["Leg", "LegIKSolution", "LegKinematics", "LegTorques", "make_leg_kinematics"]

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@dataclass(frozen=True)
class Leg:
    """One leg of the full model: the joints between a torso link and a foot.

    Attributes:
        foot: Foot name.
        frame_id: Foot frame index in the full model.
        joint_names: The leg's joints, from the hip down.
        idx_q: Their configuration indices in the full model.
        idx_v: Their velocity indices in the full model.
        effort_limit: URDF effort limits [N m or N] (inf where the URDF gives none).
        lower: Lower position limits [rad or m].
        upper: Upper position limits [rad or m].
        hip_joint: Full-model index of the joint that moves the hip point.
        hip_placement: Hip point in that joint's frame [m].
        reach: Largest hip-to-foot distance [m]: the sum of the leg's segment lengths.
    """

    foot: str
    frame_id: int
    joint_names: tuple[str, ...]
    idx_q: np.ndarray
    idx_v: np.ndarray
    effort_limit: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    hip_joint: int
    hip_placement: np.ndarray
    reach: float


@dataclass(frozen=True)
class LegIKSolution:
    """Result of :meth:`LegKinematics.solve`.

    Attributes:
        q: Configuration of the full model (robot.full_model.nq,): base and torso from the reduced
            configuration, the stance legs' joints from the IK, the others from the warm start.
        stance: Feet solved for, in the order of the arrays below.
        residuals: Foot position errors ‖p_foot(q) − p_target‖ (k,) [m].
        converged: Whether each foot is within the tolerance (k,).
        iterations: Gauss-Newton iterations used.
    """

    q: np.ndarray
    stance: tuple[str, ...]
    residuals: np.ndarray
    converged: np.ndarray
    iterations: int


@dataclass(frozen=True)
class LegTorques:
    """Joint torques of the stance legs, τ_leg = −J_legᵀ f, with their checks.

    Attributes:
        stance: Stance feet, in order.
        q: Full-model configuration the torques were computed at.
        joint_names: Per stance foot, its leg's joint names.
        torques: Per stance foot, the leg's joint torques [N m] (n_leg,).
        effort_limits: Per stance foot, the URDF effort limits [N m].
        hip_distance: Hip-to-foot distance of each stance foot (k,) [m].
        reach: Each stance leg's reach (k,) [m].
        ik_residual: IK foot position error (k,) [m].
        violations: ``"<foot>:effort"`` (a torque above its limit), ``"<foot>:reach"`` (foot out
            of reach), ``"<foot>:ik"`` (IK did not converge).
    """

    stance: tuple[str, ...]
    q: np.ndarray
    joint_names: dict[str, tuple[str, ...]]
    torques: dict[str, np.ndarray]
    effort_limits: dict[str, np.ndarray]
    hip_distance: np.ndarray
    reach: np.ndarray
    ik_residual: np.ndarray
    violations: tuple[str, ...]

    @property
    def ok(self) -> bool:
        """True when no leg violates its effort limits or reach and every IK converged."""
        return not self.violations


class LegKinematics:
    """Inverse kinematics and joint torques of a robot's legs on its full URDF model.

    A leg is the chain of joints between a foot frame and the nearest ancestor that is the base or
    a torso joint. Every leg joint must have one degree of freedom.

    Args:
        robot: A robot whose ``full_model`` has legs (e.g. crocodile-full, solo12, go2).
        damping: Damping λ [m] of the damped least-squares step Δq = Jᵀ(JJᵀ + λ²I)⁻¹ e.
        tol: Foot position tolerance [m].
        max_iter: Iteration cap per :meth:`solve`.
        max_step: Largest joint step per iteration [rad].

    Raises:
        URDFError: A foot without leg joints (the URDF has no legs).
        JointTypeError: A leg joint with more than one degree of freedom.
        ConfigurationError: Non-positive tolerance, damping or iteration cap.
    """

    def __init__(
        self,
        robot: Robot,
        damping: float = 1e-3,
        tol: float = 1e-7,
        max_iter: int = 50,
        max_step: float = 0.5,
    ) -> None:
        if not (damping > 0 and tol > 0 and max_iter >= 1 and max_step > 0):
            raise ConfigurationError(
                f"damping={damping}, tol={tol}, max_iter={max_iter}, max_step={max_step}: "
                "expected all > 0"
            )
        self.robot = robot
        self.damping = float(damping)
        self.tol = float(tol)
        self.max_iter = int(max_iter)
        self.max_step = float(max_step)
        self.model = robot.full_model
        self.data = self.model.createData()
        model = self.model
        torso_full = {model.getJointId(n) for n in robot.torso_joints}
        # Map base and torso coordinates of the reduced model into the full model.
        self._torso_q_full = np.array(
            [model.joints[model.getJointId(n)].idx_q for n in robot.torso_joints], dtype=int
        )
        red = robot.model
        self._torso_q_red = np.array(
            [red.joints[red.getJointId(n)].idx_q for n in robot.torso_joints], dtype=int
        )
        q_ref = np.asarray(robot.reference_configuration, dtype=float).copy()
        pin.framesForwardKinematics(model, self.data, q_ref)
        legs = []
        for foot in robot.feet:
            if not model.existFrame(foot.frame):
                raise URDFError(f"foot frame {foot.frame!r} is not in the full model")
            fid = model.getFrameId(foot.frame)
            chain = []
            j = int(model.frames[fid].parentJoint)
            while j > 1 and j not in torso_full:
                chain.append(j)
                j = int(model.parents[j])
            chain.reverse()
            if not chain:
                raise URDFError(
                    f"foot {foot.name!r} ({foot.frame}) has no leg joints between it and its "
                    f"torso link in {robot.urdf_path.name}: leg torques need a URDF with legs "
                    "(e.g. crocodile-full, solo12, go2)"
                )
            for jj in chain:
                if model.joints[jj].nq != 1 or model.joints[jj].nv != 1:
                    raise JointTypeError(
                        f"leg joint {model.names[jj]!r} of foot {foot.name!r} has "
                        f"nq={model.joints[jj].nq}; expected 1-DoF joints"
                    )
            idx_q = np.array([model.joints[jj].idx_q for jj in chain], dtype=int)
            idx_v = np.array([model.joints[jj].idx_v for jj in chain], dtype=int)
            eff = np.asarray(model.effortLimit, dtype=float)[idx_v].copy()
            eff[~(eff > 0) | (eff > 1e300)] = np.inf
            # Hip point: the named hip frame, else the origin of the first leg joint.
            hip_joint, hip_local = chain[0], np.zeros(3)
            below = chain[1:]
            if foot.hip_frame is not None and model.existFrame(foot.hip_frame):
                hf = model.frames[model.getFrameId(foot.hip_frame)]
                hip_joint = int(hf.parentJoint)
                hip_local = np.asarray(hf.placement.translation, dtype=float).copy()
                below = [jj for jj in chain if jj != hip_joint and hip_joint in model.supports[jj]]
                if hip_joint not in chain:
                    below = list(chain)
            pts = [self.data.oMi[hip_joint].act(hip_local)]
            pts += [self.data.oMi[jj].translation for jj in below]
            pts.append(self.data.oMf[fid].translation)
            reach = float(sum(np.linalg.norm(b - a) for a, b in itertools.pairwise(pts)))
            legs.append(
                Leg(
                    foot=foot.name,
                    frame_id=fid,
                    joint_names=tuple(str(model.names[jj]) for jj in chain),
                    idx_q=idx_q,
                    idx_v=idx_v,
                    effort_limit=eff,
                    lower=np.asarray(model.lowerPositionLimit, dtype=float)[idx_q].copy(),
                    upper=np.asarray(model.upperPositionLimit, dtype=float)[idx_q].copy(),
                    hip_joint=hip_joint,
                    hip_placement=hip_local,
                    reach=reach,
                )
            )
        self.legs = tuple(legs)
        self._index = {leg.foot: i for i, leg in enumerate(self.legs)}
        self._q_ref = q_ref
        self._q_last = q_ref.copy()

    def leg(self, foot: str) -> Leg:
        """The leg of ``foot``."""
        return self.legs[self._index[self.robot.foot(foot).name]]

    def reset(self) -> None:
        """Forget the warm start (restart from the URDF's reference configuration)."""
        self._q_last = self._q_ref.copy()

    def full_configuration(
        self, q_reduced: np.ndarray, q_legs: np.ndarray | None = None
    ) -> np.ndarray:
        """Full-model configuration with the base and torso of ``q_reduced`` (legs from ``q_legs``).

        Args:
            q_reduced: Configuration of the reduced model (nq,).
            q_legs: Full-model configuration to take the other joints from (default: the last IK
                solution).
        """
        q_reduced = self.robot.check_configuration(q_reduced)
        q = (self._q_last if q_legs is None else np.asarray(q_legs, dtype=float)).copy()
        q[:7] = q_reduced[:7]
        q[self._torso_q_full] = q_reduced[self._torso_q_red]
        return q

    def solve(
        self,
        q_reduced: np.ndarray,
        foot_positions: np.ndarray,
        stance: Sequence[str] | None = None,
    ) -> LegIKSolution:
        """Leg joint angles that put each foot at its world position (damped least squares).

        Warm-started from the previous solution; joint angles stay inside the URDF's limits.

        Args:
            q_reduced: Configuration of the reduced model (base pose and torso joints) (nq,).
            foot_positions: World targets (k, 3) [m] of the feet in ``stance``.
            stance: Feet to solve for (default: all, in the robot's order).

        Returns:
            The full-model configuration and the per-foot residuals [m].

        Raises:
            ConfigurationError: Bad configuration or foot positions.
            UnknownNameError: An unknown foot name.
        """
        idx = self.robot.stance_indices(stance)
        target = np.asarray(foot_positions, dtype=float)
        if target.shape != (len(idx), 3) or not np.all(np.isfinite(target)):
            raise ConfigurationError(
                f"foot_positions has shape {target.shape}; expected ({len(idx)}, 3), finite [m]"
            )
        q = self.full_configuration(q_reduced)
        model, data = self.model, self.data
        legs = [self.legs[i] for i in idx]
        lam2 = self.damping * self.damping
        err = np.zeros((len(legs), 3))
        it = 0
        for it in range(self.max_iter + 1):
            pin.computeJointJacobians(model, data, q)
            for r, leg in enumerate(legs):
                err[r] = target[r] - pin.updateFramePlacement(model, data, leg.frame_id).translation
            if it == self.max_iter or float(np.max(np.abs(err))) < self.tol:
                break
            for r, leg in enumerate(legs):
                J = pin.getFrameJacobian(model, data, leg.frame_id, _LWA)[:3, leg.idx_v]
                dq = J.T @ np.linalg.solve(J @ J.T + lam2 * np.eye(3), err[r])
                step = float(np.max(np.abs(dq)))
                if step > self.max_step:
                    dq *= self.max_step / step
                q[leg.idx_q] = np.clip(q[leg.idx_q] + dq, leg.lower, leg.upper)
        res = np.linalg.norm(err, axis=1)
        self._q_last = q.copy()
        return LegIKSolution(
            q=q,
            stance=tuple(leg.foot for leg in legs),
            residuals=res,
            converged=res <= max(self.tol, 1e-6),
            iterations=it,
        )

    def foot_jacobian(self, q_full: np.ndarray, foot: str) -> np.ndarray:
        """World-aligned linear Jacobian (3, n_leg) of ``foot`` w.r.t. its leg joints at q_full."""
        leg = self.leg(foot)
        pin.computeJointJacobians(self.model, self.data, np.asarray(q_full, dtype=float))
        pin.updateFramePlacements(self.model, self.data)
        return pin.getFrameJacobian(self.model, self.data, leg.frame_id, _LWA)[:3, leg.idx_v]

    def foot_position(self, q_full: np.ndarray, foot: str) -> np.ndarray:
        """World position [m] of ``foot`` at the full-model configuration q_full."""
        leg = self.leg(foot)
        pin.framesForwardKinematics(self.model, self.data, np.asarray(q_full, dtype=float))
        return self.data.oMf[leg.frame_id].translation.copy()

    def hip_position(self, q_full: np.ndarray, foot: str) -> np.ndarray:
        """World position [m] of the hip point of ``foot``'s leg at q_full."""
        leg = self.leg(foot)
        pin.forwardKinematics(self.model, self.data, np.asarray(q_full, dtype=float))
        return np.asarray(self.data.oMi[leg.hip_joint].act(leg.hip_placement), dtype=float)

    def evaluate(self, dynamics: Dynamics, forces: np.ndarray) -> LegTorques:
        """Leg joint torques τ_leg = −J_legᵀ f of the stance feet of ``dynamics``, with checks.

        Args:
            dynamics: Robot terms (its q, stance and world foot positions).
            forces: Ground forces on the stance feet (k, 3) [N] in {w}.

        Returns:
            The torques [N m] and the effort, reach and IK checks.
        """
        sol = self.solve(dynamics.q, dynamics.foot_positions, dynamics.stance)
        model, data = self.model, self.data
        pin.computeJointJacobians(model, data, sol.q)
        pin.updateFramePlacements(model, data)
        names: dict[str, tuple[str, ...]] = {}
        torques: dict[str, np.ndarray] = {}
        limits: dict[str, np.ndarray] = {}
        k = len(sol.stance)
        dist = np.empty(k)
        reach = np.empty(k)
        violations: list[str] = []
        for r, foot in enumerate(sol.stance):
            leg = self.legs[self._index[foot]]
            J = pin.getFrameJacobian(model, data, leg.frame_id, _LWA)[:3, leg.idx_v]
            tau = -(J.T @ forces[r])
            names[foot], torques[foot], limits[foot] = leg.joint_names, tau, leg.effort_limit
            hip = data.oMi[leg.hip_joint].act(leg.hip_placement)
            dist[r] = math.dist(dynamics.foot_positions[r], hip)
            reach[r] = leg.reach
            if np.any(np.abs(tau) > leg.effort_limit):
                violations.append(f"{foot}:effort")
            if dist[r] > leg.reach * (1.0 + 1e-9):
                violations.append(f"{foot}:reach")
            if not sol.converged[r]:
                violations.append(f"{foot}:ik")
        return LegTorques(
            stance=sol.stance,
            q=sol.q,
            joint_names=names,
            torques=torques,
            effort_limits=limits,
            hip_distance=dist,
            reach=reach,
            ik_residual=sol.residuals,
            violations=tuple(violations),
        )


def make_leg_kinematics(robot: Robot, legs: bool | LegKinematics | None) -> LegKinematics | None:
    """Normalize an allocator's ``legs`` option: None/False → None, True → a new LegKinematics."""
    if legs is None or legs is False:
        return None
    if legs is True:
        return LegKinematics(robot)
    if isinstance(legs, LegKinematics):
        return legs
    raise ConfigurationError(f"legs={legs!r}; expected True, False, None or a LegKinematics")
