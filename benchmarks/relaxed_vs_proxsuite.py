"""The QP's relaxed path against ProxSuite's own closest-feasible mode on logged infeasible steps.

Runs the paper scenario with VF-FASA + QP (low noise, seed 0), keeps every step whose demand û
cannot be met inside the limits (status RELAXED), and solves each again with ProxSuite's
``primal_infeasibility_solving`` mode on the hard problem of eq. (31) (min ½ uᵀWu s.t. B̂u = û,
cones, f_min ≤ f_n ≤ f_max, |τ| ≤ τ_max). Reports, over those steps, the largest force difference
to our relaxed answer [N] and the largest violation of a cone or limit by each answer [N, N m].

    python benchmarks/relaxed_vs_proxsuite.py
"""

from __future__ import annotations

import argparse

import numpy as np

from vffasa import robots
from vffasa._proxsuite import proxsuite
from vffasa.allocation import AllocationStatus, QPAllocator
from vffasa.controllers import VFFASA
from vffasa.sim import make_scenario, simulate


class Recording(QPAllocator):
    """A QP allocator that keeps (dynamics, û, allocation) of every relaxed step."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.relaxed_steps: list[tuple[object, np.ndarray, object]] = []

    def allocate(self, dynamics, u_hat, normals=None):
        out = super().allocate(dynamics, u_hat, normals)
        if out.status is AllocationStatus.RELAXED:
            self.relaxed_steps.append((dynamics, np.array(u_hat), out))
        return out


def closest_feasible(alloc: QPAllocator, dynamics, u_hat: np.ndarray) -> tuple[np.ndarray, str]:
    """ProxSuite's closest-feasible solution of the hard problem (eq. 31)."""
    k = len(dynamics.stance)
    Bt = np.concatenate(
        [
            dynamics.foot_jacobians.transpose(0, 2, 1).reshape(3 * k, -1)
            if k
            else np.zeros((0, 8)),
            np.eye(dynamics.nv)[6:],
        ]
    )
    B = Bt.T
    C, lo, hi = alloc.problem_rows(dynamics.stance, dynamics.nv)
    n = B.shape[1]
    H = np.diag(alloc.weights.vector(dynamics.stance))
    qp = proxsuite.proxqp.dense.QP(n, B.shape[0], C.shape[0])
    qp.settings.primal_infeasibility_solving = True
    qp.settings.eps_abs = 1e-9
    qp.settings.max_iter = 1_000
    qp.settings.max_iter_in = 200
    qp.init(H, np.zeros(n), B, u_hat, C, lo, hi)
    qp.solve()
    return np.array(qp.results.x), str(qp.results.info.status).split(".")[-1]


def violation(alloc: QPAllocator, dynamics, u: np.ndarray) -> float:
    """Largest violation [N or N m] of a cone facet, a normal-force or a torque limit by u."""
    C, lo, hi = alloc.problem_rows(dynamics.stance, dynamics.nv)
    Cu = C @ u
    return float(max(0.0, np.max(lo - Cu), np.max(Cu - hi)))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--duration", type=float, default=4.0)
    p.add_argument("--limit", type=int, default=None, help="compare only the first N steps")
    args = p.parse_args()
    robot = robots.load("crocodile")
    alloc = Recording(robot, mu=0.5)
    simulate(
        robot,
        VFFASA(robot),
        alloc,
        make_scenario("paper", robot, args.duration),
        noise="low",
        seed=0,
    )
    diffs, ours, theirs, residual_ours, residual_theirs = [], [], [], [], []
    statuses: dict[str, int] = {}
    for dyn, u_hat, out in alloc.relaxed_steps[: args.limit]:
        x, status = closest_feasible(alloc, dyn, u_hat)
        statuses[status] = statuses.get(status, 0) + 1
        diffs.append(float(np.max(np.abs(x - out.u))))
        ours.append(violation(alloc, dyn, out.u))
        theirs.append(violation(alloc, dyn, x))
        residual_ours.append(float(np.linalg.norm(out.residual)))
        k = len(dyn.stance)
        gf = np.einsum("kin,ki->n", dyn.foot_jacobians, x[: 3 * k].reshape(k, 3))
        gf[6:] += x[3 * k :]
        residual_theirs.append(float(np.linalg.norm(gf - u_hat)))
    n = len(diffs)
    print(f"relaxed steps: {len(alloc.relaxed_steps)}, compared: {n}, ProxSuite status {statuses}")
    if n:
        print(f"max |u_proxsuite - u_ours|       {max(diffs):.3g} (median {np.median(diffs):.3g})")
        print(f"steps within 1e-3               {sum(d <= 1e-3 for d in diffs)} of {n}")
        print(f"max limit violation, ours       {max(ours):.3g}")
        print(f"max limit violation, ProxSuite  {max(theirs):.3g}")
        print(f"steps ProxSuite violates >1e-6  {sum(v > 1e-6 for v in theirs)} of {n}")
        print(f"median |B u - u_hat|, ours      {np.median(residual_ours):.3g}")
        print(f"median |B u - u_hat|, ProxSuite {np.median(residual_theirs):.3g}")


if __name__ == "__main__":
    main()
