"""Classroom-ready teaching, in a real headless Chromium at 1280×800 (issue 10).

One ``flexirob serve`` for the module, from scratch. A scripted student (``student.py``) uses
only what the page shows to teach both areas of setup A, train and execute; then: holding a
handle still for 3 s records nothing, a watching tab's drag never starts an area, the joint and
swivel sliders move the arm through the modes, and Discard asks first and Undo brings the area
back. Figures (drags, simulated seconds, sample quality per area) are printed for the README.
"""

from __future__ import annotations

import math
import sys
import time

import numpy as np
import pytest

from flexirob_core.cell.scene import load_scene, scene_path

from .helpers import ServerProcess, open_viewer, refresh_doc_picture, shot
from .student import Student

pytestmark = pytest.mark.browser
sync_api = pytest.importorskip("playwright.sync_api")

VIEW = {"width": 1280, "height": 800}


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    srv = ServerProcess(tmp_path_factory.mktemp("student") / "sessions", max_epochs=40, extra=("--light",))
    yield srv
    srv.stop()


@pytest.fixture(scope="module")
def viewer(browser, server):
    page, client = open_viewer(browser, server)
    page.set_viewport_size(VIEW)
    time.sleep(1.0)
    yield page, client
    page.context.close()


def test_student_teaches_both_areas_of_A_trains_and_executes(viewer, server):
    page, client = viewer
    student = Student(server, page, client)
    student.wait_text(r"Guide — next:.*left", 10)  # the first-use guide says where to start
    shot(page, "s01_start")
    scene = load_scene(scene_path("A"))
    logs = []
    for name, via in (("left", None), ("right", scene.interpolation.center + [0.0, 0.0, 0.05])):
        box = scene.training_areas[name]
        logs.append(student.teach_area(name, box.min, box.max, via=via))
        shot(page, f"s02_{name}_taught")
    for log in logs:
        q = log.quality
        print(
            f"student: area {log.name}: {log.drags} drags, {log.discards} discards, {log.sim_seconds:.1f} simulated s, "
            f"{q['samples']} samples, {q['meets_pct']:.0f} % meet the constraint, {q['inside_pct']:.0f} % inside the box, "
            f"{q['outside']} outside, {q['colliding']} colliding",
            file=sys.stderr,
        )
        assert q["meets_pct"] >= 95.0 and q["inside_pct"] >= 90.0, q  # a valid area
        assert q["samples"] >= 100
    student.wait_text(r"Guide — next:.*Train network", 10)

    page.get_by_role("button", name="Train network").click()
    server.wait_for(lambda s: s["training"]["state"] == "done", 180, "training to finish")
    student.wait_text(r"Guide — next:.*draw a path", 10)
    # Draw on the pad embedded in the panel (the Teach folder folded away), send it: executed.
    page.get_by_text("Teach", exact=True).first.click()
    time.sleep(0.5)
    frame = page.frame_locator("iframe[title='drawing pad']")
    pad = frame.locator("#pad")
    pad.scroll_into_view_if_needed()
    box = pad.bounding_box()
    cx, cy = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    page.mouse.move(cx - 0.15 * box["width"], cy)
    page.mouse.down()
    for k in range(1, 21):
        a = k / 20
        page.mouse.move(cx - 0.15 * box["width"] + 0.3 * box["width"] * a, cy + 0.2 * box["height"] * np.sin(np.pi * a))
    page.mouse.up()
    n = len(server.status()["trajectories"])
    # Like a person: read the pad's line under the drawing, then press Execute once it is enabled.
    msg = frame.locator("#msg")
    deadline = time.monotonic() + 60
    while not msg.inner_text().startswith("Preview:") and time.monotonic() < deadline:
        time.sleep(0.2)
    said = msg.inner_text()
    print(f"student: the pad says {said!r}", file=sys.stderr)
    assert said.startswith("Preview:") and frame.locator("#send").is_enabled(), said
    frame.locator("#send").click()
    s = server.wait_for(lambda s: len(s["trajectories"]) > n and s["trajectories"][-1]["done"], 90, "the stroke")
    last = s["trajectories"][-1]
    assert last["completed"], last["stop_reason"]
    print(
        f"student: total {student.drags} drags; stroke error {last['error_mean_mm']:.1f} mm, collided {last['collided']}",
        file=sys.stderr,
    )
    page.get_by_text("Teach", exact=True).first.click()  # unfold it again for the next tests
    time.sleep(0.5)
    refresh_doc_picture(shot(page, "s03_executed"), "screenshot.png")


