"""The façade's newcomer help on the real simulated arm (no browser): *Bring the hand* pulls the
hand into a box through its spring and leaves the posture to the person, a 2 cm drag moves the
hand about 2 cm (below the 8 N switching threshold), recording never starts touching or nearly
touching an obstacle (and says what touches what and which way to move), a recording's quality
figures restart after a discard, and the session's clock goes on across Reset robot."""

from __future__ import annotations

import numpy as np
import pytest

from app.panels.teach import hand_words
from app.teaching_app import AppError, TeachingApp
from flexirob_core.cell.posture import collision_free_start
from flexirob_core.cell.scene import load_scene, scene_from_text, scene_path
from flexirob_core.robot.collision import CollisionMonitor
from flexirob_core.robot.model import RobotModel
from tests.test_teaching_feedback import WIDE_LEFT, sim_wait, wait


def _wide_scene_text() -> str:
    """Scene A with its left box around the hand at the start posture (a small move records)."""
    text = scene_path("A").read_text()
    start, end = text.index("[areas.left]"), text.index("[areas.right]")
    right_and_interp = text[end:].replace("max = [0.47, 0.38, 0.55]", "max = [0.47, 0.30, 0.55]")
    return text[:start] + WIDE_LEFT + "\n" + right_and_interp


@pytest.mark.slow
def test_bring_the_hand_pulls_it_into_the_box_and_leaves_the_posture_to_the_person(tmp_path):
    a = TeachingApp("B", sessions_dir=tmp_path / "sessions").start()
    try:
        box = a.scene.training_areas["left"]
        s = a.status()
        assert not s["teaching"]["inside"] or s["teaching"]["area"] != "left"
        with pytest.raises(AppError, match="no area 'nowhere'"):
            a.bring_hand(1, "nowhere")
        a.bring_hand(1, "left")
        s = wait(a, lambda s: s["drag_owner"] == 1 and s["forces"]["hand"] > 0.5, 10, "the hand's spring to pull")
        assert s["forces"]["elbow"] == 0.0  # only the hand is pulled: the posture is the person's
        s = wait(a, lambda s: s["drag_owner"] is None, 40, "the guided pull to end")
        hand = np.array(s["hand"])
        assert box.contains(hand) and np.linalg.norm(hand - box.center) < 0.02
        assert "the hand is in the left box" in " ".join(s["messages"])
        # B's left area wants the elbow right; the pull leaves it up: the arm is held, nothing records,
        # and the panel says to shape the posture.
        assert not s["teaching"]["ok"]
        s = wait(a, lambda s: s["mode"] == "holding", 20, "holding: the posture is not yet the area's")
        sim_wait(a, 1.5)
        s = a.status()
        assert s["recording_area"] is None and "shape the posture" in s["teaching"]["why_not_recording"]
        assert "in the **left** area's box" in hand_words(s["teaching"], None)
        # The person's next move (the swivel slider) is theirs: the block goes.
        a.pull_swivel(1, -np.pi / 2)
        wait(a, lambda s: "shape the posture" not in (s["teaching"]["why_not_recording"] or ""), 10, "the block lifted")
    finally:
        a.close()


@pytest.mark.slow
def test_a_2_cm_drag_moves_the_hand_about_2_cm(tmp_path):
    wide = tmp_path / "wide.toml"
    wide.write_text(_wide_scene_text())
    a = TeachingApp(str(wide), sessions_dir=tmp_path / "sessions").start()
    try:
        p0 = a.handle_position("hand")
        a.drag_start(1, "hand")
        a.drag_to(1, "hand", p0 + [0.0, 0.02, 0.0])  # 300 N/m × 2 cm = 6 N < f_on = 8 N
        s = wait(a, lambda s: s["mode"] == "gravity_compensation", 10, "gravity compensation from a small drag")
        assert s["forces"]["hand"] < 8.0
        wait(a, lambda s: abs(s["hand"][1] - (p0[1] + 0.02)) < 0.005, 20, "the hand to follow 2 cm")
        a.drag_end(1, "hand")
        s = wait(a, lambda s: s["mode"] == "impedance", 30, "recording after letting go")
        moved = np.array(s["hand"]) - p0
        assert abs(moved[1] - 0.02) < 0.006 and abs(moved[0]) < 0.006 and abs(moved[2]) < 0.006
    finally:
        a.close()


