"""Table II's front-link I_zz under each reading: forces, relaxed shares and model coupling.

Runs the paper's setting — the four controllers (and VF-FASA with the full M) × both allocators ×
both noise levels, and the fault runs — on the corrected reading (``crocodile``: I_zz = 128.845e-3
kg m²) and on the printed value (``crocodile-published``: 1288.45e-3), and prints, per reading,
controller, allocator and noise:

* the relaxed share per phase (stand-up, push, tracking) — ticks where the QP could not meet the
  virtual force inside the cones;
* the front feet's vertical forces under the push against section V.A (left front ~80 N, right
  front ~15 N), and the Fig. 6 virtual forces during the push;
* the run's status, rise time and peak p_y;

and the diagonal model's coupling at the standing pose for both reference points of the base
coordinates (the base frame's origin, link b's CoM). It does not judge the paper's claims: it is
the evidence the reading is chosen on (``urdf/README.md``). Usage::

    PYTHONPATH=. python benchmarks/table2_readings.py [--out table2.json] [--workers 2]
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from concurrent.futures import ProcessPoolExecutor
from typing import Any

from vffasa.errors import PhysicalInertiaWarning
from vffasa.reproduce import _run_job, _specs
from vffasa.reproduce_setup import LABELS, READINGS
from vffasa.robots import load
from vffasa.table2 import PAPER_PUSH_FORCES, model_coupling


def _f(x: Any, digits: int = 1) -> str:
    return "—" if x is None else f"{x:.{digits}f}"


def study(workers: int = 2, seed: int = 0) -> dict[str, Any]:
    """Run the grid on both readings; returns per-reading run summaries and the coupling."""
    jobs = [(r, s) for r, robot in READINGS.items() for s in _specs(False, seed, None, robot)]
    out: dict[str, Any] = {"runs": {r: {} for r in READINGS}, "coupling": {}}
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futures = [(r, pool.submit(_run_job, s, None)) for r, s in jobs]
        for r, fut in futures:
            spec, m = fut.result()
            out["runs"][r][spec.key] = {
                "status": m.get("status"),
                "message": m.get("message"),
                "rise_time_s": (m.get("standing") or {}).get("rise_time_s"),
                "peak_py_mm": (m.get("push") or {}).get("peak_py_mm"),
                **m["extras"],
            }
    for r, robot_name in READINGS.items():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", PhysicalInertiaWarning)
            robot = load(robot_name)
        for point in ("base-origin", "link-b-com"):
            mc = model_coupling(robot, point)
            out["coupling"][f"{r}/{point}"] = {
                "diagonal": mc.diagonal.tolist(),
                "worst_pair": list(mc.worst_pair),
                "worst_coupling": mc.worst_coupling,
                "min_gain_ratio": mc.min_gain_ratio,
            }
    return out


def render(result: dict[str, Any]) -> str:
    """Markdown tables of :func:`study`'s result."""
    lines = [
        "## Relaxed share per phase [%], push foot forces [N], Fig. 6 virtual forces in the push",
        "",
        f"Paper (section V.A): left-front f_z rises to ~{PAPER_PUSH_FORCES['lf_fz_max_n']:.0f} N,"
        f" right-front drops to ~{PAPER_PUSH_FORCES['rf_fz_min_n']:.0f} N.",
        "",
        "| reading | run | status | relaxed stand-up | push | tracking | lf f_z max | rf f_z min"
        " | lf/rf f_z before | peak |f̂_y| | peak |τ̂_f1| | rise [s] | peak p_y [mm] |",
        "| --- " * 13 + "|",
    ]
    for r, runs in result["runs"].items():
        for key in sorted(runs):
            m = runs[key]
            rel = m.get("relaxed_pct") or {}
            pf = m.get("push_forces") or {}
            vf = (m.get("virtual_forces") or {}).get("push") or {}
            ctrl = key.split("/")[-3] if key.count("/") >= 2 else key
            label = key.replace(ctrl, LABELS.get(ctrl, ctrl), 1)
            before = f"{_f(pf.get('lf_fz_before_n'))}/{_f(pf.get('rf_fz_before_n'))}" if pf else "—"
            lines.append(
                f"| {r} | {label} | {m['status']} | {_f(rel.get('standing'))} | "
                f"{_f(rel.get('push'))} | {_f(rel.get('tracking'))} | "
                f"{_f(pf.get('lf_fz_max_n'))} | "
                f"{_f(pf.get('rf_fz_min_n'))} | {before} | {_f(vf.get('fy_peak_n'))} | "
                f"{_f(vf.get('tau_f1_peak_nm'))} | {_f(m.get('rise_time_s'), 3)} | "
                f"{_f(m.get('peak_py_mm'))} |"
            )
    lines += [
        "",
        "## The diagonal model against the full M at the standing pose",
        "",
        "| reading / base reference point | diag(M) roll, pitch, yaw [kg m²] | M_q_f1 M_q_h1 |"
        " worst coupling |M_ij|/√(M_ii M_jj) | min eig D^-½ M D^-½ |",
        "| --- | --- | --- | --- | --- |",
    ]
    for k, c in result["coupling"].items():
        d = c["diagonal"]
        lines.append(
            f"| {k} | {d[0]:.4f}, {d[1]:.4f}, {d[2]:.4f} | {d[6]:.4f} {d[7]:.4f} | "
            f"{c['worst_coupling']:.3f} ({c['worst_pair'][0]}–{c['worst_pair'][1]}) | "
            f"{c['min_gain_ratio']:.4f} |"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Run the study, print the tables, optionally save the JSON."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default=None, help="write the result as JSON")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    result = study(args.workers, args.seed)
    if args.out:
        with open(args.out, "w") as fh:
            json.dump(result, fh, indent=2)
    print(render(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
