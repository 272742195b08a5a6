"""Optional dependencies of the viewer and the plots, checked before they are imported."""

from __future__ import annotations

import importlib.util

from vffasa.errors import VFFASAError

__all__ = ["MissingDependencyError", "require"]


class MissingDependencyError(VFFASAError, ImportError):
    """An optional package that a viewer or plot needs is not installed.

    Attributes:
        package: The package to install.
    """

    def __init__(self, package: str, purpose: str) -> None:
        self.package = package
        super().__init__(
            f"{purpose} needs {package}, which is not installed: pip install {package}"
        )


_PURPOSE = {"meshcat": "the 3-D viewer", "matplotlib": "plotting"}


def require(package: str) -> None:
    """Raise :class:`MissingDependencyError` unless ``package`` can be imported."""
    try:
        found = importlib.util.find_spec(package) is not None
    except (ImportError, ValueError):
        found = False
    if not found:
        raise MissingDependencyError(package, _PURPOSE.get(package, "vffasa.viz"))
