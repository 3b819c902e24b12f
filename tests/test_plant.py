"""The physics plant under the torque control modes: gravity compensation, impedance, position."""

from __future__ import annotations

import time

import numpy as np
import pytest

from flexirob_core.cell.interaction_force import HandlePoint, SpringHandleGains, spring_force
from flexirob_core.errors import BackendError
from flexirob_core.robot.control_modes import GravityCompensation, ImpedanceMode, JointPositionMode
from flexirob_core.robot.model import RobotModel
from flexirob_core.robot.pybullet_plant import PybulletPlant


@pytest.fixture
def plant(lwr):
    p = PybulletPlant(lwr.spec, q0=lwr.home)
    yield p
    p.close()


def run(plant, robot, mode, seconds, force=None):
    """Step the plant under ``mode``; ``force(q, dq) -> (link, point, f)`` or None."""
    for _ in range(int(round(seconds / plant.dt))):
        s = plant.state()
        if force is not None:
            plant.apply_external_force(*force(s.q, s.dq))
        plant.step(mode.torque(robot, s.q, s.dq))
    return plant.state()


def test_gravity_compensation_holds_still_for_5_s(lwr, plant):
    x0 = lwr.fk_ee(lwr.home)
    s = run(plant, lwr, GravityCompensation(), 5.0)
    assert np.linalg.norm(lwr.fk_ee(s.q) - x0) < 1e-3
    assert s.t == pytest.approx(5.0)


@pytest.mark.parametrize("direction", [(1, 0, 0), (0, 1, 0), (0, 0, -1)])
def test_gravity_compensation_yields_to_a_constant_force(lwr, plant, direction):
    d = np.array(direction, float)
    x0 = lwr.fk_ee(lwr.home)
    push = lambda q, dq: ("lwr_flange", lwr.fk_ee(q), 10.0 * d)  # noqa: E731
    s = run(plant, lwr, GravityCompensation(), 0.3, push)
    moved = lwr.fk_ee(s.q) - x0
    assert moved @ d > 0.01  # moved more than 1 cm along the force
    # The arm's mobility is anisotropic, so the motion is not exactly along f, but within 60°.
    assert moved @ d > 0.5 * np.linalg.norm(moved)


def test_impedance_returns_to_set_point_and_keeps_elbow(lwr, plant):
    x0, e0 = lwr.fk_ee(lwr.home), lwr.elbow_position(lwr.home)
    mode = ImpedanceMode(x0=x0, q0=lwr.home.copy())
    push = lambda q, dq: ("lwr_flange", lwr.fk_ee(q), np.array([0.0, 20.0, 10.0]))  # noqa: E731
    s = run(plant, lwr, mode, 1.0, push)
    pushed = lwr.fk_ee(s.q) - x0
    assert np.linalg.norm(pushed) > 0.03  # soft at the hand: 22 N against 250 N/m ≈ 9 cm
    assert np.linalg.norm(lwr.elbow_position(s.q) - e0) < 0.5 * np.linalg.norm(pushed)
    s = run(plant, lwr, mode, 2.0)
    assert np.linalg.norm(lwr.fk_ee(s.q) - x0) < 1e-3
    assert np.linalg.norm(lwr.elbow_position(s.q) - e0) < 1e-3


def test_impedance_null_space_resists_an_elbow_push(lwr, plant):
    """A 30 N push on the elbow moves it less than 1 cm (the taught posture is kept); release restores it."""
    x0, e0 = lwr.fk_ee(lwr.home), lwr.elbow_position(lwr.home)
    mode = ImpedanceMode(x0=x0, q0=lwr.home.copy())
    push = lambda q, dq: ("lwr_link_4", lwr.elbow_position(q), np.array([0.0, 30.0, 0.0]))  # noqa: E731
    s = run(plant, lwr, mode, 1.0, push)
    elbow_moved = np.linalg.norm(lwr.elbow_position(s.q) - e0)
    assert 1e-5 < elbow_moved < 0.01
    s = run(plant, lwr, mode, 2.0)
    assert np.linalg.norm(lwr.elbow_position(s.q) - e0) < 2e-3


def test_joint_position_mode_tracks_a_step(lwr, plant):
    target = lwr.home + 0.1
    s = run(plant, lwr, JointPositionMode(q_cmd=target), 0.5)
    assert np.abs(s.q - target).max() < 1e-3


def test_force_at_an_arbitrary_point_of_a_link(lwr, plant):
    """A force at an offset point of link 3 makes the torque r × f: joint A3 turns."""
    handle = HandlePoint("lwr_link_3", (0.0, 0.1, 0.1))
    p0 = handle.position(lwr, lwr.home)
    push = lambda q, dq: ("lwr_link_3", handle.position(lwr, q), np.array([10.0, 0.0, 0.0]))  # noqa: E731
    s = run(plant, lwr, GravityCompensation(), 0.3, push)
    assert (handle.position(lwr, s.q) - p0)[0] > 0.005
    assert abs(s.q[2] - lwr.home[2]) > 0.01  # the lever arm turned A3


def test_spring_handle_force_is_capped():
    gains = SpringHandleGains(stiffness=300.0, damping=20.0, max_force=60.0)
    f = spring_force(np.array([1.0, 0, 0]), np.zeros(3), np.zeros(3), gains)
    assert np.linalg.norm(f) == pytest.approx(60.0)
    assert f[0] > 0
    f = spring_force(np.array([0.01, 0, 0]), np.zeros(3), np.array([0.0, 0.1, 0]), gains)
    assert f == pytest.approx([3.0, -2.0, 0.0])


def test_stepping_headless_vs_paced(lwr, monkeypatch):
    """Headless the plant never waits for the wall clock; paced it never runs ahead of it.

    (Counted, not timed against each other: on a loaded machine the headless run can take longer
    than the paced one.)"""
    from flexirob_core.robot import pacing

    waits: list[float] = []
    real_wait = pacing.WallClockPacer.wait
    monkeypatch.setattr(pacing.WallClockPacer, "wait", lambda self, t: (waits.append(t), real_wait(self, t))[1])
    fast = PybulletPlant(lwr.spec, q0=lwr.home)
    paced = PybulletPlant(lwr.spec, q0=lwr.home, realtime=True)
    mode = GravityCompensation()
    run(fast, lwr, mode, 0.2)
    assert waits == []  # headless: never paced
    t0 = time.perf_counter()
    run(paced, lwr, mode, 0.2)
    paced_wall = time.perf_counter() - t0
    assert paced_wall >= 0.2 - 2e-3  # pacing: never ahead of real time (a lower bound holds under any load)
    assert len(waits) == 200 and waits == sorted(waits)  # one wait per 1 ms step, in time order
    fast.close()
    paced.close()


def test_unknown_link_is_a_clear_error(plant):
    with pytest.raises(BackendError, match="unknown link 'nose'"):
        plant.apply_external_force("nose", np.zeros(3), np.zeros(3))


def test_second_robot_runs_in_the_plant():
    from flexirob_core.robot.model import iiwa_spec

    robot = RobotModel(iiwa_spec())
    p = PybulletPlant(robot.spec, q0=np.zeros(7))
    s = run(p, robot, GravityCompensation(), 1.0)
    assert np.abs(s.q).max() < 1e-3
    p.close()
