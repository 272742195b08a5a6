"""The plant comparison of ``vffasa reproduce``: rigid plant vs MuJoCo on ``crocodile-full``.

The rest of ``reproduce`` runs the paper's three-link crocodile on the rigid plant (the
controller's own reduced model on point feet). This part runs the 21-DoF ``crocodile-full`` —
the same torso with its 2-kg legs, head and tail — on both plants, with the same controllers,
allocators, scenarios and seed, so the two plants are compared on one robot:

* the ``paper`` timeline (stand-up, a literal 100 N lateral push from 1.0 to 1.5 s, sine
  tracking 2–4 s) with VF-FASA (both allocators, both controller models: the paper's diagonal
  of M and the full M) and the three baselines (MF-PD, DC-PD, VF-MPC) with the QP;
* the fault runs of section V.C (``fault-nominal`` at W = I, ``fault-leg``, ``fault-torso``)
  with VF-FASA (paper's model) + QP;
* a crawl (VF-FASA + QP, flat ground, μ = 0.5), 2 cycles of the 2.4-s, 0.22-m gait by default.

Settings shared by both plants: low noise, one seed, μ = 0.5 with the QP's cone 10 % inside it
(:data:`vffasa.experiment.DEFAULT_CONE_MARGIN`: MuJoCo's soft contact creeps at the cone's edge),
and every non-crawl run starting at 0.8 × the standing height (MuJoCo cannot start a body with
legs with its torso in the ground; the rigid runs get the same start, ``RunSpec.start_fraction``,
so the rise is the same step on both). The crawl starts as each plant starts it (the rigid plant
from the plan's t = 0, MuJoCo where the planned stand-up reaches 0.8 × the height); its metrics
are taken over the gait phase, which both share.

The default set is sized to keep its share of ``reproduce`` small (about 30 s of CPU time of the
~265 s the whole ``reproduce`` takes on the 2-core Xeon here): low noise only, one seed, two crawl
cycles. ``quick`` runs one 2-s VF-FASA + QP ``paper`` run (stand-up and push) on
each plant and no crawl.

:func:`plant_specs` lists the runs, :func:`run_plant_job` runs one (in a worker process),
:func:`plant_metrics` gathers them into ``metrics["mujoco"]`` and :func:`render_plant_section`
writes the report's section.
"""

from __future__ import annotations

import math
import os
import time
import warnings
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from vffasa.experiment import RunSpec, execute
from vffasa.metrics import fault_reduction
from vffasa.paper import CONTROLLER_PARAMS

__all__ = [
    "CRAWL_CYCLES",
    "PLANTS",
    "PLANT_ROBOT",
    "PUSH_FORCE",
    "ROWS",
    "plant_metrics",
    "plant_specs",
    "render_plant_section",
    "run_plant_job",
]

#: The robot both plants run.
PLANT_ROBOT = "crocodile-full"
PLANTS = ("rigid", "mujoco")
#: The paper's push, literal newtons in {w} (not scaled to the robot).
PUSH_FORCE = (0.0, 100.0, 0.0)
#: Both plants start the non-crawl runs at this fraction of the standing height.
START_FRACTION = 0.8
#: Crawl cycles of the default set.
CRAWL_CYCLES = 2
#: Rows of the paper-timeline table: key → (label, controller, allocator, paper's model).
ROWS: dict[str, tuple[str, str, str, bool]] = {
    "vf-fasa/pinv": ("VF-FASA, pinv, paper's model", "vf-fasa", "pinv", True),
    "vf-fasa/qp": ("VF-FASA, QP, paper's model", "vf-fasa", "qp", True),
    "vf-fasa-full-m/pinv": ("VF-FASA, pinv, full M", "vf-fasa", "pinv", False),
    "vf-fasa-full-m/qp": ("VF-FASA, QP, full M", "vf-fasa", "qp", False),
    "mf-pd/qp": ("MF-PD, QP", "mf-pd", "qp", True),
    "dc-pd/qp": ("DC-PD, QP", "dc-pd", "qp", True),
    "vf-mpc/qp": ("VF-MPC, QP", "vf-mpc", "qp", True),
}
FAULT_SCENARIOS = ("fault-nominal", "fault-leg", "fault-torso")
QUICK_DURATION = 2.0


