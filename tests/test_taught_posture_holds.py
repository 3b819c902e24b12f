"""Issue 23, item 5: after executing a drawn path through a taught area, the posture the panel
checks is the one that was taught there.

The virtual tutor teaches B and D; the default learner trains as the browser tool trains it
(the reservoir from ``TOOL_START``); the arm starts where the tutor left it (the right area)
and executes, as the pad's *Execute* does, the approach from the hand plus a stroke drawn
around each area's section on the default vertical plane at the default speed. At every 12 ms
cycle with the hand in the area's box the posture is judged twice:

* by the panel's check — :func:`~flexirob_core.cell.posture.posture_check` on the plant's q,
  what ``TeachingApp._teaching_status`` shows as ✓/✗;
* independently, by the constraint's geometric definition (docs/scenes.md) on pybullet's own
  link frames (not pinocchio's FK, not ``posture.py``): the elbow's (A4 centre) offset from the
  shoulder (A2)–wrist (A6) line lies within 60° of +y for "left", of −y for "right", and the
  elbow's height under ``elbow_z_max``.

A learner that never saw the left area (its samples all flagged, so none trained on) is the
negative control: the same path in D's left area must fail both checks.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from app.drawing import SPEED_DEFAULT, DrawingSettings, stroke_task_path
from flexirob_core.cell.posture import posture_check
from flexirob_core.cell.scene import PostureConstraint, Scene
from flexirob_core.cell.workcell import WorkCell
from flexirob_core.evaluation import pipeline
from flexirob_core.execution.executor import Executor
from flexirob_core.learning.training_worker import TOOL_START

pytestmark = pytest.mark.slow

COS_60 = 0.5  # the sectors' half-width (docs/scenes.md)


@pytest.fixture(scope="module")
def taught():
    """Per scene: (scene, the tutor's session, the default learner trained on it)."""
    out = {}
    for name in ("B", "D"):
        session = pipeline.teach(name, seed=0)
        learner, _ = pipeline.train(session, "reservoir", seed=0, **TOOL_START["reservoir"])
        out[name] = (pipeline.scene_from_session(session), session, learner)
    return out


def _geometric_ok(plant, constraint: PostureConstraint) -> bool:
    """The constraint's definition on pybullet's link frames (module docstring)."""
    s, e, w = (plant.link_frame(f"lwr_link_{i}")[0] for i in (2, 4, 6))
    d = (w - s) / np.linalg.norm(w - s)
    o = (e - s) - ((e - s) @ d) * d
    n = np.linalg.norm(o)
    side = {"left": o[1], "right": -o[1], "up": o[2], "down": -o[2]}
    if constraint.elbow is not None and not (n >= 0.01 and side[constraint.elbow] > COS_60 * n):
        return False
    if constraint.elbow_z_max is not None and e[2] > constraint.elbow_z_max:
        return False
    return constraint.elbow_z_min is None or e[2] >= constraint.elbow_z_min


def _loop_around(scene: Scene, area_name: str, settings: DrawingSettings) -> np.ndarray:
    """A stroke (uv in [0, 1]², as the pad sends it) around the area's section on the default
    vertical plane, 2 cm inside the box, drawn from its inner (interpolation-side) edge."""
    settings.bind(scene)
    frame = settings.frames["vertical"]
    area = scene.area(area_name)
    x = settings.offsets["vertical"]
    assert area.min[0] < x < area.max[0], "the default plane must cut the area's box"
    (y0, z0), (y1, z1) = area.min[1:] + 0.02, area.max[1:] - 0.02
    inner, outer = (y0, y1) if area.center[1] > 0 else (y1, y0)
    corners = [(inner, z0), (outer, z0), (outer, z1), (inner, z1), (inner, z0)]
    pts = np.concatenate([np.linspace(p, q, 20, endpoint=False) for p, q in itertools.pairwise(corners)])
    world = np.column_stack([np.full(len(pts), x), pts])
    ab = frame.to_plane(world)[:, :2]
    a0, a1, b0, b1 = frame.window
    return np.column_stack([(ab[:, 0] - a0) / (a1 - a0), (ab[:, 1] - b0) / (b1 - b0)])


def _execute_through(scene: Scene, learner, q_start: np.ndarray, area_name: str) -> dict:
    """Execute the pad's path (approach + loop) from q_start; judge the posture in the box."""
    settings = DrawingSettings()
    uv = _loop_around(scene, area_name, settings)
    area = scene.area(area_name)
    cell = WorkCell(scene, q0=q_start)
    try:
        cell.run(0.1)
        path = stroke_task_path(settings.drawing_plane("vertical"), uv, SPEED_DEFAULT, cell.handle_position("hand"))
        executor = Executor(cell, posture=learner.predict_one, reset_posture=learner.reset)
        executor.start(path)
        panel, geometric, problems = [], [], set()
        while executor.active:
            cell.step(cell.CYCLE_STEPS)
            check = posture_check(cell.robot, scene, cell.state.q)
            if check.inside and check.area == area_name:
                panel.append(check.satisfied)
                geometric.append(_geometric_ok(cell.backend, area.constraint))
                problems.update(check.problems)
        assert executor.result is not None and executor.result.completed, executor.result
        cell.run(1.0)  # the arm held where the path ended: what the panel shows afterwards
        after = posture_check(cell.robot, scene, cell.state.q)
        return {
            "panel": np.array(panel),
            "geometric": np.array(geometric),
            "problems": problems,
            "after": after,
            "after_geometric": _geometric_ok(cell.backend, area.constraint),
        }
    finally:
        cell.close()


@pytest.mark.parametrize("scene_name", ["B", "D"])
@pytest.mark.parametrize("area_name", ["left", "right"])
def test_the_taught_posture_holds_where_it_was_taught(taught, scene_name, area_name):
    scene, session, learner = taught[scene_name]
    q_start = session.areas[-1].q[-1]  # where the tutor left the arm
    run = _execute_through(scene, learner, q_start, area_name)
    assert len(run["panel"]) > 100, "the path must spend time in the box"
    # The panel and the geometric definition agree cycle by cycle ...
    assert np.array_equal(run["panel"], run["geometric"])
    # ... and both say the taught posture holds in the box, during the path and after it.
    assert run["panel"].all(), (scene_name, area_name, run["problems"])
    assert run["after"].area == area_name and run["after"].inside
    assert run["after"].satisfied and run["after_geometric"], run["after"].problems


def test_a_posture_that_was_not_learned_fails_both_checks(taught):
    """The negative control: trained on D's right area only, the arm keeps the right posture in
    the left area, and the panel says so (the issue's "the elbow is right …, not left")."""
    scene, session, _ = taught["D"]
    right_only = type(session)(
        scene_name=session.scene_name,
        scene_text=session.scene_text,
        robot=session.robot,
        areas=[a for a in session.areas if a.name == "right"],
    )
    learner, _ = pipeline.train(right_only, "reservoir", seed=0, **TOOL_START["reservoir"])
    run = _execute_through(scene, learner, session.areas[-1].q[-1], "left")
    assert len(run["panel"]) > 100
    assert np.array_equal(run["panel"], run["geometric"])
    assert np.mean(run["panel"]) < 0.1
    assert not run["after"].satisfied and not run["after_geometric"]
    assert any("right" in p and p.endswith("not left") for p in run["after"].problems), run["after"].problems
