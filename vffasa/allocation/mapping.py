"""The mapping matrix B̂ of eq. (29) and the input vector u of eq. (28).

For k stance feet and n_τ torso joints the input is ``u = [f_1 … f_k, τ_torso]`` (3k + n_τ) with
world-frame contact forces f_i [N] (force of the ground on the robot) and torso torques τ [N m],
and the mapping matrix is

    B̂ = [J_1ᵀ … J_kᵀ, E_τ] ∈ R^{nv × (3k + n_τ)}                                   (29)

with the world-aligned point Jacobians J_i (3 × nv) of eq. (23) and E_τ the selection of the
torso joint coordinates (the last n_τ entries of v). ``B̂ u`` is then a generalized force in the
coordinates of the virtual force û (eq. 30). Swing feet are left out of B̂ and get zero force.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from vffasa.errors import AllocationError
from vffasa.robot import Dynamics

__all__ = [
    "MappingWorkspace",
    "assemble_input",
    "input_names",
    "input_size",
    "mapping_matrix",
    "split_input",
]


def input_size(n_feet: int, n_torso: int) -> int:
    """Length 3k + n_τ of the input vector u (eq. 28)."""
    return 3 * int(n_feet) + int(n_torso)


def input_names(stance: Sequence[str], torso_joints: Sequence[str]) -> tuple[str, ...]:
    """Names of the entries of u (eq. 28): ``"rf:fx"``, …, then the torso joint names."""
    names = [f"{foot}:f{axis}" for foot in stance for axis in "xyz"]
    names.extend(torso_joints)
    return tuple(names)


def mapping_matrix(dynamics: Dynamics) -> np.ndarray:
    """The mapping matrix B̂ = [J_1ᵀ … J_kᵀ, E_τ] (eq. 29) of the stance feet of ``dynamics``.

    Args:
        dynamics: Robot terms at one state; its ``foot_jacobians`` (k, 3, nv) are the world-aligned
            point Jacobians of eq. (23) of the stance feet.

    Returns:
        B̂ (nv, 3k + n_τ): columns 3i..3i+2 map the force [N] of stance foot i to a generalized
        force, the last n_τ columns map the torso torques [N m] (E_τ).
    """
    jac = np.asarray(dynamics.foot_jacobians, dtype=float)
    k, nv, nt = jac.shape[0], dynamics.nv, dynamics.n_torso
    B = np.zeros((nv, 3 * k + nt))
    B[:, : 3 * k] = jac.reshape(3 * k, nv).T
    B[nv - nt :, 3 * k :] = np.eye(nt)
    return B


def split_input(u: np.ndarray, n_feet: int, n_torso: int) -> tuple[np.ndarray, np.ndarray]:
    """Split u (eq. 28) into foot forces (k, 3) [N] and torso torques (n_τ,) [N m] (views).

    Raises:
        AllocationError: ``u`` does not have 3k + n_τ entries.
    """
    u = np.asarray(u, dtype=float)
    m = input_size(n_feet, n_torso)
    if u.shape != (m,):
        raise AllocationError(
            f"u has shape {u.shape}; expected ({m},) = 3 x {n_feet} forces + {n_torso} torques"
        )
    return u[: 3 * n_feet].reshape(n_feet, 3), u[3 * n_feet :]


def assemble_input(forces: np.ndarray, torques: np.ndarray) -> np.ndarray:
    """Stack foot forces (k, 3) [N] and torso torques (n_τ,) [N m] into u (eq. 28).

    Raises:
        AllocationError: ``forces`` is not (k, 3).
    """
    f = np.asarray(forces, dtype=float)
    if f.ndim != 2 or f.shape[1] != 3:
        raise AllocationError(f"forces has shape {f.shape}; expected (k, 3)")
    return np.concatenate([f.ravel(), np.asarray(torques, dtype=float).ravel()])


class MappingWorkspace:
    """Preallocated B̂ᵀ for one stance, refilled in place every step (no allocation).

    The torso block E_τᵀ is constant and written once; :meth:`update` copies the foot Jacobians.

    Args:
        n_feet: Number k of stance feet.
        n_torso: Number of torso joints.
        nv: Dimension of the velocity space.
    """

    def __init__(self, n_feet: int, n_torso: int, nv: int) -> None:
        self.n_feet = int(n_feet)
        self.n_torso = int(n_torso)
        self.nv = int(nv)
        self.m = input_size(n_feet, n_torso)
        self.Bt = np.zeros((self.m, self.nv))
        self._feet = self.Bt[: 3 * self.n_feet]
        for j in range(self.n_torso):
            self.Bt[3 * self.n_feet + j, self.nv - self.n_torso + j] = 1.0

    def update(self, dynamics: Dynamics) -> np.ndarray:
        """Write the stance Jacobians of ``dynamics`` into B̂ᵀ and return it ((3k + n_τ), nv).

        Raises:
            AllocationError: ``dynamics`` has a different number of feet or torso joints.
        """
        jac = dynamics.foot_jacobians
        if jac.shape != (self.n_feet, 3, self.nv):
            raise AllocationError(
                f"foot_jacobians has shape {jac.shape}; this workspace expects "
                f"({self.n_feet}, 3, {self.nv})"
            )
        self._feet[:] = jac.reshape(3 * self.n_feet, self.nv)
        return self.Bt