def _params(controller: str, paper_model: bool) -> dict[str, Any]:
    """The paper's parameters (its diagonal controller model), or the library defaults."""
    return dict(CONTROLLER_PARAMS.get(controller, {})) if paper_model else {}


def _spec(
    plant: str,
    controller: str,
    allocator: str,
    scenario: str,
    seed: int,
    paper_model: bool,
    label: str = "",
    duration: float | None = None,
    cycles: int = CRAWL_CYCLES,
) -> RunSpec:
    return RunSpec(
        controller,
        allocator,
        scenario,
        "low",
        seed,
        robot=PLANT_ROBOT,
        controller_params=_params(controller, paper_model),
        duration=duration,
        push_force=None if scenario == "crawl" else PUSH_FORCE,
        label=label,
        cycles=cycles,
        plant=plant,
        start_fraction=None if scenario == "crawl" else START_FRACTION,
    )


def plant_specs(
    quick: bool = False,
    seed: int = 0,
    duration: float | None = None,
    rows: Iterable[str] | None = None,
    faults: bool = True,
    crawl_cycles: int | None = CRAWL_CYCLES,
) -> list[RunSpec]:
    """The runs of the plant comparison, each on both plants (module docstring).

    Args:
        quick: One 2-s VF-FASA + QP ``paper`` run per plant, nothing else.
        seed: Noise seed of every run.
        duration: Override of every non-crawl run's duration [s] (short smoke runs).
        rows: Keys of :data:`ROWS` to run (default: all).
        faults: Run the three fault scenarios.
        crawl_cycles: Cycles of the crawl (None: no crawl).

    Raises:
        KeyError: A row not in :data:`ROWS`.
    """
    if quick:
        return [
            _spec(p, "vf-fasa", "qp", "paper", seed, True, duration=duration or QUICK_DURATION)
            for p in PLANTS
        ]
    specs: list[RunSpec] = []
    for plant in PLANTS:
        if crawl_cycles is not None:  # the longest run first, for the process pool
            specs.append(_spec(plant, "vf-fasa", "qp", "crawl", seed, False, cycles=crawl_cycles))
        for key in ROWS if rows is None else rows:
            _, controller, allocator, paper_model = ROWS[key]
            label = key.split("/")[0] if key.startswith("vf-fasa-full-m") else ""
            specs.append(
                _spec(plant, controller, allocator, "paper", seed, paper_model, label, duration)
            )
        if faults:
            for sc in FAULT_SCENARIOS:
                specs.append(_spec(plant, "vf-fasa", "qp", sc, seed, True, duration=duration))
    return specs


def _row_key(spec: RunSpec) -> str:
    """Key of a spec in :data:`ROWS` (paper runs), or the scenario's name."""
    if spec.scenario != "paper":
        return spec.scenario
    return f"{spec.label or spec.controller}/{spec.allocator}"


def _relaxed_pct(run: Any) -> float | None:
    """Control ticks whose allocation was RELAXED or FALLBACK [%]."""
    codes = list(run.metadata.get("status_codes", []))
    st = run["status"]
    ticks = st >= 0
    if not np.any(ticks):
        return None
    bad = np.zeros_like(ticks)
    for name in ("relaxed", "fallback"):
        if name in codes:
            bad |= st == codes.index(name)
    return 100.0 * float(np.sum(bad & ticks)) / float(np.sum(ticks))


def _weight_ratio(run: Any, t0: float, t1: float) -> float | None:
    """Mean summed vertical ground force over m g in [t0, t1) (1: the feet carry the weight)."""
    sel = run.window(t0, t1)
    if not np.any(sel):
        return None
    mg = float(run.metadata.get("mass", 0.0)) * 9.81
    if mg <= 0:
        return None
    return float(np.mean(np.sum(run["forces"][sel, :, 2], axis=1))) / mg


