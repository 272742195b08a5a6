"""``vffasa bench``: the paper's Table III on this machine, the floor under it, and scaling.

The paper (Table III) gives the mean control step time of each controller in MATLAB on an
i7-9700: MF-PD 0.207 ms, DC-PD 3.135 ms, VF-MPC 808.5 ms, VF-FASA 3.143 ms. Here each controller
runs the ``paper`` scenario in the closed loop (:func:`vffasa.sim.simulate`) with the QP and with
the pseudoinverse allocator, and the simulator's own ``step_time`` is used: the wall time of the
full control step, measured state in → foot forces and torso torques out (``Robot.dynamics``,
``Controller.virtual_force``, ``Allocator.allocate``), after 10 warm-up steps as in the paper.

Also measured in the same process:

* **floor** — the bare library calls one VF-FASA + QP step needs, on the same run's states: the
  Pinocchio pass (``computeAllTerms`` and the SO(3) ``log3`` of the error) and one warm ProxSuite
  update + solve of that step's QP (eq. 31) on a bare workspace, with no Python around them. Our
  step's median over the floor's median is ``ratio_to_floor`` (below 1 is possible: the allocator
  skips ProxSuite when the closed form already meets every limit, which is exact). Also:
  ``ratio_solved_to_floor`` (the median of the steps the QP solved exactly), ``ratio_p99_to_floor``
  (the QP step's p99 over the floor's median) and ``ratio_pinv_to_closed_form_floor`` (the
  pseudoinverse step over Pinocchio + the LAPACK solve it makes).
* **replay** — every controller's :class:`vffasa.ControlStep` (with the QP) replayed on its run's
  logged (true) states, timed in wall and thread CPU time, to tell this code's tail from other
  processes' preemption (``replay_cpu_max_us`` per controller; ``replay`` in full for VF-FASA).
  VF-FASA's replay runs 5 times (once with ``quick``), each pass on a fresh step doing the same
  computations, and ``replay.cpu_best_p99_us`` is the p99 of each step's least CPU time over the
  passes: what the step costs with the machine's other load taken out, since that load only
  adds. ``ratio_replay_p99_to_floor`` is it over the floor's median, beside the closed loop's
  single-pass ``ratio_p99_to_floor``.
* **real-time factor** — simulated time over wall time of the whole VF-FASA + QP run (plant,
  noise, logging included), and where that wall time goes.
* **observer** (``observer="momentum"``, ``vffasa bench --observer momentum``) — VF-FASA and
  DC-PD run with the disturbance observer (their step times include its update), and the
  observer's ``update`` alone is timed on every logged tick of the VF-FASA + QP run, in the same
  loop as the floor (so both see the same machine load): ``observer.update_median_us`` and
  ``observer.ratio_to_floor`` = that median over the floor's median (issue 17's target: < 0.2),
  for the bench's full controller model and, beside it, the paper's diagonal model.
* **scaling** — the VF-FASA + QP step on :func:`vffasa.segmented.segmented` robots with
  n_torso ∈ {2, 4, 8, 16, 32}, and the exponent of a log-log least-squares fit.

The scripts in ``benchmarks/`` call :func:`run_bench`.
"""

from __future__ import annotations

import importlib.metadata as md
import math
import os
import platform
import time
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np
import pinocchio as pin
from scipy.linalg import lapack

from vffasa import robots
from vffasa._proxsuite import proxsuite
from vffasa.allocation import make_allocator, mapping_matrix
from vffasa.control_step import ControlStep
from vffasa.controllers import make_controller
from vffasa.errors import ObserverError, PhysicalInertiaWarning, UnknownNameError
from vffasa.measurement import Contacts, MeasuredState
from vffasa.metrics import step_time_stats
from vffasa.observers import (
    DEFAULT_BANDWIDTH,
    OBSERVERS,
    ForceLimits,
    MomentumObserver,
    make_observer,
)
from vffasa.paper import STEP_MEAN_MS, VFFASA_WITHIN_4MS_PCT
from vffasa.segmented import segmented
from vffasa.sim import make_scenario, simulate

