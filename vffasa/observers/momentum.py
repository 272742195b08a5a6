"""A generalized-momentum observer of the lumped disturbance of the virtual-force model (eq. 7).

The controller's model of the torso (eq. 7, with the disturbance the paper leaves to future work,
section VI) is

    M q̈ + C q̇ + G − f_r = B̂ u + d,

where B̂ u is the generalized force the allocation *delivers* and d lumps everything the model
misses: pushes (Jᵀ f_push), the inertia the paper's diagonal model drops ((D − M) q̈), the legs'
mass, parameter errors, actuation and contact shortfalls. This module estimates d without an
acceleration measurement.

Why a momentum observer (and not an extended state observer). De Luca & Mattone's residual
(De Luca, Mattone, "Actuator failure detection and isolation using generalized momenta", ICRA
2003; "Sensorless robot collision detection and hybrid force/motion control", ICRA 2005; survey:
Haddadin, De Luca, Albu-Schäffer, "Robot collisions: a survey on detection, isolation, and
identification", IEEE T-RO 33(6), 2017, sec. IV) integrates the momentum balance
``ṗ = τ + Cᵀ q̇ − G + d`` (which uses ``Ṁ = C + Cᵀ``) so that ``ṙ = K (d − r)``: the estimate is an
exact first-order filter of the true d, decoupled per coordinate, whatever the trajectory — so
its one parameter K *is* its bandwidth, its error has a closed form, and in closed loop with FASA
the error dynamics stay block-triangular (below). An extended state observer (Han 2009; Gao 2003)
would also need no acceleration, but it adds an observer of q and q̇ with its own gains (two or
three per coordinate, a bandwidth ω_o setting all of them), re-estimates the velocity we already
measure, and its disturbance channel is second order, so its response to a step is not a single
time constant. The momentum observer needs only the model terms VF-FASA already computes.

Coordinates. Pinocchio's free-flyer velocity is in the base (LOCAL) frame, so its momentum
p = M v is a body-frame quantity; the paper's gains and the disturbance's meaning (a lateral push
is an F_y) are world-aligned. The observer therefore works on the paper-order momentum
π = M̂_w ẋ, with ẋ = T v the world-aligned velocity (T of :mod:`vffasa.controllers._common`) and
M̂_w the controller's inertia in those coordinates: the full ``T M Tᵀ`` or its diagonal ``D``
(the paper's model, ``diagonal_inertia=True``). Its rate along the motion is

    π̇ = T (B̂ u + f_r − nle + M c) + Ṁ̂_w ẋ + T d,
        Ṁ_w = T (Ŝ M + M Ŝᵀ + C + Cᵀ) Tᵀ,    Ṫ = T Ŝ,  Ŝ = blockdiag([ω]×, [ω]×, 0),

with c = [ω × v_lin, 0, 0] the frame term of :mod:`vffasa.controllers._common`, C Pinocchio's
Coriolis matrix (``pin.computeCoriolisMatrix``; Pinocchio's C satisfies Ṁ = C + Cᵀ for the
local free flyer, checked by finite differences in the tests) and, for the diagonal model,
Ṁ̂_w = diag(Ṁ_w). For the full model this is De Luca's ``Ṫ p + T (τ + f_r − G + Cᵀ v + d)``. The
continuous observer

    r = K (π − π(0) − ∫ (T (B̂ u + f_r − nle + M c) + Ṁ̂_w ẋ + r) dt)   ⇒   ṙ = K (T d − r)

gives the world-aligned estimate r ≈ T d, and d̂ = Tᵀ r in Pinocchio's coordinates, which the
controller subtracts from û.

Discrete time. The controller samples at Δt; the filter's pole is the exact ``a = exp(−K Δt)``,
so a constant d is reached with time constant exactly 1/K.

*Full model* — in Pinocchio's local coordinates, where the momentum balance needs no Coriolis
matrix: M in local coordinates depends on the torso angles only, ∫ Ṁ v dt over a period is
(M_k − M_{k−1}) v_{k−1} to first order, so p_k − p_{k−1} − ∫ Ṁ v = M_k (v_k − v_{k−1}), and with
ν = f_r − nle (C v + G, the RNEA term the controller's :class:`Dynamics` already holds) the
local estimate ρ = Tᵀ r is

    ρ_k = a (ρ_{k−1} − Δt Ŝ_k ρ_{k−1}) + (1 − a) (M_k (v_k − v_{k−1}) / Δt − B̂u_{k−1}
          − ½ (ν_{k−1} + ν_k)).

(The trapezoid ½ (M_{k−1} + M_k) in place of M_k costs one more product per tick and changed
the estimate by less than 2e-4 N on the paper's timeline.)

The −Ŝρ term (measured ω) turns the world-aligned filter ṙ = K (T d − r) into local
coordinates: with K equal within each 3-block (the default, one K) T commutes with diag(K) and
r = T ρ obeys it exactly; a K that differs inside a block applies (1 − a) world-aligned,
ρ_k = ρ' + Tᵀ (1 − a) T (δ − ρ'). No attitude is differenced (M in local coordinates depends on
the torso angles only; T appears only to report r = T ρ and to clip), and the update is one
product of six stacked rows: its cost is a few NumPy calls and no Pinocchio call. This is the
same observer as the world-aligned form of the previous release, π = T M v with
σ = T (f_r − G + Cᵀ v + Ŝ p) and Pinocchio's C; the tests keep that form as the oracle (the two
agree to 0.5 % of the estimate's range, their difference halving with Δt).

*Diagonal model* — the paper's controller assumes the local inertia D̃ = Tᵀ D T, D = diag(T M Tᵀ),
for the world-aligned acceleration (its law is û = Tᵀ D ẍ_ref + M c + nle − f_r, c = −[ω × v_lin, 0]
the frame term), so the d it must cancel is

    d_D = D̃ (v̇ − c) + M c − ν − B̂u = d + (D̃ − M)(v̇ − c),

the full model's d plus the inertia it drops. In closed loop d_D depends on the compensation
through (D̃ − M) v̇, and the plain filter's error would decay at the rates K eig(D̃ M⁻¹), anywhere in
(0, 2K); the gain P = M D̃⁻¹ (the world-aligned M_w D⁻¹) restores the rate K on the linearisation
(the tests compute the closed loop's eigenvalues). In the local coordinates of the full model, with
δ_k = D̃ (v_k − v_{k−1})/Δt + (M − D̃) c − B̂u_{k−1} − ½ (ν_{k−1} + ν_k) and Γ = diag(1 − a),

    ρ_k = ρ' + Γ P (δ_k − ρ')
        = ρ' + Γ (M (v_k − v_{k−1})/Δt − M c + P (M c − B̂u_{k−1} − ½ (ν_{k−1} + ν_k) − ρ')),

which needs D̃ only inside P: the update is one product of a fixed (m, 5m + 9) matrix with the
stacked [M Δv, B̂u, ν_{k−1}, ν_k, ρ, Ŝρ, c] — no Coriolis matrix and no attitude difference (the
M of the small frame term M c, |c| = |ω × v_lin|, is taken with P). P is refreshed with the bound
(at a stance change and every :attr:`MomentumObserver.BOUND_EVERY` updates), not every tick: a
stale P leaves the filter's fixed point at d_D computed with the stale D̃ (and M in M c), an error
(D̃_stale − D̃)(v̇ − c) + (M_stale − M) c of the order of the attitude and torso-angle change over
25 ticks (50 ms) times the inertia's anisotropy and the acceleration — measured on the paper's
timeline without noise (rigid plant, the controller's own and the 28.6-kg model), the tracking
RMSE and the push peak agree with a per-tick P within 1 %. This replaced the
previous release's world-aligned momentum form (π = D T v with Pinocchio's Coriolis matrix in its
rate), 4.5× the cost.

Bandwidth. K (1/s), one value or one per paper coordinate; default :data:`DEFAULT_BANDWIDTH`
= 50 1/s (time constant 20 ms, Δt K = 0.1 at 500 Hz): faster than the paper's slowest closed-loop
poles (15 1/s) so that the estimate settles before the tracking error does, and below a tenth of
the control rate so that the one-period delay of the compensation stays a small phase lag.
Measurement noise passes as K σ_π (momentum noise) and actuation noise as
sqrt(KΔt / (2 − KΔt)) σ_w (white generalized-force noise per tick): a larger K rejects faster
and is noisier.

Bound (anti-windup). The input is the delivered B̂ u — never the demanded û: when an allocator
relaxes an infeasible demand (a push beyond friction), û − B̂ u is a shortfall the robot never
received; an observer fed with û would read it as disturbance, demand more, and wind up. An
allocation that enforces no limits (the pseudoinverse) can command what no contact transmits (a
pulling foot): :func:`vffasa.control_step.delivered_force` first projects each foot force on
what its contact can transmit (f_n ≥ 0, the friction cone of μ, f_n ≤ f_max, |τ| ≤ τ_max) — the
shortfall is again not a disturbance. The state r is clipped each tick into the box of what the
allocator's limits can produce with the current stance (:class:`ForceLimits`, μ, f_max, τ_max
through B̂; recomputed when the stance changes and every 25 updates): a larger estimate could not
be cancelled anyway. (The full model's update tests |ρ| ≤ min b first — T is a rotation, so
inside that ball the box cannot be left — and rotates to the paper's coordinates only beyond it.)

Stance changes. The momentum balance does not depend on which feet are down (their forces are the
input B̂ u), so the observer's state carries over a stance change unchanged; only the bound changes
(a foot that lifts takes its share out of it) and the estimate is clipped into the new box. A
touchdown impulse is not part of the rigid model (massless legs): it shows as a short transient of
d̂, filtered with the observer's time constant.

Closed-loop stability (observer + FASA). With the full model, the estimation error ε = T d − r
obeys ε̇ = −K ε + T ḋ whatever the controller does, and the FASA tracking error obeys
ë = −A0 e − A1 ė + M_w⁻¹ ε (eq. 21 plus the residual). The linear closed loop (e, ė, ε) is block
triangular: its eigenvalues are the FASA poles (κ_i, κ_{i+m}) and −K_i — the separation principle,
so any K > 0 keeps it stable. With the diagonal model, d itself depends on the acceleration
((D − M_w) ẍ), and the loop (e, ė, r) is no longer triangular; its eigenvalues at the default are
computed for every built-in robot in the tests, on the linearisation of the implemented tick map
(plant + controller + observer) by finite differences: stable wherever the diagonal law alone is
(spectral radius 0.990 with, 0.973 without the observer on the crocodile); with Table II's
front-link I_zz as printed (``crocodile-published``) the diagonal law alone is unstable at 500 Hz
(1.44) and the observer does not change that (1.53).
"""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence

