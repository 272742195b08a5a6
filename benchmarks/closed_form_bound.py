"""How close can a Python control step come to the closed-form floor? A fused lower bound.

Issue 13 asks for the pseudoinverse step's median at most 3x the *closed-form floor*: the bare
Pinocchio pass (``computeAllTerms`` and the SO(3) ``log3`` of the error) plus the LAPACK solve of
eq. (37) (``dposv``), as ``vffasa bench`` times it. This script measures, on the same logged states
and in one loop (each tick runs the three, so they see the same caches and machine load):

* ``floor`` — the bench's closed-form floor, line for line;
* ``fused`` — the least Python a VF-FASA (full model) + pseudoinverse step can be: the same maths
  as :class:`vffasa.ControlStep` written as one function over preallocated buffers, with **no**
  input validation, no reduction of a measured state, no result objects and no timing — what no
  library step can ship, so a bound, not a candidate;
* ``step`` — :class:`vffasa.ControlStep` (VF-FASA +
  :class:`vffasa.allocation.WeightedPseudoInverse`).

The fused u is checked against the step's on every tick (1e-9), so the bound computes the same
thing. Wall time (``time.perf_counter``, as the bench), the best of ``--passes`` passes' medians,
after 10 warm-up ticks.

    python benchmarks/closed_form_bound.py [--robot crocodile-published] [--passes 3]
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np
import pinocchio as pin
from scipy.linalg import lapack

from vffasa import Contacts, ControlStep, MeasuredState, robots
from vffasa.allocation import make_allocator, mapping_matrix
from vffasa.controllers import make_controller
from vffasa.errors import PhysicalInertiaWarning
from vffasa.robot import _POINT_MAP
from vffasa.sim import make_scenario, simulate

WARMUP = 10


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="crocodile-published")
    parser.add_argument("--passes", type=int, default=3)
    args = parser.parse_args()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PhysicalInertiaWarning)
        robot = robots.load(args.robot)
    scenario = make_scenario("paper", robot)
    run = simulate(
        robot,
        make_controller("vf-fasa", robot),
        make_allocator("pinv", robot),
        scenario,
        noise="low",
        seed=0,
    )
    a = run.arrays
    feet = robot.foot_names
    ticks = [
        int(k) for k in np.flatnonzero(np.isfinite(a["step_time"])) if bool(a["stance"][k].all())
    ]
    reference = scenario.reference_function(robot)
    refs = [reference(float(a["t"][k])) for k in ticks]
    model, data = robot.model, robot.data
    nv, k, nt = robot.nv, len(feet), robot.n_torso
    m = 3 * k + nt
    # Buffers of the fused step (what a C++ step would own).
    x4 = np.ones((k, 4))
    mask = np.repeat(robot.support_mask(tuple(f.joint_id for f in robot.feet)), 3, axis=1).reshape(
        k, 3 * nv
    )
    Bt = np.zeros((m, nv))
    Bt[3 * k :, nv - nt :] = np.eye(nt)
    Bf = Bt[: 3 * k]
    T = np.zeros((nv, nv))
    T[6:, 6:] = np.eye(nt)
    ctrl = make_controller("vf-fasa", robot)
    qidx, a0, a1 = ctrl._qidx, ctrl._a0, ctrl._a1  # the law's own constants
    neg_damping = -np.asarray(robot.damping, dtype=float)
    dposv = lapack.dposv
    J, M, nle = data.J, data.M, data.nle
    clock = time.perf_counter
    eye = np.eye(3)

    def fused(q: np.ndarray, v: np.ndarray, pos: np.ndarray, rq, rv, ra, rd_t) -> np.ndarray:
        pin.computeAllTerms(model, data, q, v)
        R = J[:3, :3]
        x4[:, 1:] = pos
        jac = x4 @ (_POINT_MAP @ J).reshape(4, -1)
        jac *= mask
        Bf[:] = jac.reshape(3 * k, nv)
        T[0:3, 3:6] = R
        T[3:6, 0:3] = R
        e = q[qidx]
        e -= rq
        e[0:3] = pin.log3(R @ rd_t)
        ed = T @ v
        ed -= rv
        x = ra - a0 * e
        x -= a1 * ed
        acc = T.T @ x
        v0, v1, v2, w0, w1, w2 = v[:6].tolist()
        acc[0] -= w1 * v2 - w2 * v1
        acc[1] -= w2 * v0 - w0 * v2
        acc[2] -= w0 * v1 - w1 * v0
        u_hat = M @ acc
        u_hat += nle
        u_hat -= neg_damping * v
        _, y, _ = dposv(Bt.T @ Bt, u_hat, lower=1, overwrite_a=1)
        return Bt @ y

    best: dict[str, float] = {}
    worst_diff = 0.0
    for _ in range(args.passes):
        step = ControlStep(robot, make_controller("vf-fasa", robot), make_allocator("pinv", robot))
        t = {"floor": [], "fused": [], "step": []}
        for k_, ref in zip(ticks, refs, strict=True):
            q, v, pos = a["q"][k_], a["v"][k_], a["anchors"][k_]
            rd_t = np.asarray(pin.rpy.rpyToMatrix(*ref.q_d[:3].tolist())).T.copy()
            state = MeasuredState.from_arrays(q, v, robot.torso_joints)
            contacts = Contacts.flat(feet, pos)
            dyn = robot.dynamics(q, v, feet, pos)
            B = mapping_matrix(dyn)
            B_t, R, u_log = np.ascontiguousarray(B.T), dyn.rotation, a["u_hat"][k_]
            c0 = clock()  # the bench's closed-form floor, line for line
            pin.computeAllTerms(model, data, q, v)
            pin.log3(R @ eye)
            dposv(B @ B_t, u_log, lower=1, overwrite_a=1)
            c1 = clock()
            u_f = fused(q, v, pos, ref.q_d, ref.v_d, ref.a_d, rd_t)
            c2 = clock()
            out = step(state, contacts, ref)
            c3 = clock()
            t["floor"].append(c1 - c0)
            t["fused"].append(c2 - c1)
            t["step"].append(c3 - c2)
            u_s = np.concatenate([out.forces.ravel(), out.torso_torques])
            worst_diff = max(worst_diff, float(np.max(np.abs(u_f - u_s))))
        for name, vals in t.items():
            med = float(np.median(np.array(vals[WARMUP:]))) * 1e6
            best[name] = min(best.get(name, np.inf), med)
    if worst_diff > 1e-9:
        raise SystemExit(f"the fused step disagrees with ControlStep by {worst_diff:.3g} N")
    print(f"{args.robot}, {len(ticks)} full-stance ticks, wall-time medians (best of passes):")
    for name in ("floor", "fused", "step"):
        print(f"  {name:6s} {best[name]:6.2f} us  = {best[name] / best['floor']:4.2f} x floor")
    print(f"  fused u vs ControlStep u: max |diff| {worst_diff:.2g} N")


if __name__ == "__main__":
    main()
