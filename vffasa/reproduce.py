"""``vffasa reproduce``: the paper's experiments, with our numbers beside the paper's.

Runs, on the paper's three-link crocodile (Table II) under both readings of its front-link inertia
(``corrected``: I_zz read as 128.845e-3 kg m², robot ``crocodile``, the one vffasa adopts;
``published``: 1288.45e-3 as printed, robot ``crocodile-published``; ``urdf/README.md``):

* the four controllers (VF-FASA, MF-PD, DC-PD, VF-MPC) × both allocators (the paper's weighted
  pseudoinverse of eq. 38, ``pinv``, and our friction-cone QP of eq. 31, ``qp``) × both noise levels
  (``low``, ``high``) on the 4-s ``paper`` scenario — with the paper's controller model (the
  diagonal of M, section IV) for the model-based controllers;
* the fault-tolerance runs of section V.C with VF-FASA at low noise (``fault-nominal`` at W = I,
  ``fault-leg``, ``fault-torso``), with both allocators — and, on the first reading, the same
  three with VF-FASA + the momentum observer (``vf-fasa+momentum``, beyond the paper);
* a timing pass: each controller with each allocator, serially, on the 4-s ``paper`` scenario;

and writes ``metrics.json``, ``report.md`` (the paper's value and ours side by side, under each
reading, and whether each of the paper's claims holds and why), the figures ``fig4_*.png`` …
``fig7_*.png`` and the run logs in ``runs/`` (``runs/published/`` for the printed reading).

The default job (``table2="both"``) runs the whole grid above on the corrected reading and, on the
published reading, the runs the claims are judged on: every controller and VF-FASA with the full M,
both allocators, low noise, and the fault runs — not the high-noise grid, which no claim uses and
which would add a third to the wall time. ``table2="published"`` runs the whole grid on the printed
value alone. The top-level ``runs``, ``fault`` and ``claims*`` of ``metrics.json`` are the first
reading run (corrected, unless only the published one is); ``readings`` holds each reading's.
The paper's claims are judged on the paper's setting (pseudoinverse, low noise) in ``claims`` and
with the QP in ``claims_qp``.
"""

from __future__ import annotations

import inspect
import json
import math
import os
import platform
import time
import warnings
from collections.abc import Callable, Mapping
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from vffasa.claim_map import COMPACT, FULL, render_markdown, run_claim_map
from vffasa.claims import CLAIMS, judge_claims
from vffasa.controllers import CONTROLLERS as CONTROLLER_REGISTRY
from vffasa.controllers import make_controller
from vffasa.errors import (
    ArgumentRangeError,
    ConfigurationError,
    PhysicalInertiaWarning,
    VFFASAError,
)
from vffasa.experiment import RunSpec, build_robot, execute
from vffasa.limits import check_seed
from vffasa.metrics import fault_reduction, step_time_stats
from vffasa.orphans import exit_when_parent_dies
from vffasa.progress import ProgressBar
from vffasa.reproduce_crawl import crawl_reproduction
from vffasa.reproduce_mujoco import plant_log_path, plant_metrics, plant_specs, run_plant_job
from vffasa.reproduce_mujoco import render_plant_section as render_mujoco_section
from vffasa.robots import load as load_robot
from vffasa.sim.log import Run, atomic_write, check_writable_directory, package_versions
from vffasa.table2 import PAPER_PUSH_FORCES, model_coupling, run_extras

__all__ = [
    "PAPER",
    "TABLE2_CHOICES",
    "ReproduceResult",
    "claim_reasons",
    "judge_claims",
    "render_report",
    "reproduce",
]
from vffasa.reproduce_report import claim_reasons, render_report
from vffasa.reproduce_setup import (
    ALLOCATORS,
    CONTROLLERS,
    FULL_M,
    LABELS,
    NOISES,
    OBSERVER,
    PAPER,
    PAPER_CONE_MARGIN,
    PAPER_CONTROLLER_PARAMS,
    PAPER_FAULT,
    READING_TEXT,
    READINGS,
    TABLE2_CHOICES,
)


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
    params = dict(PAPER_CONTROLLER_PARAMS.get(name, {}))
    cls = CONTROLLER_REGISTRY[name]
    accepted = inspect.signature(cls.__init__).parameters
    return {k: v for k, v in params.items() if k in accepted}