def test_holding_a_handle_still_for_3_s_records_nothing(viewer, server):
    page, client = viewer
    student = Student(server, page, client)
    from .helpers import canvas_size, handle_grip, project

    # Into the right box (recording would start there), then hold the button down, keeping still.
    box = load_scene(scene_path("A")).training_areas["right"]
    hand = np.asarray(server.status()["hand"], float)
    student.hand_in_plane(np.array([hand[0], hand[1], box.center[2]]))
    w, h = canvas_size(page)
    for attempt in range(3):  # like a person: if the press did not take the square, press again
        (gx, gy), grip = handle_grip(server, page, client, "floor")
        s = server.status()
        d = box.center - np.asarray(s["hand"], float)
        d[2] = 0.0
        page.mouse.move(gx, gy)
        page.mouse.down()
        for k in range(1, 5):
            page.mouse.move(*project(s, client, grip + k / 4 * d, w, h))
        try:
            server.wait_for(lambda s: s["forces"].get("hand", 0.0) > 0.0, 5, "the press to take the floor square")
            break
        except AssertionError:
            page.mouse.up()
            print(f"student: attempt {attempt}: the press did not take the floor square", file=sys.stderr)
            server.wait_for(lambda s: s["mode"] in ("holding", "impedance"), 20, "the arm to settle")
            if server.status()["mode"] == "impedance":
                page.get_by_role("button", name="Discard last area").click()
                server.wait_for(lambda s: s["mode"] == "holding", 10, "the open area dropped")
    else:
        raise AssertionError("three presses on the floor square did not take it")
    try:
        server.wait_for(lambda s: s["teaching"]["inside"], 20, "the hand in the right box")
        t0 = server.status()["t"]
        server.wait_for(lambda s: s["t"] >= t0 + 3.0, 60, "3 simulated seconds with the button held")
        s = server.status()
        assert s["mode"] == "gravity_compensation" and s["recording_area"] is None, s["mode"]
        assert s["teaching"]["inside"]  # in the box, still, no force — and yet nothing records
        student.wait_text(r"Not recording: you are holding the arm — let go", 5)
        shot(page, "s04_held_still")
    finally:
        page.mouse.up()
    server.wait_for(lambda s: s["mode"] == "impedance", 30, "recording once let go and still")
    page.get_by_role("button", name="Discard last area").click()  # the open area: dropped at once
    server.wait_for(lambda s: s["mode"] == "holding", 10, "the open area dropped")


def test_a_watching_tabs_drag_never_starts_an_area(viewer, browser, server):
    other, other_client = open_viewer(browser, server, previous=set(server.status()["cameras"]))
    try:
        other.set_viewport_size(VIEW)
        time.sleep(1.0)
        watcher = Student(server, other, other_client)
        n_areas = len(server.status()["areas"])
        # at rest first, or the drag's switch into gravity compensation would not show
        server.wait_for(lambda s: s["mode"] != "gravity_compensation", 60, "the arm at rest")
        t_modes = server.status()["t"]
        s = server.status()
        from .helpers import camera_axes

        _, r, _ = camera_axes(s, other_client)
        watcher.drag("hand", [k * 0.015 * r for k in range(1, 5)], hold_s=0.5)
        server.wait_for(lambda s: "gravity_compensation" in server.modes_since(s, t_modes), 10, "the arm to move")
        watcher.wait_text(r"moved from a watching tab", 10)
        # Let go: the arm comes to rest (gravity compensation ends once it is still) and holds;
        # 3 simulated seconds later it still holds and nothing has recorded.
        server.wait_for(lambda s: s["mode"] != "gravity_compensation", 60, "the arm to come to rest")
        t0 = server.status()["t"]
        s = server.wait_for(lambda s: s["t"] >= t0 + 3.0, 60, "3 simulated seconds after it came to rest")
        assert s["recording_area"] is None and s["mode"] == "holding" and len(s["areas"]) == n_areas
        assert "impedance" not in server.modes_since(s, t_modes)
        shot(other, "s05_watching_tab")
    finally:
        other.context.close()


