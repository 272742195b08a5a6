"""Figures of runs (matplotlib): time responses, virtual and allocated forces, friction, status.

The paper's figures, for ``vffasa reproduce``:

* :func:`plot_time_responses` — Fig. 4: p_z & p_x, p_y, roll, pitch & yaw of several runs;
* :func:`plot_rmse_radar` — Fig. 5: RMSE of each state, one polygon per run;
* :func:`plot_virtual_forces` — Fig. 6: virtual moments, forces, torso virtual vs actual
  torques, vertical foot forces;
* :func:`plot_weight_tuning` — Fig. 7(a)–(d): vertical foot forces and torso torques at W = I and
  with raised weights.

:func:`plot_runs` writes the figures of ``vffasa plot`` (states against references, forces with
the friction limit, allocation status) and, for runs with a disturbance observer,
:func:`plot_disturbance` (its estimate d̂ against the disturbance the simulator knows). Each
``plot_*`` function has a ``build_*`` twin returning
the :class:`matplotlib.figure.Figure` itself. Figures are rendered off-screen (Agg) and written
atomically. Lengths are shown in mm, angles in degrees, forces in N, torques in N·m, time in s.
"""

from __future__ import annotations

import io
import math
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from vffasa.errors import LogError, VFFASAError
from vffasa.sim.log import Run, atomic_write
from vffasa.viz._deps import require

require("matplotlib")

from matplotlib.figure import Figure  # noqa: E402  (no pyplot: no display, no global state)

__all__ = [
    "PHASE_LABELS",
    "build_disturbance",
    "build_rmse_radar",
    "build_time_responses",
    "build_virtual_forces",
    "build_weight_tuning",
    "plot_disturbance",
    "plot_rmse_radar",
    "plot_runs",
    "plot_time_responses",
    "plot_virtual_forces",
    "plot_weight_tuning",
    "save_figure",
]

#: The paper's names of the scenario phases.
PHASE_LABELS = {
    "standing": "(i) Standing",
    "push": "(ii) Lateral impact",
    "tracking": "(iii) Tracking",
    "fault": "(iii) Weight tuning",
    "crawl": "Crawling",
}

_PHASE_COLORS = ("#4c72b0", "#dd8452", "#55a868", "#c44e52", "#8172b3")
_DPI = 150
_ANGLE_STATES = ("roll", "pitch", "yaw")
_POSITION_STATES = ("px", "py", "pz")
_SYMBOL = {
    "roll": "roll α",
    "pitch": "pitch β",
    "yaw": "yaw γ",
    "px": "$p_x$",
    "py": "$p_y$",
    "pz": "$p_z$",
}


def save_figure(fig: Figure, path: str | Path) -> Path:
    """Render ``fig`` to PNG (or the format of the suffix) and write it atomically."""
    path = Path(path)
    fmt = path.suffix.lstrip(".").lower() or "png"
    buf = io.BytesIO()
    fig.savefig(buf, format=fmt, dpi=_DPI, bbox_inches="tight")
    atomic_write(path, buf.getvalue())
    return path


# ----------------------------------------------------------------------------- helpers
def _new(rows: int, cols: int, width: float = 11.0, height: float = 2.6) -> tuple[Figure, Any]:
    fig = Figure(figsize=(width, height * rows), layout="constrained")
    axes = fig.subplots(rows, cols, sharex=True, squeeze=False)
    return fig, axes


def _phases(run: Run) -> dict[str, tuple[float, float]]:
    scen = run.metadata.get("scenario")
    phases = scen.get("phases", {}) if isinstance(scen, dict) else {}
    out = {}
    for name, span in phases.items():
        if isinstance(span, (list, tuple)) and len(span) == 2:
            out[str(name)] = (float(span[0]), float(span[1]))
    return out


def _shade(ax: Any, phases: Mapping[str, tuple[float, float]], label: bool = False) -> None:
    for k, (name, (t0, t1)) in enumerate(phases.items()):
        ax.axvspan(t0, t1, color=_PHASE_COLORS[k % len(_PHASE_COLORS)], alpha=0.08, lw=0)
        if label:
            ax.text(
                0.5 * (t0 + t1),
                0.97,
                PHASE_LABELS.get(name, name),
                transform=ax.get_xaxis_transform(),
                ha="center",
                va="top",
                fontsize=8,
                color="0.3",
            )


