"""Why the momentum observer worsens VF-FASA's tracking on MuJoCo (issue 17): what d̂ contains.

Run: ``python benchmarks/observer_mujoco_diagnosis.py [--seed 0] [--noise low]``.

On MuJoCo (``crocodile-full``: the whole URDF, articulated legs held by the leg layer, soft
contacts), VF-FASA with the paper's diagonal model, the QP, a 50-N push, the paper's timeline:

1. **Is the observer fed consistently?** One run *without* the observer; on its logged true
   states and the B̂ u its QP commanded, the residual of the controller's full rigid-body model,
   ``M_w ẍ − T (B̂u + f_r − nle + M κ)`` (ẍ by differencing the logged world-aligned velocity),
   first-order filtered at K, against both observers replayed offline on the same ticks
   (correlation and standard deviation over the sine, 2–3.9 s, per coordinate).
2. **What does d̂ contain during the sine?** A least-squares fit of the closed-loop d̂_yaw and of
   the yaw error on [ψ_ref, ψ̇_ref, ψ̈_ref, 1].
3. **Which part of the design makes it worse?** The same run with the diagonal observer (the
   library's), with the full-model observer under the same diagonal controller, and with the
   diagonal observer at half the bandwidth.

Prints one table; writes nothing.
"""

from __future__ import annotations

import argparse
import math
import warnings
from typing import Any

import numpy as np

NAMES = ("n_x", "n_y", "n_z", "F_x", "F_y", "F_z", "τ_f1", "τ_h1")


def _run(noise: str, seed: int, observer: str | None, bandwidth: float = 50.0) -> Any:
    """One MuJoCo run; ``observer``: None, "diagonal" (the library's, as the controller's model)
    or "full" (the full-model observer under the same diagonal controller)."""
    from vffasa import robots
    from vffasa.allocation import make_allocator
    from vffasa.controllers import VFFASA
    from vffasa.experiment import DEFAULT_CONE_MARGIN, allocator_mu
    from vffasa.observers import ForceLimits, MomentumObserver
    from vffasa.sim import make_scenario
    from vffasa.sim.mujoco_loop import simulate_mujoco

    robot = robots.load("crocodile-full")
    alloc = make_allocator("qp", robot, mu=allocator_mu(0.5, DEFAULT_CONE_MARGIN))
    obs = None
    if observer is not None:
        obs = MomentumObserver(robot, bandwidth, limits=ForceLimits.of(alloc, mu=0.5))
    ctrl = VFFASA(robot, diagonal_inertia=True, observer=obs)
    if obs is not None and observer == "full":
        obs.diagonal_inertia = False  # after attaching: estimate d of the full model
    scenario = make_scenario("paper", robot, push_force=(0.0, 50.0, 0.0))
    return simulate_mujoco(robot, ctrl, alloc, scenario, noise=noise, seed=seed, mu=0.5)


def _offline(run: Any, k: float = 50.0) -> dict[str, np.ndarray]:
    """Residual truth (filtered) and both observers replayed on a run's logged ticks."""
    from vffasa import robots
    from vffasa.allocation import mapping_matrix
    from vffasa.observers import MomentumObserver

    robot = robots.load("crocodile-full")
    a = run.arrays
    t = a["t"]
    dt = float(t[1] - t[0])
    n, m = t.size, robot.nv
    truth = np.zeros((n, m))
    est = {"diagonal": np.zeros((n, m)), "full": np.zeros((n, m))}
    obs = {
        "diagonal": MomentumObserver(robot, k, diagonal_inertia=True),
        "full": MomentumObserver(robot, k),
    }
    prev = None
    for i in range(n - 1):
        st = a["stance"][i]
        dyn = robot.dynamics(
            a["q"][i],
            a["v"][i],
            [f for f, s in zip(robot.foot_names, st, strict=True) if s],
            a["anchors"][i][st],
        )
        u = mapping_matrix(dyn) @ np.concatenate(
            [a["forces_cmd"][i][st].ravel(), a["torques_cmd"][i]]
        )
        for key, o in obs.items():
            est[key][i] = o.update(dyn, prev, dt).paper
        prev = u
        R = dyn.rotation
        T = np.zeros((m, m))
        T[0:3, 3:6], T[3:6, 0:3], T[6:, 6:] = R, R, np.eye(m - 6)
        v = a["v"][i]
        kappa = np.zeros(m)
        kappa[:3] = np.cross(v[3:6], v[:3])
        xdd = (a["xd"][i + 1] - a["xd"][i]) / dt
        truth[i] = T @ dyn.M @ T.T @ xdd - T @ (u + dyn.damping_force - dyn.nle + dyn.M @ kappa)
    al = math.exp(-k * dt)
    filt = np.zeros_like(truth)
    for i in range(1, n):
        filt[i] = al * filt[i - 1] + (1 - al) * truth[i - 1]
    return {"t": t, "truth": filt, **est}