def _specs(
    quick: bool,
    seed: int,
    poles: list[float] | None,
    robot: str = "crocodile",
    noises: tuple[str, ...] = NOISES,
    observer_faults: bool = True,
) -> list[RunSpec]:
    controllers = ("vf-fasa", "mf-pd") if quick else CONTROLLERS
    noises = ("low",) if quick else noises
    specs = []
    for c in controllers:
        params = _controller_params(c)
        if c == "vf-fasa" and poles is not None:
            params["poles"] = poles
        for a in ALLOCATORS:
            for n in noises:
                specs.append(
                    RunSpec(
                        c,
                        a,
                        "paper",
                        n,
                        seed,
                        robot=robot,
                        controller_params=params,
                        cone_margin=PAPER_CONE_MARGIN,
                    )
                )
    if not quick:  # our library default beside the paper's controller model
        full: dict[str, Any] = {} if poles is None else {"poles": poles}
        for a in ALLOCATORS:
            for n in noises:
                specs.append(
                    RunSpec(
                        "vf-fasa",
                        a,
                        "paper",
                        n,
                        seed,
                        robot=robot,
                        controller_params=full,
                        label=FULL_M,
                        cone_margin=PAPER_CONE_MARGIN,
                    )
                )
        # The paper's controller model with the momentum observer (its default bandwidth).
        observed = {**_controller_params("vf-fasa"), "observer": "momentum"}
        if poles is not None:
            observed["poles"] = poles
        for a in ALLOCATORS:
            for n in noises:
                specs.append(
                    RunSpec(
                        "vf-fasa",
                        a,
                        "paper",
                        n,
                        seed,
                        robot=robot,
                        controller_params=observed,
                        label=OBSERVER,
                        cone_margin=PAPER_CONE_MARGIN,
                    )
                )
    fault_params = _controller_params("vf-fasa")
    if poles is not None:
        fault_params["poles"] = poles
    variants = [("", fault_params)]
    if not quick:
        variants.append((FULL_M, {} if poles is None else {"poles": poles}))
        if observer_faults:  # the paper's controller + observer: its own W = I and weighted runs
            variants.append((OBSERVER, observed))
    for label, params in variants:
        for a in ("pinv",) if quick else ALLOCATORS:
            for sc in ("fault-nominal", "fault-leg", "fault-torso"):
                specs.append(
                    RunSpec(
                        "vf-fasa",
                        a,
                        sc,
                        "low",
                        seed,
                        robot=robot,
                        controller_params=params,
                        label=label,
                        cone_margin=PAPER_CONE_MARGIN,
                    )
                )
    return specs


def _run_job(spec: RunSpec, log_path: str | None) -> tuple[RunSpec, dict[str, Any]]:
    run, metrics = execute(spec, log_path)
    metrics["extras"] = run_extras(run)
    return spec, metrics


def _timing_pass(
    quick: bool, seed: int, progress: ProgressBar | None, robot: str = "crocodile"
) -> dict[str, Any]:
    """Serial step-time measurement of each controller × allocator over the 4-s ``paper`` run."""
    out: dict[str, Any] = {}
    for c in ("vf-fasa", "mf-pd") if quick else CONTROLLERS:
        for a in ALLOCATORS:
            spec = RunSpec(
                c,
                a,
                "paper",
                "low",
                seed,
                robot=robot,
                controller_params=_controller_params(c),
                cone_margin=PAPER_CONE_MARGIN,
            )
            run, _ = execute(spec)
            out[f"{c}/{a}"] = step_time_stats(run["step_time"])
            if progress is not None:
                progress.update(1, f"timing {c}/{a}")
    return out