def run_plant_job(spec: RunSpec, log_path: str | None) -> tuple[RunSpec, dict[str, Any]]:
    """Run one spec of the comparison; its metrics plus what the plant table needs.

    Adds to :func:`vffasa.metrics.run_metrics`: ``relaxed_pct``, ``weight_ratio`` (the feet's
    summed measured f_z over m g in 0.8–1.0 s, before the push), ``max_slip_mm`` (MuJoCo's
    largest cumulative slip of a foot), ``leg_share_pct`` (MuJoCo: the leg layer's share of the
    control step), ``wall_s`` and ``cpu_s`` (this process's CPU time) of the run.
    """
    c0, t0 = time.process_time(), time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        run, metrics = execute(spec, log_path)
    metrics["wall_s"] = time.perf_counter() - t0
    metrics["cpu_s"] = time.process_time() - c0
    metrics["relaxed_pct"] = _relaxed_pct(run)
    if spec.scenario != "crawl":
        metrics["weight_ratio"] = _weight_ratio(run, 0.8, 1.0)
    a = run.arrays
    if "slip_distance" in a and a["slip_distance"].size:
        metrics["max_slip_mm"] = float(np.max(a["slip_distance"][-1])) * 1e3
    if "leg_time" in a and np.any(np.isfinite(a["leg_time"])):
        metrics["leg_share_pct"] = float(
            100.0 * np.nansum(a["leg_time"]) / np.nansum(a["step_time"])
        )
    metrics["plant"] = spec.plant
    metrics["log"] = None if log_path is None else os.path.basename(log_path)
    return spec, metrics


def plant_log_path(out: str | Path, spec: RunSpec) -> Path:
    """Where a comparison run's log goes: ``runs/plants/<plant>/<key>.npz``."""
    folder = Path(out) / "runs" / "plants" / spec.plant
    folder.mkdir(parents=True, exist_ok=True)
    return folder / (spec.key.replace("/", "_").replace("@", "_at_") + ".npz")


def plant_metrics(
    results: Sequence[tuple[RunSpec, Mapping[str, Any]]], quick: bool = False
) -> dict[str, Any]:
    """``metrics["mujoco"]``: every run by plant and row, the fault reductions and the crawl."""
    by: dict[str, dict[str, Any]] = {p: {} for p in PLANTS}
    for spec, m in results:
        by[spec.plant][_row_key(spec)] = dict(m)
    fault: dict[str, Any] = {}
    crawl: dict[str, Any] = {}
    for plant in PLANTS:
        runs = by[plant]
        nominal = runs.get("fault-nominal")
        if nominal is not None:
            for sc in ("fault-leg", "fault-torso"):
                if sc in runs:
                    red = fault_reduction(dict(runs[sc]), dict(nominal))
                    red["status"] = runs[sc].get("status")
                    red["nominal_status"] = nominal.get("status")
                    fault[f"{plant}/{sc}"] = red
        if "crawl" in runs:
            c = dict(runs["crawl"].get("crawl") or {})
            c["status"] = runs["crawl"].get("status")
            c["relaxed_pct"] = runs["crawl"].get("relaxed_pct", c.get("relaxed_pct"))
            c["max_slip_mm"] = runs["crawl"].get("max_slip_mm")
            crawl[plant] = c
    cycles = next((s.cycles for s, _ in results if s.scenario == "crawl"), None)
    return {
        "robot": PLANT_ROBOT,
        "quick": quick,
        "settings": {
            "noise": "low",
            "push_force_n": list(PUSH_FORCE),
            "mu": 0.5,
            "start_fraction": START_FRACTION,
            "crawl_cycles": cycles,
            "seed": next((s.seed for s, _ in results), None),
        },
        "runs": by,
        "fault": fault,
        "crawl": crawl,
        "cpu_s": float(sum(float(m.get("cpu_s", 0.0)) for _, m in results)),
    }


# ------------------------------------------------------------------ report


def _f(x: Any, digits: int = 3) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "—"
    if isinstance(x, float):
        return f"{x:.{digits}g}" if abs(x) < 1000 else f"{x:.0f}"
    return str(x)


def _get(m: Mapping[str, Any] | None, section: str, key: str) -> Any:
    if not m:
        return None
    return (m.get(section) or {}).get(key)


