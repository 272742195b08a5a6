"""The crawl's command-line options (``vffasa simulate --scenario crawl``, section V.C).

:func:`register_simulate_options` adds ``--terrain``, ``--slope-deg``, ``--slope-direction``,
``--mu`` (when the parser lacks it) and ``--cycles`` to a ``simulate`` parser;
:func:`spec_fields` maps the parsed arguments to :class:`vffasa.experiment.RunSpec` fields.
The crawl's part of ``vffasa reproduce`` is :mod:`vffasa.reproduce_crawl`.
"""

from __future__ import annotations

import argparse
from typing import Any

from vffasa.cli import _types as ct
from vffasa.sim.terrain import SLOPE_DIRECTIONS, TERRAINS

__all__ = ["register_simulate_options", "spec_fields"]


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