def _fault_summary(results: Mapping[str, Mapping[str, Any]]) -> dict[str, Any]:
    """Fault-run reductions (section V.C) of one reading's runs."""
    fault: dict[str, Any] = {}
    for variant in ("vf-fasa", FULL_M, OBSERVER):
        prefix = "" if variant == "vf-fasa" else f"{variant}/"
        for a in ALLOCATORS:
            nominal = results.get(f"fault-nominal/{variant}/{a}/low")
            if nominal is None:
                continue
            for sc in ("fault-leg", "fault-torso"):
                weighted = results.get(f"{sc}/{variant}/{a}/low")
                if weighted is None:
                    continue
                red = fault_reduction(dict(weighted), dict(nominal))
                red["status"] = weighted.get("status")
                red["nominal_status"] = nominal.get("status")
                fault[f"{sc}/{prefix}{a}"] = red
    return fault


def _reading_metrics(reading: str, results: Mapping[str, Mapping[str, Any]]) -> dict[str, Any]:
    """Runs, fault reductions and claims of one Table II reading."""
    runs = {k: v for k, v in results.items() if not k.startswith("fault")}
    fault = _fault_summary(results)
    quick = not any(k.startswith(f"{FULL_M}/") for k in runs)
    return {
        "robot": READINGS[reading],
        "description": READING_TEXT[reading],
        "runs": runs,
        "fault": {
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
        },
        "fault_runs": {k: v for k, v in results.items() if k.startswith("fault")},
        "claims": judge_claims(runs, fault, "pinv"),
        "claims_qp": judge_claims(runs, fault, "qp"),
        "claims_full_m": judge_claims(runs, fault, "pinv", FULL_M) if not quick else {},
        "claims_full_m_qp": judge_claims(runs, fault, "qp", FULL_M) if not quick else {},
    }


