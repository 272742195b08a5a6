"""Grids of runs: the product of axes over a base spec, a runs file, and checking a spec's names.

:func:`grid` takes controllers × noise levels × push magnitudes × any :class:`RunSpec` field ×
seeds (the seed varies fastest) and returns validated specs without duplicates;
:func:`specs_from_file` reads them back from a JSON list (as ``sweep.json`` stores them).
"""

from __future__ import annotations

import inspect
import itertools
import json
import math
import typing
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from vffasa.allocation import ALLOCATORS
from vffasa.controllers import CONTROLLERS
from vffasa.errors import UnknownNameError
from vffasa.experiment import RunSpec
from vffasa.limits import check_seed
from vffasa.paper import CONTROLLER_PARAMS as PAPER_CONTROLLER_PARAMS
from vffasa.sim.noise import NOISE_LEVELS
from vffasa.sim.scenarios import SCENARIOS
from vffasa.sweep.rows import NULLABLE, PARAM_COLUMNS, SweepError, run_id

__all__ = ["BOOL_FIELDS", "grid", "parse_bool", "specs_from_file", "validate_spec"]

#: The RunSpec fields whose type is ``bool`` (or ``bool | None``), read from the dataclass.
BOOL_FIELDS = frozenset(
    name
    for name, hint in typing.get_type_hints(RunSpec).items()
    if hint is bool or set(typing.get_args(hint)) == {bool, type(None)}
)
_TRUE = ("true", "yes", "1")
_FALSE = ("false", "no", "0")


def parse_bool(name: str, value: Any) -> bool:
    """A boolean field's value: a bool, 0 or 1, or true/false/yes/no/1/0 in any case.

    Raises:
        SweepError: Anything else (a string such as "maybe", 2, 0.5), naming the field.
    """
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)) and value in (0, 1):
        return bool(value)
    if isinstance(value, str) and value.strip().lower() in _TRUE + _FALSE:
        return value.strip().lower() in _TRUE
    raise SweepError(
        f"{name} is a true/false field; expected one of true, false, yes, no, 1, 0, got {value!r}"
    )


def _coerce(name: str, value: Any) -> Any:
    """Check and convert one grid value for the RunSpec field ``name``."""
    if value is None:
        if name in NULLABLE:
            return None
        raise SweepError(f"{name} cannot be null")
    if name in ("seed", "cycles"):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer, str, float)):
            raise SweepError(f"{name} must be an integer, got {value!r}")
        try:
            f = float(value)
        except ValueError:
            raise SweepError(f"{name} must be an integer, got {value!r}") from None
        if not f.is_integer():
            raise SweepError(f"{name} must be an integer, got {value!r}")
        if name == "cycles" and f < 1:
            raise SweepError(f"cycles must be a positive integer, got {value!r}")
        return check_seed(int(f)) if name == "seed" else int(f)
    if name in ("mu", "duration", "start_fraction"):  # None was handled above (NULLABLE)
        try:
            f = float(value)
        except (TypeError, ValueError):
            raise SweepError(f"{name} must be a number, got {value!r}") from None
        if not math.isfinite(f) or f <= 0.0:
            raise SweepError(f"{name} must be a positive finite number, got {value!r}")
        return f
    if name in BOOL_FIELDS:
        return parse_bool(name, value)
    if name == "cone_margin":
        try:
            f = float(value)
        except (TypeError, ValueError):
            raise SweepError(f"cone_margin must be a number in [0, 1), got {value!r}") from None
        if not 0.0 <= f < 1.0:
            raise SweepError(f"cone_margin must be a number in [0, 1), got {value!r}")
        return f
    if name == "slope_deg":
        try:
            f = float(value)
        except (TypeError, ValueError):
            raise SweepError(f"slope_deg must be a number [deg], got {value!r}") from None
        if not math.isfinite(f):
            raise SweepError(f"slope_deg must be a finite number [deg], got {value!r}")
        return f
    if name == "push_force":
        if value is None:
            return None
        try:
            vec = tuple(float(x) for x in value)
        except (TypeError, ValueError):
            raise SweepError(f"push_force must be 3 numbers [N], got {value!r}") from None
        if len(vec) != 3 or not all(math.isfinite(x) for x in vec):
            raise SweepError(f"push_force must be 3 finite numbers [N], got {value!r}")
        return vec
    if name in ("controller_params", "allocator_params", "feet"):
        if not isinstance(value, Mapping):
            raise SweepError(f"{name} must be a mapping, got {value!r}")
        return dict(value)
    if name == "torso_joints":
        return None if value is None else tuple(str(x) for x in value)
    return str(value)


def validate_spec(spec: RunSpec) -> None:
    """Check a spec's names (controller, allocator, scenario, noise) and parameters.

    Raises:
        UnknownNameError: An unknown name.
        SweepError: A controller or allocator parameter its class does not accept.
    """
    if spec.controller not in CONTROLLERS:
        raise UnknownNameError("controller", spec.controller, sorted(CONTROLLERS))
    if spec.allocator not in ALLOCATORS:
        raise UnknownNameError("allocator", spec.allocator, sorted(ALLOCATORS))
    if spec.scenario not in SCENARIOS:
        raise UnknownNameError("scenario", spec.scenario, SCENARIOS)
    if spec.noise not in NOISE_LEVELS:
        raise UnknownNameError("noise level", spec.noise, list(NOISE_LEVELS))
    if spec.velocity not in ("true", "filtered"):
        raise UnknownNameError("velocity source", spec.velocity, ["true", "filtered"])
    _check_params("controller", spec.controller, spec.controller_params, CONTROLLERS)
    _check_params("allocator", spec.allocator, spec.allocator_params, ALLOCATORS)


