"""Whether a finished run makes physical sense: a blown-up run or a failing solver is not "ok".

The fall detector ends a run whose base tips over or drops; a run can still go wrong without
falling — the base flying off, an effort no robot could produce, solvers that stop at their
iteration cap. :func:`assess` looks at the logged run after the loop and returns the status the
run ends with. Every threshold is a count or a physical size, never a wall-clock time, so the
status of a seeded run is the same on any machine.

Statuses: "ok", "diverged" (state or effort beyond physical sense) and "unconverged" (the
allocation QP or the MPC QP did not converge on more than :data:`MAX_UNCONVERGED_FRACTION` of
the control steps).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

__all__ = [
    "MAX_BASE_DISTANCE_M",
    "MAX_BASE_SPEED_M_S",
    "MAX_EFFORT_WEIGHTS",
    "MAX_UNCONVERGED_FRACTION",
    "Health",
    "assess",
]

#: Base farther than this from where it started [m]: nothing a legged robot does in a run.
MAX_BASE_DISTANCE_M = 100.0
#: Base linear speed beyond this [m/s].
MAX_BASE_SPEED_M_S = 50.0
#: û's largest component beyond this many robot weights m g [N, or N m per metre]: no actuator
#: of the robot produces it (a foot carries about a quarter of one weight).
MAX_EFFORT_WEIGHTS = 100.0
#: Share of control steps whose QP stopped unconverged (iteration cap, or the solver failed).
MAX_UNCONVERGED_FRACTION = 0.01

_G = 9.81


@dataclass(frozen=True, slots=True)
class Health:
    """The verdict on a finished run.

    Attributes:
        status: "ok", "diverged" or "unconverged".
        message: What was beyond its limit, with the value and the limit ("" when ok).
    """

    status: str
    message: str = ""


def assess(
    arrays: Mapping[str, np.ndarray],
    mass_kg: float,
    allocation_codes: tuple[str, ...],
    unconverged_controller_solves: int = 0,
    controller_solves: int = 0,
) -> Health:
    """The status a run that did not fall ends with.

    Args:
        arrays: The run's logged arrays: ``q`` (base position first, [m]), ``v`` (base linear
            velocity first, [m/s]), ``u_hat`` (n_steps, nv) [N, N m] and ``status`` (the
            allocation status index of each step, -1 before the first control step).
        mass_kg: The robot's mass [kg].
        allocation_codes: The allocation status names, by index (``"fallback"`` is a QP that
            did not converge).
        unconverged_controller_solves: Controller QP solves that did not converge (VF-MPC).
        controller_solves: Controller QP solves in all.

    Returns:
        The first limit exceeded, in the order: state, effort, allocation QP, controller QP.
    """
    q, v, u = arrays["q"], arrays["v"], arrays["u_hat"]
    if len(q) == 0:
        return Health("ok")
    distance = float(np.max(np.linalg.norm(q[:, :3] - q[0, :3], axis=1)))
    if distance > MAX_BASE_DISTANCE_M:
        return Health(
            "diverged", f"base {distance:.3g} m from its start (limit {MAX_BASE_DISTANCE_M:g} m)"
        )
    speed = float(np.max(np.linalg.norm(v[:, :3], axis=1)))
    if speed > MAX_BASE_SPEED_M_S:
        return Health("diverged", f"base speed {speed:.3g} m/s (limit {MAX_BASE_SPEED_M_S:g} m/s)")
    limit = MAX_EFFORT_WEIGHTS * mass_kg * _G
    effort = float(np.max(np.abs(u))) if u.size else 0.0
    if effort > limit:
        return Health(
            "diverged",
            f"virtual force component {effort:.3g} beyond {MAX_EFFORT_WEIGHTS:g} robot weights "
            f"({limit:.3g} N)",
        )
    status = np.asarray(arrays["status"])
    controlled = status >= 0
    if "fallback" in allocation_codes and controlled.any():
        share = float(np.mean(status[controlled] == allocation_codes.index("fallback")))
        if share > MAX_UNCONVERGED_FRACTION:
            return Health(
                "unconverged",
                f"allocation QP unconverged (iteration cap or solver failure) on {100 * share:.1f} "
                f"% of steps (limit {100 * MAX_UNCONVERGED_FRACTION:g} %)",
            )
    if controller_solves > 0:
        share = unconverged_controller_solves / controller_solves
        if share > MAX_UNCONVERGED_FRACTION:
            return Health(
                "unconverged",
                f"controller QP unconverged on {100 * share:.1f} % of its solves "
                f"(limit {100 * MAX_UNCONVERGED_FRACTION:g} %)",
            )
    return Health("ok")
