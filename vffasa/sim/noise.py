"""Sensor and actuator noise of the paper's section IV.

Additive Gaussian noise with the paper's standard deviations, scaled by a level: ``none`` (0),
``low`` (0.1×) and ``high`` (1×). Where each noise enters:

========================  ========  ==============================================================
signal                    σ (high)  where it enters
========================  ========  ==============================================================
base position             10 mm     measurement: the controller's q (world frame, per axis)
base attitude             1°        measurement: the controller's orientation, R_meas = exp(δ) R,
                                    δ ∈ R³ in {w} with σ per axis
torso joint angles        0.1°      measurement: the controller's torso joint positions
foot position             5 mm      measurement: the world foot points the controller's Jacobians
                                    (eq. 22–24) are built at
contact force             2 N       actuation: added per component to each commanded foot force
                                    before the plant applies it (and clips it to what the contact
                                    can transmit)
joint torque              1 N·m     actuation: added to each commanded torso torque
========================  ========  ==============================================================

The paper names no velocity noise. The controller's velocity comes from
:class:`VelocitySource`: ``"true"`` (the plant's velocity, no noise — what ``vffasa reproduce``
uses, so that the paper's six noise sources are the only ones) or ``"filtered"`` (a backward
difference of the noisy measured configuration through a first-order low-pass filter of stated
cut-off). Metrics are always computed on the true state.

All draws come from one ``numpy.random.Generator`` seeded by the run's seed, in a fixed order
per control step, so the same seed gives a bit-identical run. A loop that knows how many draws a
tick takes asks for them at once (:meth:`NoiseModel.draw`) and scales them itself: the values do
not change, only the count of generator calls (one a tick instead of four).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from vffasa.errors import ScenarioError
from vffasa.measurement import MeasuredState
from vffasa.option import Option
from vffasa.paper import NOISE_LEVELS, NOISE_STD

__all__ = [
    "NOISE_LEVELS",
    "PAPER_NOISE_STD",
    "NoiseModel",
    "VelocityFilter",
    "VelocitySource",
    "perturbed_configuration",
    "perturbed_quaternion",
]


class VelocitySource(Option):
    """Velocity source: where the controller's velocity comes from."""

    #: The plant's true velocity (the paper names no velocity noise; the default).
    TRUE = "true"
    #: A backward difference of the noisy measured configuration, low-pass filtered.
    FILTERED = "filtered"


#: Multipliers of the paper's standard deviations, and those at the "high" level (section IV,
#: SI units): :data:`vffasa.paper.NOISE_LEVELS`, :data:`vffasa.paper.NOISE_STD`.
PAPER_NOISE_STD = NOISE_STD


