"""The claim map: grid definition, the 4-of-5 rule on hand-made metrics, outputs, a real cell."""

from __future__ import annotations

from dataclasses import replace

import pytest

from vffasa import claim_map as cm
from vffasa.errors import VFFASAError
from vffasa.sweep import flatten_metrics, read_rows, run_id


def test_full_grid_is_the_issue_s_grid() -> None:
    g = cm.FULL
    assert len(g.conditions()) == 6 * 3 * 2 * 2
    specs = g.specs()
    # Per (μ, push, allocator, seed): MF-PD once (no model) + 6 model-dependent runs per model.
    assert len({run_id(s) for s in specs}) == 6 * 3 * 2 * 5 * (1 + 2 * 6)
    cond = cm.Condition(cm.IDEAL, 75.0, "qp", "diagonal")
    runs = cm.cell_specs(cond, 3)
    assert set(runs) == {
        "vf-fasa/qp/low",
        "mf-pd/qp/low",
        "dc-pd/qp/low",
        "vf-mpc/qp/low",
        "fault-nominal/vf-fasa/qp/low",
        "fault-leg/vf-fasa/qp/low",
        "fault-torso/vf-fasa/qp/low",
    }
    for key, spec in runs.items():
        assert key == spec.key
        assert spec.push_force == (0.0, 75.0, 0.0) and spec.seed == 3 and spec.noise == "low"
        assert spec.ideal_contacts and spec.allocator_params == {"mu": 0.5}  # the paper's mu
        model_based = spec.controller != "mf-pd"
        assert spec.controller_params == ({"diagonal_inertia": True} if model_based else {})
    pinv = cm.cell_specs(cm.Condition(0.7, 100.0, "pinv", "full"), 0)["vf-fasa/pinv/low"]
    assert pinv.mu == 0.7 and not pinv.ideal_contacts and pinv.controller_params == {}


@pytest.mark.parametrize(
    "kwargs",
    [
        {"mus": (), "pushes_n": (100.0,)},
        {"mus": (0.0,), "pushes_n": (100.0,)},
        {"mus": ("wet",), "pushes_n": (100.0,)},
        {"mus": (0.5,), "pushes_n": (-5.0,)},
        {"mus": (0.5,), "pushes_n": (100.0,), "allocators": ("lsq",)},
        {"mus": (0.5,), "pushes_n": (100.0,), "models": ("half",)},
    ],
)
def test_bad_grid_says_what_was_expected(kwargs) -> None:
    with pytest.raises(VFFASAError, match="expected"):
        cm.ClaimGrid(**kwargs)


def _metrics(seed: int) -> dict[str, dict]:
    """Hand-made metrics of one cell and seed, with known verdicts.

    Standing: VF-FASA 0.30 s, MF-PD never, VF-MPC 0.50 s — except seed 4 (VF-MPC 0.20 s).
    Push: VF-FASA 40 mm, PDs 60 mm — except seeds 0 and 1 (PDs 30 mm).
    Tracking: VF-FASA lower on every attitude angle. Right-front 100 N → 3 N (−97 %).
    Torso: 10 N m → 10 N m (no reduction).
    """
    rmse_vf = {"roll_deg": 0.1, "pitch_deg": 0.1, "yaw_deg": 0.1}
    rmse_pd = {"roll_deg": 0.2, "pitch_deg": 0.2, "yaw_deg": 0.2}
    pd_peak = 30.0 if seed in (0, 1) else 60.0

    def paper(rise, peak, rmse):
        return {
            "status": "ok",
            "standing": {"rise_time_s": rise},
            "push": {"peak_py_mm": peak},
            "tracking": {"rmse": rmse},
        }

    def fault(fz, tau):
        return {"status": "ok", "fault": {"rf_fz_mean_n": fz, "tau_f1_peak_nm": tau}}

    return {
        "vf-fasa": paper(0.30, 40.0, rmse_vf),
        "mf-pd": paper(None, pd_peak, rmse_pd),
        "dc-pd": paper(0.40, pd_peak, rmse_pd),
        "vf-mpc": paper(0.20 if seed == 4 else 0.50, 50.0, rmse_pd),
        "fault-nominal": fault(100.0, 10.0),
        "fault-leg": fault(3.0, 10.0),
        "fault-torso": fault(100.0, 10.0),
    }


def _by_id(grid: cm.ClaimGrid, drop: tuple[int, str] | None = None) -> dict[str, dict]:
    out = {}
    for cond in grid.conditions():
        for seed in grid.seeds:
            made = _metrics(seed)
            for key, spec in cm.cell_specs(cond, seed).items():
                if drop == (seed, key):
                    continue
                name = key.split("/")[0]
                # Stored as the sweep stores rows: flattened, dotted keys.
                out[run_id(spec)] = flatten_metrics(made[name])
    return out


