"""Robot: the reduced model's dynamics against independent Pinocchio computations, and bad input."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from conftest import random_state

import vffasa
from vffasa import state
from vffasa.errors import (
    ConfigurationError,
    JointTypeError,
    PhysicalInertiaWarning,
    StanceError,
    UnknownNameError,
    URDFError,
    VFFASAError,
)

URDF = Path(__file__).resolve().parent.parent / "urdf" / "crocodile_torso.urdf"
PUBLISHED = URDF.with_name("crocodile_torso_published.urdf")  # Table II as printed: b_f1 invalid


def test_mass_matrix_columns_match_rnea(croc):
    rng = np.random.default_rng(0)
    data = croc.model.createData()
    for _ in range(5):
        q, v = random_state(croc, rng)
        dyn = croc.dynamics(q, v)
        g = pin.rnea(croc.model, data, q, np.zeros(croc.nv), np.zeros(croc.nv)).copy()
        for i in range(croc.nv):
            a = np.zeros(croc.nv)
            a[i] = 1.0
            col = pin.rnea(croc.model, data, q, np.zeros(croc.nv), a) - g
            np.testing.assert_allclose(dyn.M[:, i], col, atol=1e-10)
        np.testing.assert_allclose(dyn.M, dyn.M.T, atol=1e-12)


def test_nle_and_gravity_match_rnea(croc):
    rng = np.random.default_rng(1)
    data = croc.model.createData()
    for _ in range(5):
        q, v = random_state(croc, rng)
        dyn = croc.dynamics(q, v)
        zero = np.zeros(croc.nv)
        np.testing.assert_allclose(dyn.nle, pin.rnea(croc.model, data, q, v, zero), atol=1e-10)
        np.testing.assert_allclose(
            dyn.gravity, pin.rnea(croc.model, data, q, zero, zero), atol=1e-10
        )
        np.testing.assert_allclose(dyn.damping_force, -0.007 * np.r_[np.zeros(6), v[6:]])


def test_gravity_is_weight_at_level_stance(croc):
    dyn = croc.dynamics(croc.standing_configuration(), np.zeros(croc.nv))
    # Base-frame force needed to hold the robot: m g upwards, level base.
    np.testing.assert_allclose(dyn.gravity[:3], [0.0, 0.0, 20.6 * 9.81], rtol=1e-3)


def _point_velocity_fd(robot, q, joint_id, point_world, dv, eps=1e-7):
    """Finite difference on the manifold of a point fixed in the joint's body."""
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, q)
    local = data.oMi[joint_id].actInv(point_world)
    qp = pin.integrate(robot.model, q, dv * eps)
    qm = pin.integrate(robot.model, q, -dv * eps)
    pin.forwardKinematics(robot.model, data, qp)
    pp = data.oMi[joint_id].act(local)
    pin.forwardKinematics(robot.model, data, qm)
    pm = data.oMi[joint_id].act(local)
    return (pp - pm) / (2 * eps)


@pytest.mark.parametrize("robot_name", ["croc", "solo"])
def test_foot_point_jacobians_match_finite_differences(robot_name, request):
    robot = request.getfixturevalue(robot_name)
    rng = np.random.default_rng(2)
    for _ in range(4):
        q, _ = random_state(robot, rng)
        # World foot points away from the link-attached frames: the feet stand where they stood.
        feet = robot.nominal_foot_positions() + rng.normal(scale=0.02, size=(len(robot.feet), 3))
        dyn = robot.dynamics(q, np.zeros(robot.nv), foot_positions=feet)
        for i, foot in enumerate(robot.feet):
            for _ in range(3):
                dv = rng.normal(size=robot.nv)
                fd = _point_velocity_fd(robot, q, foot.joint_id, feet[i], dv)
                np.testing.assert_allclose(dyn.foot_jacobians[i] @ dv, fd, atol=1e-6)


