"""The kinematic preview of a path (flexirob_core.execution.preview): a path through an
obstacle is predicted colliding, one around it is not, a stretch out of reach is flagged, and
the prediction agrees with the executed run on the simulated robot."""

from __future__ import annotations

import numpy as np
import pytest

from flexirob_core.cell.scene import load_scene, scene_path
from flexirob_core.execution.preview import Previewer, PreviewResult
from flexirob_core.execution.trajectory import Path
from flexirob_core.robot.model import RobotModel


@pytest.fixture(scope="module")
def setup():
    scene = load_scene(scene_path("A"))
    robot = RobotModel.lwr()
    return scene, robot, Previewer(robot, scene.collision_objects)


def _home(robot):
    q = robot.home.copy()
    return q, (lambda x: q)  # the untaught posture source (SPEC §6 baseline)


def test_path_through_an_obstacle_is_predicted_colliding(setup):
    scene, robot, pv = setup
    q, posture = _home(robot)
    crate = next(o for o in scene.obstacles if o.name == "crate_left")
    top = float(crate.position[2] + crate.size[2] / 2)
    # A horizontal pass through the crate, below its top.
    a, b = [0.19, 0.30, top - 0.12], [0.19, -0.0, top - 0.12]
    path = Path(np.array([robot.fk_ee(q), a, b]), v_max=0.3)
    res = pv.preview(path, q, posture)
    assert res.colliding.any()
    assert any(obstacle == "crate_left" for _, obstacle in res.collision_pairs)
    assert 0.0 < res.colliding_fraction < 1.0
    assert len(res.colliding) == len(path.points) - 1


def test_path_around_the_obstacle_is_clear(setup):
    _scene, robot, pv = setup
    q, posture = _home(robot)
    path = Path(np.array([robot.fk_ee(q), [0.40, 0.25, 0.50], [0.40, -0.25, 0.50]]), v_max=0.3)
    res = pv.preview(path, q, posture)
    assert not res.colliding.any() and res.colliding_fraction == 0.0
    assert res.executable and res.cycle_errors.max() < 0.01
    assert res.seconds < res.duration  # faster than real time even on a busy machine


def test_stretch_out_of_reach_is_flagged_unreachable(setup):
    _scene, robot, pv = setup
    q, posture = _home(robot)
    pts = np.array([robot.fk_ee(q), [0.40, 0.0, 0.50], [0.60, 0.0, 0.50], [0.95, 0.0, 0.50]])
    res = pv.preview(Path(pts, v_max=0.3), q, posture)
    assert not res.executable
    assert res.unreachable[-1]  # the stretch to x = 0.95 m (beyond 0.85 m from the shoulder)
    assert not res.unreachable[:2].any()  # the reachable stretches are not flagged


def _through_the_crate(robot):
    """A pass along y through crate_left below its top (x = 0.19 m, z = 0.33 m), left to right."""
    return np.array([0.19, 0.30, 0.33]), np.array([0.19, 0.0, 0.33])


def test_an_approach_through_an_obstacle_is_its_own_colliding_stretch(setup):
    """The approach (hand → stroke start) collides, the stroke does not: the verdicts and the
    contact shares say so, checked against which cycles' x_des lie on the approach (x = 0.19 m)."""
    _scene, robot, pv = setup
    home = robot.home.copy()
    p0, p1 = _through_the_crate(robot)
    stroke = np.array([[0.40, 0.0, 0.50], [0.40, 0.25, 0.50], [0.40, -0.25, 0.50]])
    q0 = pv.controller.solve(p0, home, home)
    path = Path(np.vstack([p0, p1, stroke]), v_max=0.3)
    res = pv.preview(path, q0, lambda x: home, approach=2)  # p0 → p1 → the stroke's first point
    approach, drawn = res.stretches
    assert (approach.kind, approach.segments, drawn.kind, drawn.segments) == ("approach", (0, 2), "stroke", (2, 4))
    assert approach.colliding and not drawn.colliding
    assert any(obstacle == "crate_left" for _, obstacle in approach.pairs) and not drawn.pairs
    # Independently: the cycles whose x_des is still on the approach are those with x ≤ 0.19 m
    # (the stroke runs at x > 0.19 m from its first point on).
    cycle = pv.controller.gains.cycle_s
    x_des = np.array([path.sample(k * cycle)[0] for k in range(len(res.cycle_colliding))])
    on = x_des[:, 0] < 0.19 + 1e-9
    n = len(on)
    assert approach.colliding_fraction == pytest.approx(np.count_nonzero(res.cycle_colliding & on) / n)
    assert approach.colliding_fraction == pytest.approx(res.colliding_fraction) and res.colliding_fraction > 0
    assert drawn.colliding_fraction == 0.0 and not res.cycle_colliding[~on].any()
    assert approach.length == pytest.approx(np.linalg.norm(p1 - p0) + np.linalg.norm(stroke[0] - p1))


