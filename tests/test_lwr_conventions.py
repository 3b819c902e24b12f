"""Our LWR IV against the public LWR IV descriptions (CentroEPiaggio/kuka-lwr, kuka-isir/rtt_lwr).

``tests/data/lwr_public_fk.json`` holds A4-centre and flange positions that
``tools/lwr_public_fk.py`` computed by hand-written homogeneous transforms from those
descriptions' joint origins and axes (provenance in the file); here pinocchio's FK of our URDF
must give the same points to 1e-9 m, and the joint signs must be theirs.
"""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from flexirob_core.robot.joint_convention import LEGACY_SIGNS, legacy_to_public
from flexirob_core.robot.model import LWR_HOME, RobotModel

DATA = json.loads((Path(__file__).parent / "data" / "lwr_public_fk.json").read_text())


@pytest.fixture(scope="module")
def lwr() -> RobotModel:
    return RobotModel.lwr()


def test_the_reference_names_its_sources():
    repos = {s["repo"]: s for s in DATA["sources"]}
    assert set(repos) == {"CentroEPiaggio/kuka-lwr", "kuka-isir/rtt_lwr"}
    assert all(len(s["commit"]) == 40 and s["path"].endswith(".xacro") for s in repos.values())
    assert len(DATA["cases"]) >= 25


@pytest.mark.parametrize("case", DATA["cases"], ids=[c["name"] for c in DATA["cases"]])
def test_fk_equals_the_public_descriptions(lwr, case):
    q = np.array(case["q"])
    assert np.abs(lwr.elbow_position(q) - case["a4"]).max() < 1e-9
    assert np.abs(lwr.fk_ee(q) - case["flange"]).max() < 1e-9


def test_axes_and_limits_are_the_public_ones(lwr):
    """Zero pose: A1 +z, A2 −y, A3 +z, A4 +y, A5 +z, A6 −y, A7 +z; limits ±170/±120°."""
    root = ET.parse(lwr.spec.urdf).getroot()
    axes = [j.find("axis").get("xyz") for j in root.iter("joint") if j.get("type") == "revolute"]
    assert axes == ["0 0 1", "0 -1 0", "0 0 1", "0 1 0", "0 0 1", "0 -1 0", "0 0 1"]
    assert axes == [" ".join(str(v) for v in j["axis"]) for j in DATA["sources"][0]["joints"]]
    assert np.degrees(lwr.q_max) == pytest.approx(DATA["limits_deg"], abs=1e-4)
    assert np.array_equal(lwr.q_min, -lwr.q_max)


def test_signs_of_a2_a4_a6_from_the_zero_pose(lwr):
    """What the public descriptions imply: from the upright zero pose, +q2 leans the arm back
    (flange toward −x), +q4 bends the forearm forward (+x), +q6 bends the hand back (−x)."""
    x0 = lwr.fk_ee(np.zeros(7))
    for j, sign in ((1, -1.0), (3, +1.0), (5, -1.0)):
        q = np.zeros(7)
        q[j] = 0.1
        dx = lwr.fk_ee(q) - x0
        assert np.sign(dx[0]) == sign and abs(dx[1]) < 1e-12, (j, dx)


def test_home_is_elbow_up_with_the_hand_forward(lwr):
    x, e = lwr.fk_ee(LWR_HOME), lwr.elbow_position(LWR_HOME)
    assert x == pytest.approx([0.5826, 0.0, 0.4957], abs=1e-4)
    assert e[0] > 0.1 and e[2] > lwr.shoulder_position(LWR_HOME)[2]  # elbow forward and above the shoulder


def test_legacy_postures_convert_to_the_same_physical_posture(lwr):
    """A posture of the legacy convention (A2, A6 about +y), put through S = diag(1,−1,1,1,1,−1,1),
    puts every link where the legacy URDF put it (the base → A2 offset aside: 0.31 → 0.3105 m)."""
    legacy_home = np.array([0.0, 0.5, 0.0, 1.3, 0.0, 1.2, 0.0])
    assert np.array_equal(legacy_to_public(legacy_home), LWR_HOME)
    assert np.array_equal(legacy_to_public(legacy_to_public(LWR_HOME)), LWR_HOME)
    assert np.array_equal(LEGACY_SIGNS, [1, -1, 1, 1, 1, -1, 1])
    rng = np.random.default_rng(3)
    for q_legacy in rng.uniform(lwr.q_min, lwr.q_max, (5, 7)):
        q = legacy_to_public(q_legacy)
        # The legacy chain by hand: every axis +y/+z, A2 at 0.31 m; shifted by the 0.5 mm.
        t = np.eye(4)
        for dz, ax, qi in zip((0.11, 0.2, 0.2, 0.2, 0.2, 0.19, 0.078), "zyzyzyz", q_legacy, strict=True):
            c, s = np.cos(qi), np.sin(qi)
            r = (
                np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
                if ax == "z"
                else np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
            )
            step = np.eye(4)
            step[2, 3], step[:3, :3] = dz, r
            t = t @ step
        shift = np.array([0.0, 0.0, 0.0005])  # along A1's axis, which stays vertical
        assert np.abs(lwr.fk_ee(q) - (t[:3, 3] + shift)).max() < 1e-9
        assert np.abs(lwr.link_poses(q)["lwr_link_7"][1] - t[:3, :3]).max() < 1e-12


def test_convention_helper_refuses_other_shapes():
    from flexirob_core.errors import JointConventionError

    with pytest.raises(JointConventionError, match="no last axis of 7 joints"):
        legacy_to_public(np.zeros((3, 6)))
