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
* the crawl (section V.C), the plant comparison on ``crocodile-full`` (rigid vs MuJoCo,
  :mod:`vffasa.reproduce_mujoco`) and the claim map (:mod:`vffasa.claim_map`: its compact slice
  and MuJoCo row, or with ``full`` the whole grid under each reading);
* a timing pass (Table III): each controller with each allocator on the 4-s ``paper`` scenario,
  serially, after every other run (a step timed beside another run includes its preemptions);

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

Every section's runs are one job list (:mod:`vffasa.reproduce_jobs`): a run two sections ask for
runs once, the most expensive runs start first, and each figure is drawn in the pool as soon as
its runs are done; ``metrics["schedule"]`` and the report's last section account for the time.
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
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from vffasa.claim_map import (
    COMPACT,
    FULL,
    MUJOCO_COMPACT,
    MUJOCO_FULL,
    ClaimGrid,
    ClaimMapResult,
    finish_claim_map,
    open_claim_map,
    render_markdown,
    write_figure,
)
from vffasa.claims import CLAIMS, judge_claims
from vffasa.controllers import CONTROLLERS as CONTROLLER_REGISTRY
from vffasa.controllers import make_controller
from vffasa.errors import (
    ArgumentRangeError,
    ConfigurationError,
    PhysicalInertiaWarning,
)
from vffasa.experiment import RunSpec, build_robot, execute
from vffasa.limits import check_seed
from vffasa.metrics import fault_reduction, step_time_stats
from vffasa.progress import ProgressBar
from vffasa.reproduce_crawl import crawl_reproduction
from vffasa.reproduce_figures import Figure, figure_list, ready_figures
from vffasa.reproduce_jobs import (
    BranchedRuns,
    Job,
    JobResult,
    add_claim_jobs,
    add_job,
    estimate_cost,
    run_job,
    run_jobs,
    share_key,
)
from vffasa.reproduce_mujoco import plant_log_path, plant_metrics, plant_specs, run_plant_job
from vffasa.reproduce_mujoco import render_plant_section as render_mujoco_section
from vffasa.robots import load as load_robot
from vffasa.sim.log import atomic_write, check_writable_directory, package_versions
from vffasa.sweep import SweepSession, flatten_metrics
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
from vffasa.reproduce_report import claim_reasons, render_report, render_schedule
from vffasa.reproduce_setup import (
    ALLOCATORS,
    CONTROLLERS,
    FULL_M,
    NOISES,
    OBSERVER,
    PAPER,
    PAPER_CONE_MARGIN,
    PAPER_CONTROLLER_PARAMS,
    PAPER_FAULT,
    PAPER_PUSH,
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


def _paper_spec(
    controller: str,
    allocator: str,
    scenario: str,
    noise: str,
    seed: int,
    robot: str,
    params: Mapping[str, Any],
    label: str = "",
) -> RunSpec:
    """A run of the reproduction: the paper's QP cone (margin 0) and its literal 100-N push."""
    return RunSpec(
        controller,
        allocator,
        scenario,
        noise,
        seed,
        robot=robot,
        controller_params=dict(params),
        label=label,
        cone_margin=PAPER_CONE_MARGIN,
        push_force=PAPER_PUSH,
    )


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
                specs.append(_paper_spec(c, a, "paper", n, seed, robot, params))
    if not quick:  # our library default beside the paper's controller model
        full: dict[str, Any] = {} if poles is None else {"poles": poles}
        for a in ALLOCATORS:
            for n in noises:
                specs.append(_paper_spec("vf-fasa", a, "paper", n, seed, robot, full, FULL_M))
        # The paper's controller model with the momentum observer (its default bandwidth).
        observed = {**_controller_params("vf-fasa"), "observer": "momentum"}
        if poles is not None:
            observed["poles"] = poles
        for a in ALLOCATORS:
            for n in noises:
                specs.append(_paper_spec("vf-fasa", a, "paper", n, seed, robot, observed, OBSERVER))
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
                specs.append(_paper_spec("vf-fasa", a, sc, "low", seed, robot, params, label))
    return specs


def _run_job(spec: RunSpec, log_path: str | None) -> tuple[RunSpec, dict[str, Any]]:
    run, metrics = execute(spec, log_path)
    metrics["extras"] = run_extras(run)
    return spec, metrics


_cost = estimate_cost

#: Key of the claim map's MuJoCo row in ``metrics["claim_map"]`` (beside the readings' maps).
MUJOCO_MAP = "mujoco"
#: Metrics a section adds to a run's (:func:`_run_job`, :func:`run_plant_job`); a claim map's
#: rows leave them out, so a row is the same whichever section's job ran it.
_SECTION_EXTRAS = frozenset(
    {
        "extras",
        "wall_s",
        "cpu_s",
        "relaxed_pct",
        "weight_ratio",
        "max_slip_mm",
        "leg_share_pct",
        "plant",
        "log",
    }
)
#: The sections of the job, in the order their runs are asked for (a shared run counts for the
#: first section that asked for it).
SECTIONS = ("main", "plant", "crawl", "claim", "figure")


def _run_claim_job(spec: RunSpec) -> tuple[RunSpec, dict[str, Any]]:
    """A claim-map run that no other section needs: no log, the run's metrics only."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        _, metrics = execute(spec)
    return spec, metrics


def _failed(res: JobResult) -> dict[str, Any]:
    """A run whose job raised: status "failed" and the exception."""
    return {"status": "failed", "message": res.error}


def _claim_row(metrics: Mapping[str, Any], res: JobResult, spec: RunSpec) -> dict[str, Any]:
    """The sweep row of a claim-map run (as :func:`vffasa.sweep.execute_task` makes it)."""
    row = flatten_metrics({k: v for k, v in metrics.items() if k not in _SECTION_EXTRAS})
    row.setdefault("status", "ok")
    row.setdefault("message", "")
    wall = res.value.wall_s(spec) if isinstance(res.value, BranchedRuns) else res.wall_s
    return {**row, "attempts": 1, "wall_time_s": wall, "worker": res.worker}


class _SectionLedger:
    """Runs, executed jobs and CPU time per section of the job (``metrics["schedule"]``)."""

    def __init__(self) -> None:
        self.asked: dict[str, int] = dict.fromkeys(SECTIONS, 0)
        self.executed: dict[str, int] = dict.fromkeys(SECTIONS, 0)
        self.cpu_s: dict[str, float] = dict.fromkeys(SECTIONS, 0.0)
        self.shared = 0

    def add(self, job: Job, res: JobResult) -> None:
        owner = job.consumers[0][0]
        self.executed[owner] += job.runs  # a branched group executes several runs
        self.cpu_s[owner] += res.cpu_s
        for consumer in job.consumers:
            self.asked[consumer[0]] += 1
        self.shared += len(job.consumers) - job.runs

    def as_dict(self) -> dict[str, Any]:
        return {
            name: {
                "runs": self.asked[name],
                "executed": self.executed[name],
                "shared_from_earlier_sections": self.asked[name] - self.executed[name],
                "cpu_s": self.cpu_s[name],
            }
            for name in SECTIONS
        } | {"shared_runs": self.shared}


def _timing_pass(
    quick: bool,
    seed: int,
    progress: ProgressBar | None,
    robot: str,
    jobs: dict[str, Job],
    on_result: Callable[[Job, JobResult], Any],
) -> tuple[dict[str, Any], dict[str, float], list[Job]]:
    """Table III: each controller × allocator on the 4-s ``paper`` run, serially, in this process.

    Run before the pool starts, with nothing else of the job beside it: a step time measured while
    another run computes beside it includes the other run's preemptions (on the shared 2-core
    Xeon here a VF-FASA + QP run timed inside the pool had a mean step of 358 µs and a p99 of
    8.7 ms, the same run alone 100 µs and 0.77 ms; the medians agree). These runs are the main
    grid's own: a run found in ``jobs`` is taken out of it, run here and handed to ``on_result``
    like a pool result, so it runs once and serves its sections.

    Returns:
        The step-time statistics by "controller/allocator", the pass's ``wall_s``, ``cpu_s``
        and ``runs``, and the follow-up jobs ``on_result`` returned (figures now drawable).
    """
    out: dict[str, Any] = {}
    follow: list[Job] = []
    c0, t0 = time.process_time(), time.perf_counter()
    controllers = ("vf-fasa", "mf-pd") if quick else CONTROLLERS
    for c in controllers:
        for a in ALLOCATORS:
            spec = _paper_spec(c, a, "paper", "low", seed, robot, _controller_params(c))
            stats = None
            job = jobs.pop(share_key(spec), None)
            if job is not None:
                res = run_job(job)
                follow.extend(on_result(job, res) or ())
                if res.error is None:
                    stats = res.value[1].get("step_time")
            if stats is None:  # not a main-grid run, or it failed: run it for its step times
                run, _ = execute(spec)
                stats = step_time_stats(run["step_time"])
            out[f"{c}/{a}"] = stats
            if progress is not None:
                progress.update(1, f"timing {c}/{a}")
    cost = {
        "wall_s": time.perf_counter() - t0,
        "cpu_s": time.process_time() - c0,
        "runs": float(len(controllers) * len(ALLOCATORS)),
    }
    return out, cost, follow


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
    jobs_main: list[tuple[str, RunSpec]] = []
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
            jobs_main.append((reading, spec))
    plant_jobs = [(s, str(plant_log_path(out, s))) for s in plant_specs(quick, seed)]
    workers = workers or min(os.cpu_count() or 1, 4)

    results: dict[str, dict[str, dict[str, Any]]] = {r: {} for r in readings}
    logs: dict[str, dict[str, Path]] = {r: {} for r in readings}

    def log_file(reading: str, key: str) -> Path:
        folder = out / "runs" if reading == primary else out / "runs" / reading
        return folder / (key.replace("/", "_") + ".npz")

    def log_path(reading: str, spec: RunSpec) -> Path:
        path = log_file(reading, spec.key)
        path.parent.mkdir(parents=True, exist_ok=True)
        return path

    # Every section's runs as one job list: a run two sections ask for runs once. The sections
    # that need a run's log (main grid, plant comparison) ask first, so their job runs it.
    jobs: dict[str, Job] = {}
    logs_of = {(r, s.key): log_path(r, s) for r, s in jobs_main}
    for r, s in jobs_main:
        add_job(jobs, share_key(s), ("main", r, s), _run_job, (s, str(logs_of[r, s.key])), _cost(s))
    for s, path in plant_jobs:
        add_job(jobs, share_key(s), ("plant", "", s), run_plant_job, (s, path), _cost(s))
    crawl_spec = RunSpec("vf-fasa", "qp", "crawl", "low", cycles=1 if quick else 3)
    add_job(
        jobs,
        "crawl-section",
        ("crawl", "", crawl_spec),
        crawl_reproduction,
        (str(out), quick),
        _cost(crawl_spec),
    )
    n_timing = (2 if quick else len(CONTROLLERS)) * len(ALLOCATORS)
    maps: dict[str, tuple[ClaimGrid, Path]] = {}
    if not quick:  # the compact slice on the first reading; --full: the whole grid on each
        for r in readings if full else readings[:1]:
            folder = out / "claim-map" if r == primary else out / "claim-map" / r
            maps[r] = (replace(FULL if full else COMPACT, robot=READINGS[r]), folder)
        maps[MUJOCO_MAP] = (MUJOCO_FULL if full else MUJOCO_COMPACT, out / "claim-map" / "mujoco")
    sessions: dict[str, SweepSession] = {}
    claim_requests: list[tuple[tuple[str, str, RunSpec, int], RunSpec]] = []
    try:
        for name, (grid, folder) in maps.items():
            sessions[name] = session = open_claim_map(grid, folder, progress=False)
            claim_requests += [(("claim", name, s, index), s) for index, s in session.tasks]
        # The map's runs that share a prefix (pushes, fault runs) as branched groups.
        add_claim_jobs(jobs, claim_requests, _run_claim_job)
        expected = {(r, s.key) for r, s in jobs_main}
        waiting: list[Figure] = []
        if figures:  # each drawn in the pool as soon as the runs it shows are in
            for fig in figure_list(out, primary, readings, log_file):
                fig.needs &= expected
                if fig.needs:
                    waiting.append(fig)
        figure_files: list[Path] = []
        figure_errors: list[str] = []
        bar = ProgressBar(
            sum(len(j.consumers) for j in jobs.values()) + len(waiting) + n_timing,
            "reproduce",
            enabled=progress,
        )
        crawl: dict[str, Any] = {}
        plant_results: list[tuple[RunSpec, dict[str, Any]]] = []
        sections = _SectionLedger()

        def on_result(job: Job, res: JobResult) -> list[Job]:
            nonlocal crawl
            sections.add(job, res)
            for consumer in job.consumers:
                kind, name, spec = consumer[:3]
                if kind == "figure":
                    if res.error is None:
                        figure_files.extend(Path(f) for f in res.value)
                    else:
                        figure_errors.append(f"{Path(spec).name}: {res.error}")
                    bar.update(1, f"figure {Path(spec).name}")
                    continue
                if kind == "crawl":
                    crawl = res.value if res.error is None else _failed(res)
                    bar.update(1, "crawl")
                    continue
                if res.error is not None:
                    metrics = _failed(res)
                elif isinstance(res.value, BranchedRuns):  # a branched group: this run's part
                    metrics = res.value.metrics(spec)
                else:
                    metrics = dict(res.value[1])
                if kind == "main":
                    results[name][spec.key] = metrics
                    logs[name][spec.key] = log_path(name, spec)
                    label = spec.key if name == primary else f"{name}: {spec.key}"
                elif kind == "plant":
                    plant_results.append((spec, metrics))
                    label = f"{spec.plant}: {spec.key}"
                else:
                    sessions[name].add(consumer[3], _claim_row(metrics, res, spec))
                    label = f"claim map ({name}): {spec.key}"
                bar.update(1, label)
                if on_progress:
                    on_progress(label)
            return ready_figures(waiting, results, primary)

        # Table III alone, before the pool: a step time is only clean with nothing beside it.
        timing, timing_cost, follow = _timing_pass(
            quick, seed, bar, READINGS[primary], jobs, on_result
        )
        schedule = run_jobs([*jobs.values(), *follow], workers, on_result)
    except BaseException:
        for session in sessions.values():
            session.close(plots=False)  # keeps every finished row: --full resumes from them
        raise
    claim_maps: dict[str, ClaimMapResult] = {}
    for name, (grid, _folder) in maps.items():
        claim_maps[name] = finish_claim_map(
            grid,
            sessions[name],
            wall_time_s=schedule["wall_s"],
            figure=name not in (primary, MUJOCO_MAP),
        )
    if primary in claim_maps and figures:  # the MuJoCo row drawn under the first reading's map
        png = write_figure(
            claim_maps[primary], maps[primary][1] / "claim_map.png", also=[claim_maps[MUJOCO_MAP]]
        )
        if png is not None:
            claim_maps[primary].files.append(png)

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
        "schedule": {
            **schedule,
            "workers": workers,
            "sections": sections.as_dict(),
            "timing_pass": timing_cost,
        },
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
    files: list[Path] = sorted(figure_files)
    if figure_errors:
        metrics["figure_errors"] = figure_errors
        warnings.warn(
            "reproduce: figures not drawn: " + "; ".join(figure_errors),
            RuntimeWarning,
            stacklevel=2,
        )
    if crawl.get("figure"):
        files.append(out / str(crawl["figure"]))
    metrics["wall_time_s"] = time.perf_counter() - t_start
    metrics["schedule"]["total_wall_s"] = metrics["wall_time_s"]
    metrics_path = out / "metrics.json"
    atomic_write(metrics_path, json.dumps(metrics, indent=2, default=_json_default).encode())
    report_path = out / "report.md"
    report = render_report(metrics) + render_mujoco_section(metrics["mujoco"])
    if claim_maps:
        for r, cm in claim_maps.items():
            reading = (
                f"MuJoCo plant, robot `{cm.grid.robot}`"
                if r == MUJOCO_MAP
                else f"{r} reading, robot `{READINGS[r]}`"
            )
            report += "\n" + render_markdown(cm, reading=reading)
            files.extend(cm.files)
    report += "\n" + render_schedule(metrics["schedule"])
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
