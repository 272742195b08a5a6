"""What every sub-command of ``vffasa`` shares: the parser, the robot options, the error handling.

Every sub-command reports bad input on one line (``vffasa: error: ...``) and exits with status 2;
a traceback means a bug in vffasa.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from typing import Any, NoReturn

from vffasa.cli import _types as ct
from vffasa.cli._warnings import one_line_warnings
from vffasa.errors import VFFASAError
from vffasa.experiment import DEFAULT_CONE_MARGIN, build_robot
from vffasa.observers import DEFAULT_BANDWIDTH, OBSERVERS
from vffasa.poles_io import read_poles
from vffasa.robot import Robot
from vffasa.sim.plant_kind import PlantKind
from vffasa.sweep import BACKENDS

__all__ = [
    "Parser",
    "add_backend_arguments",
    "add_plant_argument",
    "add_robot_arguments",
    "load_poles_option",
    "parse_feet",
    "parse_list",
    "robot_from_args",
    "run_parsed",
    "run_standalone",
]

Register = Callable[[Any], None]
"""A function adding one sub-command to an argparse sub-parser object."""


class Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line and exit status 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message}\n")


def add_plant_argument(p: argparse.ArgumentParser) -> None:
    """Add ``--plant {rigid,mujoco}``: the reduced model on point feet, or MuJoCo's full body."""
    p.add_argument(
        "--plant",
        choices=PlantKind.values(),
        default="rigid",
        help="rigid: the controller's reduced model on point feet; mujoco: the whole URDF (legs, "
        "soft contacts, joint torques) on MuJoCo",
    )


def parse_feet(text: str) -> dict[str, str]:
    """Parse ``rf=rf_foot,lf=lf_foot`` (or a bare ``frame`` list named by position)."""
    feet: dict[str, str] = {}
    for i, item in enumerate(x for x in text.split(",") if x.strip()):
        if "=" in item:
            name, frame = (s.strip() for s in item.split("=", 1))
        else:
            name, frame = f"foot{i}", item.strip()
        if not name or not frame:
            raise argparse.ArgumentTypeError(f"bad foot {item!r}: expected NAME=FRAME")
        if name in feet:
            raise argparse.ArgumentTypeError(f"foot name {name!r} is given twice: {text!r}")
        feet[name] = frame
    if not feet:
        raise argparse.ArgumentTypeError("expected NAME=FRAME[,NAME=FRAME...]")
    return feet


def parse_list(text: str) -> list[str]:
    """``"a, b,,c"`` → ``["a", "b", "c"]``."""
    return [x.strip() for x in text.split(",") if x.strip()]


def add_robot_arguments(p: argparse.ArgumentParser, positional: bool = False) -> None:
    """Add the options that choose a robot: a built-in name or a URDF with its joints and feet."""
    if positional:
        p.add_argument("urdf", nargs="?", help="URDF file (default: the built-in crocodile)")
    p.add_argument(
        "--robot",
        default=None,
        help="built-in robot (crocodile, crocodile-published, crocodile-full, solo12, go2, "
        "anymal) or a URDF path",
    )
    p.add_argument(
        "--torso-joints",
        type=parse_list,
        default=None,
        help="comma-separated torso joints to keep (URDF only)",
    )
    p.add_argument(
        "--feet",
        type=parse_feet,
        default=None,
        help="feet as NAME=FRAME,... (URDF only; default rf_foot,lf_foot,rh_foot,lh_foot)",
    )
    p.add_argument(
        "--srdf", default=None, help="SRDF whose group state is the reference pose (URDF only)"
    )
    p.add_argument("--srdf-state", default="standing", help="SRDF group state (default standing)")


def robot_from_args(args: argparse.Namespace) -> Robot:
    """Build the robot the arguments name (inertia warnings are reported by ``info``)."""
    target = getattr(args, "urdf", None) or args.robot or "crocodile"
    return build_robot(target, args.torso_joints, args.feet, args.srdf, args.srdf_state)


