"""FASA pole tuning by control parametrization: the 2m poles as the decision variables.

The paper picks its 16 poles (section IV) with the control parametrization method [28]: the
closed loop is simulated for a candidate parameter vector, a cost is evaluated on the trajectory
and an optimizer moves the parameters. :func:`tune` does this for VF-FASA on any scenario of
:mod:`vffasa.sim.scenarios` (default: the 4-s ``paper`` scenario on the crocodile, with the paper's
controller model, the diagonal of M, and the QP allocator), evaluating each candidate on a batch of
seeded runs in parallel on a sweep backend (:mod:`vffasa.sweep`: ``local`` processes or Dask).

**Cost** (:class:`Cost`), per run, on the true state from ``t_start`` (default 0.5 s, after the
first half of the stand-up, whose 200 mm initial error no pole choice removes) to the end::

    J = Σ_j w_j · mean_t (x_j − x_ref,j)²  +  λ · mean_t |û|²

with the errors in report units (degrees for the angles, millimetres for the positions, so
1° ≈ 1 mm), state weights ``w_j`` (default 1 each, in the paper's state order roll, pitch, yaw,
p_x, p_y, p_z, torso joints), û the virtual force [N, N·m] and λ = ``effort_weight`` (default
1e-5: the 200 N gravity load alone costs 0.4). A run that falls, diverges or fails costs
``fall_penalty`` × (2 − fraction of the scenario completed) (default 1e4, far above any standing
run), so a candidate that survives longer is better even among falls. A candidate's cost is the
mean over its seeds.

**Parametrization** (:class:`PoleMap`): pole i is ``−a_i`` with ``a_i = clip(exp θ_i, a_min,
a_max)`` [1/s] (defaults 1 and 200), so every pole is real and strictly stable; the two poles of a
coordinate, (κ_i, κ_{i+m}), are then spread symmetrically about their mean to at least
``min_gap`` apart (default 0.5 1/s), so V(Z, F) (eq. 15) never becomes singular. The paper's poles
satisfy both constraints and map to themselves. The optimizer (scipy.optimize: Nelder–Mead by
default, or Powell) works on θ unconstrained; a budget caps the number of candidates evaluated.
Nelder–Mead's initial simplex (θ₀ and θ₀ + ``step`` e_k: each pole 22 % faster in turn, by
default) is evaluated as one parallel batch.

The result is reported on **held-out seeds** (default 100–104, disjoint from the training seeds
0–2): the start poles' cost beside the tuned poles' cost. :func:`write_poles` writes the JSON file
``{"poles": [...], ...}`` that ``vffasa simulate --poles``, ``vffasa reproduce --poles``,
``vffasa sweep --poles`` and :func:`vffasa.poles_io.read_poles` (``load_poles`` here, for
``VFFASA(robot, poles=...)``) accept.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import scipy.optimize

from vffasa.errors import VFFASAError
from vffasa.experiment import RunSpec, build_robot, execute
from vffasa.fasa import default_poles, paper_design
from vffasa.poles_io import read_poles as load_poles
from vffasa.poles_io import write_poles as _write_poles
from vffasa.progress import ProgressBar
from vffasa.state import state_error
from vffasa.sweep import Backend, make_backend, validate_spec

__all__ = [
    "METHODS",
    "Cost",
    "CostRunner",
    "PoleMap",
    "TuneError",
    "TuneResult",
    "default_base",
    "load_poles",
    "tune",
    "write_poles",
]

#: Optimizers accepted by :func:`tune` (scipy.optimize.minimize methods).
METHODS: tuple[str, ...] = ("nelder-mead", "powell")


class TuneError(VFFASAError):
    """A tuning problem that cannot be posed: a non-VF-FASA run, a bad budget, seeds, weights."""


@dataclass(frozen=True)
class Cost:
    """The cost of one run (see the module docstring for the formula).

    Attributes:
        state_weights: Weight of each state's mean squared error, paper order (default 1 each).
        effort_weight: Weight λ of the mean |û|² [1/(N², N²m²)].
        t_start: Start of the cost window [s].
        fall_penalty: Cost of a run that falls, diverges or fails, at t = 0.
    """

    state_weights: tuple[float, ...] | None = None
    effort_weight: float = 1e-5
    t_start: float = 0.5
    fall_penalty: float = 1e4

    def __post_init__(self) -> None:
        w = self.state_weights
        if w is not None and (not w or not all(math.isfinite(x) and x >= 0 for x in w)):
            raise TuneError(f"state weights must be non-negative finite numbers, got {w}")
        for name in ("effort_weight", "t_start", "fall_penalty"):
            value = getattr(self, name)
            if not math.isfinite(value) or value < 0:
                raise TuneError(f"{name} must be a non-negative finite number, got {value}")

    def failure(self, completed: float = 0.0) -> float:
        """Cost of a run that stopped after ``completed`` (0–1) of its scenario."""
        return self.fall_penalty * (2.0 - min(max(completed, 0.0), 1.0))

    def terms(self, run: Any) -> dict[str, float]:
        """The cost of a :class:`vffasa.sim.log.Run` and its two terms.

        Returns:
            ``cost``, ``tracking`` (weighted MSE in deg², mm²) and ``effort`` (mean |û|²).
        """
        t = run["t"]
        duration = float(run.metadata.get("scenario", {}).get("duration", t[-1] if t.size else 1))
        if run.status != "ok" or t.size == 0:
            done = float(t[-1]) / duration if t.size and duration > 0 else 0.0
            return {"cost": self.failure(done), "tracking": math.nan, "effort": math.nan}
        sel = t >= self.t_start - 1e-12
        if not np.any(sel):
            raise TuneError(f"t_start {self.t_start} s is after the run's end ({t[-1]:.3f} s)")
        err = state_error(run["x"][sel], run["x_ref"][sel])  # angles wrapped
        err[:, 0:3] = np.degrees(err[:, 0:3])
        err[:, 3:6] *= 1e3
        err[:, 6:] = np.degrees(err[:, 6:])
        n = err.shape[1]
        w = np.ones(n) if self.state_weights is None else np.asarray(self.state_weights, float)
        if w.shape[0] != n:
            raise TuneError(f"{w.shape[0]} state weights for {n} states ({run.state_names})")
        tracking = float(np.sum(w * np.mean(err**2, axis=0)))
        effort = float(np.mean(np.sum(run["u_hat"][sel] ** 2, axis=1)))
        cost = tracking + self.effort_weight * effort
        if not math.isfinite(cost):
            return {"cost": self.failure(1.0), "tracking": tracking, "effort": effort}
        return {"cost": cost, "tracking": tracking, "effort": effort}


@dataclass(frozen=True)
class CostRunner:
    """A sweep runner (picklable) that simulates a spec and returns its :class:`Cost` terms."""

    cost: Cost = field(default_factory=Cost)

    def __call__(self, spec: RunSpec) -> dict[str, Any]:
        """Run ``spec``; returns ``status``, ``message``, ``cost``, ``tracking``, ``effort``."""
        run, _ = execute(spec)
        return {
            "status": run.status,
            "message": str(run.metadata.get("message", "")),
            **self.cost.terms(run),
        }


@dataclass(frozen=True)
class PoleMap:
    """θ ∈ R^2m → 2m stable poles, each pair at least ``min_gap`` apart (module docstring).

    Attributes:
        m: Number of coordinates (6 + torso joints); there are 2m poles.
        min_gap: Smallest distance between the two poles of a coordinate [1/s].
        a_min: Smallest pole magnitude [1/s].
        a_max: Largest pole magnitude [1/s].
    """

    m: int
    min_gap: float = 0.5
    a_min: float = 1.0
    a_max: float = 200.0

    def __post_init__(self) -> None:
        if self.m < 1:
            raise TuneError(f"need at least one coordinate, got m = {self.m}")
        if not (self.a_min > 0.0 and self.a_min + self.min_gap < self.a_max and self.min_gap > 0):
            raise TuneError(
                f"need 0 < a_min, 0 < min_gap and a_min + min_gap < a_max; got a_min "
                f"{self.a_min}, min_gap {self.min_gap}, a_max {self.a_max}"
            )

    def poles(self, theta: np.ndarray) -> np.ndarray:
        """The poles [1/s] of parameters ``theta`` (2m): all negative, pairs distinct."""
        theta = np.asarray(theta, dtype=float)
        if theta.shape != (2 * self.m,):
            raise TuneError(f"expected {2 * self.m} parameters, got shape {theta.shape}")
        a = np.clip(np.exp(np.clip(theta, -50.0, 50.0)), self.a_min, self.a_max)
        g = self.min_gap
        for i in range(self.m):
            x, y = a[i], a[i + self.m]
            if abs(x - y) < g:
                c = min(max(0.5 * (x + y), self.a_min + g / 2), self.a_max - g / 2)
                s = 1.0 if y >= x else -1.0
                a[i], a[i + self.m] = c - s * g / 2, c + s * g / 2
        return -a

    def theta(self, poles: Sequence[float] | np.ndarray) -> np.ndarray:
        """Parameters that map to ``poles`` (which must satisfy the constraints).

        Raises:
            TuneError: A pole that is not real and negative within the bounds, or a pair closer
                than ``min_gap``.
        """
        p = np.asarray(poles, dtype=float)
        if p.shape != (2 * self.m,):
            raise TuneError(f"expected {2 * self.m} poles, got {p.shape[0] if p.ndim else 0}")
        a = -p
        if not np.all(np.isfinite(a)) or np.any(a < self.a_min) or np.any(a > self.a_max):
            raise TuneError(
                f"start poles must lie in [-{self.a_max}, -{self.a_min}] 1/s, got {p.tolist()}"
            )
        gaps = np.abs(a[: self.m] - a[self.m :])
        if np.any(gaps < self.min_gap):
            i = int(np.argmin(gaps))
            raise TuneError(
                f"start poles {i} and {i + self.m} are {gaps[i]:.3g} 1/s apart, closer than "
                f"min_gap {self.min_gap}"
            )
        return np.log(a)


def default_base() -> RunSpec:
    """The tuned run: VF-FASA with the diagonal-M model and the QP on the ``paper`` scenario."""
    return RunSpec(
        controller="vf-fasa",
        allocator="qp",
        scenario="paper",
        noise="low",
        controller_params={"diagonal_inertia": True},
    )


@dataclass
class TuneResult:
    """What :func:`tune` found.

    Attributes:
        poles: The tuned poles [1/s].
        start_poles: The poles it started from [1/s].
        train_cost: Mean cost of the tuned poles on the training seeds.
        train_cost_start: Mean cost of the start poles on the training seeds.
        heldout_cost: Mean cost of the tuned poles on the held-out seeds (None without them).
        heldout_cost_start: Mean cost of the start poles on the held-out seeds.
        heldout: Per-seed costs on the held-out seeds, ``{"start": [...], "tuned": [...]}``.
        evaluations: Candidates evaluated (each on every training seed).
        runs: Simulations run.
        history: ``(evaluation, cost, best so far)`` per evaluated candidate.
        wall_time_s: Wall time [s].
        method: Optimizer.
        base: The tuned run's spec (its seed and poles replaced per evaluation).
        train_seeds: Training seeds.
        heldout_seeds: Held-out seeds.
        cost: The cost definition.
        pole_map: The parametrization.
    """

    poles: list[float]
    start_poles: list[float]
    train_cost: float
    train_cost_start: float
    heldout_cost: float | None
    heldout_cost_start: float | None
    heldout: dict[str, list[float]]
    evaluations: int
    runs: int
    history: list[tuple[int, float, float]]
    wall_time_s: float
    method: str
    base: RunSpec
    train_seeds: list[int]
    heldout_seeds: list[int]
    cost: Cost
    pole_map: PoleMap

    def to_dict(self) -> dict[str, Any]:
        """JSON-serializable form, ``poles`` first (the format ``--poles FILE`` reads)."""
        return {
            "poles": self.poles,
            "start_poles": self.start_poles,
            "train_cost": self.train_cost,
            "train_cost_start": self.train_cost_start,
            "heldout_cost": self.heldout_cost,
            "heldout_cost_start": self.heldout_cost_start,
            "heldout": self.heldout,
            "evaluations": self.evaluations,
            "runs": self.runs,
            "wall_time_s": self.wall_time_s,
            "method": self.method,
            "train_seeds": self.train_seeds,
            "heldout_seeds": self.heldout_seeds,
            "cost": asdict(self.cost),
            "pole_map": asdict(self.pole_map),
            "run": {**self.base.as_dict(), "seed": None},
            "history": [list(h) for h in self.history],
        }


def write_poles(path: str | Path, result: TuneResult | Sequence[float]) -> Path:
    """Write a poles file (atomically, :func:`vffasa.poles_io.write_poles`) with the tuning record.

    Raises:
        PoleError: Poles that are not a valid set (nothing is written).
    """
    if isinstance(result, TuneResult):
        return _write_poles(path, result.poles, result.to_dict())
    return _write_poles(path, result)


class _Objective:
    """Mean cost over seeds of the poles of θ, cached, evaluated in batches on a backend."""

    def __init__(
        self,
        base: RunSpec,
        pole_map: PoleMap,
        cost: Cost,
        backend: Backend,
        seeds: Sequence[int],
        bar: ProgressBar,
        budget: int,
    ) -> None:
        self.base = base
        self.pole_map = pole_map
        self.runner = CostRunner(cost)
        self.cost = cost
        self.backend = backend
        self.seeds = list(seeds)
        self.bar = bar
        self.budget = budget
        self.cache: dict[bytes, float] = {}
        self.history: list[tuple[int, float, float]] = []
        self.best = (math.inf, np.zeros(0))
        self.runs = 0
        self.exact: dict[bytes, list[float]] = {}

    def spec(self, theta: np.ndarray, seed: int) -> RunSpec:
        poles = self.exact.get(np.asarray(theta, float).tobytes())
        if poles is None:
            poles = [float(p) for p in self.pole_map.poles(theta)]
        return replace(
            self.base, seed=seed, controller_params={**self.base.controller_params, "poles": poles}
        )

    def costs(self, thetas: Sequence[np.ndarray], seeds: Sequence[int]) -> list[list[float]]:
        """Per-seed costs of each θ (one parallel batch)."""
        tasks = [
            (i * len(seeds) + j, self.spec(th, s))
            for i, th in enumerate(thetas)
            for j, s in enumerate(seeds)
        ]
        values: dict[int, float] = {}

        def on_result(index: int, row: Mapping[str, Any]) -> None:
            c = row.get("cost")
            values[index] = float(c) if isinstance(c, (int, float)) else self.cost.failure(0.0)

        self.backend.run(tasks, self.runner, on_result)
        self.runs += len(tasks)
        return [[values[i * len(seeds) + j] for j in range(len(seeds))] for i in range(len(thetas))]

    def batch(self, thetas: Sequence[np.ndarray]) -> list[float]:
        """Mean training cost of each θ, computing only the ones not cached."""
        todo = [th for th in dict.fromkeys(np.asarray(t, float).tobytes() for t in thetas)]
        todo = [k for k in todo if k not in self.cache]
        fresh = [np.frombuffer(k) for k in todo]
        if fresh:
            for key, th, per_seed in zip(todo, fresh, self.costs(fresh, self.seeds), strict=True):
                value = float(np.mean(per_seed))
                self.cache[key] = value
                if value < self.best[0]:
                    self.best = (value, th.copy())
                self.history.append((len(self.history) + 1, value, self.best[0]))
                self.bar.update(1, f"best {self.best[0]:.4g}")
        return [self.cache[np.asarray(t, float).tobytes()] for t in thetas]

    def __call__(self, theta: np.ndarray) -> float:
        return self.batch([theta])[0]


def tune(
    base: RunSpec | None = None,
    *,
    start: Sequence[float] | None = None,
    train_seeds: Sequence[int] = (0, 1, 2),
    heldout_seeds: Sequence[int] = (100, 101, 102, 103, 104),
    budget: int = 60,
    method: str = "nelder-mead",
    cost: Cost | None = None,
    min_gap: float = 0.5,
    pole_bounds: tuple[float, float] = (1.0, 200.0),
    step: float = 0.2,
    backend: str | Backend = "local",
    workers: int | None = None,
    scheduler: str | None = None,
    progress: bool = True,
) -> TuneResult:
    """Tune the VF-FASA poles of ``base`` (see the module docstring for cost and constraints).

    Args:
        base: The run to tune (default :func:`default_base`); its controller must be vf-fasa.
        start: Start poles (default: the robot's :func:`vffasa.fasa.default_poles`, which for the
            crocodile are the paper's).
        train_seeds: Seeds every candidate is evaluated on (their mean cost is minimized).
        heldout_seeds: Seeds for the final comparison, disjoint from ``train_seeds`` (may be empty).
        budget: Most candidates evaluated (Nelder–Mead needs at least 2m + 2).
        method: "nelder-mead" or "powell".
        cost: The cost (default :class:`Cost()`).
        min_gap: Smallest distance between the two poles of a coordinate [1/s].
        pole_bounds: Smallest and largest pole magnitude [1/s].
        step: Nelder–Mead's initial simplex size in θ (log pole magnitude).
        backend: "local", "dask" or a :class:`vffasa.sweep.Backend` (left open).
        workers: Worker processes.
        scheduler: Dask scheduler address.
        progress: Draw a progress bar on stderr.

    Returns:
        The tuned poles with their cost and the start poles' cost on training and held-out seeds.

    Raises:
        TuneError: A non-VF-FASA base, a bad budget, overlapping or empty seeds, bad start poles.
    """
    t0 = time.perf_counter()
    base = base or default_base()
    if base.controller != "vf-fasa":
        raise TuneError(f"tune optimizes VF-FASA's poles; got controller {base.controller!r}")
    validate_spec(base)
    if method not in METHODS:
        raise TuneError(f"unknown method {method!r}; expected one of: {', '.join(METHODS)}")
    train = [int(s) for s in train_seeds]
    held = [int(s) for s in heldout_seeds]
    if not train:
        raise TuneError("no training seeds")
    if set(train) & set(held):
        raise TuneError(f"held-out seeds {sorted(set(train) & set(held))} are also training seeds")
    cost = cost or Cost()
    robot = build_robot(base.robot, base.torso_joints, base.feet)
    m = 6 + robot.n_torso
    pole_map = PoleMap(m, min_gap=min_gap, a_min=pole_bounds[0], a_max=pole_bounds[1])
    start_poles = np.asarray(default_poles(robot.n_torso) if start is None else start, float)
    theta0 = pole_map.theta(start_poles)
    n = 2 * m
    if int(budget) != budget or budget < 1:
        raise TuneError(f"budget must be a positive integer, got {budget}")
    if method == "nelder-mead" and budget < n + 2:
        raise TuneError(
            f"Nelder–Mead needs a budget of at least {n + 2} candidates for {n} poles (its "
            f"initial simplex has {n + 1}); got {budget}"
        )
    be = make_backend(backend, workers, scheduler)
    own = isinstance(backend, str)
    bar = ProgressBar(budget, label="tune", enabled=progress)
    objective = _Objective(base, pole_map, cost, be, train, bar, int(budget))
    objective.exact[theta0.tobytes()] = [float(p) for p in start_poles]  # not exp(log(p))
    try:
        if method == "nelder-mead":
            simplex = np.vstack([theta0, theta0 + step * np.eye(n)])
            start_cost = objective.batch(list(simplex))[0]  # the simplex as one parallel batch
            scipy.optimize.minimize(
                objective,
                theta0,
                method="Nelder-Mead",
                options={
                    "maxfev": int(budget),
                    "initial_simplex": simplex,
                    "xatol": 1e-3,
                    "fatol": 1e-6 * max(1.0, abs(start_cost)),
                },
            )
        else:
            start_cost = objective(theta0)
            lo, hi = math.log(pole_map.a_min), math.log(pole_map.a_max)
            scipy.optimize.minimize(
                objective,
                theta0,
                method="Powell",
                bounds=[(lo, hi)] * n,
                options={"maxfev": int(budget), "xtol": 1e-3, "ftol": 1e-6},
            )
        best_cost, best_theta = objective.best
        if best_cost >= start_cost:
            best_cost, best_theta = start_cost, theta0
        tuned = np.asarray(objective.spec(best_theta, 0).controller_params["poles"])
        paper_design(tuned)  # raises PoleError if the parametrization ever let one through
        held_costs: dict[str, list[float]] = {"start": [], "tuned": []}
        if held:
            cs = objective.costs([theta0, best_theta], held)
            held_costs = {"start": cs[0], "tuned": cs[1]}
    finally:
        if own:
            be.close()
    return TuneResult(
        poles=[float(p) for p in tuned],
        start_poles=[float(p) for p in start_poles],
        train_cost=float(best_cost),
        train_cost_start=float(start_cost),
        heldout_cost=float(np.mean(held_costs["tuned"])) if held else None,
        heldout_cost_start=float(np.mean(held_costs["start"])) if held else None,
        heldout=held_costs,
        evaluations=len(objective.history),
        runs=objective.runs,
        history=objective.history,
        wall_time_s=time.perf_counter() - t0,
        method=method,
        base=base,
        train_seeds=train,
        heldout_seeds=held,
        cost=cost,
        pole_map=pole_map,
    )
