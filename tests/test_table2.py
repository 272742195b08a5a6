"""The Table II readings study (vffasa.table2) against hand counts, statics and CCRBA."""

import warnings

import numpy as np
import pinocchio as pin
import pytest

import vffasa
from vffasa.allocation import make_allocator
from vffasa.controllers import make_controller
from vffasa.errors import PhysicalInertiaWarning
from vffasa.sim import make_scenario, simulate
from vffasa.sim.log import Run
from vffasa.sim.simulate import STATUS_CODES
from vffasa.table2 import (
    model_coupling,
    phase_relaxed_share,
    push_foot_forces,
    virtual_force_summary,
)

G = 9.81  # [m/s^2], the plant's gravity (Pinocchio's default)


@pytest.fixture(scope="module")
def corrected() -> vffasa.Robot:
    return vffasa.robots.load("crocodile")


@pytest.fixture(scope="module")
def published() -> vffasa.Robot:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PhysicalInertiaWarning)
        return vffasa.robots.load("crocodile-published")


def _synthetic_run(status_names: list[str], t: np.ndarray) -> Run:
    codes = list(STATUS_CODES)
    n = t.size
    return Run(
        {
            "t": t,
            "status": np.array([codes.index(s) if s else -1 for s in status_names], dtype=np.int8),
            "u_hat_paper": np.zeros((n, 8)),
        },
        {
            "status_codes": codes,
            "scenario": {"phases": {"standing": [0.0, 1.0], "push": [1.0, 2.0]}},
        },
    )


def test_relaxed_share_is_the_hand_count_per_phase():
    # 10 samples in each phase, every other one a control tick (-1: between ticks).
    t = np.arange(20) * 0.1
    names = []
    for k in range(20):
        if k % 2:
            names.append("")
        elif k < 10:
            names.append("relaxed" if k in (0, 2) else "solved")  # 2 of 5 ticks
        else:
            names.append("fallback" if k == 18 else "solved")  # 1 of 5 ticks
    share = phase_relaxed_share(_synthetic_run(names, t))
    assert share == {"standing": 40.0, "push": 20.0, "all": 30.0}


def test_model_coupling_at_link_b_com_is_the_parallel_axis_of_the_centroidal_inertia(corrected):
    # Oracle: Pinocchio's centroidal composite inertia (CCRBA) moved to link b's CoM by the
    # parallel-axis theorem, against the congruence S^-T M S^-1 that model_coupling applies.
    model = corrected.model
    data = model.createData()
    q = corrected.standing_configuration()
    pin.ccrba(model, data, q, np.zeros(model.nv))
    com = data.com[0]
    mass = data.Ig.mass
    R = data.oMi[1].rotation
    c = data.oMi[1].translation + R @ model.inertias[1].lever  # link b's CoM, world
    d = com - c
    expected = data.Ig.inertia + mass * (d @ d * np.eye(3) - np.outer(d, d))
    at_com = model_coupling(corrected, "link-b-com")
    np.testing.assert_allclose(at_com.diagonal[:3], np.diag(expected), rtol=1e-9, atol=1e-12)
    # Translational and torso entries do not depend on the reference point.
    at_origin = model_coupling(corrected, "base-origin")
    np.testing.assert_allclose(at_com.diagonal[3:], at_origin.diagonal[3:], atol=1e-12)
    with pytest.raises(ValueError, match="reference point"):
        model_coupling(corrected, "nose")


def test_readings_differ_by_the_izz_change_in_yaw_and_q_f1(corrected, published):
    # At the standing pose b_f1's z axis is the world z axis, so the printed value adds exactly
    # 1.28845 - 0.128845 kg m^2 to M[yaw, yaw] and to M[q_f1, q_f1] and nothing elsewhere.
    delta = 1.28845 - 0.128845
    dc = model_coupling(corrected).diagonal
    dp = model_coupling(published).diagonal
    expected = np.zeros(8)
    expected[[2, 6]] = delta
    np.testing.assert_allclose(dp - dc, expected, atol=1e-9)


@pytest.fixture(scope="module")
def push_run(corrected) -> Run:
    controller = make_controller("vf-fasa", corrected)
    allocator = make_allocator("qp", corrected)
    scenario = make_scenario("push", corrected)
    return simulate(corrected, controller, allocator, scenario, noise="none", seed=0)


def test_front_feet_before_the_push_carry_the_statics_share_of_the_weight(corrected, push_run):
    # Statics: with all four feet on the ground and no horizontal load, the front pair carries
    # m g (x_G - x_hind) / (x_front - x_hind) (moment balance about the hind feet's line).
    forces = push_foot_forces(push_run)
    q = corrected.standing_configuration()
    x_com = corrected.center_of_mass(q)[0]
    feet = corrected.nominal_foot_positions()
    names = [f.name for f in corrected.feet]
    x_front = feet[names.index("lf")][0]
    x_hind = feet[names.index("lh")][0]
    front = corrected.mass * G * (x_com - x_hind) / (x_front - x_hind)
    assert forces["lf_fz_before_n"] + forces["rf_fz_before_n"] == pytest.approx(front, abs=2.0)
    # A push in +y loads the left feet and unloads the right ones.
    assert forces["lf_fz_max_n"] > forces["lf_fz_before_n"] + 10.0
    assert forces["rf_fz_min_n"] < forces["rf_fz_before_n"] - 10.0


def test_virtual_force_in_the_push_opposes_it_and_carries_the_weight(corrected, push_run):
    vf = virtual_force_summary(push_run)
    # Before the push, f̂_z holds the weight; during it, |f̂_y| is of the push's size or more.
    assert vf["standing"]["fz_mean_n"] == pytest.approx(corrected.mass * G, rel=0.1)
    assert vf["push"]["fy_peak_n"] > 50.0