def test_point_jacobians_workspace_matches_finite_differences_and_is_fresh(croc):
    """PointJacobians (the plant's kept buffers) against the manifold finite difference, and
    each call's result its own array (a caller may keep it while the next call runs)."""
    rng = np.random.default_rng(5)
    joints = tuple(f.joint_id for f in croc.feet)
    workspace = vffasa.robot.PointJacobians(croc.support_mask(joints))
    data = croc.model.createData()
    previous = None
    for _ in range(3):
        q, _ = random_state(croc, rng)
        points = croc.nominal_foot_positions() + rng.normal(scale=0.02, size=(len(joints), 3))
        pin.computeJointJacobians(croc.model, data, q)
        jac = workspace(data.J, points)
        assert jac.shape == (len(joints), 3, croc.nv)
        for i, joint in enumerate(joints):
            dv = rng.normal(size=croc.nv)
            fd = _point_velocity_fd(croc, q, joint, points[i], dv)
            np.testing.assert_allclose(jac[i] @ dv, fd, atol=1e-6)
        if previous is not None:  # the last call's result is untouched by this one
            assert not np.shares_memory(jac, previous[0])
            np.testing.assert_array_equal(previous[0], previous[1])
        previous = (jac, jac.copy())


def test_rotation_and_stance_subset(croc):
    rng = np.random.default_rng(3)
    q, v = random_state(croc, rng)
    dyn = croc.dynamics(q, v, stance=["lh", "rf"])
    assert dyn.stance == ("lh", "rf")
    np.testing.assert_allclose(dyn.rotation, state.base_rotation(q), atol=1e-12)
    full = croc.dynamics(q, v)
    np.testing.assert_allclose(dyn.foot_jacobians[0], full.foot_jacobians[3])
    np.testing.assert_allclose(dyn.foot_jacobians[1], full.foot_jacobians[0])


def test_paper_coordinates_round_trip(croc):
    rng = np.random.default_rng(4)
    x = np.r_[rng.uniform(-0.5, 0.5, 3), rng.normal(size=3), rng.uniform(-0.5, 0.5, 2)]
    q = state.configuration_from_paper(x)
    np.testing.assert_allclose(state.paper_configuration(q), x, atol=1e-12)
    R = state.base_rotation(q)
    v = rng.normal(size=8)
    w = state.paper_from_pinocchio(R, v)
    np.testing.assert_allclose(w[0:3], R @ v[3:6])  # world angular velocity
    np.testing.assert_allclose(w[3:6], R @ v[0:3])  # world linear velocity
    np.testing.assert_allclose(state.pinocchio_from_paper(R, w), v, atol=1e-12)
    # The world linear velocity is the time derivative of the base position.
    model = vffasa.robots.load("solo12").model
    q6 = q[:7]
    dt = 1e-7
    q6n = pin.integrate(model, q6, v[:6] * dt)
    np.testing.assert_allclose((q6n[:3] - q6[:3]) / dt, w[3:6], atol=1e-5)


def test_orientation_error_is_so3_log_in_world():
    Rd = pin.rpy.rpyToMatrix(0.1, -0.2, 0.3)
    delta = np.array([0.05, -0.02, 0.03])
    R = pin.exp3(delta) @ Rd  # a world-frame rotation of delta away from R_d
    q = np.r_[np.array([0.1, 0.2, 0.3]), pin.Quaternion(R).coeffs()]
    e = state.paper_error(q, R, Rd, np.zeros(3), np.zeros(0))
    np.testing.assert_allclose(e[0:3], delta, atol=1e-12)
    np.testing.assert_allclose(e[3:6], [0.1, 0.2, 0.3])


def test_total_mass_and_com(croc):
    assert croc.mass == pytest.approx(6.5 + 6.5 + 7.6)
    # Hand composition of Table II with our joint placement (urdf/README.md): base CoM, front
    # link CoM 74.60 mm ahead of q_f1 at +120 mm, rear link CoM 93.71 mm behind q_h1 at -120 mm.
    coms = np.array(
        [[-0.00099, 0, 0.01146], [0.12 + 0.0746, 0.0047, 0], [-0.12 - 0.09371, 0.00456, 0]]
    )
    masses = np.array([6.5, 6.5, 7.6])
    expected = masses @ coms / masses.sum()
    com = croc.center_of_mass(croc.standing_configuration(0.0))
    np.testing.assert_allclose(com, expected, atol=1e-9)


@pytest.mark.parametrize("name", ["solo12", "go2", "anymal"])
def test_example_robot_data_quadrupeds(name):
    robot = vffasa.robots.load(name)
    assert robot.nv == 6 and robot.n_torso == 0
    assert len(robot.feet) == 4
    feet = robot.nominal_foot_positions()
    np.testing.assert_allclose(feet[:, 2], 0.0, atol=0.02)
    dyn = robot.dynamics(robot.standing_configuration(), np.zeros(6))
    B = np.hstack([j.T for j in dyn.foot_jacobians])
    assert np.linalg.matrix_rank(B) == 6