def reproduce(
    out: str | Path,
    quick: bool = False,
    workers: int | None = None,
    seed: int = 0,
    poles: list[float] | None = None,
    progress: bool = True,
    figures: bool = True,
    on_progress: Callable[[str], None] | None = None,
    table2: str = "both",
    full: bool = False,
) -> ReproduceResult:
    """Run the paper's experiments and write metrics, report, figures and logs to ``out``.

    Args:
        out: Output directory (created).
        quick: A short version (VF-FASA and MF-PD, low noise; with ``table2="both"``, only
            VF-FASA's two paper runs under the published reading) for smoke tests.
        workers: Worker processes (default: the number of cores, at most 4).
        seed: Noise seed of every run.
        poles: VF-FASA poles (default: the paper's).
        progress: Draw a progress bar on stderr.
        figures: Write the figures (needs matplotlib).
        on_progress: Called with a short message after each run.
        table2: Which reading of Table II's front-link I_zz to run: "both" (default: the whole
            grid on the corrected reading, the claims' runs on the published one), "corrected"
            or "published" (the whole grid on that reading alone).
        full: Run the full claim map (:data:`vffasa.claim_map.FULL`, 5 seeds) instead of its
            compact slice (:data:`vffasa.claim_map.COMPACT`, on the first reading only), under each
            reading run; ``quick``
            runs neither.

    Returns:
        The metrics and the list of files written.

    Raises:
        ConfigurationError: An unknown ``table2``.
        ArgumentRangeError: A seed or worker count out of range (checked before anything runs).
        PoleError: Poles VF-FASA cannot use (checked before anything runs).
        OutputPathError: ``out`` cannot be written.
    """
    if table2 not in TABLE2_CHOICES:
        raise ConfigurationError(f"table2={table2!r}; expected one of {', '.join(TABLE2_CHOICES)}")
    t_start = time.perf_counter()
    out = Path(out)
    check_seed(seed)
    if workers is not None and (
        isinstance(workers, bool) or not isinstance(workers, int) or workers < 1
    ):
        raise ArgumentRangeError(f"workers must be a positive integer, got {workers!r}")
    if poles is not None:  # a bad pole set fails here, not in a worker after the directory exists
        make_controller("vf-fasa", build_robot("crocodile"), poles=poles)
    check_writable_directory(out, "--out")
    (out / "runs").mkdir(parents=True, exist_ok=True)
    readings = ("corrected", "published") if table2 == "both" else (table2,)
    primary = readings[0]
    jobs: list[tuple[str, RunSpec]] = []
    for reading in readings:
        noises = ("low",) if reading != primary else NOISES  # the claims' runs only
        # The observer's fault runs on the first reading only (6 runs, ~1 s of CPU each).
        for spec in _specs(quick, seed, poles, READINGS[reading], noises, reading == primary):
            if (
                quick
                and reading != primary
                and (spec.controller, spec.scenario)
                != (
                    "vf-fasa",
                    "paper",
                )
            ):
                continue  # a smoke test: VF-FASA's paper runs under the second reading only
            jobs.append((reading, spec))
    n_timing = (2 if quick else len(CONTROLLERS)) * len(ALLOCATORS)
    plant_jobs = [(s, str(plant_log_path(out, s))) for s in plant_specs(quick, seed)]
    bar = ProgressBar(len(jobs) + len(plant_jobs) + n_timing + 1, "reproduce", enabled=progress)
    workers = workers or min(os.cpu_count() or 1, 4)

    results: dict[str, dict[str, dict[str, Any]]] = {r: {} for r in readings}
    logs: dict[str, dict[str, Path]] = {r: {} for r in readings}

    def log_path(reading: str, spec: RunSpec) -> Path:
        folder = out / "runs" if reading == primary else out / "runs" / reading
        folder.mkdir(parents=True, exist_ok=True)
        return folder / (spec.key.replace("/", "_") + ".npz")

    def record(reading: str, spec: RunSpec, run_metrics: dict[str, Any]) -> None:
        results[reading][spec.key] = run_metrics
        logs[reading][spec.key] = log_path(reading, spec)
        label = spec.key if reading == primary else f"{reading}: {spec.key}"
        bar.update(1, label)
        if on_progress:
            on_progress(label)

    crawl: dict[str, Any] = {}
    if workers > 1:
        with ProcessPoolExecutor(max_workers=workers, initializer=exit_when_parent_dies) as pool:
            crawl_future = pool.submit(crawl_reproduction, str(out), quick)  # the longest job
            plant_futures = [pool.submit(run_plant_job, *job) for job in plant_jobs]
            futures = {pool.submit(_run_job, s, str(log_path(r, s))): r for r, s in jobs}
            for fut in as_completed(futures):
                spec, run_metrics = fut.result()
                record(futures[fut], spec, run_metrics)
            crawl = crawl_future.result()
            bar.update(1, "crawl")
            plant_results = [f.result() for f in plant_futures]
    else:
        for r, s in jobs:
            spec, run_metrics = _run_job(s, str(log_path(r, s)))
            record(r, spec, run_metrics)
        crawl = crawl_reproduction(out, quick)
        bar.update(1, "crawl")
        plant_results = [run_plant_job(*job) for job in plant_jobs]
    bar.update(len(plant_jobs), "rigid vs MuJoCo")

    timing = _timing_pass(quick, seed, bar, READINGS[primary])
    claim_maps: dict[str, Any] = {}
    if not quick:  # the compact slice on the first reading; --full: the whole grid on each
        for r in readings if full else readings[:1]:
            grid = replace(FULL if full else COMPACT, robot=READINGS[r])
            folder = out / "claim-map" if r == primary else out / "claim-map" / r
            claim_maps[r] = run_claim_map(grid, folder, workers=workers, progress=progress)

    by_reading = {r: _reading_metrics(r, results[r]) for r in readings}
    main = by_reading[primary]

    coupling: dict[str, Any] = {}
    for r in readings:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", PhysicalInertiaWarning)
            robot = load_robot(READINGS[r])
        for point in ("base-origin", "link-b-com"):
            mc = model_coupling(robot, point)
            coupling[f"{r}/{point}"] = {
                "diagonal": mc.diagonal.tolist(),
                "worst_pair": list(mc.worst_pair),
                "worst_coupling": mc.worst_coupling,
                "min_gain_ratio": mc.min_gain_ratio,
            }
    metrics: dict[str, Any] = {
        "robot": f"{READINGS[primary]} ({READING_TEXT[primary]})",
        "table2": table2,
        "quick": quick,
        "seed": seed,
        "settings": {
            "controller_model": "diagonal of M in world-aligned coordinates (section IV)",
            "controller_params": {c: _controller_params(c) for c in CONTROLLERS},
            "velocity_source": "true plant velocity (the paper names no velocity noise)",
            "friction": "mu = 0.5, true circular cone in the plant; the QP's pyramids inscribed"
            f" in (1 - {PAPER_CONE_MARGIN}) mu (the paper's mu in the allocation)",
            "control_rate_hz": 500,
            "dt_s": 0.002,
        },
        "runs": main["runs"],
        "fault": main["fault"],
        "timing": timing,
        "crawl": crawl,
        "claims": main["claims"],
        "claims_qp": main["claims_qp"],
        "claims_full_m": main["claims_full_m"],
        "claims_full_m_qp": main["claims_full_m_qp"],
        "readings": by_reading,
        "claim_map": {r: cm.as_dict() for r, cm in claim_maps.items()},
        "mujoco": plant_metrics(plant_results, quick),
        "model_coupling": coupling,
        "paper": {"values": PAPER, "fault": PAPER_FAULT, "push_forces": PAPER_PUSH_FORCES},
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
        files.extend(_figures(out, logs[primary], metrics))
        if "published" in readings and primary != "published":
            files.extend(_virtual_force_figures(out, logs["published"], "published"))
    if crawl.get("figure"):
        files.append(out / str(crawl["figure"]))
    metrics["wall_time_s"] = time.perf_counter() - t_start
    metrics_path = out / "metrics.json"
    atomic_write(metrics_path, json.dumps(metrics, indent=2, default=_json_default).encode())
    report_path = out / "report.md"
    report = render_report(metrics) + render_mujoco_section(metrics["mujoco"])
    if claim_maps:
        for r, cm in claim_maps.items():
            report += "\n" + render_markdown(cm, reading=f"{r} reading, robot `{READINGS[r]}`")
            files.extend(cm.files)
    atomic_write(report_path, report.encode())
    all_logs = sorted(p for r in readings for p in logs[r].values())
    all_logs += [Path(p) for _, p in plant_jobs]
    files = [metrics_path, report_path, *files, *all_logs]
    return ReproduceResult(out, metrics, time.perf_counter() - t_start, files)


def _json_default(x: object) -> object:
    if hasattr(x, "tolist"):
        return x.tolist()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    raise TypeError(f"not JSON-serializable: {type(x).__name__}")


def _figures(out: Path, logs: Mapping[str, Path], metrics: Mapping[str, Any]) -> list[Path]:
    """The Fig. 4–7 analogues."""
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


def _virtual_force_figures(out: Path, logs: Mapping[str, Path], reading: str) -> list[Path]:
    """Fig. 6 analogues of one more reading (``fig6_virtual_forces_<alloc>_<reading>.png``)."""
    try:
        import vffasa.viz.plots as plots
    except (ImportError, VFFASAError):
        return []
    written: list[Path] = []
    for a in ALLOCATORS:
        path = logs.get(f"vf-fasa/{a}/low")
        if path is None or not path.is_file():
            continue
        run = Run.load(path)
        if run.t.size:
            written.append(
                plots.plot_virtual_forces(run, out / f"fig6_virtual_forces_{a}_{reading}.png")
            )
    return written


# ------------------------------------------------------------------ report
