"""The crawl's command-line options and its part of ``vffasa reproduce`` (section V.C, Fig. 7(e)).

:func:`register_simulate_options` adds ``--terrain``, ``--slope-deg``, ``--slope-direction``,
``--mu`` (when the parser lacks it) and ``--cycles`` to a ``simulate`` parser;
:func:`spec_fields` maps the parsed arguments to :class:`vffasa.experiment.RunSpec` fields.
:func:`crawl_reproduction` runs the crawl of ``reproduce`` (VF-FASA + QP on flat ground), writes
the Fig. 7(e) analogue and returns its metrics.
"""

from __future__ import annotations

import argparse
import io
import time
import warnings
from pathlib import Path
from typing import Any

from vffasa import cli_types as ct
from vffasa.sim.terrain import SLOPE_DIRECTIONS, TERRAINS

__all__ = ["crawl_reproduction", "plot_crawl_forces", "register_simulate_options", "spec_fields"]


def register_simulate_options(parser: argparse.ArgumentParser) -> None:
    """Add the crawl's options to a ``simulate`` parser (used with ``--scenario crawl``).

    Adds ``--terrain {flat,rugged,slope}``, ``--slope-deg``, ``--slope-direction
    {up,down,across}``, ``--cycles`` and, unless the parser already has it, ``--mu``.
    """
    g = parser.add_argument_group("crawl (--scenario crawl)")
    g.add_argument("--terrain", choices=TERRAINS, default="flat", help="ground (default flat)")
    g.add_argument(
        "--slope-deg", type=ct.finite_float, default=20.0, help="slope angle [deg] (default 20)"
    )
    g.add_argument(
        "--slope-direction",
        choices=SLOPE_DIRECTIONS,
        default="up",
        help="walking direction relative to the slope (default up)",
    )
    g.add_argument("--cycles", type=ct.positive_int, default=3, help="gait cycles (default 3)")
    if not any("--mu" in a.option_strings for a in parser._actions):
        g.add_argument(
            "--mu",
            type=ct.positive_float,
            default=0.5,
            help="ground friction coefficient (default 0.5)",
        )


def spec_fields(args: argparse.Namespace) -> dict[str, Any]:
    """RunSpec fields of the parsed crawl options (empty unless ``--scenario crawl``).

    Returns:
        ``terrain``, ``slope_deg``, ``slope_direction``, ``cycles`` and ``mu``, to pass as
        ``RunSpec(..., **spec_fields(args))``.
    """
    if getattr(args, "scenario", None) != "crawl":
        return {}
    return {
        "terrain": args.terrain,
        "slope_deg": float(args.slope_deg),
        "slope_direction": args.slope_direction,
        "cycles": int(args.cycles),
        "mu": float(args.mu),
    }


def plot_crawl_forces(run: Any, path: str | Path) -> Path:
    """Fig. 7(e) analogue: vertical forces of the right legs through the gait's phases.

    Written atomically as PNG. Needs matplotlib (the ``vffasa`` core dependency).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from vffasa.sim.log import atomic_write

    t = run["t"]
    feet = run.foot_names
    fig, ax = plt.subplots(figsize=(8.0, 3.2))
    for name, color in (("rf", "tab:red"), ("rh", "tab:blue")):
        if name in feet:
            ax.plot(
                t,
                run["forces"][:, feet.index(name), 2],
                color=color,
                lw=1.0,
                label=f"$^w f_{{{name}}}^z$",
            )
    phases = run.metadata.get("scenario", {}).get("phases", {})
    shades = {"standing": "0.92", "transition": "0.85", "crawling": "1.0", "closing": "0.92"}
    for name, shade in shades.items():
        if name in phases:
            a, b = phases[name]
            ax.axvspan(a, min(b, float(t[-1])), color=shade, zorder=0)
            ax.text(
                0.5 * (a + min(b, float(t[-1]))),
                1.0,
                name,
                transform=ax.get_xaxis_transform(),
                ha="center",
                va="bottom",
                fontsize=8,
            )
    ax.set_xlabel("t [s]")
    ax.set_ylabel("vertical force [N]")
    ax.legend(loc="upper right", fontsize=8)
    ax.set_xlim(float(t[0]), float(t[-1]))
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120)
    plt.close(fig)
    path = Path(path)
    atomic_write(path, buf.getvalue())
    return path


def crawl_reproduction(out_dir: str | Path, quick: bool = False) -> dict[str, Any]:
    """The crawl part of ``reproduce``: VF-FASA + QP, flat ground, μ = 0.5, low noise.

    Three cycles (one when ``quick``) of the 2.4 s, 0.22 m crawl; writes ``fig7e_crawl.png``
    (vertical forces of the right legs) into ``out_dir``.

    Returns:
        The crawl metrics (:func:`vffasa.metrics.crawl_metrics`) plus ``figure`` (its file name),
        ``cycles`` and ``wall_time_s``.
    """
    from vffasa.experiment import RunSpec, execute

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    cycles = 1 if quick else 3
    spec = RunSpec(
        controller="vf-fasa", allocator="qp", scenario="crawl", noise="low", cycles=cycles
    )
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        run, metrics = execute(spec)
    fig = plot_crawl_forces(run, out / "fig7e_crawl.png")
    result: dict[str, Any] = dict(metrics.get("crawl", {}))
    result.update(
        figure=fig.name,
        cycles=cycles,
        controller="vf-fasa",
        allocator="qp",
        wall_time_s=time.perf_counter() - t0,
    )
    return result
