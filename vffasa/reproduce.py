"""``vffasa reproduce``: the paper's experiments, with our numbers beside the paper's.

Runs, on the paper's three-link crocodile (``crocodile_torso.urdf``, Table II):

* the four controllers (VF-FASA, MF-PD, DC-PD, VF-MPC) × both allocators (the paper's weighted
  pseudoinverse of eq. 38, ``pinv``, and our friction-cone QP of eq. 31, ``qp``) × both noise levels
  (``low``, ``high``) on the 4-s ``paper`` scenario — with the paper's controller model (the
  diagonal of M, section IV) for the model-based controllers;
* the fault-tolerance runs of section V.C with VF-FASA at low noise (``fault-nominal`` at W = I,
  ``fault-leg``, ``fault-torso``), with both allocators;
* a timing pass: each controller with each allocator, serially, on the 4-s ``paper`` scenario;

and writes ``metrics.json``, ``report.md`` (the paper's value and ours side by side, and whether
each of the paper's claims holds), the figures ``fig4_*.png`` … ``fig7_*.png`` and the run logs in
``runs/``. The paper's claims are judged on the paper's setting (pseudoinverse, low noise) in
``claims`` and with the QP in ``claims_qp``.
"""

from __future__ import annotations

import json
import math
import os
import platform
import time
from collections.abc import Callable, Mapping
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from vffasa.experiment import RunSpec, execute
from vffasa.metrics import fault_reduction, step_time_stats
from vffasa.paper import CONTROLLER_PARAMS, FAULT_RESULTS, RESULTS
from vffasa.progress import ProgressBar
from vffasa.sim.log import atomic_write, package_versions

__all__ = ["PAPER", "ReproduceResult", "judge_claims", "reproduce"]

CONTROLLERS = ("vf-fasa", "mf-pd", "dc-pd", "vf-mpc")
ALLOCATORS = ("pinv", "qp")
NOISES = ("low", "high")
#: Key of the VF-FASA runs with the full inertia matrix (the library default), beside the paper's.
FULL_M = "vf-fasa-full-m"
#: Key of the VF-FASA runs with the momentum observer (beyond the paper, issue 17), beside them.
OBSERVER = "vf-fasa+momentum"
LABELS = {
    "vf-fasa": "VF-FASA",
    "mf-pd": "MF-PD",
    "dc-pd": "DC-PD",
    "vf-mpc": "VF-MPC",
    FULL_M: "VF-FASA, full M",
    OBSERVER: "VF-FASA + observer",
}
REPORT_ROWS = ("vf-fasa", OBSERVER, FULL_M, "mf-pd", "dc-pd", "vf-mpc")

#: The paper's numbers (section V, Table III; :mod:`vffasa.paper`).
PAPER = RESULTS
PAPER_FAULT = FAULT_RESULTS

#: The paper's claims and how each is judged.
CLAIMS = {
    "faster_standing_than_mfpd_and_vfmpc": (
        "VF-FASA reaches p_z within 1 mm of 200 mm sooner than MF-PD and VF-MPC (a controller "
        "that never gets there counts as infinitely slow)"
    ),
    "smaller_push_deviation_than_pds": (
        "VF-FASA's peak |p_y| under the 100 N push is smaller than MF-PD's and DC-PD's"
    ),
    "lower_attitude_rmse_than_pds": (
        "VF-FASA's tracking RMSE of roll, pitch and yaw is each lower than MF-PD's and DC-PD's"
    ),
    "rf_unloading_ge_95pct": "raising the right-front weights to 100 cuts its f_z by ≥ 95 %",
    "torso_torque_reduction": "raising the torso weights to 100 lowers the peak |τ_f1|",
}

#: Controller parameters of the reproduction (:data:`vffasa.paper.CONTROLLER_PARAMS`).
PAPER_CONTROLLER_PARAMS = CONTROLLER_PARAMS


@dataclass
class ReproduceResult:
    """What :func:`reproduce` wrote.

    Attributes:
        out: Output directory.
        metrics: The content of ``metrics.json``.
        wall_time_s: Wall time of the whole reproduction [s].
        files: Files written.
    """

    out: Path
    metrics: dict[str, Any]
    wall_time_s: float
    files: list[Path]