def add_ground_arguments(p: argparse.ArgumentParser, push: bool = True) -> None:
    """``--mu`` and ``--cone-margin`` (one ground μ for plant and allocator); ``--push``."""
    p.add_argument(
        "--mu",
        type=ct.positive_float,
        default=0.5,
        help="ground friction coefficient μ (default 0.5): the plant's true cone; the QP "
        "allocator's is (1 − --cone-margin) μ",
    )
    p.add_argument(
        "--cone-margin",
        type=float,  # range-checked by RunSpec, with the API's message
        default=DEFAULT_CONE_MARGIN,
        help="how far inside the ground's friction cone the QP allocator's is, a fraction of μ "
        f"(default {DEFAULT_CONE_MARGIN}; 0: the ground's μ)",
    )
    if push:
        p.add_argument(
            "--push",
            type=ct.finite_float,
            default=None,
            help="lateral push force [N], applied as given (default: the scenario's per-robot "
            "push, 100 N on the crocodile, scaled to other robots by weight and tipping ratio)",
        )
        p.add_argument(
            "--scale-push",
            action="store_true",
            help="scale --push to the robot as the default push is (weight × tipping ratio)",
        )


def add_observer_arguments(p: argparse.ArgumentParser) -> None:
    """``--observer`` and ``--observer-bandwidth`` (VF-FASA and DC-PD)."""
    p.add_argument(
        "--observer",
        choices=OBSERVERS,
        default="none",
        help="disturbance observer whose estimate VF-FASA / DC-PD cancel (default none)",
    )
    p.add_argument(
        "--observer-bandwidth",
        type=float,
        default=None,
        help=f"observer bandwidth K [1/s] (default {DEFAULT_BANDWIDTH:g})",
    )


def observer_params(args: argparse.Namespace) -> dict[str, object]:
    """Controller parameters from ``--observer`` / ``--observer-bandwidth``.

    Raises:
        VFFASAError: A bandwidth without an observer, or an observer on another controller.
    """
    name = getattr(args, "observer", "none")
    bandwidth = getattr(args, "observer_bandwidth", None)
    if name == "none":
        if bandwidth is not None:
            raise VFFASAError("--observer-bandwidth needs --observer momentum")
        return {}
    if getattr(args, "controller", "vf-fasa") not in ("vf-fasa", "dc-pd"):
        raise VFFASAError("--observer applies to --controller vf-fasa or dc-pd")
    out: dict[str, object] = {"observer": name}
    if bandwidth is not None:
        out["observer_bandwidth"] = bandwidth
    return out


def add_backend_arguments(p: argparse.ArgumentParser) -> None:
    """Add ``--backend``, ``--workers`` and ``--scheduler`` (the sweep backends)."""
    p.add_argument("--backend", choices=BACKENDS, default="local", help="where runs execute")
    p.add_argument(
        "--workers", type=ct.positive_int, default=None, help="worker processes (default: CPUs)"
    )
    p.add_argument(
        "--scheduler", default=None, help="dask scheduler address (default: a local cluster)"
    )


def load_poles_option(path: str | None) -> list[float] | None:
    """The poles of a ``--poles FILE`` option, or None without one."""
    return None if path is None else read_poles(path)


def run_parsed(parser: argparse.ArgumentParser, argv: Sequence[str] | None) -> int:
    """Parse ``argv`` with ``parser`` and run the chosen sub-command's ``func``.

    Returns:
        Its exit status; 2 (one line on stderr) for a :class:`VFFASAError` or an ``OSError``,
        130 on Ctrl-C.
    """
    args = parser.parse_args(argv)
    func: Callable[[argparse.Namespace], int] = args.func
    try:
        with one_line_warnings():  # one line each, once per command
            return func(args)
    except VFFASAError as exc:
        print(f"vffasa: error: {exc}".splitlines()[0], file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"vffasa: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("vffasa: interrupted", file=sys.stderr)
        return 130


def run_standalone(command: str, register: Register, argv: Sequence[str] | None = None) -> int:
    """Run one sub-command on its own (``vffasa COMMAND ARGV``), with the CLI's errors."""
    parser = Parser(prog="vffasa")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    register(sub)
    return run_parsed(parser, [command, *(sys.argv[1:] if argv is None else argv)])
