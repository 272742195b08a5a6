"""The two readings of Table II's front-link inertia, measured side by side.

Table II prints the front link's I_zz as 1288.45e-3 kg m², which no rigid body can have (it breaks
the triangle inequality, ``urdf/README.md``); read as a ×10 misprint it is 128.845e-3. vffasa
adopts that reading (robot ``crocodile``) and keeps the printed value as ``crocodile-published``.
This module holds what is measured to compare them, so the figures can be re-measured
(``benchmarks/table2_readings.py`` runs the study; ``vffasa reproduce`` puts the per-run figures in
its report):

* :func:`phase_relaxed_share` — share of control ticks whose allocation could not meet the virtual
  force inside the limits (QP ``relaxed`` or ``fallback``), per phase (stand-up, push, tracking);
* :func:`push_foot_forces` — the front feet's vertical forces during the push, against section
  V.A ("the left front leg force rises to approximately 80 N, while the right front leg force
  drops to about 15 N");
* :func:`virtual_force_summary` — the Fig. 6 quantities (base virtual force and moment, torso
  virtual torques) per phase;
* :func:`model_coupling` — how far the paper's diagonal controller model is from the full M at
  the standing pose, for a reading and a reference point of the base coordinates (the base frame's
  origin, or link b's CoM about which the paper's Newton–Euler model is written, eq. 1–7).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, NamedTuple

import numpy as np

from vffasa.paper import PUSH_FOOT_FORCES
from vffasa.robot import Robot
from vffasa.state import state_names

__all__ = [
    "PAPER_PUSH_FORCES",
    "ModelCoupling",
    "commanded_min_normal_force",
    "model_coupling",
    "phase_relaxed_share",
    "push_foot_forces",
    "run_extras",
    "virtual_force_summary",
]

#: Section V.A: front foot vertical forces during the push [N]
#: (:data:`vffasa.paper.PUSH_FOOT_FORCES`).
PAPER_PUSH_FORCES = PUSH_FOOT_FORCES

_PHASES = ("standing", "push", "tracking", "fault")


def _phases(run: Any) -> dict[str, tuple[float, float]]:
    phases = run.metadata.get("scenario", {}).get("phases", {})
    return {k: (float(v[0]), float(v[1])) for k, v in phases.items() if k in _PHASES}


def _push_window(run: Any) -> tuple[float, float] | None:
    for c in run.metadata.get("scenario", {}).get("components", []):
        if c.get("type") == "Push":
            return float(c["start"]), float(c["end"])
    return None


def phase_relaxed_share(run: Any) -> dict[str, float]:
    """Share of control ticks [%] whose allocation was ``relaxed`` or ``fallback``, per phase.

    A relaxed tick is one where the virtual force û could not be met inside the friction cones,
    force and torque limits (eq. 31), so the QP returned the closest feasible forces. The
    pseudoinverse (eq. 38) enforces no limit and is never relaxed (its share is 0 by definition).

    Returns:
        Phase name → share [%] over the control ticks in it (phases the run reached), and
        ``"all"`` over the whole run.
    """
    t = run["t"]
    st = run["status"]
    codes = list(run.metadata.get("status_codes", []))
    bad = np.zeros(st.shape, dtype=bool)
    for name in ("relaxed", "fallback"):
        if name in codes:
            bad |= st == codes.index(name)
    ticks = st >= 0
    out: dict[str, float] = {}
    windows = {**_phases(run), "all": (-np.inf, np.inf)}
    for name, (t0, t1) in windows.items():
        sel = ticks & (t >= t0) & (t < t1)
        if np.any(sel):
            out[name] = 100.0 * float(np.sum(bad & sel)) / float(np.sum(sel))
    return out


def push_foot_forces(run: Any) -> dict[str, float]:
    """Front feet's vertical forces [N] under the push (section V.A), as the plant applied them.

    Returns:
        ``lf_fz_max_n`` (largest left-front f_z during the push), ``rf_fz_min_n`` (smallest
        right-front f_z during it), their means over the push (``lf_fz_mean_n``,
        ``rf_fz_mean_n``) and the means over the 0.2 s before it (``lf_fz_before_n``,
        ``rf_fz_before_n``). Empty when the run has no push or did not reach its end.
    """
    window = _push_window(run)
    feet = list(run.foot_names)
    t = run["t"]
    if window is None or "lf" not in feet or "rf" not in feet or not t.size or t[-1] < window[1]:
        return {}
    fz = run["forces"][:, :, 2]
    lf, rf = fz[:, feet.index("lf")], fz[:, feet.index("rf")]
    during = (t >= window[0]) & (t < window[1])
    before = (t >= window[0] - 0.2) & (t < window[0])
    return {
        "lf_fz_max_n": float(np.max(lf[during])),
        "rf_fz_min_n": float(np.min(rf[during])),
        "lf_fz_mean_n": float(np.mean(lf[during])),
        "rf_fz_mean_n": float(np.mean(rf[during])),
        "lf_fz_before_n": float(np.mean(lf[before])),
        "rf_fz_before_n": float(np.mean(rf[before])),
    }


def virtual_force_summary(run: Any) -> dict[str, dict[str, float]]:
    """The Fig. 6 virtual forces per phase: û = [n̂_b, f̂_b, τ̂] in the paper's order (eq. 6).

    Returns:
        Phase → ``fy_peak_n`` (largest |f̂_y|), ``fz_mean_n`` (mean f̂_z), ``nx_peak_nm`` (largest
        |n̂_x|), ``nz_peak_nm`` (largest |n̂_z|) and ``tau_f1_peak_nm``, ``tau_h1_peak_nm``
        (largest |τ̂|) [N, N m].
    """
    t = run["t"]
    u = run["u_hat_paper"]
    out: dict[str, dict[str, float]] = {}
    for name, (t0, t1) in _phases(run).items():
        sel = (t >= t0) & (t < t1)
        if not np.any(sel):
            continue
        w = u[sel]
        entry = {
            "fy_peak_n": float(np.max(np.abs(w[:, 4]))),
            "fz_mean_n": float(np.mean(w[:, 5])),
            "nx_peak_nm": float(np.max(np.abs(w[:, 0]))),
            "nz_peak_nm": float(np.max(np.abs(w[:, 2]))),
        }
        if w.shape[1] > 6:
            entry["tau_f1_peak_nm"] = float(np.max(np.abs(w[:, 6])))
        if w.shape[1] > 7:
            entry["tau_h1_peak_nm"] = float(np.max(np.abs(w[:, 7])))
        out[name] = entry
    return out


def commanded_min_normal_force(run: Any) -> dict[str, float]:
    """Smallest commanded vertical force of each foot over the run [N].

    Negative: the allocation asked that foot to pull on the ground, which the plant cannot apply
    (the weighted pseudoinverse of eq. 38 enforces no f_n ≥ 0).
    """
    cmd = run["forces_cmd"]
    if not cmd.shape[0]:
        return {}
    return {name: float(np.min(cmd[:, i, 2])) for i, name in enumerate(run.foot_names)}


def run_extras(run: Any) -> dict[str, Any]:
    """Everything above for one run, JSON-serializable (``vffasa reproduce`` stores it per run)."""
    return {
        "relaxed_pct": phase_relaxed_share(run),
        "push_forces": push_foot_forces(run),
        "virtual_forces": virtual_force_summary(run),
        "commanded_min_fz_n": commanded_min_normal_force(run),
    }


class ModelCoupling(NamedTuple):
    """How far the diagonal controller model is from the full M at one pose.

    Attributes:
        reference_point: "base-origin" or "link-b-com".
        diagonal: diag(M) in the paper's order [kg m², kg].
        worst_pair: The two coordinates with the largest normalized coupling.
        worst_coupling: |M_ij| / sqrt(M_ii M_jj) for that pair (0: decoupled, 1: singular).
        min_gain_ratio: Smallest eigenvalue of D^-1/2 M D^-1/2: along that direction the model
            D over-estimates the inertia by 1 / min_gain_ratio, which multiplies the closed-loop
            gains of eq. (21) there.
    """

    reference_point: str
    diagonal: np.ndarray
    worst_pair: tuple[str, str]
    worst_coupling: float
    min_gain_ratio: float


def model_coupling(robot: Robot, reference_point: str = "base-origin") -> ModelCoupling:
    """The paper's diagonal model against the full M at the robot's standing pose.

    The inertia matrix is expressed in the paper's coordinates (eq. 6: world-aligned base angular
    velocity, base linear velocity, torso rates). Its translational part depends on the point
    whose velocity is the base velocity: the base frame's origin (Pinocchio's free flyer, what
    vffasa's controllers use), or link b's CoM (the point eq. 4 writes the wrench at). With
    ẋ_c = S ẋ_o, S = [[I, 0, 0], [-[r]×, I, 0], [0, 0, I]] (r: origin → link b's CoM, world
    axes), M_c = S⁻ᵀ M_o S⁻¹.

    Args:
        robot: A robot with a floating base.
        reference_point: "base-origin" or "link-b-com".

    Raises:
        ValueError: An unknown reference point.
    """
    if reference_point not in ("base-origin", "link-b-com"):
        raise ValueError(
            f"reference point {reference_point!r}; expected 'base-origin' or 'link-b-com'"
        )
    q = robot.standing_configuration()
    dyn = robot.dynamics(q, np.zeros(robot.nv))
    R = dyn.rotation
    n = robot.nv
    # Pinocchio v = [v_lin (local), ω (local), q̇] → paper ẋ = [ω_w, v_w, q̇] = T v.
    T = np.zeros((n, n))
    T[0:3, 3:6] = R
    T[3:6, 0:3] = R
    T[6:, 6:] = np.eye(n - 6)
    M = T @ dyn.M @ T.T  # T is orthogonal: M_x = T⁻ᵀ M T⁻¹ = T M Tᵀ
    if reference_point == "link-b-com":
        base = robot.model.inertias[1]  # the body attached to the free flyer: link b (lumped)
        r = R @ np.asarray(base.lever)
        S_inv = np.eye(n)
        S_inv[3:6, 0:3] = np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])
        M = S_inv.T @ M @ S_inv
    d = np.diag(M).copy()
    N = M / np.sqrt(np.outer(d, d))
    off = np.abs(N - np.diag(np.diag(N)))
    i, j = np.unravel_index(int(np.argmax(off)), off.shape)
    names = list(state_names(robot.torso_joints))
    return ModelCoupling(
        reference_point,
        d,
        (names[min(i, j)], names[max(i, j)]),
        float(off[i, j]),
        float(np.linalg.eigvalsh(0.5 * (N + N.T))[0]),
    )


def summarize_runs(
    runs: Mapping[str, Mapping[str, Any]],
) -> dict[str, dict[str, Any]]:
    """Per run key, the fields of :func:`run_extras` next to its headline metrics (for tables)."""
    out: dict[str, dict[str, Any]] = {}
    for key, m in runs.items():
        out[key] = {
            "status": m.get("status"),
            "rise_time_s": (m.get("standing") or {}).get("rise_time_s"),
            "peak_py_mm": (m.get("push") or {}).get("peak_py_mm"),
            **(m.get("extras") or {}),
        }
    return out
