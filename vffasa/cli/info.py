"""``vffasa info``: a robot's DoF, feet, mass, mapping rank (eq. 29) and inertia warnings."""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np

from vffasa.cli._common import add_robot_arguments, robot_from_args
from vffasa.robots import note
from vffasa.state import state_names

__all__ = ["cmd_info", "register"]


def register(subparsers: Any) -> None:
    """Add the ``info`` sub-command to an argparse sub-parser object."""
    p = subparsers.add_parser(
        "info", help="summarize a robot: DoF, feet, mass, mapping rank, inertias"
    )
    add_robot_arguments(p, positional=True)
    p.set_defaults(func=cmd_info)


def cmd_info(args: argparse.Namespace) -> int:
    """``vffasa info [URDF] [--robot NAME] ...``: print the robot's summary."""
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
    if (text := note(robot)) is not None:
        out.append(f"model        {text}")
    print("\n".join(out))
    return 0
