"""The ``vffasa`` command: every argparse line of the project, one module a sub-command.

* ``info`` (:mod:`vffasa.cli.info`), ``simulate`` (:mod:`vffasa.cli.simulate`, with the crawl's
  options from :mod:`vffasa.cli.crawl`), ``reproduce`` (:mod:`vffasa.cli.reproduce`);
* ``view`` and ``plot`` (:mod:`vffasa.cli.view`);
* ``sweep``, ``tune``, ``bench`` (:mod:`vffasa.cli.sweep`, :mod:`vffasa.cli.tune`,
  :mod:`vffasa.cli.bench`; each module's ``main(argv)`` runs that sub-command alone).

The CLI is the top layer: it imports the studies, the viewer, the simulator and the core, and
nothing below imports it. Every sub-command reports bad input on one line
(``vffasa: error: ...``) and exits with status 2; a traceback means a bug in vffasa.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from vffasa import __version__
from vffasa.cli import bench, info, reproduce, simulate, sweep, tune, view
from vffasa.cli._common import Parser, run_parsed

__all__ = ["build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    """The ``vffasa`` argument parser."""
    parser = Parser(
        prog="vffasa",
        description="VF-FASA force-allocation control for legged robots with an actuated torso: "
        "reproduce the paper, simulate, view, sweep and tune.",
    )
    parser.add_argument("--version", action="version", version=f"vffasa {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    for module in (info, simulate, reproduce, view, sweep, tune, bench):
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None, parser: argparse.ArgumentParser | None = None) -> int:
    """Run the ``vffasa`` command (or ``parser``'s); returns the exit status."""
    return run_parsed(parser or build_parser(), argv)
