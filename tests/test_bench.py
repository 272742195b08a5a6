"""``vffasa bench``: the report's shape and the consistency of its numbers (no timing asserted)."""

from __future__ import annotations

import argparse
import json
import math

import numpy as np
import pytest

from vffasa.bench import CONTROLLER_ORDER, SCALING_SIZES, fit_exponent
from vffasa.cli.bench import main, register


def test_fit_exponent_recovers_a_power_law() -> None:
    n = np.array([2, 4, 8, 16, 32])
    assert fit_exponent(n, 3.0 * n**1.5) == pytest.approx(1.5)
    assert fit_exponent(n, np.full(5, 7.0)) == pytest.approx(0.0, abs=1e-12)


def test_register_adds_the_bench_subcommand() -> None:
    parser = argparse.ArgumentParser()
    register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["bench", "--json", "--quick"])
    assert args.json and args.quick and callable(args.func)


@pytest.fixture(scope="module")
def report():
    import contextlib
    import io

    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["--json", "--quick", "--no-progress"]) == 0
    return json.loads(out.getvalue())


def test_quick_json_has_every_field(report) -> None:
    keys = ("mean_us", "std_us", "median_us", "p99_us", "max_us", "within_4ms_pct")
    for name in CONTROLLER_ORDER:
        row = report["controllers"][name]
        for key in (*keys, "within_1ms_pct", "speedup_vs_paper"):
            assert np.isfinite(row[key]), (name, key)
        assert row["max_us"] >= row["p99_us"] >= row["median_us"] > 0
        assert 0 <= row["within_1ms_pct"] <= row["within_4ms_pct"] <= 100
        assert row["status"] == "ok"
        assert name in report["pinv"]
    assert report["floor_us"] > 0
    assert report["ratio_to_floor"] > 0
    floor = report["floor"]
    assert floor["steps"] > 0
    assert floor["floor_us"] == pytest.approx(
        floor["pinocchio_us"] + floor["proxsuite_us"], rel=0.5
    )  # medians of sums vs sums of medians
    assert report["ratio_to_closed_form_floor"] > 0
    rep = report["replay"]
    assert rep["steps"] > 0 and rep["cpu_max_us"] >= rep["cpu_p99_us"] >= rep["cpu_median_us"] > 0
    assert 0 <= rep["preempted_pct"] <= 100
    assert report["realtime_factor"] > 0
    pts = report["scaling"]["points"]
    assert [p["n_torso"] for p in pts] == list(SCALING_SIZES)
    assert math.isfinite(report["scaling"]["exponent"])
    machine = report["machine"]
    assert machine["python"] and machine["cpu"] and "pin" in machine["versions"]


# ------------------------------------------------------------------ the fast paths it measures
def _push_sequence(croc, n=60):
    """Dynamics and demands standing, then a lateral push that grows beyond friction."""
    q = croc.standing_configuration()
    feet = croc.nominal_foot_positions()
    d = croc.dynamics(q, np.zeros(croc.nv), foot_positions=feet)
    out = []
    for i in range(n):
        push = np.zeros(croc.nv)
        push[1] = 250.0 * np.sin(np.pi * i / (n - 1))  # up to 250 N: beyond μ m g = 101 N
        out.append((d, d.gravity + push))
    return out


def _lp_feasible(croc, d, u_hat) -> bool:
    from scipy.optimize import linprog

    from vffasa.allocation import QPAllocator, mapping_matrix

    C, lo, hi = QPAllocator(croc).problem_rows(d.stance, croc.nv)
    B = mapping_matrix(d)
    fin = lo > -1e19
    res = linprog(
        np.zeros(B.shape[1]),
        A_ub=np.vstack([C, -C[fin]]),
        b_ub=np.concatenate([hi, -lo[fin]]),
        A_eq=B,
        b_eq=u_hat,
        bounds=[(None, None)] * B.shape[1],
        method="highs",
    )
    return res.status == 0


def test_qp_status_matches_an_independent_feasibility_test_through_a_push(croc) -> None:
    from vffasa.allocation import AllocationStatus, QPAllocator

    qp = QPAllocator(croc)
    statuses = []
    for d, u_hat in _push_sequence(croc):
        a = qp.allocate(d, u_hat)
        feasible = _lp_feasible(croc, d, u_hat)
        assert a.status is (AllocationStatus.SOLVED if feasible else AllocationStatus.RELAXED)
        if feasible:
            np.testing.assert_allclose(a.residual, 0.0, atol=1e-5)
        statuses.append(a.status)
    assert AllocationStatus.RELAXED in statuses and statuses[-1] is AllocationStatus.SOLVED


def test_infeasible_run_is_certified(croc) -> None:
    """After the first infeasible step the certificate skips the hard solve (the relaxed answers
    themselves are checked against Clarabel in test_oracles.py)."""
    from vffasa.allocation import AllocationStatus, QPAllocator

    seq = [s for s in _push_sequence(croc) if not _lp_feasible(croc, *s)]
    qp = QPAllocator(croc)
    certified = 0
    for d, u_hat in seq:
        a = qp.allocate(d, u_hat)
        assert a.status is AllocationStatus.RELAXED
        certified += "certificate" in a.message
    assert certified >= len(seq) - 1  # every step after the first skips the hard solve