def _controller_params(name: str) -> dict[str, Any]:
    from vffasa.controllers import CONTROLLERS as REGISTRY

    params = dict(PAPER_CONTROLLER_PARAMS.get(name, {}))
    cls = REGISTRY[name]
    import inspect

    accepted = inspect.signature(cls.__init__).parameters
    return {k: v for k, v in params.items() if k in accepted}


def _specs(quick: bool, seed: int, poles: list[float] | None) -> list[RunSpec]:
    controllers = ("vf-fasa", "mf-pd") if quick else CONTROLLERS
    noises = ("low",) if quick else NOISES
    specs = []
    for c in controllers:
        params = _controller_params(c)
        if c == "vf-fasa" and poles is not None:
            params["poles"] = poles
        for a in ALLOCATORS:
            for n in noises:
                specs.append(RunSpec(c, a, "paper", n, seed, controller_params=params))
    if not quick:  # our library default beside the paper's controller model
        full: dict[str, Any] = {} if poles is None else {"poles": poles}
        for a in ALLOCATORS:
            for n in NOISES:
                specs.append(
                    RunSpec("vf-fasa", a, "paper", n, seed, controller_params=full, label=FULL_M)
                )
        # The paper's controller model with the momentum observer (its default bandwidth).
        observed = {**_controller_params("vf-fasa"), "observer": "momentum"}
        if poles is not None:
            observed["poles"] = poles
        for a in ALLOCATORS:
            for n in NOISES:
                specs.append(
                    RunSpec(
                        "vf-fasa", a, "paper", n, seed, controller_params=observed, label=OBSERVER
                    )
                )
    fault_params = _controller_params("vf-fasa")
    if poles is not None:
        fault_params["poles"] = poles
    variants = [("", fault_params)]
    if not quick:
        variants.append((FULL_M, {} if poles is None else {"poles": poles}))
    for label, params in variants:
        for a in ("pinv",) if quick else ALLOCATORS:
            for sc in ("fault-nominal", "fault-leg", "fault-torso"):
                specs.append(
                    RunSpec("vf-fasa", a, sc, "low", seed, controller_params=params, label=label)
                )
    return specs


def _run_job(spec: RunSpec, log_path: str) -> tuple[RunSpec, dict[str, Any]]:
    _, metrics = execute(spec, log_path)
    return spec, metrics


def _timing_pass(quick: bool, seed: int, progress: ProgressBar | None) -> dict[str, Any]:
    """Serial step-time measurement of each controller × allocator over the 4-s ``paper`` run."""
    out: dict[str, Any] = {}
    for c in ("vf-fasa", "mf-pd") if quick else CONTROLLERS:
        for a in ALLOCATORS:
            spec = RunSpec(c, a, "paper", "low", seed, controller_params=_controller_params(c))
            run, _ = execute(spec)
            out[f"{c}/{a}"] = step_time_stats(run["step_time"])
            if progress is not None:
                progress.update(1, f"timing {c}/{a}")
    return out


def _better(a: float | None, b: float | None) -> bool:
    """Whether a < b, where None means 'never' (infinitely large)."""
    if a is None:
        return False
    return b is None or a < b


