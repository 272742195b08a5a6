"""Pole tuning: the parametrization keeps poles stable and pairs distinct, the cost is the stated
formula, and a tiny budget lowers the cost and writes a poles file the rest of vffasa reads."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from vffasa.cli.tune import main
from vffasa.errors import PoleError, UnknownNameError
from vffasa.experiment import RunSpec, execute
from vffasa.fasa import PAPER_POLES, paper_design
from vffasa.sim.log import Run
from vffasa.tune import (
    Cost,
    CostRunner,
    PoleMap,
    TuneError,
    default_base,
    load_poles,
    tune,
    write_poles,
)


def check_poles(poles, min_gap=0.5, m=8):
    p = np.asarray(poles)
    assert p.shape == (2 * m,)
    assert np.all(np.isfinite(p)) and np.all(p < 0)
    assert np.all(np.abs(p[:m] - p[m:]) >= min_gap - 1e-9)
    paper_design(p)  # raises PoleError on an unstable pole or an equal pair


# --- parametrization -------------------------------------------------------------------------


def test_paper_poles_map_to_themselves():
    pm = PoleMap(8)
    np.testing.assert_allclose(pm.poles(pm.theta(PAPER_POLES)), PAPER_POLES, rtol=1e-13)


def test_every_parameter_vector_gives_stable_distinct_poles():
    rng = np.random.default_rng(0)
    pm = PoleMap(8, min_gap=0.5, a_min=1.0, a_max=200.0)
    thetas = [rng.normal(3.0, 2.5, 16) for _ in range(400)]
    equal = rng.normal(3.0, 1.0, 8)
    thetas += [np.concatenate([equal, equal]), np.full(16, -40.0), np.full(16, 40.0)]
    thetas += [np.concatenate([np.full(8, 0.0), np.full(8, 0.01)])]  # both at a_min
    for th in thetas:
        p = pm.poles(th)
        check_poles(p)
        assert np.all(-p >= 1.0 - 1e-12) and np.all(-p <= 200.0 + 1e-12)


def test_pole_map_rejects_bad_start_and_settings():
    pm = PoleMap(8)
    with pytest.raises(TuneError, match="lie in"):
        pm.theta(np.abs(PAPER_POLES))
    close = PAPER_POLES.copy()
    close[8] = close[0] - 0.1
    with pytest.raises(TuneError, match="closer than min_gap"):
        pm.theta(close)
    with pytest.raises(TuneError, match="expected 16"):
        pm.theta(PAPER_POLES[:10])
    with pytest.raises(TuneError):
        PoleMap(8, min_gap=0.0)
    with pytest.raises(TuneError):
        PoleMap(8, a_min=5.0, a_max=5.2, min_gap=0.5)


# --- cost ------------------------------------------------------------------------------------


def fake_run(status="ok", n=201, duration=1.0):
    t = np.linspace(0.0, duration, n)
    x = np.zeros((n, 8))
    x[:, 0] = np.radians(2.0)  # roll 2° off
    x[:, 5] = 0.003  # pz 3 mm off
    u = np.zeros((n, 8))
    u[:, 2] = 100.0  # 100 N
    if status != "ok":
        t, x, u = t[: n // 4], x[: n // 4], u[: n // 4]
    meta = {
        "status": status,
        "state_names": ["roll", "pitch", "yaw", "px", "py", "pz", "q_f1", "q_h1"],
        "scenario": {"duration": duration},
    }
    return Run({"t": t, "x": x, "x_ref": np.zeros_like(x), "u_hat": u}, meta)


def test_cost_is_the_stated_formula():
    run = fake_run()
    terms = Cost(effort_weight=1e-4, t_start=0.5).terms(run)
    assert terms["tracking"] == pytest.approx(2.0**2 + 3.0**2)  # deg² + mm²
    assert terms["effort"] == pytest.approx(100.0**2)
    assert terms["cost"] == pytest.approx(13.0 + 1e-4 * 1e4)
    w = (10.0, 1, 1, 1, 1, 0.0, 1, 1)
    assert Cost(state_weights=w, effort_weight=0.0).terms(run)["cost"] == pytest.approx(40.0)
    with pytest.raises(TuneError, match="state weights"):
        Cost(state_weights=(1.0, 2.0)).terms(run)
    with pytest.raises(TuneError):
        Cost(effort_weight=-1.0)


def test_a_fall_costs_the_penalty_less_what_it_survived():
    fell = Cost(fall_penalty=1e4).terms(fake_run("fell"))
    assert 1e4 < fell["cost"] < 2e4
    assert fell["cost"] == pytest.approx(1e4 * (2.0 - 0.25), rel=0.02)
    assert fell["cost"] > 1e3 * Cost().terms(fake_run())["cost"]


def stated_formula(run, t_start: float, effort_weight: float = 1e-5) -> float:
    """The module docstring's J, written out here: Σ_j mean_t (x_j − x_ref,j)² in degrees and
    millimetres (angle differences taken the short way round) + λ mean_t |û|², over t ≥ t_start."""
    sel = run["t"] >= t_start - 1e-12
    diff = run["x"][sel] - run["x_ref"][sel]
    deg = np.degrees(diff)
    deg[:, 0:3] = (deg[:, 0:3] + 180.0) % 360.0 - 180.0
    units = np.concatenate([deg[:, 0:3], 1e3 * diff[:, 3:6], deg[:, 6:]], axis=1)
    tracking = sum(float(np.mean(units[:, j] ** 2)) for j in range(units.shape[1]))
    effort = float(np.mean([float(u @ u) for u in run["u_hat"][sel]]))
    return tracking + effort_weight * effort


def test_yaw_error_across_the_wrap_is_the_short_way_round():
    run = fake_run()
    run["x"][:, 0] = 0.0
    run["x"][:, 2] = np.radians(179.0)
    run["x_ref"][:, 2] = np.radians(-179.0)  # 2° apart, not 358°
    terms = Cost(effort_weight=0.0, t_start=0.5).terms(run)
    assert terms["tracking"] == pytest.approx(2.0**2 + 3.0**2)


def test_cost_runner_on_a_real_run_is_the_stated_formula_on_its_log():
    spec = replace(default_base(), scenario="standing", duration=0.4, seed=3)
    row = CostRunner(Cost(t_start=0.2))(spec)
    run, _ = execute(spec)  # seeded: the same run the runner simulated
    assert row["status"] == "ok"
    assert row["cost"] == pytest.approx(stated_formula(run, 0.2), rel=1e-12)


# --- tuning ----------------------------------------------------------------------------------

TINY = replace(default_base(), scenario="standing", duration=0.8)
TINY_COST = Cost(t_start=0.3)


@pytest.fixture(scope="module")
def tiny():
    return tune(
        TINY, train_seeds=[0], heldout_seeds=[100], budget=18, cost=TINY_COST, workers=2,
        progress=False,
    )  # fmt: skip


def test_tiny_budget_lowers_the_training_cost_and_keeps_poles_valid(tiny):
    assert tiny.start_poles == [float(p) for p in PAPER_POLES]
    assert tiny.train_cost < tiny.train_cost_start
    check_poles(tiny.poles)
    assert tiny.poles != tiny.start_poles
    assert 1 <= tiny.evaluations <= 18 and len(tiny.history) == tiny.evaluations
    assert tiny.runs == tiny.evaluations + 2  # one training seed each, then 2 held-out runs
    assert [h[2] for h in tiny.history] == sorted((h[2] for h in tiny.history), reverse=True)
    assert tiny.history[-1][2] == tiny.train_cost
    # the reported start cost is the paper poles' cost: the formula on a fresh run's log
    spec = replace(TINY, seed=0, controller_params={**TINY.controller_params,
                                                    "poles": tiny.start_poles})  # fmt: skip
    run, _ = execute(spec)
    assert tiny.train_cost_start == pytest.approx(stated_formula(run, 0.3), rel=1e-12)
    # held-out seeds: both pole sets evaluated on seeds the optimizer never saw
    assert tiny.heldout_seeds == [100] and len(tiny.heldout["tuned"]) == 1
    assert math.isfinite(tiny.heldout_cost) and math.isfinite(tiny.heldout_cost_start)
    tuned_spec = replace(spec, seed=100, controller_params={**TINY.controller_params,
                                                            "poles": tiny.poles})  # fmt: skip
    run, _ = execute(tuned_spec)
    assert tiny.heldout_cost == pytest.approx(stated_formula(run, 0.3), rel=1e-12)


def test_poles_file_is_read_by_simulate_and_the_api(tiny, tmp_path, croc, capsys):
    from vffasa.cli import main as cli_main
    from vffasa.cli._common import load_poles_option
    from vffasa.controllers import VFFASA

    path = write_poles(tmp_path / "poles.json", tiny)
    data = json.loads(path.read_text())
    assert data["poles"] == tiny.poles and data["heldout_cost"] == tiny.heldout_cost
    assert load_poles(path) == tiny.poles == load_poles_option(str(path))
    ctrl = VFFASA(croc, poles=load_poles(path), diagonal_inertia=True)
    assert ctrl is not None
    args = ["simulate", "--controller-model", "diagonal", "--poles", str(path)]
    assert cli_main([*args, "--scenario", "standing", "--duration", "0.2", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["status"] == "ok"


def test_bad_tuning_problems():
    with pytest.raises(TuneError, match="VF-FASA"):
        tune(RunSpec(controller="mf-pd"), progress=False)
    with pytest.raises(TuneError, match="also training seeds"):
        tune(TINY, train_seeds=[0, 1], heldout_seeds=[1, 2], progress=False)
    with pytest.raises(TuneError, match="at least 18"):
        tune(TINY, budget=10, progress=False)
    with pytest.raises(TuneError, match="unknown method"):
        tune(TINY, method="bfgs", progress=False)
    with pytest.raises(UnknownNameError):
        tune(replace(TINY, allocator="lsq"), progress=False)
    with pytest.raises(TuneError, match="expected 16"):
        tune(TINY, start=[-10.0, -20.0], progress=False)


def test_load_poles_errors(tmp_path):
    (tmp_path / "a.json").write_text('{"poles": "fast"}')
    with pytest.raises(PoleError, match="list of numbers"):
        load_poles(tmp_path / "a.json")
    with pytest.raises(PoleError, match="cannot read"):
        load_poles(tmp_path / "missing.json")
    (tmp_path / "b.json").write_text(json.dumps([-1.0, -2.0]))
    assert load_poles(tmp_path / "b.json") == [-1.0, -2.0]


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--seeds", "0-2", "--heldout-seeds", "2-3"], "also training seeds"),
        (["--budget", "5"], "at least 18"),
        (["--noise", "medium"], "unknown noise level"),
        (["--start", "/nonexistent.json"], "cannot read poles file"),
        (["--state-weights", "a,b"], "bad --state-weights"),
    ],
)
def test_cli_bad_input(tmp_path, capsys, args, message):
    assert main(["--out", str(tmp_path / "p.json"), *args, "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("vffasa: error:") and message in err and err.count("\n") == 1


@pytest.mark.slow
def test_tune_on_the_paper_scenario_generalizes(tmp_path, capsys):
    out = tmp_path / "poles.json"
    args = ["--out", str(out), "--seeds", "0-1", "--heldout-seeds", "100-102", "--budget", "40"]
    assert main([*args, "--workers", "2", "--no-progress"]) == 0
    data = json.loads(out.read_text())
    check_poles(data["poles"])
    assert data["train_cost"] < data["train_cost_start"]
    assert "held-out seeds" in capsys.readouterr().out