def _state(m: Mapping[str, Any] | None, width: int = 70) -> str:
    """'ok', or how the run ended, its message cut at ``width`` characters."""
    if not m:
        return "not run"
    if m.get("status") == "ok":
        return "ok"
    message = " ".join(str(m.get("message", "")).split())
    if len(message) > width:
        message = message[:width].rstrip() + " …"
    return f"{m.get('status')} ({message})".replace(" ()", "")


_COLUMNS = (
    ("rise [s]", "standing", "rise_time_s"),
    ("peak p_y [mm]", "push", "peak_py_mm"),
    ("recovery [s]", "push", "recovery_s"),
    ("roll overshoot [°]", "push", "roll_overshoot_deg"),
)


def _differences(runs: Mapping[str, Mapping[str, Any]]) -> list[str]:
    """Sentences on where the plants differ most, from the numbers."""
    lines: list[str] = []
    for title, section, key in _COLUMNS:
        worst: tuple[float, str, float, float] | None = None
        for row in ROWS:
            a = _get(runs["rigid"].get(row), section, key)
            b = _get(runs["mujoco"].get(row), section, key)
            if a is None or b is None or not (math.isfinite(a) and math.isfinite(b)):
                continue
            d = abs(b - a)
            if worst is None or d > worst[0]:
                worst = (d, row, a, b)
        if worst is not None:
            d, row, a, b = worst
            lines.append(
                f"- {title}: the largest difference is {ROWS[row][0]} (rigid {_f(a)}, MuJoCo "
                f"{_f(b)})."
            )
    for row in ROWS:
        m_r, m_m = runs["rigid"].get(row), runs["mujoco"].get(row)
        if not m_r or not m_m:
            continue
        message = str(m_m.get("message", ""))
        if m_m.get("status") != "ok" and m_r.get("status") == "ok":
            why = ""
            if "singular" in message:
                why = (
                    ": MuJoCo's measured stance lost feet (a foot bounced or lifted) and with "
                    "too few feet the pseudoinverse's B̂ is singular; on the rigid plant a foot "
                    "that is asked to pull is clipped at zero force but stays an anchor"
                )
            lines.append(
                f"- {ROWS[row][0]} survives on the rigid plant and not on MuJoCo "
                f"({_state(m_m, 40)}){why}."
            )
        ra, rb = m_r.get("relaxed_pct"), m_m.get("relaxed_pct")
        if ra is not None and rb is not None and abs(rb - ra) > 5.0:
            lines.append(
                f"- {ROWS[row][0]}: the QP is relaxed (demand outside the cones) in "
                f"{_f(ra, 2)} % of the rigid plant's steps and {_f(rb, 2)} % of MuJoCo's."
            )
        for plant, m in (("MuJoCo", m_m), ("the rigid plant", m_r)):
            osc = m.get("nyquist_oscillation") or {}
            if osc.get("detected"):
                lines.append(
                    f"- {ROWS[row][0]} on {plant}: the command oscillates at the Nyquist "
                    f"frequency ({_f(100 * osc['nyquist_share'])} % of the {osc['channel']} "
                    f"channel's power, ±{_f(osc['amplitude'])} {_unit(osc)} per tick), which the "
                    "run's status "
                    "does not show: a limit cycle, or a lightly damped alternating mode excited "
                    "by the noise. The paper's diagonal model over-counts the yaw–torso inertia "
                    "and its 500-Hz loop has an eigenvalue near −1 "
                    "(`docs/nyquist-oscillation.md`)."
                )
    w = [
        m.get("weight_ratio")
        for plant in PLANTS
        for m in runs[plant].values()
        if m.get("weight_ratio") is not None
    ]
    if w:
        lines.append(
            f"- Before the push the feet carry the weight on both plants (Σf_z / m g between "
            f"{min(w):.3f} and {max(w):.3f} over every run that got there), so a difference is "
            "dynamic, not a static load error."
        )
    return lines


