"""Fuzzing the API with hypothesis: hostile values either work or raise a VFFASAError subclass —
never another exception, a NaN passed on, or a hang.

The command line's hostile table is tests/test_hostile_cli.py; its run in fresh interpreters is
the slow case here (``pytest -m slow``).
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from vffasa.cli import _types as cli_types
from vffasa.errors import VFFASAError
from vffasa.experiment import RunSpec
from vffasa.sweep import SweepError, grid, parse_floats, parse_ints, parse_param, read_rows
from vffasa.sweep.table import repair_torn_tail

ROOT = Path(__file__).resolve().parent.parent
FAST = settings(max_examples=60, deadline=None)
FIXTURE = settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)

numbers = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(2**70), 2**70),
    st.sampled_from([0, -1, 1, 2**32, 2**32 - 1, float("nan"), float("inf"), -0.0]),
)
anything = st.one_of(numbers, st.text(max_size=8), st.none(), st.booleans(), st.lists(numbers))


@FAST
@given(seed=anything, duration=anything, mu=anything, cycles=anything)
def test_runspec_numbers_are_accepted_in_range_or_refused(seed, duration, mu, cycles):
    try:
        spec = RunSpec(seed=seed, duration=duration, mu=mu, cycles=cycles)
    except VFFASAError:
        return
    assert isinstance(spec.seed, int) and 0 <= spec.seed < 2**32
    assert spec.duration is None or (math.isfinite(spec.duration) and spec.duration > 0)
    assert math.isfinite(spec.mu) and spec.mu > 0


@FAST
@given(values=st.lists(anything, min_size=0, max_size=3), field=st.sampled_from(
    ["seed", "mu", "duration", "noise", "controller", "push", "cycles", "slope_deg", "bogus"]
))  # fmt: skip
def test_grid_axes_give_valid_specs_or_a_sweep_error(values, field):
    try:
        specs = grid(RunSpec(), **{field: values})
    except VFFASAError:
        return
    for s in specs:
        assert 0 <= s.seed < 2**32 and math.isfinite(s.mu) and s.mu > 0
        assert s.push_force is None or all(math.isfinite(x) for x in s.push_force)


@FAST
@given(text=st.text(max_size=20))
def test_list_parsers_parse_or_raise_a_sweep_error(text):
    for parse in (parse_ints, parse_floats, parse_param):
        try:
            out = parse(text)
        except SweepError:
            continue
        assert out


@FAST
@given(text=st.text(max_size=12))
def test_cli_types_return_in_range_or_refuse(text):
    checks = {
        cli_types.seed: lambda v: 0 <= v <= cli_types.MAX_SEED,
        cli_types.positive_int: lambda v: v >= 1,
        cli_types.port: lambda v: 1 <= v <= 65535,
        cli_types.positive_float: lambda v: math.isfinite(v) and v > 0,
        cli_types.nonnegative_float: lambda v: math.isfinite(v) and v >= 0,
        cli_types.finite_float: math.isfinite,
    }
    for parse, ok in checks.items():
        try:
            value = parse(text)
        except argparse.ArgumentTypeError:
            continue
        assert ok(value), (parse.__name__, text, value)


@FIXTURE
@given(
    q_noise=st.lists(numbers, min_size=3, max_size=3),
    v_scale=numbers,
)
def test_dynamics_on_hostile_states_is_finite_or_refused(croc, q_noise, v_scale):
    q = croc.standing_configuration()
    q[:3] = [float(x) if isinstance(x, float) else float(x) % 10 for x in q_noise]
    v = np.full(croc.nv, float(v_scale) if isinstance(v_scale, float) else 0.5)
    try:
        d = croc.dynamics(q, v)
    except VFFASAError:
        return
    assert np.all(np.isfinite(d.M)) and np.all(np.isfinite(d.nle))


@FIXTURE
@given(
    u=st.lists(st.floats(allow_nan=True, allow_infinity=True, width=32), min_size=8, max_size=8),
    allocator=st.sampled_from(["pinv", "qp"]),
)
def test_allocation_of_hostile_demands_is_finite_or_refused(croc, u, allocator):
    from vffasa.allocation import make_allocator

    d = croc.dynamics(croc.standing_configuration(), np.zeros(croc.nv))
    try:
        a = make_allocator(allocator, croc).allocate(d, np.asarray(u, dtype=float))
    except VFFASAError:
        assert not np.all(np.isfinite(u)), "a finite demand was refused"
        return
    assert np.all(np.isfinite(a.u))


URDF = (ROOT / "urdf" / "crocodile.urdf").read_text()
value_text = st.one_of(
    numbers.map(repr), st.sampled_from(["nan", "inf", "-inf", "", "abc", "1e400", "-0", "1,2"])
)


@settings(max_examples=40, deadline=None)
@given(mass=value_text, ixx=value_text, axis=st.tuples(value_text, value_text, value_text))
def test_urdf_checks_refuse_or_pass_physical_values(tmp_path_factory, mass, ixx, axis):
    import re

    from vffasa.urdf_checks import check_urdf

    text = re.sub(
        r'(<link name="b_f1">.*?<mass value=")[^"]*', rf"\g<1>{mass}", URDF, count=1, flags=re.S
    )
    text = re.sub(r'(<link name="b_f1">.*?ixx=")[^"]*', rf"\g<1>{ixx}", text, count=1, flags=re.S)
    text = re.sub(
        r'(<joint name="q_f1".*?<axis xyz=")[^"]*',
        rf"\g<1>{' '.join(axis)}",
        text,
        count=1,
        flags=re.S,
    )
    path = tmp_path_factory.mktemp("u") / "r.urdf"
    path.write_text(text)
    try:
        check_urdf(path)
    except VFFASAError as exc:
        assert "b_f1" in str(exc) or "q_f1" in str(exc) or "XML" in str(exc) or "read" in str(exc)
        return
    m = float(mass)
    assert math.isfinite(m) and m >= 0
    assert all(math.isfinite(float(a)) for a in axis)


@settings(max_examples=60, deadline=None)
@given(records=st.lists(st.dictionaries(st.text(max_size=4), st.integers()), max_size=4),
       garbage=st.binary(max_size=40))  # fmt: skip
def test_row_log_survives_garbage_and_torn_tails(tmp_path_factory, records, garbage):
    path = tmp_path_factory.mktemp("log") / "rows.jsonl"
    good = [{**r, "run_id": f"id{i}", "index": i} for i, r in enumerate(records)]
    path.write_bytes(b"".join(json.dumps(r).encode() + b"\n" for r in good) + garbage)
    rows = read_rows(path)  # never raises
    assert all(isinstance(r, dict) and "run_id" in r for r in rows)
    repair_torn_tail(path)
    data = path.read_bytes()
    assert data == b"" or data.endswith(b"\n")
    assert {r["run_id"] for r in read_rows(path)} >= {r["run_id"] for r in good[:-1]}


@pytest.mark.slow
def test_hostile_table_in_fresh_interpreters():
    """Every hostile CLI case, each in its own interpreter: one stderr line, exit 2, no files."""
    out = subprocess.run(
        [sys.executable, str(ROOT / "tests" / "test_hostile_cli.py")],
        capture_output=True,
        text=True,
        timeout=1800,
        env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"},
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.rstrip().endswith(
        "0 of the cases did not end with one line and exit 2 and nothing left behind"
    ), out.stdout


@FAST
@given(
    a=st.floats(-50.0, 50.0),
    b=st.floats(-50.0, 50.0),
)
def test_angle_errors_are_the_short_way_round(a, b):
    """state_error's angle part vs the argument of e^{i(a−b)} (an independent construction)."""
    from vffasa.state import state_error

    x = np.array([a, a, a, 1.0, 2.0, 3.0, a])
    xr = np.array([b, b, b, 0.5, 2.5, 3.0, b])
    err = state_error(x, xr)
    expected = np.angle(np.exp(1j * (a - b)))
    for e in err[:3]:
        assert -math.pi <= e < math.pi
        assert math.isclose(math.cos(e), math.cos(expected), abs_tol=1e-9)
        assert math.isclose(math.sin(e), math.sin(expected), abs_tol=1e-9)
    np.testing.assert_allclose(err[3:6], [0.5, -0.5, 0.0])
    assert err[6] == pytest.approx(a - b)  # torso joints are not wrapped: they have limits
