"""``vffasa simulate``: one seeded run of a controller, an allocator and a scenario."""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any

from vffasa.allocation import ALLOCATORS
from vffasa.cli import _types as ct
from vffasa.cli._common import (
    add_ground_arguments,
    add_observer_arguments,
    add_plant_argument,
    add_robot_arguments,
    load_poles_option,
    observer_params,
)
from vffasa.cli.crawl import register_simulate_options, spec_fields
from vffasa.controllers import CONTROLLERS
from vffasa.errors import VFFASAError
from vffasa.experiment import RunSpec, build_robot, execute
from vffasa.paper import CONTROLLER_PARAMS
from vffasa.sim.log import check_writable_file
from vffasa.sim.noise import NOISE_LEVELS
from vffasa.sim.scenarios import SCENARIOS

__all__ = ["cmd_simulate", "print_metrics", "register"]


def register(subparsers: Any) -> None:
    """Add the ``simulate`` sub-command to an argparse sub-parser object."""
    p = subparsers.add_parser("simulate", help="simulate one run and print its metrics")
    p.add_argument("--controller", choices=sorted(CONTROLLERS), default="vf-fasa")
    p.add_argument("--allocator", choices=sorted(ALLOCATORS), default="qp")
    p.add_argument("--scenario", choices=SCENARIOS, default="paper")
    p.add_argument("--noise", choices=list(NOISE_LEVELS), default="low")
    p.add_argument("--seed", type=ct.seed, default=0)
    add_robot_arguments(p)
    p.add_argument(
        "--controller-model",
        choices=["full", "diagonal"],
        default="full",
        help="the controller's inertia: full M, or its diagonal as in the paper's simulation",
    )
    p.add_argument("--poles", default=None, help="JSON file of VF-FASA poles")
    add_observer_arguments(p)
    p.add_argument(
        "--duration", type=ct.positive_float, default=None, help="override the duration [s]"
    )
    add_ground_arguments(p)
    p.add_argument("--velocity", choices=["true", "filtered"], default="true")
    add_plant_argument(p)
    register_simulate_options(p)
    p.add_argument("--out", default=None, help="write the run log (.npz)")
    p.add_argument("--csv", default=None, help="also export the log as CSV")
    p.add_argument("--json", action="store_true", help="print the metrics as JSON")
    p.add_argument("--view", action="store_true", help="stream the run to meshcat as it runs")
    p.add_argument(
        "--fast", action="store_true", help="with --view: as fast as possible, not real time"
    )
    p.set_defaults(func=cmd_simulate)


