"""The plant comparison of ``vffasa reproduce``: both plants' rows, checked against physics."""

from __future__ import annotations

import numpy as np
import pytest

from vffasa.reproduce_mujoco import (
    PLANTS,
    ROWS,
    plant_log_path,
    plant_metrics,
    plant_specs,
    render_plant_section,
    run_plant_job,
)
from vffasa.sim.log import Run


def test_short_section_has_both_plants_rows_and_logs_carry_the_weight(tmp_path):
    """A 0.9-s VF-FASA + QP run per plant: one row each, and each log's feet carry m g.

    The oracle is the static balance: after the stand-up (0.6–0.9 s, before the push) the
    measured vertical ground forces sum to the robot's weight — MuJoCo's contact forces
    (``mj_contactForce``) on one plant, the rigid plant's applied anchor forces on the other.
    """
    specs = plant_specs(seed=0, duration=0.9, rows=["vf-fasa/qp"], faults=False, crawl_cycles=None)
    assert sorted(s.plant for s in specs) == sorted(PLANTS)
    results = [run_plant_job(s, str(plant_log_path(tmp_path, s))) for s in specs]
    pm = plant_metrics(results)
    text = render_plant_section(pm)
    label = ROWS["vf-fasa/qp"][0]
    for plant in PLANTS:
        m = pm["runs"][plant]["vf-fasa/qp"]
        assert m["status"] == "ok", m
        assert f"| {label} | {plant} | ok |" in text
        spec = next(s for s in specs if s.plant == plant)
        run = Run.load(plant_log_path(tmp_path, spec))
        assert run.metadata["plant"] == plant
        sel = run.window(0.6, 0.9)
        fz = np.sum(run["forces"][sel, :, 2], axis=1)
        mg = run.metadata["mass"] * 9.81
        assert abs(np.mean(fz) / mg - 1.0) < 0.03, (plant, np.mean(fz), mg)
        # Both plants start at the same height: the first logged base height agrees to 1 mm.
        assert abs(run["x"][0, 5] - 0.8 * run.metadata["standing_height"]) < 1e-3
    assert "leg_share_pct" in pm["runs"]["mujoco"]["vf-fasa/qp"]
    assert "leg_share_pct" not in pm["runs"]["rigid"]["vf-fasa/qp"]


def test_section_flags_the_paper_models_limit_cycle_on_mujoco(tmp_path):
    """0.9-s QP runs with the paper's diagonal model and with the full M on both plants: only
    the diagonal model on MuJoCo is in a Nyquist-frequency limit cycle (its 500-Hz loop's
    alternating eigenvalue leaves the unit circle there, ``tests/test_nyquist_oscillation.py``),
    and the section says so beside the table's share."""
    rows = ["vf-fasa/qp", "vf-fasa-full-m/qp"]
    specs = plant_specs(seed=0, duration=0.9, rows=rows, faults=False, crawl_cycles=None)
    pm = plant_metrics([run_plant_job(s, str(plant_log_path(tmp_path, s))) for s in specs])
    osc = {(p, r): pm["runs"][p][r]["nyquist_oscillation"] for p in PLANTS for r in rows}
    assert osc[("mujoco", "vf-fasa/qp")]["nyquist_share"] > 0.9  # the limit cycle
    assert not osc[("mujoco", "vf-fasa-full-m/qp")]["detected"]
    assert not osc[("rigid", "vf-fasa-full-m/qp")]["detected"]
    # On the rigid plant the same mode is stable (z = −0.64): excited by the low noise only.
    assert osc[("rigid", "vf-fasa/qp")]["nyquist_share"] < 0.8
    text = render_plant_section(pm)
    assert f"- {ROWS['vf-fasa/qp'][0]} on MuJoCo: the command oscillates at the Nyquist" in text
    assert "(oscillates)" in text


@pytest.mark.slow
def test_default_section_runs_every_row_on_both_plants(tmp_path):
    """The default set: every row, the fault runs and the crawl, on both plants."""
    specs = plant_specs()
    results = [run_plant_job(s, str(plant_log_path(tmp_path, s))) for s in specs]
    pm = plant_metrics(results)
    for plant in PLANTS:
        assert set(ROWS) <= set(pm["runs"][plant])
        assert {"fault-nominal", "fault-leg", "fault-torso", "crawl"} <= set(pm["runs"][plant])
        assert f"{plant}/fault-leg" in pm["fault"]
        assert pm["crawl"][plant]["distance_commanded_mm"] > 0
    text = render_plant_section(pm)
    for label, *_ in ROWS.values():
        for plant in PLANTS:
            assert f"| {label} | {plant} |" in text


def test_fault_sentence_names_the_limit_cycle_when_the_nominal_run_oscillates():
    """The W = I fault run's peak |τ_f1| on MuJoCo is blamed on the limit cycle when that run is
    flagged, and on leg inertia and contact transients otherwise."""
    from vffasa.reproduce_mujoco import _fault_crawl_differences

    osc = {"detected": True, "amplitude": 12.6, "channel": "q_f1", "nyquist_share": 0.99}
    pm = {
        "fault": {
            "rigid/fault-torso": {"tau_f1_peak_nominal_nm": 10.8},
            "mujoco/fault-torso": {"tau_f1_peak_nominal_nm": 32.4},
        },
        "runs": {"mujoco": {"fault-nominal": {"nyquist_oscillation": osc}}},
    }
    (line,) = _fault_crawl_differences(pm)
    assert "±12.6 N m per tick in the q_f1 channel" in line and "limit cycle" in line
    osc["detected"] = False
    (line,) = _fault_crawl_differences(pm)
    assert "limit cycle" not in line and "legs' own inertia" in line
