"""The measurements behind ``vffasa bench``: Table III, the floor, real-time factor and scaling.

Run: ``python benchmarks/bench_step.py [--quick] [--noise low] [--out bench.json]``. Prints the
table and, with ``--out``, writes the JSON report (the same object as ``vffasa bench --json``).
"""

from __future__ import annotations

import argparse
import json

from vffasa.bench import format_table, run_bench


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--noise", default="low", choices=("none", "low", "high"))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default=None, help="write the JSON report here")
    args = parser.parse_args()
    res = run_bench(quick=args.quick, noise=args.noise, seed=args.seed, progress=print)
    print(format_table(res))
    if args.out:
        with open(args.out, "w", encoding="utf-8") as fh:
            json.dump(res, fh, indent=2, default=float)


if __name__ == "__main__":
    main()
