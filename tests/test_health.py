"""A run that blows up or whose solvers stop unconverged does not end "ok"."""

from __future__ import annotations

import numpy as np
import pytest

from vffasa.experiment import RunSpec, execute
from vffasa.sim.health import MAX_UNCONVERGED_FRACTION, assess

CODES = ("solved", "relaxed", "fallback", "unconstrained", "damped")


def arrays(n: int = 100, **over: np.ndarray) -> dict[str, np.ndarray]:
    out = {
        "q": np.tile([0.0, 0.0, 0.4, 0, 0, 0, 1], (n, 1)),
        "v": np.zeros((n, 6)),
        "u_hat": np.full((n, 6), 50.0),
        "status": np.zeros(n, dtype=np.int8),
    }
    out.update(over)
    return out


def test_sensible_run_is_ok():
    assert assess(arrays(), 20.0, CODES).status == "ok"


def test_base_kilometres_away_is_diverged():
    a = arrays()
    a["q"][-1, 0] = 2000.0
    h = assess(a, 20.0, CODES)
    assert h.status == "diverged" and "2e+03 m" in h.message


def test_effort_beyond_any_actuator_is_diverged():
    a = arrays()
    a["u_hat"][10, 2] = 101 * 20.0 * 9.81
    assert assess(a, 20.0, CODES).status == "diverged"
    a["u_hat"][10, 2] = 99 * 20.0 * 9.81
    assert assess(a, 20.0, CODES).status == "ok"


def test_fallback_share_above_one_percent_is_unconverged():
    a = arrays(1000)
    a["status"][:11] = CODES.index("fallback")  # 1.1 %
    assert assess(a, 20.0, CODES).status == "unconverged"
    a["status"][10] = 0  # 1.0 %: at the limit, not beyond
    assert assess(a, 20.0, CODES).status == "ok"
    assert MAX_UNCONVERGED_FRACTION == 0.01


def test_steps_before_the_first_control_step_do_not_count():
    a = arrays(200)
    a["status"][:150] = -1
    a["status"][150:152] = CODES.index("fallback")  # 2 of 50 controlled steps: 4 %
    assert assess(a, 20.0, CODES).status == "unconverged"


@pytest.mark.parametrize(
    "spec, origin",
    [
        (
            RunSpec(
                "vf-mpc",
                "pinv",
                duration=0.3,
                controller_params={"max_iter": 1, "force_limit": 5.0},
            ),
            "controller",
        ),
        (
            # ProxSuite alone (the dual active-set method off), capped at one iteration.
            RunSpec(
                "vf-fasa",
                "qp",
                duration=0.3,
                allocator_params={"max_iter": 1, "dual_max_iter": 0},
            ),
            "allocation",
        ),
    ],
    ids=["vf-mpc-capped", "qp-capped"],
)
def test_iteration_cap_hit_on_most_steps_ends_unconverged(spec, origin):
    run, metrics = execute(spec)
    assert run.status == "unconverged" and metrics["status"] == "unconverged"
    assert run.metadata["message"].startswith(origin)
