"""The FCL collision monitor on hand-built cases with known collisions and distances."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from flexirob_core.robot.collision import CollisionMonitor, obstacle_geometry


@dataclass
class Box:
    """A minimal obstacle (the scene module has the real one)."""

    name: str
    shape: str
    position: np.ndarray
    size: tuple
    yaw: float = 0.0

    def rotation(self) -> np.ndarray:
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


ZERO = np.zeros(7)  # arm straight up: link capsules along z, radius 0.07 at link 1-2


def test_sphere_at_known_distance_from_the_upright_arm(lwr):
    # Link 2's capsule (radius 0.07) spans z 0.3105..0.5105 on the z axis; a 0.05 m sphere
    # centred 0.30 m off the axis at z = 0.41 is 0.30 − 0.07 − 0.05 = 0.18 m from it.
    monitor = CollisionMonitor(lwr, [Box("ball", "sphere", np.array([0.30, 0.0, 0.41]), (0.05,))])
    report = monitor.check(ZERO)
    assert not report.in_collision
    assert report.min_distance == pytest.approx(0.18, abs=1e-6)
    assert report.closest_pair[1] == "ball"
    assert report.closest_pair[0] in {"lwr_link_1", "lwr_link_2", "lwr_link_3"}


def test_box_touching_the_forearm_reports_the_pair(lwr):
    # A box whose face is 0.05 m from the z axis at the height of link 4 (z 0.71..0.91).
    box = Box("wall", "box", np.array([0.15, 0.0, 0.80]), (0.2, 0.5, 0.05))
    report = CollisionMonitor(lwr, [box]).check(ZERO)
    assert report.in_collision
    assert ("lwr_link_4", "wall") in report.pairs
    assert report.min_distance == 0.0
    assert report.obstacles == {"wall"}


def test_capsule_covers_the_joint_housing(lwr):
    """A bare cylinder would miss a ball right above link 7's disc; the capsule cap does not."""
    ball = Box("ball", "sphere", np.array([0.0, 0.0, 1.178 + 0.02 + 0.03]), (0.02,))
    report = CollisionMonitor(lwr, [ball]).check(ZERO)
    assert ("lwr_link_7", "ball") in report.pairs


def test_rotated_obstacle(lwr):
    # A thin long box 0.2 m from the axis: rotated 90° about z, its long side points at the arm.
    slab = Box("slab", "box", np.array([0.30, 0.0, 0.6]), (0.05, 0.5, 0.05))
    monitor = CollisionMonitor(lwr, [slab])
    assert monitor.check(ZERO).min_distance == pytest.approx(0.30 - 0.025 - 0.065, abs=1e-6)
    slab.yaw = np.pi / 2
    assert CollisionMonitor(lwr, [slab]).check(ZERO).in_collision


def test_table_and_base(lwr):
    """The base stands on the table (ignored); an arm folded onto the table collides with it."""
    table = Box("table", "box", np.array([0.3, 0.0, -0.025]), (1.2, 1.6, 0.05))
    monitor = CollisionMonitor(lwr, [table])
    assert not monitor.check(ZERO).in_collision
    q = ZERO.copy()
    q[1], q[3] = -1.9, 1.2  # shoulder forward (A2 turns about -y), elbow folded down: the hand hits the table
    report = monitor.check(q)
    assert report.in_collision
    assert all(obstacle == "table" for _, obstacle in report.pairs)
    assert "lwr_link_0" not in report.links


def test_moving_the_arm_changes_the_result(lwr):
    ball = Box("ball", "sphere", np.array([0.0, 0.5, 0.7]), (0.05,))
    monitor = CollisionMonitor(lwr, [ball])
    assert not monitor.check(ZERO).in_collision
    q = ZERO.copy()
    q[0], q[1] = np.pi / 2, -np.pi / 4  # lean towards +y (A2 turns about -y)
    d_leaning = monitor.check(q).min_distance
    assert d_leaning < monitor.check(ZERO).min_distance


def test_no_obstacles(lwr):
    report = CollisionMonitor(lwr, []).check(ZERO)
    assert not report.in_collision and report.min_distance == float("inf")


def test_unknown_shape():
    with pytest.raises(ValueError, match="unknown obstacle shape 'cone'"):
        obstacle_geometry("cone", (1.0,))
