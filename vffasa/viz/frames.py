"""What the viewer draws at each instant of a run, computed without any viewer.

:func:`compute_frames` turns a :class:`~vffasa.sim.log.Run` into :class:`SceneFrames`: for each
drawn sample the full-model configuration (legs solved by inverse kinematics so the feet sit on the
logged foot points), the contact-force arrows with their friction ratio ``|f_t| / (μ f_n)``, the
centre of mass's ground projection, the support polygon, the reference base configuration, and the
swing, slip and out-of-reach flags. The meshcat layer (:mod:`vffasa.viz.meshcat_viewer`) only
draws these numbers, so everything here is testable without a browser.

Only numpy and Pinocchio are imported here.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from vffasa import robots
from vffasa.errors import LogError, URDFError, VFFASAError
from vffasa.geometry import hull_polygon, support_margin
from vffasa.legs import LegKinematics
from vffasa.robot import Robot
from vffasa.sim.log import Run
from vffasa.state import configuration_from_paper

__all__ = [
    "IK_TOLERANCE",
    "LegPoser",
    "SceneFrames",
    "compute_frames",
    "friction_ratio",
    "ratio_color",
    "robot_for_run",
    "sample_indices",
]

#: A foot whose IK residual is above this [m] is drawn stretched and marked out of reach.
IK_TOLERANCE = 1e-3

#: Standard gravity [m/s²], to scale the force arrows to the robot's weight.
GRAVITY = 9.81


def robot_for_run(run: Run, robot: Robot | str | None = None) -> Robot:
    """The robot a run was simulated with, checked against the run's configuration size.

    Args:
        run: The run log.
        robot: A robot, a built-in robot name or a URDF path overriding the log's metadata.

    Returns:
        The robot: the built-in robot named in the log, else the URDF recorded in it (with the
        logged torso joints and the default ``<foot>_foot`` frames).

    Raises:
        LogError: The robot cannot be rebuilt from the log, or does not match its configuration.
    """
    if isinstance(robot, Robot):
        out = robot
    else:
        name = robot or str(run.metadata.get("robot", ""))
        try:
            if name in robots.BUILTIN_ROBOTS:
                out = robots.load(name)
            else:
                urdf = robot or str(run.metadata.get("urdf", ""))
                feet_meta = run.metadata.get("feet")
                feet = (
                    {str(k): str(v) for k, v in feet_meta.items()}
                    if isinstance(feet_meta, dict)
                    else {f: f"{f}_foot" for f in run.foot_names} or None
                )
                torso = run.metadata.get("torso_joints", [])
                ref = run.metadata.get("reference_q")
                out = Robot.from_urdf(
                    urdf,
                    torso_joints=[str(j) for j in torso] if isinstance(torso, list) else (),
                    feet=feet,
                    reference_q=np.asarray(ref, dtype=float) if isinstance(ref, list) else None,
                )
        except VFFASAError as exc:
            raise LogError(
                f"cannot rebuild the robot of this run ({name or 'unnamed'}): {exc}; "
                "name it explicitly (--robot NAME|URDF)"
            ) from exc
    nq = run["q"].shape[1]
    if nq != out.nq:
        raise LogError(
            f"the run's configuration has {nq} entries but robot {out.name!r} has nq={out.nq}"
        )
    return out


def sample_indices(t: np.ndarray, fps: float) -> np.ndarray:
    """Indices of the samples nearest to the frame times 0, 1/fps, 2/fps, ... up to the end.

    Args:
        t: Sample times (N,) [s], increasing.
        fps: Frames per second [Hz].
    """
    if t.size == 0:
        return np.zeros(0, dtype=int)
    if not (math.isfinite(fps) and fps > 0):
        raise VFFASAError(f"fps = {fps}; expected a finite frame rate > 0 [Hz]")
    n = math.floor((t[-1] - t[0]) * fps + 1e-9) + 1
    times = t[0] + np.arange(n) / fps
    if t.size == 1:
        return np.zeros(n, dtype=int)
    right = np.clip(np.searchsorted(t, times), 1, t.size - 1)
    left = right - 1
    idx = np.where(times - t[left] <= t[right] - times, left, right)
    return idx.astype(int)


def friction_ratio(force: np.ndarray, mu: float, normal: np.ndarray | None = None) -> np.ndarray:
    """How close contact forces are to the friction cone's edge: ``|f_t| / (μ f_n)``.

    Args:
        force: Forces (..., 3) [N] in {w}.
        mu: Friction coefficient.
        normal: Unit contact normal (3,) (default +z).

    Returns:
        The ratio (...,): 0 on the cone's axis, 1 on its edge, above 1 outside; ``inf`` for a
        force that does not push (f_n ≤ 0) but is not zero.
    """
    n = np.array([0.0, 0.0, 1.0]) if normal is None else np.asarray(normal, dtype=float)
    f = np.asarray(force, dtype=float)
    fn = f @ n
    ft = np.linalg.norm(f - fn[..., None] * n, axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(fn > 1e-9, ft / (mu * np.maximum(fn, 1e-300)), np.inf)
    return np.where(np.linalg.norm(f, axis=-1) < 1e-9, 0.0, r)


def ratio_color(ratio: float) -> tuple[float, float, float]:
    """RGB in [0, 1] for a friction ratio: green (0) → yellow (0.5) → red (≥ 1)."""
    r = 1.0 if not math.isfinite(ratio) else min(max(ratio, 0.0), 1.0)
    if r < 0.5:
        return (2.0 * r * 0.95, 0.8, 0.15)
    return (0.95, 0.8 * (2.0 - 2.0 * r), 0.15)


class LegPoser:
    """Full-model configurations of a robot from its reduced configuration and foot points.

    For a URDF with legs (crocodile-full, solo12, ...) each leg's joints are solved by damped
    least squares (:class:`vffasa.legs.LegKinematics`, warm-started from the previous frame) so
    that the foot reaches its world point; a foot out of reach is left stretched toward it, with
    its residual reported. For a URDF without leg joints (the paper's 3-link crocodile) the full
    configuration is the reduced one with the other joints at the reference configuration.

    Args:
        robot: The robot.
        tol: IK tolerance [m].
        max_iter: IK iteration cap per call.
    """

    def __init__(self, robot: Robot, tol: float = 1e-6, max_iter: int = 100) -> None:
        self.robot = robot
        self.model = robot.full_model
        try:
            self.legs: LegKinematics | None = LegKinematics(robot, tol=tol, max_iter=max_iter)
        except (URDFError, VFFASAError):
            self.legs = None
        full, red = self.model, robot.model
        self._base_q = np.arange(7)
        self._torso_full = np.array(
            [full.joints[full.getJointId(n)].idx_q for n in robot.torso_joints], dtype=int
        )
        self._torso_red = np.array(
            [red.joints[red.getJointId(n)].idx_q for n in robot.torso_joints], dtype=int
        )

    @property
    def has_legs(self) -> bool:
        """Whether the full model has leg joints to solve."""
        return self.legs is not None

    def full_configuration(self, q: np.ndarray) -> np.ndarray:
        """Full-model configuration with base and torso from ``q``, others at the reference."""
        out = np.asarray(self.robot.reference_configuration, dtype=float).copy()
        out[:7] = q[:7]
        out[self._torso_full] = q[self._torso_red]
        return out

    def pose(self, q: np.ndarray, feet: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Full configuration and per-foot residual [m] with the feet on ``feet`` (n_feet, 3).

        Without legs, the residual is the distance of each foot frame from its point.
        """
        if self.legs is not None:
            sol = self.legs.solve(q, feet)
            return sol.q, np.asarray(sol.residuals, dtype=float)
        q_full = self.full_configuration(q)
        return q_full, np.linalg.norm(self.robot.foot_positions(q) - feet, axis=1)


@dataclass(frozen=True)
class SceneFrames:
    """Everything drawn at each frame of a replay.

    Attributes:
        times: Frame times (F,) [s] (the run's sample times).
        samples: Indices of the run's samples drawn (F,).
        q_full: Full-model configurations (F, full nq).
        q_ref: Reference configurations of the reduced model (F, nq).
        feet: World foot points (F, n_feet, 3) [m] (the logged anchors).
        ik_residual: Distance of each drawn foot from its logged point (F, n_feet) [m].
        reachable: Whether each foot is within :data:`IK_TOLERANCE` of its point (F, n_feet).
        forces: Applied world contact forces (F, n_feet, 3) [N].
        friction: Friction ratio ``|f_t| / (μ f_n)`` of each force (F, n_feet).
        stance: Stance flags (F, n_feet).
        slip: Slip flags (F, n_feet).
        com: Centre of mass (F, 3) [m].
        support: Per frame, the support polygon's vertices (k, 2) [m], counter-clockwise.
        com_inside: Whether the CoM's ground projection is inside the support polygon (F,).
        mu: Friction coefficient the ratios use.
        foot_names: Names of the feet.
    """

    times: np.ndarray
    samples: np.ndarray
    q_full: np.ndarray
    q_ref: np.ndarray
    feet: np.ndarray
    ik_residual: np.ndarray
    reachable: np.ndarray
    forces: np.ndarray
    friction: np.ndarray
    stance: np.ndarray
    slip: np.ndarray
    com: np.ndarray
    support: tuple[np.ndarray, ...]
    com_inside: np.ndarray
    mu: float
    foot_names: tuple[str, ...]

    def __len__(self) -> int:
        return int(self.samples.shape[0])


def _array(run: Run, name: str, shape: tuple[int, ...], fill: float | bool) -> np.ndarray:
    """The run's array ``name``, or a constant of ``shape`` when an older log lacks it."""
    if name in run.arrays:
        return np.asarray(run.arrays[name])
    return np.full(shape, fill)


def compute_frames(
    run: Run,
    robot: Robot,
    fps: float = 30.0,
    samples: Sequence[int] | np.ndarray | None = None,
    poser: LegPoser | None = None,
) -> SceneFrames:
    """Compute what to draw at each frame of a replay of ``run``.

    Args:
        run: The run log.
        robot: Its robot (see :func:`robot_for_run`).
        fps: Frame rate of the replay [Hz] (ignored when ``samples`` is given).
        samples: Explicit sample indices to draw.
        poser: Leg IK to reuse (e.g. a live view's, to keep its warm start).

    Returns:
        The frames.

    Raises:
        LogError: The run has no samples or arrays of inconsistent shapes.
    """
    t = np.asarray(run.t, dtype=float)
    n, n_feet = t.shape[0], len(robot.feet)
    if n == 0:
        raise LogError("the run has no samples to draw")
    idx = sample_indices(t, fps) if samples is None else np.asarray(samples, dtype=int)
    q = np.asarray(run["q"], dtype=float)[idx]
    x_ref = np.asarray(run["x_ref"], dtype=float)[idx]
    anchors = _array(run, "anchors", (n, n_feet, 3), 0.0)
    if anchors.shape[1:] != (n_feet, 3):
        raise LogError(f"anchors have shape {anchors.shape}; expected (N, {n_feet}, 3)")
    if "anchors" not in run.arrays:
        anchors = np.array([robot.foot_positions(qq) for qq in run["q"]])
    feet = np.asarray(anchors, dtype=float)[idx]
    forces = np.asarray(_array(run, "forces", (n, n_feet, 3), 0.0), dtype=float)[idx]
    stance = np.asarray(_array(run, "stance", (n, n_feet), True), dtype=bool)[idx]
    slip = np.asarray(_array(run, "slip", (n, n_feet), False), dtype=bool)[idx]
    mu = float(run.metadata.get("mu", 0.5))  # type: ignore[arg-type]

    poser = poser or LegPoser(robot)
    m = len(idx)
    q_full = np.zeros((m, robot.full_model.nq))
    residual = np.zeros((m, n_feet))
    com = np.zeros((m, 3))
    q_ref = np.zeros((m, robot.nq))
    support: list[np.ndarray] = []
    inside = np.zeros(m, dtype=bool)
    # A MuJoCo log carries the plant's whole configuration: draw the legs as simulated.
    logged = run.arrays.get("q_full")
    if logged is not None and np.shape(logged) != (n, robot.full_model.nq):
        logged = None
    for i in range(m):
        if logged is None:
            q_full[i], residual[i] = poser.pose(q[i], feet[i])
        else:
            q_full[i] = logged[idx[i]]
        com[i] = robot.center_of_mass(q[i])
        q_ref[i] = configuration_from_paper(x_ref[i])
        pts = feet[i][stance[i]]
        poly = hull_polygon(pts)
        support.append(poly)
        inside[i] = support_margin(com[i, :2], poly) >= -1e-12  # on an edge counts
    return SceneFrames(
        times=t[idx],
        samples=idx,
        q_full=q_full,
        q_ref=q_ref,
        feet=feet,
        ik_residual=residual,
        reachable=residual <= IK_TOLERANCE,
        forces=forces,
        friction=friction_ratio(forces, mu),
        stance=stance,
        slip=slip,
        com=com,
        support=tuple(support),
        com_inside=inside,
        mu=mu,
        foot_names=tuple(robot.foot_names),
    )


def rotation_to(direction: np.ndarray, axis: int = 1) -> np.ndarray:
    """A rotation (3, 3) taking the body ``axis`` (0 x, 1 y, 2 z) onto ``direction``."""
    d = np.asarray(direction, dtype=float)
    norm = float(np.linalg.norm(d))
    if norm < 1e-12:
        return np.eye(3)
    a = np.zeros(3)
    a[axis] = 1.0
    q = pin.Quaternion.FromTwoVectors(a, d / norm)
    return np.asarray(q.matrix(), dtype=float)
