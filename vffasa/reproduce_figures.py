"""The report's figures (Fig. 4–7 analogues): which runs each needs, and drawing one.

:func:`vffasa.reproduce.reproduce` lists the figures with :func:`figure_list`, and hands each to
its job pool as soon as the runs it shows are in (:func:`ready_figures`), so the figures are drawn
beside the runs still going rather than after them.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from vffasa.errors import VFFASAError
from vffasa.reproduce_jobs import Job
from vffasa.reproduce_setup import ALLOCATORS, CONTROLLERS, LABELS, NOISES
from vffasa.sim.log import Run

__all__ = ["Figure", "draw", "figure_list", "ready_figures"]


def ready_figures(
    waiting: list[Figure], results: Mapping[str, Mapping[str, Any]], primary: str
) -> list[Job]:
    """The waiting figures whose runs are all in, as jobs (removed from ``waiting``)."""
    ready = [f for f in waiting if all(k in results[r] for r, k in f.needs)]
    jobs = []
    for fig in ready:
        waiting.remove(fig)
        data = fig.data(results[primary]) if fig.data is not None else None
        jobs.append(
            Job(
                f"figure:{fig.png.name}",
                draw,
                (fig.kind, str(fig.png), fig.logs, data),
                _FIGURE_COST,
                [("figure", "", str(fig.png))],
            )
        )
    return jobs


#: A figure goes before every run still waiting (it is the job's serial tail otherwise).
_FIGURE_COST = 1e6


def draw(kind: str, png: str, logs: Mapping[str, str], data: Any = None) -> list[str]:
    """Draw one figure of the report in a worker from run logs; the files written.

    Args:
        kind: "fig4" (time responses of ``logs`` by label), "fig5" (RMSE radar of ``data``:
            label → RMSE, titled by ``logs["title"]``), "fig6" (virtual forces of
            ``logs["run"]``) or "fig7" (``logs["nominal"]``, ``["leg"]``, ``["torso"]``).
        png: Where to write it.
        logs: The runs' log files.
        data: What a figure takes from the metrics instead of a log.

    Returns:
        ``[png]``, or ``[]`` when a run it shows is missing or empty, or matplotlib is.
    """
    try:
        import vffasa.viz.plots as plots
    except (ImportError, VFFASAError):  # matplotlib missing: no figures, said in the report
        return []
    if kind == "fig5":
        return [str(plots.plot_rmse_radar(data, png, title=logs["title"]))] if data else []
    runs = {}
    for label, path in logs.items():
        if not Path(path).is_file():
            continue
        run = Run.load(path)
        if run.t.size:
            runs[label] = run
    if kind == "fig4":
        return [str(plots.plot_time_responses(runs, png))] if runs else []
    if kind == "fig6":
        return [str(plots.plot_virtual_forces(runs["run"], png))] if "run" in runs else []
    if kind == "fig7" and len(runs) == 3:
        return [str(plots.plot_weight_tuning(runs["nominal"], runs["leg"], runs["torso"], png))]
    return []


@dataclass
class Figure:
    """A figure of the report waiting for its runs: drawn by :func:`draw` once all are in.

    Attributes:
        kind, png, logs: :func:`draw`'s arguments.
        needs: ``(reading, key)`` of the runs it shows.
        data: ``results → data`` for :func:`draw` (the RMSE of Fig. 5), once the runs are in.
    """

    kind: str
    png: Path
    logs: dict[str, str]
    needs: set[tuple[str, str]]
    data: Callable[[Mapping[str, Mapping[str, Any]]], Any] | None = None


def figure_list(
    out: Path, primary: str, readings: tuple[str, ...], path: Callable[[str, str], Path]
) -> list[Figure]:
    """The Fig. 4–7 analogues (and Fig. 6 of the published reading), with the runs each needs.

    Args:
        out: Output directory.
        primary: The first reading run (its runs are the figures').
        readings: Every reading run.
        path: ``(reading, key) → log path`` of a main-grid run.
    """
    figs: list[Figure] = []
    p = primary
    for a in ALLOCATORS:
        for noise in NOISES:
            keys = {LABELS[c]: f"{c}/{a}/{noise}" for c in CONTROLLERS}
            figs.append(
                Figure(
                    "fig4",
                    out / f"fig4_{a}_{noise}.png",
                    {label: str(path(p, k)) for label, k in keys.items()},
                    {(p, k) for k in keys.values()},
                )
            )

        def rmse(results: Mapping[str, Mapping[str, Any]], a: str = a) -> dict[str, Any]:
            out_: dict[str, Any] = {}
            for noise in NOISES:
                for c in CONTROLLERS:
                    m = results.get(f"{c}/{a}/{noise}")
                    if m and m.get("tracking"):
                        out_[f"{LABELS[c]} ({noise})"] = m["tracking"]["rmse"]
            return out_

        figs.append(
            Figure(
                "fig5",
                out / f"fig5_rmse_{a}.png",
                {"title": f"RMSE 2–4 s, {a}"},
                {(p, f"{c}/{a}/{n}") for c in CONTROLLERS for n in NOISES},
                rmse,
            )
        )
        figs.append(
            Figure(
                "fig6",
                out / f"fig6_virtual_forces_{a}.png",
                {"run": str(path(p, f"vf-fasa/{a}/low"))},
                {(p, f"vf-fasa/{a}/low")},
            )
        )
        faults = {n: f"fault-{n}/vf-fasa/{a}/low" for n in ("nominal", "leg", "torso")}
        figs.append(
            Figure(
                "fig7",
                out / f"fig7_weights_{a}.png",
                {n: str(path(p, k)) for n, k in faults.items()},
                {(p, k) for k in faults.values()},
            )
        )
        if "published" in readings and primary != "published":
            key = f"vf-fasa/{a}/low"
            figs.append(
                Figure(
                    "fig6",
                    out / f"fig6_virtual_forces_{a}_published.png",
                    {"run": str(path("published", key))},
                    {("published", key)},
                )
            )
    return figs


# ------------------------------------------------------------------ report
