"""Looking at runs: a 3-D replay in the browser (meshcat) and matplotlib figures.

Importing :mod:`vffasa.viz` imports neither meshcat nor matplotlib: the names below load their
module on first use, and a missing package raises
:class:`~vffasa.viz._deps.MissingDependencyError` (a :class:`~vffasa.errors.VFFASAError`) that
says what to install.

* :func:`replay`, :func:`export_html`, :class:`LiveView`, :func:`live_observer` —
  :mod:`vffasa.viz.meshcat_viewer`;
* :func:`plot_runs`, :func:`plot_time_responses`, :func:`plot_rmse_radar`,
  :func:`plot_virtual_forces`, :func:`plot_weight_tuning` — :mod:`vffasa.viz.plots`;
* :func:`compute_frames` — what the viewer draws, without a viewer (:mod:`vffasa.viz.frames`).
"""

from __future__ import annotations

import importlib
from typing import Any

from vffasa.viz._deps import MissingDependencyError

__all__ = [
    "LiveView",
    "MissingDependencyError",
    "compute_frames",
    "export_html",
    "live_observer",
    "plot_rmse_radar",
    "plot_runs",
    "plot_time_responses",
    "plot_virtual_forces",
    "plot_weight_tuning",
    "replay",
]

_LAZY = {
    "LiveView": "vffasa.viz.meshcat_viewer",
    "export_html": "vffasa.viz.meshcat_viewer",
    "live_observer": "vffasa.viz.meshcat_viewer",
    "replay": "vffasa.viz.meshcat_viewer",
    "plot_rmse_radar": "vffasa.viz.plots",
    "plot_runs": "vffasa.viz.plots",
    "plot_time_responses": "vffasa.viz.plots",
    "plot_virtual_forces": "vffasa.viz.plots",
    "plot_weight_tuning": "vffasa.viz.plots",
    "compute_frames": "vffasa.viz.frames",
}


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'vffasa.viz' has no attribute {name!r}")
    return getattr(importlib.import_module(module), name)


def __dir__() -> list[str]:
    return sorted(__all__)