def _state_index(run: Run, name: str) -> int:
    names = run.state_names or ["roll", "pitch", "yaw", "px", "py", "pz"]
    if name not in names:
        raise LogError(f"run has no state {name!r}; it has {names}")
    return names.index(name)


def _state_scale(name: str) -> tuple[float, str]:
    """Factor from SI to report units, and the unit."""
    if name in _POSITION_STATES:
        return 1e3, "mm"
    return math.degrees(1.0), "deg"


def _label(name: str) -> str:
    return _SYMBOL.get(name, f"$q_{{{name[2:]}}}$" if name.startswith("q_") else name)


def _check_runs(runs: Mapping[str, Run] | Sequence[Run]) -> None:
    if len(runs) == 0:
        raise VFFASAError("no runs to plot")


def _finish(ax: Any, ylabel: str, legend: bool = True) -> None:
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    if legend and ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8, loc="best", framealpha=0.8)


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "-", text).strip("-") or "run"


def _run_label(run: Run, i: int) -> str:
    ctrl = run.metadata.get("controller")
    name = ctrl.get("name") if isinstance(ctrl, dict) else None
    return str(name) if name else f"run {i + 1}"


def _status_names(run: Run) -> list[str]:
    codes = run.metadata.get("status_codes")
    return [str(c) for c in codes] if isinstance(codes, list) else []


# ----------------------------------------------------------------------------- Fig. 4
_FIG4 = (
    ("(a) vertical and forward displacement", ("pz", "px")),
    ("(b) lateral displacement", ("py",)),
    ("(c) roll angle", ("roll",)),
    ("(d) pitch and yaw angles", ("pitch", "yaw")),
)


def build_time_responses(runs: Mapping[str, Run]) -> Figure:
    """Fig. 4: p_z & p_x, p_y, roll, pitch & yaw of labelled runs, phases shaded."""
    _check_runs(runs)
    fig, axes = _new(4, 1, width=9.0, height=2.3)
    first = next(iter(runs.values()))
    styles = ("-", "--")
    for row, (title, states) in enumerate(_FIG4):
        ax = axes[row, 0]
        _shade(ax, _phases(first), label=row == 0)
        scale, unit = _state_scale(states[0])
        for s_i, state in enumerate(states):
            k = _state_index(first, state)
            for c_i, (label, run) in enumerate(runs.items()):
                ax.plot(
                    run.t,
                    run["x"][:, _state_index(run, state)] * scale,
                    styles[s_i % 2],
                    color=f"C{c_i}",
                    lw=1.2,
                    label=f"{label} {_label(state)}" if len(states) > 1 else label,
                )
            ax.plot(
                first.t,
                first["x_ref"][:, k] * scale,
                ":",
                color="k",
                lw=1.0,
                label=f"reference {_label(state)}" if len(states) > 1 else "reference",
            )
        ax.set_title(title, loc="left", fontsize=10)
        _finish(ax, f"{' & '.join(_label(s) for s in states)} [{unit}]")
    axes[-1, 0].set_xlabel("time [s]")
    return fig


def plot_time_responses(runs: Mapping[str, Run], path: str | Path) -> Path:
    """Write Fig. 4 (see :func:`build_time_responses`) to ``path``; returns the path."""
    return save_figure(build_time_responses(runs), path)


# ----------------------------------------------------------------------------- Fig. 5
def _axis_label(key: str) -> str:
    for suffix, unit in (("_mm", "mm"), ("_deg", "deg")):
        if key.endswith(suffix):
            return f"{_label(key[: -len(suffix)])} [{unit}]"
    return _label(key)