def judge_claims(
    runs: Mapping[str, Mapping[str, Any]],
    fault: Mapping[str, Any],
    allocator: str,
    vf_fasa: str = "vf-fasa",
) -> dict[str, bool | None]:
    """True/False for each of the paper's claims on one allocator at low noise (see CLAIMS).

    Args:
        runs: Metrics by "controller/allocator/noise".
        fault: Fault reductions by "scenario/allocator" (or "scenario/variant/allocator").
        allocator: "pinv" or "qp".
        vf_fasa: Key of the VF-FASA runs to judge (the paper's diagonal model, or FULL_M).
    """

    def m(ctrl: str) -> Mapping[str, Any]:
        key = vf_fasa if ctrl == "vf-fasa" else ctrl
        return runs.get(f"{key}/{allocator}/low", {})

    def ok(ctrl: str) -> bool:
        return m(ctrl).get("status") == "ok"

    def get(ctrl: str, section: str, key: str) -> Any:
        return (m(ctrl).get(section) or {}).get(key)

    out: dict[str, bool | None] = {}
    if all(c in {k.split("/")[0] for k in runs} for c in ("vf-fasa", "mf-pd", "vf-mpc")):
        vf = get("vf-fasa", "standing", "rise_time_s") if ok("vf-fasa") else None
        out["faster_standing_than_mfpd_and_vfmpc"] = _better(
            vf, get("mf-pd", "standing", "rise_time_s")
        ) and _better(vf, get("vf-mpc", "standing", "rise_time_s"))
    if all(c in {k.split("/")[0] for k in runs} for c in ("vf-fasa", "mf-pd", "dc-pd")):
        vf_py = get("vf-fasa", "push", "peak_py_mm") if ok("vf-fasa") else None
        out["smaller_push_deviation_than_pds"] = all(
            _better(vf_py, get(c, "push", "peak_py_mm") if ok(c) else None)
            for c in ("mf-pd", "dc-pd")
        )
        rm = {c: (get(c, "tracking", "rmse") or {}) if ok(c) else {} for c in CONTROLLERS}
        out["lower_attitude_rmse_than_pds"] = bool(rm["vf-fasa"]) and all(
            _better(rm["vf-fasa"].get(k), rm[c].get(k))
            for c in ("mf-pd", "dc-pd")
            for k in ("roll_deg", "pitch_deg", "yaw_deg")
        )
    prefix = "" if vf_fasa == "vf-fasa" else f"{vf_fasa}/"
    leg = fault.get(f"fault-leg/{prefix}{allocator}", {})
    torso = fault.get(f"fault-torso/{prefix}{allocator}", {})
    if leg:
        red = leg.get("rf_fz_reduction_pct")
        out["rf_unloading_ge_95pct"] = red is not None and red >= 95.0
    if torso:
        red = torso.get("tau_f1_peak_reduction_pct")
        out["torso_torque_reduction"] = red is not None and red > 0.0
    return out