import numpy as np

from vffasa.errors import ObserverError
from vffasa.observers.limits import ForceLimits
from vffasa.robot import Dynamics, Robot
from vffasa.state import state_names

__all__ = ["DEFAULT_BANDWIDTH", "DisturbanceEstimate", "MomentumObserver"]

#: Default observer bandwidth K [1/s] (time constant 20 ms).
DEFAULT_BANDWIDTH = 50.0
_SIX = struct.Struct("6d")
_THREE = struct.Struct("3d")


class DisturbanceEstimate:
    """The observer's output after one update.

    Attributes:
        d_hat: d̂ (nv,) in Pinocchio's coordinates [N, N m] — what the controller subtracts.
        paper: The same, world-aligned in paper order ``[n_x, n_y, n_z, F_x, F_y, F_z, τ...]``
            [N m, N] (computed on first access: a real-time loop needs only ``d_hat``).
        bound: The box bound it was clipped into (paper order), from the allocator's limits.
        clipped: Whether any coordinate was clipped this update.
        status: "initialized" (first sample, no estimate yet) or "updated".
    """

    __slots__ = ("_paper", "_rotation", "bound", "clipped", "d_hat", "status")

    def __init__(
        self,
        d_hat: np.ndarray,
        rotation: np.ndarray,
        bound: np.ndarray,
        clipped: bool,
        status: str,
        paper: np.ndarray | None = None,
    ) -> None:
        self.d_hat = d_hat
        self._rotation = rotation
        self.bound = bound
        self.clipped = clipped
        self.status = status
        self._paper = paper

    @property
    def paper(self) -> np.ndarray:
        """d̂ world-aligned, paper order [N m, N]."""
        if self._paper is None:
            self._paper = _to_paper(self._rotation, self.d_hat)
        return self._paper

    def __repr__(self) -> str:
        return (
            f"DisturbanceEstimate(paper={self.paper.tolist()}, clipped={self.clipped}, "
            f"status={self.status!r})"
        )


