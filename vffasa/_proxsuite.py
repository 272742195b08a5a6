"""ProxSuite, loaded so that identical problems give identical answers.

ProxSuite's wheel ships three builds of its bindings — AVX-512, AVX2 and SSE — and picks the widest
the CPU supports. Measured with proxsuite 0.8: in the AVX2 build the result of a dense solve depends
on the memory alignment of its internal workspace, so two solves of the same problem differ in the
last ~1e-10, and a seeded simulation is no longer bit-reproducible (the differences grow through the
closed loop). The SSE build gives the same bits every time at no measurable cost on problems of the
size vffasa solves (tens of variables). vffasa therefore loads the SSE build, unless
``VFFASA_PROXSUITE_SIMD=1`` is set or ProxSuite was already imported elsewhere (then that build is
used, and :data:`DETERMINISTIC` says so).
"""

from __future__ import annotations

import os
import sys
import types

__all__ = ["DETERMINISTIC", "proxsuite"]


def _load() -> tuple[types.ModuleType, bool]:
    if "proxsuite" in sys.modules or os.environ.get("VFFASA_PROXSUITE_SIMD") == "1":
        import proxsuite as already

        module = type(already.proxqp).__module__ if hasattr(already, "proxqp") else ""
        name = getattr(already.proxqp, "__name__", module)
        return already, "avx" not in str(name)
    fake = types.ModuleType("proxsuite.instructionset")
    fake.has_AVX512F = lambda: False  # type: ignore[attr-defined]
    fake.has_AVX2 = lambda: False  # type: ignore[attr-defined]
    sys.modules["proxsuite.instructionset"] = fake
    try:
        import proxsuite as loaded
    finally:
        del sys.modules["proxsuite.instructionset"]
    return loaded, True


proxsuite, DETERMINISTIC = _load()
