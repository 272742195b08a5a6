"""Monte Carlo study: success rate and push recovery of the four controllers under noise and pushes.

Runs 4 controllers x 2 noise levels x 3 push magnitudes x ``--seeds`` seeds on the ``paper``
scenario with the QP allocator and the paper's controller model (diagonal M), on local processes
or a Dask cluster, and prints the success rate per controller and push magnitude. The table, the
summary and box plots are in ``--out``; run it again with ``--resume`` after an interruption.

    python examples/monte_carlo.py --seeds 5 --out mc
    python examples/monte_carlo.py --seeds 25 --out mc --backend dask --scheduler tcp://host:8786
"""

from __future__ import annotations

import argparse

from vffasa.experiment import RunSpec
from vffasa.sweep import grid, run_sweep


def main() -> None:
    """Run the study and print its success-rate table."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default="monte-carlo")
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--backend", choices=["local", "dask"], default="local")
    p.add_argument("--scheduler", default=None)
    p.add_argument("--workers", type=int, default=None)
    p.add_argument("--resume", action="store_true")
    p.add_argument("--duration", type=float, default=None, help="cut every run short [s]")
    args = p.parse_args()
    specs = grid(
        RunSpec(scenario="paper", allocator="qp", duration=args.duration),
        controllers=["vf-fasa", "mf-pd", "dc-pd", "vf-mpc"],
        noise=["low", "high"],
        push=[50.0, 100.0, 150.0],
        seeds=range(args.seeds),
        controller_model="diagonal",
    )
    result = run_sweep(
        specs,
        args.out,
        backend=args.backend,
        scheduler=args.scheduler,
        workers=args.workers,
        resume=args.resume,
        overwrite=not args.resume,
    )
    print(f"{result.executed} runs in {result.wall_time_s:.1f} s ({result.runs_per_second:.2f}/s)")
    by_push = result.summary["by_parameter"].get("push_n", {})
    print(f"{'controller':<10}" + "".join(f"{p:>9.0f} N" for p in (50, 100, 150)))
    for name, rates in by_push.items():
        print(f"{name:<10}" + "".join(f"{100 * r:>9.0f} %" for r in rates.values()))
    for name, c in result.summary["controllers"].items():
        peak = c["metrics"].get("push.peak_py_mm", {})
        if peak.get("n"):
            print(
                f"{name}: peak p_y {peak['median']:.1f} mm median [{peak['p5']:.1f}, "
                f"{peak['p95']:.1f}] over {peak['n']} successful runs"
            )


if __name__ == "__main__":
    main()
