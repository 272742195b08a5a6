"""Performance metrics of section V, on the true state of a run.

The primitives work on plain arrays (time [s], signal, reference) so they can be checked on
synthetic signals; :func:`run_metrics` applies them to a :class:`vffasa.sim.log.Run` with the
paper's definitions:

* **Standing** (window "standing"): rise time of p_z to within 1 mm of the standing height and
  staying until the window ends (``None`` when it never gets there, e.g. MF-PD's sag — then also
  the settling time to within 1 mm of its own final height, as the paper's "0.832 s, 167 mm");
  final height (mean of the window's last 0.1 s).
* **Push** (window "push", the push from its start to 0.5 s after its end): peak |p_y − p_y,d|;
  recovery time to within 2 mm after the push ends; peak roll deviation ("roll overshoot") and the
  time back within 0.5°.
* **Tracking** (window "tracking"): RMSE of each of the states, in degrees and millimetres.
* **Fault** (window "fault"), under two definitions, side by side:

  - *ours (steady state)*: mean right-front f_z over the window's last 0.5 s (3.5–4 s) and the
    peak |τ_f1| over the window (2–4 s), in the W = I and in the weighted run alike;
  - *the paper's reading (peak)*: section V.C's "175 N → 2.45 N" is read off Fig. 7(a)–(b),
    whose W = I panel spans all three phases (standing, push, tracking). No four-foot load share
    of the 202-N robot standing still gives one foot 175 N, so the W = I number is taken as the
    peak over the whole run (``*_peak_run``, with the time it occurs), and the weighted number as
    the peak once the weights have reached 100 (``*_peak_weighted_window``: from the end of the
    scenario's last weight ramp or base shift to the window's end, 2.5–4 s). The same for |τ_f1|
    ("peak torso joint torque 12.1 → 4.6 N·m"). The peak of each phase (``rf_fz_peak_by_phase_n``)
    shows where the whole-run peak comes from.

  The reductions against the W = I run are :func:`fault_reduction`.
* **Crawl** (scenarios with a gait, :func:`crawl_metrics`): distance walked vs commanded, base
  tracking RMSE, minimum stability margin, largest foot-force step at stance changes, slips,
  falls, and the share of control ticks whose allocation was not SOLVED (infeasible demands).
* **Nyquist oscillation** (:mod:`vffasa.nyquist_oscillation`): the largest share of a channel of
  û's power above 0.4 × the control rate, its channel and alternating amplitude, and whether it
  exceeds one half (a command flipping sign every tick: a limit cycle, or a lightly damped
  alternating mode excited by noise).
* **Step time**: statistics of the control step's wall time after 10 warm-up steps.
"""

from __future__ import annotations

import math

import numpy as np

from vffasa.geometry import support_margin
from vffasa.nyquist_oscillation import nyquist_oscillation
from vffasa.sim.gait import FORCE_STEP_BOUND
from vffasa.state import state_error, wrap_angle

__all__ = [
    "crawl_metrics",
    "fault_reduction",
    "peak_deviation",
    "recovery_time",
    "rise_time",
    "rmse",
    "run_metrics",
    "settling_time",
    "step_time_stats",
]


def recovery_time(
    t: np.ndarray, error: np.ndarray, tol: float, start: float, end: float | None = None
) -> float | None:
    """Time after ``start`` until |error| ≤ tol and stays so until ``end``.

    Args:
        t: Sample times [s] (increasing).
        error: Signal minus its target.
        tol: Tolerance band (same unit as ``error``).
        start: Time the clock starts [s].
        end: End of the window (default: the last sample).

    Returns:
        The time [s] from ``start`` to entering the band for good, 0 if inside throughout, or
        ``None`` if the signal is outside the band at the window's end.
    """
    end = float(t[-1]) + 1e-12 if end is None else end
    sel = (t >= start - 1e-12) & (t < end - 1e-12)
    if not np.any(sel):
        return None
    ts, es = t[sel], np.abs(error[sel])
    outside = np.nonzero(es > tol)[0]
    if outside.size == 0:
        return 0.0
    last = outside[-1]
    if last == ts.size - 1:
        return None
    return float(ts[last + 1] - start)


