"""A static crawl (section V.C, Fig. 7(e)): footholds, CoM and base references, swing feet, weights.

One foot swings at a time, in a configurable order (default LH → LF → RH → RF). Each swing
lasts t_swing = (1 − β) T for the gait period T (default 2.4 s) and duty factor β (default 0.9:
0.24 s). Between a touchdown and the next lift-off all four feet stand: the load ramp of the
foot that landed, a CoM shift, the unload ramp of the next foot (ramps 0.08 s). Two consecutive
swings on the same side (LH → LF, RH → RF) have overlapping support triangles and get only the two
ramps (0.16 s); swings on opposite sides need the CoM to cross the diagonal and share the rest of
the period (0.56 s each).

* **Footholds.** A nominal base progression x_nom(t) = v (t − t₀) with v = stride / T, clipped to
  [0, N · stride] for N cycles. Each foot lands where its nominal stance point will be at its
  mid-stance (touchdown + β T / 2), on the terrain. The first steps are therefore shorter (the
  transition from standing) and a closing round puts every foot at nominal + N · stride, so the
  commanded distance is exactly N · stride.
* **CoM.** Before each lift-off the CoM moves (during the shift, a minimum-jerk segment) to the
  point of the support triangle of the three other feet — shrunk inward by the stated ``margin``
  (default 30 mm) — closest to the nominal CoM; during the swing it moves, inside the same shrunk
  triangle, to the point closest to the nominal CoM at touchdown. The triangle is convex, so the
  CoM keeps the margin through the whole swing, not only at lift-off; during four-foot support it
  moves between two points of the support quadrilateral.
* **Base.** The base reference is the CoM plan minus the CoM's offset from the base at the
  reference configuration (computed with Pinocchio at each instant, torso bending included), so
  the planned CoM — not the base origin — is what enters the support triangles.
  Height: on flat and rugged ground the base stays level at the standing height above the mean of
  the four feet's ground heights; **on a slope the base is kept parallel to the plane** (roll and
  pitch of the plane, standing height along its normal), so the legs keep their nominal geometry
  and stay within reach (a level base on a 20° slope would need 0.33 m of the rear legs' 0.35 m).
* **Torso bending** (optional, on by default): each torso yaw joint that carries one left and one
  right foot turns its girdle toward the foot that is ahead, q = −k atan(Δx / Δy) with gain k
  (default 0.3: about ±4° for a 0.22 m stride on the crocodile), lengthening the stride as a
  crocodile's lateral bending does.
* **Load transfer by weights.** Over the unload ramp the foot's allocation weights rise from 1 to
  ``weight_max`` (default 1000) geometrically, w = W^σ(τ) with σ = 3τ² − 2τ³, so its force falls
  smoothly (a foot's share of the load falls about as 1/w); at lift-off it leaves the stance set;
  after touchdown it re-enters with weight W and the weights fall back to 1. The force step when
  the stance set changes is the force the foot still carries at weight W: with the QP allocator
  that is its f_min (1 N), with the pseudoinverse a few newtons; the stated bound
  :data:`FORCE_STEP_BOUND` (5 % of the robot's weight) is checked by the metrics and tests.
* **Swing feet.** Horizontal minimum-jerk from lift-off to foothold; height along the ground
  line plus a clearance bump 64 τ³ (1 − τ)³ · ``clearance`` (default 50 mm).
* **Standing.** From t = 0 the base rises from the ground (base at foot level) to the standing
  height along a minimum-jerk profile of ``rise_time`` (0.8 s); the crawl starts at
  ``stand_time`` (1.0 s). Phases: standing [0, t₀), transition (the first cycle, shorter first
  steps), crawling, closing (the closing round and the final settling).
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin
import scipy.sparse as sp
from scipy.interpolate import CubicSpline

from vffasa._proxsuite import proxsuite
from vffasa.controllers.base import Reference
from vffasa.errors import ScenarioError
from vffasa.geometry import hull_polygon, shrink_polygon, support_margin
from vffasa.paper import CRAWL_PERIOD, CRAWL_STRIDE
from vffasa.robot import Robot
from vffasa.sim.terrain import Flat, Slope, Terrain

__all__ = [
    "FORCE_STEP_BOUND",
    "CrawlParams",
    "CrawlPlan",
    "Step",
    "shrink_polygon",
    "support_margin",
]

#: Stated bound on the largest foot-force step at a stance change, as a share of m g.
FORCE_STEP_BOUND = 0.05
GRAVITY = 9.81
#: Sample period of the CoM path QP [s].
COM_SAMPLE = 0.04
#: Weight λ of the nominal progression in the CoM path QP [1/s⁴].
COM_TRACKING = 10.0
#: Jerk time scale τ of the CoM path QP [s].
COM_JERK_TIME = 0.1
#: Extra margin of the sampled constraints [m], so the spline between samples keeps the margin.
COM_MARGIN_PAD = 0.002


# ---------------------------------------------------------------------- profiles
def _minjerk(s: float) -> tuple[float, float, float]:
    """Minimum-jerk 10s³ − 15s⁴ + 6s⁵ on [0, 1] and its first two derivatives in s."""
    if s <= 0.0:
        return 0.0, 0.0, 0.0
    if s >= 1.0:
        return 1.0, 0.0, 0.0
    s2 = s * s
    return s2 * s * (10 - 15 * s + 6 * s2), 30 * s2 * (1 - s) ** 2, 60 * s * (1 - s) * (1 - 2 * s)


def _smoothstep(s: float) -> float:
    s = min(max(s, 0.0), 1.0)
    return s * s * (3.0 - 2.0 * s)


# ---------------------------------------------------------------------- polygons
def _project(point: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Closest point of the convex CCW polygon ``poly`` to ``point``."""
    if support_margin(point, poly) >= 0.0:
        return np.asarray(point, dtype=float)[:2].copy()
    best, best_d = poly[0], math.inf
    for a, b in zip(poly, np.roll(poly, -1, axis=0), strict=True):
        e = b - a
        s = min(max(float((point[:2] - a) @ e) / float(e @ e), 0.0), 1.0)
        c = a + s * e
        d = float(np.linalg.norm(point[:2] - c))
        if d < best_d:
            best, best_d = c, d
    return np.asarray(best, dtype=float).copy()


