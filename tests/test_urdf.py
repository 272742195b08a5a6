"""The robot's URDFs against the paper's Table II, composed by hand from the published numbers.

``crocodile_torso.urdf`` is the paper's three-link model (Table II, with the front link's I_zz read
as 128.845e-3 kg m², the printed 1288.45e-3 taken as a ×10 misprint);
``crocodile_torso_published.urdf`` is the same model with every number as printed.
``crocodile.urdf`` is the whole 21-DoF robot; locking its head, tail and legs at zero must give the
(corrected) Table II torso plus four 2 kg legs. The hand compositions below use only Table II,
the joint placement stated in ``urdf/README.md`` and the leg layout stated there; nothing is read
back from the model except the quantity under test.
"""

import warnings
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy

import vffasa
from vffasa.errors import PhysicalInertiaWarning
from vffasa.inertia import check_urdf_inertias

URDF_DIR = Path(__file__).resolve().parent.parent / "urdf"
TORSO = URDF_DIR / "crocodile_torso.urdf"
PUBLISHED = URDF_DIR / "crocodile_torso_published.urdf"
FULL = URDF_DIR / "crocodile.urdf"
G = 9.81  # [m/s^2]

# ---------------------------------------------------------------- Table II, as published (SI)
M_F1, M_B, M_H1 = 6.5, 6.5, 7.6  # [kg]
L_F1, L_B, L_H1 = 0.1835, 0.240, 0.1965  # [m]
COM_F1 = np.array([-17.15, 4.70, 0.0]) * 1e-3  # in {f1} [m]
COM_B = np.array([-0.99, 0.0, 11.46]) * 1e-3  # in {b} [m]
COM_H1 = np.array([4.54, 4.56, 0.0]) * 1e-3  # in {h1} [m]
I_F1_PUBLISHED = np.array([[25.42, 0.61, 0.0], [0.61, 136.42, -0.01], [0.0, -0.01, 1288.45]]) * 1e-3
# The reading vffasa adopts: I_zz = 1288.45e-3 read as a x10 misprint (urdf/README.md).
I_F1 = I_F1_PUBLISHED.copy()
I_F1[2, 2] = 128.845e-3
I_B = np.array([[53.01, 0.0, -0.42], [0.0, 38.92, 0.0], [-0.42, 0.0, 60.7]]) * 1e-3
I_H1 = np.array([[30.99, 10.99, -0.06], [10.99, 417.08, 0.0], [-0.06, 0.0, 407.2]]) * 1e-3
STANCE = {  # Table II foot positions in the base frame, ground 200 mm below the base [m]
    "rf": np.array([0.256, -0.219, -0.2]),
    "lf": np.array([0.256, 0.219, -0.2]),
    "rh": np.array([-0.266, -0.2218, -0.2]),
    "lh": np.array([-0.266, 0.2218, -0.2]),
}
M_TOTAL, M_LEG, N_ACTUATED = 28.6, 2.0, 21  # section II.A

# ---------------------------------------------------------------- placement (urdf/README.md)
# q_f1 and q_h1 at the base's ends; {f1}, {h1} at the links' midpoints, parallel to {b} at zero.
P_QF1 = np.array([L_B / 2, 0.0, 0.0])
P_QH1 = np.array([-L_B / 2, 0.0, 0.0])
P_F1 = P_QF1 + np.array([L_F1 / 2, 0.0, 0.0])
P_H1 = P_QH1 - np.array([L_H1 / 2, 0.0, 0.0])
# Legs: hip on the side of its torso link at the foot's x; segments (mass [kg], CoM from the hip
# for a left leg [m]): hip-yaw housing, upper leg (out along y), lower leg and ankle link (down).
HIP_Y = {"f": 0.070, "h": 0.0728}
LEG_SEGMENTS = [
    (0.35, (0.0, 0.020, 0.0)),
    (0.85, (0.0, 0.040 + 0.109 / 2, 0.0)),
    (0.65, (0.0, 0.149, -0.080)),
    (0.15, (0.0, 0.149, -0.180)),
]
LEGS = ("rf", "lf", "rh", "lh")
LEG_JOINTS = ("hip_yaw", "hip_roll", "knee", "ankle")
OTHER_JOINTS = ("q_f1", "q_h1", "head_pitch", "tail_pitch", "tail_yaw")


def hip_position(leg: str) -> np.ndarray:
    """Hip attachment point in the base frame (README: at the foot's x, on the link's side)."""
    side = -1.0 if leg[0] == "r" else 1.0
    return np.array([STANCE[leg][0], side * HIP_Y[leg[1]], 0.0])


