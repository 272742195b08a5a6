"""The disturbance the simulator knows, in the observer's coordinates, to log beside its estimate.

A disturbance observer (:mod:`vffasa.observers`) estimates the lumped d of the controller's model
``M q̈ + C q̇ + G − f_r = B̂ u + d``. Two parts of that d are known exactly to the simulator:

* **push** — the external forces mapped to generalized coordinates, ``Σ J_pushᵀ f_push``, with the
  Jacobian of the pushed body point at the plant's true state (Pinocchio frame Jacobians);
* **actuation** — what the plant applied minus what the allocation delivered,
  ``T (B̂_true u_applied − B̂ u)``: contact clipping (a foot cannot pull, friction), torque limits,
  actuation noise, and the foot-position error of the controller's B̂;
* **model** — the inertia the controller's model drops, ``(D − M_w) ẍ`` with the full
  world-aligned inertia M_w = T M Tᵀ of the controller's robot at the true state (CRBA), D its
  diagonal (the paper's model) and ẍ the plant's true acceleration in paper coordinates
  (zero when the controller uses the full M).

All are written in the paper's world-aligned order ``[n_x, n_y, n_z, F_x, F_y, F_z, τ...]``
[N m, N]; with the plant's robot equal to the controller's their sum is the whole d. Anything
else the model misses (a plant robot other than the controller's: lumped legs, parameter errors)
is not in them; the observer sees it too.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from vffasa.robot import Robot
from vffasa.sim.plant import ExternalForce

__all__ = ["DisturbanceTruth"]


class DisturbanceTruth:
    """Computes the known parts of d at the plant's true state (see the module).

    Args:
        robot: The controller's model (its M gives the model error).
        plant_robot: The plant's model (its kinematics place the pushes); same nv as ``robot``.
        diagonal_inertia: Whether the controller uses the diagonal model (else the model part is 0).
    """

    def __init__(self, robot: Robot, plant_robot: Robot, diagonal_inertia: bool) -> None:
        self.robot, self.plant_robot = robot, plant_robot
        self.diagonal_inertia = bool(diagonal_inertia)
        self._data = robot.model.createData()
        self._plant_data = plant_robot.model.createData()
        m = robot.nv
        self._T = np.zeros((m, m))
        self._T[6:, 6:] = np.eye(m - 6)

    def _map(self, q: np.ndarray) -> np.ndarray:
        R = pin.Quaternion(q[3:7]).normalized().toRotationMatrix()
        T = self._T
        T[0:3, 3:6] = R
        T[3:6, 0:3] = R
        return T

    def push(self, q: np.ndarray, external: Sequence[ExternalForce]) -> np.ndarray:
        """T Σ J_pushᵀ f_push (m,) at the plant's configuration q [N m, N]."""
        out = np.zeros(self.robot.nv)
        if not external:
            return out
        model, data = self.plant_robot.model, self._plant_data
        pin.forwardKinematics(model, data, q)
        for e in external:
            point = data.oMi[e.joint_id].act(np.asarray(e.local_point, dtype=float))
            J = _point_jacobian(model, data, q, e.joint_id, point)
            out += J.T.dot(np.asarray(e.force, dtype=float))
        return self._map(q).dot(out)

    def actuation(
        self, q: np.ndarray, generalized_applied: np.ndarray, delivered: np.ndarray | None
    ) -> np.ndarray:
        """T (applied − delivered) (m,) [N m, N].

        ``generalized_applied`` is the plant's B̂_true u_applied without damping (Pinocchio
        coordinates), ``delivered`` the allocation's B̂ u.
        """
        diff = np.array(generalized_applied, dtype=float)
        if delivered is not None:
            diff -= delivered
        return self._map(q).dot(diff)

    def model_error(
        self, q: np.ndarray, v: np.ndarray, v_next: np.ndarray, dt: float
    ) -> np.ndarray:
        """(D − M_w) ẍ (m,) over one plant step from (q, v) to v_next [N m, N]."""
        if not self.diagonal_inertia:
            return np.zeros(self.robot.nv)
        model, data = self.robot.model, self._data
        M = np.asarray(pin.crba(model, data, q), dtype=float)
        M = np.triu(M) + np.triu(M, 1).T
        T = self._map(q)
        a = (np.asarray(v_next) - np.asarray(v)) / dt
        a[0:3] += np.cross(v[3:6], v[0:3])  # ẍ = T (a + c), c = [ω × v_lin, 0]
        xdd = T.dot(a)
        Mw = T.dot(M).dot(T.T)
        return np.diag(Mw) * xdd - Mw.dot(xdd)


def _point_jacobian(
    model: pin.Model, data: pin.Data, q: np.ndarray, joint_id: int, point: np.ndarray
) -> np.ndarray:
    """World-aligned linear Jacobian (3, nv) of the body point of ``joint_id`` at ``point``."""
    J = np.asarray(pin.computeJointJacobian(model, data, q, joint_id), dtype=float)  # LOCAL
    oMi = data.oMi[joint_id]
    R = oMi.rotation
    r = point - oMi.translation
    # v_point = R (v_local + ω_local × (R^T r)) = R v_local − r × (R ω_local)
    return R.dot(J[0:3]) - np.cross(r[:, None], R.dot(J[3:6]), axis=0)
