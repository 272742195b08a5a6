"""Inputs mean what they say: literal pushes in newtons, one ground μ for plant and allocator."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pinocchio as pin
import pytest

from vffasa import robots
from vffasa.experiment import DEFAULT_CONE_MARGIN, RunSpec, execute
from vffasa.sim.log import Run
from vffasa.sim.noise import perturbed_quaternion
from vffasa.sim.scenarios import make_scenario, push_scale


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "vffasa.cli", *args], capture_output=True, text=True, timeout=300
    )


def test_cli_push_is_literal_newtons(tmp_path):
    out = tmp_path / "run.npz"
    res = _cli(
        "simulate",
        "--robot",
        "crocodile-full",
        "--scenario",
        "push",
        "--push",
        "100",
        "--duration",
        "0.02",
        "--noise",
        "none",
        "--out",
        str(out),
    )
    assert res.returncode == 0, res.stderr
    assert Run.load(out).metadata["scenario"]["push_forces_applied"] == [[0.0, 100.0, 0.0]]
    # Without --push, the scenario's per-robot push (100 N scaled to the robot) is applied.
    res = _cli(
        "simulate",
        "--robot",
        "crocodile-full",
        "--scenario",
        "push",
        "--duration",
        "0.02",
        "--noise",
        "none",
        "--out",
        str(out),
    )
    assert res.returncode == 0, res.stderr
    full = robots.load("crocodile-full")
    (force,) = Run.load(out).metadata["scenario"]["push_forces_applied"]
    assert force == pytest.approx([0.0, 100.0 * push_scale(full), 0.0])
    assert abs(force[1] - 100.0) > 1.0


def test_default_push_is_scaled_per_robot_and_stated():
    full = robots.load("crocodile-full")
    # The scale is the robot's weight ratio times its tipping ratio, computed independently here.
    half_width = np.mean(np.abs(full.nominal_foot_positions()[:, 1]))
    expected = full.mass / 20.6 * min(1.0, (0.2 / 0.2204) / (full.standing_height / half_width))
    assert push_scale(full) == pytest.approx(expected)
    sc = make_scenario("push", full)
    assert sc.push_forces() == [pytest.approx((0.0, 100.0 * expected, 0.0))]
    assert make_scenario("push", full, push_force=(0, 100, 0)).push_forces() == [(0.0, 100.0, 0.0)]
    scaled = make_scenario("push", full, push_force=(0, 100, 0), scale_push=True)
    assert scaled.push_forces() == sc.push_forces()
    help_text = _cli("simulate", "--help").stdout
    assert "applied as given" in help_text and "100 N on the crocodile" in help_text


def test_one_ground_mu_feeds_plant_and_allocator():
    run, _ = execute(RunSpec(scenario="standing", duration=0.02, noise="none", mu=0.8))
    assert run.metadata["mu"] == 0.8
    assert run.metadata["allocator"]["mu"] == pytest.approx((1 - DEFAULT_CONE_MARGIN) * 0.8)
    run, _ = execute(
        RunSpec(scenario="standing", duration=0.02, noise="none", mu=0.8, cone_margin=0.0)
    )
    assert run.metadata["allocator"]["mu"] == pytest.approx(0.8)


def test_cli_mu_reaches_the_allocator_and_bad_margin_is_one_line(tmp_path):
    out = tmp_path / "run.npz"
    res = _cli(
        "simulate", "--scenario", "standing", "--duration", "0.02", "--mu", "0.7", "--out", str(out)
    )
    assert res.returncode == 0, res.stderr
    meta = Run.load(out).metadata
    assert meta["mu"] == 0.7 and meta["allocator"]["mu"] == pytest.approx(0.63)
    bad = _cli("simulate", "--scenario", "standing", "--duration", "0.02", "--cone-margin", "1.0")
    assert bad.returncode == 2
    assert len(bad.stderr.strip().splitlines()) == 1 and "margin" in bad.stderr


def test_perturbed_quaternion_is_pinocchio_exp3_times_r() -> None:
    """The scalar attitude noise equals exp3(δ) R from Pinocchio, down to tiny and large δ."""
    rng = np.random.default_rng(3)
    for scale in (1e-9, 1e-5, 1e-3, 0.1, 1.0):
        for _ in range(20):
            quat = pin.Quaternion(pin.exp3(rng.standard_normal(3))).coeffs()
            delta = scale * rng.standard_normal(3)
            R = pin.Quaternion(quat).toRotationMatrix()
            out = np.array(perturbed_quaternion(quat.tolist(), delta.tolist()))
            assert out[3] >= 0.0
            assert abs(np.linalg.norm(out) - 1.0) < 1e-15
            expected = pin.exp3(delta) @ R
            np.testing.assert_allclose(pin.Quaternion(out).toRotationMatrix(), expected, atol=1e-15)
