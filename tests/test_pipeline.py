"""Integration: the virtual tutor teaches through the physics, then train → evaluate → reproduce.

One scene is taught once per module (≈ 10 s) and shared by the tests.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from flexirob_core.cell.posture import constraint_satisfied
from flexirob_core.cell.scene import load_scene, scene_path
from flexirob_core.evaluation import pipeline
from flexirob_core.persistence.session import load_session, save_session
from flexirob_core.robot.model import RobotModel

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def taught_b():
    return pipeline.teach("B", seed=0)


def test_tutor_records_every_area_through_the_interaction_modes(taught_b):
    scene = load_scene(scene_path("B"))
    assert [a.name for a in taught_b.areas] == list(scene.training_areas)
    for area in taught_b.areas:
        assert 150 <= len(area) <= 300, (area.name, len(area))
    modes = [(e.from_mode, e.to_mode) for e in taught_b.events if e.kind == "mode"]
    per_area = [("holding", "gravity_compensation"), ("gravity_compensation", "impedance"), ("impedance", "holding")]
    assert modes == per_area * len(taught_b.areas)


def test_recorded_data_comes_out_of_the_physics_and_keeps_the_taught_posture(taught_b):
    robot = RobotModel.lwr()
    scene = load_scene(scene_path("B"))
    for area in taught_b.areas:
        # x is the forward kinematics of the measured q, and the hand was pushed (forces ≠ 0)
        fk = np.array([robot.fk_ee(q) for q in area.q])
        assert np.abs(fk - area.x).max() < 1e-9
        assert np.median(np.linalg.norm(area.force, axis=1)) > 1.0
        # the helix covers the area: the data's extent is most of the area box
        box = scene.area(area.name)
        assert np.all(area.x.max(0) - area.x.min(0) > 0.6 * (box.max - box.min))
        ok = [constraint_satisfied(robot, q, box.constraint) for q in area.q]
        assert np.mean(ok) > 0.95, (area.name, np.mean(ok))


@pytest.mark.parametrize("setup", ["A", "B", "C"])
def test_taught_robot_avoids_what_the_baseline_hits(setup, taught_b, tmp_path):
    """The issue's bar for A, B, C with the paper's reservoir: no collision of the taught robot in
    any area, the untaught baseline colliding in at least one, task error < 2 mm everywhere."""
    session = taught_b if setup == "B" else pipeline.teach(setup, seed=0)
    _, fit = pipeline.train(session, "reservoir", seed=0)
    assert fit.converged and fit.mse < 0.2
    result = pipeline.evaluate(session, seed=0)
    areas = result["areas"]
    assert [areas[a]["trajectories"] for a in ("left", "interpolation", "right")] == [25, 50, 25]
    for name, a in areas.items():
        assert a["error_mm_mean"] < 2.0, (setup, name, a)
        assert a["collisions"] == 0, (setup, name, a)
        assert a["stopped"] == 0, (setup, name, a)
    assert max(a["baseline_collisions"] for a in areas.values()) >= 5, (setup, areas)
    if setup == "B":  # the session carries it all through a file
        path = tmp_path / "b.session"
        save_session(session, path)
        back = load_session(path)
        assert back.evaluation["areas"] == json.loads(json.dumps(areas))
        x = session.areas[0].x[:5]
        assert pipeline.trained_learner(back).predict(x) == pytest.approx(pipeline.trained_learner(session).predict(x))
