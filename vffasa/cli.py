"""The ``vffasa`` command.

Every sub-command reports bad input on one line (``vffasa: error: ...``) and exits with status 2;
a traceback means a bug in vffasa.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from typing import NoReturn

import numpy as np

from vffasa.errors import VFFASAError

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
    p.add_argument(
        "--srdf", default=None, help="SRDF whose group state is the reference pose (URDF only)"
    )
    p.add_argument("--srdf-state", default="standing", help="SRDF group state (default standing)")


def add_observer_arguments(p: argparse.ArgumentParser) -> None:
    """``--observer`` and ``--observer-bandwidth`` (VF-FASA and DC-PD)."""
    from vffasa.observers import DEFAULT_BANDWIDTH, OBSERVERS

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
    """Controller parameters from ``--observer`` / ``--observer-bandwidth``."""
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


def robot_from_args(args: argparse.Namespace):  # -> Robot
    """Build the robot the arguments name (inertia warnings are reported by ``info``)."""
    from vffasa.experiment import build_robot

    target = getattr(args, "urdf", None) or args.robot or "crocodile"
    return build_robot(target, args.torso_joints, args.feet, args.srdf, args.srdf_state)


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


def _print_metrics(metrics: dict, stream=None) -> None:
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

        print(
            f"push             peak p_y {pu['peak_py_mm']:.1f} mm, back within 2 mm in "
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


def _load_poles(path: str | None) -> list[float] | None:
    if path is None:
        return None
    import json
    from pathlib import Path

    try:
        data = json.loads(Path(path).read_text())
    except (OSError, ValueError) as exc:
        raise VFFASAError(f"cannot read poles file {path}: {exc}") from None
    poles = data.get("poles") if isinstance(data, dict) else data
    if not isinstance(poles, list) or not all(isinstance(p, (int, float)) for p in poles):
        raise VFFASAError(
            f"poles file {path}: expected a JSON list of numbers or {{'poles': [...]}}"
        )
    return [float(p) for p in poles]


def _cmd_simulate(args: argparse.Namespace) -> int:
    import json

    from vffasa.experiment import RunSpec, execute
    from vffasa.reproduce import PAPER_CONTROLLER_PARAMS

    robot_name = getattr(args, "urdf", None) or args.robot or "crocodile"
    params: dict[str, object] = {}
    if args.controller_model == "diagonal":
        params.update(PAPER_CONTROLLER_PARAMS.get(args.controller, {}))
    poles = _load_poles(args.poles)
    if poles is not None:
        if args.controller != "vf-fasa":
            raise VFFASAError("--poles applies to --controller vf-fasa")
        params["poles"] = poles
    params.update(observer_params(args))
    from vffasa.sim.crawl_cli import spec_fields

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
        mu=args.mu,
        velocity=args.velocity,
        label=f"{args.controller}+{args.observer}" if args.observer != "none" else "",
    )
    observers = []
    view = None
    if args.view:
        from vffasa.experiment import build_robot
        from vffasa.viz.commands import live_observer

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
        _print_metrics(metrics)
        if args.out:
            print(f"log              {args.out}")
    return 0 if run.status == "ok" else 1


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from vffasa.reproduce import reproduce

    result = reproduce(
        args.out,
        quick=args.quick,
        workers=args.workers,
        seed=args.seed,
        poles=_load_poles(args.poles),
        progress=not args.no_progress,
    )
    m = result.metrics
    print(f"wrote {len(result.files)} files to {result.out} in {result.wall_time_s:.1f} s")
    print(f"report           {result.out / 'report.md'}")
    for label, claims in (
        ("claims (pinv, the paper's setting)", m["claims"]),
        ("claims (qp)", m["claims_qp"]),
        ("claims (pinv, full M)", m.get("claims_full_m") or {}),
        ("claims (qp, full M)", m.get("claims_full_m_qp") or {}),
    ):
        if not claims:
            continue
        held = sum(1 for v in claims.values() if v)
        print(
            f"{label:<35} {held}/{len(claims)} of the paper's claims hold: "
            + ", ".join(f"{k}={'yes' if v else 'no'}" for k, v in claims.items())
        )
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The ``vffasa`` argument parser."""
    from vffasa import __version__

    parser = _Parser(
        prog="vffasa",
        description="VF-FASA force-allocation control for legged robots with an actuated torso: "
        "reproduce the paper, simulate, view, sweep and tune.",
    )
    parser.add_argument("--version", action="version", version=f"vffasa {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("info", help="summarize a robot: DoF, feet, mass, mapping rank, inertias")
    add_robot_arguments(p, positional=True)
    p.set_defaults(func=_cmd_info)

    from vffasa.allocation import ALLOCATORS
    from vffasa.controllers import CONTROLLERS
    from vffasa.sim.noise import NOISE_LEVELS
    from vffasa.sim.scenarios import SCENARIOS

    p = sub.add_parser("simulate", help="simulate one run and print its metrics")
    p.add_argument("--controller", choices=sorted(CONTROLLERS), default="vf-fasa")
    p.add_argument("--allocator", choices=sorted(ALLOCATORS), default="qp")
    p.add_argument("--scenario", choices=SCENARIOS, default="paper")
    p.add_argument("--noise", choices=list(NOISE_LEVELS), default="low")
    p.add_argument("--seed", type=int, default=0)
    add_robot_arguments(p)
    p.add_argument(
        "--controller-model",
        choices=["full", "diagonal"],
        default="full",
        help="the controller's inertia: full M, or its diagonal as in the paper's simulation",
    )
    p.add_argument("--poles", default=None, help="JSON file of VF-FASA poles")
    add_observer_arguments(p)
    p.add_argument("--duration", type=float, default=None, help="override the duration [s]")
    p.add_argument("--push", type=float, default=None, help="lateral push force [N] (default 100)")
    p.add_argument("--mu", type=float, default=0.5, help="ground friction coefficient")
    p.add_argument("--velocity", choices=["true", "filtered"], default="true")
    from vffasa.sim.crawl_cli import register_simulate_options

    register_simulate_options(p)
    p.add_argument("--out", default=None, help="write the run log (.npz)")
    p.add_argument("--csv", default=None, help="also export the log as CSV")
    p.add_argument("--json", action="store_true", help="print the metrics as JSON")
    p.add_argument("--view", action="store_true", help="stream the run to meshcat as it runs")
    p.add_argument(
        "--fast", action="store_true", help="with --view: as fast as possible, not real time"
    )
    p.set_defaults(func=_cmd_simulate)

    p = sub.add_parser("reproduce", help="reproduce the paper's experiments and write a report")
    p.add_argument("--out", default="vffasa-reproduction", help="output directory")
    p.add_argument("--quick", action="store_true", help="a short version for smoke tests")
    p.add_argument("--workers", type=int, default=None, help="worker processes")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--poles", default=None, help="JSON file of VF-FASA poles")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_reproduce)

    from vffasa.bench import register as register_bench
    from vffasa.sweep import register as register_sweep
    from vffasa.tune import register as register_tune
    from vffasa.viz.commands import register as register_viz

    register_viz(sub)
    register_sweep(sub)
    register_tune(sub)
    register_bench(sub)
    return parser


def run_standalone(
    command: str,
    register: Callable[[argparse._SubParsersAction], None],
    argv: Sequence[str] | None = None,
) -> int:
    """Run one sub-command on its own (``python -m vffasa.sweep ...``), with the CLI's errors."""
    parser = _Parser(prog="vffasa")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    register(sub)
    return main([command, *(sys.argv[1:] if argv is None else argv)], parser)


def main(argv: Sequence[str] | None = None, parser: argparse.ArgumentParser | None = None) -> int:
    """Run the ``vffasa`` command (or ``parser``'s); returns the exit status."""
    parser = parser or build_parser()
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
