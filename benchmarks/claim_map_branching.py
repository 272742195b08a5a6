"""Claim-map runs with and without branching: CPU and wall time, and that the rows agree.

The subset: one Table II reading, one seed, the full μ × push × allocator × model grid of
:data:`vffasa.claim_map.FULL` (468 distinct runs), on the local backend with ``--workers``
processes, run alternately without branching (every run alone) and with it (runs that share a
prefix as one branched simulation, :mod:`vffasa.sim.branch`), ``--repeats`` times each, in
fresh directories. CPU time is this process's children's (the pool's workers and their forks,
reaped when the pool closes: ``RUSAGE_CHILDREN``). The rows of the two modes are compared
(every column but the wall-clock ones and ``step_time.*``).

    python benchmarks/claim_map_branching.py --out bench-branch              # 2 x 2 runs of 468
    python benchmarks/claim_map_branching.py --out bench-branch --seeds 0 1  # 936 runs each
"""

from __future__ import annotations

import argparse
import json
import platform
import resource
import shutil
import time
from dataclasses import replace
from pathlib import Path

from vffasa.claim_map import FULL, run_claim_map
from vffasa.sweep import TIMING_COLUMNS, read_rows


def _children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _rows(folder: Path) -> dict[str, dict]:
    def keep(row: dict) -> dict:
        return {
            k: v
            for k, v in row.items()
            if k not in TIMING_COLUMNS and not k.startswith("step_time") and k != "index"
        }

    return {str(r["run_id"]): keep(r) for r in read_rows(folder)}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default="bench-branch")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--repeats", type=int, default=2)
    p.add_argument("--seeds", type=int, nargs="+", default=[0])
    p.add_argument("--robot", default="crocodile")
    args = p.parse_args(argv)
    out = Path(args.out)
    grid = replace(FULL, seeds=tuple(args.seeds), robot=args.robot)
    runs = len({*map(json.dumps, (s.as_dict() for s in grid.specs()))})
    results: list[dict] = []
    for rep in range(args.repeats):
        for branch in (False, True):
            folder = out / f"{'branched' if branch else 'alone'}-{rep}"
            shutil.rmtree(folder, ignore_errors=True)
            c0, t0 = _children_cpu(), time.perf_counter()
            res = run_claim_map(
                grid, folder, workers=args.workers, progress=False, figure=False, branch=branch
            )
            wall, cpu = time.perf_counter() - t0, _children_cpu() - c0
            results.append({"branch": branch, "repeat": rep, "wall_s": wall, "cpu_s": cpu})
            print(
                f"{'branched' if branch else 'alone   '} #{rep}: {res.executed} runs, "
                f"wall {wall:.1f} s, CPU {cpu:.1f} s",
                flush=True,
            )
    same = _rows(out / "alone-0") == _rows(out / "branched-0")
    alone = [r for r in results if not r["branch"]]
    branched = [r for r in results if r["branch"]]
    summary = {
        "machine": f"{platform.node()} {platform.processor() or platform.machine()}",
        "grid": grid.as_dict(),
        "runs": runs,
        "workers": args.workers,
        "results": results,
        "rows_identical": same,
        "cpu_ratio": sum(r["cpu_s"] for r in branched) / sum(r["cpu_s"] for r in alone),
        "wall_ratio": sum(r["wall_s"] for r in branched) / sum(r["wall_s"] for r in alone),
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    print(
        f"rows identical: {same}; branched/alone CPU {summary['cpu_ratio']:.3f}, "
        f"wall {summary['wall_ratio']:.3f}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