def leg_mass_and_com(leg: str) -> tuple[float, np.ndarray]:
    """Mass and CoM (base frame, zero configuration) of one leg, from its segments."""
    side = -1.0 if leg[0] == "r" else 1.0
    mass = sum(m for m, _ in LEG_SEGMENTS)
    first = sum(m * np.array([c[0], side * c[1], c[2]]) for m, c in LEG_SEGMENTS)
    return mass, hip_position(leg) + first / mass


def table_ii_bodies() -> list[tuple[float, np.ndarray]]:
    """The three Table II links as (mass, CoM in the base frame)."""
    return [(M_B, COM_B), (M_F1, P_F1 + COM_F1), (M_H1, P_H1 + COM_H1)]


def compose(parts: list[tuple[float, np.ndarray]]) -> tuple[float, np.ndarray]:
    """Total mass and CoM of point-mass parts."""
    mass = sum(m for m, _ in parts)
    return mass, sum(m * np.asarray(c) for m, c in parts) / mass


def build(path: Path) -> pin.Model:
    return pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer())


def mass_and_com(model: pin.Model) -> tuple[float, np.ndarray]:
    data = model.createData()
    com = pin.centerOfMass(model, data, pin.neutral(model))
    return float(pin.computeTotalMass(model)), np.asarray(com).copy()


@pytest.fixture(scope="module")
def full_model() -> pin.Model:
    return build(FULL)


@pytest.fixture(scope="module")
def full_robot() -> vffasa.Robot:
    return vffasa.robots.load("crocodile-full")


# ---------------------------------------------------------------- loading
@pytest.mark.parametrize("path", [TORSO, PUBLISHED, FULL], ids=lambda p: p.name)
def test_loads_in_pinocchio(path):
    model = build(path)
    assert model.joints[1].shortname() == "JointModelFreeFlyer"
    for name in ("b_f1", "b_h1", "rf_foot", "lf_foot", "rh_foot", "lh_foot"):
        assert model.existFrame(name), name
    for name in ("q_f1", "q_h1"):
        assert model.existJointName(name), name


@pytest.mark.parametrize(("path", "n_actuated"), [(TORSO, 2), (PUBLISHED, 2), (FULL, N_ACTUATED)])
def test_loads_in_yourdfpy(path, n_actuated):
    urdf = yourdfpy.URDF.load(str(path), build_scene_graph=True, load_meshes=False)
    assert urdf.base_link == "b"
    assert len(urdf.actuated_joint_names) == n_actuated
    assert urdf.scene is not None
    for foot in ("rf_foot", "lf_foot", "rh_foot", "lh_foot"):
        assert foot in urdf.link_map


@pytest.mark.parametrize("path", [TORSO, PUBLISHED, FULL], ids=lambda p: p.name)
def test_geometry_is_primitive_only(path):
    root = ET.parse(str(path)).getroot()
    assert root.find(".//mesh") is None
    for geometry in root.iter("geometry"):
        assert [child.tag for child in geometry] in (["box"], ["cylinder"], ["sphere"])


# ---------------------------------------------------------------- the paper's three-link model
def test_torso_urdf_mass_and_com_match_table_ii():
    mass, com = mass_and_com(build(TORSO))
    hand_mass, hand_com = compose(table_ii_bodies())
    assert hand_mass == pytest.approx(20.6)
    assert mass == pytest.approx(hand_mass, abs=1e-12)
    np.testing.assert_allclose(com, hand_com, atol=1e-12)


def test_torso_urdf_bodies_are_table_ii():
    model = build(TORSO)
    for joint, m, com, inertia in (
        ("root_joint", M_B, COM_B, I_B),
        ("q_f1", M_F1, P_F1 - P_QF1 + COM_F1, I_F1),
        ("q_h1", M_H1, P_H1 - P_QH1 + COM_H1, I_H1),
    ):
        body = model.inertias[model.getJointId(joint)]
        assert body.mass == pytest.approx(m, abs=1e-12)
        np.testing.assert_allclose(body.lever, com, atol=1e-12)
        np.testing.assert_allclose(body.inertia, inertia, atol=1e-12)


def test_published_urdf_is_the_torso_urdf_with_the_printed_izz():
    # The two files differ in b_f1's Izz only (and in their comments and robot name).
    def inertials(path):
        root = ET.parse(str(path)).getroot()
        return {
            link.get("name"): dict(link.find("inertial/inertia").attrib)
            | {"mass": link.find("inertial/mass").get("value")}
            for link in root.iter("link")
            if link.find("inertial") is not None
        }

    corrected, published = inertials(TORSO), inertials(PUBLISHED)
    assert float(published["b_f1"].pop("izz")) == pytest.approx(1.28845, abs=1e-12)
    assert float(corrected["b_f1"].pop("izz")) == pytest.approx(0.128845, abs=1e-12)
    assert corrected == published
    model = build(PUBLISHED)
    body = model.inertias[model.getJointId("q_f1")]
    np.testing.assert_allclose(body.inertia, I_F1_PUBLISHED, atol=1e-12)


