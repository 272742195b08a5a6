"""``vffasa reproduce``: the paper's experiments and a report (:mod:`vffasa.reproduce`)."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from vffasa.cli import _types as ct
from vffasa.cli._common import load_poles_option
from vffasa.reproduce import TABLE2_CHOICES, reproduce

__all__ = ["cmd_reproduce", "register"]


def register(subparsers: Any) -> None:
    """Add the ``reproduce`` sub-command to an argparse sub-parser object."""
    p = subparsers.add_parser(
        "reproduce", help="reproduce the paper's experiments and write a report"
    )
    p.add_argument("--out", default="vffasa-reproduction", help="output directory")
    p.add_argument("--quick", action="store_true", help="a short version for smoke tests")
    p.add_argument(
        "--full",
        action="store_true",
        help="the full claim map (6 μ × 3 pushes × 2 allocators × 2 models × 5 seeds, under each"
        " Table II reading run, and the MuJoCo row with 5 seeds; resumable) instead of its compact"
        " slice",
    )
    p.add_argument("--workers", type=ct.positive_int, default=None, help="worker processes")
    p.add_argument("--seed", type=ct.seed, default=0)
    p.add_argument("--poles", default=None, help="JSON file of VF-FASA poles")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument(
        "--table2",
        choices=TABLE2_CHOICES,
        default="both",
        help="reading of Table II's front-link I_zz: corrected (x10 misprint, 128.845e-3 kg m^2), "
        "published (1288.45e-3 as printed) or both side by side (default)",
    )
    p.set_defaults(func=cmd_reproduce)


def cmd_reproduce(args: argparse.Namespace) -> int:
    """``vffasa reproduce [--quick] [--out DIR] ...``: run, write and summarize the claims."""
    result = reproduce(
        args.out,
        quick=args.quick,
        workers=args.workers,
        seed=args.seed,
        poles=load_poles_option(args.poles),
        progress=not args.no_progress,
        table2=args.table2,
        full=args.full,
    )
    m = result.metrics
    print(f"wrote {len(result.files)} files to {result.out} in {result.wall_time_s:.1f} s")
    for reading, claim_map in (m.get("claim_map") or {}).items():
        for sentence in claim_map.get("verdict", []):
            print(f"claim map ({reading}) {sentence}")
    print(f"report           {result.out / 'report.md'}")
    for reading, rm in (m.get("readings") or {"": m}).items():
        for label, claims in (
            ("pinv, the paper's setting", rm["claims"]),
            ("qp", rm["claims_qp"]),
            ("pinv, full M", rm.get("claims_full_m") or {}),
            ("qp, full M", rm.get("claims_full_m_qp") or {}),
        ):
            if not claims:
                continue
            held = sum(1 for v in claims.values() if v)
            print(
                f"{'claims (' + reading + ', ' + label + ')':<46} {held}/{len(claims)} hold: "
                + ", ".join(f"{k}={'yes' if v else 'no'}" for k, v in claims.items())
            )
    statuses = [r.get("status") for r in m["runs"].values()]
    if statuses and all(s == "failed" for s in statuses):
        print(f"vffasa: error: every one of the {len(statuses)} runs failed", file=sys.stderr)
        return 1  # a study in which nothing ran is not a success
    return 0
