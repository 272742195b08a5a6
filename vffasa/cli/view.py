"""The ``vffasa view`` and ``vffasa plot`` sub-commands (:mod:`vffasa.viz`).

The main command calls :func:`register` with its sub-parser object; each sub-command's ``func``
returns an exit status and raises :class:`~vffasa.errors.VFFASAError` on bad input (a missing or
corrupt log raises :class:`~vffasa.errors.LogError`), which the main command prints on one line.
meshcat and matplotlib are imported only when a command needs them.
"""

from __future__ import annotations

import argparse
import signal
import time
from pathlib import Path
from typing import Any

from vffasa.cli import _types as ct
from vffasa.errors import VFFASAError
from vffasa.sim.log import Run

__all__ = ["cmd_plot", "cmd_view", "register"]


def register(subparsers: Any) -> None:
    """Add the ``view`` and ``plot`` sub-commands to an argparse sub-parser object."""
    p = subparsers.add_parser(
        "view",
        help="replay a run in the browser (meshcat on 127.0.0.1), or export it as one HTML file",
        description="Replay RUN.npz as a meshcat animation: serve it on 127.0.0.1 until Ctrl-C, "
        "or with --html write one self-contained HTML file that needs no server or network.",
    )
    p.add_argument("run", help="run log (.npz) written by vffasa simulate")
    p.add_argument("--html", metavar="OUT.html", default=None, help="write a static HTML replay")
    p.add_argument(
        "--port",
        type=ct.port,
        default=None,
        help="web server port (default: the first free from 7000)",
    )
    p.add_argument("--fps", type=ct.positive_float, default=30.0, help="animation frame rate [Hz]")
    p.add_argument(
        "--force-scale",
        type=ct.positive_float,
        default=None,
        help="force arrow length per newton [m/N]",
    )
    p.add_argument(
        "--robot", default=None, help="built-in robot or URDF (default: the one in the log)"
    )
    p.set_defaults(func=cmd_view)

    p = subparsers.add_parser(
        "plot",
        help="plot runs: states vs references, forces and friction, allocation status",
        description="Write PNG figures of one or more runs (overlaid) to a directory.",
    )
    p.add_argument("runs", nargs="+", help="run logs (.npz)")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--labels", nargs="+", default=None, help="one label per run")
    p.set_defaults(func=cmd_plot)


def cmd_view(args: argparse.Namespace) -> int:
    """``vffasa view RUN.npz [--html OUT.html] [--port PORT]``."""
    run = Run.load(args.run)
    from vffasa.viz import meshcat_viewer as mv  # meshcat: only for this command

    if args.fps <= 0:
        raise VFFASAError(f"--fps {args.fps}: expected a frame rate > 0 [Hz]")
    if args.html:
        t0 = time.perf_counter()
        rep = mv.export_html(run, args.html, args.robot, args.fps, args.force_scale)
        size = Path(args.html).stat().st_size
        print(
            f"wrote {args.html} ({size / 1e6:.2f} MB, {len(rep.frames)} frames, "
            f"{time.perf_counter() - t0:.2f} s)"
        )
        _report_reach(rep)
        return 0
    server, rep = mv.replay(run, args.robot, args.port, args.fps, args.force_scale)

    def stop(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, stop)  # a terminated view also stops its server
    try:
        print(f"replay of {args.run} at {server.web_url}  (Ctrl-C to stop)", flush=True)
        _report_reach(rep)
        while server.process.poll() is None:
            time.sleep(0.5)
        raise VFFASAError("the meshcat server stopped")
    except KeyboardInterrupt:
        return 0
    finally:
        signal.signal(signal.SIGTERM, previous)
        server.close()


def _report_reach(rep: Any) -> None:
    for foot, res in rep.unreachable.items():
        print(f"  foot {foot} out of reach at some frames (up to {res * 1e3:.1f} mm): marked")


def cmd_plot(args: argparse.Namespace) -> int:
    """``vffasa plot RUN.npz [RUN2.npz ...] --out DIR [--labels ...]``."""
    runs = [Run.load(p) for p in args.runs]
    from vffasa.viz.plots import plot_runs  # matplotlib: only for this command

    for path in plot_runs(runs, args.out, args.labels):
        print(path)
    return 0