def reproduce(
    out: str | Path,
    quick: bool = False,
    workers: int | None = None,
    seed: int = 0,
    poles: list[float] | None = None,
    progress: bool = True,
    figures: bool = True,
    on_progress: Callable[[str], None] | None = None,
) -> ReproduceResult:
    """Run the paper's experiments and write metrics, report, figures and logs to ``out``.

    Args:
        out: Output directory (created).
        quick: A short version (VF-FASA and MF-PD, low noise) for smoke tests.
        workers: Worker processes (default: the number of cores, at most 2 per run pair).
        seed: Noise seed of every run.
        poles: VF-FASA poles (default: the paper's).
        progress: Draw a progress bar on stderr.
        figures: Write the figures (needs matplotlib).
        on_progress: Called with a short message after each run.

    Returns:
        The metrics and the list of files written.
    """
    t_start = time.perf_counter()
    out = Path(out)
    (out / "runs").mkdir(parents=True, exist_ok=True)
    specs = _specs(quick, seed, poles)
    n_timing = (2 if quick else 4) * len(ALLOCATORS)
    bar = ProgressBar(len(specs) + n_timing + 1, "reproduce", enabled=progress)
    workers = workers or min(os.cpu_count() or 1, 4)

    results: dict[str, dict[str, Any]] = {}
    logs: dict[str, Path] = {}

    def log_path(spec: RunSpec) -> Path:
        return out / "runs" / (spec.key.replace("/", "_") + ".npz")

    from vffasa.reproduce_crawl import crawl_reproduction

    crawl: dict[str, Any] = {}
    if workers > 1:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            crawl_future = pool.submit(crawl_reproduction, str(out), quick)  # the longest job
            futures = [pool.submit(_run_job, s, str(log_path(s))) for s in specs]
            for fut in as_completed(futures):
                spec, run_metrics = fut.result()
                results[spec.key] = run_metrics
                logs[spec.key] = log_path(spec)
                bar.update(1, spec.key)
                if on_progress:
                    on_progress(spec.key)
            crawl = crawl_future.result()
            bar.update(1, "crawl")
    else:
        for s in specs:
            spec, run_metrics = _run_job(s, str(log_path(s)))
            results[spec.key] = run_metrics
            logs[spec.key] = log_path(spec)
            bar.update(1, spec.key)
            if on_progress:
                on_progress(spec.key)
        crawl = crawl_reproduction(out, quick)
        bar.update(1, "crawl")

    timing = _timing_pass(quick, seed, bar)

    runs = {k: v for k, v in results.items() if not k.startswith("fault")}
    fault: dict[str, Any] = {}
    for variant in ("vf-fasa", FULL_M):
        prefix = "" if variant == "vf-fasa" else f"{variant}/"
        for a in ALLOCATORS:
            nominal = results.get(f"fault-nominal/{variant}/{a}/low")
            if nominal is None:
                continue
            for sc in ("fault-leg", "fault-torso"):
                weighted = results.get(f"{sc}/{variant}/{a}/low")
                if weighted is None:
                    continue
                red = fault_reduction(weighted, nominal)
                red["status"] = weighted.get("status")
                red["nominal_status"] = nominal.get("status")
                fault[f"{sc}/{prefix}{a}"] = red
    summary_fault = {
        "rf_fz_reduction_pct": fault.get("fault-leg/pinv", {}).get("rf_fz_reduction_pct"),
        "tau_f1_peak_reduction_pct": fault.get("fault-torso/pinv", {}).get(
            "tau_f1_peak_reduction_pct"
        ),
        "qp": {
            "rf_fz_reduction_pct": fault.get("fault-leg/qp", {}).get("rf_fz_reduction_pct"),
            "tau_f1_peak_reduction_pct": fault.get("fault-torso/qp", {}).get(
                "tau_f1_peak_reduction_pct"
            ),
        },
        "runs": fault,
    }
    metrics: dict[str, Any] = {
        "robot": "crocodile (urdf/crocodile_torso.urdf, Table II)",
        "quick": quick,
        "seed": seed,
        "settings": {
            "controller_model": "diagonal of M in world-aligned coordinates (section IV)",
            "controller_params": {c: _controller_params(c) for c in CONTROLLERS},
            "velocity_source": "true plant velocity (the paper names no velocity noise)",
            "friction": "mu = 0.5, true circular cone in the plant",
            "control_rate_hz": 500,
            "dt_s": 0.002,
        },
        "runs": runs,
        "fault": summary_fault,
        "timing": timing,
        "crawl": crawl,
        "claims": judge_claims(runs, fault, "pinv"),
        "claims_qp": judge_claims(runs, fault, "qp"),
        "claims_full_m": judge_claims(runs, fault, "pinv", FULL_M) if not quick else {},
        "claims_full_m_qp": judge_claims(runs, fault, "qp", FULL_M) if not quick else {},
        "paper": {"values": PAPER, "fault": PAPER_FAULT},
        "claim_criteria": CLAIMS,
        "machine": {
            "python": platform.python_version(),
            "cpu": platform.processor() or platform.machine(),
            "cores": os.cpu_count(),
            "versions": package_versions(),
        },
    }
    files: list[Path] = []
    if figures:
        files.extend(_figures(out, logs, metrics))
    if crawl.get("figure"):
        files.append(out / str(crawl["figure"]))
    metrics["wall_time_s"] = time.perf_counter() - t_start
    metrics_path = out / "metrics.json"
    atomic_write(metrics_path, json.dumps(metrics, indent=2, default=_json_default).encode())
    report_path = out / "report.md"
    atomic_write(report_path, render_report(metrics).encode())
    files = [metrics_path, report_path, *files, *sorted(logs.values())]
    return ReproduceResult(out, metrics, time.perf_counter() - t_start, files)


def _json_default(x: object) -> object:
    if hasattr(x, "tolist"):
        return x.tolist()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    raise TypeError(f"not JSON-serializable: {type(x).__name__}")