def build_rmse_radar(rmse: Mapping[str, Mapping[str, float]], title: str = "") -> Figure:
    """Fig. 5: one polygon per label over the states (keys such as ``roll_deg``, ``px_mm``)."""
    if not rmse:
        raise VFFASAError("no RMSE values to plot")
    keys = list(next(iter(rmse.values())).keys())
    if not keys:
        raise VFFASAError("RMSE mapping has no states")
    angles = np.linspace(0.0, 2 * np.pi, len(keys), endpoint=False)
    closed = np.concatenate([angles, angles[:1]])
    fig = Figure(figsize=(6.0, 6.0), layout="constrained")
    ax = fig.add_subplot(projection="polar")
    for i, (label, values) in enumerate(rmse.items()):
        v = np.array([float(values.get(k, np.nan)) for k in keys])
        v = np.concatenate([v, v[:1]])
        ax.plot(closed, v, "-o", color=f"C{i}", lw=1.5, ms=3, label=label)
        ax.fill(closed, np.nan_to_num(v), color=f"C{i}", alpha=0.08)
    ax.set_xticks(angles)
    ax.set_xticklabels([_axis_label(k) for k in keys], fontsize=9)
    ax.set_title(title or "RMSE of state tracking", fontsize=11)
    ax.legend(loc="upper right", bbox_to_anchor=(1.15, 1.1), fontsize=8)
    return fig


def plot_rmse_radar(
    rmse: Mapping[str, Mapping[str, float]], path: str | Path, title: str = ""
) -> Path:
    """Write Fig. 5 (see :func:`build_rmse_radar`) to ``path``; returns the path."""
    return save_figure(build_rmse_radar(rmse, title), path)


# ----------------------------------------------------------------------------- Fig. 6
_AXES3 = ("x", "y", "z")


def _plot_xyz(ax: Any, t: np.ndarray, u: np.ndarray, start: int, symbol: str) -> None:
    """Plot columns ``start .. start+2`` of ``u`` as the x, y, z components of ``symbol``."""
    for i, a in enumerate(_AXES3):
        ax.plot(t, u[:, start + i], color=f"C{i}", lw=1.1, label=f"${symbol}_{a}$")


def _plot_torso(
    ax: Any, t: np.ndarray, u: np.ndarray, tau: np.ndarray | None, names: list[str]
) -> None:
    """Virtual torso torques (dashed) beside the applied ones (solid)."""
    for i, name in enumerate(names):
        ax.plot(t, u[:, 6 + i], "--", color=f"C{i}", lw=1.1, label=f"virtual τ̂ {name}")
        if tau is not None:
            ax.plot(t, tau[:, i], "-", color=f"C{i}", lw=1.1, label=f"actual τ {name}")


def build_virtual_forces(run: Run) -> Figure:
    """Fig. 6: base virtual moments, base virtual forces, torso torques, vertical foot forces."""
    u = np.asarray(run["u_hat_paper"], dtype=float)
    t = run.t
    phases = _phases(run)
    fig, axes = _new(4, 1, width=9.0, height=2.3)
    ax = axes[0, 0]
    _shade(ax, phases, label=True)
    _plot_xyz(ax, t, u, 0, "\\hat n")
    ax.set_title("(a) base virtual moments", loc="left", fontsize=10)
    _finish(ax, "moment [N·m]")
    ax = axes[1, 0]
    _shade(ax, phases)
    _plot_xyz(ax, t, u, 3, "\\hat f")
    ax.set_title("(b) base virtual forces", loc="left", fontsize=10)
    _finish(ax, "force [N]")
    ax = axes[2, 0]
    _shade(ax, phases)
    torso = [str(n) for n in run.state_names[6:]] or [f"τ{i}" for i in range(u.shape[1] - 6)]
    tau = np.asarray(run["torques"], dtype=float) if "torques" in run.arrays else None
    _plot_torso(ax, t, u, tau, torso)
    ax.set_title("(c) torso virtual and actual joint torques", loc="left", fontsize=10)
    _finish(ax, "torque [N·m]")
    ax = axes[3, 0]
    _shade(ax, phases)
    f = np.asarray(run["forces"], dtype=float)
    for j, name in enumerate(run.foot_names or [str(j) for j in range(f.shape[1])]):
        ax.plot(t, f[:, j, 2], color=f"C{j}", lw=1.1, label=f"$f^z_{{{name}}}$")
    ax.set_title("(d) vertical foot contact forces", loc="left", fontsize=10)
    _finish(ax, "force [N]")
    axes[-1, 0].set_xlabel("time [s]")
    return fig


