"""Scenario references: the constant segments computed once give the values computed afresh."""

import numpy as np
import pytest

from vffasa.sim import make_scenario


@pytest.mark.parametrize("name", ["paper", "fault-leg", "paper+fault-nominal"])
def test_segment_reference_equals_a_fresh_evaluation(croc, name):
    """Standing, a push, sine tracking, a base shift, and the shift under the sines."""
    parts = [make_scenario(part, croc) for part in name.split("+")]
    sc = parts[0] if len(parts) == 1 else parts[0] + parts[1]
    reference = sc.reference_function(croc)  # one function for the run: its segments cached
    seen = {}
    for k in range(0, round(sc.duration / 0.002), 7):
        t = k * 0.002
        ref = reference(t)
        fresh = sc.reference(t, croc)  # a new function: nothing cached yet
        pairs = zip((ref.q_d, ref.v_d, ref.a_d), (fresh.q_d, fresh.v_d, fresh.a_d), strict=True)
        for got, want in pairs:
            np.testing.assert_array_equal(got, want)
        moving = any(np.any(x) for x in (ref.v_d, ref.a_d))
        assert ref.q_d.flags.writeable is moving  # shared arrays are read-only
        seen.setdefault(moving, set()).add(id(ref))
    assert len(seen[True]) > 1  # tracking/shift: fresh objects
    assert len(seen[False]) <= 3  # standing, after a shift: one object per segment