# ---------------------------------------------------------------- bad input


def test_quaternion_drift_is_normalized_and_far_rejected(croc):
    q = croc.standing_configuration()
    q[3:7] *= 1.0005
    dyn = croc.dynamics(q, np.zeros(croc.nv))
    assert np.linalg.norm(dyn.q[3:7]) == pytest.approx(1.0)
    q[3:7] = [0, 0, 0, 1.1]
    with pytest.raises(ConfigurationError, match="norm"):
        croc.dynamics(q, np.zeros(croc.nv))
    q[3:7] = 0.0
    with pytest.raises(ConfigurationError, match="quaternion"):
        croc.dynamics(q, np.zeros(croc.nv))


@pytest.mark.parametrize(
    "q_bad, v_bad",
    [
        (np.zeros(8), None),
        (None, np.zeros(9)),
        ("nan_q", None),
        (None, "inf_v"),
    ],
)
def test_bad_state_is_rejected(croc, q_bad, v_bad):
    q = croc.standing_configuration()
    v = np.zeros(croc.nv)
    if isinstance(q_bad, str):
        q[7] = np.nan
    elif q_bad is not None:
        q = q_bad
    if isinstance(v_bad, str):
        v[2] = np.inf
    elif v_bad is not None:
        v = v_bad
    with pytest.raises(ConfigurationError, match=r"expected|non-finite"):
        croc.dynamics(q, v)


def test_unknown_names_list_the_valid_ones(croc):
    with pytest.raises(UnknownNameError, match="q_f1"):
        vffasa.Robot.from_urdf(URDF, torso_joints=["q_f2"])
    with pytest.raises(UnknownNameError, match="rf_foot"):
        vffasa.Robot.from_urdf(URDF, torso_joints=["q_f1"], feet={"rf": "rf_toe"})
    with pytest.raises(UnknownNameError, match="lh"):
        croc.dynamics(croc.standing_configuration(), np.zeros(8), stance=["xx"])
    with pytest.raises(StanceError):
        croc.dynamics(croc.standing_configuration(), np.zeros(8), stance=["rf", "rf"])
    with pytest.raises(UnknownNameError):
        vffasa.robots.load("not-a-robot")


def test_missing_and_malformed_urdf(tmp_path):
    with pytest.raises(URDFError, match="not found"):
        vffasa.Robot.from_urdf(tmp_path / "none.urdf")
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'>")
    with pytest.raises(URDFError):
        vffasa.Robot.from_urdf(bad)
    notrobot = tmp_path / "svg.urdf"
    notrobot.write_text("<svg/>")
    with pytest.raises(URDFError, match="robot"):
        vffasa.Robot.from_urdf(notrobot)


def _two_link_urdf(tmp_path, joint_type="revolute", foot_z=-0.2):
    text = f"""<robot name="t">
  <link name="base"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01"
    ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="j" type="{joint_type}"><parent link="base"/><child link="l"/>
    <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="10" velocity="1"/></joint>
  <link name="l"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01"
    ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="fj" type="fixed"><parent link="l"/><child link="rf_foot"/>
    <origin xyz="0.1 0 {foot_z}"/></joint>
  <link name="rf_foot"/>
</robot>"""
    path = tmp_path / f"t_{joint_type}.urdf"
    path.write_text(text)
    return path


def test_torso_joint_must_be_one_dof(tmp_path):
    path = _two_link_urdf(tmp_path, joint_type="floating")
    with pytest.raises(JointTypeError, match="1-DoF"):
        vffasa.Robot.from_urdf(path, torso_joints=["j"], feet={"rf": "rf_foot"})


def test_feet_must_be_below_base(tmp_path):
    path = _two_link_urdf(tmp_path, foot_z=0.05)
    with pytest.raises(StanceError, match="below"):
        vffasa.Robot.from_urdf(path, torso_joints=["j"], feet={"rf": "rf_foot"})


