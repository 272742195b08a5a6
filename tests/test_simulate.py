"""The closed loop: reproducibility, standing, falls, the CLI and a quick reproduction."""

import gc
import json
import subprocess
import sys

import numpy as np
import pytest

from vffasa.allocation import QPAllocator, WeightedPseudoInverse
from vffasa.controllers import MFPD, VFFASA
from vffasa.experiment import RunSpec, execute
from vffasa.sim import make_scenario, simulate


def _run(croc, seed, noise="high", duration=0.3, allocator=None):
    return simulate(
        croc,
        VFFASA(croc),
        allocator or QPAllocator(croc),
        make_scenario("paper", croc, duration=duration),
        noise=noise,
        seed=seed,
    )


def test_same_seed_same_log_different_seed_differs(croc):
    a, b, c = _run(croc, 1), _run(croc, 1), _run(croc, 2)
    for name in a.arrays:
        if name == "step_time":
            continue
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)
    assert not np.array_equal(a["q"], c["q"])


def test_standing_up_reaches_the_reference_and_balances_gravity(croc):
    run = simulate(croc, VFFASA(croc), WeightedPseudoInverse(croc), make_scenario("standing", croc))
    assert run.status == "ok"
    x = run["x"]
    assert abs(x[-1, 5] - 0.2) < 1e-3
    # At rest the applied vertical forces carry the weight (statics).
    assert run["forces"][-1, :, 2].sum() == pytest.approx(croc.mass * 9.81, rel=1e-3)
    # VF-FASA's p_z error follows its two poles: within 1 mm after ~0.39 s (module docstring).
    within = np.abs(x[:, 5] - 0.2) < 1e-3
    first = run.t[np.argmax(within)]
    assert 0.3 < first < 0.45


def test_mfpd_sags_by_weight_over_gain(croc):
    run = simulate(croc, MFPD(croc), QPAllocator(croc), make_scenario("standing", croc))
    sag = 0.2 - run["x"][-1, 5]
    assert sag == pytest.approx(croc.mass * 9.81 / 5200.0, rel=0.05)


def test_fall_stops_the_run_cleanly(croc):
    spec = RunSpec("mf-pd", "qp", "push", "none", push_force=(0.0, 2000.0, 0.0))
    run, metrics = execute(spec)
    assert run.status == "fell"
    assert "t =" in run.metadata["message"]
    assert run.t.size < 1000
    assert np.all(np.isfinite(run["q"]))
    assert metrics["status"] == "fell"


def test_log_metadata_and_round_trip(croc, tmp_path):
    spec = RunSpec("vf-fasa", "qp", "standing", "low", seed=3, duration=0.1)
    run, _ = execute(spec, tmp_path / "r.npz")
    from vffasa.sim import Run

    back = Run.load(tmp_path / "r.npz")
    assert back.metadata["seed"] == 3
    assert back.metadata["controller"]["name"] == "vf-fasa"
    assert back.metadata["spec"]["scenario"] == "standing"
    np.testing.assert_array_equal(back["q"], run["q"])
    assert back["t"].shape == (50,)  # 0.1 s at dt = 2 ms: every step, no more
    np.testing.assert_allclose(np.diff(back["t"]), 0.002, rtol=1e-12)


def _cli(*args):
    return subprocess.run(
        [sys.executable, "-m", "vffasa.cli", *args], capture_output=True, text=True, timeout=300
    )


def test_cli_simulate(tmp_path):
    out = tmp_path / "run.npz"
    res = _cli("simulate", "--scenario", "standing", "--duration", "0.2", "--out", str(out))
    assert res.returncode == 0, res.stderr
    assert "status           ok" in res.stdout
    from vffasa.sim import Run

    assert Run.load(out).t.shape == (100,)  # 0.2 s at the 0.002 s plant step
    res = _cli("simulate", "--scenario", "standing", "--duration", "0.1", "--json")
    assert json.loads(res.stdout)["status"] == "ok"


@pytest.mark.parametrize(
    "args",
    [
        ("simulate", "--controller", "pid"),
        ("simulate", "--scenario", "moon"),
        ("simulate", "--duration", "-1"),
        ("simulate", "--robot", "nosuch"),
        ("simulate", "--poles", "/nonexistent.json"),
        ("simulate", "--mu", "0"),
    ],
)
def test_cli_simulate_bad_arguments_exit_2(args):
    res = _cli(*args)
    assert res.returncode == 2, (res.stdout, res.stderr)
    assert len(res.stderr.strip().splitlines()) == 1, res.stderr
    assert "Traceback" not in res.stderr


