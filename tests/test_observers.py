"""The momentum observer of the virtual-force model's disturbance (vffasa.observers).

Oracles: Pinocchio's CRBA by finite differences (Ṁ = C + Cᵀ), the plant's own push mapping, a
known injected force, the plant's true acceleration (ABA) with the full CRBA inertia for the
model error, the analytic noise variance of a first-order discrete filter, and the analytic
discrete eigenvalues of the linear closed loop against a finite-difference linearisation of the
implemented tick.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pinocchio as pin
import pytest

import vffasa
from vffasa.allocation import QPAllocator, WeightedPseudoInverse
from vffasa.control_step import delivered_force
from vffasa.controllers import DCPD, MFPD, VFFASA, Reference, make_controller
from vffasa.errors import ControllerError, ObserverError, PhysicalInertiaWarning, UnknownNameError
from vffasa.observers import DEFAULT_BANDWIDTH, ForceLimits, MomentumObserver
from vffasa.sim import ExternalForce, Plant, simulate
from vffasa.sim.disturbance import DisturbanceTruth
from vffasa.sim.noise import PAPER_NOISE_STD
from vffasa.sim.scenarios import HeightStep, Push, Scenario, SineTracking
from vffasa.state import paper_configuration

DT = 0.002


def _load(name: str) -> vffasa.Robot:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PhysicalInertiaWarning)
        return vffasa.robots.load(name)


def _hold(robot: vffasa.Robot, duration: float, *components) -> Scenario:
    return Scenario(
        "hold",
        duration,
        (HeightStep(0.0), *components),
        start_height=robot.standing_height,
        phases={},
    )


# ---------------------------------------------------------------- the model the observer integrates
def test_pinocchio_coriolis_satisfies_mdot_identity(croc):
    """Ṁ = C + Cᵀ for the local free flyer (what the momentum balance ṗ = τ + Cᵀv − G + d uses)."""
    model, data = croc.model, croc.model.createData()
    rng = np.random.default_rng(3)
    for _ in range(3):
        q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
        v = rng.normal(size=model.nv)
        C = np.array(pin.computeCoriolisMatrix(model, data, q, v))
        h = 1e-6

        def M(qq):
            m = np.array(pin.crba(model, data, qq))
            return np.triu(m) + np.triu(m, 1).T

        Md = (M(pin.integrate(model, q, v * h)) - M(pin.integrate(model, q, -v * h))) / (2 * h)
        assert np.allclose(Md, C + C.T, atol=1e-7 * max(1.0, np.abs(Md).max()))


def test_push_truth_matches_the_plants_generalized_force(croc):
    """DisturbanceTruth.push = T × the generalized force the plant applies for the same push."""
    rng = np.random.default_rng(0)
    q = croc.standing_configuration()
    q[3:7] = pin.Quaternion(pin.exp3(rng.normal(scale=0.3, size=3))).coeffs()
    q[7:] = [0.2, -0.3]
    plant = Plant(croc, damping=False)
    plant.reset(q, np.zeros(croc.nv), croc.nominal_foot_positions())
    joint, com = croc.link_com("b_f1")
    push = ExternalForce(joint, com, np.array([3.0, -40.0, 7.0]))
    with_push, _ = plant._generalized_force(q, plant.v, np.zeros((4, 3)), np.zeros(2), [push])
    R = pin.Quaternion(q[3:7]).toRotationMatrix()
    T = np.zeros((8, 8))
    T[0:3, 3:6], T[3:6, 0:3], T[6:, 6:] = R, R, np.eye(2)
    truth = DisturbanceTruth(croc, croc, False).push(q, [push])
    assert np.allclose(truth, T @ with_push, atol=1e-9)
    assert np.allclose(truth[3:6], push.force)  # the world force part is the force itself


# ---------------------------------------------------------------- a constant unknown force
def test_constant_force_estimated_within_one_percent_and_rejected(croc):
    """A constant 40-N lateral force on the base from t = 0.2 s: d̂ reaches it within 1 % after
    five time constants, with time constant 1/K within 10 %, and p_y returns to its reference
    (without the observer the FASA law keeps the linear loop's offset A0⁻¹ M_w⁻¹ T d)."""
    onset, force = 0.2, 40.0
    scenario = _hold(croc, 0.6, Push(onset, 10.0, (0.0, force, 0.0)))
    runs = {}
    for obs in (None, MomentumObserver(croc)):
        ctrl = VFFASA(croc, observer=obs)
        runs[obs is not None] = simulate(croc, ctrl, QPAllocator(croc), scenario)
    run = runs[True]
    assert run.status == "ok"
    t, d_hat, d_true = run["t"], run["d_hat"], run["d_push"]
    tau = 1.0 / DEFAULT_BANDWIDTH
    late = t >= onset + 5 * tau + DT
    assert np.all(np.abs(d_hat[late, 4] - d_true[late, 4]) <= 0.01 * force)
    # Time constant: slope of log(1 - d̂/F) over 0.2 .. 0.8 of the rise.
    frac = d_hat[:, 4] / force
    sel = (t > onset) & (frac > 0.2) & (frac < 0.8)
    slope = np.polyfit(t[sel], np.log(1.0 - frac[sel]), 1)[0]
    assert abs(-1.0 / slope - tau) <= 0.1 * tau
    # Rejection: no steady-state error with the observer; without it, the linear FASA loop
    # M_w (ë + A1 ė + A0 e) = T d settles at e = A0⁻¹ M_w⁻¹ T d (M_w = T M Tᵀ, CRBA).
    ipy = 4
    plain = runs[False]
    err_obs = run["x"][-1] - run["x_ref"][-1]
    err_plain = plain["x"][-1] - plain["x_ref"][-1]
    dyn = croc.dynamics(plain["q"][-1], np.zeros(croc.nv))
    R = dyn.rotation
    P = np.zeros((8, 8))
    P[0:3, 3:6], P[3:6, 0:3], P[6:, 6:] = R, R, np.eye(2)
    predicted = np.linalg.solve(P @ dyn.M @ P.T, d_true[-1]) / VFFASA(croc).A0
    assert err_plain[ipy] == pytest.approx(predicted[ipy], rel=0.05)
    assert np.allclose(err_plain[:6], predicted[:6], atol=0.05 * abs(predicted[ipy]))
    assert abs(err_obs[ipy]) < 0.02 * abs(predicted[ipy])


# ---------------------------------------------------------------- the diagonal model's error
def test_estimate_follows_the_diagonal_models_inertia_error(croc):
    """The paper's diagonal controller model on the full-inertia plant, stand-up and tracking sine,
    no noise, 500 Hz. The truth (D − M_w) ẍ + (applied − delivered)
    uses the plant's acceleration and the full CRBA inertia, which the observer does not see.
    Bound: the estimate is the designed filter of the truth,
    r_k = r_{k-1} + (1 − a) M_w D⁻¹ (d_k − r_{k-1}); the filter fed with the true d (built here
    from the plant's state, not from the observer) matches d̂ within 2 % of each coordinate's peak
    plus 0.1 % of the largest peak (the trapezoid rule of the momentum integral across the
    stand-up's kilonewton transient, when the pseudoinverse's pulling feet are clipped)."""
    dt = DT
    scenario = Scenario(
        "stand-track",
        2.0,
        (HeightStep(0.0), SineTracking(start=1.0, end=2.0)),
        start_height=0.0,
    )
    ctrl = VFFASA(croc, diagonal_inertia=True, observer=MomentumObserver(croc))
    run = simulate(croc, ctrl, WeightedPseudoInverse(croc), scenario, dt=dt, control_rate=1 / dt)
    assert run.status == "ok"
    # The whole d: the dropped inertia plus what the plant applied beyond the delivered B̂u (the
    # pseudoinverse's pulling feet clipped during the stand-up step).
    d, d_hat, q = run["d_model"] + run["d_actuation"], run["d_hat"], run["q"]
    a = math.exp(-DEFAULT_BANDWIDTH * dt)
    model, data = croc.model, croc.model.createData()
    r = np.zeros(croc.nv)
    ref = np.zeros_like(d)
    for k in range(1, d.shape[0]):
        M = np.array(pin.crba(model, data, q[k]))
        M = np.triu(M) + np.triu(M, 1).T
        R = pin.Quaternion(q[k][3:7]).toRotationMatrix()
        T = np.zeros((8, 8))
        T[0:3, 3:6], T[3:6, 0:3], T[6:, 6:] = R, R, np.eye(2)
        Mw = T @ M @ T.T
        r = r + (1 - a) * (Mw / np.diag(Mw)) @ (d[k - 1] - r)
        ref[k] = r
    peak = np.abs(d).max(axis=0)
    windows = ((0.05, 1.0), (1.05, 2.0))  # stand-up, tracking (after the first 50 ms)
    t = run["t"]
    for lo, hi in windows:
        sel = (t >= lo) & (t < hi)
        assert np.all(np.abs(d_hat[sel] - ref[sel]) <= 0.02 * peak + 1e-3 * peak.max())


# ---------------------------------------------------------------- no wind-up
def test_relaxed_stretch_does_not_wind_up(croc):
    """A 200-N push for 0.1 s is beyond friction (μ = 0.5 × 202 N): the QP relaxes. Fed with the
    delivered B̂u, d̂ stays inside the allocator's bound and is back within 2 % of the push
    five time constants after it ends. An observer fed with the demanded û (the mistake the
    design avoids) winds up to its bound instead."""
    start, end, force = 0.3, 0.4, 200.0
    scenario = _hold(croc, 0.6, Push(start, end, (0.0, force, 0.0)))
    obs = MomentumObserver(croc, limits=ForceLimits.of(QPAllocator(croc)))
    ctrl = VFFASA(croc, observer=obs)
    run = simulate(croc, ctrl, QPAllocator(croc), scenario)
    assert run.status == "ok"
    relaxed = np.asarray(run.metadata["status_codes"]).tolist().index("relaxed")
    assert np.any(run["status"] == relaxed)
    t, d_hat, d_true = run["t"], run["d_hat"], run["d_push"]
    limits = ForceLimits.of(QPAllocator(croc))
    dyn = croc.dynamics(croc.standing_configuration(), np.zeros(croc.nv))
    T = np.zeros((8, 8))
    T[0:3, 3:6], T[3:6, 0:3], T[6:, 6:] = np.eye(3), np.eye(3), np.eye(2)
    bound = limits.bound(T, dyn.foot_jacobians, croc.n_torso)
    assert np.all(np.abs(d_hat) <= 1.05 * bound)  # the robot barely tilts: 5 % margin
    after = t >= end + 5.0 / DEFAULT_BANDWIDTH
    assert np.all(np.abs(d_hat[after, 4] - d_true[after, 4]) <= 0.02 * force)

    class Demanded(MomentumObserver):  # the wrong wiring: integrates the shortfall û − B̂u
        def update(self, dynamics, delivered, dt):
            return super().update(dynamics, self.demanded, dt)

    wrong = Demanded(croc, limits=limits)
    wrong.demanded = None
    ctrl2 = VFFASA(croc, observer=wrong)
    orig = ctrl2.virtual_force

    def virtual_force(dyn, ref):
        vf = orig(dyn, ref)
        wrong.demanded = vf.u_hat
        return vf

    ctrl2.virtual_force = virtual_force
    run2 = simulate(croc, ctrl2, QPAllocator(croc), scenario)
    during = (t >= start) & (t < end)
    n = min(during.size, run2["d_hat"].shape[0])
    assert np.max(np.abs(run2["d_hat"][:n][during[:n], 4])) > 1.5 * force  # wound up


# ---------------------------------------------------------------- noise
def test_noise_std_within_the_bandwidths_bound(croc):
    """High noise, standing: the std of each coordinate of d̂ is within the first-order filter's
    analytic value sqrt((1 − a)/(1 + a)) σ_w for white generalized noise σ_w per tick, with σ_w from
    the noise model's σ (contact force 2 N, torque 1 N m, foot position 5 mm under the weight
    mg/4 per foot) mapped through B̂, plus the momentum term (1 − a)/Δt · σ_π sqrt(2/(1 + a)) from
    the 1° attitude noise rotating the largest momentum; ×1.5 for the neglected terms (torso-angle
    noise, the noise-driven motion)."""
    scenario = _hold(croc, 1.5)
    obs = MomentumObserver(croc)
    run = simulate(croc, VFFASA(croc, observer=obs), QPAllocator(croc), scenario, noise="high")
    assert run.status == "ok"
    t = run["t"]
    sel = t > 0.3
    std = run["d_hat"][sel].std(axis=0)
    a = math.exp(-DEFAULT_BANDWIDTH * DT)
    dyn = croc.dynamics(croc.standing_configuration(), np.zeros(croc.nv))
    jac = dyn.foot_jacobians  # world-aligned, base level: T = permutation
    P = np.zeros((8, 8))
    P[0:3, 3:6], P[3:6, 0:3], P[6:, 6:] = np.eye(3), np.eye(3), np.eye(2)
    B = np.hstack([*(P @ j.T for j in jac), P[:, 6:]])
    s = PAPER_NOISE_STD
    sig_u = np.array([s["contact_force"]] * 12 + [s["joint_torque"]] * 2)
    var_w = (B**2) @ sig_u**2
    fz = croc.mass * 9.81 / 4
    var_w[0:2] += 4 * (s["foot_position"] * fz) ** 2  # δp × f, f ≈ (0, 0, mg/4)
    # δπ = δθ × π for each world 3-vector block of π = M_w ẋ: σ ≤ σ_θ |π_block| (torso: none).
    pi = (P @ dyn.M @ run["v"][sel].T).T
    sig_pi = np.zeros(8)
    for blk in (slice(0, 3), slice(3, 6)):
        sig_pi[blk] = s["base_attitude"] * np.linalg.norm(pi[:, blk], axis=1).max()
    bound = math.sqrt((1 - a) / (1 + a)) * np.sqrt(var_w)
    bound += (1 - a) / DT * sig_pi * math.sqrt(2 / (1 + a))
    assert np.all(std <= 1.5 * bound), (std, bound)
    assert np.all(std >= 0.2 * bound), (std, bound)  # not a vacuous bound


# ---------------------------------------------------------------- closed-loop stability
def _tick_jacobian(robot, controller, dt=DT, h=1e-6):
    """Jacobian of one control tick (controller + observer, exact pseudoinverse, ABA plant step)
    at the standing equilibrium, on the state (q ⊖ q0, v, r)."""
    obs = controller.observer
    n = robot.nv
    q0 = robot.standing_configuration()
    anchors = robot.nominal_foot_positions()
    ref = Reference.hold(paper_configuration(q0))
    plant = Plant(robot, dt=dt)
    alloc = WeightedPseudoInverse(robot)
    model = robot.model
    size = 3 * n if obs is not None else 2 * n

    def tick(x):
        q = pin.integrate(model, q0, x[:n])
        v = x[n : 2 * n].copy()
        dyn = robot.dynamics(q, v, foot_positions=anchors)
        if obs is not None:
            obs.reset(dyn, estimate=x[2 * n :])
        vf = controller.virtual_force(dyn, ref)
        a = alloc.allocate(dyn, vf.u_hat)
        plant.reset(q, v, anchors)
        plant.step(a.force_map(robot.foot_names), a.torques)
        out = np.zeros(size)
        out[:n] = pin.difference(model, q0, plant.q)
        out[n : 2 * n] = plant.v
        if obs is not None:
            dyn1 = robot.dynamics(plant.q, plant.v, foot_positions=anchors)
            out[2 * n :] = obs.update(dyn1, a.generalized_force, dt).paper
        return out

    J = np.zeros((size, size))
    for i in range(size):
        e = np.zeros(size)
        e[i] = h
        J[:, i] = (tick(e) - tick(-e)) / (2 * h)
    return J


def test_closed_loop_eigenvalues_are_fasa_poles_and_observer_poles(croc):
    """Full model: the linearised tick's eigenvalues are the FASA poles under semi-implicit Euler
    (per coordinate, from A0, A1) and exp(−K Δt) — the separation principle."""
    ctrl = VFFASA(croc, observer=MomentumObserver(croc))
    ev = np.linalg.eigvals(_tick_jacobian(croc, ctrl))
    expected = [math.exp(-DEFAULT_BANDWIDTH * DT)] * croc.nv
    for a0, a1 in zip(ctrl.A0, ctrl.A1, strict=True):
        # v+ = v + Δt(−a0 e − a1 v), e+ = e + Δt v+
        A = np.array([[1 - DT**2 * a0, DT * (1 - DT * a1)], [-DT * a0, 1 - DT * a1]])
        expected += list(np.linalg.eigvals(A))
    expected = np.array(expected, dtype=complex)
    # Every predicted eigenvalue is there (greedy match). 5e-3 (0.5 % of |z|): where a FASA pole
    # (50 1/s) coincides with K, the pair splits as the square root of the O(Δt²) coupling.
    for z in expected:
        i = int(np.argmin(np.abs(ev - z)))
        assert abs(ev[i] - z) < 5e-3, (z, ev[i])
        ev = np.delete(ev, i)


@pytest.mark.parametrize("name", list(vffasa.robots.BUILTIN_ROBOTS))
def test_closed_loop_stable_on_every_robot(name):
    """At the default bandwidth the closed loop with the full model is stable on every built-in
    robot; with the paper's diagonal model the observer keeps it stable wherever the diagonal law
    alone is (with Table II's front-link I_zz as printed, ``crocodile-published``, the diagonal
    law alone is unstable at 500 Hz — the diagonal over-counts the yaw–torso inertia 18.6× — and
    the observer cannot fix that)."""
    robot = _load(name)
    full = VFFASA(robot, observer=MomentumObserver(robot))
    assert max(abs(np.linalg.eigvals(_tick_jacobian(robot, full)))) < 1.0
    plain = max(abs(np.linalg.eigvals(_tick_jacobian(robot, VFFASA(robot, diagonal_inertia=True)))))
    diag = VFFASA(robot, diagonal_inertia=True, observer=MomentumObserver(robot))
    with_obs = max(abs(np.linalg.eigvals(_tick_jacobian(robot, diag))))
    if plain < 1.0:
        assert with_obs < 1.0
    else:
        assert name == "crocodile-published"


# ---------------------------------------------------------------- wiring and bad input
def test_dcpd_uses_the_same_observer(croc):
    obs = MomentumObserver(croc)
    ctrl = DCPD(croc, observer=obs)
    q = croc.standing_configuration()
    dyn = croc.dynamics(q, np.zeros(croc.nv))
    ref = Reference.hold(paper_configuration(q))
    u0 = ctrl.virtual_force(dyn, ref).u_hat
    obs.reset(dyn, estimate=np.array([0, 0, 0, 0, 5.0, 0, 0, 0]))
    u1 = ctrl.virtual_force(dyn, ref).u_hat
    assert np.allclose(ctrl._T @ (u0 - u1), [0, 0, 0, 0, 5.0, 0, 0, 0])
    assert ctrl.parameters()["observer"]["name"] == "momentum"


def test_bad_input(croc):
    with pytest.raises(ObserverError):
        MomentumObserver(croc, bandwidth=-1.0)
    with pytest.raises(ObserverError):
        MomentumObserver(croc, bandwidth=[50.0] * 3)
    with pytest.raises(ObserverError):
        ForceLimits(mu=0.5, f_max=-1.0)
    with pytest.raises(UnknownNameError):
        make_controller("vf-fasa", croc, observer="kalman")
    with pytest.raises(ControllerError):
        make_controller("mf-pd", croc, observer="momentum")
    assert isinstance(make_controller("mf-pd", croc), MFPD)
    obs = MomentumObserver(croc)
    dyn = croc.dynamics(croc.standing_configuration(), np.zeros(croc.nv))
    obs.update(dyn, None, DT)
    with pytest.raises(ObserverError):
        obs.update(dyn, np.full(croc.nv, np.nan), DT)
    with pytest.raises(ObserverError):
        obs.update(dyn, np.zeros(croc.nv), 0.0)


def test_delivered_force_projects_what_no_contact_transmits(croc):
    """A pseudoinverse allocation with a pulling foot: the observer's input keeps only what a
    point contact transmits (the plant's own projection, Plant.realizable, is the oracle)."""
    q = croc.standing_configuration()
    dyn = croc.dynamics(q, np.zeros(croc.nv), foot_positions=croc.nominal_foot_positions())
    u_hat = np.array([0.0, 0.0, 202.0, 30.0, -25.0, 0.0, 0.0, 0.0])  # a large roll/pitch moment
    alloc = WeightedPseudoInverse(croc).allocate(dyn, u_hat)
    assert alloc.forces[:, 2].min() < 0.0  # the pseudoinverse pulls on a foot
    plant = Plant(croc, mu=0.5)
    plant.reset(q, np.zeros(croc.nv), croc.nominal_foot_positions())
    applied, _ = plant.realizable(alloc.force_map(croc.foot_names))
    expected = np.einsum("kin,ki->n", dyn.foot_jacobians, applied)
    expected[6:] += alloc.torques
    got = delivered_force(dyn, alloc, ForceLimits(mu=0.5, f_max=1e4, tau_max=1e3))
    assert np.allclose(got, expected)
    qp = QPAllocator(croc).allocate(dyn, u_hat)  # inside the limits: passed through
    assert delivered_force(dyn, qp, ForceLimits()) is qp.generalized_force


def test_disturbance_figure(croc, tmp_path):
    from vffasa.viz.plots import build_disturbance, plot_disturbance

    scenario = _hold(croc, 0.3, Push(0.1, 0.2, (0.0, 30.0, 0.0)))
    run = simulate(croc, VFFASA(croc, observer=MomentumObserver(croc)), QPAllocator(croc), scenario)
    fig = build_disturbance(run)
    assert len([ax for ax in fig.axes if ax.get_visible()]) == croc.nv
    estimate = [line for line in fig.axes[4].get_lines() if "estimate" in str(line.get_label())]
    assert np.allclose(estimate[0].get_ydata(), run["d_hat"][:, 4])  # F_y panel: d̂ itself
    assert plot_disturbance(run, tmp_path / "d.png").stat().st_size > 0
    plain = simulate(croc, VFFASA(croc), QPAllocator(croc), scenario)
    assert "d_hat" not in plain.arrays
    with pytest.raises(vffasa.errors.LogError):
        build_disturbance(plain)


def test_reproduce_runs_the_observer_beside_the_papers_controller():
    """`reproduce` (full run) adds VF-FASA + observer on the paper's timeline, both allocators and
    noise levels, with the paper's diagonal model; one such spec, shortened, runs end to end with
    the estimate bounded by its allocator's limits."""
    from dataclasses import replace

    from vffasa.experiment import allocator_mu, execute
    from vffasa.reproduce import OBSERVER, _specs

    specs = [s for s in _specs(False, 0, None) if s.label == OBSERVER]
    assert {(s.allocator, s.noise) for s in specs} == {
        (a, n) for a in ("pinv", "qp") for n in ("low", "high")
    }
    assert all(s.controller_params.get("observer") == "momentum" for s in specs)
    assert all(s.controller_params.get("diagonal_inertia") for s in specs)
    qp = next(s for s in specs if s.allocator == "qp")
    run, _ = execute(replace(qp, duration=0.1))
    params = run.metadata["controller"]["observer"]
    assert params["diagonal_inertia"] and params["limits"]["f_max"] == 300.0
    assert params["limits"]["mu"] == pytest.approx(allocator_mu(0.5, qp.cone_margin))
    assert run["d_hat"].shape == (50, 8)


def test_cli_observer_options(tmp_path, capsys):
    from vffasa.cli import main
    from vffasa.sim.log import Run

    out = tmp_path / "run.npz"
    args = ["simulate", "--observer", "momentum", "--observer-bandwidth", "40", "--duration"]
    assert main([*args, "0.1", "--noise", "none", "--out", str(out)]) == 0
    run = Run.load(out)
    assert run.metadata["controller"]["observer"]["bandwidth"] == [40.0] * 8
    assert "d_hat" in run.arrays and "d_push" in run.arrays
    capsys.readouterr()
    assert main(["simulate", "--observer", "momentum", "--controller", "mf-pd"]) == 2
    assert main(["simulate", "--observer-bandwidth", "40"]) == 2
    assert main(["simulate", "--observer", "momentum", "--observer-bandwidth", "-1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 3 and all(line.startswith("vffasa: error:") for line in err)


def test_stance_change_keeps_the_state_and_shrinks_the_bound(croc):
    """Lifting a foot changes only the bound: its force rows are k f_max (F_z) and k μ f_max
    (F_x, F_y) for k stance feet, the world force of each foot being itself; the estimate is
    updated, not restarted."""
    q = croc.standing_configuration()
    v = np.zeros(croc.nv)
    limits = ForceLimits(mu=0.5, f_max=300.0, tau_max=100.0)
    obs = MomentumObserver(croc, limits=limits)
    four = croc.dynamics(q, v, foot_positions=croc.nominal_foot_positions())
    obs.update(four, None, DT)
    assert np.allclose(obs.bound[3:6], [4 * 150.0, 4 * 150.0, 4 * 300.0])
    push = np.zeros(croc.nv)
    push[1] = -20.0  # the delivered force falls 20 N short of gravity in y: d = +20 N
    est = obs.update(four, four.gravity + push, DT)
    three = croc.dynamics(
        q, v, stance=["lf", "rh", "lh"], foot_positions=croc.nominal_foot_positions()[1:]
    )
    est2 = obs.update(three, three.gravity + push, DT)
    assert est2.status == "updated"
    assert np.allclose(est2.bound[3:6], [3 * 150.0, 3 * 150.0, 3 * 300.0])
    a = math.exp(-DEFAULT_BANDWIDTH * DT)
    assert est.paper[4] == pytest.approx(20.0 * (1 - a), rel=1e-6)
    assert est2.paper[4] == pytest.approx(20.0 * (1 - a * a), rel=1e-6)


def test_mujoco_plant_runs_the_observer():
    """On the MuJoCo full-body plant the controller runs every MuJoCo step: the observer takes
    that step as its period and its estimate is logged (standing: the legs' weight the reduced
    model lumps is no disturbance, but the soft contacts' shortfall is; bounded, finite)."""
    from vffasa.experiment import RunSpec, execute

    spec = RunSpec(
        "vf-fasa",
        "qp",
        "standing",
        "none",
        0,
        robot="crocodile-full",
        controller_params={"observer": "momentum"},
        duration=0.3,
        plant="mujoco",
    )
    run, _ = execute(spec)
    assert run.status == "ok"
    d_hat = run["d_hat"]
    assert d_hat.shape[1] == 8 and np.all(np.isfinite(d_hat))
    params = run.metadata["controller"]["observer"]
    assert params["name"] == "momentum"
    assert params["period"] == pytest.approx(float(run["t"][1] - run["t"][0]))
    assert np.abs(d_hat).max() > 0.0


# ---------------------------------------------------------------- the local-coordinate update
def _reference_full_update(robot, dyns, delivered, dt, k=DEFAULT_BANDWIDTH):
    """The previous release's full-model update, kept as the oracle of the faster one.

    World-aligned momentum π = T M v with Pinocchio's Coriolis matrix in its rate,
    σ = T (f_r − G + Cᵀ v + Ŝ p), trapezoid over the period, filter r_k = a r + (1 − a)/Δt Δ.
    """
    model, data = robot.model, robot.model.createData()
    a = math.exp(-k * dt)

    def terms(dyn):
        R, v, M = dyn.rotation, dyn.v, dyn.M
        T = np.zeros((robot.nv, robot.nv))
        T[0:3, 3:6], T[3:6, 0:3], T[6:, 6:] = R, R, np.eye(robot.n_torso)
        C = pin.computeCoriolisMatrix(model, data, dyn.q, v)
        p = M @ v
        w = v[3:6]
        rate = dyn.damping_force - dyn.gravity + C.T @ v
        rate[0:3] += np.cross(w, p[0:3])
        rate[3:6] += np.cross(w, p[3:6])
        return T @ p, T @ rate, T

    r = np.zeros(robot.nv)
    out = [r]
    prev = terms(dyns[0])
    for dyn, u in zip(dyns[1:], delivered, strict=True):
        cur = terms(dyn)
        inc = cur[0] - prev[0] - dt * (0.5 * (prev[1] + cur[1]) + prev[2] @ u)
        r = a * r + (1 - a) / dt * inc
        out.append(r)
        prev = cur
    return np.array(out)


def _logged_ticks(robot, run):
    a = run.arrays
    from vffasa.allocation import mapping_matrix

    dyns, delivered = [], []
    for k in range(a["t"].shape[0]):
        m = a["stance"][k]
        dyn = robot.dynamics(
            a["q"][k],
            a["v"][k],
            stance=[f for f, s in zip(robot.foot_names, m, strict=True) if s],
            foot_positions=a["anchors"][k][m],
        )
        dyns.append(dyn)
        u = np.concatenate([a["forces_cmd"][k][m].ravel(), a["torques_cmd"][k]])
        delivered.append(mapping_matrix(dyn) @ u)
    return dyns, delivered[:-1]


def test_local_update_matches_the_world_momentum_form(croc):
    """The update in Pinocchio's local coordinates (M_k Δv: ∫Ṁv to first order, measured ω for the
    frame, no Coriolis matrix) against the world-aligned momentum form with Pinocchio's C, on the
    stand-up, the push and the sine of a noiseless run on the 28.6-kg plant (so d is large):
    the two discretisations of ṙ = K (T d − r) agree to 0.5 % of the estimate's range after the
    stand-up's first 0.1 s (its kilonewton-per-second force ramps: up to 2.6 % there), and their
    largest difference halves when the period halves (they converge to the same observer)."""
    plant = _load("crocodile-full")
    errs = []
    for dt in (0.002, 0.001):
        scenario = vffasa.sim.make_scenario("paper", croc, 2.6)
        run = simulate(
            croc,
            VFFASA(croc, observer=MomentumObserver(croc)),
            QPAllocator(croc, mu=0.45),
            scenario,
            noise="none",
            plant_robot=plant,
            dt=dt,
            control_rate=1.0 / dt,
        )
        assert run.status == "ok"
        dyns, delivered = _logged_ticks(croc, run)
        ref = _reference_full_update(croc, dyns, delivered, dt)
        obs = MomentumObserver(croc)
        new = [obs.update(dyns[0], None, dt).paper]
        new += [obs.update(d, u, dt).paper for d, u in zip(dyns[1:], delivered, strict=True)]
        new = np.array(new)
        span = np.ptp(ref, axis=0)
        late = run["t"] > 0.1
        diff = np.abs(new - ref)
        assert np.all(diff[late].max(axis=0) <= 5e-3 * span), (diff[late].max(axis=0), span)
        errs.append(diff.max())
    assert errs[1] <= 0.55 * errs[0], errs


def test_per_coordinate_bandwidth_within_a_block(croc):
    """K that differs within the force block (F_x, F_y, F_z: 20, 50, 80 1/s): a constant force
    shortfall at the level standing pose reaches d (1 − a_i^n) per coordinate exactly."""
    q = croc.standing_configuration()
    dyn = croc.dynamics(q, np.zeros(croc.nv), foot_positions=croc.nominal_foot_positions())
    k = np.full(croc.nv, 50.0)
    k[3:6] = (20.0, 50.0, 80.0)
    obs = MomentumObserver(croc, bandwidth=k)
    obs.update(dyn, None, DT)
    short = np.zeros(croc.nv)
    short[0:3] = (-3.0, -4.0, -5.0)  # local = world at the level pose: d = (3, 4, 5) N
    for n in range(1, 6):
        est = obs.update(dyn, dyn.gravity + short, DT)
        expect = np.array([3.0, 4.0, 5.0]) * (1 - np.exp(-k[3:6] * DT) ** n)
        assert np.allclose(est.paper[3:6], expect, rtol=1e-9, atol=1e-12)
        assert np.allclose(est.paper[[0, 1, 2, 6, 7]], 0.0, atol=1e-9)


def test_reproduce_fault_tables_carry_the_observer_variant():
    """`reproduce` (full run) adds VF-FASA + observer to the fault-tolerance runs (W = I, right
    front and torso weighted, both allocators) on the first reading only, and its fault summary
    and report table carry that variant's reductions beside VF-FASA's."""
    from vffasa.reproduce import OBSERVER, _fault_summary, _specs
    from vffasa.reproduce_report import _fault_runs

    fault = {
        (s.scenario, s.allocator)
        for s in _specs(False, 0, None)
        if s.label == OBSERVER and s.scenario.startswith("fault")
    }
    assert fault == {
        (sc, a) for sc in ("fault-nominal", "fault-leg", "fault-torso") for a in ("pinv", "qp")
    }
    second = _specs(False, 0, None, "crocodile-published", ("low",), observer_faults=False)
    assert not any(s.label == OBSERVER and s.scenario.startswith("fault") for s in second)
    # The summary pairs each weighted run with its own W = I run.
    results = {
        f"fault-nominal/{OBSERVER}/pinv/low": {"status": "ok", "fault": {"rf_fz_mean_n": 50.0}},
        f"fault-leg/{OBSERVER}/pinv/low": {"status": "ok", "fault": {"rf_fz_mean_n": 5.0}},
        "fault-nominal/vf-fasa/pinv/low": {"status": "ok", "fault": {"rf_fz_mean_n": 40.0}},
        "fault-leg/vf-fasa/pinv/low": {"status": "ok", "fault": {"rf_fz_mean_n": 2.0}},
    }
    summary = _fault_summary(results)
    assert summary[f"fault-leg/{OBSERVER}/pinv"]["rf_fz_reduction_pct"] == pytest.approx(90.0)
    assert summary["fault-leg/pinv"]["rf_fz_reduction_pct"] == pytest.approx(95.0)
    assert f"fault-leg/{OBSERVER}/pinv" in _fault_runs({"fault": {"runs": summary}})