# ---------------------------------------------------------------------- data
@dataclass(frozen=True)
class CrawlParams:
    """Parameters of the static crawl (defaults: the paper's 2.4 s period, 0.22 m stride).

    Attributes:
        period: Gait period T [s].
        stride: Stride length per cycle [m].
        duty_factor: Share β of the period each foot stands (0.75 < β < 1).
        order: Swing order of the feet (default LH → LF → RH → RF when the robot has them).
        margin: Stability margin kept by the CoM reference at every lift-off and swing [m].
        ramp_time: Duration of each weight ramp (unload, load) [s].
        weight_max: Weight of an unloaded foot.
        clearance: Swing height above the ground line [m].
        bend: Bend the torso with the gait.
        bend_gain: Bending gain k (q = −k atan(Δx / Δy)).
        stand_time: Start of the crawl [s] (standing before).
        rise_time: Duration of the standing rise [s].
        settle_time: Duration of the final CoM move and hold [s].
    """

    period: float = CRAWL_PERIOD
    stride: float = CRAWL_STRIDE
    duty_factor: float = 0.9
    order: tuple[str, ...] | None = None
    margin: float = 0.030
    ramp_time: float = 0.08
    weight_max: float = 1000.0
    clearance: float = 0.050
    bend: bool = True
    bend_gain: float = 0.3
    stand_time: float = 1.0
    rise_time: float = 0.8
    settle_time: float = 0.6

    def timing(self, side_changes: int = 2) -> tuple[float, float, float, float]:
        """(ramp, swing, short gap, long gap) durations [s].

        A gap is the four-foot time from one touchdown to the next lift-off (a load and an unload
        ramp, plus the CoM shift). Between two feet of the same side the two support triangles
        overlap and the short gap (the two ramps) suffices; between feet of opposite sides the CoM
        must cross the diagonal and gets the long gap, the rest of the period.

        Args:
            side_changes: Consecutive swings on opposite sides per cycle (2 for LH → LF → RH → RF).

        Raises:
            ScenarioError: A period, stride or duty factor that leaves no time to shift the CoM.
        """
        for name in ("period", "stride", "ramp_time", "weight_max", "stand_time", "settle_time"):
            val = getattr(self, name)
            if not (math.isfinite(val) and val > 0):
                raise ScenarioError(f"crawl {name} = {val}; expected finite and > 0")
        if not (self.margin >= 0.0 and self.clearance >= 0.0 and self.rise_time > 0):
            raise ScenarioError("crawl margin and clearance must be >= 0, rise_time > 0")
        if self.rise_time > self.stand_time:
            raise ScenarioError(
                f"crawl rise_time {self.rise_time} s exceeds stand_time {self.stand_time} s"
            )
        if not (0.75 < self.duty_factor < 1.0):
            raise ScenarioError(
                f"duty factor {self.duty_factor}: a crawl with one foot in swing at a time "
                "needs 0.75 < β < 1"
            )
        swing = (1.0 - self.duty_factor) * self.period
        short = 2.0 * self.ramp_time
        n_long = max(int(side_changes), 1)
        long = (self.period - 4.0 * swing - (4 - n_long) * short) / n_long
        if long - short < 0.05:
            raise ScenarioError(
                f"period {self.period} s, duty factor {self.duty_factor}, ramps "
                f"{self.ramp_time} s leave {long - short:.3f} s to move the CoM across the "
                "diagonal; need >= 0.05 s"
            )
        return self.ramp_time, swing, short, long