def test_quick_reproduce_end_to_end(tmp_path):
    res = _cli("reproduce", "--quick", "--out", str(tmp_path), "--no-progress")
    assert res.returncode == 0, res.stderr
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert set(metrics["runs"]) == {
        "vf-fasa/pinv/low",
        "vf-fasa/qp/low",
        "mf-pd/pinv/low",
        "mf-pd/qp/low",
    }
    vf = metrics["runs"]["vf-fasa/qp/low"]
    assert vf["status"] == "ok"
    assert set(vf["tracking"]["rmse"]) == {
        "roll_deg",
        "pitch_deg",
        "yaw_deg",
        "px_mm",
        "py_mm",
        "pz_mm",
        "q_f1_deg",
        "q_h1_deg",
    }
    assert "claims" in metrics and "claims_qp" in metrics
    # Both readings of Table II's front-link I_zz, side by side (the published one: VF-FASA only).
    assert set(metrics["readings"]) == {"corrected", "published"}
    assert metrics["readings"]["corrected"]["runs"] == metrics["runs"]
    assert set(metrics["readings"]["published"]["runs"]) == {"vf-fasa/pinv/low", "vf-fasa/qp/low"}
    assert metrics["readings"]["published"]["robot"] == "crocodile-published"
    report = (tmp_path / "report.md").read_text()
    for reading in ("corrected", "published"):
        assert f"| {reading} | VF-FASA | qp |" in report  # standing/push, RMSE, readings tables
        assert report.count(f"| {reading} | VF-FASA | qp |") >= 3
    assert "**Corrected reading**" in report  # the verdict
    assert len(list((tmp_path / "runs").glob("*.npz"))) == 7
    assert len(list((tmp_path / "runs" / "published").glob("*.npz"))) == 2
    # The reproduction's QP allocates with the paper's mu = 0.5 (section IV), the ground's.
    from vffasa.sim.log import Run

    meta = Run.load(tmp_path / "runs" / "vf-fasa_qp_low.npz").metadata
    assert meta["allocator"]["mu"] == pytest.approx(0.5) == meta["mu"]


def test_cli_simulate_selects_the_published_reading_by_robot_name(tmp_path):
    from vffasa.sim.log import Run

    out = tmp_path / "run.npz"
    args = ("simulate", "--robot", "crocodile-published", "--duration", "0.1", "--out", str(out))
    res = _cli(*args)
    assert res.returncode == 0, res.stderr
    assert "Warning" not in res.stderr  # the invalid inertia is reported by info, not warned
    meta = Run.load(out).metadata
    assert meta["robot"] == "crocodile-published"
    assert str(meta["urdf"]).endswith("crocodile_torso_published.urdf")


def test_reproduce_rejects_an_unknown_table2_reading(tmp_path):
    from vffasa.errors import ConfigurationError
    from vffasa.reproduce import reproduce

    with pytest.raises(ConfigurationError, match="corrected, published"):
        reproduce(tmp_path, quick=True, table2="misprinted")
    res = _cli("reproduce", "--quick", "--table2", "misprinted", "--out", str(tmp_path))
    assert res.returncode == 2
    assert len(res.stderr.strip().splitlines()) == 1, res.stderr


@pytest.mark.parametrize("enabled_before", [True, False])
def test_the_loop_runs_without_the_cyclic_collector_and_restores_it(croc, enabled_before):
    """No collector pause inside the loop (vffasa.sim.realtime); its state is restored after."""
    seen: list[bool] = []
    scenario = make_scenario("standing", croc, duration=0.1)
    (gc.enable if enabled_before else gc.disable)()
    try:
        run = simulate(
            croc,
            VFFASA(croc),
            QPAllocator(croc),
            scenario,
            observers=[lambda k, partial: seen.append(gc.isenabled())],
        )
        assert gc.isenabled() is enabled_before
    finally:
        gc.enable()
    assert run.metadata["status"] == "ok"
    assert seen and not any(seen)