def rise_time(
    t: np.ndarray, y: np.ndarray, target: float, tol: float = 0.001, end: float | None = None
) -> float | None:
    """Time from t[0] to within ``tol`` of ``target`` for good (see :func:`recovery_time`)."""
    return recovery_time(t, y - target, tol, float(t[0]), end)


def settling_time(
    t: np.ndarray, y: np.ndarray, tol: float, end: float | None = None, tail: float = 0.1
) -> tuple[float | None, float]:
    """Time to within ``tol`` of the signal's own final value, and that value.

    The final value is the mean over the last ``tail`` seconds before ``end``.
    """
    end = float(t[-1]) + 1e-12 if end is None else end
    tail_sel = (t >= end - tail - 1e-12) & (t < end - 1e-12)
    final = float(np.mean(y[tail_sel])) if np.any(tail_sel) else float(y[-1])
    return recovery_time(t, y - final, tol, float(t[0]), end), final


def peak_deviation(
    t: np.ndarray, error: np.ndarray, start: float, end: float
) -> tuple[float, float]:
    """Largest |error| on [start, end) and when it happens [s]."""
    sel = (t >= start - 1e-12) & (t < end - 1e-12)
    if not np.any(sel):
        return math.nan, math.nan
    e = np.abs(error[sel])
    i = int(np.argmax(e))
    return float(e[i]), float(t[sel][i])


