import os
import warnings

import numpy as np
import pinocchio as pin
import pytest

import vffasa
from vffasa.errors import PhysicalInertiaWarning


@pytest.fixture(scope="session")
def croc() -> vffasa.Robot:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PhysicalInertiaWarning)
        return vffasa.robots.load("crocodile")


@pytest.fixture(scope="session")
def solo() -> vffasa.Robot:
    return vffasa.robots.load("solo12")


def random_state(robot: vffasa.Robot, rng: np.random.Generator, scale: float = 0.5):
    """A random configuration (unit quaternion, torso within limits) and velocity."""
    q = robot.standing_configuration()
    q[:3] += rng.normal(scale=0.1, size=3)
    quat = pin.Quaternion(pin.exp3(rng.normal(scale=scale, size=3)))
    q[3:7] = quat.coeffs()
    q[7:] = rng.uniform(-0.5, 0.5, size=robot.n_torso)
    v = rng.normal(size=robot.nv)
    return q, v


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    """With VFFASA_FAIL_ON_SKIP=1 (CI), a skipped test fails the run: a skip hides a missing
    dependency, and CI installs every one (``pip install ".[dev]"``; Chromium for the browser)."""
    if os.environ.get("VFFASA_FAIL_ON_SKIP") != "1":
        return
    reporter = session.config.pluginmanager.get_plugin("terminalreporter")
    skipped = reporter.stats.get("skipped", []) if reporter is not None else []
    if skipped and exitstatus == 0:
        for report in skipped:
            reason = report.longrepr[2] if isinstance(report.longrepr, tuple) else report.longrepr
            print(f"\nci: skipped {report.nodeid}: {reason}")
        print(f"ci: {len(skipped)} skipped tests fail the run (VFFASA_FAIL_ON_SKIP=1)")
        session.exitstatus = pytest.ExitCode.TESTS_FAILED


@pytest.fixture
def proxsuite_calls(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """The equality count n_eq of every ProxSuite solve the QP allocator makes from now on
    (0: the relaxed problem, nv: the hard one), filled as the test runs."""
    import vffasa.allocation.qp_problem as qp_problem

    calls: list[int] = []
    solve = qp_problem.ProxSuiteWorkspace.solve

    def counting(self, *args, **kwargs):
        calls.append(self.n_eq)
        return solve(self, *args, **kwargs)

    monkeypatch.setattr(qp_problem.ProxSuiteWorkspace, "solve", counting)
    return calls