def _fault_crawl_differences(pm: Mapping[str, Any]) -> list[str]:
    """Sentences comparing the fault reductions and the crawl of the two plants."""
    lines: list[str] = []
    fault = pm.get("fault") or {}
    for sc, key, what in (
        ("fault-leg", "rf_fz_reduction_pct", "right-front unloading"),
        ("fault-torso", "tau_f1_peak_reduction_pct", "peak |τ_f1| reduction"),
    ):
        a = fault.get(f"rigid/{sc}", {}).get(key)
        b = fault.get(f"mujoco/{sc}", {}).get(key)
        if a is not None and b is not None:
            lines.append(f"- {what}: rigid {_f(a)} %, MuJoCo {_f(b)} %.")
    t_r = fault.get("rigid/fault-torso", {}).get("tau_f1_peak_nominal_nm")
    t_m = fault.get("mujoco/fault-torso", {}).get("tau_f1_peak_nominal_nm")
    if t_r and t_m:
        osc = ((pm.get("runs") or {}).get("mujoco", {}).get("fault-nominal") or {}).get(
            "nyquist_oscillation"
        ) or {}
        why = (
            " That run's command oscillates at the Nyquist frequency on MuJoCo (±"
            f"{_f(osc.get('amplitude'))} {_unit(osc)} per tick in the {osc.get('channel')}"
            " channel), so its"
            " peak is the limit cycle's, not the fault's (`docs/nyquist-oscillation.md`)."
            if osc.get("detected")
            else " The likely causes (not separated here) are the front legs' own inertia and"
            " MuJoCo's contact transients, which the lumped model does not have."
        )
        lines.append(
            f"- The W = I run's peak |τ_f1| is {_f(t_m)} N m on MuJoCo against {_f(t_r)} N m on "
            f"the rigid plant.{why}"
        )
    c_r, c_m = (pm.get("crawl") or {}).get("rigid"), (pm.get("crawl") or {}).get("mujoco")
    if c_r and c_m:
        lines.append(
            f"- Crawl: {_f(c_r.get('distance_mm'))} mm (rigid) and {_f(c_m.get('distance_mm'))} "
            f"mm (MuJoCo) of {_f(c_m.get('distance_commanded_mm'))}; position RMSE "
            f"{_f(c_r.get('rmse_position_mm'))} vs {_f(c_m.get('rmse_position_mm'))} mm, slip "
            f"events {_f(c_r.get('slips'))} vs {_f(c_m.get('slips'))} (MuJoCo's largest "
            f"cumulative foot slip {_f(c_m.get('max_slip_mm'))} mm): soft contacts and swinging "
            "legs with mass."
        )
    return lines


def _unit(osc: Mapping[str, Any]) -> str:
    """The unit of û's channel a Nyquist entry names: N for a position, N m otherwise."""
    return "N" if osc.get("channel") in ("px", "py", "pz") else "N m"


def _nyquist_cell(m: Mapping[str, Any]) -> str:
    """The run's Nyquist-band share of û (:mod:`vffasa.nyquist_oscillation`), marked if flagged."""
    osc = m.get("nyquist_oscillation") or {}
    share = osc.get("nyquist_share")
    if share is None:
        return "—"
    return f"**{share:.2f} (oscillates)**" if osc.get("detected") else f"{share:.2f}"