def rmse(error: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
    """Root mean square of each column of ``error`` over the masked rows."""
    e = error if mask is None else error[mask]
    if e.shape[0] == 0:
        return np.full(e.shape[1:], np.nan)
    return np.sqrt(np.mean(e**2, axis=0))


def step_time_stats(step_time: np.ndarray, warmup: int = 10) -> dict[str, float]:
    """Statistics of the control step's wall time [µs], after ``warmup`` control steps.

    Returns:
        mean, std, median, p99, max [µs], and the share of steps within 4 ms and 1 ms [%].
    """
    s = step_time[np.isfinite(step_time)][warmup:] * 1e6
    if s.size == 0:
        return {}
    return {
        "mean_us": float(np.mean(s)),
        "std_us": float(np.std(s, ddof=1)) if s.size > 1 else 0.0,
        "median_us": float(np.median(s)),
        "p99_us": float(np.percentile(s, 99)),
        "max_us": float(np.max(s)),
        "within_4ms_pct": float(100.0 * np.mean(s <= 4000.0)),
        "within_1ms_pct": float(100.0 * np.mean(s <= 1000.0)),
        "count": int(s.size),
    }


def _phase(run, name: str) -> tuple[float, float] | None:
    phases = run.metadata.get("scenario", {}).get("phases", {})
    window = phases.get(name)
    return None if window is None else (float(window[0]), float(window[1]))


def _weighted_window_start(run, default: float) -> float:
    """End of the scenario's last weight ramp or base shift [s] (``default`` when it has none)."""
    ends = [
        float(c["start"]) + float(c.get("ramp", 0.0))
        for c in run.metadata.get("scenario", {}).get("components", [])
        if c.get("type") in ("WeightRamp", "BaseShift")
    ]
    return max([default, *ends])


def _state_index(run, name: str) -> int:
    return list(run.metadata["state_names"]).index(name)


def run_metrics(run) -> dict[str, object]:
    """The paper's metrics of a run, grouped by phase (see the module docstring).

    Lengths in mm, angles in degrees, times in s. Phases the scenario lacks are omitted.
    """
    t, x, xr = run["t"], run["x"], run["x_ref"]
    out: dict[str, object] = {"status": run.status}
    if run.metadata.get("message"):
        out["message"] = run.metadata["message"]
    h = float(run.metadata.get("standing_height", 0.2))
    ipz, ipy, iroll = (_state_index(run, s) for s in ("pz", "py", "roll"))

    standing = _phase(run, "standing")
    if standing is not None and t.size and t[-1] >= standing[1] - 0.01:
        sel = run.window(*standing)
        rt = rise_time(t[sel], x[sel, ipz], h, 0.001, standing[1])
        st, final = settling_time(t[sel], x[sel, ipz], 0.001, standing[1])
        out["standing"] = {
            "rise_time_s": rt,
            "final_pz_mm": final * 1e3,
            "settling_time_s": st,
        }

    push = _phase(run, "push")
    pushes = [
        c for c in run.metadata.get("scenario", {}).get("components", []) if c["type"] == "Push"
    ]
    if push is not None and pushes and t.size and t[-1] >= push[1] - 0.01:
        p_end = float(pushes[0]["end"])
        ey = x[:, ipy] - xr[:, ipy]
        er = np.degrees(wrap_angle(x[:, iroll] - xr[:, iroll]))
        peak, _ = peak_deviation(t, ey, push[0], push[1])
        roll_peak, _ = peak_deviation(t, er, push[0], push[1])
        applied = run.metadata.get("scenario", {}).get("push_forces_applied")
        out["push"] = {
            "force_N": [float(f) for f in applied[0]] if applied else None,
            "peak_py_mm": peak * 1e3,
            "recovery_s": recovery_time(t, ey, 0.002, p_end, push[1]),
            "roll_overshoot_deg": roll_peak,
            "roll_recovery_s": recovery_time(t, er, 0.5, p_end, push[1]),
        }

    tracking = _phase(run, "tracking")
    if tracking is not None and t.size and t[-1] >= tracking[1] - 0.01:
        sel = run.window(*tracking)
        err = _report_units(state_error(x, xr))
        values = rmse(err, sel)
        names = run.state_names
        out["tracking"] = {
            "rmse": {_rmse_key(n, i): float(values[i]) for i, n in enumerate(names)},
        }

    fault = _phase(run, "fault")
    if fault is not None and t.size and t[-1] >= fault[1] - 0.01:
        feet = run.foot_names
        sel_tail = run.window(fault[1] - 0.5, fault[1])
        sel = run.window(*fault)
        w0 = _weighted_window_start(run, fault[0])
        sel_weighted = run.window(w0, fault[1])
        entry: dict[str, object] = {"weighted_window_s": [w0, fault[1]]}
        if "rf" in feet:
            fz = run["forces"][:, feet.index("rf"), 2]
            entry["rf_fz_mean_n"] = float(np.mean(fz[sel_tail]))
            i = int(np.argmax(fz))
            entry["rf_fz_peak_run_n"] = float(fz[i])
            entry["rf_fz_peak_run_t_s"] = float(t[i])
            entry["rf_fz_peak_weighted_window_n"] = float(np.max(fz[sel_weighted]))
            entry["rf_fz_peak_by_phase_n"] = {
                name: float(np.max(fz[run.window(*window)]))
                for name, window in run.metadata.get("scenario", {}).get("phases", {}).items()
                if np.any(run.window(*window))
            }
        if run["torques"].shape[1]:
            tau = np.abs(run["torques"][:, 0])
            entry["tau_f1_peak_nm"] = float(np.max(tau[sel]))
            i = int(np.argmax(tau))
            entry["tau_f1_peak_run_nm"] = float(tau[i])
            entry["tau_f1_peak_run_t_s"] = float(t[i])
            entry["tau_f1_peak_weighted_window_nm"] = float(np.max(tau[sel_weighted]))
        out["fault"] = entry

    if "gait" in run.metadata.get("scenario", {}):
        out["crawl"] = crawl_metrics(run)
    if "u_hat_paper" in run.arrays:
        out["nyquist_oscillation"] = nyquist_oscillation(run["u_hat_paper"], run.state_names)
    out["step_time"] = step_time_stats(run["step_time"])
    return out


def crawl_metrics(run) -> dict[str, object]:
    """Walking metrics of a crawl run (section V.C), over the gait phase (lift-off onward).

    * ``distance_mm`` / ``distance_commanded_mm``: base x at the end minus at the gait's start,
      of the true state and of the plan (N cycles × stride); ``distance_ratio`` their ratio.
    * ``rmse_position_mm``: RMSE of the base position error |p − p_d| over the gait phase;
      ``rmse_attitude_deg``: of the roll, pitch and yaw errors (norm).
    * ``min_margin_mm``: smallest distance of the true CoM's ground projection to the edge of the
      support polygon of the stance feet (negative: outside), while a foot swings.
    * ``max_transition_jump_n``: largest |Δf| [N] of a foot between the samples before and at its
      stance change (the load that disappears at lift-off or appears at touchdown);
      ``max_transition_jump_all_n``: the largest |Δf| of any foot at those samples (includes
      the noise of the other feet); ``transition_bound_n``: the stated bound, 5 % of m g.
    * ``slips``: slip events (a foot starting to slip), ``fell``: whether the run fell.
    * ``relaxed_pct``: control ticks whose allocation was RELAXED or FALLBACK [%], and
      ``infeasible``: more than 1 % of them — the demand could not be met inside the cones.
    """
    meta = run.metadata
    gait = meta["scenario"]["gait"]
    t = run["t"]
    out: dict[str, object] = {"status": run.status}
    if t.size == 0:
        return out
    t_start = float(gait["start"])
    sel = t >= t_start - 1e-12
    names = list(meta.get("state_names", []))
    ix = names.index("px")
    x, xr = run["x"], run["x_ref"]
    i0 = int(np.argmax(sel)) if np.any(sel) else 0
    commanded = float(gait["distance_commanded"]) * 1e3
    walked = float(x[-1, ix] - x[i0, ix]) * 1e3
    out["distance_commanded_mm"] = commanded
    out["distance_mm"] = walked
    out["distance_ratio"] = walked / max(commanded, 1e-9)
    if np.any(sel):
        e = x[sel, 3:6] - xr[sel, 3:6]
        out["rmse_position_mm"] = float(np.sqrt(np.mean(np.sum(e**2, axis=1)))) * 1e3
        ea = np.degrees(wrap_angle(x[sel, 0:3] - xr[sel, 0:3]))
        out["rmse_attitude_deg"] = float(np.sqrt(np.mean(np.sum(ea**2, axis=1))))
    stance, anchors = run["stance"], run["anchors"]
    margin = math.inf
    if "com" in run.arrays:
        com = run["com"]
        swing = np.nonzero(sel & ~np.all(stance, axis=1))[0]
        for k in swing[::5]:
            margin = min(margin, support_margin(com[k, :2], anchors[k][stance[k]]))
    out["min_margin_mm"] = margin * 1e3 if math.isfinite(margin) else None
    forces = run["forces"]
    change = np.nonzero(np.any(stance[1:] != stance[:-1], axis=1))[0] + 1
    jump, jump_all = 0.0, 0.0
    for k in change:
        d = np.linalg.norm(forces[k] - forces[k - 1], axis=1)
        feet = stance[k] != stance[k - 1]
        jump = max(jump, float(np.max(d[feet])))
        jump_all = max(jump_all, float(np.max(d)))
    out["max_transition_jump_n"] = jump
    out["max_transition_jump_all_n"] = jump_all
    out["transition_bound_n"] = FORCE_STEP_BOUND * float(meta.get("mass", 0.0)) * 9.81
    out["transitions"] = int(change.size)
    slip = run["slip"]
    out["slips"] = int(np.sum(slip[1:] & ~slip[:-1]) + np.sum(slip[0]))
    out["fell"] = run.status == "fell"
    codes = list(meta.get("status_codes", []))
    st = run["status"]
    ticks = st >= 0
    bad = np.zeros_like(ticks)
    for name in ("relaxed", "fallback"):
        if name in codes:
            bad |= st == codes.index(name)
    share = 100.0 * float(np.sum(bad & ticks)) / max(int(np.sum(ticks)), 1)
    out["relaxed_pct"] = share
    out["infeasible"] = share > 1.0
    terrain = gait.get("terrain", {})
    out["terrain"] = terrain.get("kind")
    out["mu"] = terrain.get("mu")
    out["friction_feasible"] = terrain.get("friction_feasible")
    return out


def _report_units(err: np.ndarray) -> np.ndarray:
    out = err.copy()
    out[:, 0:3] = np.degrees(out[:, 0:3])
    out[:, 3:6] *= 1e3
    out[:, 6:] = np.degrees(out[:, 6:])
    return out


def _rmse_key(name: str, index: int) -> str:
    return f"{name}_mm" if 3 <= index < 6 else f"{name}_deg"


def fault_reduction(weighted: dict[str, object], nominal: dict[str, object]) -> dict[str, object]:
    """Reductions achieved by raising weights (section V.C), from two runs' metrics.

    Returns:
        Ours (steady state): ``rf_fz_reduction_pct`` = 1 − mean f_z,rf (weighted) / mean f_z,rf
        (W = I), over the last 0.5 s, and ``tau_f1_peak_reduction_pct`` on the peak |τ_f1| over
        the fault window, in percent, with the values they compare. The paper's reading (peak,
        see the module docstring): ``rf_fz_peak_reduction_pct`` = 1 − peak f_z,rf (weighted
        run, after the ramp) / peak f_z,rf (W = I run, whole run), and
        ``tau_f1_run_peak_reduction_pct`` likewise for |τ_f1|, with the values they compare.
    """
    w = weighted.get("fault") or {}
    n = nominal.get("fault") or {}
    out: dict[str, object] = {}
    if not isinstance(w, dict) or not isinstance(n, dict):
        return out
    if "rf_fz_mean_n" in w and "rf_fz_mean_n" in n and n["rf_fz_mean_n"]:
        out["rf_fz_nominal_n"] = n["rf_fz_mean_n"]
        out["rf_fz_weighted_n"] = w["rf_fz_mean_n"]
        out["rf_fz_reduction_pct"] = 100.0 * (1.0 - w["rf_fz_mean_n"] / n["rf_fz_mean_n"])
    if "tau_f1_peak_nm" in w and "tau_f1_peak_nm" in n and n["tau_f1_peak_nm"]:
        out["tau_f1_peak_nominal_nm"] = n["tau_f1_peak_nm"]
        out["tau_f1_peak_weighted_nm"] = w["tau_f1_peak_nm"]
        out["tau_f1_peak_reduction_pct"] = 100.0 * (1.0 - w["tau_f1_peak_nm"] / n["tau_f1_peak_nm"])
    for nom, wtd, stem in (
        ("rf_fz_peak_run_n", "rf_fz_peak_weighted_window_n", "rf_fz_peak"),
        ("tau_f1_peak_run_nm", "tau_f1_peak_weighted_window_nm", "tau_f1_run_peak"),
    ):
        if nom in n and wtd in w and n[nom]:
            unit = "n" if stem.startswith("rf") else "nm"
            out[f"{stem}_nominal_{unit}"] = n[nom]
            out[f"{stem}_weighted_{unit}"] = w[wtd]
            out[f"{stem}_reduction_pct"] = 100.0 * (1.0 - w[wtd] / n[nom])
    if "rf_fz_peak_run_t_s" in n:
        out["rf_fz_peak_nominal_t_s"] = n["rf_fz_peak_run_t_s"]
    if "rf_fz_peak_by_phase_n" in n:
        out["rf_fz_peak_nominal_by_phase_n"] = n["rf_fz_peak_by_phase_n"]
    if "tau_f1_peak_run_t_s" in n:
        out["tau_f1_run_peak_nominal_t_s"] = n["tau_f1_peak_run_t_s"]
    return out