@dataclass(frozen=True)
class Step:
    """One swing of one foot.

    Attributes:
        foot: Foot name.
        index: Index of the foot in ``robot.feet``.
        liftoff: Lift-off time [s].
        touchdown: Touchdown time [s].
        start: Foothold before the swing (3,) [m].
        end: Foothold after the swing (3,) [m], on the terrain.
        com_liftoff: Planned horizontal CoM at lift-off (2,) [m].
        com_touchdown: Planned horizontal CoM at touchdown (2,) [m].
        margin: Smallest planned stability margin over the swing [m].
    """

    foot: str
    index: int
    liftoff: float
    touchdown: float
    start: np.ndarray
    end: np.ndarray
    com_liftoff: np.ndarray = field(default_factory=lambda: np.zeros(2))
    com_touchdown: np.ndarray = field(default_factory=lambda: np.zeros(2))
    margin: float = math.nan


class CrawlPlan:
    """A planned static crawl over a terrain: everything a scenario and the simulator consume.

    Args:
        robot: The controller's robot (feet, CoM, torso joints).
        terrain: The ground (default flat, μ = 0.5).
        cycles: Number of gait cycles N (commanded distance N · stride).
        params: Gait parameters.

    Raises:
        ScenarioError: Bad parameters, an unknown foot in the order, too few feet.
    """

    def __init__(
        self,
        robot: Robot,
        terrain: Terrain | None = None,
        cycles: int = 3,
        params: CrawlParams | None = None,
    ) -> None:
        self.robot = robot
        self.terrain = terrain if terrain is not None else Flat()
        self.params = p = params if params is not None else CrawlParams()
        if int(cycles) != cycles or cycles < 1:
            raise ScenarioError(f"crawl cycles = {cycles}; expected an integer >= 1")
        self.cycles = int(cycles)
        if len(robot.feet) != 4:
            raise ScenarioError(f"the crawl needs a quadruped; {robot.name} has {len(robot.feet)}")
        self.feet = robot.foot_names
        self.order = self._order(p.order)
        side = {f.name: f.nominal_position[1] > 0 for f in robot.feet}
        self._side = side
        changes = sum(
            side[a] != side[b]
            for a, b in zip(self.order, (*self.order[1:], self.order[0]), strict=True)
        )
        self.t_ramp, self.t_swing, self.gap_short, self.gap_long = p.timing(changes)
        self.h = robot.standing_height
        self.n_torso = robot.n_torso
        self._torso0 = robot.torso_reference()
        self._q = robot.standing_configuration()
        # Base orientation: parallel to a slope, level otherwise.
        if isinstance(self.terrain, Slope):
            n = self.terrain.normal(0.0, 0.0)
            self.rpy = np.array([-math.asin(n[1]), math.atan2(n[0], n[2]), 0.0])
        else:
            self.rpy = np.zeros(3)
        self.R = np.asarray(pin.rpy.rpyToMatrix(*self.rpy))
        self._quat = pin.Quaternion(self.R).coeffs().copy()
        self._bend_pairs = self._bend_joints() if p.bend else []
        body = np.array([f.nominal_position for f in robot.feet])
        self.nominal_offsets = (self.R @ body.T).T  # feet relative to the base, world axes
        self.base_stand = np.zeros(3)
        if isinstance(self.terrain, Slope):
            self.base_stand[2] = self._base_height(np.zeros(2), None)
        self.initial_anchors = np.array(
            [self.terrain.on_surface((self.base_stand + o)[:2]) for o in self.nominal_offsets]
        )
        if not isinstance(self.terrain, Slope):
            self.base_stand[2] = self.h + float(np.mean(self.initial_anchors[:, 2]))
        self.t0 = p.stand_time
        self.velocity = p.stride / p.period
        self.distance_commanded = self.cycles * p.stride
        self._plan()

    # ------------------------------------------------------------------ construction
    def _order(self, order: Sequence[str] | None) -> tuple[str, ...]:
        if order is None:
            if set(self.feet) == {"rf", "lf", "rh", "lh"}:
                return ("lh", "lf", "rh", "rf")
            pos = {f.name: f.nominal_position for f in self.robot.feet}
            front = sorted(self.feet, key=lambda n: -pos[n][0])[:2]
            hind = [n for n in self.feet if n not in front]

            def left(pair: list[str]) -> tuple[str, str]:
                a, b = sorted(pair, key=lambda n: -pos[n][1])
                return a, b

            lf, rf = left(front)
            lh, rh = left(hind)
            return (lh, lf, rh, rf)
        order = tuple(order)
        if sorted(order) != sorted(self.feet):
            raise ScenarioError(
                f"crawl order {list(order)} must name each foot of {list(self.feet)} once"
            )
        return order

    def _bend_joints(self) -> list[tuple[int, int, int]]:
        """(torso index, left foot, right foot) for each yaw torso joint carrying a foot pair."""
        out = []
        model = self.robot.model
        for k, name in enumerate(self.robot.torso_joints):
            jid = model.getJointId(name)
            if "RZ" not in model.joints[jid].shortname():
                continue
            idx = [i for i, f in enumerate(self.robot.feet) if f.joint_id == jid]
            if len(idx) != 2:
                continue
            a, b = sorted(idx, key=lambda i: -self.robot.feet[i].nominal_position[1])
            out.append((k, a, b))
        return out

    def _base_height(self, xy: np.ndarray, ground: np.ndarray | None) -> float:
        if isinstance(self.terrain, Slope):
            n = self.terrain.normal(0.0, 0.0)
            return self.terrain.height(float(xy[0]), float(xy[1])) + self.h / float(n[2])
        assert ground is not None
        return self.h + float(np.mean(ground[:, 2]))

    def _x_nom(self, t: float) -> float:
        return min(max(self.velocity * (t - self.t0), 0.0), self.distance_commanded)

    def _plan(self) -> None:
        p = self.params
        nominal_com = self._com_offset(self.base_stand, self._torso0)
        self.com_start = (self.base_stand + nominal_com)[:2]
        footholds = self.initial_anchors.copy()
        steps: list[Step] = []
        windows: list[tuple[float, float, np.ndarray]] = []
        hold_sets: list[tuple[float, np.ndarray]] = [(self.t0, footholds.copy())]
        prev: tuple[str, float] | None = None
        slots = [self.order[k % 4] for k in range(4 * self.cycles)]
        final = np.array(
            [
                self.terrain.on_surface(
                    (self.base_stand + o)[:2] + np.array([self.distance_commanded, 0.0])
                )
                for o in self.nominal_offsets
            ]
        )
        k = 0
        closing = False
        pending: list[str] = []
        while True:
            if k < len(slots):
                foot = slots[k]
            else:
                if not closing:
                    closing = True
                    pending = [f for f in self.order]
                if not pending:
                    break
                foot = pending.pop(0)
                i = self.feet.index(foot)
                if np.linalg.norm(footholds[i] - final[i]) < 1e-3:
                    continue
            k += 1
            i = self.feet.index(foot)
            if prev is None:
                lo = self.t0 + self.gap_long
            else:
                same = self._side[prev[0]] == self._side[foot]
                lo = prev[1] + (self.gap_short if same else self.gap_long)
            td = lo + self.t_swing
            prev = (foot, td)
            if closing:
                end = final[i].copy()
            else:
                x = self._x_nom(td + 0.5 * p.duty_factor * p.period)
                end = self.terrain.on_surface(
                    (self.base_stand + self.nominal_offsets[i])[:2] + np.array([x, 0.0])
                )
            others = [j for j in range(4) if j != i]
            tri = shrink_polygon(hull_polygon(footholds[others]), p.margin)
            c_lo = _project(self.com_start + np.array([self._x_nom(lo), 0.0]), tri)
            c_td = _project(self.com_start + np.array([self._x_nom(td), 0.0]), tri)
            hull = np.vstack([footholds[others][:, :2]])
            margin = min(support_margin(c_lo, hull), support_margin(c_td, hull))
            steps.append(Step(foot, i, lo, td, footholds[i].copy(), end, c_lo, c_td, margin))
            windows.append((lo - 0.5 * self.t_ramp, td, tri))
            footholds[i] = end
            hold_sets.append((td, footholds.copy()))
        t_slot = (prev[1] if prev is not None else self.t0) + self.t_ramp
        self.t_crawl_end = t_slot
        self.final_anchors = footholds
        base_final = np.array([self.distance_commanded, 0.0, 0.0]) + self.base_stand
        com_final = (base_final + self._com_offset(base_final, self._torso0))[:2]
        self._com_spline = self._optimize_com(windows, hold_sets, t_slot + p.settle_time, com_final)
        self.duration = t_slot + p.settle_time + 0.4
        self.steps = tuple(steps)
        self._by_foot: list[list[Step]] = [[s for s in steps if s.index == i] for i in range(4)]
        self._lo_by_foot = [[s.liftoff for s in lst] for lst in self._by_foot]
        first_cycle_end = self.t0 + p.period
        crawl_end = self.t0 + self.cycles * p.period
        self.phases: dict[str, tuple[float, float]] = {
            "standing": (0.0, self.t0),
            "transition": (self.t0, first_cycle_end),
            "crawling": (first_cycle_end, crawl_end),
            "closing": (crawl_end, self.duration),
            "gait": (self.t0, self.duration),
        }
        if self.cycles == 1:
            self.phases.pop("crawling")

    # ------------------------------------------------------------------ kinematics
    def _configuration(self, base: np.ndarray, torso: np.ndarray) -> np.ndarray:
        q = self._q.copy()
        q[:3] = base
        q[3:7] = self._quat
        q[7:] = torso
        return q

    def _com_offset(self, base: np.ndarray, torso: np.ndarray) -> np.ndarray:
        """CoM minus base position (3,) [m] at the reference orientation and torso angles."""
        model, data = self.robot.model, self.robot.data
        q = self._configuration(np.zeros(3), torso)
        return np.asarray(pin.centerOfMass(model, data, q), dtype=float).copy()

    # ------------------------------------------------------------------ queries
    def _active_step(self, i: int, t: float) -> Step | None:
        """The step of foot i whose window [liftoff − ramp, touchdown + ramp] holds t."""
        lst = self._by_foot[i]
        j = bisect.bisect_right(self._lo_by_foot[i], t + self.t_ramp) - 1
        if 0 <= j < len(lst):
            s = lst[j]
            if s.liftoff - self.t_ramp <= t < s.touchdown + self.t_ramp:
                return s
        return None

    def _last_foothold(self, i: int, t: float) -> np.ndarray:
        j = bisect.bisect_right(self._lo_by_foot[i], t) - 1
        return self.initial_anchors[i] if j < 0 else self._by_foot[i][j].end

    def ground_point(self, i: int, t: float) -> np.ndarray:
        """Planned ground point (3,) [m] under foot i at t (interpolated during its swing)."""
        s = self._active_step(i, t)
        if s is None or t < s.liftoff:
            return self._last_foothold(i, t) if s is None else s.start
        if t >= s.touchdown:
            return s.end
        sig, _, _ = _minjerk((t - s.liftoff) / (s.touchdown - s.liftoff))
        return s.start + sig * (s.end - s.start)

    def in_stance(self, i: int, t: float) -> bool:
        """Whether foot i is in the stance set at t."""
        s = self._active_step(i, t)
        return s is None or not (s.liftoff <= t < s.touchdown)

    def stance_at(self, t: float) -> np.ndarray:
        """Stance mask (n_feet,) at t."""
        return np.array([self.in_stance(i, t) for i in range(4)])

    def swing_position(self, i: int, t: float, start: np.ndarray | None = None) -> np.ndarray:
        """Position (3,) [m] of foot i at t: its swing trajectory (or its foothold in stance).

        Args:
            i: Foot index.
            t: Time [s].
            start: Where the foot actually was at lift-off (a slipped foot); the offset from the
                planned start fades out over the swing so the foot lands on the planned foothold.
        """
        s = self._active_step(i, t)
        if s is None or not (s.liftoff <= t < s.touchdown):
            return self.ground_point(i, t)
        tau = (t - s.liftoff) / (s.touchdown - s.liftoff)
        sig, _, _ = _minjerk(tau)
        pos = s.start + sig * (s.end - s.start)
        pos[2] += self.params.clearance * 64.0 * tau**3 * (1.0 - tau) ** 3
        if start is not None:
            pos += (1.0 - sig) * (np.asarray(start, dtype=float) - s.start)
        return pos

    def weight(self, i: int, t: float) -> float:
        """Allocation weight multiplier of foot i at t (1 outside its ramps)."""
        s = self._active_step(i, t)
        if s is None:
            return 1.0
        w = self.params.weight_max
        if t < s.liftoff:
            return float(w ** _smoothstep((t - (s.liftoff - self.t_ramp)) / self.t_ramp))
        if t < s.touchdown:
            return float(w)
        return float(w ** (1.0 - _smoothstep((t - s.touchdown) / self.t_ramp)))

    def weights_at(self, t: float) -> dict[str, float]:
        """Weight multiplier of every foot at t."""
        return {f: self.weight(i, t) for i, f in enumerate(self.feet)}

    def _optimize_com(
        self,
        windows: list[tuple[float, float, np.ndarray]],
        hold_sets: list[tuple[float, np.ndarray]],
        t_end: float,
        com_final: np.ndarray,
    ) -> CubicSpline:
        """The CoM path: samples every ``COM_SAMPLE`` s from one QP, then a C² cubic spline.

        min Σ |a_k|² + τ² |j_k|² + λ |c_k − c_nom,k|²  (a, j: finite-difference acceleration and
        jerk; c_nom: the nominal progression), subject to: the CoM in the shrunk support triangle
        from half an unload ramp before each lift-off to its touchdown, in the shrunk support
        polygon of the four feet otherwise, at rest at the start and the end.
        """
        h = COM_SAMPLE
        n = math.ceil((t_end - self.t0) / h) + 1
        ts = self.t0 + h * np.arange(n)
        ts[-1] = max(ts[-1], t_end)
        nominal = np.array([self.com_start + np.array([self._x_nom(t), 0.0]) for t in ts])
        nominal[-1] = com_final
        m = 2 * n
        # Second and third differences, per coordinate (x and y interleaved: index 2k + c).
        d2 = sp.diags([1.0, -2.0, 1.0], [0, 1, 2], shape=(n - 2, n)) / h**2
        d3 = sp.diags([-1.0, 3.0, -3.0, 1.0], [0, 1, 2, 3], shape=(n - 3, n)) / h**3
        eye2 = sp.identity(2)
        A2, A3 = sp.kron(d2, eye2), sp.kron(d3, eye2)
        lam, tau = COM_TRACKING, COM_JERK_TIME
        # Scaled by h⁴ so the entries are O(1) for the solver.
        H = (h**4 * (A2.T @ A2 + tau**2 * (A3.T @ A3) + lam * sp.identity(m))).tocsc()
        g = -(h**4) * lam * nominal.ravel()
        # Rest at both ends: c_0 = c_1 = start, c_{n-2} = c_{n-1} = final.
        eq_rows, eq_b = [], []
        for k, target in (
            (0, self.com_start),
            (1, self.com_start),
            (n - 2, com_final),
            (n - 1, com_final),
        ):
            for c in range(2):
                row = np.zeros(m)
                row[2 * k + c] = 1.0
                eq_rows.append(row)
                eq_b.append(target[c])
        A = sp.csc_matrix(np.array(eq_rows))
        b = np.array(eq_b)
        c_rows, c_cols, c_vals, lo_b = [], [], [], []
        r = 0
        margin = self.params.margin + COM_MARGIN_PAD
        for k, t in enumerate(ts[2:-2], start=2):
            poly = None
            for w0, w1, tri in windows:
                if w0 - h <= t <= w1 + h:  # one sample beyond: the spline keeps the margin
                    poly = tri
                    break
            if poly is None:
                j = bisect.bisect_right([hs[0] for hs in hold_sets], t) - 1
                poly = shrink_polygon(hull_polygon(hold_sets[max(j, 0)][1]), margin)
            elif COM_MARGIN_PAD:
                poly = shrink_polygon(poly, COM_MARGIN_PAD)
            for a_, b_ in zip(poly, np.roll(poly, -1, axis=0), strict=True):
                e = b_ - a_
                nrm = np.array([-e[1], e[0]]) / math.hypot(e[0], e[1])
                c_rows += [r, r]
                c_cols += [2 * k, 2 * k + 1]
                c_vals += [nrm[0], nrm[1]]
                lo_b.append(float(nrm @ a_))
                r += 1
        C = sp.csc_matrix((c_vals, (c_rows, c_cols)), shape=(r, m))
        lo_arr = np.array(lo_b)
        hi_arr = np.full(r, 1e20)
        res = proxsuite.proxqp.sparse.solve(
            H, g, A, b, C, lo_arr, hi_arr, eps_abs=1e-9, max_iter=20000, verbose=False
        )
        x = np.asarray(res.x, dtype=float)
        if res.info.status != proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED or x.size != m:
            raise ScenarioError(
                f"no CoM path keeps the {self.params.margin * 1e3:.0f} mm margin for this gait "
                f"(QP status {res.info.status}); lower the margin or lengthen the period"
            )
        pts = x.reshape(n, 2)
        return CubicSpline(ts, pts, bc_type="clamped")

    def com_plan(self, t: float) -> np.ndarray:
        """Planned horizontal CoM (2,) [m] at t (the standing CoM before the crawl)."""
        spl = self._com_spline
        t = min(max(t, float(spl.x[0])), float(spl.x[-1]))
        return np.asarray(spl(t), dtype=float)

    def torso_reference(self, t: float) -> np.ndarray:
        """Torso joint references (n_torso,) [rad] at t (bending with the gait)."""
        q = self._torso0.copy()
        if self._bend_pairs:
            for k, a, b in self._bend_pairs:
                pa, pb = self.ground_point(a, t), self.ground_point(b, t)
                q[k] += -self.params.bend_gain * math.atan2(pa[0] - pb[0], pa[1] - pb[1])
        return q

    def _pose(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Base position (3,) and torso angles at t."""
        torso = self.torso_reference(t)
        if t < self.t0:
            sig, _, _ = _minjerk(t / self.params.rise_time)
            if isinstance(self.terrain, Slope):
                drop = self.h * self.R[:, 2]
            else:
                drop = np.array([0.0, 0.0, self.h])
            return self.base_stand - (1.0 - sig) * drop, torso
        com = self.com_plan(t)
        off = self._com_offset(np.zeros(3), torso)
        xy = com - off[:2]
        ground = None
        if not isinstance(self.terrain, Slope):
            ground = np.array([self.ground_point(i, t) for i in range(4)])
        return np.array([xy[0], xy[1], self._base_height(xy, ground)]), torso

    def configuration(self, t: float) -> np.ndarray:
        """Reference configuration (nq,) of the robot at t (Pinocchio order)."""
        base, torso = self._pose(t)
        return self._configuration(base, torso)

    def reference(self, t: float, h: float = 1e-3) -> Reference:
        """The reference (paper order) at t; velocity and acceleration by central differences.

        Args:
            t: Time [s].
            h: Difference step [s] (the profiles are C², so the error is O(h²)).
        """
        x = np.empty((3, 6 + self.n_torso))
        for row, ti in enumerate((t - h, t, t + h)):
            base, torso = self._pose(max(ti, 0.0))
            x[row, :3] = self.rpy
            x[row, 3:6] = base
            x[row, 6:] = torso
        if t < h:  # one-sided at t = 0 (the profile starts at rest)
            x[0] = x[1]
        v = (x[2] - x[0]) / (2 * h)
        a = (x[2] - 2 * x[1] + x[0]) / (h * h)
        return Reference.from_euler_rates(x[1].copy(), v, a)

    def initial_configuration(self) -> np.ndarray:
        """Configuration at t = 0: the base on the ground (foot level), oriented as planned."""
        return self.configuration(0.0)

    def planned_margins(self) -> np.ndarray:
        """The smallest planned stability margin of each step [m]."""
        return np.array([s.margin for s in self.steps])

    def describe(self) -> dict[str, object]:
        """JSON-serializable summary (parameters, steps, phases) for run logs."""
        p = self.params
        return {
            "period": p.period,
            "stride": p.stride,
            "duty_factor": p.duty_factor,
            "order": list(self.order),
            "margin": p.margin,
            "ramp_time": p.ramp_time,
            "weight_max": p.weight_max,
            "clearance": p.clearance,
            "bend": bool(self._bend_pairs),
            "bend_gain": p.bend_gain,
            "cycles": self.cycles,
            "distance_commanded": self.distance_commanded,
            "start": self.t0,
            "base_orientation_rpy": self.rpy.tolist(),
            "terrain": self.terrain.info(),
            "timing": {
                "gap_same_side": self.gap_short,
                "gap_across": self.gap_long,
                "ramp": self.t_ramp,
                "swing": self.t_swing,
            },
            "steps": [
                {
                    "foot": s.foot,
                    "liftoff": s.liftoff,
                    "touchdown": s.touchdown,
                    "start": s.start.tolist(),
                    "end": s.end.tolist(),
                    "margin": s.margin,
                }
                for s in self.steps
            ],
        }
