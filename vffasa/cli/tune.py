"""``vffasa tune``: FASA pole tuning by control parametrization (:mod:`vffasa.tune`)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import Any

from vffasa.cli import _types as ct
from vffasa.cli._common import (
    add_backend_arguments,
    add_ground_arguments,
    add_observer_arguments,
    add_plant_argument,
    observer_params,
    run_standalone,
)
from vffasa.experiment import RunSpec
from vffasa.paper import CONTROLLER_PARAMS
from vffasa.poles_io import read_poles
from vffasa.sweep import parse_ints
from vffasa.tune import METHODS, Cost, TuneError, tune, write_poles

__all__ = ["cmd_tune", "main", "register"]


def register(subparsers: Any) -> None:
    """Add the ``tune`` sub-command to an argparse sub-parser object."""
    p = subparsers.add_parser(
        "tune",
        help="tune VF-FASA's 16 poles on a scenario (control parametrization, scipy.optimize)",
        description="Minimize the mean over training seeds of a tracking + effort cost (a fall "
        "costs a large penalty) over VF-FASA's poles, kept negative and pairwise distinct; "
        "write the poles file that --poles reads, and compare start and tuned poles on held-out "
        "seeds.",
    )
    p.add_argument("--out", required=True, help="poles file to write (JSON)")
    p.add_argument("--scenario", default="paper", help="scenario (default paper)")
    p.add_argument(
        "--duration", type=ct.positive_float, default=None, help="override the duration [s]"
    )
    p.add_argument("--noise", default="low", help="noise level (none, low, high)")
    p.add_argument("--allocator", default="qp", help="allocator (pinv, qp)")
    add_ground_arguments(p)
    p.add_argument("--robot", default=None, help="built-in robot or URDF path")
    add_plant_argument(p)
    p.add_argument(
        "--controller-model",
        choices=["full", "diagonal"],
        default="diagonal",
        help="VF-FASA's inertia: its diagonal as in the paper (default), or the full M",
    )
    p.add_argument("--start", default=None, help="poles file to start from (default the paper's)")
    add_observer_arguments(p)
    p.add_argument("--seeds", default="0-2", help="training seeds (default 0-2)")
    p.add_argument("--heldout-seeds", default="100-104", help="held-out seeds (default 100-104)")
    p.add_argument("--budget", type=ct.positive_int, default=60, help="most candidates evaluated")
    p.add_argument("--method", choices=METHODS, default="nelder-mead")
    p.add_argument(
        "--min-gap", type=ct.nonnegative_float, default=0.5, help="least pole distance in a pair"
    )
    p.add_argument(
        "--effort-weight", type=ct.nonnegative_float, default=1e-5, help="weight λ of mean |û|²"
    )
    p.add_argument(
        "--t-start", type=ct.nonnegative_float, default=0.5, help="start of the cost window [s]"
    )
    p.add_argument("--fall-penalty", type=ct.nonnegative_float, default=1e4, help="cost of a fall")
    p.add_argument(
        "--state-weights", default=None, help="comma-separated weights, paper state order"
    )
    add_backend_arguments(p)
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_tune)


def cmd_tune(args: argparse.Namespace) -> int:
    """``vffasa tune --out POLES.json ...``: tune, write the poles file, print the costs."""
    params = dict(CONTROLLER_PARAMS["vf-fasa"]) if args.controller_model == "diagonal" else {}
    params.update(observer_params(args))  # tune the poles with the observer in the loop
    base = RunSpec(
        controller="vf-fasa",
        allocator=args.allocator,
        scenario=args.scenario,
        noise=args.noise,
        robot=args.robot or "crocodile",
        controller_params=params,
        duration=args.duration,
        push_force=(0.0, args.push, 0.0) if args.push is not None else None,
        mu=args.mu,
        cone_margin=args.cone_margin,
        scale_push=True if args.scale_push else None,
        plant=args.plant,
    )
    weights = None
    if args.state_weights:
        try:
            weights = tuple(float(x) for x in args.state_weights.split(","))
        except ValueError:
            raise TuneError(f"bad --state-weights {args.state_weights!r}") from None
    cost = Cost(
        state_weights=weights,
        effort_weight=args.effort_weight,
        t_start=args.t_start,
        fall_penalty=args.fall_penalty,
    )
    result = tune(
        base,
        start=read_poles(args.start) if args.start else None,
        train_seeds=parse_ints(args.seeds),
        heldout_seeds=parse_ints(args.heldout_seeds) if args.heldout_seeds else (),
        budget=args.budget,
        method=args.method,
        cost=cost,
        min_gap=args.min_gap,
        backend=args.backend,
        workers=args.workers,
        scheduler=args.scheduler,
        progress=not args.no_progress,
    )
    path = write_poles(args.out, result)
    print(
        f"{result.evaluations} candidates ({result.runs} runs) by {result.method} in "
        f"{result.wall_time_s:.1f} s"
    )
    print(f"{'cost':<28} {'start poles':>12} {'tuned poles':>12}")
    print(
        f"{'training seeds ' + args.seeds:<28} {result.train_cost_start:>12.5g} "
        f"{result.train_cost:>12.5g}"
    )
    if result.heldout_cost is not None and result.heldout_cost_start is not None:
        print(
            f"{'held-out seeds ' + args.heldout_seeds:<28} {result.heldout_cost_start:>12.5g} "
            f"{result.heldout_cost:>12.5g}"
        )
    print("poles            " + ", ".join(f"{p:.3f}" for p in result.poles))
    print(f"poles file       {path}  (vffasa simulate --controller-model diagonal --poles {path})")
    if (
        cost.fall_penalty > 0
        and min((c for _, c, _ in result.history), default=0.0) >= cost.fall_penalty
    ):
        # a failed or fallen run costs at least the penalty: no candidate ever completed a run
        print("vffasa: error: every candidate's runs fell or failed", file=sys.stderr)
        return 1
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """The ``tune`` sub-command on its own: ``main(ARGS)`` is ``vffasa tune ARGS``."""
    return run_standalone("tune", register, argv)
