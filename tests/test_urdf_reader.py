"""The URDF reader (vffasa.urdf_reader) against Pinocchio's own URDF parser, and its errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from vffasa.errors import URDFError
from vffasa.urdf_reader import link_inertials, read_urdf

URDF_DIR = Path(__file__).resolve().parents[1] / "urdf"


@pytest.mark.parametrize("name", ["crocodile_torso.urdf", "crocodile.urdf"])
def test_link_inertials_match_pinocchio(name: str) -> None:
    path = URDF_DIR / name
    model = pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer())
    inertials = link_inertials(path)
    checked = 0
    for joint_id in range(1, model.njoints):
        # The body of a joint whose child link is the only one on it (no fixed-joint merge) and
        # whose frame is the link frame: Pinocchio's inertia is that link's own inertial.
        bodies = [f for f in model.frames if f.parentJoint == joint_id and f.type == pin.BODY]
        massive = [f for f in bodies if f.name in inertials and inertials[f.name].mass > 0.0]
        if len(massive) != 1 or not massive[0].placement.isIdentity():
            continue
        link = inertials[massive[0].name]
        inertia = model.inertias[joint_id]
        assert link.mass == pytest.approx(inertia.mass, rel=1e-12)
        np.testing.assert_allclose(link.com, inertia.lever, atol=1e-12)
        np.testing.assert_allclose(
            link.rotation @ link.inertia @ link.rotation.T, inertia.inertia, atol=1e-12
        )
        checked += 1
    assert checked >= 3  # base, front and rear links at least


def test_links_without_inertial_are_left_out_and_arrays_are_read_only() -> None:
    inertials = link_inertials(URDF_DIR / "crocodile_torso.urdf")
    assert "rf_foot" not in inertials and "b" in inertials
    with pytest.raises(ValueError):
        inertials["b"].com[0] = 1.0


def test_a_changed_file_is_read_again(tmp_path: Path) -> None:
    path = tmp_path / "r.urdf"
    text = "<robot name='r'><link name='a'><inertial><mass value='{m}'/>"
    text += "<inertia ixx='1' iyy='1' izz='1' ixy='0' ixz='0' iyz='0'/></inertial></link></robot>"
    path.write_text(text.format(m=1))
    assert link_inertials(path)["a"].mass == 1.0
    path.write_text(text.format(m=22))  # another size, so another cache key
    assert link_inertials(path)["a"].mass == 22.0


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("<robot name='r'><link name='a'>", "cannot read URDF"),  # yourdfpy alone would recover
        ("<svg/>", "root element is <svg>"),
        (
            "<robot name='r'><link name='a'><inertial><mass value='heavy'/></inertial></link>"
            "</robot>",
            "cannot parse URDF",
        ),
    ],
)
def test_bad_files_raise_urdf_error(tmp_path: Path, text: str, match: str) -> None:
    path = tmp_path / "bad.urdf"
    path.write_text(text)
    with pytest.raises(URDFError, match=match):
        link_inertials(path)
    with pytest.raises(URDFError, match="not found"):
        read_urdf(tmp_path / "missing.urdf")
