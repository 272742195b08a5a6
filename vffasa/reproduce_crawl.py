"""The crawl's part of ``vffasa reproduce`` (section V.C, Fig. 7(e)).

:func:`crawl_reproduction` runs the crawl of ``reproduce`` (VF-FASA + QP on flat ground), writes
the Fig. 7(e) analogue (:func:`plot_crawl_forces`) and returns its metrics.
"""

from __future__ import annotations

import time
import warnings
from pathlib import Path
from typing import Any

from vffasa.experiment import RunSpec, execute

__all__ = ["crawl_reproduction", "plot_crawl_forces"]


def plot_crawl_forces(run: Any, path: str | Path) -> Path:
    """Fig. 7(e) analogue: vertical forces of the right legs through the gait's phases.

    Written atomically as PNG. Needs matplotlib (the ``vffasa`` core dependency).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from vffasa.viz.plots import save_figure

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
    try:
        return save_figure(fig, path)  # atomically, as every figure of the package
    finally:
        plt.close(fig)


def crawl_reproduction(out_dir: str | Path, quick: bool = False) -> dict[str, Any]:
    """The crawl part of ``reproduce``: VF-FASA + QP, flat ground, μ = 0.5, low noise.

    Three cycles (one when ``quick``) of the 2.4 s, 0.22 m crawl; writes ``fig7e_crawl.png``
    (vertical forces of the right legs) into ``out_dir``.

    Returns:
        The crawl metrics (:func:`vffasa.metrics.crawl_metrics`) plus ``figure`` (its file name),
        ``cycles`` and ``wall_time_s``.
    """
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