def _click_slider(page, index: int, fraction: float) -> None:
    """Click slider ``index`` (page order: A1..A6, then the swivel) on its track at ``fraction``
    (0 = min, 1 = max): one pointer, no drag."""
    track = page.get_by_role("slider").nth(index).locator("xpath=..")
    track.scroll_into_view_if_needed()
    box = track.bounding_box()
    assert box is not None, index
    page.mouse.click(box["x"] + fraction * box["width"], box["y"] + box["height"] / 2)


def test_joint_and_swivel_sliders_move_the_arm_through_the_modes(viewer, server):
    page, _client = viewer
    page.get_by_text("Move the arm without dragging").click()
    time.sleep(0.5)
    s0 = server.status()
    t_modes = s0["t"]
    a1 = s0["q"][0]
    target = a1 + math.radians(25)
    _click_slider(page, 0, (math.degrees(target) + 170) / 340)
    s = server.wait_for(
        lambda s: "gravity_compensation" in server.modes_since(s, t_modes), 10, "the pull to grab the arm"
    )
    s = server.wait_for(lambda s: abs(s["q"][0] - a1) > math.radians(10), 30, "A1 to follow the pull")
    shot(page, "s06_joint_slider")
    # The pull ends by itself; the arm, let go and still, records in a box or holds outside one.
    server.wait_for(lambda s: s["mode"] in ("impedance", "holding"), 40, "the pull to end")
    if server.status()["mode"] == "impedance":
        page.get_by_role("button", name="Discard last area").click()
    server.wait_for(lambda s: s["mode"] == "holding", 10, "holding")
    phi0 = server.status()["teaching"]["swivel"]
    hand0 = np.array(server.status()["hand"])
    t_modes = server.status()["t"]
    _click_slider(page, 6, (math.degrees(phi0) + 30 + 180) / 360)
    server.wait_for(lambda s: "gravity_compensation" in server.modes_since(s, t_modes), 10, "the swivel pull")
    s = server.wait_for(lambda s: abs(s["teaching"]["swivel"] - phi0) > math.radians(12), 30, "the elbow to swivel")
    assert np.linalg.norm(np.array(s["hand"]) - hand0) < 0.04  # the hand stays (self-motion)
    server.wait_for(lambda s: s["mode"] in ("impedance", "holding"), 40, "the pull to end")
    if server.status()["mode"] == "impedance":
        page.get_by_role("button", name="Discard last area").click()
    server.wait_for(lambda s: s["mode"] == "holding", 10, "holding")


def test_discard_asks_first_and_undo_brings_the_area_back(viewer, server):
    page, _client = viewer
    before = server.status()["areas"]
    assert before, "the student's areas"
    page.get_by_role("button", name="Discard last area").click()
    dialog = page.get_by_role("dialog")
    dialog.get_by_text("Discard this area?").wait_for(timeout=10_000)
    shot(page, "s07_discard_asks")
    dialog.get_by_role("button", name="Cancel").click()
    time.sleep(0.5)
    assert server.status()["areas"] == before  # asked, not done
    page.get_by_role("button", name="Discard last area").click()
    page.get_by_role("dialog").get_by_role("button", name="Discard area").click()
    server.wait_for(lambda s: len(s["areas"]) == len(before) - 1, 10, "the area to be discarded")
    page.get_by_role("button", name=f"Undo discard ({before[-1]['name']})").click()
    s = server.wait_for(lambda s: len(s["areas"]) == len(before), 10, "Undo to bring the area back")
    assert s["areas"] == before
