"""``vffasa bench --plant mujoco``: the closed-loop timing on MuJoCo, against the rigid plant.

On ``crocodile-full`` (21 DoF, the plant both MuJoCo and the rigid plant can run), each controller
(VF-FASA, MF-PD, DC-PD, VF-MPC) with the QP and the pseudoinverse runs the ``paper`` scenario
(a literal 100 N push, both plants starting at 0.8 × the standing height) on MuJoCo
(:func:`vffasa.sim.mujoco_loop.simulate_mujoco`), timing its ``step_time``: measured state out of
MuJoCo → Pinocchio, the control step (dynamics, controller, allocator) and the leg layer
(:class:`vffasa.leg_control.LegController`), after 10 warm-up steps.

Also measured in the same process, on the same 4-s VF-FASA + QP run:

* **real-time factor** on each plant (simulated time over wall time of the whole run, and over
  its CPU time) and their ratio ``rtf_ratio`` = MuJoCo's / the rigid plant's (target ≥ 0.5);
* **leg layer share** of the MuJoCo control step, ``leg_share_pct`` = Σ leg time / Σ step time
  (target ≤ 25 %), and the medians of the leg layer, the step and one ``mj_step`` [µs].

These come from ``repeats`` (default 3) runs on each plant, interleaved (rigid, MuJoCo, rigid,
...; the controller table's VF-FASA + QP MuJoCo run is the first MuJoCo one), and each plant's
figures are those of its fastest run — the least disturbed, as ``timeit`` reports the best of
its repeats: on a machine shared with other jobs a single pair swings the ratio by ±0.15 with
whatever ran beside each run. Every repeat's wall and CPU time is in ``plants[...]["repeats"]``.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np

from vffasa.allocation import make_allocator
from vffasa.bench import CONTROLLER_ORDER, WARMUP, machine_info, machine_line
from vffasa.controllers import make_controller
from vffasa.errors import ConfigurationError, PhysicalInertiaWarning
from vffasa.experiment import allocator_mu, build_robot
from vffasa.metrics import step_time_stats
from vffasa.sim import make_scenario, simulate

__all__ = ["MUJOCO_BENCH_ROBOT", "REPEATS", "format_mujoco_table", "run_mujoco_bench"]

MUJOCO_BENCH_ROBOT = "crocodile-full"
#: VF-FASA + QP runs on each plant behind the real-time factors and the leg share.
REPEATS = 3
_MU = 0.5


def _run(
    robot: Any, controller: str, allocator: str, scenario: Any, plant: str, noise: str, seed: int
):
    """One run; (run, wall [s], CPU [s])."""
    from vffasa.sim.mujoco_loop import mujoco_scenario, simulate_mujoco

    ctrl = make_controller(controller, robot)
    kw = {"mu": allocator_mu(_MU)} if allocator == "qp" else {}
    alloc = make_allocator(allocator, robot, **kw)
    scenario = mujoco_scenario(robot, scenario)  # the same start on both plants
    c0, t0 = time.process_time(), time.perf_counter()
    if plant == "mujoco":
        run = simulate_mujoco(robot, ctrl, alloc, scenario, noise=noise, seed=seed, mu=_MU)
    else:
        run = simulate(robot, ctrl, alloc, scenario, noise=noise, seed=seed, mu=_MU)
    return run, time.perf_counter() - t0, time.process_time() - c0


def _sim_time(run: Any) -> float:
    t = run.arrays["t"]
    return float(t[-1] - t[0]) + float(run.metadata["dt"]) if t.size else 0.0


def run_mujoco_bench(
    quick: bool = False,
    noise: str = "low",
    seed: int = 0,
    progress: Callable[[str], None] | None = None,
    repeats: int | None = None,
) -> dict[str, Any]:
    """Measure everything ``vffasa bench --plant mujoco`` reports (module docstring).

    Args:
        quick: 0.5-s runs, VF-FASA + QP only, for smoke tests (the ratios then cover the stand-up
            only).
        noise: Noise level of the runs.
        seed: Noise seed.
        progress: Called with a short label after each run.
        repeats: VF-FASA + QP runs on each plant for the real-time factors and the leg share
            (default 3; 1 with ``quick``).

    Raises:
        ConfigurationError: ``repeats`` < 1.

    Returns:
        A JSON-serializable dict.
    """
    note = progress or (lambda _label: None)
    n_rep = (1 if quick else REPEATS) if repeats is None else int(repeats)
    if n_rep < 1:
        raise ConfigurationError(f"repeats = {repeats}; expected >= 1")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PhysicalInertiaWarning)
        robot = build_robot(MUJOCO_BENCH_ROBOT)
    duration = 0.5 if quick else 4.0
    scenario = make_scenario("paper", robot, duration, push_force=(0.0, 100.0, 0.0))
    runs = (
        [("vf-fasa", "qp")] if quick else [(c, a) for c in CONTROLLER_ORDER for a in ("qp", "pinv")]
    )
    rows: dict[str, dict[str, Any]] = {}
    timed: dict[str, list[tuple[Any, float, float]]] = {"mujoco": [], "rigid": []}
    for name, allocator in runs:
        run, wall, cpu = _run(robot, name, allocator, scenario, "mujoco", noise, seed)
        a = run.arrays
        row: dict[str, Any] = dict(step_time_stats(a["step_time"], warmup=WARMUP))
        row["status"] = run.status
        row["leg_median_us"] = float(np.nanmedian(a["leg_time"][WARMUP:]) * 1e6)
        rows[f"{name}/{allocator}"] = row
        if name == "vf-fasa" and allocator == "qp":
            timed["mujoco"].append((run, wall, cpu))
        note(f"mujoco {name}/{allocator}")
    for i in range(n_rep):  # interleaved: rigid, MuJoCo, rigid, ... (the first MuJoCo ran above)
        for plant in ("rigid", "mujoco") if i < n_rep - 1 else ("rigid",):
            timed[plant].append(_run(robot, "vf-fasa", "qp", scenario, plant, noise, seed))
            note(f"{plant} vf-fasa/qp")
    plants = {plant: _fastest(timed[plant]) for plant in ("mujoco", "rigid")}
    run = min(timed["mujoco"], key=lambda r: r[1])[0]
    a = run.arrays
    plants["mujoco"].update(
        leg_share_pct=float(100.0 * np.nansum(a["leg_time"]) / np.nansum(a["step_time"])),
        leg_median_us=float(np.nanmedian(a["leg_time"][WARMUP:]) * 1e6),
        step_median_us=step_time_stats(a["step_time"], WARMUP)["median_us"],
        mj_step_median_us=float(np.nanmedian(a["mj_time"][WARMUP:]) * 1e6),
    )
    run = min(timed["rigid"], key=lambda r: r[1])[0]
    plants["rigid"]["step_median_us"] = step_time_stats(run.arrays["step_time"], WARMUP)[
        "median_us"
    ]
    mj, rg = plants["mujoco"], plants["rigid"]
    return {
        "plant": "mujoco",
        "robot": MUJOCO_BENCH_ROBOT,
        "controllers": rows,
        "plants": plants,
        "rtf_ratio": mj["realtime_factor"] / rg["realtime_factor"],
        "rtf_ratio_cpu": mj["realtime_factor_cpu"] / rg["realtime_factor_cpu"],
        "leg_share_pct": mj["leg_share_pct"],
        "mj_step_median_us": mj["mj_step_median_us"],
        "targets": {"rtf_ratio": 0.5, "leg_share_pct": 25.0},
        "settings": {
            "scenario": "paper, 100 N push, start 0.8 x standing height",
            "duration_s": duration,
            "noise": noise,
            "seed": seed,
            "warmup_steps": WARMUP,
            "quick": quick,
            "repeats": n_rep,
        },
        "machine": machine_info(),
    }


def _fastest(timed: list[tuple[Any, float, float]]) -> dict[str, Any]:
    """:func:`_realtime` of the fastest (by wall time) of a plant's repeats, with all of them."""
    run, wall, cpu = min(timed, key=lambda r: r[1])
    out = _realtime(run, wall, cpu)
    out["repeats"] = {"wall_s": [r[1] for r in timed], "cpu_s": [r[2] for r in timed]}
    return out