def _scene_with_lid(gap: float) -> str:
    """The wide scene with a thin lid over the arm's start posture, ``gap`` m above the arm."""
    text = _wide_scene_text()
    scene = scene_from_text(text, "<wide>")
    robot = RobotModel.lwr()
    q, _ = collision_free_start(robot, scene)
    elbow = robot.elbow_position(q)
    probe = CollisionMonitor(robot, [_Box("lid", elbow + [0.0, 0.0, 0.5])])
    d = probe.check(q).min_distance  # from the arm to a lid 0.5 m above the elbow
    lid_z = elbow[2] + 0.5 - (d - gap)
    lid = f"""
[[obstacles]]
name = "lid"
shape = "box"
position = [{elbow[0]:.6f}, {elbow[1]:.6f}, {lid_z:.6f}]
size = [0.20, 0.20, 0.02]
"""
    return text.replace("[areas.left]", lid + "\n[areas.left]", 1)


class _Box:
    def __init__(self, name: str, position) -> None:
        self.name, self.shape, self.position, self.size = name, "box", np.asarray(position, float), (0.20, 0.20, 0.02)

    def rotation(self) -> np.ndarray:
        return np.eye(3)


@pytest.mark.slow
def test_recording_never_starts_nearly_touching_and_says_which_way_to_move(tmp_path):
    path = tmp_path / "lid.toml"
    path.write_text(_scene_with_lid(0.0015))  # 1.5 mm above the arm at its start
    assert load_scene(path).obstacles[-1].name == "lid"
    a = TeachingApp(str(path), sessions_dir=tmp_path / "sessions").start()
    try:
        p0 = a.handle_position("hand")
        a.drag_start(1, "hand")
        a.drag_to(1, "hand", p0 + [0.0, 0.0, 0.001])  # a nudge: the arm stays under the lid
        wait(a, lambda s: s["mode"] == "gravity_compensation", 10, "gravity compensation")
        a.drag_to(1, "hand", p0)
        a.drag_end(1, "hand")
        s = wait(a, lambda s: s["mode"] == "holding", 30, "holding, not recording: the lid is within a few mm")
        why = s["teaching"]["why_not_recording"]
        assert s["recording_area"] is None and s["areas"] == []
        assert "the lid" in why and "mm from the lid" in why and "down" in why, why
        # Moving the elbow down (the shoulder slider, A2, whichever way lowers the elbow), away
        # from the lid, and letting go records.
        robot, q = RobotModel.lwr(), np.array(a.status()["q"])
        e0 = a.handle_position("elbow")
        step = 0.2 if robot.elbow_position(q + 0.2 * np.eye(7)[1])[2] < e0[2] else -0.2
        a.pull_joint(1, 1, q[1] + step)
        wait(a, lambda s: s["elbow"][2] < e0[2] - 0.02, 20, "the elbow to come down")
        s = wait(a, lambda s: s["mode"] == "impedance", 40, "recording once clear of the lid")
        assert "lid" not in (s["teaching"]["why_not_recording"] or "")
    finally:
        a.close()


@pytest.mark.slow
def test_quality_restarts_after_a_discard_and_the_clock_goes_on_across_reset(tmp_path):
    wide = tmp_path / "wide.toml"
    wide.write_text(_wide_scene_text())
    a = TeachingApp(str(wide), sessions_dir=tmp_path / "sessions").start()
    try:

        def record(dz: float) -> dict:
            a.drag_start(1, "hand")
            a.drag_to(1, "hand", a.handle_position("hand") + [0.0, 0.0, dz])
            wait(a, lambda s: s["mode"] == "gravity_compensation", 10, "gravity compensation")
            a.drag_end(1, "hand")
            return wait(a, lambda s: s["mode"] == "impedance", 30, "recording")

        record(0.03)
        a.drag_start(1, "hand")  # wiggle: samples that meet the posture
        for k in range(6):
            a.drag_to(1, "hand", a.handle_position("hand") + [0.0, 0.01 * (-1) ** k, 0.0])
            sim_wait(a, 0.3)
        a.drag_end(1, "hand")
        s = wait(a, lambda s: s["teaching"]["meets"] >= 2, 20, "samples checked")
        assert s["teaching"]["meets"] <= s["sample_count"]
        a.discard()  # the open area: the same name comes back at the next recording
        s = record(-0.03)
        s = wait(a, lambda s: s["sample_count"] >= 1, 20, "the new recording's first sample")
        assert s["teaching"]["meets"] <= s["sample_count"], s["teaching"]  # never more than 100 %
        assert "100 %" in a.area_summary() or "0 %" in a.area_summary()
        t_before = a.status()["t"]
        a.finish_area()
        last_sample = float(a.session().areas[-1].t[-1])
        a.reset()
        s = a.status()
        assert s["t"] >= t_before, "Reset robot must not restart the session's clock"
        record(0.03)
        wait(a, lambda s: s["sample_count"] >= 1, 20, "a sample after the reset")
        a.finish_area()
        areas = a.session().areas
        assert float(areas[-1].t[0]) > last_sample  # samples keep increasing across the reset
        times = [e.t for e in a.session().events]
        assert times == sorted(times)
    finally:
        a.close()