def plot_virtual_forces(run: Run, path: str | Path) -> Path:
    """Write Fig. 6 (see :func:`build_virtual_forces`) to ``path``; returns the path."""
    return save_figure(build_virtual_forces(run), path)


# ----------------------------------------------------------------------------- Fig. 7
def build_weight_tuning(nominal: Run, leg: Run, torso: Run) -> Figure:
    """Fig. 7(a)–(d): vertical foot forces and torso torques, at W = I and with raised weights.

    Args:
        nominal: The run at W = I.
        leg: The run with the right-front foot's weights raised.
        torso: The run with the torso weights raised.
    """
    fig, axes = _new(4, 1, width=9.0, height=2.3)
    panels = (
        ("(a) vertical foot forces, $W_n = I$", nominal, "forces"),
        ("(b) vertical foot forces, right-front weights raised", leg, "forces"),
        ("(c) torso torques, $W_n = I$", nominal, "torques"),
        ("(d) torso torques, torso weights raised", torso, "torques"),
    )
    for row, (title, run, kind) in enumerate(panels):
        ax = axes[row, 0]
        _shade(ax, _phases(run), label=row == 0)
        if kind == "forces":
            f = np.asarray(run["forces"], dtype=float)
            for j, name in enumerate(run.foot_names or [str(j) for j in range(f.shape[1])]):
                ax.plot(run.t, f[:, j, 2], color=f"C{j}", lw=1.1, label=f"$f^z_{{{name}}}$")
            _finish(ax, "force [N]")
        else:
            tau = np.asarray(run["torques"], dtype=float)
            names = run.state_names[6:] or [str(i) for i in range(tau.shape[1])]
            for i, name in enumerate(names):
                ax.plot(run.t, tau[:, i], color=f"C{i}", lw=1.1, label=f"τ {name}")
            _finish(ax, "torque [N·m]")
        ax.set_title(title, loc="left", fontsize=10)
    axes[-1, 0].set_xlabel("time [s]")
    return fig


def plot_weight_tuning(nominal: Run, leg: Run, torso: Run, path: str | Path) -> Path:
    """Write Fig. 7(a)–(d) (see :func:`build_weight_tuning`) to ``path``; returns the path."""
    return save_figure(build_weight_tuning(nominal, leg, torso), path)