def test_certificate_never_claims_a_feasible_demand(croc) -> None:
    from vffasa.allocation import QPAllocator, mapping_matrix

    qp = QPAllocator(croc)
    d, u_hat = _push_sequence(croc)[0]  # gravity: feasible
    qp.allocate(d, u_hat)
    p = qp._problem(d.stance, croc.nv)
    Bt = np.ascontiguousarray(mapping_matrix(d).T)
    rng = np.random.default_rng(0)
    for _ in range(200):
        assert not p.certifies_infeasible(Bt, u_hat, rng.normal(size=croc.nv))


def test_dynamics_fast_path_matches_pinocchio(croc) -> None:
    import pinocchio as pin

    rng = np.random.default_rng(1)
    q = croc.standing_configuration()
    q[3:7] = rng.normal(size=4)
    q[3:7] /= np.linalg.norm(q[3:7]) * (1 + 5e-4)  # drift: normalized, not rejected
    v = rng.normal(size=croc.nv)
    d = croc.dynamics(q, v)
    qn = q.copy()
    qn[3:7] /= np.linalg.norm(q[3:7])
    np.testing.assert_allclose(d.q, qn, atol=1e-15)
    data = croc.model.createData()
    np.testing.assert_allclose(d.M, pin.crba(croc.model, data, qn), atol=1e-12)
    np.testing.assert_allclose(d.nle, pin.rnea(croc.model, data, qn, v, 0 * v), atol=1e-10)
    np.testing.assert_allclose(
        d.gravity, pin.computeGeneralizedGravity(croc.model, data, qn), atol=1e-10
    )
    np.testing.assert_allclose(d.damping_force, -croc.damping * v)
    # Two results never share buffers: the next call does not change the first.
    before = d.M.copy(), d.foot_jacobians.copy()
    croc.dynamics(croc.standing_configuration(), np.zeros(croc.nv))
    np.testing.assert_array_equal(d.M, before[0])
    np.testing.assert_array_equal(d.foot_jacobians, before[1])


def test_bench_plant_mujoco_quick_runs_and_its_parts_add_up() -> None:
    """``bench --plant mujoco --quick``: both plants ran the whole 0.5 s, the leg layer is a part
    of the control step (its median below the step's, its share in (0, 100) %), and the real-time
    factors are simulated time over the measured wall and CPU times."""
    import contextlib
    import io

    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["--plant", "mujoco", "--json", "--quick", "--no-progress"]) == 0
    res = json.loads(out.getvalue())
    assert res["plant"] == "mujoco" and res["robot"] == "crocodile-full"
    for plant in ("mujoco", "rigid"):
        p = res["plants"][plant]
        assert p["status"] == "ok"
        assert p["sim_time_s"] == pytest.approx(0.5, abs=0.003)
        assert p["realtime_factor"] == pytest.approx(p["sim_time_s"] / p["wall_s"])
        assert p["cpu_s"] > 0
        assert p["wall_s"] == min(p["repeats"]["wall_s"])  # the fastest of the repeats
    mj = res["plants"]["mujoco"]
    assert 0 < mj["leg_median_us"] < mj["step_median_us"]
    assert 0 < res["leg_share_pct"] < 100
    assert res["mj_step_median_us"] > 0
    assert set(res["controllers"]) == {"vf-fasa/qp"}


# ------------------------------------------------------------------ --observer
@pytest.fixture(scope="module")
def observed():
    import contextlib
    import io

    out = io.StringIO()
    argv = ["--json", "--quick", "--no-progress", "--observer", "momentum"]
    with contextlib.redirect_stdout(out):
        assert main([*argv, "--observer-bandwidth", "40"]) == 0
    return json.loads(out.getvalue())


def test_observer_cost_is_reported_against_the_floor_of_the_same_run(observed) -> None:
    """--observer: the observer's update median over the floor's median of the same run, and the
    observed controllers' runs really had the observer (their metadata says so)."""
    o = observed["observer"]
    assert o["name"] == "momentum" and o["bandwidth"] == 40.0
    assert o["steps"] > 100
    assert o["update_p99_us"] >= o["update_median_us"] > 0
    assert o["ratio_to_floor"] == pytest.approx(o["update_median_us"] / observed["floor_us"])
    assert o["diagonal_ratio_to_floor"] == pytest.approx(
        o["diagonal_update_median_us"] / observed["floor_us"]
    )
    for name in CONTROLLER_ORDER:
        expect = "momentum" if name in ("vf-fasa", "dc-pd") else "none"
        assert observed["controllers"][name]["observer"] == expect, name
        assert observed["pinv"][name]["observer"] == expect, name
        assert observed["controllers"][name]["status"] == "ok"
    assert observed["settings"]["observer"] == "momentum"


def test_without_observer_no_observer_fields(report) -> None:
    assert "observer" not in report
    assert all(report["controllers"][n]["observer"] == "none" for n in CONTROLLER_ORDER)


@pytest.mark.parametrize(
    "argv",
    [
        ["--observer-bandwidth", "30"],
        ["--observer", "momentum", "--observer-bandwidth", "-5"],
        ["--observer", "momentum", "--plant", "mujoco"],
        ["--observer", "luenberger"],
    ],
)
def test_bad_observer_options_exit_2(argv, capsys) -> None:
    """One line on stderr and status 2, before any run."""
    try:
        status = main(["--quick", "--no-progress", *argv])
    except SystemExit as exc:  # argparse's own choices check
        status = exc.code
    assert status == 2
    assert capsys.readouterr().err.count("\n") == 1
