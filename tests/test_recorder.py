"""Run recorder: the logged paper-order state and weights, read mid-run and at the end."""

import numpy as np
import pinocchio as pin
from conftest import random_state

from vffasa.allocation.base import Weights
from vffasa.controllers.base import Reference
from vffasa.sim.plant import PlantStep
from vffasa.sim.recorder import RunRecorder, base_rotations
from vffasa.state import base_rotation, paper_configuration, paper_from_pinocchio


class _Feet:
    def __init__(self, n: int) -> None:
        self.stance = np.ones(n, dtype=bool)
        self.anchors = np.zeros((n, 3))


def test_logged_state_and_weights_match_the_state_module(croc):
    """x, xd equal vffasa.state's maps of the logged q, v; weights the ones in force, per row."""
    n_steps, n_feet, nj = 40, len(croc.feet), croc.n_torso
    recorder = RunRecorder(croc, n_steps)
    rng = np.random.default_rng(5)
    base = Weights.for_robot(croc)
    schedule = {0: base, 13: base.with_foot("rf", 50.0), 29: base.with_torso(7.0)}
    n = 6 + nj
    command = (np.zeros(croc.nv), np.zeros(n), np.zeros((n_feet, 3)), np.zeros(nj))
    applied = PlantStep(np.zeros((n_feet, 3)), np.zeros(nj), np.zeros(n_feet, bool), np.zeros(nj))
    states, in_force, mid = [], [], None
    w = base
    for k in range(n_steps):
        w = schedule.get(k, w)
        q, v = random_state(croc, rng)
        states.append((q, v))
        in_force.append(w)
        up = recorder.record(k, k * 0.002, q, v, Reference.hold(np.zeros(n)), command, applied,
                             _Feet(n_feet), w)  # fmt: skip
        assert up == pin.Quaternion(q[3:7]).toRotationMatrix()[2, 2]  # the fall check's input
        if k == 20:
            mid = recorder.run()  # what a live observer reads mid-run
    assert mid is not None and mid.arrays["x"].shape[0] == 21
    run = recorder.run()
    for label, log in (("mid", mid), ("end", run)):
        for k in range(log.arrays["t"].shape[0]):
            q, v = states[k]
            R = base_rotation(q)
            np.testing.assert_array_equal(log.arrays["x"][k], paper_configuration(q, R), label)
            np.testing.assert_array_equal(log.arrays["xd"][k], paper_from_pinocchio(R, v), label)
            w = in_force[k]
            expected = [w.feet[f][2] for f in croc.foot_names] + list(w.torso)
            np.testing.assert_array_equal(log.arrays["weights"][k], expected, label)


def test_base_rotations_are_eigens_bit_for_bit():
    """The log's rotations, all rows at once, are Pinocchio's (Eigen's) conversion per row."""
    rng = np.random.default_rng(11)
    quats = rng.normal(size=(500, 4))
    quats /= np.linalg.norm(quats, axis=1)[:, None]
    quats[0] = [0.0, 0.0, 0.0, 1.0]
    R = base_rotations(quats)
    assert R.flags.c_contiguous
    for quat, got in zip(quats, R, strict=True):
        assert got.tobytes() == pin.Quaternion(quat).toRotationMatrix().tobytes()