def test_a_claim_holds_in_a_cell_when_it_holds_in_four_of_five_seeds() -> None:
    grid = cm.ClaimGrid(mus=(0.6,), pushes_n=(50.0,), allocators=("qp",), models=("full",))
    result = cm.evaluate(grid, _by_id(grid))
    (cell,) = result.cells
    assert cell.complete
    assert cell.counts == {
        "faster_standing_than_mfpd_and_vfmpc": 4,
        "smaller_push_deviation_than_pds": 3,
        "lower_attitude_rmse_than_pds": 5,
        "rf_unloading_ge_95pct": 5,
        "torso_torque_reduction": 0,
    }
    assert cell.holds == {
        "faster_standing_than_mfpd_and_vfmpc": True,
        "smaller_push_deviation_than_pds": False,
        "lower_attitude_rmse_than_pds": True,
        "rf_unloading_ge_95pct": True,
        "torso_torque_reduction": False,
    }
    # A seed whose run is missing counts as not holding: 3 of 5 is no longer enough.
    missing = cm.evaluate(grid, _by_id(grid, drop=(0, "vf-mpc/qp/low")))
    (cell,) = missing.cells
    assert cell.evaluated == 4 and not cell.complete
    assert cell.counts["faster_standing_than_mfpd_and_vfmpc"] == 3
    assert not cell.holds["faster_standing_than_mfpd_and_vfmpc"]


def test_outputs_name_every_cell(tmp_path) -> None:
    grid = cm.ClaimGrid(mus=(0.5, cm.IDEAL), pushes_n=(100.0,), models=("diagonal",))
    result = cm.evaluate(grid, _by_id(grid))
    md = cm.render_markdown(result)
    assert md.count("✓ 4/5") == 2 * 2  # standing claim: both μ × both allocators
    assert "| μ = 0.5 | ideal |" in md
    assert "lower peak \\|τ_f1\\|" in md  # the pipe does not split the table row
    assert all("all claims hold at no μ" in s for s in cm.verdict(result))
    assert cm.threshold(result, "qp", "diagonal", 100.0, "rf_unloading_ge_95pct") == 0.5
    data = result.as_dict()
    assert data["cells"]["pinv/diagonal/100N/ideal"]["counts"]["rf_unloading_ge_95pct"] == 5
    png = cm.write_figure(result, tmp_path / "map.png")
    assert png is not None and png.read_bytes()[:4] == b"\x89PNG"


@pytest.mark.slow
def test_one_real_cell_runs_and_resumes(tmp_path) -> None:
    grid = cm.ClaimGrid(
        mus=(cm.IDEAL,), pushes_n=(100.0,), allocators=("qp",), models=("full",), seeds=(0,)
    )
    first = cm.run_claim_map(grid, tmp_path, workers=2, progress=False, figure=False)
    assert first.executed == 7 and first.cells[0].complete
    again = cm.run_claim_map(grid, tmp_path, workers=2, progress=False, figure=False)
    assert again.executed == 0 and again.skipped == 7
    assert again.cells[0].counts == first.cells[0].counts


def test_threshold_is_the_smallest_mu_from_which_a_claim_holds_for_good() -> None:
    grid = cm.ClaimGrid(
        mus=(0.5, 0.7, 1.0, cm.IDEAL), pushes_n=(100.0,), allocators=("pinv",), models=("full",)
    )
    by_id = _by_id(grid)
    # Break the unloading claim at μ = 0.5 and at μ = 1.0 (3 N → 99 N): it then holds for good
    # only on the ideal plant; at μ = 0.7 it holds, but not from there on.
    for mu in (0.5, 1.0):
        for seed in grid.seeds:
            spec = cm.cell_specs(cm.Condition(mu, 100.0, "pinv", "full"), seed)
            by_id[run_id(spec["fault-leg/vf-fasa/pinv/low"])]["fault.rf_fz_mean_n"] = 99.0
    result = cm.evaluate(grid, by_id)
    assert cm.threshold(result, "pinv", "full", 100.0, "rf_unloading_ge_95pct") == cm.IDEAL
    assert cm.threshold(result, "pinv", "full", 100.0, "lower_attitude_rmse_than_pds") == 0.5
    assert cm.threshold(result, "pinv", "full", 100.0, "torso_torque_reduction") is None
    assert cm.threshold(result, "pinv", "full", 100.0) is None
    text = cm.verdict(result)[0]
    assert "unloads the right-front foot ≥ 95 % only on the ideal plant" in text
    # Holding at μ = 0.7 alone is named as such, not as a threshold.
    for mu in (0.5, cm.IDEAL):
        for seed in grid.seeds:
            spec = cm.cell_specs(cm.Condition(mu, 100.0, "pinv", "full"), seed)
            by_id[run_id(spec["fault-leg/vf-fasa/pinv/low"])]["fault.rf_fz_mean_n"] = 99.0
    text = cm.verdict(cm.evaluate(grid, by_id))[0]
    assert "unloads the right-front foot ≥ 95 % only at μ ∈ {0.7}" in text


