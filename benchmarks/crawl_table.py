"""Crawl table: 10 cycles on flat, rugged and 20° slopes (up, down, across) at μ = 0.5 and 0.3.

Runs VF-FASA and DC-PD with the QP allocator (low noise, seed 0) and prints one Markdown table per
controller: distance walked vs commanded, base position RMSE, minimum stability margin, slips,
falls and the share of infeasible (RELAXED) allocations.

    python benchmarks/crawl_table.py [--cycles 10] [--workers 2] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import warnings
from concurrent.futures import ProcessPoolExecutor
from typing import Any

TERRAINS: tuple[tuple[str, str, str], ...] = (
    ("flat", "flat", "up"),
    ("rugged", "rugged", "up"),
    ("20° up", "slope", "up"),
    ("20° down", "slope", "down"),
    ("20° across", "slope", "across"),
)
MUS = (0.5, 0.3)
CONTROLLERS = ("vf-fasa", "dc-pd")


def _run(job: tuple[str, str, str, str, float, int]) -> dict[str, Any]:
    from vffasa.experiment import RunSpec, execute

    controller, label, terrain, direction, mu, cycles = job
    warnings.simplefilter("ignore")
    spec = RunSpec(
        controller=controller,
        allocator="qp",
        scenario="crawl",
        noise="low",
        seed=0,
        terrain=terrain,
        slope_deg=20.0,
        slope_direction=direction,
        mu=mu,
        cycles=cycles,
    )
    _, metrics = execute(spec)
    return {**metrics["crawl"], "controller": controller, "terrain": label, "mu": mu}


def _fmt(x: Any, spec: str = ".0f") -> str:
    return "–" if x is None else format(x, spec)


def table(rows: list[dict[str, Any]], controller: str) -> str:
    """One Markdown table of the rows of ``controller``."""
    head = (
        "| terrain | μ | status | distance / commanded [mm] | RMSE [mm] | min margin [mm] "
        "| max jump at stance change [N] | slips | fell | relaxed [%] |\n"
        "|---|---|---|---|---|---|---|---|---|---|\n"
    )
    lines = []
    for r in rows:
        if r["controller"] != controller:
            continue
        lines.append(
            f"| {r['terrain']} | {r['mu']} | {r['status']} | {_fmt(r.get('distance_mm'))} / "
            f"{_fmt(r.get('distance_commanded_mm'))} | {_fmt(r.get('rmse_position_mm'), '.1f')} "
            f"| {_fmt(r.get('min_margin_mm'), '.1f')} "
            f"| {_fmt(r.get('max_transition_jump_n'), '.1f')} | {r.get('slips')} "
            f"| {'yes' if r.get('fell') else 'no'} | {_fmt(r.get('relaxed_pct'), '.1f')} |"
        )
    return head + "\n".join(lines)


def main() -> None:
    """Run the table and print it."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cycles", type=int, default=10)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--json", default=None, help="also write the rows to this JSON file")
    args = ap.parse_args()
    jobs = [
        (c, label, terrain, direction, mu, args.cycles)
        for c in CONTROLLERS
        for label, terrain, direction in TERRAINS
        for mu in MUS
    ]
    with ProcessPoolExecutor(args.workers) as pool:
        rows = list(pool.map(_run, jobs))
    for c in CONTROLLERS:
        print(f"\n### {c} + QP, {args.cycles} cycles, low noise\n")
        print(table(rows, c))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1, default=float)


if __name__ == "__main__":
    main()
