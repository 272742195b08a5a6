"""VF-FASA with and without the momentum observer on the paper's timeline (issue 17's measurement).

Run: ``python benchmarks/observer_study.py [--seeds 5] [--workers 2] [--out observer-study]``.

The grid: the paper's scenario (stand-up 0–1 s, lateral push 1.0–1.5 s, sine tracking 2–4 s) on
the rigid plant (Pinocchio ABA, point feet, true cone μ = 0.5; the QP's cone 0.9 μ, the library's
default margin), the built-in ``crocodile``;
VF-FASA at the paper's poles with and without the observer (default bandwidth, 50 1/s); the full
and the paper's diagonal controller model; the QP and the pseudoinverse allocator; pushes of
exactly 50 N and 100 N (literal newtons: the scenario's force scale is forced to 1); noise low and
high; seeds 0..n−1. The paper's exact setting is ``pinv`` + ``diagonal`` (μ = 0.5).

Per cell (mean ± std over seeds): peak |p_y − p_y,ref| during the push [mm], recovery within
2 mm [s], final stand-up height [mm], tracking RMSE of each state over 2–4 s [deg, mm] and the
number of runs that fell. Then the changes with the observer against the issue's targets.

Timing, in one process: the observer's ``update`` replayed on the logged states of a VF-FASA +
QP run against ``vffasa bench``'s floor (bare Pinocchio ``computeAllTerms`` + one warm ProxSuite
solve, :func:`vffasa.bench._floor`) on the same run, as ``vffasa bench --observer momentum``
does — the ratio is the figure to quote.

Writes ``results.json`` and ``report.md`` (atomically) into ``--out``.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import time
import warnings
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

RMSE_KEYS = ("roll_deg", "pitch_deg", "yaw_deg", "px_mm", "py_mm", "pz_mm", "q_f1_deg", "q_h1_deg")


def _cell(
    observer: bool, plant: str, model: str, allocator: str, push: float, noise: str, seed: int
) -> dict[str, Any]:
    """One run of the grid; returns its metrics."""
    from vffasa import robots
    from vffasa.allocation import make_allocator
    from vffasa.controllers import VFFASA
    from vffasa.errors import PhysicalInertiaWarning
    from vffasa.experiment import DEFAULT_CONE_MARGIN, allocator_mu
    from vffasa.metrics import run_metrics
    from vffasa.observers import ForceLimits, MomentumObserver
    from vffasa.sim import make_scenario, simulate

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PhysicalInertiaWarning)
        robot = robots.load("crocodile")
        plant_robot = robots.load(plant)
    # The QP's cone inside the ground's (μ = 0.5) by the library's default margin, as `simulate`.
    params = {"mu": allocator_mu(0.5, DEFAULT_CONE_MARGIN)} if allocator == "qp" else {}
    alloc = make_allocator(allocator, robot, **params)
    obs = MomentumObserver(robot, limits=ForceLimits.of(alloc, mu=0.5)) if observer else None
    ctrl = VFFASA(robot, diagonal_inertia=model == "diagonal", observer=obs)
    scenario = make_scenario("paper", robot, push_force=(0.0, push, 0.0))
    scenario = replace(scenario, scale_force=1.0)  # literal newtons
    run = simulate(
        robot, ctrl, alloc, scenario, noise=noise, seed=seed, mu=0.5, plant_robot=plant_robot
    )
    return _row(run, run_metrics(run))


def _row(run: Any, m: dict[str, Any]) -> dict[str, Any]:
    """The figures of one run: push, standing, tracking RMSE, relaxed share, Nyquist flag."""
    out: dict[str, Any] = {"status": run.status}
    push_m = m.get("push", {})
    out["peak_py_mm"] = push_m.get("peak_py_mm", math.nan)
    rec = push_m.get("recovery_s")
    out["recovery_s"] = math.nan if rec is None else rec
    out["final_pz_mm"] = m.get("standing", {}).get("final_pz_mm", math.nan)
    for key, value in m.get("tracking", {}).get("rmse", {}).items():
        out[f"rmse_{key}"] = value
    codes = list(run.metadata.get("status_codes", []))
    if "relaxed" in codes and run["status"].size:
        out["relaxed_pct"] = 100.0 * float(np.mean(run["status"] == codes.index("relaxed")))
    osc = m.get("nyquist_oscillation", {})
    out["nyquist_flagged"] = float(bool(osc.get("detected", False)))
    return out


def _mujoco_cell(
    observer: bool, plant: str, model: str, allocator: str, push: float, noise: str, seed: int
) -> dict[str, Any]:
    """One run on the MuJoCo full-body plant (``crocodile-full``: legs, head, tail)."""
    from vffasa.experiment import RunSpec, execute

    params: dict[str, Any] = {"diagonal_inertia": model == "diagonal"}
    if observer:
        params["observer"] = "momentum"
    spec = RunSpec(
        "vf-fasa",
        allocator,
        "paper",
        noise,
        seed,
        robot="crocodile-full",
        controller_params=params,
        push_force=(0.0, push, 0.0),
        plant="mujoco",
    )
    run, m = execute(spec)
    return _row(run, m)


def _run_cell(*spec: Any) -> dict[str, Any]:
    return (_mujoco_cell if spec[1] == "mujoco" else _cell)(*spec)


def _grid(seeds: int, plants: list[str]) -> list[tuple[Any, ...]]:
    return [
        (obs, plant, model, alloc, push, noise, seed)
        for plant in plants
        for model in ("full", "diagonal")
        for alloc in ("qp", "pinv")
        for push in (50.0, 100.0)
        for noise in ("low", "high")
        for obs in (False, True)
        for seed in range(seeds)
    ]


def _timing(seed: int = 0) -> dict[str, float]:
    """Observer update vs the bench floor, medians [µs], as ``vffasa bench --observer momentum``.

    :func:`vffasa.bench._floor` on a VF-FASA + QP run with the observer (full 4-s paper timeline):
    the floor's loop, then each observer's update on the run's ticks in order, each fed the B̂ u
    the run's QP commanded at the tick before.
    """
    from vffasa import robots
    from vffasa.bench import _floor, _run
    from vffasa.errors import PhysicalInertiaWarning
    from vffasa.observers import ForceLimits, MomentumObserver
    from vffasa.sim import make_scenario

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PhysicalInertiaWarning)
        robot = robots.load("crocodile")
    scenario = make_scenario("paper", robot)
    run, _, alloc = _run(robot, "vf-fasa", "qp", scenario, "low", seed, "momentum")
    observers = {
        key: MomentumObserver(
            robot, limits=ForceLimits.of(alloc), diagonal_inertia=key == "diagonal"
        )
        for key in ("full", "diagonal")
    }
    floor = _floor(robot, run, alloc, observers)
    out: dict[str, float] = {"floor_us": floor["floor_us"], "steps": float(floor["steps"])}
    for key, times in floor["observer_us"].items():
        out[f"observer_{key}_us"] = float(np.median(times))
        out[f"ratio_{key}"] = out[f"observer_{key}_us"] / floor["floor_us"]
    return out


def _summary(rows: list[dict[str, Any]]) -> dict[str, Any]:
    keys = sorted({k for r in rows for k in r if k != "status"})
    out: dict[str, Any] = {"n": len(rows), "fell": sum(r["status"] != "ok" for r in rows)}
    for k in keys:
        vals = np.array([r.get(k, math.nan) for r in rows], dtype=float)
        vals = vals[np.isfinite(vals)]
        out[k] = [float(vals.mean()), float(vals.std())] if vals.size else [math.nan, math.nan]
    return out


def _fmt(x: list[float], nd: int = 1) -> str:
    return "—" if not np.isfinite(x[0]) else f"{x[0]:.{nd}f} ± {x[1]:.{nd}f}"


def _report(res: dict[str, Any]) -> str:
    lines = [
        "# VF-FASA with and without the momentum observer",
        "",
        f"`python benchmarks/observer_study.py --seeds {res['seeds']}`; plants "
        f"{', '.join(res.get('plants', []))}; controller model crocodile (MuJoCo: crocodile-full's "
        "reduced model), paper's poles, observer K = 50 1/s; mean ± std over seeds. Machine: "
        f"{res['machine']}.",
        "",
        "| plant | model | alloc | push [N] | noise | observer | fell | peak p_y [mm] "
        "| recovery [s] | final p_z [mm] | RMSE roll/pitch/yaw [deg] | RMSE px/py/pz [mm] "
        "| RMSE q_f1/q_h1 [deg] | relaxed [%] | Nyquist-flagged |",
        "|" + " --- |" * 15,
    ]
    for c in res["cells"]:
        s = c["summary"]

        def r(*names: str, s: dict[str, Any] = s) -> str:
            return " / ".join(f"{s.get(f'rmse_{n}', [math.nan])[0]:.3f}" for n in names)

        lines.append(
            f"| {c['plant']} | {c['model']} | {c['allocator']} | {c['push']:.0f} | {c['noise']} | "
            f"{'yes' if c['observer'] else 'no'} | {s['fell']}/{s['n']} | "
            f"{_fmt(s['peak_py_mm'])} | {_fmt(s['recovery_s'], 3)} | {_fmt(s['final_pz_mm'])} | "
            f"{r('roll_deg', 'pitch_deg', 'yaw_deg')} | {r('px_mm', 'py_mm', 'pz_mm')} | "
            f"{r('q_f1_deg', 'q_h1_deg')} | {_fmt(s.get('relaxed_pct', [math.nan, 0.0]))} | "
            f"{round(s.get('nyquist_flagged', [0.0])[0] * s['n'])}/{s['n']} |"
        )
    lines += ["", "## Changes with the observer (same cell, mean over seeds)", ""]
    lines += [
        "| plant | model | alloc | noise | peak p_y @50 N | peak p_y @100 N | mean tracking RMSE "
        "(@100 N runs, over the 8 states) | tracking RMSE @50 N | per state @50 N (roll, pitch, "
        "yaw, px, py, pz, q_f1, q_h1) |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for row in res["changes"]:
        lines.append(
            f"| {row['plant']} | {row['model']} | {row['allocator']} | {row['noise']} | "
            f"{row['peak_py_50']:+.1f} % | {row['peak_py_100']:+.1f} % | {row['rmse']:+.1f} % | "
            f"{row['rmse_50']:+.1f} % | "
            f"{', '.join(f'{x:+.0f}' for x in row['rmse_50_per_state'])} % |"
        )
    t = res["timing"]
    lines += [
        "",
        "## Cost per step (one process, same logged states)",
        "",
        f"bench floor (bare Pinocchio + warm ProxSuite) median {t['floor_us']:.1f} µs; observer "
        f"update median {t['observer_full_us']:.1f} µs (full model, {100 * t['ratio_full']:.1f} % "
        f"of the floor), {t['observer_diagonal_us']:.1f} µs (diagonal model, "
        f"{100 * t['ratio_diagonal']:.1f} %).",
        "",
    ]
    return "\n".join(lines)


def main() -> None:
    from vffasa.bench import machine_info
    from vffasa.sim.log import atomic_write

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", default="observer-study")
    parser.add_argument(
        "--plants",
        default="crocodile,crocodile-full",
        help="plant robots: crocodile (the controller's own model), crocodile-full (28.6 kg: "
        "legs, head and tail the controller's 20.6-kg model ignores), mujoco (the whole "
        "crocodile-full URDF on MuJoCo, its own reduced model in the controller, both models)",
    )
    args = parser.parse_args()
    plants = [p for p in args.plants.split(",") if p]
    grid = _grid(args.seeds, plants)
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        results = list(pool.map(_run_cell, *zip(*grid, strict=True), chunksize=4))
    wall = time.perf_counter() - t0
    cells: dict[tuple[Any, ...], list[dict[str, Any]]] = {}
    for spec, row in zip(grid, results, strict=True):
        cells.setdefault(spec[:6], []).append(row)
    out_cells = [
        {
            "observer": k[0],
            "plant": k[1],
            "model": k[2],
            "allocator": k[3],
            "push": k[4],
            "noise": k[5],
            "summary": _summary(v),
            "runs": v,
        }
        for k, v in cells.items()
    ]
    changes = []
    for plant, model, alloc, noise in itertools.product(
        plants, ("full", "diagonal"), ("qp", "pinv"), ("low", "high")
    ):
        if (False, plant, model, alloc, 50.0, noise) not in cells:
            continue

        def get(
            obs: bool,
            push: float,
            key: tuple[str, str, str, str] = (plant, model, alloc, noise),
        ) -> dict[str, Any]:
            return _summary(cells[(obs, key[0], key[1], key[2], push, key[3])])

        def rel(a: float, b: float) -> float:
            return 100.0 * (b - a) / a if a else math.nan

        rm = [
            rel(
                get(False, 100.0).get(f"rmse_{n}", [math.nan])[0],
                get(True, 100.0).get(f"rmse_{n}", [math.nan])[0],
            )
            for n in RMSE_KEYS
        ]
        rm50 = [
            rel(
                get(False, 50.0).get(f"rmse_{n}", [math.nan])[0],
                get(True, 50.0).get(f"rmse_{n}", [math.nan])[0],
            )
            for n in RMSE_KEYS
        ]
        changes.append(
            {
                "plant": plant,
                "model": model,
                "allocator": alloc,
                "noise": noise,
                "peak_py_50": rel(
                    get(False, 50.0)["peak_py_mm"][0], get(True, 50.0)["peak_py_mm"][0]
                ),
                "peak_py_100": rel(
                    get(False, 100.0)["peak_py_mm"][0], get(True, 100.0)["peak_py_mm"][0]
                ),
                "rmse": float(np.nanmean(rm)) if np.isfinite(rm).any() else math.nan,
                "rmse_per_state": rm,
                "rmse_50": float(np.nanmean(rm50)) if np.isfinite(rm50).any() else math.nan,
                "rmse_50_per_state": rm50,
            }
        )
    res = {
        "seeds": args.seeds,
        "plants": plants,
        "machine": machine_info().get("cpu", "?"),
        "wall_s": wall,
        "cells": out_cells,
        "changes": changes,
        "timing": _timing(),
    }
    out = Path(args.out)
    atomic_write(out / "results.json", json.dumps(res, indent=2, default=float).encode())
    report = _report(res)
    atomic_write(out / "report.md", report.encode())
    print(report)


if __name__ == "__main__":
    main()