def test_mujoco_row_is_the_plant_comparison_s_qp_runs_at_the_paper_s_mu() -> None:
    from vffasa.experiment import allocator_mu
    from vffasa.reproduce_jobs import share_key
    from vffasa.reproduce_mujoco import plant_specs

    g = cm.MUJOCO_COMPACT
    assert g.plant == "mujoco" and g.robot == "crocodile-full" and g.mus == (0.5, 1.0)
    assert cm.MUJOCO_FULL.seeds == (0, 1, 2, 3, 4)
    specs = g.specs()
    assert len(specs) == 2 * 7
    for s in specs:
        assert s.plant == "mujoco" and s.robot == "crocodile-full" and not s.ideal_contacts
        assert s.start_fraction == 0.8 and s.push_force == (0.0, 100.0, 0.0)
        # The QP keeps the paper's mu (10 % inside it, as on MuJoCo everywhere) at either plant mu.
        mu_alloc = s.allocator_params.get("mu", allocator_mu(s.mu, s.cone_margin))
        assert mu_alloc == pytest.approx(0.45)
    cond = cm.Condition(0.5, 100.0, "qp", "diagonal", "mujoco")
    assert cond.key == "qp/diagonal/100N/mu=0.5@mujoco"
    cell = {share_key(s) for s in cm.cell_specs(cond, 0, g.robot).values()}
    section = {share_key(s) for s in plant_specs() if s.plant == "mujoco"}
    assert cell <= section  # the μ = 0.5 cell runs nothing the plant comparison does not
    at_one = {
        share_key(s)
        for s in cm.cell_specs(
            cm.Condition(1.0, 100.0, "qp", "diagonal", "mujoco"), 0, g.robot
        ).values()
    }
    assert not at_one & section
    with pytest.raises(VFFASAError, match="rigid-plant option"):
        cm.ClaimGrid(mus=(cm.IDEAL,), pushes_n=(100.0,), plant="mujoco")
    with pytest.raises(VFFASAError, match="expected one of"):
        cm.ClaimGrid(mus=(0.5,), pushes_n=(100.0,), plant="gazebo")


def test_mujoco_row_rule_and_outputs_on_hand_made_metrics(tmp_path) -> None:
    grid = cm.MUJOCO_FULL
    by_id = {}
    for cond in grid.conditions():
        for seed in grid.seeds:
            made = _metrics(seed)
            for key, spec in cm.cell_specs(cond, seed, grid.robot).items():
                by_id[run_id(spec)] = flatten_metrics(made[key.split("/")[0]])
    result = cm.evaluate(grid, by_id)
    assert [c.condition.key for c in result.cells] == [
        "qp/diagonal/100N/mu=0.5@mujoco",
        "qp/diagonal/100N/mu=1@mujoco",
    ]
    for cell in result.cells:  # the same seeds' verdicts as on the rigid plant's hand-made cell
        assert cell.complete and cell.counts["faster_standing_than_mfpd_and_vfmpc"] == 4
        assert cell.holds["faster_standing_than_mfpd_and_vfmpc"]
        assert not cell.holds["smaller_push_deviation_than_pds"]
    assert cm.threshold(result, "qp", "diagonal", 100.0, "rf_unloading_ge_95pct") == 0.5
    md = cm.render_markdown(result, reading="MuJoCo plant")
    assert "| μ = 0.5 | μ = 1 |" in md and "On MuJoCo (`crocodile-full`" in md
    assert cm.verdict(result)[0].startswith("MuJoCo (crocodile-full), qp, diagonal model")
    rigid_grid = cm.ClaimGrid(mus=(0.5,), pushes_n=(100.0,), models=("diagonal",))
    rigid = cm.evaluate(rigid_grid, _by_id(rigid_grid))
    png = cm.write_figure(rigid, tmp_path / "map.png", also=[result])
    assert png is not None and png.read_bytes()[:4] == b"\x89PNG"