__all__ = [
    "CONTROLLER_ORDER",
    "PAPER_MEAN_MS",
    "SCALING_SIZES",
    "fit_exponent",
    "machine_info",
    "machine_line",
    "run_bench",
]

#: The controllers that take a disturbance observer (``observer=``).
OBSERVED = ("vf-fasa", "dc-pd")
#: Issue 17's target: the observer's update under this share of the floor's median.
OBSERVER_TARGET_RATIO = 0.2

#: Table III (:mod:`vffasa.paper`): mean step time [ms] (MATLAB, i7-9700), and the share of
#: VF-FASA's cycles within 250 Hz (4 ms) [%].
PAPER_MEAN_MS = STEP_MEAN_MS
PAPER_VFFASA_WITHIN_4MS = VFFASA_WITHIN_4MS_PCT
CONTROLLER_ORDER: tuple[str, ...] = ("vf-fasa", "mf-pd", "dc-pd", "vf-mpc")
SCALING_SIZES: tuple[int, ...] = (2, 4, 8, 16, 32)
WARMUP = 10


def machine_info() -> dict[str, Any]:
    """CPU, core count, load average, OS, Python and library versions."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    versions: dict[str, str] = {}

    for dist in ("pin", "proxsuite", "numpy", "scipy", "vffasa"):
        try:
            versions[dist] = md.version(dist)
        except md.PackageNotFoundError:
            versions[dist] = "not installed"
    try:
        load = [round(x, 2) for x in os.getloadavg()]
    except OSError:
        load = []
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "load_average": load,  # other work on the machine inflates the tails
        "platform": platform.platform(),
        "python": platform.python_version(),
        "versions": versions,
    }


def machine_line(m: dict[str, Any]) -> str:
    """One line naming the machine of :func:`machine_info` (CPU, cores, load, versions)."""
    return (
        f"machine: {m['cpu']} ({m['cores']} cores, load {m['load_average']}), "
        f"Python {m['python']}, " + ", ".join(f"{k} {v}" for k, v in m["versions"].items())
    )


def fit_exponent(sizes: list[int] | np.ndarray, times: list[float] | np.ndarray) -> float:
    """Slope of the least-squares line through (log n, log t): t ∝ n^exponent."""
    x = np.log(np.asarray(sizes, dtype=float))
    y = np.log(np.asarray(times, dtype=float))
    return float(np.polyfit(x, y, 1)[0])


def _stats(step_time: np.ndarray) -> dict[str, float]:
    return step_time_stats(step_time, warmup=WARMUP)


def _controller_params(controller: str, observer: str, bandwidth: float | None) -> dict[str, Any]:
    if observer == "none" or controller not in OBSERVED:
        return {}
    params: dict[str, Any] = {"observer": observer}
    if bandwidth is not None:
        params["observer_bandwidth"] = bandwidth
    return params


def _run(
    robot: Any,
    controller: str,
    allocator: str,
    scenario: Any,
    noise: str,
    seed: int,
    observer: str = "none",
    bandwidth: float | None = None,
):
    ctrl = make_controller(controller, robot, **_controller_params(controller, observer, bandwidth))
    alloc = make_allocator(allocator, robot)
    if ctrl.observer is not None:  # bounded by what this allocator can produce
        ctrl.observer.limits = ForceLimits.of(alloc, mu=0.5)
    t0 = time.perf_counter()
    run = simulate(robot, ctrl, alloc, scenario, noise=noise, seed=seed)
    return run, time.perf_counter() - t0, alloc


def _floor(
    robot: Any, run: Any, alloc: Any, observers: dict[str, MomentumObserver] | None = None
) -> dict[str, Any]:
    """Bare library time of the run's control steps (medians, µs).

    On every full-stance control step whose allocation was SOLVED (feasible: the QP's answer is
    the exact one), from the logged state: the Pinocchio pass (``computeAllTerms``) and the
    SO(3) error (``log3``); the LAPACK Cholesky solve of eq. (37) (``dposv``, what the exact
    closed-form shortcut costs); and a warm ProxSuite update + solve of that step's QP on a bare
    workspace. Infeasible steps are left out: warm-starting a bare workspace through them costs
    milliseconds (a known ProxSuite trap), which would flatter the ratio.
    """
    a = run.arrays
    solved = run.metadata["status_codes"].index("solved")
    finite = np.flatnonzero(np.isfinite(a["step_time"]))
    eligible = set(np.flatnonzero(np.isfinite(a["step_time"]) & (a["status"] == solved))[WARMUP:])
    stance_all = a["stance"]
    feet = robot.foot_names
    model, data = robot.model, robot.data
    clock = time.perf_counter
    states: list[tuple[np.ndarray, ...]] = []
    observed: list[tuple[Any, np.ndarray]] = []  # (dynamics, B̂u commanded) for the observers
    for k in finite:
        floor_tick = k in eligible and stance_all[k].all()  # the bare QP is for the full stance
        if not (floor_tick or observers):
            continue
        q, v = a["q"][k], a["v"][k]
        mask = stance_all[k]
        dyn = robot.dynamics(
            q, v, [f for f, s in zip(feet, mask, strict=True) if s], a["anchors"][k][mask]
        )
        B = mapping_matrix(dyn)
        if observers:
            u = np.concatenate([a["forces_cmd"][k][mask].ravel(), a["torques_cmd"][k]])
            observed.append((dyn, B @ u))
        if floor_tick:
            states.append((q, v, dyn.rotation, B, np.ascontiguousarray(B.T), a["u_hat"][k]))
    nan = {"floor_us": math.nan, "pinocchio_us": math.nan, "proxsuite_us": math.nan}
    if not states:
        return {**nan, "lapack_us": math.nan, "floor_closed_form_us": math.nan, "steps": 0}
    C, lo, hi = alloc.problem_rows(tuple(feet), robot.nv)
    P = proxsuite.proxqp
    n = states[0][3].shape[1]

    def fresh() -> Any:
        qp = P.dense.QP(n, robot.nv, C.shape[0], False, P.dense.HessianType.Diagonal)
        qp.settings.eps_abs = alloc.eps_abs
        qp.settings.eps_rel = 0.0
        qp.settings.max_iter = alloc.max_iter
        qp.settings.max_iter_in = alloc.max_iter_in
        qp.settings.verbose = False
        qp.settings.initial_guess = P.InitialGuess.NO_INITIAL_GUESS
        qp.init(np.eye(n), g0, states[0][3], states[0][5], C, lo, hi)
        qp.solve()
        qp.settings.initial_guess = P.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
        return qp

    g0 = np.zeros(n)
    qp = fresh()
    ok = P.QPSolverOutput.PROXQP_SOLVED
    rd = np.eye(3)
    dposv = lapack.dposv
    t_pin = np.empty(len(states))
    t_la = np.empty(len(states))
    t_qp = np.empty(len(states))
    for i, (q, v, R, B, Bt, u_hat) in enumerate(states):
        t0 = clock()
        pin.computeAllTerms(model, data, q, v)
        pin.log3(R @ rd)
        t1 = clock()
        dposv(B @ Bt, u_hat, lower=1, overwrite_a=1)
        t2 = clock()
        qp.update(g=g0, A=B, b=u_hat, update_preconditioner=False)
        qp.solve()
        t3 = clock()
        t_pin[i], t_la[i], t_qp[i] = t1 - t0, t2 - t1, t3 - t2
        if qp.results.info.status != ok:
            qp = fresh()  # as the allocator does: never warm-start through a failure
    # Right after the floor, on the run's ticks in order (the floor's own loop is left as it was).
    obs_list = list((observers or {}).items())
    t_obs = np.full((len(obs_list), len(observed)), np.nan)
    for c, (_, o) in enumerate(obs_list):
        o.reset()
        prev: np.ndarray | None = None
        for tick, (dyn, delivered) in enumerate(observed):
            t0 = clock()
            o.update(dyn, prev, 0.002)
            t_obs[c, tick] = clock() - t0
            prev = delivered
    us = 1e6
    out: dict[str, Any] = {
        "floor_us": float(np.median(t_pin + t_qp) * us),
        "pinocchio_us": float(np.median(t_pin) * us),
        "proxsuite_us": float(np.median(t_qp) * us),
        "lapack_us": float(np.median(t_la) * us),
        "floor_closed_form_us": float(np.median(t_pin + t_la) * us),
        "steps": len(states),
    }
    if observers:
        # The first update of each pass only initializes: leave it and the warm-up out.
        out["observer_us"] = {
            label: t_obs[c, 1 + WARMUP :] * us for c, (label, _) in enumerate(obs_list)
        }
    return out


def _replay(
    robot: Any,
    run: Any,
    scenario: Any,
    controller: str = "vf-fasa",
    params: dict[str, Any] | None = None,
    passes: int = 1,
) -> dict[str, float]:
    """The control step (``controller`` + QP) replayed on a run's logged states, wall and CPU time.

    Each logged control tick is fed to a fresh :class:`vffasa.ControlStep` as a driver would
    (:class:`vffasa.MeasuredState`, :class:`vffasa.Contacts` at the logged foot points). A step
    whose wall time exceeds its own thread's CPU time by more than 0.5 ms was preempted (another
    process got the core: with 4 ms scheduler ticks a preempted step shows ~4 ms). The CPU-time
    tail is what this code costs; the wall-time tail includes the machine's other load.

    With ``passes`` > 1 the whole replay runs that many times, each on a fresh step (the same
    computations, warm starts included), and ``cpu_best_*`` are the statistics of each step's
    least CPU time over the passes: on a shared machine other load only adds to a step, and a
    single pass's p99 is mostly that load (the first pass gives the other figures).
    """
    a = run.arrays
    feet = robot.foot_names
    ticks = np.flatnonzero(np.isfinite(a["step_time"]))
    reference = scenario.reference_function(robot)
    inputs = []
    for k in ticks:
        mask = a["stance"][k]
        contacts = Contacts.flat(
            [f for f, s in zip(feet, mask, strict=True) if s], a["anchors"][k][mask]
        )
        state = MeasuredState.from_arrays(a["q"][k], a["v"][k], robot.torso_joints)
        inputs.append((state, contacts, reference(float(a["t"][k]))))
    wall = np.empty(ticks.size)
    cpu = np.empty(ticks.size)
    best = np.full(ticks.size, np.inf)
    clock, cpu_clock = time.perf_counter, time.thread_time
    for n in range(max(1, int(passes))):
        alloc = make_allocator("qp", robot)
        ctrl = make_controller(controller, robot, **(params or {}))
        if ctrl.observer is not None:
            ctrl.observer.limits = ForceLimits.of(alloc, mu=0.5)
        step = ControlStep(robot, ctrl, alloc)
        for i, (state, contacts, ref) in enumerate(inputs):
            c0, t0 = cpu_clock(), clock()
            step(state, contacts, ref)
            t1, c1 = clock(), cpu_clock()
            if n == 0:
                wall[i], cpu[i] = t1 - t0, c1 - c0
            best[i] = min(best[i], c1 - c0)
    wall, cpu, best = wall[WARMUP:] * 1e6, cpu[WARMUP:] * 1e6, best[WARMUP:] * 1e6
    return {
        "wall_median_us": float(np.median(wall)),
        "wall_p99_us": float(np.percentile(wall, 99)),
        "cpu_median_us": float(np.median(cpu)),
        "cpu_p99_us": float(np.percentile(cpu, 99)),
        "cpu_max_us": float(np.max(cpu)),
        "cpu_within_1ms_pct": float(100.0 * np.mean(cpu <= 1000.0)),
        "preempted_pct": float(100.0 * np.mean(wall - cpu > 500.0)),
        "passes": int(max(1, int(passes))),
        "cpu_best_median_us": float(np.median(best)),
        "cpu_best_p99_us": float(np.percentile(best, 99)),
        "cpu_best_max_us": float(np.max(best)),
        "steps": int(wall.size),
    }


def run_bench(
    quick: bool = False,
    noise: str = "low",
    seed: int = 0,
    progress: Callable[[str], None] | None = None,
    sizes: tuple[int, ...] = SCALING_SIZES,
    *,
    robot_name: str = "crocodile",
    observer: str = "none",
    observer_bandwidth: float | None = None,
) -> dict[str, Any]:
    """Measure everything ``vffasa bench`` reports.

    Args:
        quick: Short runs (0.5 s of the scenario, 0.2 s for scaling) for smoke tests.
        noise: Noise level of the runs ("none", "low", "high").
        seed: Noise seed.
        progress: Called with a short label after each measurement.
        sizes: Torso sizes of the scaling runs.
        robot_name: The built-in robot of the Table III runs (default the paper's model,
            ``crocodile``; ``crocodile-published`` is Table II as printed).
        observer: "none" (default) or "momentum": VF-FASA and DC-PD run with the disturbance
            observer, and its update is timed against the floor (``results["observer"]``).
        observer_bandwidth: The observer's K [1/s] (default
            :data:`vffasa.observers.DEFAULT_BANDWIDTH`).

    Raises:
        UnknownNameError: An unknown observer name.
        ObserverError: A bad bandwidth, or a bandwidth without an observer.

    Returns:
        A JSON-serializable dict (see the module docstring and ``vffasa bench --json``).
    """
    note = progress or (lambda _label: None)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PhysicalInertiaWarning)
        robot = robots.load(robot_name)
    if observer not in OBSERVERS:
        raise UnknownNameError("observer", observer, OBSERVERS)
    if observer == "none" and observer_bandwidth is not None:
        raise ObserverError("an observer bandwidth needs an observer (observer='momentum')")
    make_observer(observer, robot, observer_bandwidth)  # a bad bandwidth fails before any run
    duration = 0.5 if quick else None
    scenario = make_scenario("paper", robot, duration)
    table: dict[str, dict[str, Any]] = {}
    results: dict[str, Any] = {"controllers": {}, "pinv": {}}
    realtime: dict[str, float] = {}
    floor: dict[str, Any] = {}
    for name in CONTROLLER_ORDER:
        for allocator in ("qp", "pinv"):
            run, wall, alloc = _run(
                robot, name, allocator, scenario, noise, seed, observer, observer_bandwidth
            )
            st = run.arrays["step_time"]
            row: dict[str, Any] = dict(_stats(st))
            row["status"] = run.status
            params = run.metadata["controller"]  # what the run's controller actually had
            row["observer"] = (params.get("observer") or {}).get("name", "none")
            row["paper_mean_ms"] = PAPER_MEAN_MS[name]
            mean = row.get("mean_us", math.nan)
            row["speedup_vs_paper"] = PAPER_MEAN_MS[name] * 1e3 / mean if mean else math.nan
            codes = run.metadata["status_codes"]
            status = run.arrays["status"]
            row["allocation_status"] = {
                codes[i]: int(np.sum(status == i)) for i in range(len(codes)) if np.any(status == i)
            }
            if allocator == "qp":
                solved = st[status == codes.index("solved")]
                row["solved_median_us"] = (
                    float(np.median(solved[WARMUP:]) * 1e6) if solved.size else None
                )
                params = _controller_params(name, observer, observer_bandwidth)
                passes = 5 if name == "vf-fasa" and not quick else 1
                replay = _replay(robot, run, scenario, name, params, passes)
                row["replay_cpu_max_us"] = replay["cpu_max_us"]
                if name == "vf-fasa":
                    results["replay"] = replay
            results["controllers" if allocator == "qp" else "pinv"][name] = row
            table[f"{name}/{allocator}"] = row
            if name == "vf-fasa" and allocator == "qp":
                sim_time = float(run.arrays["t"][-1]) + 0.002 if run.arrays["t"].size else 0.0
                control = float(np.nansum(st))
                realtime = {
                    "realtime_factor": sim_time / wall,
                    "sim_time_s": sim_time,
                    "wall_s": wall,
                    "control_share_pct": 100.0 * control / wall,
                    "plant_and_loop_share_pct": 100.0 * (wall - control) / wall,
                }
                observers: dict[str, MomentumObserver] = {}
                for model in ("full", "diagonal") if observer != "none" else ():
                    o = make_observer(observer, robot, observer_bandwidth, ForceLimits.of(alloc))
                    assert o is not None  # observer != "none"
                    o.diagonal_inertia = model == "diagonal"
                    observers[model] = o
                floor = _floor(robot, run, alloc, observers or None)
            note(f"{name}/{allocator}")
    vf = results["controllers"]["vf-fasa"]
    times = floor.pop("observer_us", None)
    results["floor_us"] = floor["floor_us"]
    results["floor"] = floor
    if times is not None:
        results["observer"] = _observer_cost(observer, observer_bandwidth, times, floor)
    results["ratio_to_floor"] = vf["median_us"] / floor["floor_us"]
    results["ratio_solved_to_floor"] = (vf["solved_median_us"] or math.nan) / floor["floor_us"]
    results["ratio_p99_to_floor"] = vf["p99_us"] / floor["floor_us"]
    results["ratio_replay_p99_to_floor"] = results["replay"]["cpu_best_p99_us"] / floor["floor_us"]
    results["ratio_pinv_to_closed_form_floor"] = (
        results["pinv"]["vf-fasa"]["median_us"] / floor["floor_closed_form_us"]
    )
    results["ratio_to_closed_form_floor"] = vf["median_us"] / floor["floor_closed_form_us"]
    results["realtime_factor"] = realtime["realtime_factor"]
    results["realtime"] = realtime
    results["scaling"] = scaling(sizes, quick, noise, seed, note)
    results["settings"] = {
        "robot": robot_name,
        "scenario": "paper",
        "duration_s": scenario.duration,
        "noise": noise,
        "seed": seed,
        "warmup_steps": WARMUP,
        "quick": quick,
        "control_rate_hz": 500.0,
        "observer": observer,
    }
    results["machine"] = machine_info()
    return results


def _observer_cost(
    name: str, bandwidth: float | None, times: dict[str, np.ndarray], floor: dict[str, Any]
) -> dict[str, Any]:
    """The observer's update [µs] (full model: the bench's VF-FASA; diagonal: the paper's)."""
    full, diag = times["full"], times["diagonal"]
    median = float(np.median(full))
    return {
        "name": name,
        "bandwidth": DEFAULT_BANDWIDTH if bandwidth is None else bandwidth,
        "model": "full",
        "update_median_us": median,
        "update_mean_us": float(np.mean(full)),
        "update_p99_us": float(np.percentile(full, 99)),
        "ratio_to_floor": median / floor["floor_us"],
        "target_ratio": OBSERVER_TARGET_RATIO,
        "diagonal_update_median_us": float(np.median(diag)),
        "diagonal_ratio_to_floor": float(np.median(diag)) / floor["floor_us"],
        "steps": int(full.size),
    }