def _figures(out: Path, logs: Mapping[str, Path], metrics: Mapping[str, Any]) -> list[Path]:
    """The Fig. 4–7 analogues."""
    from vffasa.errors import VFFASAError
    from vffasa.sim.log import Run

    try:
        import vffasa.viz.plots as plots
    except (ImportError, VFFASAError):  # matplotlib missing: no figures, said in the report
        return []
    written: list[Path] = []

    def load(key: str) -> Run | None:
        path = logs.get(key)
        return Run.load(path) if path is not None and path.is_file() else None

    for a in ALLOCATORS:
        for noise in NOISES:
            runs = {
                LABELS[c]: r
                for c in CONTROLLERS
                if (r := load(f"{c}/{a}/{noise}")) is not None and r.t.size
            }
            if runs:
                written.append(plots.plot_time_responses(runs, out / f"fig4_{a}_{noise}.png"))
        rmse = {}
        for noise in NOISES:
            for c in CONTROLLERS:
                m = metrics["runs"].get(f"{c}/{a}/{noise}")
                if m and m.get("tracking"):
                    rmse[f"{LABELS[c]} ({noise})"] = m["tracking"]["rmse"]
        if rmse:
            written.append(
                plots.plot_rmse_radar(rmse, out / f"fig5_rmse_{a}.png", title=f"RMSE 2–4 s, {a}")
            )
        vf = load(f"vf-fasa/{a}/low")
        if vf is not None and vf.t.size:
            written.append(plots.plot_virtual_forces(vf, out / f"fig6_virtual_forces_{a}.png"))
        nominal = load(f"fault-nominal/vf-fasa/{a}/low")
        leg = load(f"fault-leg/vf-fasa/{a}/low")
        torso = load(f"fault-torso/vf-fasa/{a}/low")
        if nominal is not None and leg is not None and torso is not None:
            written.append(
                plots.plot_weight_tuning(nominal, leg, torso, out / f"fig7_weights_{a}.png")
            )
    return written


# ------------------------------------------------------------------ report


def _fmt(x: Any, digits: int = 3) -> str:
    if x is None:
        return "—"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, float):
        if not math.isfinite(x):
            return "—"
        return f"{x:.{digits}g}" if abs(x) < 1000 else f"{x:.0f}"
    return str(x)


def _metric(m: Mapping[str, Any] | None, section: str, key: str) -> Any:
    if not m:
        return None
    return (m.get(section) or {}).get(key)


