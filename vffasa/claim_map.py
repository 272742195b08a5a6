"""Where the paper's claims hold: each of its five claims over a grid of conditions.

The reproduction's verdict in the paper's exact setting is one point of a space: the plant's
friction μ = 0.5 with a 100-N push that is 99 % of μ m g. This study maps the space.

**Grid** (:class:`ClaimGrid`; :data:`FULL` and :data:`COMPACT`): plant friction μ ∈ {0.5, 0.6,
0.7, 0.8, 1.0, ideal} × push {50, 75, 100} N (literal newtons, +y on the base link's CoM, 1.0–1.5 s)
× allocator {pinv, qp} × controller model {diagonal, full} × seeds 0–4, low noise. "Ideal" is
the rigid plant with ``ideal_contacts`` (:class:`vffasa.sim.Plant` ``ideal=True``): every
commanded foot force applied exactly — no slip, a foot may pull. The QP allocator keeps the
paper's μ = 0.5 in every cell — inside it by the library's default cone margin,
:func:`vffasa.experiment.allocator_mu` ((1 − 0.1) × 0.5 = 0.45) — since the plant's friction is
the swept quantity and the controller's design is not; the pseudoinverse ignores friction. The
controller model applies to every model-based controller of the cell alike (VF-FASA, DC-PD,
VF-MPC); MF-PD has no model. VF-MPC is the library's default (with its Riccati terminal cost).

**A cell and a seed** run what the claims need: the ``paper`` scenario with VF-FASA, MF-PD,
DC-PD and VF-MPC, and VF-FASA's three fault runs (``fault-nominal``, ``fault-leg``,
``fault-torso``), all with the cell's push. The claims are judged per seed by
:func:`vffasa.claims.judge_claims` on these runs' metrics (:func:`vffasa.metrics.run_metrics`,
:func:`vffasa.metrics.fault_reduction`) — the same code that judges the reproduction — and a
claim **holds in a cell** when it holds in at least :data:`HOLD_FRACTION` of the seeds (4 of 5).

**The MuJoCo row** (:data:`MUJOCO_COMPACT`, :data:`MUJOCO_FULL`; ``ClaimGrid(plant="mujoco")``)
runs the same cells on ``crocodile-full`` on the MuJoCo plant — μ ∈ {0.5, 1.0}, 100 N, the QP,
the paper's controller model — with the plant comparison's settings (every run starting at 0.8 ×
the standing height, the QP's cone 10 % inside the paper's μ), so a reader sees whether the
verdict survives a full-body plant.

**Runs** go through :func:`vffasa.sweep.run_sweep` (local worker processes, one table written
as runs finish, resumable: an interrupted map continues where it stopped), or — inside
``vffasa reproduce`` — through :func:`open_claim_map` / :func:`finish_claim_map`, whose session
takes the runs from reproduce's own pool (shared with its other sections). Either way the rigid
plant's runs of one controller, allocator, model, μ and seed — ``paper`` and the three fault
runs at each push — are the same run until 1.0 s (the push) and, at one push, until 2.0 s (the
tracking, shift and ramps): they run as one branched simulation (:mod:`vffasa.sim.branch`,
:func:`vffasa.branched_runs.execute_branched`), each shared prefix once, every row the one its
spec gives alone. Outputs:
``claim_map.png`` (claims × conditions), a Markdown table (:func:`render_markdown`) and the
counts (:meth:`ClaimMapResult.as_dict`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from vffasa.claims import CLAIMS, judge_claims
from vffasa.errors import VFFASAError
from vffasa.experiment import DEFAULT_CONE_MARGIN, RunSpec, allocator_mu
from vffasa.metrics import fault_reduction
from vffasa.paper import ALLOCATOR_CONE_MARGIN, CONTROLLER_PARAMS
from vffasa.reproduce_mujoco import PLANT_ROBOT as MUJOCO_ROBOT
from vffasa.reproduce_mujoco import START_FRACTION as MUJOCO_START_FRACTION
from vffasa.sim.log import atomic_write
from vffasa.sweep import SweepResult, SweepSession, run_id, run_sweep

__all__ = [
    "ALLOCATORS",
    "COMPACT",
    "FULL",
    "HOLD_FRACTION",
    "IDEAL",
    "MODELS",
    "MUJOCO_COMPACT",
    "MUJOCO_FULL",
    "PLANTS",
    "CellResult",
    "ClaimGrid",
    "ClaimMapError",
    "ClaimMapResult",
    "Condition",
    "cell_specs",
    "evaluate",
    "finish_claim_map",
    "open_claim_map",
    "render_markdown",
    "run_claim_map",
    "threshold",
    "verdict",
    "write_figure",
]

#: Plant friction of the ideal plant (``ideal_contacts``): no slip, a foot may pull.
IDEAL = "ideal"
#: The paper's friction coefficient (section IV), kept by the QP allocator in every cell.
PAPER_MU = 0.5
ALLOCATORS = ("pinv", "qp")
#: Controller models: the paper's diagonal of M (section IV) and the full M.
MODELS = ("diagonal", "full")
#: Plants a map can run on.
PLANTS = ("rigid", "mujoco")
#: Share of seeds in which a claim must hold for it to hold in a cell (4 of 5).
HOLD_FRACTION = 0.8
#: Controllers of the ``paper`` runs of a cell (those :func:`judge_claims` compares).
PAPER_RUN_CONTROLLERS = ("vf-fasa", "mf-pd", "dc-pd", "vf-mpc")
_FAULT_SCENARIOS = ("fault-nominal", "fault-leg", "fault-torso")
_NOISE = "low"


class ClaimMapError(VFFASAError):
    """A claim-map grid that cannot be run (an empty axis, an unknown value)."""


@dataclass(frozen=True)
class Condition:
    """One cell of the map.

    Attributes:
        mu: Plant friction coefficient, or :data:`IDEAL`.
        push_n: Push magnitude [N] (+y, literal newtons).
        allocator: "pinv" or "qp".
        model: "diagonal" or "full" (controller model of the model-based controllers).
        plant: "rigid" (the reduced model on point feet) or "mujoco" (the whole URDF).
    """

    mu: float | str
    push_n: float
    allocator: str
    model: str
    plant: str = "rigid"

    @property
    def mu_label(self) -> str:
        """The plant friction as text: ``ideal`` or ``μ = 0.5``."""
        return IDEAL if self.mu == IDEAL else f"μ = {float(self.mu):g}"

    @property
    def key(self) -> str:
        """Identifier such as ``qp/full/100N/mu=0.7`` (``.../ideal``; ``...@mujoco``)."""
        mu = IDEAL if self.mu == IDEAL else f"mu={float(self.mu):g}"
        key = f"{self.allocator}/{self.model}/{self.push_n:g}N/{mu}"
        return key if self.plant == "rigid" else f"{key}@{self.plant}"


@dataclass(frozen=True)
class ClaimGrid:
    """The conditions and seeds of a claim map.

    Attributes:
        mus: Plant friction coefficients (> 0) and/or :data:`IDEAL`.
        pushes_n: Push magnitudes [N] (> 0).
        allocators: Subset of :data:`ALLOCATORS`.
        models: Subset of :data:`MODELS`.
        seeds: Noise seeds.
        robot: Built-in robot of every run (e.g. one reading of Table II: ``crocodile``,
            ``crocodile-published``; ``crocodile-full`` on MuJoCo).
        plant: "rigid" (the reduced model on point feet, :mod:`vffasa.sim.plant`) or "mujoco"
            (the whole URDF, :mod:`vffasa.sim.mujoco_loop`; no :data:`IDEAL`).
    """

    mus: tuple[float | str, ...]
    pushes_n: tuple[float, ...]
    allocators: tuple[str, ...] = ALLOCATORS
    models: tuple[str, ...] = MODELS
    seeds: tuple[int, ...] = (0, 1, 2, 3, 4)
    robot: str = "crocodile"
    plant: str = "rigid"

    def __post_init__(self) -> None:
        if self.plant not in PLANTS:
            raise ClaimMapError(f"claim map: plant {self.plant!r}; expected one of {PLANTS}")
        if self.plant != "rigid" and IDEAL in self.mus:
            raise ClaimMapError(
                f"claim map: plant mu 'ideal' on the {self.plant} plant; the ideal plant is a"
                " rigid-plant option (expected numbers > 0)"
            )
        for name in ("mus", "pushes_n", "allocators", "models", "seeds"):
            if not getattr(self, name):
                raise ClaimMapError(f"claim map: {name} is empty; expected at least one value")
        for mu in self.mus:
            if mu != IDEAL and not (isinstance(mu, (int, float)) and math.isfinite(mu) and mu > 0):
                raise ClaimMapError(f"claim map: plant mu {mu!r}; expected a number > 0 or 'ideal'")
        for p in self.pushes_n:
            if not (math.isfinite(p) and p > 0):
                raise ClaimMapError(f"claim map: push {p!r} N; expected a finite force > 0 [N]")
        for a in self.allocators:
            if a not in ALLOCATORS:
                raise ClaimMapError(f"claim map: allocator {a!r}; expected one of {ALLOCATORS}")
        for m in self.models:
            if m not in MODELS:
                raise ClaimMapError(f"claim map: controller model {m!r}; expected one of {MODELS}")

    def conditions(self) -> list[Condition]:
        """Every cell, allocator-major, then model, push and μ."""
        return [
            Condition(mu, float(p), a, m, self.plant)
            for a in self.allocators
            for m in self.models
            for p in self.pushes_n
            for mu in self.mus
        ]

    def specs(self) -> list[RunSpec]:
        """All runs of the map (duplicates — MF-PD has no model — are run once by the sweep)."""
        out: list[RunSpec] = []
        for c in self.conditions():
            for s in self.seeds:
                out.extend(cell_specs(c, s, self.robot).values())
        return out

    def as_dict(self) -> dict[str, Any]:
        """JSON form."""
        return {
            "mus": list(self.mus),
            "pushes_n": list(self.pushes_n),
            "allocators": list(self.allocators),
            "models": list(self.models),
            "seeds": list(self.seeds),
            "robot": self.robot,
            "plant": self.plant,
        }


#: The full map (``vffasa reproduce --full``).
FULL = ClaimGrid(mus=(0.5, 0.6, 0.7, 0.8, 1.0, IDEAL), pushes_n=(50.0, 75.0, 100.0))
#: The compact slice of the default ``vffasa reproduce``.
COMPACT = ClaimGrid(mus=(0.5, 0.7, 1.0, IDEAL), pushes_n=(100.0,), seeds=(0,))
#: The MuJoCo row of the full map: ``crocodile-full`` on MuJoCo at μ = 0.5 and 1.0 with a 100-N
#: push, the QP and the paper's controller model (the baselines of the plant comparison,
#: :mod:`vffasa.reproduce_mujoco`, run with the QP), 5 seeds. On MuJoCo at 500 Hz the paper's
#: diagonal model is in a Nyquist-frequency limit cycle (``docs/nyquist-oscillation.md``); the
#: same row with the full model, ``replace(MUJOCO_FULL, models=("diagonal", "full"))``, keeps the
#: verdict (``docs/claim-map-full.md``) and is left out of ``--full`` to keep it under 15 min.
MUJOCO_FULL = ClaimGrid(
    mus=(0.5, 1.0),
    pushes_n=(100.0,),
    allocators=("qp",),
    models=("diagonal",),
    robot=MUJOCO_ROBOT,
    plant="mujoco",
)
#: The MuJoCo row of the default ``vffasa reproduce``: :data:`MUJOCO_FULL` with seed 0.
MUJOCO_COMPACT = replace(MUJOCO_FULL, seeds=(0,))


def cell_specs(condition: Condition, seed: int, robot: str = "crocodile") -> dict[str, RunSpec]:
    """The runs of one cell and seed: the ``paper`` runs of four controllers, three fault runs.

    On the rigid plant the QP allocates with the paper's μ = 0.5 (cone margin
    :data:`vffasa.paper.ALLOCATOR_CONE_MARGIN`, as the reproduction's tables); on MuJoCo with
    the plant comparison's settings (:mod:`vffasa.reproduce_mujoco`: the QP's cone 10 % inside
    the paper's μ, (1 − 0.1) × 0.5 = 0.45, since a soft contact creeps at the cone's edge; every
    run starts at 0.8 × the standing height). In both the allocator's μ stays that of μ = 0.5
    whatever the plant's: the plant's friction is the swept quantity, the controller's design
    is not.

    Keys: "controller/allocator/low" and "fault-…/vf-fasa/allocator/low" (:attr:`RunSpec.key`,
    without the plant's suffix).
    """
    a = condition.allocator
    ideal = condition.mu == IDEAL
    mu = PAPER_MU if ideal else float(condition.mu)
    mujoco = condition.plant == "mujoco"
    margin = DEFAULT_CONE_MARGIN if mujoco else ALLOCATOR_CONE_MARGIN
    allocator_params = {"mu": allocator_mu(PAPER_MU, margin)} if a == "qp" else {}
    diagonal = condition.model == "diagonal"

    def spec(controller: str, scenario: str) -> RunSpec:
        params = dict(CONTROLLER_PARAMS.get(controller, {})) if diagonal else {}
        return RunSpec(
            controller,
            a,
            scenario,
            _NOISE,
            int(seed),
            robot=robot,
            controller_params=params,
            allocator_params=dict(allocator_params),
            push_force=(0.0, float(condition.push_n), 0.0),
            mu=mu,
            cone_margin=margin,
            ideal_contacts=ideal,
            plant=condition.plant,
            start_fraction=MUJOCO_START_FRACTION if mujoco else None,
        )

    out = {f"{c}/{a}/{_NOISE}": spec(c, "paper") for c in PAPER_RUN_CONTROLLERS}
    for sc in _FAULT_SCENARIOS:
        out[f"{sc}/vf-fasa/{a}/{_NOISE}"] = spec("vf-fasa", sc)
    return out


# ------------------------------------------------------------------------- evaluation
@dataclass(frozen=True)
class CellResult:
    """The claims in one cell.

    Attributes:
        condition: The cell.
        counts: Seeds in which each claim held.
        seeds: Seeds of the grid.
        evaluated: Seeds whose runs were all present.
        holds: Whether each claim holds in the cell (≥ :data:`HOLD_FRACTION` of the seeds).
        oscillating: VF-FASA runs of the evaluated seeds whose command oscillates at the Nyquist
            frequency (:mod:`vffasa.nyquist_oscillation`: a limit cycle the run's status does
            not show).
        vf_fasa_runs: VF-FASA runs of the evaluated seeds.
    """

    condition: Condition
    counts: dict[str, int]
    seeds: int
    evaluated: int
    holds: dict[str, bool]
    oscillating: int = 0
    vf_fasa_runs: int = 0

    @property
    def complete(self) -> bool:
        """Whether every seed's runs were present."""
        return self.evaluated == self.seeds


@dataclass
class ClaimMapResult:
    """A claim map.

    Attributes:
        grid: Its grid.
        cells: One per condition, in :meth:`ClaimGrid.conditions` order.
        claims: Claim names (:data:`vffasa.reproduce.CLAIMS`).
        wall_time_s: Wall time of the runs [s] (0 when evaluated from stored metrics).
        executed: Runs executed by this call.
        skipped: Runs found done (resume).
        files: Files written.
    """

    grid: ClaimGrid
    cells: list[CellResult]
    claims: tuple[str, ...]
    wall_time_s: float = 0.0
    executed: int = 0
    skipped: int = 0
    files: list[Path] = field(default_factory=list)

    def cell(self, condition: Condition) -> CellResult:
        """The result of one condition."""
        for c in self.cells:
            if c.condition == condition:
                return c
        raise KeyError(condition.key)

    def as_dict(self) -> dict[str, Any]:
        """JSON form: the grid, the rule, and per cell the counts and verdicts."""
        return {
            "grid": self.grid.as_dict(),
            "hold_rule": f"a claim holds in a cell when it holds in ≥ {HOLD_FRACTION:.0%} of seeds",
            "claims": list(self.claims),
            "cells": {
                c.condition.key: {
                    "mu": c.condition.mu,
                    "push_n": c.condition.push_n,
                    "allocator": c.condition.allocator,
                    "model": c.condition.model,
                    "seeds": c.seeds,
                    "evaluated": c.evaluated,
                    "counts": c.counts,
                    "holds": c.holds,
                    "vf_fasa_nyquist_oscillating": [c.oscillating, c.vf_fasa_runs],
                }
                for c in self.cells
            },
            "verdict": verdict(self),
            "wall_time_s": self.wall_time_s,
            "executed": self.executed,
            "skipped": self.skipped,
        }


def _unflatten(row: Mapping[str, Any]) -> dict[str, Any]:
    """A sweep row (dotted metric keys) back into :func:`run_metrics`' nested form."""
    out: dict[str, Any] = {}
    for key, value in row.items():
        parts = key.split(".")
        node = out
        for p in parts[:-1]:
            child = node.get(p)
            if not isinstance(child, dict):
                child = {}
                node[p] = child
            node = child
        node[parts[-1]] = value
    return out


def judge_seed(metrics: Mapping[str, Mapping[str, Any]], allocator: str) -> dict[str, bool]:
    """The claims on one cell's runs for one seed (keys of :func:`cell_specs`).

    A claim :func:`judge_claims` cannot judge (a missing run) does not hold.
    """
    runs = {k: dict(v) for k, v in metrics.items() if not k.startswith("fault")}
    nominal = metrics[f"fault-nominal/vf-fasa/{allocator}/{_NOISE}"]
    fault: dict[str, Any] = {}
    for sc in ("fault-leg", "fault-torso"):
        weighted = metrics[f"{sc}/vf-fasa/{allocator}/{_NOISE}"]
        red: dict[str, Any] = dict(fault_reduction(dict(weighted), dict(nominal)))
        red["status"] = weighted.get("status")
        red["nominal_status"] = nominal.get("status")
        fault[f"{sc}/{allocator}"] = red
    judged = judge_claims(runs, fault, allocator)
    return {k: bool(judged.get(k)) for k in CLAIMS}


def evaluate(grid: ClaimGrid, metrics_by_id: Mapping[str, Mapping[str, Any]]) -> ClaimMapResult:
    """Judge every claim in every cell from run metrics.

    Args:
        grid: The map's grid.
        metrics_by_id: :func:`vffasa.metrics.run_metrics` (nested) or sweep rows (dotted keys)
            by :func:`vffasa.sweep.run_id` of their spec.

    Returns:
        The map. A seed with a missing run counts as "not holding" and is reported in
        ``evaluated``.
    """
    claims = tuple(CLAIMS)
    need = math.ceil(HOLD_FRACTION * len(grid.seeds) - 1e-9)
    cells = []
    for cond in grid.conditions():
        counts = dict.fromkeys(claims, 0)
        evaluated = oscillating = vf_fasa = 0
        for seed in grid.seeds:
            specs = cell_specs(cond, seed, grid.robot)
            found = {k: metrics_by_id.get(run_id(s)) for k, s in specs.items()}
            if any(v is None for v in found.values()):
                continue
            evaluated += 1
            nested = {k: _unflatten(v) for k, v in found.items() if v is not None}
            for claim, ok in judge_seed(nested, cond.allocator).items():
                counts[claim] += int(ok)
            for key, m in nested.items():
                if specs[key].controller == "vf-fasa":
                    vf_fasa += 1
                    oscillating += bool(m.get("nyquist_oscillation", {}).get("detected"))
        holds = {c: counts[c] >= need for c in claims}
        cells.append(
            CellResult(cond, counts, len(grid.seeds), evaluated, holds, oscillating, vf_fasa)
        )
    return ClaimMapResult(grid, cells, claims)


# ------------------------------------------------------------------------- running
def run_claim_map(
    grid: ClaimGrid,
    out: str | Path,
    *,
    workers: int | None = None,
    progress: bool = True,
    figure: bool = True,
    branch: bool = True,
) -> ClaimMapResult:
    """Run (or resume) the grid's runs with the sweep machinery, judge, write figure and table.

    Args:
        grid: :data:`COMPACT`, :data:`FULL` or any :class:`ClaimGrid`.
        out: Directory of the sweep (``runs.csv``, ``rows.jsonl``, …), ``claim_map.png`` and
            ``claim_map.md``. An existing sweep there is resumed.
        workers: Worker processes (default: the sweep's).
        progress: Draw a progress bar on stderr.
        figure: Write ``claim_map.png`` (needs matplotlib; skipped without it).
        branch: Run the runs that share a prefix as branched simulations (same rows; false:
            every run alone, e.g. to time the difference).

    Returns:
        The map, with the sweep's counts and wall time.
    """
    start = time.perf_counter()
    sweep = run_sweep(
        grid.specs(),
        Path(out),
        workers=workers,
        resume=True,
        progress=progress,
        plots=False,
        branch=branch,
    )
    return _judge_and_write(grid, sweep, time.perf_counter() - start, figure)


def open_claim_map(grid: ClaimGrid, out: str | Path, *, progress: bool = True) -> SweepSession:
    """Open (or resume) a map's sweep directory for a caller that runs the runs itself.

    ``vffasa reproduce`` runs the map's :attr:`SweepSession.tasks` in its own process pool,
    beside (and shared with) its other runs, hands each result to :meth:`SweepSession.add`, and
    ends with :func:`finish_claim_map`. The directory is then what :func:`run_claim_map` leaves.
    """
    return SweepSession(grid.specs(), Path(out), resume=True, progress=progress)


def finish_claim_map(
    grid: ClaimGrid,
    session: SweepSession,
    *,
    wall_time_s: float = 0.0,
    figure: bool = True,
    workers: int = 0,
) -> ClaimMapResult:
    """Close a session of :func:`open_claim_map`, judge the map, write its table (and figure).

    Args:
        grid: The map's grid (that of the session).
        session: The open session, every task of which has been run or given up.
        wall_time_s: Wall time the caller spent on the map [s] (shared with its other runs).
        figure: Write ``claim_map.png`` (skipped without matplotlib).
        workers: Worker processes that ran the tasks.
    """
    sweep = session.close(plots=False, workers=workers, backend="reproduce")
    return _judge_and_write(grid, sweep, wall_time_s, figure)


def _judge_and_write(
    grid: ClaimGrid, sweep: SweepResult, wall_time_s: float, figure: bool
) -> ClaimMapResult:
    out = sweep.out
    by_id = {str(r["run_id"]): r for r in sweep.rows}
    result = evaluate(grid, by_id)
    result.wall_time_s = wall_time_s
    result.executed, result.skipped = sweep.executed, sweep.skipped
    md = out / "claim_map.md"
    atomic_write(md, render_markdown(result).encode())
    result.files = [md]
    if figure:
        png = write_figure(result, out / "claim_map.png")
        if png is not None:
            result.files.append(png)
    return result


# ------------------------------------------------------------------------- output
_SHORT = {
    "faster_standing_than_mfpd_and_vfmpc": "stands faster than MF-PD and VF-MPC",
    "smaller_push_deviation_than_pds": "smaller push deviation than the PDs",
    "lower_attitude_rmse_than_pds": "lower attitude RMSE than the PDs",
    "rf_unloading_ge_95pct": "unloads the right-front foot ≥ 95 %",
    "torso_torque_reduction": "torso weights lower peak |τ_f1|",
}


def _groups(result: ClaimMapResult) -> list[tuple[str, str]]:
    return [(a, m) for a in result.grid.allocators for m in result.grid.models]


def threshold(
    result: ClaimMapResult, allocator: str, model: str, push_n: float, claim: str | None = None
) -> float | str | None:
    """The smallest plant μ from which a claim (or, with ``claim=None``, every claim) holds.

    "From which" means at that μ and at every larger one of the grid, the ideal plant counting
    as the largest. Returns the μ, :data:`IDEAL` when only the ideal plant passes, or ``None``
    when not even that does.
    """
    order = sorted(result.grid.mus, key=lambda mu: math.inf if mu == IDEAL else float(mu))
    found: float | str | None = None
    for mu in reversed(order):
        cell = result.cell(Condition(mu, float(push_n), allocator, model, result.grid.plant))
        ok = all(cell.holds.values()) if claim is None else cell.holds[claim]
        if not ok:
            break
        found = mu
    return found


def _where(result: ClaimMapResult, a: str, m: str, p: float, claim: str | None) -> str:
    """Where a claim holds: from a threshold μ on, else at which μ, else at no μ (text)."""
    mu0 = threshold(result, a, m, p, claim)
    if mu0 == IDEAL:
        return "only on the ideal plant"
    if mu0 is not None:
        return f"for μ ≥ {float(mu0):g}"
    held = [
        mu
        for mu in result.grid.mus
        if (
            all(result.cell(Condition(mu, float(p), a, m, result.grid.plant)).holds.values())
            if claim is None
            else result.cell(Condition(mu, float(p), a, m, result.grid.plant)).holds[claim]
        )
    ]
    if not held:
        return "at no μ"
    text = ", ".join(IDEAL if mu == IDEAL else f"{float(mu):g}" for mu in held)
    return f"only at μ ∈ {{{text}}}"


def verdict(result: ClaimMapResult) -> list[str]:
    """Sentences about the map: per allocator, model and push, from which plant μ claims hold."""
    lines = []
    for a, m in _groups(result):
        for p in result.grid.pushes_n:
            every = _where(result, a, m, p, None)
            each = "; ".join(
                f"{_SHORT.get(c, c)} {_where(result, a, m, p, c)}" for c in result.claims
            )
            where = "" if result.grid.plant == "rigid" else f"{_plant_name(result.grid)}, "
            lines.append(f"{where}{a}, {m} model, {p:g} N push: all claims hold {every} ({each})")
    return lines


def _plant_name(grid: ClaimGrid) -> str:
    """``MuJoCo (crocodile-full)``, or ``rigid plant (crocodile)``."""
    name = "MuJoCo" if grid.plant == "mujoco" else f"{grid.plant} plant"
    return f"{name} ({grid.robot})"


def _settings_text(grid: ClaimGrid) -> str:
    """How the map's plant and allocator are set (a sentence of its Markdown)."""
    if grid.plant == "mujoco":
        return (
            f" On MuJoCo (`{grid.robot}`: the whole URDF, legs with mass, soft contacts) with the"
            " plant comparison's settings: every run starts at"
            f" {MUJOCO_START_FRACTION:g} × the standing height, and the QP keeps μ ="
            f" {allocator_mu(PAPER_MU, DEFAULT_CONE_MARGIN):g} (the paper's μ with its cone"
            f" {DEFAULT_CONE_MARGIN:.0%} inside, as a soft contact creeps at the edge) in every"
            " cell."
        )
    return (
        " 'ideal' is the rigid plant that applies every commanded foot force exactly (no slip, a"
        " foot may pull); the QP keeps the paper's μ ="
        f" {allocator_mu(PAPER_MU, ALLOCATOR_CONE_MARGIN):g} in every cell, as the reproduction's"
        " tables do."
    )


def render_markdown(result: ClaimMapResult, heading: str = "##", reading: str = "") -> str:
    """The map as Markdown: one table per allocator and model (claims × push, columns μ).

    Args:
        result: The map.
        heading: Markdown heading level of its title.
        reading: Text naming the robot / Table II reading, appended to the title.
    """
    g = result.grid
    n = len(g.seeds)
    need = math.ceil(HOLD_FRACTION * n - 1e-9)
    lines = [
        f"{heading} Where the paper's claims hold" + (f" ({reading})" if reading else ""),
        "",
        f"Plant friction μ × push × allocator × controller model, {n} seed(s) at low noise; a"
        f" claim holds in a cell (✓) when it holds in at least {need} of the {n} seeds (the"
        " count is the number of seeds in which it held)." + _settings_text(g) + " The controller"
        " model is that of VF-FASA,"
        " DC-PD and VF-MPC alike; VF-MPC is the default one (Riccati terminal cost). Claims are"
        " judged by `vffasa.claims.judge_claims`, as in the tables above.",
        "",
        *(f"- {s}" for s in verdict(result)),
        "",
    ]
    header = ["claim", "push [N]", *(IDEAL if mu == IDEAL else f"μ = {mu:g}" for mu in g.mus)]
    for a, m in _groups(result):
        lines += [
            f"**{a}, {m} model**",
            "",
            "| " + " | ".join(header) + " |",
            "| " + " | ".join(["---"] * len(header)) + " |",
        ]
        for claim in result.claims:
            for p in g.pushes_n:
                cells = []
                for mu in g.mus:
                    c = result.cell(Condition(mu, float(p), a, m, result.grid.plant))
                    mark = "✓" if c.holds[claim] else "✗"
                    extra = "" if c.complete else f" ({c.evaluated} run)"
                    cells.append(f"{mark} {c.counts[claim]}/{n}{extra}")
                name = _SHORT.get(claim, claim).replace("|", "\\|")
                lines.append("| " + " | ".join([name, f"{p:g}", *cells]) + " |")
        lines.append("")
        group = [c for c in result.cells if (c.condition.allocator, c.condition.model) == (a, m)]
        flagged = sum(c.oscillating for c in group)
        if flagged:
            lines += [
                f"In {flagged} of the {sum(c.vf_fasa_runs for c in group)} VF-FASA runs of this"
                " table the command oscillates at the Nyquist frequency (a limit cycle bounded by"
                " the allocator's limits, or a lightly damped alternating mode excited by the"
                " noise, which the runs' statuses do not show; see `docs/nyquist-oscillation.md`):"
                " these verdicts describe the robot as simulated, not a controller working as"
                " designed.",
                "",
            ]
    return "\n".join(lines)


def write_figure(
    result: ClaimMapResult, path: str | Path, also: Sequence[ClaimMapResult] = ()
) -> Path | None:
    """``claims × conditions``: one panel per allocator and model, the share of seeds per cell.

    Args:
        result: The map.
        path: The PNG to write (atomically).
        also: More maps drawn below it, one panel per allocator and model each (the MuJoCo
            row beside the rigid plant's map).

    Returns:
        The path, or ``None`` when matplotlib is missing.
    """
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        from vffasa.viz.plots import save_figure
    except ImportError:
        return None
    maps = [result, *also]
    panels = [(r, a, m) for r in maps for a, m in _groups(r)]
    widest = max(len(r.grid.pushes_n) * len(r.grid.mus) for r in maps)
    fig, axes = plt.subplots(
        len(panels),
        1,
        figsize=(max(6.0, 0.55 * widest + 3.5), 1.9 * len(panels) + 0.8),
        squeeze=False,
    )
    for ax, (r, a, m) in zip(axes[:, 0], panels, strict=True):
        g = r.grid
        n = len(g.seeds)
        cols = [(p, mu) for p in g.pushes_n for mu in g.mus]
        share = np.zeros((len(r.claims), len(cols)))
        for j, (p, mu) in enumerate(cols):
            cell = r.cell(Condition(mu, float(p), a, m, g.plant))
            for i, claim in enumerate(r.claims):
                share[i, j] = cell.counts[claim] / n
                mark = "✓" if cell.holds[claim] else "✗"
                ax.text(j, i, mark, ha="center", va="center", fontsize=8)
        ax.imshow(share, cmap="RdYlGn", vmin=0.0, vmax=1.0, aspect="auto")
        ax.set_yticks(range(len(r.claims)))
        ax.set_yticklabels([_SHORT.get(c, c) for c in r.claims], fontsize=7)
        ax.set_xticks(range(len(cols)))
        ax.set_xticklabels(
            [f"{IDEAL if mu == IDEAL else f'μ={mu:g}'}\n{p:g} N" for p, mu in cols], fontsize=6
        )
        ax.set_title(
            f"{_plant_name(g)}: {a}, {m} controller model, share of {n} seed(s)", fontsize=9
        )
    fig.suptitle(
        f"Where the paper's claims hold (✓: in ≥ {HOLD_FRACTION:.0%} of the seeds)", fontsize=10
    )
    fig.tight_layout()
    try:
        return save_figure(fig, path)  # atomically, as every figure of the package
    finally:
        plt.close(fig)