@dataclass
class NoiseModel:
    """Seeded additive Gaussian noise at one level.

    Args:
        level: "none", "low" or "high" (or a float multiplier).
        seed: Seed of the generator.

    ``std`` (σ per signal at this level) is read when the model is first used.
    """

    level: str | float = "none"
    seed: int = 0

    def __post_init__(self) -> None:
        if isinstance(self.level, str):
            if self.level not in NOISE_LEVELS:
                raise ScenarioError(
                    f"unknown noise level {self.level!r}; expected one of {list(NOISE_LEVELS)}"
                )
            self.scale = NOISE_LEVELS[self.level]
        else:
            self.scale = float(self.level)
            if not math.isfinite(self.scale) or self.scale < 0:
                raise ScenarioError(f"noise multiplier must be >= 0, got {self.level}")
        self.rng = np.random.default_rng(self.seed)
        s = {k: v * self.scale for k, v in PAPER_NOISE_STD.items()}
        self.std = s
        self._back: np.ndarray | None = None  # draws put back (put_back), taken first

    def draw(self, n: int) -> np.ndarray:
        """The stream's next ``n`` standard normals (those put back first).

        Every draw of this model takes its numbers here, so a loop may take a tick's draws in
        one call and scale them itself: ``standard_normal(n)`` then ``standard_normal(m)`` is
        ``standard_normal(n + m)`` split, and ``normal(0, σ)`` is ``0 + σ z`` of such a z.
        """
        back = self._back
        if back is None:
            return self.rng.standard_normal(n)
        size = back.shape[0]
        if n < size:
            self._back = back[n:]
            return back[:n]
        self._back = None
        if n == size:
            return back
        return np.concatenate((back, self.rng.standard_normal(n - size)))

    def put_back(self, z: np.ndarray) -> None:
        """Return draws taken (:meth:`draw`) and not used: the next draws take them first."""
        back = self._back
        self._back = z if back is None else np.concatenate((z, back))

    @property
    def active(self) -> bool:
        """Whether any noise is drawn."""
        return self.scale > 0.0

    def measure_configuration(self, q: np.ndarray) -> np.ndarray:
        """The controller's configuration: base position, attitude and torso angles with noise."""
        if not self.active:
            return q
        # One draw for the three signals: the stream and the values of three normal() calls
        # (position, attitude, torso), each loc + scale z with loc = 0.
        n = q.shape[0] - 1
        # σ z per draw (normal(0, σ)'s product; its "0 +" only turns a -0.0 into +0.0, which the
        # sums absorb)
        return perturbed_configuration(q, (self.configuration_std(n) * self.draw(n)).tolist())

    def measure(self, state: MeasuredState) -> MeasuredState:
        """A noisy measurement of ``state``: base position and attitude, joint angles.

        The draws are those of :meth:`measure_configuration` on ``[p, quaternion, joints]``
        (joint angles take the torso-angle σ); velocities are left to the velocity source.
        """
        if not self.active:
            return state
        q = np.concatenate([state.base_position, state.base_quaternion, state.joint_positions])
        qm = self.measure_configuration(q)
        return MeasuredState(
            qm[0:3],
            qm[3:7],
            state.base_linear_velocity,
            state.base_angular_velocity,
            state.joint_names,
            qm[7:],
            state.joint_velocities,
        )

    def configuration_std(self, n: int) -> np.ndarray:
        """σ of each draw of :meth:`measure_configuration`: position ×3, attitude ×3, torso."""
        sig = self.__dict__.get("_std_configuration")
        if sig is None or sig.shape[0] != n:
            s = self.std
            sig = np.array(
                [s["base_position"]] * 3 + [s["base_attitude"]] * 3 + [s["torso_angle"]] * (n - 6)
            )
            self._std_configuration = sig
        return sig

    def measure_feet(self, positions: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """The controller's knowledge of the world foot points (k, 3) [m].

        Args:
            positions: The true points (k, 3) [m].
            out: Where to write them (may be ``positions`` itself, when the caller owns it).
        """
        if not self.active:
            return positions
        z = self.draw(positions.size).reshape(positions.shape)
        noise = z * self.std["foot_position"]
        return np.add(positions, noise, out=out)

    def actuate(self, forces: np.ndarray, torques: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Commanded foot forces (k, 3) [N] and torso torques [N m] with actuation noise."""
        if not self.active:
            return forces, torques
        m = forces.size
        z = self.draw(m + torques.size)
        f = forces + z[:m].reshape(forces.shape) * self.std["contact_force"]
        t = torques + z[m:].reshape(torques.shape) * self.std["joint_torque"]
        return f, t


def perturbed_configuration(q: np.ndarray, d: list[float]) -> np.ndarray:
    """A configuration ``[p, quaternion xyzw, torso]`` with errors ``d`` (nq - 1) added.

    ``d`` is ``[δp (3) [m], δ attitude (3) [rad] in {w}, δ torso (nq - 7) [rad]]``: the position
    and torso angles add, the attitude multiplies (:func:`perturbed_quaternion`). Python floats
    are IEEE doubles: these scalar sums and products are numpy's float64 ones, bit for bit, for
    one array built at the end instead of a dozen small-array ops.
    """
    ql = q.tolist()
    x, y, z, w = perturbed_quaternion(ql[3:7], d[3:6])
    torso = [a + b for a, b in zip(ql[7:], d[6:], strict=True)]
    return np.array([ql[0] + d[0], ql[1] + d[1], ql[2] + d[2], x, y, z, w, *torso])


def perturbed_quaternion(quat: list[float], delta: list[float]) -> tuple[float, ...]:
    """The unit quaternion ``(x, y, z, w)`` of exp3(δ) ^wR_b: an attitude error δ [rad] in {w}.

    The product q(exp3(δ)) ⊗ q in scalar arithmetic (the same rotation as Pinocchio's
    ``exp3(δ) @ R``, to rounding), with w ≥ 0 as Eigen's rotation-to-quaternion conversion gives
    for the small rotations a measurement error is.
    """
    x2, y2, z2, w2 = quat
    dx, dy, dz = delta
    theta = math.sqrt(dx * dx + dy * dy + dz * dz)
    # sin(θ/2)/θ, by its series below 1e-4 rad (exact to rounding there, no 0/0).
    s = math.sin(0.5 * theta) / theta if theta > 1e-4 else 0.5 - theta * theta / 48.0
    x1, y1, z1, w1 = s * dx, s * dy, s * dz, math.cos(0.5 * theta)
    w = w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2
    x = w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2
    y = w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2
    z = w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2
    return (x, y, z, w) if w >= 0.0 else (-x, -y, -z, -w)


class VelocityFilter:
    """Velocity estimate from measured configurations: backward difference + first-order low-pass.

    Args:
        model: Pinocchio model (for the difference on the configuration manifold).
        dt: Sampling period [s].
        cutoff: Low-pass cut-off frequency [Hz].
    """

    def __init__(self, model: pin.Model, dt: float, cutoff: float = 20.0) -> None:
        if cutoff <= 0 or dt <= 0:
            raise ScenarioError("velocity filter needs dt > 0 and cutoff > 0")
        self.model = model
        self.dt = dt
        tau = 1.0 / (2.0 * math.pi * cutoff)
        self.alpha = dt / (tau + dt)
        self._q_prev: np.ndarray | None = None
        self._v: np.ndarray | None = None

    def reset(self, q: np.ndarray, v: np.ndarray) -> None:
        """Start from a known configuration and velocity."""
        self._q_prev = q.copy()
        self._v = v.copy()

    def update(self, q_meas: np.ndarray) -> np.ndarray:
        """The filtered velocity after a new measurement."""
        if self._q_prev is None or self._v is None:
            self.reset(q_meas, np.zeros(self.model.nv))
            assert self._v is not None
            return self._v.copy()
        raw = pin.difference(self.model, self._q_prev, q_meas) / self.dt
        self._v = self._v + self.alpha * (raw - self._v)
        self._q_prev = q_meas.copy()
        return self._v.copy()