def scaling(
    sizes: tuple[int, ...],
    quick: bool,
    noise: str,
    seed: int,
    note: Callable[[str], None],
) -> dict[str, Any]:
    """VF-FASA + QP step time on segmented robots of each size, and the fitted exponent."""
    points = []
    for n in sizes:
        robot = segmented(n)
        scenario = make_scenario("paper", robot, 0.2 if quick else 1.2)
        run, _, _ = _run(robot, "vf-fasa", "qp", scenario, noise, seed)
        s = _stats(run.arrays["step_time"])
        points.append(
            {
                "n_torso": n,
                "nv": robot.nv,
                "median_us": s["median_us"],
                "mean_us": s["mean_us"],
                "p99_us": s["p99_us"],
                "status": run.status,
            }
        )
        note(f"segmented-{n}")
    exponent = fit_exponent([p["n_torso"] for p in points], [p["median_us"] for p in points])
    return {"points": points, "exponent": exponent, "fit": "log-log least squares on medians"}


def format_table(res: dict[str, Any]) -> str:
    """The human-readable report."""
    lines = [
        f"vffasa bench — paper scenario ({res['settings']['duration_s']:g} s, noise "
        f"{res['settings']['noise']}), full control step after {WARMUP} warm-up steps [µs]",
        "",
        f"{'controller':10s} {'alloc':5s} {'mean':>8s} {'std':>8s} {'median':>8s} {'p99':>8s} "
        f"{'max':>8s} {'≤4ms %':>7s} {'≤1ms %':>7s} {'paper ms':>9s} {'speed-up':>9s}",
    ]
    for group, alloc in (("controllers", "qp"), ("pinv", "pinv")):
        for name in CONTROLLER_ORDER:
            r = res[group][name]
            lines.append(
                f"{name:10s} {alloc:5s} {r['mean_us']:8.1f} {r['std_us']:8.1f} "
                f"{r['median_us']:8.1f} {r['p99_us']:8.1f} {r['max_us']:8.1f} "
                f"{r['within_4ms_pct']:7.2f} {r['within_1ms_pct']:7.2f} "
                f"{r['paper_mean_ms']:9.3f} {r['speedup_vs_paper']:8.0f}×"
            )
    f = res["floor"]
    rt = res["realtime"]
    lines += [
        "",
        f"floor (bare Pinocchio {f['pinocchio_us']:.1f} µs + ProxSuite warm solve "
        f"{f['proxsuite_us']:.1f} µs): {f['floor_us']:.1f} µs; VF-FASA + QP median / floor = "
        f"{res['ratio_to_floor']:.2f}",
        f"  QP-solved steps' median / floor = {res['ratio_solved_to_floor']:.2f}; "
        f"p99 / floor = {res['ratio_p99_to_floor']:.2f} (closed loop, one pass); replayed, each "
        f"step's least CPU time over {res['replay']['passes']} passes: p99 "
        f"{res['replay']['cpu_best_p99_us']:.1f} µs = "
        f"{res['ratio_replay_p99_to_floor']:.2f} × floor",
        f"closed-form floor (Pinocchio + LAPACK Cholesky {f['lapack_us']:.1f} µs, what a step "
        f"costs when the exact shortcut applies): {f['floor_closed_form_us']:.1f} µs; "
        f"QP median / that = {res['ratio_to_closed_form_floor']:.2f}, pseudoinverse median / "
        f"that = {res['ratio_pinv_to_closed_form_floor']:.2f}",
        "slowest step in thread CPU time (replay, QP): "
        + ", ".join(
            f"{n} {res['controllers'][n]['replay_cpu_max_us']:.0f} µs" for n in CONTROLLER_ORDER
        ),
        f"simulator real-time factor {rt['realtime_factor']:.2f} ({rt['sim_time_s']:.2f} s "
        f"simulated in {rt['wall_s']:.2f} s; control {rt['control_share_pct']:.0f} %, plant and "
        f"loop {rt['plant_and_loop_share_pct']:.0f} %)",
        f"replay of the VF-FASA + QP steps (true state): wall median "
        f"{res['replay']['wall_median_us']:.1f} / p99 {res['replay']['wall_p99_us']:.1f} µs, "
        f"CPU median {res['replay']['cpu_median_us']:.1f} / p99 {res['replay']['cpu_p99_us']:.1f}"
        f" / max {res['replay']['cpu_max_us']:.1f} µs, {res['replay']['preempted_pct']:.2f} % of "
        "steps preempted by other processes",
    ]
    if "observer" in res:
        o = res["observer"]
        lines += [
            f"observer ({o['name']}, K {o['bandwidth']:g} 1/s; VF-FASA and DC-PD above include "
            f"it): update median {o['update_median_us']:.1f} µs = {100 * o['ratio_to_floor']:.1f} "
            f"% of the floor (target < {100 * o['target_ratio']:.0f} %), p99 "
            f"{o['update_p99_us']:.1f} µs; with the paper's diagonal model "
            f"{o['diagonal_update_median_us']:.1f} µs = {100 * o['diagonal_ratio_to_floor']:.1f} %"
            f" ({o['steps']} ticks of the VF-FASA + QP run, timed right after the floor)",
        ]
    lines += [
        "",
        "scaling (VF-FASA + QP, segmented robot):",
    ]
    for p in res["scaling"]["points"]:
        lines.append(
            f"  n_torso {p['n_torso']:3d} (nv {p['nv']:3d}): median {p['median_us']:8.1f} µs, "
            f"p99 {p['p99_us']:8.1f} µs"
        )
    lines.append(f"  fitted exponent {res['scaling']['exponent']:.2f}")
    lines += ["", machine_line(res["machine"])]
    return "\n".join(lines)
