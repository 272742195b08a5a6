"""``vffasa sweep``: Monte Carlo grids of seeded runs (:mod:`vffasa.sweep`)."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Mapping, Sequence
from typing import Any

from vffasa.cli import _types as ct
from vffasa.cli._common import (
    add_backend_arguments,
    add_observer_arguments,
    add_plant_argument,
    load_poles_option,
    observer_params,
    parse_list,
    run_standalone,
)
from vffasa.experiment import RunSpec
from vffasa.sweep import (
    SweepError,
    grid,
    parse_floats,
    parse_ints,
    parse_param,
    run_id,
    run_sweep,
    specs_from_file,
)
from vffasa.sweep.rows import jsonable

__all__ = ["cmd_sweep", "main", "print_summary", "register"]


def register(subparsers: Any) -> None:
    """Add the ``sweep`` sub-command to an argparse sub-parser object."""
    p = subparsers.add_parser(
        "sweep",
        help="run a grid of seeded runs (Monte Carlo) locally or on Dask and tabulate them",
        description="Run controllers × allocators × noise levels × push magnitudes × parameters × "
        "seeds and write one table (runs.csv, rows.jsonl, runs.parquet with pyarrow), a summary "
        "(summary.json, summary.md) and box plots to --out. Rows are written as runs finish; "
        "--resume skips the runs already in the table.",
    )
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--controllers", default="vf-fasa", help="comma-separated controllers")
    p.add_argument("--allocators", default="qp", help="comma-separated allocators (pinv, qp)")
    p.add_argument("--noise", default="low", help="comma-separated noise levels (none, low, high)")
    p.add_argument("--seeds", default="0", help="seeds, e.g. 0-24 or 1,2,5 (ranges inclusive)")
    p.add_argument("--push", default=None, help="lateral push magnitudes [N], e.g. 50,100,150")
    p.add_argument("--scenario", default="paper", help="scenario (default paper)")
    p.add_argument(
        "--duration", type=ct.positive_float, default=None, help="override the duration [s]"
    )
    p.add_argument("--robot", default=None, help="built-in robot or URDF path")
    add_plant_argument(p)
    p.add_argument(
        "--controller-model",
        choices=["full", "diagonal"],
        default="full",
        help="the controllers' inertia: full M, or its diagonal as in the paper's simulation",
    )
    p.add_argument("--poles", default=None, help="JSON file of VF-FASA poles (vf-fasa runs)")
    add_observer_arguments(p)
    p.add_argument(
        "--param",
        action="append",
        metavar="NAME=V1,V2",
        help="another axis: a run field (mu, velocity, label, ...) or controller.NAME / "
        "allocator.NAME (repeatable)",
    )
    p.add_argument("--specs", default=None, help="JSON list of runs instead of a grid")
    add_backend_arguments(p)
    p.add_argument("--resume", action="store_true", help="skip the runs already in --out")
    p.add_argument("--rerun-failed", action="store_true", help="with --resume, redo failed rows")
    p.add_argument(
        "--allow-grid-change",
        action="store_true",
        help="with --resume, accept a grid other than the one --out holds",
    )
    p.add_argument("--force", action="store_true", help="start afresh even if --out has a sweep")
    p.add_argument("--dry-run", action="store_true", help="list the runs and exit")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-plots", action="store_true", help="no box plots")
    p.set_defaults(func=cmd_sweep)


def cmd_sweep(args: argparse.Namespace) -> int:
    """``vffasa sweep --out DIR ...``: run the grid (or ``--specs``), print the summary."""
    if args.specs:
        specs = specs_from_file(args.specs)
    else:
        controllers = parse_list(args.controllers)
        observed: dict[str, Any] = {}
        for c in controllers:  # the observer's parameters, checked per controller
            args.controller = c
            observed = observer_params(args)
        base = RunSpec(
            scenario=args.scenario,
            robot=args.robot or "crocodile",
            duration=args.duration,
            controller_params=observed,
            plant=args.plant,
        )
        axes: dict[str, list[Any]] = {
            "allocator": parse_list(args.allocators),
            "noise": parse_list(args.noise),
        }
        for text in args.param or []:
            name, values = parse_param(text)
            if name in axes or name in ("controller", "seed", "push"):
                raise SweepError(f"--param {name} repeats an option; use --{name}s or --{name}")
            axes[name] = values
        specs = grid(
            base,
            controllers=controllers,
            seeds=parse_ints(args.seeds),
            push=parse_floats(args.push) if args.push else None,
            controller_model=args.controller_model,
            poles=load_poles_option(args.poles),
            **axes,
        )
    if args.dry_run:
        for i, s in enumerate(specs):
            print(i, run_id(s), json.dumps(s.as_dict(), default=jsonable))
        return 0
    result = run_sweep(
        specs,
        args.out,
        backend=args.backend,
        workers=args.workers,
        scheduler=args.scheduler,
        resume=args.resume,
        overwrite=args.force,
        rerun_failed=args.rerun_failed,
        allow_grid_change=args.allow_grid_change,
        progress=not args.no_progress,
        plots=not args.no_plots,
    )
    print(
        f"{len(result.rows)} rows ({result.executed} run, {result.skipped} resumed) on "
        f"{result.backend} with {result.workers} workers in {result.wall_time_s:.1f} s "
        f"({result.runs_per_second:.2f} runs/s)"
    )
    print_summary(result.summary)
    print(f"\ntable            {result.out / 'runs.csv'}")
    print(f"summary          {result.out / 'summary.md'}")
    return 1 if any(r.get("status") == "failed" for r in result.rows) else 0


def print_summary(summary: Mapping[str, Any], stream: Any = None) -> None:
    """Print a sweep summary (:func:`vffasa.sweep.summarize`): success per controller and axis."""
    out = stream or sys.stdout
    print(f"{'controller':<16} {'runs':>5} {'success':>8}  status", file=out)
    for name, c in summary["controllers"].items():
        st = ", ".join(f"{k} {v}" for k, v in sorted(c["status"].items()))
        print(f"{name:<16} {c['runs']:>5} {100 * c['success_rate']:>7.1f}%  {st}", file=out)
    for col, table in summary["by_parameter"].items():
        values = list(dict.fromkeys(v for t in table.values() for v in t))
        print(f"\nsuccess rate by {col}", file=out)
        print(f"{'controller':<16} " + " ".join(f"{v:>9}" for v in values), file=out)
        for name, t in table.items():
            cells = [f"{100 * t[v]:>8.0f}%" if v in t else f"{'–':>9}" for v in values]
            print(f"{name:<16} " + " ".join(cells), file=out)


def main(argv: Sequence[str] | None = None) -> int:
    """The ``sweep`` sub-command on its own: ``main(ARGS)`` is ``vffasa sweep ARGS``."""
    return run_standalone("sweep", register, argv)
