"""``vffasa bench``: the paper's Table III on this machine (:mod:`vffasa.bench`)."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from typing import Any

from vffasa.bench import CONTROLLER_ORDER, SCALING_SIZES, format_table, run_bench
from vffasa.bench_mujoco import REPEATS, format_mujoco_table, run_mujoco_bench
from vffasa.cli import _types as ct
from vffasa.cli._common import add_observer_arguments, run_standalone
from vffasa.errors import VFFASAError
from vffasa.progress import ProgressBar

__all__ = ["cmd_bench", "main", "register"]


def register(subparsers: Any) -> None:
    """Add the ``bench`` sub-command to the ``vffasa`` command's subparsers."""
    p = subparsers.add_parser(
        "bench", help="time the control step of every controller (the paper's Table III)"
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--quick", action="store_true", help="short runs (well under 30 s)")
    p.add_argument("--noise", default="low", choices=("none", "low", "high"))
    p.add_argument("--seed", type=ct.seed, default=0)
    p.add_argument(
        "--plant",
        default="rigid",
        choices=("rigid", "mujoco"),
        help="rigid: Table III on the reduced plant (default); mujoco: the control step on MuJoCo "
        "(crocodile-full), its real-time factor against the rigid plant's, the leg layer's share "
        "and one mj_step",
    )
    p.add_argument(
        "--robot",
        default="crocodile",
        choices=("crocodile", "crocodile-published"),
        help="with --plant rigid: the model of the Table III runs (default crocodile, Table II "
        "with its front-link I_zz read as a misprint; crocodile-published: as printed)",
    )
    add_observer_arguments(p)
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_bench)


def cmd_bench(args: argparse.Namespace) -> int:
    """``vffasa bench [--quick] [--json]``: time every controller, print the table."""
    mujoco = args.plant == "mujoco"
    if args.observer == "none" and args.observer_bandwidth is not None:
        raise VFFASAError("--observer-bandwidth needs --observer momentum")
    if mujoco and args.observer != "none":
        raise VFFASAError("--observer is timed with --plant rigid (the floor is the rigid bench's)")
    if mujoco:
        total = 2 if args.quick else 2 * len(CONTROLLER_ORDER) + 2 * REPEATS - 1
    else:
        total = 2 * len(CONTROLLER_ORDER) + len(SCALING_SIZES)
    bar = ProgressBar(total, "bench", enabled=not args.no_progress)
    kw = dict(quick=args.quick, noise=args.noise, seed=args.seed)
    try:
        if mujoco:
            res = run_mujoco_bench(**kw, progress=lambda s: bar.update(1, s))
        else:
            res = run_bench(
                **kw,
                progress=lambda s: bar.update(1, s),
                robot_name=args.robot,
                observer=args.observer,
                observer_bandwidth=args.observer_bandwidth,
            )
    except KeyError as exc:  # a run that produced no step times
        raise VFFASAError(f"bench: a run produced no control steps ({exc})") from None
    if args.json:
        json.dump(res, sys.stdout, indent=2, default=float)
        sys.stdout.write("\n")
    else:
        print(format_mujoco_table(res) if mujoco else format_table(res))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """The ``bench`` sub-command on its own: ``main(ARGS)`` is ``vffasa bench ARGS``."""
    return run_standalone("bench", register, argv)