def test_bad_reference_configuration():
    with pytest.raises(ConfigurationError, match="entries"):
        vffasa.Robot.from_urdf(URDF, torso_joints=["q_f1"], reference_q=np.zeros(5))
    with pytest.raises(UnknownNameError):
        vffasa.Robot.from_urdf(URDF, torso_joints=["q_f1"], reference_q={"nope": 0.1})


def test_invalid_inertia_warns_with_link_name():
    with pytest.warns(PhysicalInertiaWarning, match="b_f1"):
        vffasa.Robot.from_urdf(PUBLISHED, torso_joints=["q_f1", "q_h1"])


def test_errors_share_one_root():
    for exc in (ConfigurationError, JointTypeError, StanceError, UnknownNameError, URDFError):
        assert issubclass(exc, VFFASAError)


# ---------------------------------------------------------------- CLI


def _cli(*args):
    return subprocess.run(
        [sys.executable, "-m", "vffasa.cli", *args], capture_output=True, text=True, timeout=120
    )


def test_cli_info_builtin():
    res = _cli("info")
    assert res.returncode == 0, res.stderr
    assert "rank 8 (full row rank)" in res.stdout
    assert "20.600 kg" in res.stdout
    assert "inertias     all physically valid" in res.stdout  # the corrected reading
    assert res.stdout.count("crocodile-published") == 1  # the note names the other reading once


def test_cli_info_published_says_what_it_is_once():
    for args in (
        ("--robot", "crocodile-published"),
        (str(PUBLISHED), "--torso-joints", "q_f1,q_h1"),
    ):
        res = _cli("info", *args)
        assert res.returncode == 0, res.stderr
        assert res.stdout.count("link 'b_f1'") == 1  # the inertia problem, once
        assert res.stdout.count("x10-misprint reading") == 1  # what the file is, once
        assert "Warning" not in res.stderr


@pytest.mark.parametrize(
    "args",
    [
        ("info", "missing.urdf"),
        ("info", "--robot", "nosuchbot"),
        ("info", str(URDF), "--torso-joints", "q_f1,nope"),
        ("nosuchcommand",),
    ],
)
def test_cli_bad_input_one_line_exit_2(args):
    res = _cli(*args)
    assert res.returncode == 2
    assert len(res.stderr.strip().splitlines()) == 1, res.stderr
    assert "Traceback" not in res.stderr


def test_cli_reports_inertia_problems_in_its_summary_not_as_python_warnings():
    res = _cli("info", str(PUBLISHED), "--torso-joints", "q_f1,q_h1")
    assert res.returncode == 0, res.stderr
    assert "link 'b_f1'" in res.stdout
    assert "PhysicalInertiaWarning" not in res.stderr and "Warning" not in res.stderr


def test_dynamics_speed_bound_is_per_entry(croc):
    """Every entry below MAX_SPEED passes even when their magnitudes sum past it; one beyond it,
    or a NaN, is refused with the reason (the fast path's one-pass bound must not change that)."""
    from vffasa.robot import MAX_SPEED

    q = croc.standing_configuration()
    v = np.zeros(croc.nv)
    v[0] = v[1] = 0.9 * MAX_SPEED
    dyn = croc.dynamics(q, v)
    np.testing.assert_array_equal(dyn.v, v)
    full = croc.check_velocity(v)
    np.testing.assert_array_equal(full, v)
    v[1] = 2.0 * MAX_SPEED
    with pytest.raises(ConfigurationError, match="beyond"):
        croc.dynamics(q, v)
    v[1] = np.nan
    with pytest.raises(ConfigurationError, match="non-finite"):
        croc.dynamics(q, v)


def test_paper_maps_write_into_out_exactly_as_they_return(croc):
    """The ``out=`` form (the recorder's log rows) gives the returned form's values, bit for bit."""
    rng = np.random.default_rng(6)
    q, v = random_state(croc, rng)
    R = state.base_rotation(q)
    x_buf, xd_buf = np.full(croc.nq - 1, np.nan), np.full(croc.nv, np.nan)
    assert state.paper_configuration(q, R, out=x_buf) is x_buf
    assert state.paper_from_pinocchio(R, v, out=xd_buf) is xd_buf
    np.testing.assert_array_equal(x_buf, state.paper_configuration(q))
    np.testing.assert_array_equal(xd_buf, state.paper_from_pinocchio(R, v))
    np.testing.assert_allclose(state.pinocchio_from_paper(R, xd_buf), v, atol=1e-12)
