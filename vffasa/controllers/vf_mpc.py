"""VF-MPC: model-predictive control of the virtual-force model (eq. 7), the paper's third baseline.

The paper (section IV) states only the model (eq. 7), the horizons (Np = 8, Nc = 3) and that the
cost weighs the state error, its derivative and the change of the control between steps. This
implementation:

* **Model.** The feedforward of eq. (18), ``û_ff = M q̈_d + C q̇ + G - f_r`` (as DC-PD), leaves the
  error dynamics (eq. 19) ``M_w ë = Δ`` in the paper's world-aligned coordinates, where
  ``Δ = û - û_ff`` is the feedback part and ``M_w = T M Tᵀ`` the world-aligned inertia at the
  measured state (frozen over the horizon). State ``x = [e, ė]`` (2m), input Δ (m).
* **Discretization.** Exact zero-order hold at the control period dt (the continuous model is a
  double integrator): ``e⁺ = e + dt ė + dt²/2 M_w⁻¹ Δ``, ``ė⁺ = ė + dt M_w⁻¹ Δ``.
* **Horizons.** Np prediction steps, Nc free moves; Δ is held at its last free value after Nc.
* **Cost.** ``Σ_{k=1..Np} (e_kᵀ Qe e_k + ė_kᵀ Qd ė_k) + Σ_{k=0..Np-1} Δ_kᵀ R Δ_k
  + Σ_{k=0..Nc-1} (û_k - û_{k-1})ᵀ S (û_k - û_{k-1})``, with û_{-1} the previously applied
  virtual force (û_k - û_{k-1} = Δ_k - Δ_{k-1} inside the horizon, as û_ff is held). The input
  weight is on Δ, not on û: holding the robot against gravity costs nothing, so there is no
  steady-state sag.
* **Weights — Bryson's rule, fixed before any comparison.** Each weight is one over the square of
  the largest acceptable value of its term: ``Qe = diag(1/e_max²)``, ``Qd = diag(1/ė_max²)``,
  ``R = diag(1/Δ_max²)``, ``S = diag(1/δ_max²)``, with by default
  ``e_max`` = 1° for angles and torso joints and 10 mm for positions (the paper's attitude and
  position noise levels), ``ė_max = e_max / 0.1 s`` (an error undone in 0.1 s),
  ``Δ_max`` = the box limit below (the feedback may use the whole actuation), and
  ``δ_max = 0.1 Δ_max`` per step (the full range in ten control steps, 20 ms at 500 Hz).
* **Limits.** A box ``|û_i| ≤ u_lim,i`` on every predicted û (paper coordinates), by default
  ``u_lim`` = n_feet f_max for the base force (f_max = 300 N, the paper's), n_feet f_max r_max
  for the base moment (r_max the largest horizontal distance of a nominal foot from the base
  origin) and τ_max = 100 N m (the paper's) for torso joints.
* **Terminal cost (default).** The state cost of the last predicted step is replaced by the
  infinite-horizon cost-to-go ``ξ_Npᵀ P ξ_Np`` of the same model, weights and rate term, with
  ``ξ = [e, ė, Δ_prev]`` (the rate term makes the last applied move part of the state) and ``P``
  the stabilizing solution of the discrete algebraic Riccati equation (in Bryson-scaled units)
  of ``ξ⁺ = [A x + B Δ; Δ]`` with stage cost
  ``xᵀQx + ΔᵀRΔ + (Δ − Δ_prev)ᵀS(Δ − Δ_prev)``. With it the finite-horizon QP *is* the
  infinite-horizon LQ problem whenever no box constraint is active and Nc = Np (dynamic
  programming), so the paper's 16-ms horizon no longer makes the controller myopic. The
  weights are the Bryson weights above, unchanged: the terminal cost adds no tuning knob. The
  Riccati solution depends on the frozen inertia ``M_w``; it is solved again whenever ``M_w⁻¹``
  has moved by more than ``terminal_update_tol`` (relative Frobenius norm) from the inertia of
  the solution in use (``M_w`` changes slowly with the attitude and the torso angles: ~25
  solves in the paper's 4-s run). ``terminal_cost=False`` is the controller as the paper states
  it (its horizons, no terminal cost), registered as ``vf-mpc-paper``.
* **Riccati solver, bounded per tick.** The equation is solved by the structure-preserving
  doubling algorithm (:mod:`vffasa.controllers._riccati`), whose error falls like ``ρ^(2^k)``
  after k sweeps (ρ ≈ 0.98, the optimal closed loop's spectral radius: 11 sweeps to a relative
  residual ~1e-16, where scipy's ``solve_discrete_are`` reaches ~1e-15). A solve is spread over
  ticks: at most ``riccati_sweeps_per_step`` sweeps per call (default 4: ~0.2 ms of CPU on a
  2-core Xeon), the previous solution staying in use until the new one has converged (3 ticks,
  6 ms at 500 Hz, by default). Every solution put in use is converged, its residual checked
  (< 1e-9) and kept in ``terminal_residual``; it is the exact solution of the model of the tick
  its solve started.
  The first call after construction or :meth:`VFMPC.reset` has no previous solution and solves
  to convergence at once (≤ 40 sweeps). ``riccati_sweeps_per_step=None`` finishes every solve
  in the tick it starts (each P then belongs to the model of its own tick).
* **Solver.** The problem is condensed to a dense QP in the scaled moves ``z = Δ / Δ_max``
  (Nc m variables, box constraints only) and solved by ProxSuite's dense backend, one workspace
  kept and warm-started from the previous solution; inputs are checked for finiteness first, the
  iterations are capped, and after any status other than solved the next call restarts cold.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from vffasa._proxsuite import proxsuite
from vffasa.controllers._common import PaperFrameController, torso_repeat, validate_gains
from vffasa.controllers._riccati import DoublingRiccati
from vffasa.controllers.base import Reference, VirtualForce
from vffasa.errors import ControllerError
from vffasa.paper import DT, FOOT_FORCE_MAX, MPC_CONTROL_HORIZON, MPC_HORIZON, TORSO_TORQUE_MAX
from vffasa.robot import Dynamics, Robot

__all__ = ["VFMPC", "MPCVirtualForce", "PaperVFMPC"]

#: The paper's foot-force and torso-torque limits (section IV) [N], [N m].
PAPER_FOOT_FORCE_MAX = FOOT_FORCE_MAX
PAPER_TORSO_TORQUE_MAX = TORSO_TORQUE_MAX
#: Bryson maxima of the default weights: attitude/torso error [rad], position error [m], and the
#: time [s] in which such an error is to be undone (sets ė_max), and the number of control steps
#: for a full-range change of û (sets δ_max).
DEFAULT_ANGLE_ERROR = math.radians(1.0)
DEFAULT_POSITION_ERROR = 0.010
DEFAULT_ERROR_TIME = 0.1
DEFAULT_SLEW_STEPS = 10.0
#: Relative change of the model's M_w⁻¹ that triggers a new Riccati solve of the terminal cost.
DEFAULT_TERMINAL_UPDATE_TOL = 0.02
#: Doubling sweeps of the terminal cost's Riccati solve per control step (bounds a step's cost).
DEFAULT_RICCATI_SWEEPS_PER_STEP = 4
#: Largest relative Riccati residual of a solution put in use.
RICCATI_RESIDUAL_MAX = 1e-9

_SOLVED = proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED


@dataclass(slots=True)
class MPCVirtualForce(VirtualForce):
    """VF-MPC output: û and its parts, plus the QP's outcome.

    Attributes:
        status: "solved", or the ProxSuite status name when the QP did not converge (then û uses
            the last iterate clipped into the box, and the next call restarts cold).
        iterations: ProxSuite iterations.
        plan: The Nc planned feedback moves Δ (Nc, m), paper coordinates [N, N m].
    """

    status: str = "solved"
    iterations: int = 0
    plan: np.ndarray | None = None


def _positive(
    name: str,
    value: Sequence[float] | np.ndarray | float,
    size: int,
    names: Sequence[str],
    unit: str,
    allow_inf: bool = False,
) -> np.ndarray:
    arr = np.array(value, dtype=float).ravel()
    if arr.shape == (1,):
        arr = np.full(size, arr[0])
    if allow_inf:
        finite = np.where(np.isinf(arr) & (arr > 0), 1.0, arr)
        validate_gains(name, finite, size, names, unit)
    else:
        validate_gains(name, arr, size, names, unit)
    zero = np.flatnonzero(arr <= 0.0)
    if zero.size:
        i = int(zero[0])
        raise ControllerError(f"{name}[{i}] ({names[i]}) is {arr[i]}; expected > 0 [{unit}]")
    return arr


class VFMPC(PaperFrameController):
    """Virtual-force MPC (section IV) on a condensed dense QP solved by ProxSuite.

    Args:
        robot: The robot model.
        horizon: Prediction horizon Np (steps). The paper's: 8.
        control_horizon: Control horizon Nc ≤ Np (free moves). The paper's: 3.
        dt: Control period [s] (the model's discretization step). The paper's: 0.002.
        max_error: Bryson maximum of e (m,) or scalar [rad, m]. Default 1° / 10 mm.
        max_error_rate: Bryson maximum of ė [rad/s, m/s]. Default ``max_error / 0.1 s``.
        max_force: Bryson maximum of the feedback Δ [N m, N]. Default: ``force_limit``.
        max_force_change: Bryson maximum of the per-step change of û [N m, N]. Default
            ``0.1 max_force``; ``inf`` drops the rate term.
        force_limit: Box ``|û_i| ≤ force_limit_i`` in paper coordinates [N m, N, N m]. Default:
            the rule in the module docstring (foot force 300 N, torso torque 100 N m).
        diagonal_inertia: Use only ``diag(T M Tᵀ)`` in the model and feedforward, as the paper's
            simulation does (see :class:`VFFASA`).
        terminal_cost: Add the Riccati terminal cost (module docstring). ``False`` is the
            paper's statement of the controller (``vf-mpc-paper``).
        terminal_update_tol: Relative change of ``M_w⁻¹`` after which the Riccati equation is
            solved again (0: at every call).
        riccati_sweeps_per_step: Doubling sweeps of a Riccati solve per call (the solve goes on
            at the next calls, the previous solution in use until it converges); ``None``: every
            solve completes in the call it starts.
        eps_abs: ProxSuite absolute tolerance on the scaled problem.
        max_iter: Cap on ProxSuite iterations per solve.

    Raises:
        ControllerError: Horizons or dt out of range, or non-positive maxima/limits.
        GainError: A per-coordinate vector of the wrong length or with non-finite entries.
    """

    name = "vf-mpc"

    def __init__(
        self,
        robot: Robot,
        horizon: int = MPC_HORIZON,
        control_horizon: int = MPC_CONTROL_HORIZON,
        dt: float = DT,
        max_error: Sequence[float] | np.ndarray | float | None = None,
        max_error_rate: Sequence[float] | np.ndarray | float | None = None,
        max_force: Sequence[float] | np.ndarray | float | None = None,
        max_force_change: Sequence[float] | np.ndarray | float | None = None,
        force_limit: Sequence[float] | np.ndarray | float | None = None,
        diagonal_inertia: bool = False,
        terminal_cost: bool = True,
        terminal_update_tol: float = DEFAULT_TERMINAL_UPDATE_TOL,
        riccati_sweeps_per_step: int | None = DEFAULT_RICCATI_SWEEPS_PER_STEP,
        eps_abs: float = 1e-6,
        max_iter: int = 200,
    ) -> None:
        super().__init__(robot)
        if int(horizon) != horizon or horizon < 1:
            raise ControllerError(f"horizon is {horizon}; expected an integer Np ≥ 1")
        if int(control_horizon) != control_horizon or not 1 <= control_horizon <= horizon:
            raise ControllerError(
                f"control_horizon is {control_horizon}; expected an integer 1 ≤ Nc ≤ Np = {horizon}"
            )
        if not (math.isfinite(dt) and dt > 0.0):
            raise ControllerError(f"dt is {dt}; expected a positive control period [s]")
        if not (math.isfinite(eps_abs) and eps_abs > 0.0):
            raise ControllerError(f"eps_abs is {eps_abs}; expected a positive tolerance")
        if int(max_iter) != max_iter or max_iter < 1:
            raise ControllerError(f"max_iter is {max_iter}; expected a positive integer")
        if not (math.isfinite(terminal_update_tol) and terminal_update_tol >= 0.0):
            raise ControllerError(
                f"terminal_update_tol is {terminal_update_tol}; expected a finite value ≥ 0"
            )
        if riccati_sweeps_per_step is not None and (
            int(riccati_sweeps_per_step) != riccati_sweeps_per_step or riccati_sweeps_per_step < 1
        ):
            raise ControllerError(
                f"riccati_sweeps_per_step is {riccati_sweeps_per_step}; expected a positive "
                "integer or None (each solve completes in one call)"
            )
        m = self._m
        names = self.coordinate_names
        self.horizon = int(horizon)
        self.control_horizon = int(control_horizon)
        self.dt = float(dt)
        self.diagonal_inertia = bool(diagonal_inertia)
        self.terminal_cost = bool(terminal_cost)
        self.terminal_update_tol = float(terminal_update_tol)
        self.riccati_sweeps_per_step = (
            None if riccati_sweeps_per_step is None else int(riccati_sweeps_per_step)
        )
        #: Riccati solves put in use so far (diagnostics of the terminal cost's update rule),
        #: the relative residual and sweeps of the last one, the sweeps of the last call and
        #: the most sweeps of any call.
        self.terminal_solves = 0
        self.terminal_residual = math.nan
        self.terminal_sweeps = 0
        self.riccati_sweeps_last = 0
        self.riccati_sweeps_max = 0
        self.eps_abs = float(eps_abs)
        self.max_iter = int(max_iter)

        ang = "rad for angles, m for positions"
        if max_error is None:
            max_error = torso_repeat(
                [DEFAULT_ANGLE_ERROR] * 3 + [DEFAULT_POSITION_ERROR] * 3,
                [DEFAULT_ANGLE_ERROR],
                robot.n_torso,
            )
        self.max_error = _positive("max_error", max_error, m, names, ang)
        if max_error_rate is None:
            max_error_rate = self.max_error / DEFAULT_ERROR_TIME
        self.max_error_rate = _positive("max_error_rate", max_error_rate, m, names, ang + " per s")
        if force_limit is None:
            force_limit = self.default_force_limit(robot)
        self.force_limit = _positive("force_limit", force_limit, m, names, "N m, N")
        self.max_force = _positive(
            "max_force", self.force_limit if max_force is None else max_force, m, names, "N m, N"
        )
        if max_force_change is None:
            max_force_change = self.max_force / DEFAULT_SLEW_STEPS
        self.max_force_change = _positive(
            "max_force_change", max_force_change, m, names, "N m, N", allow_inf=True
        )
        self._build_condensed()
        self._qp: Any = None
        self._u_prev_w: np.ndarray | None = None
        self.last_status = "not run"
        self.solves = 0
        self.unconverged = 0

    # ------------------------------------------------------------------ construction
    @staticmethod
    def default_force_limit(robot: Robot) -> np.ndarray:
        """Default box on û (6 + n_torso,): moment, force, torso torques [N m, N, N m]."""
        n_feet = len(robot.feet)
        r_max = max(float(np.hypot(*f.nominal_position[:2])) for f in robot.feet)
        f = n_feet * PAPER_FOOT_FORCE_MAX
        return torso_repeat([f * r_max] * 3 + [f] * 3, [PAPER_TORSO_TORQUE_MAX], robot.n_torso)

    def _build_condensed(self) -> None:
        """Constant parts of the condensed QP (prediction sums over the horizon)."""
        m, Np, Nc, dt = self._m, self.horizon, self.control_horizon, self.dt
        Ce = np.zeros((Np, Nc))  # e_k  ∋ Ce[k-1, i] M_w⁻¹ Δ_i   [s²]
        Cd = np.zeros((Np, Nc))  # ė_k  ∋ Cd[k-1, i] M_w⁻¹ Δ_i   [s]
        for k in range(1, Np + 1):
            for j in range(k):
                i = min(j, Nc - 1)
                Ce[k - 1, i] += (k - j - 0.5) * dt * dt
                Cd[k - 1, i] += dt
        steps = np.arange(1, Np + 1) * dt
        Qe = np.diag(1.0 / self.max_error**2)
        Qd = np.diag(1.0 / self.max_error_rate**2)
        # With a terminal cost the last step's state is priced by P instead of Q.
        Cs_e, Cs_d, st = (Ce[:-1], Cd[:-1], steps[:-1]) if self.terminal_cost else (Ce, Cd, steps)
        # State cost in accelerations a_i = M_w⁻¹ Δ_i: aᵀ K a + 2 aᵀ L x0.
        self._K = np.kron(Cs_e.T @ Cs_e, Qe) + np.kron(Cs_d.T @ Cs_d, Qd)
        ce = Cs_e.sum(axis=0)[:, None]
        ce2 = (Cs_e * st[:, None]).sum(axis=0)[:, None]
        cd = Cs_d.sum(axis=0)[:, None]
        self._L = np.hstack([np.kron(ce, Qe), np.kron(ce2, Qe) + np.kron(cd, Qd)])
        # Terminal state in Bryson-scaled units x̃ = x / x_max: x̃_N = Φ̃ x0 + Γ̃ a.
        x_max = np.concatenate([self.max_error, self.max_error_rate])
        self._x_max = x_max
        eye = np.eye(m)
        Phi = np.block([[eye, Np * dt * eye], [np.zeros((m, m)), eye]])
        self._Phi_s = Phi / x_max[:, None]
        self._Gam_s = np.vstack([np.kron(Ce[-1][None, :], eye), np.kron(Cd[-1][None, :], eye)])
        self._Gam_s /= x_max[:, None]
        # Scaled one-step model for the Riccati equation: x̃⁺ = Ã x̃ + B̃(M_w⁻¹) z.
        A = np.block([[eye, dt * eye], [np.zeros((m, m)), eye]])
        self._A_s = A * x_max[None, :] / x_max[:, None]
        self._P_s: np.ndarray | None = None
        self._P_minv = np.zeros((m, m))
        self._P_minv_norm = 0.0
        self._pending: DoublingRiccati | None = None
        self._pending_minv = self._P_minv
        # Input and rate weights in z = Δ / Δ_max: R_z = I, S_z = (Δ_max / δ_max)² I.
        counts = np.ones(Nc)
        counts[-1] = Np - Nc + 1
        s_w = (self.max_force / self.max_force_change) ** 2
        self._s_w = s_w
        # The augmented model ξ̃ = [x̃, z_prev] (everything but B̃, which holds M_w⁻¹).
        n2 = 2 * m
        self._A_aug = np.zeros((3 * m, 3 * m))
        self._A_aug[:n2, :n2] = self._A_s
        S = np.diag(s_w)
        self._Q_aug = np.zeros((3 * m, 3 * m))
        self._Q_aug[:n2, :n2] = np.eye(n2)
        self._Q_aug[n2:, n2:] = S
        self._R_aug = np.eye(m) + S
        self._N_aug = np.vstack([np.zeros((n2, m)), -S])
        tri = 2.0 * np.eye(Nc) - np.eye(Nc, k=1) - np.eye(Nc, k=-1)
        tri[-1, -1] = 1.0
        self._Hconst = np.kron(np.diag(counts), np.eye(m)) + np.kron(tri, np.diag(s_w))
        n = Nc * m
        self._n = n
        self._Gb = np.zeros((n, n))
        self._Gblocks = np.lib.stride_tricks.as_strided(
            self._Gb, shape=(Nc, m, m), strides=((n + 1) * m * 8, n * 8, 8)
        )
        self._lb = np.empty(n)
        self._ub = np.empty(n)
        # Per-step buffers: the box as Nc blocks of m, x0 = [e, ė], the terminal state's map
        # ξ̃_N = Xi z + xi0 (its last block row, the held move z_{Nc-1}, is constant).
        self._lb_blocks = self._lb.reshape(Nc, m)
        self._ub_blocks = self._ub.reshape(Nc, m)
        self._x0 = np.empty(2 * m)
        self._Xi = np.zeros((3 * m, n))
        self._Xi[2 * m :, n - m :] = np.eye(m)
        self._Xi_top = self._Xi[: 2 * m]
        self._xi0 = np.zeros(3 * m)

    def _riccati(self, minv: np.ndarray) -> DoublingRiccati:
        """A Riccati solve (not yet advanced) of the augmented model ``ξ̃ = [x̃, z_prev]``.

        Scaled units; stage cost ``x̃ᵀx̃ + zᵀz + (z − z_prev)ᵀ S̃ (z − z_prev)``, S̃ = diag(s_w).
        """
        m, dt = self._m, self.dt
        Bu = np.vstack([0.5 * dt * dt * minv, dt * minv]) * self.max_force[None, :]
        Bx = Bu / self._x_max[:, None]
        B = np.vstack([Bx, np.eye(m)])
        return DoublingRiccati(self._A_aug, B, self._Q_aug, self._R_aug, self._N_aug)

    def _adopt(self, solver: DoublingRiccati, minv: np.ndarray) -> np.ndarray:
        """Put a finished solve in use.

        Raises:
            ControllerError: The Riccati equation has no stabilizing solution for this model.
        """
        sol = solver.solution()
        if sol.status != "converged" or not sol.residual <= RICCATI_RESIDUAL_MAX:
            raise ControllerError(
                f"vf-mpc: the terminal cost's Riccati equation has no stabilizing solution for "
                f"this model (doubling: {sol.status} after {sol.sweeps} sweeps, relative "
                f"residual {sol.residual:.3g}); expected a positive-definite inertia"
            )
        self._P_s, self._P_minv = sol.P, minv
        self._P_minv_norm = float(np.linalg.norm(minv))
        self.terminal_solves += 1
        self.terminal_residual = sol.residual
        self.terminal_sweeps = sol.sweeps
        return sol.P

    def _terminal(self, minv: np.ndarray) -> np.ndarray:
        """The scaled terminal weight P̃ in use (module docstring: when it is solved again)."""
        budget = self.riccati_sweeps_per_step
        P, pending = self._P_s, self._pending
        self.riccati_sweeps_last = 0
        if P is None or (
            pending is None
            and float(np.linalg.norm(minv - self._P_minv))
            > self.terminal_update_tol * self._P_minv_norm
        ):
            pending = self._pending = self._riccati(minv)
            self._pending_minv = minv.copy()
            if P is None:
                budget = None  # nothing to use meanwhile: solve at once
        if pending is not None:
            before = pending.sweeps
            pending.advance(pending.max_sweeps if budget is None else budget)
            self.riccati_sweeps_last = pending.sweeps - before
            self.riccati_sweeps_max = max(self.riccati_sweeps_max, self.riccati_sweeps_last)
            if pending.status != "running" or budget is None:
                self._pending = None
                return self._adopt(pending, self._pending_minv)
        return P  # type: ignore[return-value]  # not None: set at the first call

    @property
    def terminal_model_inverse(self) -> np.ndarray | None:
        """``M_w⁻¹`` (m, m) of the model whose Riccati equation the terminal weight in use solves.

        Paper coordinates [1/kg, 1/(kg m²)] (the diagonal one with ``diagonal_inertia``); ``None``
        before the first call or without a terminal cost.
        """
        return None if self._P_s is None else self._P_minv.copy()

    @property
    def terminal_cost_matrix(self) -> np.ndarray | None:
        """The terminal weight P (3m, 3m) of ``ξ = [e, ė, Δ_prev]`` in physical units [SI].

        The one in use (a solve in progress replaces it when it converges); ``None`` before the
        first call or without a terminal cost.
        """
        if self._P_s is None:
            return None
        d = 1.0 / np.concatenate([self._x_max, self.max_force])
        return self._P_s * d[:, None] * d[None, :]

    def _new_qp(self) -> Any:
        qp = proxsuite.proxqp.dense.QP(self._n, 0, 0, True)
        qp.settings.eps_abs = self.eps_abs
        qp.settings.eps_rel = 0.0
        qp.settings.max_iter = self.max_iter
        qp.settings.max_iter_in = 50
        qp.settings.verbose = False
        # Must be set before init(): changing it between init() and the first solve() crashes
        # ProxSuite 0.8 with box constraints.
        qp.settings.initial_guess = proxsuite.proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
        return qp

    def reset(self) -> None:
        """Drop the QP workspace, the previous û and the terminal cost (next call starts cold)."""
        self._qp = None
        self._u_prev_w = None
        self._P_s = None
        self._pending = None
        self.last_status = "not run"
        self.solves = 0  # QP solves since reset, and those that did not converge
        self.unconverged = 0

    # ------------------------------------------------------------------ control
    def virtual_force(self, dynamics: Dynamics, reference: Reference) -> MPCVirtualForce:
        """û = û_ff + Tᵀ Δ_0, Δ_0 the first move of the condensed QP [N, N m].

        Raises:
            ReferenceTrajectoryError: A reference of the wrong size or with non-finite entries.
            ControllerError: Non-finite dynamics terms.
        """
        if dynamics.v.shape != self._shape:
            self._check_dynamics(dynamics)
        rq, rv, ra = self._reference_arrays(reference)
        e, ed = self._errors(dynamics, rq, rv)
        M = dynamics.M
        T, TT = self._T, self._TT
        m = self._m
        Mw = T.dot(M).dot(TT)
        if self.diagonal_inertia:
            d = np.diag(Mw).copy()
            c = np.zeros(m)
            self._subtract_velocity_product(c, dynamics.v)
            ff = TT.dot(d * ra)
            ff += M.dot(c)
            Minv = np.diag(1.0 / d)
        else:
            a = TT.dot(ra)
            self._subtract_velocity_product(a, dynamics.v)
            ff = M.dot(a)
            Minv = np.linalg.inv(Mw)
        ff += dynamics.nle
        ff -= dynamics.damping_force
        ff_w = T.dot(ff)
        # Condensed QP in z = Δ / Δ_max: ½ zᵀ H z + gᵀ z, box lb ≤ z ≤ ub.
        G = Minv * self.max_force  # (m, m): accelerations per unit z
        self._Gblocks[...] = G
        Gb = self._Gb
        H = Gb.T.dot(self._K).dot(Gb)
        H += self._Hconst
        x0 = self._x0
        x0[:m] = e
        x0[m:] = ed
        g = Gb.T.dot(self._L.dot(x0))
        z_prev = None
        if self._u_prev_w is not None:
            z_prev = (self._u_prev_w - ff_w) / self.max_force
            g[:m] -= self._s_w * z_prev
        if self.terminal_cost and math.isfinite(float(Minv.sum())):
            # ξ̃_N = [Φ̃ x0 + Γ̃ Gb z; z_{Nc-1}]: add ξ̃_Nᵀ P̃ ξ̃_N to the cost.
            P = self._terminal(Minv)
            Xi, xi0 = self._Xi, self._xi0
            np.dot(self._Gam_s, Gb, out=self._Xi_top)
            xi0[: 2 * m] = self._Phi_s.dot(x0)
            PXi = P.dot(Xi)
            H += Xi.T.dot(PXi)
            g += PXi.T.dot(xi0)
        self._lb_blocks[:] = (-self.force_limit - ff_w) / self.max_force
        self._ub_blocks[:] = (self.force_limit - ff_w) / self.max_force
        scale = 1.0 / float(H.diagonal().max())
        H *= scale
        g *= scale
        # One sum: a NaN or ±inf anywhere (or an overflow) makes it non-finite.
        if not math.isfinite(float(H.sum() + g.sum() + self._lb.sum() + self._ub.sum())):
            reference.check(m)
            raise ControllerError(
                "vf-mpc: the QP has non-finite data; expected finite dynamics terms (M, nle, "
                "damping) and reference"
            )
        qp = self._qp
        if qp is None:
            qp = self._new_qp()
            qp.init(H, g, None, None, None, None, None, self._lb, self._ub)
            self._qp = qp
        else:
            qp.update(H=H, g=g, l_box=self._lb, u_box=self._ub)
        qp.solve()
        info = qp.results.info
        z = qp.results.x
        if info.status == _SOLVED:
            status = "solved"
        else:
            status = str(info.status.name)
            self._qp = None  # restart cold: warm starts through failures are slow
            z = np.where(np.isfinite(z), z, 0.0)
        z = np.minimum(np.maximum(z, self._lb), self._ub)
        self.last_status = status
        self.solves += 1
        self.unconverged += status != "solved"
        plan = z.reshape(self.control_horizon, m) * self.max_force
        u_w = ff_w + plan[0]
        self._u_prev_w = u_w
        u = TT.dot(u_w)
        return MPCVirtualForce(
            u_hat=u,
            base_moment=u_w[0:3],
            base_force=u_w[3:6],
            torso_torques=u_w[6:],
            error=e,
            error_rate=ed,
            status=status,
            iterations=int(info.iter),
            plan=plan,
        )

    def parameters(self) -> dict[str, object]:
        """Horizons, period, Bryson maxima, limits, options and solver settings."""
        return {
            "name": self.name,
            "horizon": self.horizon,
            "control_horizon": self.control_horizon,
            "dt": self.dt,
            "max_error": self.max_error.tolist(),
            "max_error_rate": self.max_error_rate.tolist(),
            "max_force": self.max_force.tolist(),
            "max_force_change": [
                x if math.isfinite(x) else "inf" for x in self.max_force_change.tolist()
            ],
            "force_limit": self.force_limit.tolist(),
            "diagonal_inertia": self.diagonal_inertia,
            "terminal_cost": self.terminal_cost,
            "terminal_update_tol": self.terminal_update_tol,
            "riccati_sweeps_per_step": self.riccati_sweeps_per_step,
            "eps_abs": self.eps_abs,
            "max_iter": self.max_iter,
            "coordinates": list(self.coordinate_names),
        }


class PaperVFMPC(VFMPC):
    """VF-MPC as the paper states it: its horizons (Np = 8, Nc = 3), no terminal cost.

    The same controller as :class:`VFMPC` with ``terminal_cost=False`` by default; registered
    as ``vf-mpc-paper``, the paper-literal column of the reproduction.
    """

    name = "vf-mpc-paper"

    def __init__(self, robot: Robot, *, terminal_cost: bool = False, **kwargs: Any) -> None:
        super().__init__(robot, terminal_cost=terminal_cost, **kwargs)
