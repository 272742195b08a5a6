"""The paper's state ordering and the one documented map to Pinocchio's coordinates.

The paper (eq. 1) orders the generalized state as ``[roll, pitch, yaw, px, py, pz, q_f1, q_h1]``:
base attitude, base position in the world frame {w}, torso joints. Pinocchio's free-flyer uses
``q = [p, quaternion xyzw, torso]`` and ``v = [v_lin, w, torso rates]`` with the base velocity in
the base frame (LOCAL). vffasa's convention:

* **Paper coordinates** ("paper order"): a vector of size ``6 + n_torso`` —
  angular part first, then linear, then torso — *world-aligned*. For a velocity, the base angular
  velocity and the base linear velocity are expressed in {w}; for a generalized force, the moment
  about the base origin and the force, both in {w} (the virtual wrench of eq. 5–6).
* **Errors** are taken on R³ × SO(3): position error ``p - p_d`` in {w}, orientation error
  ``log3(R R_d^T)`` in {w} (equal to ``R log3(R_d^T R)``) — not the SE(3) logarithm, which mixes
  translation into body axes and would couple the per-axis gains.
* Reports use degrees and millimetres (:func:`to_report_units`); the API is SI.

With ``T = blockdiag(R, R, I)`` (R = ^wR_b), a Pinocchio velocity ``v`` maps to world-aligned
``T v`` and a Pinocchio generalized force ``tau`` to ``T tau`` (T is orthogonal, so power is
preserved). :data:`PAPER_FROM_PINOCCHIO` reorders the base blocks.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

__all__ = [
    "BASE_STATE_NAMES",
    "base_rotation",
    "configuration_from_paper",
    "paper_configuration",
    "paper_error",
    "paper_from_pinocchio",
    "pinocchio_from_paper",
    "state_error",
    "state_names",
    "to_report_units",
    "wrap_angle",
]

#: Names of the six base coordinates in paper order.
BASE_STATE_NAMES: tuple[str, ...] = ("roll", "pitch", "yaw", "px", "py", "pz")


def state_names(torso_joints: tuple[str, ...] | list[str]) -> tuple[str, ...]:
    """Names of the paper-order state: the six base coordinates, then the torso joints."""
    return BASE_STATE_NAMES + tuple(torso_joints)


def base_rotation(q: np.ndarray) -> np.ndarray:
    """Base orientation ^wR_b (3, 3) from a Pinocchio configuration (unit quaternion xyzw)."""
    x, y, z, w = np.asarray(q[3:7], dtype=float).tolist()
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def paper_from_pinocchio(
    rotation: np.ndarray, x: np.ndarray, out: np.ndarray | None = None
) -> np.ndarray:
    """Map a Pinocchio velocity, acceleration or generalized force to paper coordinates.

    Args:
        rotation: ^wR_b (3, 3).
        x: Vector in Pinocchio's order ``[lin (LOCAL), ang (LOCAL), torso]`` (nv,), or a matrix
            whose rows are such vectors' coordinates (nv, n).
        out: Optional array of ``x``'s shape to write the result into (not ``x`` itself).

    Returns:
        ``[R ang, R lin, torso]`` in paper order, world-aligned (same shape as ``x``; ``out``
        when given).
    """
    if out is None:
        out = np.empty_like(x, dtype=float)
    out[0:3] = rotation @ x[3:6]
    out[3:6] = rotation @ x[0:3]
    out[6:] = x[6:]
    return out


def pinocchio_from_paper(rotation: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Inverse of :func:`paper_from_pinocchio`: paper coordinates to Pinocchio's LOCAL order."""
    out = np.empty_like(x, dtype=float)
    rt = rotation.T
    out[0:3] = rt @ x[3:6]
    out[3:6] = rt @ x[0:3]
    out[6:] = x[6:]
    return out


def paper_configuration(
    q: np.ndarray, rotation: np.ndarray | None = None, out: np.ndarray | None = None
) -> np.ndarray:
    """The paper's state ``[roll, pitch, yaw, px, py, pz, torso...]`` [rad, m] from a Pinocchio q.

    Roll, pitch and yaw are the ZYX Euler angles of ^wR_b (R = Rz(yaw) Ry(pitch) Rx(roll)).

    Args:
        q: Pinocchio configuration (nq,).
        rotation: ^wR_b at q, if already computed (:func:`base_rotation`); default: from q.
        out: Optional (nq - 1,) array to write the state into (returned).
    """
    if out is None:
        out = np.empty(q.shape[0] - 1)
    out[0:3] = pin.rpy.matrixToRpy(base_rotation(q) if rotation is None else rotation)
    out[3:6] = q[0:3]
    out[6:] = q[7:]
    return out


def configuration_from_paper(x: np.ndarray) -> np.ndarray:
    """A Pinocchio configuration from the paper's state (inverse of :func:`paper_configuration`)."""
    x = np.asarray(x, dtype=float)
    q = np.empty(x.shape[0] + 1)
    q[0:3] = x[3:6]
    q[3:7] = pin.Quaternion(pin.rpy.rpyToMatrix(x[0], x[1], x[2])).coeffs()
    q[7:] = x[6:]
    return q


def paper_error(
    q: np.ndarray,
    rotation: np.ndarray,
    reference_rotation: np.ndarray,
    reference_position: np.ndarray,
    reference_torso: np.ndarray,
) -> np.ndarray:
    """Tracking error ``e`` (eq. 16) in paper coordinates, taken on R³ × SO(3).

    Args:
        q: Pinocchio configuration.
        rotation: ^wR_b at q.
        reference_rotation: Desired base orientation R_d.
        reference_position: Desired base position [m] in {w}.
        reference_torso: Desired torso joint positions [rad].

    Returns:
        ``[log3(R R_d^T), p - p_d, q_torso - q_torso_d]`` (6 + n_torso,).
    """
    e = np.empty(q.shape[0] - 1)
    e[0:3] = pin.log3(rotation @ reference_rotation.T)
    e[3:6] = q[0:3] - reference_position
    e[6:] = q[7:] - reference_torso
    return e


def to_report_units(x: np.ndarray) -> np.ndarray:
    """Paper-order state or error in report units: degrees for angles, millimetres for lengths.

    Torso joints are taken as revolute (degrees).
    """
    out = np.asarray(x, dtype=float).copy()
    out[..., 0:3] = np.degrees(out[..., 0:3])
    out[..., 3:6] *= 1000.0
    out[..., 6:] = np.degrees(out[..., 6:])
    return out


def wrap_angle(angle: np.ndarray | float) -> np.ndarray:
    """Angles [rad] wrapped into [−π, π): the shortest signed difference when ``angle`` is one."""
    return np.mod(np.asarray(angle, dtype=float) + np.pi, 2.0 * np.pi) - np.pi


def state_error(x: np.ndarray, x_ref: np.ndarray) -> np.ndarray:
    """X − x_ref in paper coordinates, with roll, pitch and yaw differences wrapped into [−π, π).

    A yaw of 179° against a reference of −179° is an error of −2°, not 358°. Works on one
    state (n,) or a log (n_steps, n).
    """
    err = np.asarray(x, dtype=float) - np.asarray(x_ref, dtype=float)
    err[..., 0:3] = wrap_angle(err[..., 0:3])
    return err