def render_plant_section(pm: Mapping[str, Any]) -> str:
    """The report's section: rigid vs MuJoCo side by side."""
    runs = pm["runs"]
    s = pm["settings"]
    lines = [
        "",
        f"## Rigid plant vs MuJoCo on `{pm['robot']}`",
        "",
        "The same controller, allocator, scenario and seed on both plants: the rigid plant (the "
        "controller's reduced model — base and torso with the legs locked and lumped, point "
        "feet that hold up to μ f_n) and MuJoCo (the whole URDF: 2-kg legs driven by the leg "
        "layer, soft contacts, slip). Low noise, seed "
        f"{s['seed']}, a literal {s['push_force_n'][1]:g} N lateral push (1.0–1.5 s), "
        f"μ = {s['mu']}, the QP's cone 10 % inside it; both plants start at "
        f"{s['start_fraction']} × the standing height. Logs: `runs/plants/<plant>/` "
        "(`vffasa view` replays them).",
    ]
    if pm.get("quick"):
        lines += ["", "Quick run: one short VF-FASA + QP run per plant, no fault runs, no crawl."]
    else:
        lines += [
            "",
            "To keep its share of `reproduce`'s time small this section runs low noise only, "
            f"one seed and a {s['crawl_cycles']}-cycle crawl.",
        ]
    head = "| run | plant | state | " + " | ".join(c[0] for c in _COLUMNS)
    head += " | relaxed [%] | Σf_z / m g before the push | max slip [mm] | Nyquist share |"
    lines += ["", head, "|" + " --- |" * (len(_COLUMNS) + 7)]
    for row, (label, *_rest) in ROWS.items():
        for plant in PLANTS:
            m = runs[plant].get(row)
            if m is None:
                continue
            cells = [_f(_get(m, sec, key)) for _, sec, key in _COLUMNS]
            lines.append(
                f"| {label} | {plant} | {_state(m)} | "
                + " | ".join(cells)
                + f" | {_f(m.get('relaxed_pct'), 2)} | {_f(m.get('weight_ratio'))} "
                f"| {_f(m.get('max_slip_mm'))} | {_nyquist_cell(m)} |"
            )
    fault = pm.get("fault") or {}
    if fault:
        lines += [
            "",
            "Fault runs (VF-FASA, paper's model, QP; section V.C): right-front f_z over the last "
            "0.5 s and peak |τ_f1| over the fault window, W = I vs the raised weights.",
            "",
            "| plant | rf f_z W=I → W_rf=100 [N] | reduction [%] | peak τ_f1 W=I → W_τ=100 "
            "[N m] | reduction [%] | states (nominal, leg, torso) |",
            "| --- | --- | --- | --- | --- | --- |",
        ]
        for plant in PLANTS:
            leg = fault.get(f"{plant}/fault-leg", {})
            torso = fault.get(f"{plant}/fault-torso", {})
            r = runs[plant]
            states = ", ".join(_state(r.get(sc)) for sc in FAULT_SCENARIOS)
            lines.append(
                f"| {plant} | {_f(leg.get('rf_fz_nominal_n'))} → "
                f"{_f(leg.get('rf_fz_weighted_n'))} | {_f(leg.get('rf_fz_reduction_pct'))} | "
                f"{_f(torso.get('tau_f1_peak_nominal_nm'))} → "
                f"{_f(torso.get('tau_f1_peak_weighted_nm'))} | "
                f"{_f(torso.get('tau_f1_peak_reduction_pct'))} | {states} |"
            )
    crawl = pm.get("crawl") or {}
    if crawl:
        lines += [
            "",
            f"Crawl (VF-FASA + QP, flat ground, {s['crawl_cycles']} cycles of 0.22 m):",
            "",
            "| plant | state | distance [mm] of commanded | RMSE position [mm] | RMSE attitude "
            "[°] | relaxed [%] | slips | max slip [mm] |",
            "| --- | --- | --- | --- | --- | --- | --- | --- |",
        ]
        for plant in PLANTS:
            c = crawl.get(plant)
            if not c:
                continue
            lines.append(
                f"| {plant} | {c.get('status')} | {_f(c.get('distance_mm'))} of "
                f"{_f(c.get('distance_commanded_mm'))} | {_f(c.get('rmse_position_mm'))} | "
                f"{_f(c.get('rmse_attitude_deg'))} | {_f(c.get('relaxed_pct'), 2)} | "
                f"{_f(c.get('slips'))} | {_f(c.get('max_slip_mm'))} |"
            )
    diffs = _differences(runs) + _fault_crawl_differences(pm)
    if diffs:
        lines += ["", "Where the plants differ (from the table):", "", *diffs]
    lines += [
        "",
        "Why they can differ: on MuJoCo the legs have mass (the leg layer compensates their "
        "weight and bias forces from the measured state, but the reduced model the controller "
        "and the rigid plant share has them locked and lumped, so leg swing and leg inertia "
        "during a push act on the torso only on MuJoCo); contacts are soft (a foot penetrates "
        "and its force builds up over the contact's time constant, and a foot can bounce off "
        "and leave the stance set) and feet can slip (max slip), where the rigid plant's "
        "point anchors hold exactly up to μ f_n.",
        "",
        f"CPU time of this section's runs: {pm['cpu_s']:.1f} s.",
    ]
    return "\n".join(lines) + "\n"
