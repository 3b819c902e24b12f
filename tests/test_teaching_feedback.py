"""The façade's teaching rules without a browser, on the real simulated arm: a held handle never
records, a watching tab's move never starts an area, sliders move the arm through the springs and
the modes (never by setting joints), Discard → Undo brings the area back, the live feedback, and
the start posture of a scene whose home collides (B)."""

from __future__ import annotations

import time

import numpy as np
import pytest

from app.teaching_app import AppError, TeachingApp
from flexirob_core.cell.scene import scene_path


def wait(app: TeachingApp, predicate, timeout: float, what: str) -> dict:
    deadline = time.monotonic() + timeout
    while True:
        s = app.status()
        if predicate(s):
            return s
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}: mode {s['mode']}, teaching {s['teaching']}")
        time.sleep(0.05)


def sim_wait(app: TeachingApp, seconds: float) -> None:
    """Wait ``seconds`` of simulated time (the simulation may run slower than real time)."""
    t0 = app.status()["t"]
    wait(app, lambda s: s["t"] >= t0 + seconds, 30 + 10 * seconds, f"{seconds} simulated s")


#: Scene A with its left box around the hand at the start posture (so that a small move records).
WIDE_LEFT = """
[areas.left]
min = [0.38, -0.25, 0.25]
max = [0.78, 0.35, 0.70]
[areas.left.constraint]
elbow = "up"
"""


@pytest.fixture
def app(tmp_path):
    text = scene_path("A").read_text()
    start, end = text.index("[areas.left]"), text.index("[areas.right]")
    right_and_interp = text[end:].replace("max = [0.47, 0.38, 0.55]", "max = [0.47, 0.30, 0.55]")
    wide = tmp_path / "wide.toml"
    wide.write_text(text[:start] + WIDE_LEFT + "\n" + right_and_interp)
    a = TeachingApp(str(wide), sessions_dir=tmp_path / "sessions", max_epochs=5).start()
    yield a
    a.close()


def test_recording_starts_only_with_the_hand_in_a_box(tmp_path):
    a = TeachingApp("A", sessions_dir=tmp_path / "sessions").start()
    try:
        a.drag_start(1, "hand")
        a.drag_to(1, "hand", a.handle_position("hand") + [0.0, 0.0, 0.05])
        wait(a, lambda s: s["mode"] == "gravity_compensation", 20, "gravity compensation")
        a.drag_end(1, "hand")
        s = wait(a, lambda s: s["mode"] == "holding", 30, "holding: a pause outside every box records nothing")
        assert s["recording_area"] is None and s["areas"] == []
        assert "not recording: the hand is outside every area's box" in a.session().events[-1].reason
    finally:
        a.close()


def test_held_handle_records_nothing_and_a_watching_tab_never_starts_an_area(app):
    p = app.handle_position("hand")
    app.drag_start(1, "hand")
    app.drag_to(1, "hand", p + [0.0, 0.05, 0.05])
    wait(app, lambda s: s["mode"] == "gravity_compensation", 20, "gravity compensation")
    app.drag_to(1, "hand", app.handle_position("hand"))  # hold it where it is: no force, button down
    sim_wait(app, 3.0)
    s = app.status()
    assert s["mode"] == "gravity_compensation" and s["recording_area"] is None
    assert "let go" in s["teaching"]["why_not_recording"]
    app.drag_end(1, "hand")
    wait(app, lambda s: s["mode"] == "impedance", 30, "recording after letting go")
    app.discard()
    # Tab 2 watches (tab 1 taught first): its move is not recorded, and says why.
    assert app.teacher == 1
    app.drag_start(2, "hand")
    app.drag_to(2, "hand", app.handle_position("hand") + [0.0, -0.06, 0.0])
    wait(app, lambda s: s["mode"] == "gravity_compensation", 20, "gravity compensation")
    app.drag_end(2, "hand")
    wait(
        app,
        lambda s: "only tab 1's moves are recorded" in (s["teaching"]["why_not_recording"] or ""),
        10,
        "the watching-tab reason",
    )
    wait(app, lambda s: s["mode"] == "holding", 30, "holding again, nothing recorded")
    sim_wait(app, 1.0)
    assert app.status()["recording_area"] is None
    assert "this tab teaches now" in app.take_over(2)
    assert app.teacher == 2