def _fit(run: Any, y: np.ndarray) -> np.ndarray:
    a = run.arrays
    t = a["t"]
    dt = float(t[1] - t[0])
    sel = (t >= 2.2) & (t <= 3.9)
    psi = a["x_ref"][:, 2]
    dpsi = np.gradient(psi, dt)
    X = np.column_stack([psi, dpsi, np.gradient(dpsi, dt), np.ones_like(psi)])[sel]
    return np.linalg.lstsq(X, y[sel], rcond=None)[0]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--noise", default="low", choices=("none", "low", "high"))
    args = parser.parse_args()
    warnings.simplefilter("ignore")
    plain = _run(args.noise, args.seed, None)
    off = _offline(plain)
    sel = (off["t"] >= 2.0) & (off["t"] <= 3.9)
    print("1. Offline on the run without the observer (2-3.9 s): filtered residual of the full")
    print("   model vs each observer replayed (std [N m, N] and correlation)")
    print(f"   {'coord':6s} {'truth':>7s} {'full':>7s} {'corr':>6s} {'diagonal':>9s} {'corr':>6s}")
    for j, name in enumerate(NAMES):
        tr, fu, dg = off["truth"][sel, j], off["full"][sel, j], off["diagonal"][sel, j]
        print(
            f"   {name:6s} {tr.std():7.2f} {fu.std():7.2f} {np.corrcoef(tr, fu)[0, 1]:6.3f} "
            f"{dg.std():9.2f} {np.corrcoef(tr, dg)[0, 1]:6.3f}"
        )
    print("2./3. Closed loop: yaw RMSE over 2-4 s, and fits on [psi, dpsi, ddpsi, 1] (2.2-3.9 s)")
    for label, run in (
        ("no observer", plain),
        ("diagonal observer (library)", _run(args.noise, args.seed, "diagonal")),
        ("full-model observer", _run(args.noise, args.seed, "full")),
        ("diagonal observer, K = 25", _run(args.noise, args.seed, "diagonal", 25.0)),
    ):
        if run.status != "ok":
            print(f"   {label:30s} {run.status}")
            continue
        a = run.arrays
        t = a["t"]
        e = (a["x"] - a["x_ref"])[:, 2]
        rmse = math.degrees(math.sqrt(float(np.mean(e[(t >= 2) & (t <= 4)] ** 2))))
        ce = _fit(run, e)
        line = (
            f"   {label:30s} yaw RMSE {rmse:.4f} deg; error per psi_dd {ce[2]:+.5f} rad/(rad/s²), "
            f"per psi_d {ce[1]:+.5f} s"
        )
        if "d_hat" in a:
            cd = _fit(run, a["d_hat"][:, 2])
            line += f"; d̂_yaw per psi_dd {cd[2]:+.3f} N m s², per psi_d {cd[1]:+.3f} N m s"
        print(line)


if __name__ == "__main__":
    main()
