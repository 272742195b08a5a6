"""The run log recorder: one row of every logged signal per plant step.

:class:`RunRecorder` preallocates the arrays of a :class:`vffasa.sim.log.Run` for the whole run
and fills one row per plant step; :meth:`RunRecorder.run` returns the log cut to the steps done.
Columns that only copy or map another logged signal (``x`` and ``xd``: the base attitude and
world rates from q and v, the base position, torso angles and rates) and the weights between
their changes are filled for many rows at once when the log is read (:meth:`RunRecorder.run`):
read the log there, not ``arrays`` mid-run.
The arrays are those :class:`vffasa.sim.log.Run` documents (true state, reference, û, commanded
and applied foot forces and torques, allocation status, slip, stance, foot points, weights, step
times; ``com`` when asked for).
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
import pinocchio as pin

from vffasa.allocation.base import AllocationStatus, Weights
from vffasa.control_step import ControlStep
from vffasa.controllers.base import Reference
from vffasa.limits import check_log_fits
from vffasa.robot import Robot
from vffasa.sim.log import Run
from vffasa.sim.plant import PlantStep
from vffasa.sim.scenarios import Scenario
from vffasa.state import state_names

__all__ = ["STATUS_CODES", "RunRecorder", "base_rotations", "run_metadata"]

#: Allocation status ↔ the integer code stored in logs (-1: no control tick at that sample).
STATUS_CODES: tuple[str, ...] = tuple(s.value for s in AllocationStatus)
_STATUS_INDEX = {status: i for i, status in enumerate(AllocationStatus)}


class FootState(Protocol):
    """What the recorder logs of a plant after a step: its stance set and foot points."""

    @property
    def stance(self) -> np.ndarray:
        """Stance mask (n_feet,)."""
        ...

    @property
    def anchors(self) -> np.ndarray:
        """World foot points (n_feet, 3) [m]."""
        ...


class RunRecorder:
    """Preallocated arrays of one run, filled a plant step at a time.

    Args:
        robot: The controller's model (sizes).
        n_steps: Number of plant steps of the run.
        com_of: When given, the robot whose whole-body CoM is logged as ``com`` (N, 3) [m].
        dt: Plant step [s] (the log's size check).
    """

    def __init__(
        self, robot: Robot, n_steps: int, com_of: Robot | None = None, dt: float = 0.002
    ) -> None:
        n_feet, nj, nv = len(robot.feet), robot.n_torso, robot.nv
        n = 6 + nj
        # the arrays below, per step: 8-byte floats plus the int8 status and two bool masks
        floats = 5 + robot.nq + 2 * nv + 5 * n + 10 * n_feet + 3 * nj
        check_log_fits(n_steps * dt, dt, 8 * floats + 1 + 2 * n_feet)  # before allocating
        self.feet = robot.foot_names
        self.com_of = com_of
        self.arrays: dict[str, np.ndarray] = {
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
        if com_of is not None:
            self.arrays["com"] = np.zeros((n_steps, 3))
        self.steps = 0
        # Rows [0, _settled) hold their copied columns (below); run() fills the rest.
        self._settled = 0
        self._weights_row = np.ones(n_feet + nj)
        self._weights_of: Weights | None = None
        self._weights_since: list[tuple[int, np.ndarray]] = []  # (first step, row) per change
        a = self.arrays  # the arrays written every step, bound once (one lookup less each)
        self._rows = tuple(
            a[name]
            for name in (
                "t", "q", "v", "x_ref", "xd_ref", "u_hat", "u_hat_paper",
                "forces_cmd", "torques_cmd", "forces", "torques", "slip", "stance", "anchors",
            )
        )  # fmt: skip
        self._status, self._step_time = a["status"], a["step_time"]

    def control_tick(self, k: int, status: AllocationStatus, compute_time: float) -> None:
        """Log the allocation status and the step's compute time [s] at plant step ``k``."""
        self._status[k] = _STATUS_INDEX[status]
        self._step_time[k] = compute_time

    def record(
        self,
        k: int,
        t: float,
        q: np.ndarray,
        v: np.ndarray,
        reference: Reference,
        command: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
        applied: PlantStep,
        plant: FootState,
        weights: Weights,
    ) -> float:
        """Log plant step ``k``; return the base's up-axis z component ^wR_b[2, 2] (fall check).

        The columns of ``x``, ``xd`` that map q, v (base attitude and world rates, position,
        torso angles and rates) and the weights between their changes are filled for many steps
        at once when the log is read (:meth:`run`): the same values, fewer calls a step.

        Args:
            k: Plant step index.
            t: Time [s].
            q: True configuration (nq,) at the start of the step.
            v: True velocity (nv,).
            reference: The reference at t.
            command: û (nv,), û in paper order, commanded foot forces (n_feet, 3), torques.
            applied: What the plant applied (foot forces, torques, slip).
            plant: The plant after the step (its stance set and foot points are logged).
            weights: The allocation weights in force.
        """
        (t_, q_, v_, x_ref, xd_ref, u_hat, u_paper, f_cmd, tq_cmd, forces, torques, slip, stance,
         anchors) = self._rows  # fmt: skip
        t_[k] = t
        q_[k] = q
        v_[k] = v
        x_ref[k] = reference.q_d
        xd_ref[k] = reference.v_d
        u_hat[k], u_paper[k], f_cmd[k], tq_cmd[k] = command
        forces[k] = applied.forces
        torques[k] = applied.torques
        slip[k] = applied.slipping
        stance[k] = plant.stance
        anchors[k] = plant.anchors
        if self.com_of is not None:
            self.arrays["com"][k] = self.com_of.center_of_mass(q)
        if weights is not self._weights_of:  # weights are immutable: identity is the version
            n_feet = len(self.feet)
            row = np.empty(self._weights_row.shape[0])
            row[:n_feet] = [weights.feet[f][2] for f in self.feet]
            row[n_feet:] = weights.torso
            self._weights_row, self._weights_of = row, weights
            self._weights_since.append((k, row))
        self.steps = k + 1
        # ^wR_b[2, 2] of the unit quaternion as Eigen's toRotationMatrix forms it (bit for bit)
        qx, qy = q[3:5].tolist()
        return 1.0 - (2.0 * qx * qx + 2.0 * qy * qy)

    def _settle(self) -> None:
        """Fill the copied columns of the steps recorded since the last call."""
        start, end = self._settled, self.steps
        if end <= start:
            return
        a = self.arrays
        q, v = a["q"][start:end], a["v"][start:end]
        R = base_rotations(q[:, 3:7])
        # ZYX Euler angles (vffasa.state.paper_configuration), Pinocchio's, row by row
        a["x"][start:end, 0:3] = [pin.rpy.matrixToRpy(r) for r in R]
        # [R ω, R v] (vffasa.state.paper_from_pinocchio): the stacked product takes the same
        # BLAS kernel as one 3 x 3 product a step (bit for bit)
        for rows, cols in ((slice(0, 3), slice(3, 6)), (slice(3, 6), slice(0, 3))):
            vectors = np.ascontiguousarray(v[:, cols])[:, :, None]  # as a step's v[3:6], v[0:3]
            a["xd"][start:end, rows] = np.matmul(R, vectors)[:, :, 0]
        a["x"][start:end, 3:6] = q[:, 0:3]
        a["x"][start:end, 6:] = q[:, 7:]
        a["xd"][start:end, 6:] = v[:, 6:]
        changes = self._weights_since
        for i, (first, row) in enumerate(changes):
            last = changes[i + 1][0] if i + 1 < len(changes) else end
            lo, hi = max(first, start), min(last, end)
            if lo < hi:
                a["weights"][lo:hi] = row
        self._settled = end

    def run(self, metadata: dict[str, object] | None = None) -> Run:
        """The log of the steps recorded so far (views of the preallocated arrays)."""
        self._settle()
        return Run({name: arr[: self.steps] for name, arr in self.arrays.items()}, metadata or {})


def base_rotations(quaternions: np.ndarray) -> np.ndarray:
    """^wR_b (m, 3, 3) of unit quaternions (m, 4) ``(x, y, z, w)``, C-ordered.

    Eigen's ``Quaternion::toRotationMatrix`` (what ``pin.Quaternion(q).toRotationMatrix()``
    runs) term for term, on every row at once: the same values bit for bit.
    """
    x, y, z, w = (quaternions[:, i] for i in range(4))
    tx, ty, tz = 2.0 * x, 2.0 * y, 2.0 * z
    twx, twy, twz = tx * w, ty * w, tz * w
    txx, txy, txz = tx * x, ty * x, tz * x
    tyy, tyz, tzz = ty * y, tz * y, tz * z
    R = np.empty((quaternions.shape[0], 3, 3))
    R[:, 0, 0], R[:, 0, 1], R[:, 0, 2] = 1.0 - (tyy + tzz), txy - twz, txz + twy
    R[:, 1, 0], R[:, 1, 1], R[:, 1, 2] = txy + twz, 1.0 - (txx + tzz), tyz - twx
    R[:, 2, 0], R[:, 2, 1], R[:, 2, 2] = txz - twy, tyz + twx, 1.0 - (txx + tyy)
    return R


def run_metadata(
    robot: Robot,
    step: ControlStep,
    scenario: Scenario,
    plant: str,
    status: str,
    message: str,
) -> dict[str, object]:
    """What every run log says of its models and run: the part both plants' loops share.

    Args:
        robot: The controller's model.
        step: The control step (its controller's and allocator's parameters).
        scenario: The scenario run.
        plant: The plant's name ("rigid", "mujoco").
        status: The run's end status.
        message: Why it ended, when not "ok".
    """
    metadata: dict[str, object] = {
        "robot": robot.name,
        "urdf": str(robot.urdf_path),
        "plant": plant,
        "torso_joints": list(robot.torso_joints),
        "foot_names": list(robot.foot_names),
        "feet": {f.name: f.frame for f in robot.feet},
        "reference_q": robot.reference_configuration[7:].tolist(),
        "state_names": list(state_names(robot.torso_joints)),
        "standing_height": robot.standing_height,
        "mass": robot.mass,
        "controller": step.controller.parameters(),
        "allocator": step.allocator.parameters(),
        "scenario": scenario.describe(),
        "status": status,
        "message": message,
        "status_codes": list(STATUS_CODES),
    }
    if scenario.terrain is not None:
        metadata["terrain"] = scenario.terrain.describe()
    return metadata