def _check_params(kind: str, name: str, params: Mapping[str, Any], registry: Mapping) -> None:
    sig = inspect.signature(registry[name].__init__).parameters
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in sig.values()):
        return
    accepted = [p for p in sig if p not in ("self", "robot")]
    if "observer" in accepted:  # make_controller builds the observer from its name and K
        accepted.append("observer_bandwidth")
    for key in params:
        if key not in accepted:
            raise SweepError(
                f"{kind} {name!r} has no parameter {key!r}; it accepts: {', '.join(accepted)}"
            )


def grid(
    base: RunSpec | None = None,
    *,
    controllers: Sequence[str] | None = None,
    seeds: Sequence[int] | None = None,
    push: Sequence[float] | None = None,
    controller_model: str = "full",
    poles: Sequence[float] | None = None,
    **axes: Sequence[Any],
) -> list[RunSpec]:
    """The product of axes over a base spec, in a fixed order (the seed varies fastest).

    Args:
        base: Spec every run starts from (default :class:`RunSpec()`).
        controllers: Controller names (default: the base's).
        seeds: Noise seeds (default: the base's).
        push: Lateral push magnitudes [N]; each sets ``push_force = (0, F, 0)``.
        controller_model: "full" (the library default) or "diagonal": the paper's controller model,
            the diagonal of M (``diagonal_inertia=True`` for the controllers that take it).
        poles: VF-FASA poles (applied to the ``vf-fasa`` runs only).
        **axes: Any other RunSpec field → its values (``noise=("low", "high")``, ``mu=(0.3, 0.5)``),
            and ``controller.NAME`` / ``allocator.NAME`` → values of one controller or allocator
            keyword argument (pass them as ``**{"allocator.f_max": (200, 300)}``).

    Returns:
        The specs, without duplicates, each validated (names known, parameters accepted).

    Raises:
        SweepError: An unknown field, an empty axis or a bad value.
        UnknownNameError: An unknown controller, allocator, scenario or noise level.
    """
    base = base or RunSpec()
    if controller_model not in ("full", "diagonal"):
        raise SweepError(f"controller model must be 'full' or 'diagonal', got {controller_model!r}")
    named: list[tuple[str, Sequence[Any]]] = []
    if controllers is not None:
        named.append(("controller", controllers))
    named.extend(axes.items())
    if push is not None:
        named.append(("push", push))
    if seeds is not None:
        named.append(("seed", seeds))
    for name, values in named:
        if isinstance(values, (str, bytes)) or not isinstance(values, Iterable):
            raise SweepError(f"axis {name!r} must be a list of values, got {values!r}")
    named = [(name, list(values)) for name, values in named]
    for name, values in named:
        if not values:
            raise SweepError(f"axis {name!r} has no values")
        head = name.split(".", 1)[0]
        if name == "push" or (head in ("controller", "allocator") and "." in name):
            continue
        if name not in PARAM_COLUMNS:
            raise SweepError(
                f"unknown sweep field {name!r}; expected one of: "
                + ", ".join([*PARAM_COLUMNS, "push", "controller.PARAM", "allocator.PARAM"])
            )
    specs: dict[str, RunSpec] = {}
    for combo in itertools.product(*(values for _, values in named)):
        changes: dict[str, Any] = {}
        c_over: dict[str, Any] = {}
        a_over: dict[str, Any] = {}
        for (name, _), value in zip(named, combo, strict=True):
            if name == "push":
                try:
                    f = float(value)
                except (TypeError, ValueError):
                    raise SweepError(
                        f"push magnitude must be a number [N], got {value!r}"
                    ) from None
                changes["push_force"] = _coerce("push_force", (0.0, f, 0.0))
            elif name.startswith("controller."):
                c_over[name.split(".", 1)[1]] = value
            elif name.startswith("allocator."):
                a_over[name.split(".", 1)[1]] = value
            else:
                changes[name] = _coerce(name, value)
        controller = changes.get("controller", base.controller)
        cparams: dict[str, Any] = {}
        if controller_model == "diagonal":
            cparams.update(PAPER_CONTROLLER_PARAMS.get(controller, {}))
        if poles is not None and controller == "vf-fasa":
            cparams["poles"] = [float(p) for p in poles]
        cparams.update(changes.pop("controller_params", base.controller_params))
        cparams.update(c_over)
        aparams = {**changes.pop("allocator_params", base.allocator_params), **a_over}
        spec = replace(base, **changes, controller_params=cparams, allocator_params=aparams)
        validate_spec(spec)
        specs.setdefault(run_id(spec), spec)
    return list(specs.values())


def specs_from_file(path: str | Path) -> list[RunSpec]:
    """Specs from a JSON file: a list of RunSpec dicts, or ``{"runs": [...]}`` (as ``sweep.json``).

    Raises:
        SweepError: An unreadable file, an unknown field or a bad value.
    """
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, ValueError) as exc:
        raise SweepError(f"cannot read runs file {path}: {exc}") from None
    items = data.get("runs") if isinstance(data, dict) else data
    if not isinstance(items, list) or not items:
        raise SweepError(
            f"runs file {path}: expected a non-empty list of runs or {{'runs': [...]}}"
        )
    out: dict[str, RunSpec] = {}
    for i, item in enumerate(items):
        if not isinstance(item, dict):
            raise SweepError(f"runs file {path}: run {i} is not an object")
        unknown = set(item) - set(PARAM_COLUMNS)
        if unknown:
            raise SweepError(
                f"runs file {path}: run {i} has unknown fields {sorted(unknown)}; "
                f"expected: {', '.join(PARAM_COLUMNS)}"
            )
        spec = RunSpec(**{k: _coerce(k, v) for k, v in item.items()})
        validate_spec(spec)
        out.setdefault(run_id(spec), spec)
    return list(out.values())