def render_report(metrics: Mapping[str, Any]) -> str:
    """The Markdown report: paper and ours side by side, the claims, the settings."""
    runs = metrics["runs"]
    lines = [
        "# VF-FASA reproduction report",
        "",
        "Robot: the paper's three-link crocodile (`urdf/crocodile_torso.urdf`, Table II). Scenario:"
        " stand 0 → 200 mm at t = 0, 100 N push in +y on the base link's CoM over 1.0–1.5 s,"
        " sine tracking of all eight states over 2–4 s (choices stated in"
        " `vffasa.sim.scenarios`). Plant: Pinocchio ABA at 0.002 s, point feet that cannot pull"
        " and slip outside the true friction cone (μ = 0.5). Our plant is not the paper's, so our"
        " numbers differ; each table shows the paper's value beside ours.",
        "",
        "`pinv` is the paper's allocation (eq. 38, no limits enforced); `qp` is eq. (31) as stated"
        " (friction cones, 1 N ≤ f_n ≤ 300 N, |τ| ≤ 100 N·m) on ProxSuite.",
        "",
    ]
    if metrics.get("quick"):
        lines += ["**Quick run** (VF-FASA and MF-PD, low noise only).", ""]

    def row(cells: list[str]) -> str:
        return "| " + " | ".join(cells) + " |"

    for noise in NOISES:
        keys = [k for k in runs if k.endswith(f"/{noise}")]
        if not keys:
            continue
        lines += [
            f"## Standing and push ({noise} noise)",
            "",
            row(
                [
                    "controller",
                    "allocator",
                    "status",
                    "rise time [s] paper / ours",
                    "final p_z [mm] paper / ours",
                    "peak p_y [mm] paper / ours",
                    "p_y recovery [s] paper / ours",
                    "roll overshoot [°] paper / ours",
                    "roll recovery [s] paper / ours",
                ]
            ),
            row(["---"] * 9),
        ]
        for c in REPORT_ROWS:
            for a in ALLOCATORS:
                m = runs.get(f"{c}/{a}/{noise}")
                if m is None:
                    continue
                p = PAPER if noise == "low" else {}
                rise = _metric(m, "standing", "rise_time_s")
                settle = _metric(m, "standing", "settling_time_s")
                rise_txt = _fmt(rise) if rise is not None else f"never (settles {_fmt(settle)})"
                paper_rise = p.get("rise_time_s", {}).get(c) if p and c != FULL_M else None
                paper_rise_txt = _fmt(paper_rise)
                if (
                    p
                    and paper_rise is None
                    and p["settling_time_s"].get(c) is not None
                    and c != FULL_M
                ):
                    paper_rise_txt = f"never (settles {_fmt(p['settling_time_s'][c])})"
                cells = [
                    LABELS[c],
                    a,
                    str(m.get("status")),
                    f"{paper_rise_txt} / {rise_txt}",
                ]
                for key, section, pk in (
                    ("final_pz_mm", "standing", "final_pz_mm"),
                    ("peak_py_mm", "push", "peak_py_mm"),
                    ("recovery_s", "push", "recovery_s"),
                    ("roll_overshoot_deg", "push", "roll_overshoot_deg"),
                    ("roll_recovery_s", "push", "roll_recovery_s"),
                ):
                    pv = p.get(pk, {}).get(c) if p and c != FULL_M else None
                    cells.append(f"{_fmt(pv)} / {_fmt(_metric(m, section, key))}")
                lines.append(row(cells))
        lines.append("")
        lines += [
            f"## Tracking RMSE over 2–4 s ({noise} noise)",
            "",
            "The paper shows these only as a radar chart (Fig. 5); ours are in `fig5_rmse_*.png`.",
            "",
        ]
        names = ["roll_deg", "pitch_deg", "yaw_deg", "px_mm", "py_mm", "pz_mm"]
        names += ["q_f1_deg", "q_h1_deg"]
        lines += [row(["controller", "allocator", *names]), row(["---"] * (2 + len(names)))]
        for c in REPORT_ROWS:
            for a in ALLOCATORS:
                m = runs.get(f"{c}/{a}/{noise}")
                if m is None:
                    continue
                rm = _metric(m, "tracking", "rmse") or {}
                lines.append(row([LABELS[c], a, *(_fmt(rm.get(k)) for k in names)]))
        lines.append("")

    fault = metrics["fault"]
    lines += [
        "## Fault tolerance (section V.C, VF-FASA, low noise)",
        "",
        "The paper's controller model (diagonal M) and, in the last two columns, the full M.",
        "",
        row(["quantity", "paper", "pinv", "qp", "pinv, full M", "qp, full M"]),
        row(["---"] * 6),
    ]
    fr = fault.get("runs", {})
    for key, label, src in (
        ("rf_fz_nominal_n", "right-front f_z at W = I [N] (3.5–4 s mean)", "fault-leg"),
        ("rf_fz_weighted_n", "right-front f_z with w_rf = 100 [N]", "fault-leg"),
        ("rf_fz_reduction_pct", "right-front f_z reduction [%]", "fault-leg"),
        ("tau_f1_peak_nominal_nm", "peak |τ_f1| at W = I [N·m] (2–4 s)", "fault-torso"),
        ("tau_f1_peak_weighted_nm", "peak |τ_f1| with w_torso = 100 [N·m]", "fault-torso"),
        ("tau_f1_peak_reduction_pct", "peak |τ_f1| reduction [%]", "fault-torso"),
    ):
        lines.append(
            row(
                [
                    label,
                    _fmt(PAPER_FAULT[key]),
                    _fmt(fr.get(f"{src}/pinv", {}).get(key)),
                    _fmt(fr.get(f"{src}/qp", {}).get(key)),
                    _fmt(fr.get(f"{src}/{FULL_M}/pinv", {}).get(key)),
                    _fmt(fr.get(f"{src}/{FULL_M}/qp", {}).get(key)),
                ]
            )
        )
    lines.append("")

    timing = metrics.get("timing", {})
    lines += [
        "## Computation time (Table III)",
        "",
        "Full control step (measured state in → foot forces and torso torques out) over the 4-s "
        "`paper` scenario (low noise) after 10 warm-up steps, run serially. The paper's figures "
        "are MATLAB on an i7-9700.",
        "",
        row(
            [
                "controller",
                "paper mean [ms]",
                "ours pinv mean [ms]",
                "ours qp mean [ms]",
                "ours qp p99 [ms]",
                "paper ≤ 4 ms [%]",
                "ours qp ≤ 4 ms [%]",
                "ours qp ≤ 1 ms [%]",
            ]
        ),
        row(["---"] * 8),
    ]
    for c in CONTROLLERS:
        tp = timing.get(f"{c}/pinv", {})
        tq = timing.get(f"{c}/qp", {})
        if not tq and not tp:
            continue
        lines.append(
            row(
                [
                    LABELS[c],
                    _fmt(PAPER["step_mean_ms"][c], 4),
                    _fmt(tp.get("mean_us", math.nan) / 1e3),
                    _fmt(tq.get("mean_us", math.nan) / 1e3),
                    _fmt(tq.get("p99_us", math.nan) / 1e3),
                    _fmt(PAPER["within_4ms_pct"][c]),
                    _fmt(tq.get("within_4ms_pct")),
                    _fmt(tq.get("within_1ms_pct")),
                ]
            )
        )
    lines.append("")

    crawl = metrics.get("crawl") or {}
    if crawl:
        lines += [
            "## Crawl (section V.C, Fig. 7(e))",
            "",
            f"VF-FASA with the QP, flat ground, μ = 0.5, low noise, {crawl.get('cycles')} cycles of"
            " the 2.4-s, 0.22-m crawl with weight-scheduled load transfer (`fig7e_crawl.png`: the"
            " right legs' vertical forces through standing, transition and crawling). The paper"
            " shows this only as a figure.",
            "",
            row(["quantity", "ours"]),
            row(["---"] * 2),
            *(
                row([k, _fmt(v)])
                for k, v in crawl.items()
                if k not in ("figure", "controller", "allocator")
                and isinstance(v, (int, float, str, bool))
            ),
            "",
        ]
    lines += [
        "## The paper's claims",
        "",
        "Judged at low noise. The paper's setting is the pseudoinverse with the diagonal"
        " controller model; the last two columns judge VF-FASA with the full M instead.",
        "",
        row(["claim", "criterion", "pinv (paper)", "qp", "pinv, full M", "qp, full M"]),
        row(["---"] * 6),
    ]
    for key, text in CLAIMS.items():
        lines.append(
            row(
                [
                    key,
                    text,
                    _fmt(metrics["claims"].get(key)),
                    _fmt(metrics["claims_qp"].get(key)),
                    _fmt(metrics.get("claims_full_m", {}).get(key)),
                    _fmt(metrics.get("claims_full_m_qp", {}).get(key)),
                ]
            )
        )
    lines.append("")
    failed = [
        f"`{k}` ({m.get('status')}: {m.get('message', '')})"
        for k, m in runs.items()
        if m.get("status") != "ok"
    ]
    for k, red in (metrics.get("fault", {}).get("runs") or {}).items():
        if red.get("nominal_status") != "ok":
            failed.append(f"`{k}`: the W = I run {red.get('nominal_status')}")
        elif red.get("status") != "ok":
            failed.append(f"`{k}`: the weighted run {red.get('status')}")
    if failed:
        lines += [
            "## Runs that did not finish",
            "",
            "A run that falls or fails stops cleanly; its metrics up to then are in"
            " `metrics.json`.",
            "",
            *(f"- {f}" for f in failed),
            "",
        ]
    lines += [
        "## Settings",
        "",
        f"- controller model: {metrics['settings']['controller_model']}",
        f"- velocity: {metrics['settings']['velocity_source']}",
        "- noise (section IV): measurement noise on base position (10 mm), attitude (1°), torso "
        "angles (0.1°) and foot positions (5 mm); actuation noise on foot forces (2 N) and torso "
        "torques (1 N·m); low = 0.1×, high = 1× (`vffasa.sim.noise`)",
        f"- seed {metrics['seed']}; wall time {metrics.get('wall_time_s', 0):.1f} s",
        "",
    ]
    return "\n".join(lines)