def _realtime(run: Any, wall: float, cpu: float) -> dict[str, Any]:
    sim = _sim_time(run)
    return {
        "status": run.status,
        "sim_time_s": sim,
        "wall_s": wall,
        "cpu_s": cpu,
        "realtime_factor": sim / wall if wall > 0 else math.nan,
        "realtime_factor_cpu": sim / cpu if cpu > 0 else math.nan,
    }


def format_mujoco_table(res: dict[str, Any]) -> str:
    """The human-readable report of :func:`run_mujoco_bench`."""
    s = res["settings"]
    lines = [
        f"vffasa bench --plant mujoco — {res['robot']}, {s['scenario']} ({s['duration_s']:g} s, "
        f"noise {s['noise']}), control step on MuJoCo after {WARMUP} warm-up steps [µs]",
        "",
        f"{'controller':10s} {'alloc':5s} {'mean':>8s} {'median':>8s} {'p99':>8s} {'max':>8s} "
        f"{'leg med':>8s} {'status':>8s}",
    ]
    for key, r in res["controllers"].items():
        name, alloc = key.split("/")
        lines.append(
            f"{name:10s} {alloc:5s} {r['mean_us']:8.1f} {r['median_us']:8.1f} {r['p99_us']:8.1f} "
            f"{r['max_us']:8.1f} {r['leg_median_us']:8.1f} {r['status']:>8s}"
        )
    mj, rg = res["plants"]["mujoco"], res["plants"]["rigid"]
    lines += [
        "",
        f"VF-FASA + QP, the fastest of {s['repeats']} interleaved runs on each plant:",
        f"  real-time factor: MuJoCo {mj['realtime_factor']:.2f} "
        f"(CPU {mj['realtime_factor_cpu']:.2f}),"
        f" rigid {rg['realtime_factor']:.2f} (CPU {rg['realtime_factor_cpu']:.2f}); MuJoCo / rigid "
        f"= {res['rtf_ratio']:.2f} wall, {res['rtf_ratio_cpu']:.2f} CPU (target ≥ 0.5)",
        f"  leg layer: {res['leg_share_pct']:.1f} % of the MuJoCo control step (target ≤ 25 %), "
        f"median {mj['leg_median_us']:.1f} µs of a {mj['step_median_us']:.1f} µs step "
        f"(rigid plant's step {rg['step_median_us']:.1f} µs)",
        f"  one mj_step: median {res['mj_step_median_us']:.1f} µs",
    ]
    lines += ["", machine_line(res["machine"])]
    return "\n".join(lines)
