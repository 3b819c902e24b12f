"""The pinocchio robot model against pybullet's kinematics/dynamics and finite differences."""

from __future__ import annotations

import numpy as np
import pytest

from flexirob_core.errors import RobotModelError
from flexirob_core.robot.model import LWR_SPEC, RobotModel, RobotSpec, iiwa_spec
from flexirob_core.robot.pybullet_plant import PybulletPlant


@pytest.fixture(scope="module")
def plant(lwr):
    p = PybulletPlant(lwr.spec)
    yield p
    p.close()


def random_configs(robot: RobotModel, n: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).uniform(robot.q_min, robot.q_max, size=(n, robot.nq))


def test_published_kinematics(lwr):
    """Zero posture: A2 at 0.3105 m, A4 0.40 m above it, A6 0.39 m above that, flange +0.078 m."""
    q0 = np.zeros(7)
    assert lwr.shoulder_position(q0) == pytest.approx([0, 0, 0.3105], abs=1e-12)
    assert lwr.elbow_position(q0) == pytest.approx([0, 0, 0.7105], abs=1e-12)
    assert lwr.wrist_position(q0) == pytest.approx([0, 0, 1.1005], abs=1e-12)
    assert lwr.fk_ee(q0) == pytest.approx([0, 0, 1.1785], abs=1e-12)
    deg = np.degrees(lwr.q_max)
    assert deg == pytest.approx([170, 120, 170, 120, 170, 120, 170], abs=1e-3)
    assert np.all(lwr.q_min == -lwr.q_max)


def test_mass_is_plausible(lwr):
    total = sum(inertia.mass for inertia in lwr.model.inertias)
    assert 14.0 < total < 18.0
    segment_masses = [lwr.model.inertias[j].mass for j in range(1, 5)]
    assert all(2.0 <= m <= 2.7 for m in segment_masses)


def test_fk_every_link_matches_pybullet(lwr, plant):
    worst = 0.0
    for q in random_configs(lwr, 100):
        plant.reset(q)
        for name, (pos, rot) in lwr.link_poses(q).items():
            pb_pos, pb_rot = plant.link_frame(name)
            worst = max(worst, float(np.abs(pb_pos - pos).max()))
            assert np.abs(pb_rot - rot).max() < 1e-6, name
    assert worst < 1e-6


@pytest.mark.parametrize("which", ["ee", "elbow"])
def test_jacobian_matches_finite_differences(lwr, which):
    f = lwr.fk_ee if which == "ee" else lwr.elbow_position
    jac = lwr.jacobian_ee if which == "ee" else lwr.jacobian_elbow
    eps = 1e-6
    for q in random_configs(lwr, 20, seed=1):
        J_fd = np.column_stack([(f(q + eps * e) - f(q - eps * e)) / (2 * eps) for e in np.eye(7)])
        assert np.abs(jac(q) - J_fd).max() < 1e-7


def test_jacobian_with_tool_offset_matches_finite_differences():
    robot = RobotModel.lwr(tool_offset=np.array([0.02, -0.01, 0.15]))
    eps = 1e-6
    for q in random_configs(robot, 10, seed=2):
        J_fd = np.column_stack([(robot.fk_ee(q + eps * e) - robot.fk_ee(q - eps * e)) / (2 * eps) for e in np.eye(7)])
        assert np.abs(robot.jacobian_ee(q) - J_fd).max() < 1e-7


def test_gravity_matches_pybullet_inverse_dynamics(lwr, plant):
    zero = np.zeros(7)
    for q in random_configs(lwr, 50, seed=3):
        assert np.abs(plant.inverse_dynamics(q, zero, zero) - lwr.gravity(q)).max() < 1e-8
    # and the full inverse dynamics, for the position mode's computed torque
    rng = np.random.default_rng(4)
    for q in random_configs(lwr, 20, seed=5):
        dq, ddq = rng.normal(size=7), rng.normal(size=7)
        assert np.abs(plant.inverse_dynamics(q, dq, ddq) - lwr.rnea(q, dq, ddq)).max() < 1e-8


def test_gravity_by_hand_for_a_horizontal_arm(lwr):
    """A2 holding torque with the arm stretched along +x = −g Σ mᵢ rᵢ (hand computation).

    Masses and centre-of-mass distances from A2 are the URDF's (tools/make_lwr_urdf.py):
    link2 2.7 kg at 0.10 m, link3 2.5 at 0.30, link4 2.5 at 0.50, link5 1.8 at 0.695,
    link6 1.4 at 0.829, link7 0.3 at 0.878, flange 0.001 at 0.868.
    """
    q = np.zeros(7)
    q[1] = -np.pi / 2  # A2 turns about −y: q2 < 0 leans the arm forward, toward +x
    moment = 2.7 * 0.10 + 2.5 * 0.30 + 2.5 * 0.50 + 1.8 * 0.695 + 1.4 * 0.829 + 0.3 * 0.878 + 0.001 * 0.868
    # Gravity turns the outstretched arm about world +y, i.e. toward q2 < 0; holding it takes
    # the opposite torque, positive in A2's own sense.
    assert lwr.gravity(q)[1] == pytest.approx(9.81 * moment, rel=1e-6)
    assert lwr.gravity(q)[0] == pytest.approx(0.0, abs=1e-9)


def test_second_robot_loads():
    robot = RobotModel(iiwa_spec())
    assert robot.nq == 7
    q = np.zeros(7)
    assert robot.fk_ee(q)[2] > 1.0  # arm pointing up
    J_fd = np.column_stack([(robot.fk_ee(q + 1e-6 * e) - robot.fk_ee(q - 1e-6 * e)) / 2e-6 for e in np.eye(7)])
    assert np.abs(robot.jacobian_ee(q) - J_fd).max() < 1e-7


def test_missing_urdf_and_frame_are_clear_errors(tmp_path):
    with pytest.raises(RobotModelError, match="not found"):
        RobotModel(RobotSpec(tmp_path / "nope.urdf", "a", "b", "c", "d", (0,) * 7))
    spec = RobotSpec(LWR_SPEC.urdf, "no_such_frame", "lwr_link_4", "lwr_link_2", "lwr_link_6", LWR_SPEC.home)
    with pytest.raises(RobotModelError, match="no_such_frame"):
        RobotModel(spec)
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot><link")
    with pytest.raises(RobotModelError, match="cannot be loaded"):
        RobotModel(RobotSpec(bad, "a", "b", "c", "d", (0,) * 7))