# ----------------------------------------------------------------------------- vffasa plot
def build_states(runs: Mapping[str, Run]) -> Figure:
    """Every state of the runs against its reference (one panel per state)."""
    _check_runs(runs)
    first = next(iter(runs.values()))
    names = first.state_names or [f"x{i}" for i in range(first["x"].shape[1])]
    cols = 2
    rows = math.ceil(len(names) / cols)
    fig, axes = _new(rows, cols, width=12.0, height=2.2)
    for k, name in enumerate(names):
        ax = axes[k // cols, k % cols]
        _shade(ax, _phases(first), label=k < cols)
        scale, unit = _state_scale(name)
        for c_i, (label, run) in enumerate(runs.items()):
            ax.plot(
                run.t,
                run["x"][:, _state_index(run, name)] * scale,
                color=f"C{c_i}",
                lw=1.1,
                label=label,
            )
        ax.plot(first.t, first["x_ref"][:, k] * scale, ":", color="k", lw=1.0, label="reference")
        ax.set_title(_label(name), loc="left", fontsize=10)
        _finish(ax, f"{_label(name)} [{unit}]", legend=k == 0)
    for k in range(len(names), rows * cols):
        axes[k // cols, k % cols].set_visible(False)
    for c in range(cols):
        axes[-1, c].set_xlabel("time [s]")
    return fig


def build_forces(run: Run) -> Figure:
    """Virtual force û next to the allocated forces and torques, and the friction use."""
    u = np.asarray(run["u_hat_paper"], dtype=float)
    t = run.t
    phases = _phases(run)
    mu = float(run.metadata.get("mu", 0.5))  # type: ignore[arg-type]
    feet = run.foot_names
    f = np.asarray(run["forces"], dtype=float)
    fc = np.asarray(run["forces_cmd"], dtype=float) if "forces_cmd" in run.arrays else f
    fig, axes = _new(3, 2, width=12.0, height=2.5)
    ax = axes[0, 0]
    _shade(ax, phases, label=True)
    _plot_xyz(ax, t, u, 0, "\\hat n")
    ax.set_title("virtual moment û (world)", loc="left", fontsize=10)
    _finish(ax, "moment [N·m]")
    ax = axes[0, 1]
    _shade(ax, phases, label=True)
    for i, a in enumerate(_AXES3):
        ax.plot(t, u[:, 3 + i], color=f"C{i}", lw=1.1, label=f"$\\hat f_{a}$")
        ax.plot(t, f[:, :, i].sum(axis=1), ":", color=f"C{i}", lw=1.0, label=f"Σ$f_{a}$ applied")
    ax.set_title("virtual force û vs sum of applied foot forces", loc="left", fontsize=10)
    _finish(ax, "force [N]")
    ax = axes[1, 0]
    _shade(ax, phases)
    for j, name in enumerate(feet):
        ax.plot(t, f[:, j, 2], color=f"C{j}", lw=1.1, label=f"{name} applied")
        ax.plot(t, fc[:, j, 2], "--", color=f"C{j}", lw=0.8, alpha=0.7, label=f"{name} commanded")
    ax.set_title("vertical foot forces", loc="left", fontsize=10)
    _finish(ax, "$f_z$ [N]")
    ax = axes[1, 1]
    _shade(ax, phases)
    _plot_torso(ax, t, u, np.asarray(run["torques"], dtype=float), run.state_names[6:])
    ax.set_title("torso torques", loc="left", fontsize=10)
    _finish(ax, "torque [N·m]")
    ax = axes[2, 0]
    _shade(ax, phases)
    for j, name in enumerate(feet):
        ft = np.linalg.norm(f[:, j, :2], axis=1)
        ax.plot(t, ft, color=f"C{j}", lw=1.1, label=f"{name} |$f_t$|")
        ax.plot(
            t, mu * np.maximum(f[:, j, 2], 0.0), ":", color=f"C{j}", lw=1.0, label=f"{name} μ$f_n$"
        )
    ax.set_title(f"tangential force and friction limit (μ = {mu:g})", loc="left", fontsize=10)
    _finish(ax, "force [N]")
    ax = axes[2, 1]
    _shade(ax, phases)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.linalg.norm(f[:, :, :2], axis=2) / (mu * f[:, :, 2])
    ratio = np.where(f[:, :, 2] > 1e-9, ratio, np.nan)
    for j, name in enumerate(feet):
        ax.plot(t, ratio[:, j], color=f"C{j}", lw=1.1, label=name)
    ax.axhline(1.0, color="r", lw=1.0, ls="--", label="cone edge")
    ax.set_title("friction use |$f_t$| / (μ $f_n$)", loc="left", fontsize=10)
    _finish(ax, "ratio [-]")
    for c in range(2):
        axes[-1, c].set_xlabel("time [s]")
    return fig


_DISTURBANCE_NAMES = ("$n_x$", "$n_y$", "$n_z$", "$F_x$", "$F_y$", "$F_z$")


def build_disturbance(run: Run) -> Figure:
    """The observer's estimate d̂ against the disturbance the simulator knows, per coordinate.

    The known d is the push mapped to generalized coordinates (Σ J_pushᵀ f_push), plus the
    inertia a diagonal controller model drops ((D − M_w) ẍ from the full M and the plant's true
    acceleration), plus what the plant applied beyond the delivered B̂ u (clipping, limits,
    actuation noise); all world-aligned in paper order (:mod:`vffasa.sim.disturbance`).

    Raises:
        LogError: The run has no observer estimate (``d_hat``).
    """
    if "d_hat" not in run.arrays:
        raise LogError("run has no disturbance estimate d_hat (simulate with an observer)")
    t = run.t
    d_hat = np.asarray(run["d_hat"], dtype=float)
    parts = [k for k in ("d_push", "d_model", "d_actuation") if k in run.arrays]
    known = sum((np.asarray(run[k], dtype=float) for k in parts), np.zeros_like(d_hat))
    names = list(_DISTURBANCE_NAMES) + [f"τ {n}" for n in run.state_names[6:]]
    m = d_hat.shape[1]
    rows = (m + 1) // 2
    fig, axes = _new(rows, 2, width=12.0, height=2.2)
    phases = _phases(run)
    for i in range(m):
        ax = axes[i // 2, i % 2]
        _shade(ax, phases, label=i < 2)
        if parts:
            ax.plot(t, known[:, i], color="0.6", lw=0.6, label="known d (sum)")
        if "d_push" in run.arrays:
            ax.plot(t, run["d_push"][:, i], "--", color="C3", lw=1.0, label="push $J^T f$")
        if "d_model" in run.arrays and np.any(run["d_model"][:, i]):
            ax.plot(t, run["d_model"][:, i], ":", color="C2", lw=0.8, label="(D − M) $\\ddot x$")
        ax.plot(t, d_hat[:, i], color="C0", lw=1.2, label="estimate $\\hat d$")
        unit = "N·m" if i < 3 or i >= 6 else "N"
        ax.set_title(names[i] if i < len(names) else f"d[{i}]", loc="left", fontsize=10)
        _finish(ax, f"[{unit}]", legend=i == 0)
    for c in range(2):
        axes[-1, c].set_xlabel("time [s]")
    if m % 2:
        axes[-1, 1].set_visible(False)
    return fig


def plot_disturbance(run: Run, path: str | Path) -> Path:
    """Write :func:`build_disturbance` of ``run`` to ``path``."""
    return save_figure(build_disturbance(run), path)


def build_status(runs: Mapping[str, Run]) -> Figure:
    """Allocation status of each run over time (control ticks only), with slips."""
    _check_runs(runs)
    n = len(runs)
    fig, axes = _new(n, 1, width=10.0, height=1.8)
    for i, (label, run) in enumerate(runs.items()):
        ax = axes[i, 0]
        _shade(ax, _phases(run), label=i == 0)
        names = _status_names(run)
        code = np.asarray(run["status"], dtype=float)
        tick = code >= 0
        ax.plot(run.t[tick], code[tick], ".", ms=2, color="C0", label="allocation status")
        if "slip" in run.arrays:
            slip = np.asarray(run["slip"], dtype=bool).any(axis=1)
            if slip.any():
                ax.plot(
                    run.t[slip],
                    np.full(slip.sum(), -0.6),
                    "|",
                    color="C3",
                    ms=6,
                    label="a foot slips",
                )
        ax.set_yticks(range(len(names)))
        ax.set_yticklabels(names, fontsize=8)
        ax.set_ylim(-1.0, max(len(names) - 0.5, 0.5))
        ax.set_title(f"{label}: end status {run.status}", loc="left", fontsize=10)
        _finish(ax, "status")
    axes[-1, 0].set_xlabel("time [s]")
    return fig


def plot_runs(
    runs: Sequence[Run], out_dir: str | Path, labels: Sequence[str] | None = None
) -> list[Path]:
    """The figures of ``vffasa plot``: states (runs overlaid), forces (one per run), status.

    Args:
        runs: The runs.
        out_dir: Directory to write ``states.png``, ``forces_<label>.png`` and ``status.png`` to.
        labels: One label per run (default: each run's controller name).

    Returns:
        The paths written.

    Raises:
        VFFASAError: No runs, or a label count that does not match.
    """
    _check_runs(runs)
    if labels is not None and len(labels) != len(runs):
        raise VFFASAError(f"{len(labels)} labels for {len(runs)} runs; expected one per run")
    names = list(labels) if labels is not None else [_run_label(r, i) for i, r in enumerate(runs)]
    seen: dict[str, int] = {}
    for i, n in enumerate(names):  # make labels unique
        if n in seen:
            seen[n] += 1
            names[i] = f"{n} ({seen[n]})"
        else:
            seen[n] = 1
    by_label = dict(zip(names, runs, strict=True))
    out = Path(out_dir)
    paths = [save_figure(build_states(by_label), out / "states.png")]
    for label, run in by_label.items():
        paths.append(save_figure(build_forces(run), out / f"forces_{_slug(label)}.png"))
        if "d_hat" in run.arrays:
            path = out / f"disturbance_{_slug(label)}.png"
            paths.append(save_figure(build_disturbance(run), path))
    paths.append(save_figure(build_status(by_label), out / "status.png"))
    return paths
