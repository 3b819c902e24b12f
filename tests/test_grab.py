"""Taking hold of the arm at any point of a link (WorkCell.attach_grab and the "grab" handle)."""

from __future__ import annotations

import numpy as np
import pytest

from flexirob_core.cell.interaction_force import HandlePoint
from flexirob_core.cell.workcell import GRAB, WorkCell
from flexirob_core.errors import CommandRefused
from flexirob_core.robot.kinematic_backend import KinematicBackend
from flexirob_core.robot.model import RobotModel
from flexirob_core.teaching.interaction_controller import Mode


@pytest.fixture()
def cell():
    robot = RobotModel.lwr()
    c = WorkCell(robot=robot, backend=KinematicBackend(robot))
    yield c
    c.close()


def _on_link(cell: WorkCell, link: str, offset) -> np.ndarray:
    return HandlePoint(link, tuple(offset)).position(cell.robot, cell.state.q)


def test_the_grab_attaches_where_pressed_and_its_pull_moves_the_arm(cell):
    p = _on_link(cell, "lwr_link_3", (0.07, 0.0, 0.05))  # on the surface of the upper arm
    offset = cell.attach_grab("lwr_link_3", p)
    np.testing.assert_allclose(offset, [0.07, 0.0, 0.05], atol=1e-12)
    np.testing.assert_allclose(cell.handle_position(GRAB), p, atol=1e-12)
    # A sideways pull (across the arm, which turns it about A1) puts the arm in gravity
    # compensation, and the point follows.
    target = p + np.array([0.0, 0.08, 0.0])
    cell.set_handle(GRAB, target)
    cell.run(1.5)
    assert cell.mode is Mode.GRAVITY_COMPENSATION
    assert np.linalg.norm(cell.handles[GRAB].force) > 0.0
    assert cell.handle_position(GRAB)[1] - p[1] > 0.02
    # Held: recording never starts while the grab pulls, even once the arm is still.
    cell.run(3.0)
    assert cell.mode is Mode.GRAVITY_COMPENSATION and cell.recorder.current is None


def test_bad_grabs_are_refused_with_the_reason(cell):
    with pytest.raises(CommandRefused, match="does not move"):
        cell.attach_grab("lwr_link_0", np.array([0.0, 0.0, 0.05]))
    with pytest.raises(ValueError, match="unknown link"):
        cell.attach_grab("no_such_link", np.zeros(3))
    with pytest.raises(ValueError, match="finite"):
        cell.attach_grab("lwr_link_3", np.array([np.nan, 0.0, 0.5]))
    with pytest.raises(ValueError, match="within"):
        cell.attach_grab("lwr_link_3", np.array([3.0, 0.0, 0.5]))  # not on the link
    p = _on_link(cell, "lwr_link_5", (0.0, 0.06, 0.0))
    cell.attach_grab("lwr_link_5", p)
    cell.set_handle(GRAB, p)
    with pytest.raises(CommandRefused, match="already held"):
        cell.attach_grab("lwr_link_3", _on_link(cell, "lwr_link_3", (0.0, 0.0, 0.0)))