class MomentumObserver:
    """Generalized-momentum observer of the virtual-force model's lumped disturbance (see module).

    :meth:`update` runs once per control tick, with that tick's :class:`Dynamics` and the
    generalized force B̂ u delivered at the *previous* tick
    (:func:`vffasa.control_step.delivered_force`), before the controller computes this tick's û;
    the controller reads :attr:`d_hat`. A controller given the observer does this itself:
    :class:`vffasa.ControlStep` hands it the delivered force through ``controller.feedback`` and
    its next ``virtual_force`` updates the observer.

    With the diagonal model the gain is ``(I − A) M D̃⁻¹`` instead of ``(I − A)``: in closed loop
    d itself depends on the compensation through (D̃ − M) v̇, and this gain makes the linearised
    estimation error decay as ``a^k`` (rate K) again; with the full model M D̃⁻¹ = I.

    Args:
        robot: The controller's robot model.
        bandwidth: K [1/s]: one value, or one per paper coordinate (6 + n_torso). Default
            :data:`DEFAULT_BANDWIDTH`.
        limits: The allocator's limits bounding the estimate (default: the paper's μ = 0.5,
            f_max = 300 N, τ_max = 100 N m; :meth:`ForceLimits.of` reads an allocator's).
        diagonal_inertia: Observe d for the paper's diagonal inertia model instead of the full
            one. A controller given this observer sets it to its own model.
        period: The control period Δt [s] a controller's updates assume (default 0.002 s, the
            paper's 500 Hz; :func:`vffasa.sim.simulate` sets its own).

    Raises:
        ObserverError: A bandwidth that is not finite and positive, or of the wrong length, or
            a period that is not finite and positive.
    """

    name = "momentum"
    #: Updates between two recomputations of the bound with an unchanged stance.
    BOUND_EVERY = 25

    def __init__(
        self,
        robot: Robot,
        bandwidth: float | Sequence[float] | np.ndarray = DEFAULT_BANDWIDTH,
        limits: ForceLimits | None = None,
        diagonal_inertia: bool = False,
        period: float = 0.002,
    ) -> None:
        self.robot = robot
        if not (math.isfinite(period) and period > 0.0):
            raise ObserverError(f"period = {period} s; expected the control period, finite and > 0")
        self.period = float(period)
        m = 6 + robot.n_torso
        if robot.nv != m:
            raise ObserverError(f"robot has nv = {robot.nv}; expected 6 + n_torso = {m}")
        self.coordinate_names = state_names(robot.torso_joints)
        try:
            k = np.array(bandwidth, dtype=float).ravel()
        except (TypeError, ValueError):
            raise ObserverError(f"bandwidth {bandwidth!r}: expected a number [1/s]") from None
        if k.size == 1:
            k = np.full(m, float(k[0]))
        if k.shape != (m,):
            raise ObserverError(
                f"bandwidth has {k.size} entries; expected 1 or {m}, one per coordinate "
                f"{list(self.coordinate_names)} [1/s]"
            )
        if not (np.all(np.isfinite(k)) and np.all(k > 0.0)):
            raise ObserverError(f"bandwidth {k.tolist()}: expected finite values > 0 [1/s]")
        k.setflags(write=False)
        self.bandwidth = k
        self.limits = limits if limits is not None else ForceLimits()
        self.diagonal_inertia = bool(diagonal_inertia)
        self.n_torso = robot.n_torso
        self._m = m
        self._shape = (m,)
        # Paper order [angular, linear, torso] <-> Pinocchio's [linear, angular, torso].
        self._perm = np.array([3, 4, 5, 0, 1, 2, *range(6, m)])
        # The full model's local filter commutes with T when K is equal within each 3-block.
        self._block_uniform = bool(np.all(k[0:3] == k[0]) and np.all(k[3:6] == k[3]))
        T = np.zeros((m, m))
        T[6:, 6:] = np.eye(m - 6)
        self._T = T  # its R blocks are written by _rotation_map (every 25 updates, not per tick)
        self._dt_key = -1.0
        self._a = np.zeros(m)
        self._ga = np.zeros(m)
        # Full model, rows: M Δv, B̂u, (f_r − nle) at the last two ticks, ρ, Ŝρ (see update).
        self._rows = np.zeros((6, m))
        rows = self._rows
        # Row views (indexing a 2-D array costs as much as a small product): Ŝρ's torso part is 0.
        self._views = (rows[0], rows[1], rows[2], rows[3], rows[4], rows[5, :6])
        self._rows_mem = rows.data
        self._srho_offset = 5 * m * rows.itemsize
        # Diagonal model: the stacked vector S = [M Δv, B̂u, ν at the last two ticks, ρ, Ŝρ, c]
        # of the update ρ_k = B S (see _diagonal_gain), c = −ω × v_lin.
        self._dflat = np.zeros(5 * m + 9)
        flat = self._dflat
        self._dviews = tuple(flat[i * m : (i + 1) * m] for i in range(5))
        self._dflat_mem = flat.data
        self._dsrho_offset = 5 * m * flat.itemsize  # then Ŝρ (6) and c (3)
        self._gain: np.ndarray | None = None
        self._coef: np.ndarray = np.zeros(6)
        self._coef_vector = bool(np.all(k == k[0]))
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self, dynamics: Dynamics | None = None, estimate: np.ndarray | None = None) -> None:
        """Forget the state; optionally start at ``dynamics`` with a known estimate.

        Args:
            dynamics: The state to start from; default: the next :meth:`update` starts.
            estimate: The starting estimate, paper order (m,) [N m, N]; default zero.

        Raises:
            ObserverError: An estimate of the wrong size or with non-finite entries.
        """
        r = np.zeros(self._m)
        if estimate is not None:
            r = np.array(estimate, dtype=float).ravel()
            if r.shape != (self._m,) or not np.all(np.isfinite(r)):
                raise ObserverError(
                    f"estimate {r.tolist()}: expected {self._m} finite values in paper order"
                )
        self._last: tuple[np.ndarray, np.ndarray] | None = None  # full model: (M, v) at k − 1
        self._parity = 0
        self._bound = np.full(self._m, np.inf)
        self._bmin2 = math.inf
        self._bound_key: tuple[str, ...] | None = None
        self._bound_age = 0
        self._R = np.eye(3)
        self._d_hat = _to_pinocchio(self._R, r)  # the local state ρ itself
        self._rows[:] = 0.0
        self._dflat[:] = 0.0
        self._gain = None
        if dynamics is not None:
            self._R = dynamics.rotation
            self._d_hat = _to_pinocchio(self._R, r)
            if self.diagonal_inertia:
                self._start_diagonal(dynamics)
            else:
                self._start_full(dynamics)

    @property
    def d_hat(self) -> np.ndarray:
        """The current estimate d̂ (nv,) in Pinocchio's coordinates [N, N m]."""
        return self._d_hat

    @property
    def paper(self) -> np.ndarray:
        """The current estimate in paper order, world-aligned [N m, N] (a copy)."""
        return _to_paper(self._R, self._d_hat)

    @property
    def bound(self) -> np.ndarray:
        """The current bound of the estimate, paper order [N m, N] (a copy)."""
        return self._bound.copy()

    @property
    def time_constant(self) -> np.ndarray:
        """1/K per coordinate [s]."""
        return 1.0 / self.bandwidth

    # ------------------------------------------------------------------ update
    def update(
        self, dynamics: Dynamics, delivered: np.ndarray | None, dt: float
    ) -> DisturbanceEstimate:
        """One observer step (see the module's discretisation).

        Args:
            dynamics: Robot terms at this tick's measured state.
            delivered: B̂ u delivered at the previous tick (nv,) in Pinocchio's coordinates
                [N, N m]; None at the first tick.
            dt: Time since the previous update [s] (the control period).

        Returns:
            The estimate, its bound and whether it was clipped.

        Raises:
            ObserverError: A bad ``dt`` or ``delivered``, or dynamics of another robot.
        """
        v = dynamics.v
        shape = self._shape
        if v.shape != shape:
            raise ObserverError(
                f"dynamics has nv = {v.shape[0]}; expected {self._m} for robot {self.robot.name!r}"
            )
        if dt != self._dt_key:
            if not (math.isfinite(dt) and dt > 0.0):
                raise ObserverError(f"dt = {dt} s; expected the control period, finite and > 0")
            self._set_period(dt)
        u = delivered
        if u is not None and (type(u) is not np.ndarray or u.shape != shape):
            u = np.asarray(u, dtype=float)
            if u.shape != shape:
                raise ObserverError(self._bad_input(u))
        if self.diagonal_inertia:
            return self._update_diagonal(dynamics, u, dt)
        # Full model, in Pinocchio's local coordinates (module: "Discrete time"), one product:
        # ρ_k = a (ρ_{k−1} − Δt Ŝ ρ_{k−1}) + (1 − a) (M_k (v_k − v_{k−1}) / Δt − B̂u_{k−1}
        #       − ½ (ν_{k−1} + ν_k)),  ν = f_r − nle.
        stance = dynamics.stance
        key = self._bound_key
        age = self._bound_age
        if (stance is not key and stance != key) or age >= self.BOUND_EVERY:
            self._refresh_bound(dynamics)
            age = 0
        self._bound_age = age + 1
        last = self._last
        if last is None or u is None:
            self._R = dynamics.rotation
            self._start_full(dynamics)
            return DisturbanceEstimate(self._d_hat, self._R, self._bound, False, "initialized")
        x_row, u_row, c_even, c_odd, rho_row, _ = self._views
        M = dynamics.M
        par = self._parity
        np.subtract(dynamics.damping_force, dynamics.nle, out=c_odd if par else c_even)
        np.dot(M, v - last[1], out=x_row)
        u_row[...] = u
        _, _, _, w0, w1, w2, *_ = v.tolist()
        _pack_srho(self._rows_mem, self._srho_offset, w0, w1, w2, rho_row)  # row 5 = Ŝρ
        coef = self._coef
        if self._coef_vector:
            rho = coef.dot(self._rows)
        elif self._block_uniform:
            rho = (coef * self._rows).sum(axis=0)
        else:
            rho = self._rotated_gain(dynamics.rotation, self._rows)
        return self._keep(rho, dynamics.rotation, rho_row, M, v, u)

    def _keep(
        self,
        rho: np.ndarray,
        R: np.ndarray,
        rho_row: np.ndarray,
        M: np.ndarray,
        v: np.ndarray,
        u: np.ndarray,
    ) -> DisturbanceEstimate:
        """Clip ρ into the bound, keep it and this tick's M, v for the next update."""
        n2 = rho.dot(rho)
        clipped = False
        if not n2 <= self._bmin2:  # else inside the ball of radius min(b): inside the box
            if not math.isfinite(n2):
                raise ObserverError(self._bad_input(u))
            r = _to_paper(R, rho)
            b = self._bound
            if not (abs(r) <= b).all():
                np.clip(r, -b, b, out=r)
                rho = _to_pinocchio(R, r)
                clipped = True
        rho_row[...] = rho
        self._parity = 1 - self._parity
        self._last = (M, v)
        self._R = R
        self._d_hat = rho
        return DisturbanceEstimate(rho, R, self._bound, clipped, "updated")

    def _bad_input(self, u: np.ndarray) -> str:
        return (
            f"delivered B̂u has shape {u.shape} or non-finite entries; expected {self._m} "
            "finite values (the previous tick's Allocation.generalized_force)"
        )

    def _set_period(self, dt: float) -> None:
        k = self.bandwidth
        self._a = np.exp(-k * dt)
        self._ga = 1.0 - self._a
        self._dt_key = dt
        # Full model (Pinocchio order): ρ_k = a ρ' + (1 − a) (M Δv / Δt − B̂u − ν̄),
        # ν̄ = ½ (ν_{k−1} + ν_k), ρ' = ρ − Δt Ŝ ρ.
        a = self._a[self._perm]
        ga = 1.0 - a
        coef = np.stack([ga / dt, -ga, -0.5 * ga, -0.5 * ga, a, -dt * a])
        self._coef = coef[:, 0].copy() if self._coef_vector else coef

    def _rotation_map(self, R: np.ndarray) -> np.ndarray:
        """T (m, m): Pinocchio's local [linear, angular, torso] to the paper's world order."""
        T = self._T
        T[0:3, 3:6] = R
        T[3:6, 0:3] = R
        return T

    def _refresh_bound(self, dynamics: Dynamics) -> None:
        T = self._rotation_map(dynamics.rotation)
        self._bound = self.limits.bound(T, dynamics.foot_jacobians, self.n_torso)
        self._bmin2 = float(self._bound.min()) ** 2
        self._bound_key = dynamics.stance
        self._bound_age = 0

    # ------------------------------------------------------------------ full model
    def _start_full(self, dyn: Dynamics) -> None:
        rows = self._rows
        np.subtract(dyn.damping_force, dyn.nle, out=rows[2])
        rows[3] = rows[2]
        rows[4] = self._d_hat
        self._parity = 0
        self._last = (dyn.M, dyn.v)

    def _rotated_gain(self, R: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """ρ_k for a K that differs within a 3-block: the gain diag(1 − a) acts world-aligned.

        ρ_k = ρ' + Tᵀ (1 − a) T (δ − ρ') with the residual δ and ρ' = ρ − Δt Ŝ ρ.
        """
        dt = self._dt_key
        delta = rows[0] * (1.0 / dt) - rows[1] - 0.5 * (rows[2] + rows[3])
        rho_p = rows[4] - dt * rows[5]
        w = _to_paper(R, delta - rho_p)
        w *= self._ga
        return rho_p + _to_pinocchio(R, w)

    # ------------------------------------------------------------------ diagonal model
    def _update_diagonal(
        self, dynamics: Dynamics, u: np.ndarray | None, dt: float
    ) -> DisturbanceEstimate:
        # Module: "Diagonal model" — in Pinocchio's local coordinates, one product:
        # ρ_k = B [M Δv, M c, B̂u, ν_even, ν_odd, ρ, Ŝρ] with B built from P = M D̃⁻¹.
        stance = dynamics.stance
        key = self._bound_key
        age = self._bound_age
        R = dynamics.rotation
        fresh = (stance is not key and stance != key) or age >= self.BOUND_EVERY
        if fresh:
            self._refresh_bound(dynamics)
            age = 0
        self._bound_age = age + 1
        last = self._last
        if last is None or u is None:
            self._R = R
            self._start_diagonal(dynamics)
            return DisturbanceEstimate(self._d_hat, R, self._bound, False, "initialized")
        if fresh or self._gain is None:
            self._gain = self._diagonal_gain(dynamics)
        mv_row, u_row, n_even, n_odd, rho_row = self._dviews
        M = dynamics.M
        v = dynamics.v
        par = self._parity
        np.subtract(dynamics.damping_force, dynamics.nle, out=n_odd if par else n_even)
        np.dot(M, v - last[1], out=mv_row)
        u_row[...] = u
        v0, v1, v2, w0, w1, w2, *_ = v.tolist()
        mem, offset = self._dflat_mem, self._dsrho_offset
        _pack_srho(mem, offset, w0, w1, w2, rho_row)
        _THREE.pack_into(  # c = −ω × v_lin, after Ŝρ
            mem, offset + 48, w2 * v1 - w1 * v2, w0 * v2 - w2 * v0, w1 * v0 - w0 * v1
        )
        return self._keep(self._gain.dot(self._dflat), R, rho_row, M, v, u)

    def _start_diagonal(self, dyn: Dynamics) -> None:
        _, _, n_even, n_odd, rho_row = self._dviews
        np.subtract(dyn.damping_force, dyn.nle, out=n_even)
        n_odd[...] = n_even
        rho_row[...] = self._d_hat
        self._parity = 0
        self._last = (dyn.M, dyn.v)
        self._gain = None

    def _diagonal_gain(self, dyn: Dynamics) -> np.ndarray:
        """The update's matrix B (m, 5m + 9) at this tick's M and attitude (module docstring).

        With P = M D̃⁻¹, D̃ = Tᵀ diag(T M Tᵀ) T, Γ = Tᵀ diag(1 − a) T (= diag(1 − a) when K is
        equal within each 3-block) and Q = I − Γ P, the columns that multiply
        [M Δv, B̂u, ν_{k−1}, ν_k, ρ, Ŝρ (6), c (3)] are
        B = [Γ/Δt, −Γ P, −½ Γ P, −½ Γ P, Q, −Δt Q[:, :6], (Γ P − Γ) M[:, :3]].
        """
        m = self._m
        T = self._rotation_map(dyn.rotation)
        M = dyn.M
        dw = (T.dot(M) * T).sum(axis=1)  # D = diag(T M Tᵀ), paper order
        P = M.dot(T.T / dw).dot(T)  # M D̃⁻¹ = M Tᵀ D⁻¹ T
        dt = self._dt_key
        ga = self._ga
        G = np.diag(ga[self._perm]) if self._block_uniform else T.T.dot(ga[:, None] * T)
        GP = G.dot(P)
        Q = np.eye(m) - GP
        # M c through this tick's M (refreshed with the gain: M depends on the torso angles only).
        return np.hstack(
            (G / dt, -GP, -0.5 * GP, -0.5 * GP, Q, -dt * Q[:, :6], (GP - G).dot(M[:, :3]))
        )

    def parameters(self) -> dict[str, object]:
        """Name, bandwidth [1/s], period [s], model and limits, JSON-serializable."""
        return {
            "name": self.name,
            "bandwidth": self.bandwidth.tolist(),
            "period": self.period,
            "diagonal_inertia": self.diagonal_inertia,
            "limits": self.limits.as_dict(),
        }


def _pack_srho(
    mem: memoryview, offset: int, w0: float, w1: float, w2: float, rho: np.ndarray
) -> None:
    """Write Ŝρ = ([ω]× ρ_lin, [ω]× ρ_ang) as six doubles at ``offset`` of ``mem``.

    (A slice assignment of the same six values costs about twice as much.)
    """
    x0, x1, x2, y0, y1, y2, *_ = rho.tolist()
    _SIX.pack_into(
        mem,
        offset,
        w1 * x2 - w2 * x1,
        w2 * x0 - w0 * x2,
        w0 * x1 - w1 * x0,
        w1 * y2 - w2 * y1,
        w2 * y0 - w0 * y2,
        w0 * y1 - w1 * y0,
    )


def _to_paper(R: np.ndarray, x: np.ndarray) -> np.ndarray:
    """T x: Pinocchio's [linear, angular, torso] (local) to paper order, world-aligned."""
    out = np.empty_like(x)
    out[0:3] = R.dot(x[3:6])
    out[3:6] = R.dot(x[0:3])
    out[6:] = x[6:]
    return out


def _to_pinocchio(R: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Tᵀ w: paper order, world-aligned, to Pinocchio's local coordinates."""
    out = np.empty_like(w)
    out[0:3] = w[3:6].dot(R)
    out[3:6] = w[0:3].dot(R)
    out[6:] = w[6:]
    return out


def _skew(w: np.ndarray) -> np.ndarray:
    x, y, z = w.tolist()
    return np.array(((0.0, -z, y), (z, 0.0, -x), (-y, x, 0.0)))
