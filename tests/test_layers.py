"""Imports at the top of modules: the rule that keeps the layer contract (lint-imports) honest.

An import placed inside a function hides a dependency from the reader and from import-linter's
view of who needs whom at import time; the only ones allowed load a heavy package where it is
used (docs/architecture.md).
"""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "vffasa"

#: Packages that may be imported inside a function: heavy, needed by few commands.
HEAVY = (
    "meshcat",
    "matplotlib",
    "dask",
    "distributed",
    "pyarrow",
    "yourdfpy",  # trimesh and networkx: about 1 s
    "mujoco",  # about 0.6 s, for the MuJoCo plant only
    "pinocchio.visualize",  # meshcat's visualizer
    "vffasa.viz.meshcat_viewer",  # meshcat
    "vffasa.viz.plots",  # matplotlib
)
#: The ProxSuite loader must choose the build before the first import.
LOADERS = {
    "_proxsuite.py": ("proxsuite",),
    # The MuJoCo loop imports mujoco (~0.6 s): only MuJoCo runs pay for it.
    "experiment.py": ("vffasa.sim.mujoco_loop",),
    "bench_mujoco.py": ("vffasa.sim.mujoco_loop",),  # bench --plant rigid does not pay it
}
#: Modules whose function-level imports their owners are still removing.
PENDING: tuple[str, ...] = ()


def _allowed(module: str, names: tuple[str, ...]) -> bool:
    return any(module == n or module.startswith(n + ".") for n in names)


def _function_imports(path: Path) -> list[tuple[int, str]]:
    tree = ast.parse(path.read_text())
    found: set[tuple[int, str]] = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            for sub in ast.walk(node):
                if isinstance(sub, ast.Import):
                    found.update((sub.lineno, a.name) for a in sub.names)
                elif isinstance(sub, ast.ImportFrom) and sub.level == 0 and sub.module:
                    if sub.module == "vffasa.viz":  # the lazy viz namespace: by what it loads
                        found.update((sub.lineno, f"vffasa.viz.{a.name}") for a in sub.names)
                    else:
                        found.add((sub.lineno, sub.module))
    return sorted(found)


def test_no_imports_inside_functions_but_heavy_packages() -> None:
    bad = []
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE).as_posix()
        if rel.startswith(PENDING):
            continue
        allowed = HEAVY + LOADERS.get(rel, ())
        bad += [
            f"vffasa/{rel}:{n}: {m}" for n, m in _function_imports(path) if not _allowed(m, allowed)
        ]
    assert not bad, "imports inside functions (move them to the module's top):\n" + "\n".join(bad)


def test_the_check_sees_a_function_level_import(tmp_path: Path) -> None:
    src = tmp_path / "m.py"
    src.write_text("import os\n\ndef f():\n    import json\n    from vffasa import paper\n")
    assert _function_imports(src) == [(4, "json"), (5, "vffasa")]
