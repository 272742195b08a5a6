"""Preloaded by the workers of a sweep's own Dask local cluster: end with the sweep's process.

The local cluster's nannies live in the sweep's process and start each worker as a child process
(also after a worker died). ``distributed`` imports this module in every worker it starts
(``LocalCluster(preload=[...])``) and calls :func:`dask_setup`.
"""

from __future__ import annotations

from typing import Any

from vffasa.orphans import exit_when_parent_dies

__all__ = ["dask_setup"]


def dask_setup(worker: Any) -> None:
    """Make the worker process exit when the sweep's process (its parent) ends."""
    exit_when_parent_dies()
