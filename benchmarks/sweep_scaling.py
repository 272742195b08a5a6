"""Sweep scaling: wall time on 1 and N workers, runs per second, success rate per push magnitude.

The study: 4 controllers x 2 noise levels x seeds x push magnitudes on the 4-s ``paper`` scenario,
with the QP allocator (eq. 31) and the paper's controller model (diagonal M), on the ``local``
backend. The speed-up is measured on the same grid (or on its first ``--subset`` runs), once per
worker count; the success-rate table comes from the run with the most workers.

    python benchmarks/sweep_scaling.py --out bench-sweep               # 600 runs on 1 and 2 workers
    python benchmarks/sweep_scaling.py --out bench-sweep --subset 80   # time 80 runs, table of 600
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path

from vffasa.experiment import RunSpec
from vffasa.sweep import grid, run_sweep

CONTROLLERS = ("vf-fasa", "mf-pd", "dc-pd", "vf-mpc")


def study(seeds: int, pushes: list[float]) -> list[RunSpec]:
    return grid(
        RunSpec(scenario="paper", allocator="qp"),
        controllers=CONTROLLERS,
        noise=["low", "high"],
        push=pushes,
        seeds=range(seeds),
        controller_model="diagonal",
    )


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default="bench-sweep")
    p.add_argument("--seeds", type=int, default=25)
    p.add_argument("--push", default="50,100,150", help="push magnitudes [N]")
    p.add_argument("--workers", default="1,2", help="worker counts to time")
    p.add_argument("--subset", type=int, default=None, help="time only N runs spread over the grid")
    p.add_argument("--timing-only", action="store_true", help="skip the full table")
    args = p.parse_args(argv)
    out = Path(args.out)
    pushes = [float(x) for x in args.push.split(",")]
    specs = study(args.seeds, pushes)
    # interleave the subset over the grid so it holds every controller, noise level and push
    subset = specs if args.subset is None else specs[:: max(1, len(specs) // args.subset)]
    subset = subset[: args.subset] if args.subset else subset
    counts = sorted(int(w) for w in args.workers.split(","))
    timing = {}
    for w in counts:
        d = out / f"timing-{w}"
        shutil.rmtree(d, ignore_errors=True)
        r = run_sweep(subset, d, workers=w, progress=True, plots=False)
        timing[w] = {
            "runs": r.executed,
            "wall_time_s": r.wall_time_s,
            "runs_per_s": r.runs_per_second,
        }
        print(
            f"{w} worker(s): {r.executed} runs in {r.wall_time_s:.1f} s, "
            f"{r.runs_per_second:.3f} runs/s",
            flush=True,
        )
    base = timing[counts[0]]["wall_time_s"]
    for w in counts:
        timing[w]["speedup"] = base / timing[w]["wall_time_s"]
    if args.timing_only:
        print(json.dumps({"timed_runs": len(subset), "timing": timing}, indent=1))
        return 0
    if len(subset) == len(specs):
        full_dir = out / f"timing-{counts[-1]}"
    else:
        full_dir = out / "full"
        shutil.rmtree(full_dir, ignore_errors=True)
        r = run_sweep(specs, full_dir, workers=counts[-1], progress=True)
        timing["full"] = {
            "runs": r.executed,
            "wall_time_s": r.wall_time_s,
            "runs_per_s": r.runs_per_second,
            "workers": counts[-1],
        }
    summary = json.loads((full_dir / "summary.json").read_text())
    result = {
        "grid_runs": len(specs),
        "timed_runs": len(subset),
        "timing": timing,
        "success_rate_by_push": summary["by_parameter"].get("push_n"),
        "success_rate": {k: v["success_rate"] for k, v in summary["controllers"].items()},
        "status": summary["status"],
        "table": str(full_dir / "runs.csv"),
    }
    (out / "scaling.json").write_text(json.dumps(result, indent=1))
    print(json.dumps(result, indent=1))
    print("\n| controller | " + " | ".join(f"{p:g} N" for p in pushes) + " | all |")
    print("|---" * (len(pushes) + 2) + "|")
    for name, table in (result["success_rate_by_push"] or {}).items():
        cells = [f"{100 * table.get(str(float(p)), float('nan')):.0f} %" for p in pushes]
        print(
            f"| {name} | " + " | ".join(cells) + f" | {100 * result['success_rate'][name]:.1f} % |"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
