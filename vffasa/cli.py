"""The ``vffasa`` command.

Every sub-command reports bad input on one line (``vffasa: error: ...``) and exits with status 2;
a traceback means a bug in vffasa.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from collections.abc import Callable, Sequence
from typing import NoReturn

import numpy as np

from vffasa.errors import PhysicalInertiaWarning, UnknownNameError, VFFASAError

__all__ = ["main"]


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line and exit status 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message}\n")


def _parse_feet(text: str) -> dict[str, str]:
    """Parse ``rf=rf_foot,lf=lf_foot`` (or a bare ``frame`` list named by position)."""
    feet: dict[str, str] = {}
    for i, item in enumerate(x for x in text.split(",") if x.strip()):
        if "=" in item:
            name, frame = (s.strip() for s in item.split("=", 1))
        else:
            name, frame = f"foot{i}", item.strip()
        if not name or not frame:
            raise argparse.ArgumentTypeError(f"bad foot {item!r}: expected NAME=FRAME")
        feet[name] = frame
    if not feet:
        raise argparse.ArgumentTypeError("expected NAME=FRAME[,NAME=FRAME...]")
    return feet


def _parse_list(text: str) -> list[str]:
    return [x.strip() for x in text.split(",") if x.strip()]


def add_robot_arguments(p: argparse.ArgumentParser, positional: bool = False) -> None:
    """Add the options that choose a robot: a built-in name or a URDF with its joints and feet."""
    if positional:
        p.add_argument("urdf", nargs="?", help="URDF file (default: the built-in crocodile)")
    p.add_argument(
        "--robot",
        default=None,
        help="built-in robot (crocodile, crocodile-full, solo12, go2, anymal) or a URDF path",
    )
    p.add_argument(
        "--torso-joints",
        type=_parse_list,
        default=None,
        help="comma-separated torso joints to keep (URDF only)",
    )
    p.add_argument(
        "--feet",
        type=_parse_feet,
        default=None,
        help="feet as NAME=FRAME,... (URDF only; default rf_foot,lf_foot,rh_foot,lh_foot)",
    )


def robot_from_args(args: argparse.Namespace):  # -> Robot
    """Build the robot the arguments name, collecting inertia warnings instead of printing them."""
    from vffasa import robots
    from vffasa.robot import Robot

    target = getattr(args, "urdf", None) or args.robot or "crocodile"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PhysicalInertiaWarning)
        if target not in robots.BUILTIN_ROBOTS and not target.lower().endswith((".urdf", ".xml")):
            raise UnknownNameError(
                "robot", target, [*robots.BUILTIN_ROBOTS, "or a path to a .urdf file"]
            )
        if target in robots.BUILTIN_ROBOTS:
            if args.torso_joints is not None or args.feet is not None:
                raise VFFASAError(
                    f"--torso-joints and --feet apply to a URDF path, not the built-in {target!r}"
                )
            return robots.load(target)
        return Robot.from_urdf(
            target, torso_joints=args.torso_joints or (), feet=args.feet, name=None
        )


def _cmd_info(args: argparse.Namespace) -> int:
    from vffasa.state import state_names

    robot = robot_from_args(args)
    q = robot.standing_configuration()
    dyn = robot.dynamics(q, np.zeros(robot.nv))
    E_tau = np.vstack([np.zeros((6, robot.n_torso)), np.eye(robot.n_torso)])
    B = np.hstack([*(j.T for j in dyn.foot_jacobians), E_tau])  # eq. (29)
    sv = np.linalg.svd(B, compute_uv=False)
    rank = int(np.sum(sv > sv[0] * 1e-9)) if sv.size else 0
    com = robot.center_of_mass(q)
    out = [
        f"robot        {robot.name}  ({robot.urdf_path})",
        f"DoF          nq={robot.nq} nv={robot.nv}: 6 base + {robot.n_torso} torso "
        f"(full URDF: {robot.full_model.nv - 6} joints, others locked and lumped)",
        f"state        {', '.join(state_names(robot.torso_joints))}",
        f"torso joints {', '.join(robot.torso_joints) or '(none)'}",
        f"mass         {robot.mass:.3f} kg",
        f"CoM          ({com[0] * 1e3:.2f}, {com[1] * 1e3:.2f}, {com[2] * 1e3:.2f}) mm "
        f"(base at {robot.standing_height * 1e3:.1f} mm)",
        "feet         name   frame            x [mm]    y [mm]    z [mm]   (reference stance)",
    ]
    for foot, p in zip(robot.feet, robot.nominal_foot_positions(), strict=True):
        out.append(
            f"             {foot.name:<6} {foot.frame:<15} {p[0] * 1e3:8.1f}  {p[1] * 1e3:8.1f}  "
            f"{p[2] * 1e3:8.1f}"
        )
    out.append(
        f"mapping B̂    {B.shape[0]}x{B.shape[1]}, rank {rank} "
        f"({'full row rank' if rank == B.shape[0] else 'RANK DEFICIENT'})"
    )
    out.append("  singular values " + " ".join(f"{s:.4g}" for s in sv))
    if robot.inertia_problems:
        out.append("inertia warnings:")
        out.extend(f"  {p}" for p in robot.inertia_problems)
    else:
        out.append("inertias     all physically valid")
    print("\n".join(out))
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The ``vffasa`` argument parser."""
    from vffasa import __version__

    parser = _Parser(prog="vffasa", description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--version", action="version", version=f"vffasa {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("info", help="summarize a robot: DoF, feet, mass, mapping rank, inertias")
    add_robot_arguments(p, positional=True)
    p.set_defaults(func=_cmd_info)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``vffasa`` command; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    func: Callable[[argparse.Namespace], int] = args.func
    try:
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


if __name__ == "__main__":
    sys.exit(main())