def print_metrics(metrics: dict[str, Any], stream: Any = None) -> None:
    """Human-readable summary of one run's metrics."""
    out = stream or sys.stdout
    status = metrics.get("status")
    line = f"status           {status}"
    if metrics.get("message"):
        line += f" ({metrics['message']})"
    print(line, file=out)
    st = metrics.get("standing")
    if st:
        rise = st.get("rise_time_s")
        rise_txt = f"{rise:.3f} s" if rise is not None else "never within 1 mm"
        print(
            f"standing         rise time {rise_txt}, final p_z {st['final_pz_mm']:.1f} mm",
            file=out,
        )
    pu = metrics.get("push")
    if pu:

        def f(x: object, unit: str) -> str:
            return f"{x:.3f} {unit}" if isinstance(x, float) else "not recovered"

        force = pu.get("force_N")
        applied = f"{math.hypot(*force):.1f} N applied; " if force else ""
        print(
            f"push             {applied}peak p_y {pu['peak_py_mm']:.1f} mm, back within 2 mm in "
            f"{f(pu['recovery_s'], 's')}; roll overshoot {pu['roll_overshoot_deg']:.2f}°, "
            f"back within 0.5° in {f(pu['roll_recovery_s'], 's')}",
            file=out,
        )
    tr = metrics.get("tracking")
    if tr:
        rm = tr["rmse"]
        print("tracking RMSE    " + ", ".join(f"{k} {v:.3g}" for k, v in rm.items()), file=out)
    cr = metrics.get("crawl")
    if cr:

        def n(key: str, fmt: str) -> str:
            x = cr.get(key)
            return format(x, fmt) if isinstance(x, (int, float)) else "—"

        print(
            f"crawl            {n('distance_mm', '.0f')} of {n('distance_commanded_mm', '.0f')} mm "
            f"on {cr.get('terrain')} (mu {cr.get('mu')}), base RMSE {n('rmse_position_mm', '.2f')}"
            f" mm / {n('rmse_attitude_deg', '.2f')}°, min margin {n('min_margin_mm', '.1f')} mm, "
            f"largest transition jump {n('max_transition_jump_n', '.1f')} N, {cr.get('slips')} "
            f"slip samples, {n('relaxed_pct', '.1f')} % relaxed"
            f"{' — INFEASIBLE: the slope needs more friction' if cr.get('infeasible') else ''}",
            file=out,
        )
    fa = metrics.get("fault")
    if fa:
        print("fault            " + ", ".join(f"{k} {v:.3g}" for k, v in fa.items()), file=out)
    ts = metrics.get("step_time")
    if ts:
        print(
            f"step time        median {ts['median_us']:.0f} µs, p99 {ts['p99_us']:.0f} µs, "
            f"max {ts['max_us']:.0f} µs; {ts['within_1ms_pct']:.1f} % within 1 ms",
            file=out,
        )


def cmd_simulate(args: argparse.Namespace) -> int:
    """``vffasa simulate ...``: one run, its metrics printed (or as JSON), its log written."""
    robot_name = getattr(args, "urdf", None) or args.robot or "crocodile"
    params: dict[str, object] = {}
    if args.controller_model == "diagonal":
        params.update(CONTROLLER_PARAMS.get(args.controller, {}))
    poles = load_poles_option(args.poles)
    if poles is not None:
        if args.controller != "vf-fasa":
            raise VFFASAError("--poles applies to --controller vf-fasa")
        params["poles"] = poles
    params.update(observer_params(args))
    crawl = spec_fields(args)
    crawl.pop("mu", None)  # passed below for every scenario
    spec = RunSpec(
        **crawl,
        controller=args.controller,
        allocator=args.allocator,
        scenario=args.scenario,
        noise=args.noise,
        seed=args.seed,
        robot=robot_name,
        torso_joints=tuple(args.torso_joints) if args.torso_joints is not None else None,
        feet=args.feet,
        srdf=args.srdf,
        srdf_state=args.srdf_state,
        controller_params=params,
        duration=args.duration,
        push_force=(0.0, args.push, 0.0) if args.push is not None else None,
        scale_push=True if args.scale_push else None,
        mu=args.mu,
        cone_margin=args.cone_margin,
        velocity=args.velocity,
        label=f"{args.controller}+{args.observer}" if args.observer != "none" else "",
        plant=args.plant,
    )
    if args.csv:
        check_writable_file(args.csv, "--csv")  # before the run, not after it
    observers = []
    view = None
    if args.view:
        from vffasa.viz.meshcat_viewer import live_observer  # meshcat: only with --view

        robot = build_robot(spec.robot, spec.torso_joints, spec.feet, spec.srdf, spec.srdf_state)
        view = live_observer(robot, realtime=not args.fast)
        observers.append(view.observer)
    try:
        run, metrics = execute(spec, args.out, observers=observers)
    finally:
        if view is not None:
            view.close()
    if args.csv:
        run.to_csv(args.csv)
    if args.json:
        print(json.dumps(metrics, indent=2, default=float))
    else:
        print(f"run              {spec.key} on {robot_name}, seed {spec.seed}")
        print_metrics(metrics)
        if args.out:
            print(f"log              {args.out}")
    return 0 if run.status == "ok" else 1