def test_compact_map_s_paper_cells_are_the_main_grid_s_runs() -> None:
    """The claim map's μ = 0.5, 100-N, paper-model cells are runs the main grid makes anyway."""
    from vffasa.reproduce import _specs
    from vffasa.reproduce_jobs import share_key

    main = {share_key(s) for s in _specs(False, 0, None)}
    for a in cm.ALLOCATORS:
        diag = cm.cell_specs(cm.Condition(0.5, 100.0, a, "diagonal"), 0)
        assert {share_key(s) for s in diag.values()} <= main
        full = cm.cell_specs(cm.Condition(0.5, 100.0, a, "full"), 0)
        shared = {k for k, s in full.items() if share_key(s) in main}
        # VF-FASA with the full M and its fault runs, and MF-PD (no model); not DC-PD / VF-MPC.
        assert shared == {f"vf-fasa/{a}/low", f"mf-pd/{a}/low"} | {
            f"fault-{n}/vf-fasa/{a}/low" for n in ("nominal", "leg", "torso")
        }
    other = cm.cell_specs(cm.Condition(0.7, 100.0, "pinv", "diagonal"), 0)
    assert not {share_key(s) for s in other.values()} & main


@pytest.mark.slow
def test_one_real_mujoco_cell(tmp_path) -> None:
    """μ = 1.0 on MuJoCo, seed 0: seven real runs, judged; the claims' runs all finished."""
    grid = replace(cm.MUJOCO_COMPACT, mus=(1.0,))
    result = cm.run_claim_map(grid, tmp_path, workers=2, progress=False, figure=False)
    assert result.executed == 7
    (cell,) = result.cells
    assert cell.complete and cell.condition.plant == "mujoco"
    rows = [r for r in read_rows(tmp_path)]
    assert {r["plant"] for r in rows} == {"mujoco"} and all(r["mu"] == 1.0 for r in rows)
    assert all(r["status"] in ("ok", "fell") for r in rows), [r["message"] for r in rows]


def test_a_session_keeps_its_rows_and_resumes_where_it_stopped(tmp_path) -> None:
    """reproduce's way of running a map: rows handed to the session survive an interruption."""
    grid = cm.ClaimGrid(mus=(0.6,), pushes_n=(50.0,), allocators=("qp",), models=("full",))
    made = {run_id(s): flatten_metrics(m) for s, m in _hand_rows(grid)}

    def row(spec):
        return {**made[run_id(spec)], "attempts": 1, "wall_time_s": 0.0, "worker": "test"}

    first = cm.open_claim_map(grid, tmp_path, progress=False)
    assert len(first.tasks) == 5 * 7
    for index, spec in first.tasks[:20]:
        first.add(index, row(spec))
    first.close(plots=False)  # an interruption: 20 rows kept
    with pytest.raises(VFFASAError, match="holds a sweep"):  # the lock was released, the rows kept
        cm.open_claim_map(replace(grid, seeds=(9,)), tmp_path, progress=False)
    again = cm.open_claim_map(grid, tmp_path, progress=False)
    assert again.skipped == 20 and len(again.tasks) == 5 * 7 - 20
    for index, spec in again.tasks:
        again.add(index, row(spec))
    result = cm.finish_claim_map(grid, again, figure=False)
    (cell,) = result.cells
    assert cell.complete and result.executed == 15 and result.skipped == 20
    assert cell.counts["faster_standing_than_mfpd_and_vfmpc"] == 4  # as run in one go
    assert (tmp_path / "claim_map.md").is_file()


def _hand_rows(grid: cm.ClaimGrid):
    for cond in grid.conditions():
        for seed in grid.seeds:
            made = _metrics(seed)
            for key, spec in cm.cell_specs(cond, seed, grid.robot).items():
                yield spec, made[key.split("/")[0]]


def test_vf_fasa_runs_oscillating_at_the_nyquist_frequency_are_counted_and_said() -> None:
    """Hand-made metrics: seed 1's VF-FASA runs (the paper run and the three fault runs) carry a
    detected Nyquist oscillation, the baselines' runs one too (not counted: VF-FASA only)."""
    grid = cm.ClaimGrid(mus=(0.6,), pushes_n=(50.0,), allocators=("qp",), models=("diagonal",))
    by_id = {}
    for cond in grid.conditions():
        for seed in grid.seeds:
            made = _metrics(seed)
            for key, spec in cm.cell_specs(cond, seed).items():
                m = dict(made[key.split("/")[0]])
                m["nyquist_oscillation"] = {"detected": seed == 1 or spec.controller == "dc-pd"}
                by_id[run_id(spec)] = flatten_metrics(m)
    result = cm.evaluate(grid, by_id)
    (cell,) = result.cells
    assert (cell.oscillating, cell.vf_fasa_runs) == (4, 20)
    assert result.as_dict()["cells"][cell.condition.key]["vf_fasa_nyquist_oscillating"] == [4, 20]
    assert "In 4 of the 20 VF-FASA runs of this table" in cm.render_markdown(result)
    quiet = cm.evaluate(grid, _by_id(grid))  # no oscillation entry at all: nothing said
    assert quiet.cells[0].oscillating == 0
    assert "Nyquist" not in cm.render_markdown(quiet)