def test_published_urdf_inertia_check_flags_exactly_b_f1():
    problems = check_urdf_inertias(PUBLISHED)
    assert len(problems) == 1
    assert "'b_f1'" in problems[0]
    assert "triangle inequality" in problems[0]


@pytest.mark.parametrize("path", sorted(URDF_DIR.glob("*.urdf")), ids=lambda p: p.name)
def test_every_shipped_urdf_is_physically_valid_except_the_published_variant(path):
    # Principal moments positive (PD) and each no larger than the sum of the other two; checked
    # here with numpy on the parsed tensors, independently of vffasa.inertia.
    root = ET.parse(str(path)).getroot()
    bad = []
    for link in root.iter("link"):
        el = link.find("inertial/inertia")
        if el is None:
            continue
        c = {k: float(el.get(k, "0")) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
        tensor = np.array(
            [
                [c["ixx"], c["ixy"], c["ixz"]],
                [c["ixy"], c["iyy"], c["iyz"]],
                [c["ixz"], c["iyz"], c["izz"]],
            ]
        )
        if not np.any(tensor):
            continue
        lo, mid, hi = np.linalg.eigvalsh(tensor)
        if lo <= 0.0 or hi > lo + mid:
            bad.append(link.get("name"))
    assert bad == (["b_f1"] if path == PUBLISHED else [])
    assert check_urdf_inertias(path) == [] or path == PUBLISHED


def test_the_corrected_front_link_is_valid_and_shaped_like_the_rear_link():
    # Read as a x10 misprint, Izz sits between Ixx and Iyy like the rear link's (both links run
    # along x: Iyy ~ Izz >> Ixx), and the triangle inequality holds.
    lo, mid, hi = np.linalg.eigvalsh(I_F1)
    assert lo > 0.0 and hi < lo + mid
    assert I_F1[2, 2] / I_F1[1, 1] == pytest.approx(0.944, abs=1e-3)
    assert I_H1[2, 2] / I_H1[1, 1] == pytest.approx(0.976, abs=1e-3)
    lo, mid, hi = np.linalg.eigvalsh(I_F1_PUBLISHED)
    assert hi - (lo + mid) == pytest.approx(1.12661, abs=1e-4)  # the printed value's deficit


def test_loading_published_warns_once_naming_b_f1_and_corrected_does_not():
    with pytest.warns(PhysicalInertiaWarning, match="b_f1") as record:
        vffasa.robots.load("crocodile-published")
    messages = [str(w.message) for w in record if issubclass(w.category, PhysicalInertiaWarning)]
    assert len(messages) == 1
    with warnings.catch_warnings():
        warnings.simplefilter("error", PhysicalInertiaWarning)
        vffasa.robots.load("crocodile")
        vffasa.robots.load("crocodile-full")


def test_readings_differ_in_the_front_link_izz_only():
    corrected, published = (
        vffasa.robots.load("crocodile"),
        vffasa.robots.load("crocodile-published"),
    )
    jc, jp = (r.model.getJointId("q_f1") for r in (corrected, published))
    diff = published.model.inertias[jp].inertia - corrected.model.inertias[jc].inertia
    np.testing.assert_allclose(diff, np.diag([0.0, 0.0, 1.28845 - 0.128845]), atol=1e-12)
    assert corrected.mass == published.mass


# ---------------------------------------------------------------- the whole robot
def test_full_urdf_has_21_actuated_dof_and_28_6_kg(full_model):
    assert full_model.nv - 6 == N_ACTUATED
    names = {str(n) for n in full_model.names[2:]}
    expected = set(OTHER_JOINTS) | {f"{leg}_{j}" for leg in LEGS for j in LEG_JOINTS}
    assert names == expected
    assert all(full_model.joints[full_model.getJointId(n)].nv == 1 for n in names)
    assert pin.computeTotalMass(full_model) == pytest.approx(M_TOTAL, abs=1e-12)
    assert pytest.approx(M_TOTAL) == M_B + M_F1 + M_H1 + 4 * M_LEG


def test_full_urdf_link_masses(full_model):
    urdf = yourdfpy.URDF.load(str(FULL), build_scene_graph=False, load_meshes=False)

    def mass(link: str) -> float:
        inertial = urdf.link_map[link].inertial
        return 0.0 if inertial is None else float(inertial.mass)

    links = list(urdf.link_map)
    assert mass("b") == pytest.approx(M_B)
    assert mass("b_f1") + mass("head") == pytest.approx(M_F1)
    assert mass("b_h1") + mass("tail_pitch_link") + mass("tail") == pytest.approx(M_H1)
    for leg in LEGS:
        assert sum(mass(n) for n in links if n.startswith(f"{leg}_")) == pytest.approx(M_LEG)
        assert mass(f"{leg}_foot") == 0.0 and mass(f"{leg}_hip") == 0.0
    # Every body carried by a moving joint has a mass (MuJoCo refuses massless moving bodies).
    for j in range(1, full_model.njoints):
        assert full_model.inertias[j].mass > 0.0, full_model.names[j]


def test_full_urdf_mass_and_com_match_table_ii_plus_legs(full_model):
    mass, com = mass_and_com(full_model)
    hand_mass, hand_com = compose(table_ii_bodies() + [leg_mass_and_com(leg) for leg in LEGS])
    assert hand_mass == pytest.approx(M_TOTAL)
    assert mass == pytest.approx(hand_mass, abs=1e-12)
    np.testing.assert_allclose(com, hand_com, atol=1e-9)


def composite(model: pin.Model, root: str, children: tuple[str, ...]) -> pin.Inertia:
    """Inertia of a joint's body plus the bodies of the given descendant joints, at zero, in the
    root joint's frame (every joint frame is parallel at zero, so placements compose)."""
    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    root_id = model.getJointId(root)
    total = model.inertias[root_id].copy()
    for name in children:
        jid = model.getJointId(name)
        placement = data.oMi[root_id].actInv(data.oMi[jid])
        total = total + placement.act(model.inertias[jid])
    return total


def test_full_urdf_torso_composites_are_table_ii(full_model):
    base = full_model.inertias[full_model.getJointId("root_joint")]
    assert base.mass == pytest.approx(M_B, abs=1e-12)
    np.testing.assert_allclose(base.lever, COM_B, atol=1e-12)
    np.testing.assert_allclose(base.inertia, I_B, atol=1e-12)

    front = composite(full_model, "q_f1", ("head_pitch",))
    assert front.mass == pytest.approx(M_F1, abs=1e-12)
    np.testing.assert_allclose(front.lever, P_F1 - P_QF1 + COM_F1, atol=1e-12)
    np.testing.assert_allclose(front.inertia, I_F1, atol=1e-9)

    rear = composite(full_model, "q_h1", ("tail_pitch", "tail_yaw"))
    assert rear.mass == pytest.approx(M_H1, abs=1e-12)
    np.testing.assert_allclose(rear.lever, P_H1 - P_QH1 + COM_H1, atol=1e-12)
    np.testing.assert_allclose(rear.inertia, I_H1, atol=1e-9)


def test_full_urdf_inertias_are_physically_valid():
    assert check_urdf_inertias(FULL) == []


def test_full_urdf_feet_at_table_ii_stance(full_model):
    data = full_model.createData()
    pin.framesForwardKinematics(full_model, data, pin.neutral(full_model))
    for leg in LEGS:
        foot = data.oMf[full_model.getFrameId(f"{leg}_foot")]
        np.testing.assert_allclose(foot.translation, STANCE[leg], atol=1e-9)
        np.testing.assert_allclose(foot.rotation, np.eye(3), atol=1e-12)
        hip = data.oMf[full_model.getFrameId(f"{leg}_hip")]
        np.testing.assert_allclose(hip.translation, hip_position(leg), atol=1e-9)
    # Front feet ride on b_f1, hind feet on b_h1, as in the three-link model.
    for leg, link in (("rf", "q_f1"), ("lf", "q_f1"), ("rh", "q_h1"), ("lh", "q_h1")):
        jid = full_model.frames[full_model.getFrameId(f"{leg}_foot")].parentJoint
        assert full_model.getJointId(link) in full_model.supports[jid].tolist()


def test_torso_joints_match_the_three_link_model():
    def joints(path: Path) -> dict[str, ET.Element]:
        return {j.get("name"): j for j in ET.parse(str(path)).getroot().iter("joint")}

    torso, full = joints(TORSO), joints(FULL)
    for name in ("q_f1", "q_h1"):
        a, b = torso[name], full[name]
        assert a.get("type") == b.get("type") == "revolute"
        for tag in ("parent", "child", "origin", "axis", "limit", "dynamics"):
            assert a.find(tag).attrib == b.find(tag).attrib, (name, tag)
        assert float(b.find("dynamics").get("damping")) == 0.007


def test_every_joint_has_position_velocity_and_effort_limits():
    root = ET.parse(str(FULL)).getroot()
    moving = [j for j in root.iter("joint") if j.get("type") != "fixed"]
    assert len(moving) == N_ACTUATED
    for joint in moving:
        assert joint.get("type") == "revolute"
        limit = joint.find("limit")
        assert limit is not None, joint.get("name")
        lower, upper = float(limit.get("lower")), float(limit.get("upper"))
        assert lower < 0.0 < upper, joint.get("name")
        assert float(limit.get("effort")) > 0.0 and float(limit.get("velocity")) > 0.0


def test_legs_can_hold_the_robot(full_model):
    # Each foot carrying a third of the weight, with a friction-cone-edge tangential force
    # (mu = 0.5) in any horizontal direction, needs joint torques within the URDF effort limits.
    data = full_model.createData()
    q = pin.neutral(full_model)
    pin.computeJointJacobians(full_model, data, q)
    pin.framesForwardKinematics(full_model, data, q)
    fz = M_TOTAL * G / 3.0
    for leg in LEGS:
        jac = pin.getFrameJacobian(
            full_model, data, full_model.getFrameId(f"{leg}_foot"), pin.LOCAL_WORLD_ALIGNED
        )[:3]
        ids = [full_model.joints[full_model.getJointId(f"{leg}_{j}")].idx_v for j in LEG_JOINTS]
        effort = full_model.effortLimit[ids]
        for angle in np.linspace(0.0, 2 * np.pi, 16, endpoint=False):
            force = np.array([0.5 * fz * np.cos(angle), 0.5 * fz * np.sin(angle), fz])
            tau = jac[:, ids].T @ force
            assert np.all(np.abs(tau) < effort), (leg, tau, effort)


# ---------------------------------------------------------------- the lumped (reduced) model
def test_lumped_full_model_is_torso_plus_legs(full_robot):
    torso_mass, _ = mass_and_com(build(TORSO))
    assert full_robot.torso_joints == ("q_f1", "q_h1")
    assert full_robot.nv == 8
    assert full_robot.mass == pytest.approx(torso_mass + 4 * M_LEG, abs=1e-12)

    model = full_robot.model
    data = model.createData()
    com = pin.centerOfMass(model, data, pin.neutral(model))
    hand_mass, hand_com = compose(table_ii_bodies() + [leg_mass_and_com(leg) for leg in LEGS])
    assert full_robot.mass == pytest.approx(hand_mass, abs=1e-12)
    np.testing.assert_allclose(com, hand_com, atol=1e-9)


def test_lumped_bodies_are_table_ii_links_plus_their_legs(full_robot):
    model = full_robot.model
    for joint, link_origin, link, legs in (
        ("q_f1", P_QF1, (M_F1, P_F1 + COM_F1), ("rf", "lf")),
        ("q_h1", P_QH1, (M_H1, P_H1 + COM_H1), ("rh", "lh")),
    ):
        body = model.inertias[model.getJointId(joint)]
        mass, com = compose([link] + [leg_mass_and_com(leg) for leg in legs])
        assert body.mass == pytest.approx(mass, abs=1e-12)
        np.testing.assert_allclose(body.lever, com - link_origin, atol=1e-9)
    base = model.inertias[model.getJointId("root_joint")]
    assert base.mass == pytest.approx(M_B, abs=1e-12)
    np.testing.assert_allclose(base.lever, COM_B, atol=1e-12)


def test_lumped_full_model_feet_and_hips(full_robot):
    assert full_robot.foot_names == LEGS
    for foot in full_robot.feet:
        np.testing.assert_allclose(foot.nominal_position, STANCE[foot.name], atol=1e-9)
        assert foot.hip_frame == f"{foot.name}_hip"
    assert full_robot.standing_height == pytest.approx(0.2)
    assert full_robot.inertia_problems == ()


@pytest.mark.parametrize("path", sorted(URDF_DIR.glob("*.urdf")), ids=lambda p: p.name)
def test_mujoco_accepts_every_shipped_urdf_but_the_published_variant(path):
    # A second engine's own inertia check: MuJoCo's compiler refuses A + B < C.
    mujoco = pytest.importorskip("mujoco")
    if path == PUBLISHED:
        with pytest.raises(ValueError, match="A \\+ B >= C"):
            mujoco.MjModel.from_xml_path(str(path))
    else:
        model = mujoco.MjModel.from_xml_path(str(path))
        assert model.nbody > 1