def test_joint_and_swivel_sliders_pull_through_the_modes(app):
    q0 = np.array(app.status()["q"])
    app.pull_joint(1, 0, q0[0] + 0.3)  # A1 + 0.3 rad: a spring pull, the arm follows
    s = wait(app, lambda s: s["forces"]["hand"] > 1.0, 10, "the spring to pull the hand")
    assert s["drag_owner"] == 1
    wait(app, lambda s: s["mode"] == "gravity_compensation", 20, "gravity compensation from the pull")
    wait(app, lambda s: s["q"][0] - q0[0] > 0.2, 30, "A1 to follow the pull")
    # The pull ends by itself; then the arm is let go and still: recording starts there.
    wait(app, lambda s: s["mode"] == "impedance", 40, "recording after the pull")
    app.discard()
    phi0 = app.swivel()
    hand0 = app.handle_position("hand")
    app.pull_swivel(1, phi0 + 0.5)
    wait(app, lambda s: abs(app.swivel() - phi0) > 0.25, 30, "the elbow to swivel")
    assert np.linalg.norm(app.handle_position("hand") - hand0) < 0.03  # the hand held still
    with pytest.raises(AppError, match="finite"):
        app.pull_swivel(1, float("nan"))


def test_discard_then_undo_and_the_live_feedback(app):
    s = app.status()["teaching"]
    assert s["constraint"] == "elbow up" and s["area"] == "left" and s["inside"] and s["ok"]
    app.drag_start(1, "hand")
    app.drag_to(1, "hand", app.handle_position("hand") + [0.0, 0.0, 0.03])
    wait(app, lambda s: s["mode"] == "gravity_compensation", 20, "gravity compensation")
    app.drag_end(1, "hand")
    wait(app, lambda s: s["mode"] == "impedance" and s["sample_count"] >= 1, 30, "recording")
    app.finish_area()
    s = app.status()
    (area,) = s["teaching"]["areas"]
    assert area["name"] == "left" and area["samples"] >= 1 and area["outside"] == 0 and area["meets_pct"] == 100.0
    assert area["trained_on"] == area["samples"] - area["colliding"]
    app.discard()
    assert app.status()["areas"] == [] and app.undo_available == area["name"]
    app.undo_discard()
    assert [a["name"] for a in app.status()["areas"]] == [area["name"]]
    with pytest.raises(AppError, match="no discarded area"):
        app.undo_discard()


def test_scene_b_starts_collision_free_and_a_switch_is_one_click_from_undone(tmp_path):
    a = TeachingApp("B", sessions_dir=tmp_path / "sessions")
    try:
        s = a.status()
        assert s["colliding_links"] == [] and np.allclose(s["q"], [0.3, -1.2, 0.0, 1.0, 0.0, -1.2, 0.0], atol=1e-3)
        from flexirob_core.teaching.recorder import AreaRecord

        taught = a.session()  # one (made-up) finished area, so that there is something to keep
        q = np.array(s["q"])
        taught.areas = [
            AreaRecord("left", q, np.zeros(1), np.array([s["hand"]]), q[None], np.zeros((1, 7)), np.zeros((1, 3)))
        ]
        a.import_bytes(*a.store.export_bytes(taught))
        a.switch_scene("A")
        assert a.status()["teaching"]["previous"] == "B" and a.status()["areas"] == []
        a.restore_previous()
        assert a.scene_name == "B" and [x["name"] for x in a.status()["areas"]] == ["left"]
    finally:
        a.close()