def test_a_stroke_through_an_obstacle_after_a_clear_approach(setup):
    _scene, robot, pv = setup
    q, posture = _home(robot)
    p0, p1 = _through_the_crate(robot)
    res = pv.preview(Path(np.array([robot.fk_ee(q), p0, p1]), v_max=0.3), q, posture, approach=1)
    approach, drawn = res.stretches
    assert not approach.colliding and approach.colliding_fraction == 0.0 and not approach.pairs
    assert drawn.colliding and res.colliding_fraction > 0
    assert drawn.colliding_fraction == pytest.approx(res.colliding_fraction)
    assert res.colliding[1] and not res.colliding[0]


def test_a_path_without_approach_is_one_stroke(setup):
    _scene, robot, pv = setup
    q, posture = _home(robot)
    res = pv.preview(Path(np.array([robot.fk_ee(q), [0.40, 0.25, 0.50], [0.40, -0.25, 0.50]]), v_max=0.3), q, posture)
    assert [(s.kind, s.segments) for s in res.stretches] == [("stroke", (0, 2))]


def test_too_long_a_path_is_refused_before_running(setup):
    _scene, robot, pv = setup
    q, posture = _home(robot)
    with pytest.raises(ValueError, match="preview covers at most"):
        pv.preview(Path(np.array([[0.4, 0.3, 0.5], [0.4, -0.3, 0.5]]), v_max=0.001), q, posture)


@pytest.mark.slow
def test_prediction_agrees_with_the_executed_run(setup):
    from flexirob_core.cell.workcell import WorkCell
    from flexirob_core.execution.executor import Executor

    scene, robot, pv = setup
    cell = WorkCell(scene)
    try:
        posture = lambda x: robot.home  # noqa: E731
        for pts, collides in (
            ([[0.40, 0.25, 0.50], [0.40, -0.25, 0.50]], False),
            ([[0.19, 0.30, 0.33], [0.19, 0.0, 0.33]], True),
        ):
            path = Path(np.vstack([cell.robot.fk_ee(cell.state.q), pts]), v_max=0.3)
            predicted = pv.preview(path, cell.state.q, posture)
            actual = Executor(cell, posture=posture).run(path)
            assert predicted.colliding.any() == collides == actual.collided
            if collides:
                frac = actual.collision_cycles / actual.cycles
                assert abs(predicted.colliding_fraction - frac) < 0.25
    finally:
        cell.close()


def test_executable_follows_the_executors_refuse_and_abort_rules(setup):
    """Grey stretches followed 10–50 mm off do not block; out of reach or > 50 mm does."""
    _scene, robot, pv = setup
    q, posture = _home(robot)
    path = Path(np.array([robot.fk_ee(q), [0.40, 0.25, 0.50], [0.40, -0.25, 0.50]]), v_max=0.3)
    res = pv.preview(path, q, posture)
    n = len(res.unreachable)
    inexact = PreviewResult(
        points=res.points,
        colliding=res.colliding,
        unreachable=np.ones(n, bool),
        cycle_errors=np.full(5, 0.03),
        cycle_colliding=np.zeros(5, bool),
        out_of_reach=np.zeros(n, bool),
    )
    assert inexact.executable and inexact.max_error == pytest.approx(0.03)
    aborting = PreviewResult(**{**inexact.__dict__, "cycle_errors": np.array([0.01, 0.06])})
    assert not aborting.executable
    refused = PreviewResult(**{**inexact.__dict__, "out_of_reach": np.eye(1, n, 0, dtype=bool)[0]})
    assert not refused.executable
