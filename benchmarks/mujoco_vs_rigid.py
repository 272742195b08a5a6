"""Rigid plant vs MuJoCo on crocodile-full: the same controllers, allocators, scenarios and seed.

Runs, on both plants, every controller row (VF-FASA with both allocators and both controller
models, the three baselines with the QP) on the paper's 4-s timeline with a literal 100 N push and
on the push scenario with 50 N; the fault runs (right-front weight 1 → 100 against W = I) and a
3-cycle crawl with VF-FASA + QP. Both plants start at 0.8 × the standing height (MuJoCo's start,
:func:`vffasa.sim.mujoco_loop.mujoco_scenario`), so the rise is the same step on both.

Prints a Markdown table and the timing figures (real-time factor of the 4-s VF-FASA + QP run on
each plant, the leg layer's share of the MuJoCo control step, the median ``mj_step``), and writes
them as JSON to the path given as the first argument (default ``mujoco_vs_rigid.json``)::

    python benchmarks/mujoco_vs_rigid.py [out.json]
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

import numpy as np

import vffasa
from vffasa.allocation import make_allocator
from vffasa.bench import machine_info
from vffasa.controllers import make_controller
from vffasa.experiment import allocator_mu
from vffasa.metrics import crawl_metrics, fault_reduction, run_metrics
from vffasa.paper import CONTROLLER_PARAMS
from vffasa.sim import make_scenario, simulate
from vffasa.sim.log import Run
from vffasa.sim.mujoco_loop import mujoco_scenario, simulate_mujoco

ROWS = [
    ("VF-FASA, pinv, paper's model", "vf-fasa", "pinv", True),
    ("VF-FASA, qp, paper's model", "vf-fasa", "qp", True),
    ("VF-FASA, pinv, full M", "vf-fasa", "pinv", False),
    ("VF-FASA, qp, full M", "vf-fasa", "qp", False),
    ("MF-PD, qp", "mf-pd", "qp", False),
    ("DC-PD, qp", "dc-pd", "qp", False),
    ("VF-MPC, qp", "vf-mpc", "qp", False),
]
PLANTS = ("rigid", "mujoco")
MU = 0.5
NOISE = "low"


def _run(robot: vffasa.Robot, controller: str, allocator: str, diagonal: bool, scenario, plant):
    params = dict(CONTROLLER_PARAMS.get(controller, {})) if diagonal else {}
    ctrl = make_controller(controller, robot, **params)
    kw = {"mu": allocator_mu(MU)} if allocator == "qp" else {}
    alloc = make_allocator(allocator, robot, **kw)
    scenario = mujoco_scenario(robot, scenario)  # the same start on both plants
    t0 = time.perf_counter()
    if plant == "rigid":
        run = simulate(robot, ctrl, alloc, scenario, noise=NOISE, seed=0, mu=MU)
    else:
        run = simulate_mujoco(robot, ctrl, alloc, scenario, noise=NOISE, seed=0, mu=MU)
    return run, time.perf_counter() - t0


def _relaxed(run: Run) -> float:
    codes = list(run.metadata["status_codes"])
    st = run["status"]
    ticks = st >= 0
    bad = np.isin(st, [codes.index("relaxed"), codes.index("fallback")])
    return 100.0 * float(bad[ticks].mean()) if ticks.any() else math.nan


def _fmt(x: object, nd: int = 2) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "—"
    if isinstance(x, float):
        return f"{x:.{nd}f}"
    return str(x)


def main(out: Path) -> dict[str, object]:
    robot = vffasa.robots.load("crocodile-full")
    results: dict[str, object] = {"rows": {}, "timing": {}}
    rows = results["rows"]
    assert isinstance(rows, dict)
    for label, controller, allocator, diagonal in ROWS:
        entry: dict[str, object] = {}
        for plant in PLANTS:
            paper = make_scenario("paper", robot, push_force=(0.0, 100.0, 0.0))
            run, wall = _run(robot, controller, allocator, diagonal, paper, plant)
            m = run_metrics(run)
            push50 = make_scenario("push", robot, push_force=(0.0, 50.0, 0.0))
            run50, _ = _run(robot, controller, allocator, diagonal, push50, plant)
            m50 = run_metrics(run50)
            st, pu = m.get("standing", {}), m.get("push", {})
            entry[plant] = {
                "status": run.status,
                "rise_time_s": st.get("rise_time_s"),
                "peak_py_100_mm": pu.get("peak_py_mm"),
                "recovery_100_s": pu.get("recovery_s"),
                "roll_overshoot_deg": pu.get("roll_overshoot_deg"),
                "status_50": run50.status,
                "peak_py_50_mm": (m50.get("push") or {}).get("peak_py_mm"),
                "relaxed_pct": _relaxed(run),
                "wall_s": wall,
            }
            if controller == "vf-fasa" and allocator == "qp" and not diagonal:
                timing = results["timing"]
                assert isinstance(timing, dict)
                a = run.arrays
                timing[plant] = {
                    "wall_s": wall,
                    "real_time_factor": 4.0 / wall,
                    "step_median_us": float(np.nanmedian(a["step_time"]) * 1e6),
                }
                if plant == "mujoco":
                    timing[plant]["leg_share"] = float(
                        np.nansum(a["leg_time"]) / np.nansum(a["step_time"])
                    )
                    timing[plant]["leg_median_us"] = float(np.nanmedian(a["leg_time"]) * 1e6)
                    timing[plant]["mj_step_median_us"] = float(np.nanmedian(a["mj_time"]) * 1e6)
            print(label, plant, json.dumps(entry[plant], default=float), flush=True)
        rows[label] = entry
    extra: dict[str, object] = {}
    for plant in PLANTS:
        nominal, _ = _run(
            robot,
            "vf-fasa",
            "qp",
            False,
            make_scenario("fault-nominal", robot, push_force=(0.0, 100.0, 0.0)),
            plant,
        )
        leg, _ = _run(
            robot,
            "vf-fasa",
            "qp",
            False,
            make_scenario("fault-leg", robot, push_force=(0.0, 100.0, 0.0)),
            plant,
        )
        fault = fault_reduction(run_metrics(leg), run_metrics(nominal))
        crawl_run, wall = _run(
            robot, "vf-fasa", "qp", False, make_scenario("crawl", robot, cycles=3), plant
        )
        crawl = crawl_metrics(crawl_run)
        extra[plant] = {
            "fault": fault,
            "fault_status": [nominal.status, leg.status],
            "crawl": {
                k: crawl.get(k)
                for k in (
                    "status",
                    "distance_mm",
                    "distance_commanded_mm",
                    "rmse_position_mm",
                    "rmse_attitude_deg",
                    "relaxed_pct",
                    "slips",
                    "max_transition_jump_n",
                )
            },
            "crawl_wall_s": wall,
        }
        print("fault/crawl", plant, json.dumps(extra[plant], default=float), flush=True)
    results["fault_crawl"] = extra
    results["machine"] = machine_info()  # CPU, cores, load average, versions
    out.write_text(json.dumps(results, indent=2, default=float))
    _print_table(results)
    return results


def _print_table(results: dict[str, object]) -> None:
    rows = results["rows"]
    assert isinstance(rows, dict)
    print()
    print(
        "| controller | plant | rise [s] | peak p_y 50 N [mm] | peak p_y 100 N [mm] | "
        "recovery 100 N [s] | roll overshoot [°] | relaxed [%] |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for label, entry in rows.items():
        for plant in PLANTS:
            e = entry[plant]
            fell = "" if e["status"] == "ok" else f" ({e['status']})"
            fell50 = "" if e["status_50"] == "ok" else f" ({e['status_50']})"
            print(
                f"| {label} | {plant}{fell} | {_fmt(e['rise_time_s'], 3)} | "
                f"{_fmt(e['peak_py_50_mm'])}{fell50} | {_fmt(e['peak_py_100_mm'])} | "
                f"{_fmt(e['recovery_100_s'], 3)} | {_fmt(e['roll_overshoot_deg'])} | "
                f"{_fmt(e['relaxed_pct'], 1)} |"
            )
    fc = results["fault_crawl"]
    assert isinstance(fc, dict)
    print()
    print(
        "| VF-FASA, qp, full M | rf f_z W=I → W=100 [N] | reduction [%] | crawl [mm] of commanded "
        "| crawl RMSE [mm / °] | crawl relaxed [%] |"
    )
    print("| --- | --- | --- | --- | --- | --- |")
    for plant in PLANTS:
        f, c = fc[plant]["fault"], fc[plant]["crawl"]
        print(
            f"| {plant} | {_fmt(f.get('rf_fz_nominal_n'), 1)} → {_fmt(f.get('rf_fz_weighted_n'))} "
            f"| {_fmt(f.get('rf_fz_reduction_pct'), 1)} | {_fmt(c.get('distance_mm'), 0)} of "
            f"{_fmt(c.get('distance_commanded_mm'), 0)} | {_fmt(c.get('rmse_position_mm'))} / "
            f"{_fmt(c.get('rmse_attitude_deg'))} | {_fmt(c.get('relaxed_pct'), 1)} |"
        )
    print()
    print("timing:", json.dumps(results["timing"], default=float))


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("mujoco_vs_rigid.json"))
