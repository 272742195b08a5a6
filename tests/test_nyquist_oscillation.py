"""The Nyquist-oscillation measure: synthetic oracles, and the diagonal law's alternating mode.

The measure (:mod:`vffasa.nyquist_oscillation`) is checked on signals whose spectrum is known;
the physics it detects — the paper's diagonal model puts an eigenvalue of the 500-Hz loop near −1
in the yaw–torso direction — is checked by predicting that eigenvalue in closed form from M, its
diagonal D and the FASA gains, against the finite-difference linearisation of the implemented tick
(controller, pseudoinverse, ABA plant step).
"""

from __future__ import annotations

import numpy as np
import pytest
from test_observers import _tick_jacobian

import vffasa
from vffasa.controllers import VFFASA
from vffasa.metrics import run_metrics
from vffasa.nyquist_oscillation import (
    OSCILLATION_SHARE,
    alternating_amplitude,
    nyquist_oscillation,
    nyquist_share,
)
from vffasa.sim import make_scenario, simulate

DT = 0.002


def test_white_noise_puts_a_fifth_of_its_power_in_the_band():
    rng = np.random.default_rng(0)
    share = nyquist_share(rng.standard_normal((20000, 4)))
    assert np.allclose(share, 0.2, atol=0.02)


def test_alternation_is_all_in_the_band_and_its_amplitude_is_exact():
    k = np.arange(2000)
    u = 3.0 * (-1.0) ** k + 7.0
    assert nyquist_share(u)[0] > 0.999
    assert alternating_amplitude(u)[0] == pytest.approx(3.0, rel=1e-12)


def test_smooth_and_constant_signals_are_not_flagged():
    t = np.arange(2000) * DT
    assert nyquist_share(np.sin(2 * np.pi * 0.5 * t))[0] < 1e-4
    assert nyquist_share(np.full(2000, 4.0))[0] == 0.0
    # A sine with a small alternation on top: the share is the alternation's power share.
    u = np.sin(2 * np.pi * 0.5 * t) + 0.1 * (-1.0) ** np.arange(2000)
    expected = 0.1**2 / (0.1**2 + 0.5)
    assert nyquist_share(u)[0] == pytest.approx(expected, rel=0.02)


def test_entry_names_the_channel_and_needs_enough_ticks():
    rng = np.random.default_rng(1)
    u = 0.1 * rng.standard_normal((1000, 3))
    u[:, 1] += 5.0 * (-1.0) ** np.arange(1000)
    out = nyquist_oscillation(u, ("a", "b", "c"))
    assert out["channel"] == "b" and out["detected"]
    assert out["amplitude"] == pytest.approx(5.0, rel=0.01)
    short = nyquist_oscillation(u[:120], ("a", "b", "c"))
    assert not short["detected"] and short["channel"] is None


def _predicted_alternating_eigenvalue(robot: vffasa.Robot) -> complex:
    """Semi-implicit Euler of the diagonal law on the full inertia, linear, at the standing pose:
    v⁺ = v − Δt M_w⁻¹ D (A0 e + A1 v), e⁺ = e + Δt v⁺ — its most negative eigenvalue."""
    n = robot.nv
    ctrl = VFFASA(robot, diagonal_inertia=True)
    dyn = robot.dynamics(robot.standing_configuration(), np.zeros(n))
    T = np.zeros((n, n))
    T[0:3, 3:6], T[3:6, 0:3], T[6:, 6:] = dyn.rotation, dyn.rotation, np.eye(n - 6)
    Mw = T @ dyn.M @ T.T
    K = np.linalg.solve(Mw, np.diag(np.diag(Mw)))
    Av = np.hstack([-DT * K @ np.diag(ctrl.A0), np.eye(n) - DT * K @ np.diag(ctrl.A1)])
    Ae = np.hstack([np.eye(n), np.zeros((n, n))]) + DT * Av
    z = np.linalg.eigvals(np.vstack([Ae, Av]))
    return complex(z[np.argmin(z.real)])


@pytest.mark.parametrize(
    ("name", "stable"),
    [("crocodile", True), ("crocodile-full", True), ("crocodile-published", False)],
)
def test_diagonal_laws_alternating_eigenvalue_in_closed_form(name, stable):
    """The eigenvalue closest to −1 of the implemented 500-Hz tick with the diagonal law equals
    the closed-form prediction (−0.27, −0.64, −1.44), and the full law has none on the negative
    real axis. The diagonal over-counts the yaw–torso inertia κ-fold (κ = max eig M_w⁻¹ D: 10,
    12.8, 18.6); the mode alternates once Δt a1 κ nears 2."""
    robot = vffasa.robots.load(name)
    ev = np.linalg.eigvals(_tick_jacobian(robot, VFFASA(robot, diagonal_inertia=True)))
    z = ev[np.argmin(ev.real)]
    predicted = _predicted_alternating_eigenvalue(robot)
    assert abs(z - predicted) < 0.01, (z, predicted)
    assert (abs(z) < 1.0) == stable
    full = np.linalg.eigvals(_tick_jacobian(robot, VFFASA(robot)))
    assert full.real.min() > 0.0


def test_run_metrics_flag_the_noise_excited_mode_only_with_the_diagonal_law():
    """On the rigid ``crocodile-full`` plant at low noise the diagonal law's alternating mode
    (z = −0.64) carries most of the yaw channel's command; the full law's command is broadband."""
    robot = vffasa.robots.load("crocodile-full")
    sc = make_scenario("standing", robot, 1.0)
    alloc = vffasa.allocation.QPAllocator(robot)
    diag = run_metrics(
        simulate(robot, VFFASA(robot, diagonal_inertia=True), alloc, sc, noise="low")
    )
    full = run_metrics(simulate(robot, VFFASA(robot), alloc, sc, noise="low"))
    assert diag["nyquist_oscillation"]["detected"]
    assert diag["nyquist_oscillation"]["channel"] in ("yaw", "q_f1", "q_h1")
    assert full["nyquist_oscillation"]["nyquist_share"] < OSCILLATION_SHARE


def test_diagonal_law_is_in_a_limit_cycle_on_mujoco_at_500_hz_only():
    """On MuJoCo (``crocodile-full``, articulated legs) the diagonal law's alternating mode leaves
    the unit circle at 500 Hz: without any noise the torso command flips sign every tick by tens
    of N m, bounded by the QP's limits (which relax most steps). At 1 kHz (Δt a1 κ halves), and
    with the full model at 500 Hz, there is no oscillation."""
    from vffasa.experiment import DEFAULT_CONE_MARGIN, allocator_mu
    from vffasa.sim.mujoco_loop import simulate_mujoco
    from vffasa.sim.mujoco_model import MuJoCoSettings

    robot = vffasa.robots.load("crocodile-full")
    sc = make_scenario("standing", robot, 1.0)

    def oscillation(diagonal: bool, dt: float) -> dict:
        alloc = vffasa.allocation.QPAllocator(robot, mu=allocator_mu(0.5, DEFAULT_CONE_MARGIN))
        run = simulate_mujoco(
            robot,
            VFFASA(robot, diagonal_inertia=diagonal),
            alloc,
            sc,
            noise="none",
            mu=0.5,
            settings=MuJoCoSettings(timestep=dt),
        )
        assert run.status == "ok"
        return run_metrics(run)["nyquist_oscillation"]

    cycle = oscillation(True, 0.002)
    assert cycle["detected"] and cycle["nyquist_share"] > 0.9 and cycle["amplitude"] > 5.0
    assert not oscillation(True, 0.001)["detected"]
    assert not oscillation(False, 0.002)["detected"]
