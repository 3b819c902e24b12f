"""The browser teaching tool in a real headless Chromium (SPEC §12).

One ``flexirob serve`` for the module, driven through the page like a person would: the tests
run in file order and build on each other (load → drag → refuse a second tab → teach → train →
draw → execute → tablet page → export/import → bad upload → grab the arm where pressed). Screenshots of the key states go
to ``test-artifacts/``; the student test (test_student_browser.py) refreshes ``docs/screenshot.png`` (with FLEXIROB_REFRESH_DOCS=1).
"""

from __future__ import annotations

import sys
import time

import numpy as np
import pytest

from .helpers import (
    ARTIFACTS,
    ServerProcess,
    camera_axes,
    canvas_size,
    drag_handle,
    not_blank,
    open_viewer,
    pad_frame,
    pad_points_px,
    project,
    pulled,
    shot,
    slide,
)

pytestmark = pytest.mark.browser
sync_api = pytest.importorskip("playwright.sync_api")


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    # --light: no shadow maps / environment light; software WebGL renders ~50 fps instead of ~3.
    srv = ServerProcess(tmp_path_factory.mktemp("serve") / "sessions", max_epochs=40, extra=("--light",))
    yield srv
    srv.stop()


@pytest.fixture(scope="module")
def viewer(browser, server):
    page, client = open_viewer(browser, server)
    yield page, client
    page.context.close()


def test_page_loads_and_3d_view_is_not_blank(viewer, server):
    page, _client = viewer
    path = shot(page, "01_loaded")
    assert not_blank(path) > 10.0
    # The 3D canvas itself shows something (not one flat colour).
    w, h = canvas_size(page)
    canvas_png = ARTIFACTS / "01_canvas.png"
    page.screenshot(path=str(canvas_png), clip={"x": 0, "y": 0, "width": w, "height": h})
    assert not_blank(canvas_png) > 10.0
    s = server.status()
    assert s["mode"] == "holding" and s["scene"] == "A"
    assert page.get_by_text("The arm is held still").count() >= 1


def test_mouse_drag_on_hand_moves_robot_into_gravity_compensation(viewer, server):
    page, client = viewer
    # The arm at rest first: a server just started may still be settling in gravity
    # compensation, and the drag's switch into it would not show.
    server.wait_for(lambda s: s["mode"] == "holding", 30, "the arm at rest")
    before = np.array(server.status()["hand"])
    t_modes = server.status()["t"]
    drag_handle(server, page, client, "hand", axis=2, offsets_m=np.linspace(0.0, 0.10, 12), step_s=0.03, release=False)
    s = server.wait_for(
        lambda s: "gravity_compensation" in server.modes_since(s, t_modes), 5, "gravity compensation while dragging"
    )
    assert s["drag_owner"] == int(client)
    assert s["forces"]["grab"] == 0.0, "the press on the handle's square also grabbed the link behind it"
    shot(page, "02_dragging")
    page.mouse.up()
    s = server.wait_for(lambda s: s["drag_owner"] is None, 5, "the drag to end")
    moved = np.linalg.norm(np.array(s["hand"]) - before)
    assert moved > 0.02, f"the hand moved only {moved * 1000:.1f} mm"
    assert s["hand"][2] > before[2]


def test_second_tab_drag_is_refused_with_a_message(viewer, browser, server):
    page, client = viewer
    other, other_client = open_viewer(browser, server, previous=set(server.status()["cameras"]))
    try:
        drag_handle(server, page, client, "hand", axis=2, offsets_m=np.linspace(0.0, 0.03, 4), release=False)
        server.wait_for(lambda s: s["drag_owner"] == int(client), 5, "the first tab to own the drag")
        drag_handle(server, other, other_client, "elbow", axis=2, offsets_m=np.linspace(0.0, 0.05, 4), release=False)
        try:
            other.get_by_text("another browser tab is moving the robot").first.wait_for(timeout=5000)
        except Exception:
            shot(other, "03_second_tab_FAILED")
            raise
        assert server.status()["drag_owner"] == int(client)
        shot(other, "03_second_tab_refused")
        other.mouse.up()
        page.mouse.up()
        server.wait_for(lambda s: s["drag_owner"] is None, 5, "both drags to end")
    finally:
        other.context.close()


def _wiggle_until_recording(server, page, client) -> None:
    """Slide the hand into the left box on its floor handle, let go and keep still: recording."""
    from flexirob_core.cell.scene import load_scene, scene_path

    from .student import Student

    box = load_scene(scene_path("A")).training_areas["left"]
    student = Student(server, page, client)
    for _attempt in range(3):  # as a person does: look at the panel, correct, let go again
        hand = np.asarray(server.status()["hand"], float)
        if abs(hand[2] - box.center[2]) > 0.02:
            student.hand_in_plane(np.array([*hand[:2], box.center[2]]))
        student.hand_on_floor(box.center)
        s = server.wait_for(lambda s: s["mode"] in ("impedance", "holding"), 20, "the arm to settle")
        if s["mode"] == "impedance":
            return
    shot(page, "04_not_recording_FAILED")
    raise AssertionError(f"no recording after 3 tries; the panel says: {student.panel()[:900]}")


def test_teach_train_draw_execute_through_the_ui(viewer, server):
    page, client = viewer
    _wiggle_until_recording(server, page, client)
    # Wiggle the hand around inside the area: along y, then along x.
    offs = 0.07 * np.sin(np.linspace(0, 4 * np.pi, 50))
    drag_handle(server, page, client, "hand", axis=1, offsets_m=offs, step_s=0.04)
    time.sleep(0.3)
    drag_handle(server, page, client, "hand", axis=0, offsets_m=offs, step_s=0.04)
    s = server.wait_for(lambda s: s["mode"] == "impedance" and s["sample_count"] >= 15, 5, "samples to be recorded")
    shot(page, "04_recording")
    n = s["sample_count"]
    page.get_by_role("button", name="Finish area").click()
    page.get_by_role("dialog").get_by_role("button", name="Finish area").click()  # it asks first
    s = server.wait_for(lambda s: s["mode"] == "holding" and len(s["areas"]) == 1, 5, "the area to be finished")
    assert s["areas"][0]["samples"] >= n

    page.get_by_role("button", name="Train network").click()
    server.wait_for(lambda s: s["training"]["state"] == "running", 10, "training to start")
    # The simulation stays live during training: a drag still moves the robot.
    before = np.array(server.status()["hand"])
    drag_handle(server, page, client, "hand", axis=2, offsets_m=np.linspace(0, 0.05, 6), release=False)
    server.wait_for(lambda s: np.linalg.norm(np.array(s["hand"]) - before) > 0.01, 5, "the arm to move while training")
    page.mouse.up()
    server.wait_for(lambda s: s["training"]["epoch"] >= 2, 60, "training progress")
    shot(page, "05_training")
    s = server.wait_for(lambda s: s["training"]["state"] == "done", 120, "training to finish")
    assert s["trained"] and s["training"]["epoch"] >= 1
    # The drag during training recorded nothing: the arm went back to holding, ready to execute.
    s = server.wait_for(lambda s: s["mode"] == "holding", 10, "holding after training")
    assert len(s["areas"]) == 1 and "impedance" not in s["mode_history"][-4:]

    # Draw in the tablet page embedded in the side panel (the Teach folder folded away: its live
    # text changes height and would move the pad), then send it.
    page.get_by_text("Teach", exact=True).first.click()
    time.sleep(0.5)
    frame = page.frame_locator("iframe[title='drawing pad']")
    pad = frame.locator("#pad")
    pad.scroll_into_view_if_needed()
    box = pad.bounding_box()
    assert box is not None
    # Across the interpolation area on the vertical plane (pad metres: a = −y, b = z), where the
    # arm can go (the pad shows the whole work cell; its centre may be an obstacle).
    pts = [(-0.135 + 0.27 * k / 20, 0.475 + 0.02 * np.sin(np.pi * k / 20)) for k in range(21)]
    pts_px = pad_points_px(page, pts, pad_frame(page))
    page.mouse.move(*pts_px[0])
    page.mouse.down()
    for x, y in pts_px[1:]:
        page.mouse.move(x, y)
    page.mouse.up()
    n_traj = len(server.status()["trajectories"])
    frame.locator("#send").click()
    s = server.wait_for(lambda s: len(s["trajectories"]) > n_traj, 5, "the stroke to arrive")
    assert s["trajectories"][-1]["label"].startswith("stroke")
    server.wait_for(lambda s: s["executing"] or s["trajectories"][-1]["done"], 5, "execution to start")
    time.sleep(0.5)
    shot(page, "06_executing")
    s = server.wait_for(lambda s: s["trajectories"][-1]["done"], 60, "the stroke to be executed")
    last = s["trajectories"][-1]
    assert last["error_mean_mm"] is not None
    print(
        f"stroke executed: {last['stop_reason']}, error {last['error_mean_mm']:.1f} mm mean, "
        f"{last['error_max_mm']:.1f} mm max, collided {last['collided']}",
        file=sys.stderr,
    )
    assert last["completed"], last["stop_reason"]
    page.locator("text=Trajectories with a collision").first.wait_for(timeout=5000)
    page.get_by_text("Teach", exact=True).first.click()  # unfold it: the screenshot shows the handles' panel
    time.sleep(1.0)
    shot(page, "07_executed")  # (docs/screenshot.png comes from the student test at 1280x800)


def test_stroke_drawn_on_the_tablet_page_is_executed(browser, server):
    page = browser.new_page(viewport={"width": 1024, "height": 700})
    try:
        page.goto(server.tablet_url)
        page.locator("#mode[data-mode]").wait_for(timeout=10_000)
        pts_px = pad_points_px(page, [(0.09 - 0.18 * k / 15, 0.48) for k in range(16)])
        page.mouse.move(*pts_px[0])
        page.mouse.down()
        for x, y in pts_px[1:]:
            page.mouse.move(x, y)
        page.mouse.up()
        shot(page, "08_tablet_drawn")
        n_traj = len(server.status()["trajectories"])
        page.locator("#send").click()
        s = server.wait_for(
            lambda s: len(s["trajectories"]) > n_traj and s["trajectories"][-1]["done"],
            60,
            "the tablet stroke to be executed",
        )
        assert s["trajectories"][-1]["error_mean_mm"] is not None
        # The pad says how it went (it said "Executing …" meanwhile), in the stroke's words.
        page.wait_for_function(
            "() => /trajectory finished|stopped/.test(document.getElementById('msg').textContent)", timeout=15_000
        )
        assert page.locator("#msg").get_attribute("class") in ("ok", "warn"), page.locator("#msg").inner_text()
        shot(page, "09_tablet_sent")
    finally:
        page.close()


def test_export_then_import_round_trips(viewer, server, tmp_path):
    page, _client = viewer
    before = server.status()
    with page.expect_download(timeout=15_000) as dl:
        page.get_by_role("button", name="Export session").click()
    path = tmp_path / dl.value.suggested_filename
    dl.value.save_as(path)
    assert path.stat().st_size > 1000
    # Change something (discard the area), then import the export: everything comes back.
    page.get_by_role("button", name="Discard last area").click()
    page.get_by_role("dialog").get_by_role("button", name="Discard area").click()
    server.wait_for(lambda s: len(s["areas"]) == 0, 5, "the area to be discarded")
    with page.expect_file_chooser(timeout=10_000) as fc:
        page.get_by_role("button", name="Import session").click()
    fc.value.set_files(str(path))
    page.get_by_text("Session imported").wait_for(timeout=15_000)
    s = server.wait_for(lambda s: len(s["areas"]) == 1, 10, "the imported areas")
    assert s["areas"] == before["areas"]
    assert s["trained"]
    shot(page, "10_imported")


def test_bad_upload_shows_an_error_and_changes_nothing(viewer, server, tmp_path):
    page, _client = viewer
    before = server.status()
    bad = tmp_path / "broken.flexirob"
    bad.write_bytes(b"PK\x03\x04 this is not a session file" * 10)
    with page.expect_file_chooser(timeout=10_000) as fc:
        page.get_by_role("button", name="Import session").click()
    fc.value.set_files(str(bad))
    page.get_by_text("Import failed").first.wait_for(timeout=10_000)
    shot(page, "11_bad_upload")
    s = server.status()
    assert s["areas"] == before["areas"] and s["trained"] == before["trained"] and s["scene"] == before["scene"]


def test_pressing_on_the_arm_grabs_it_where_pressed(viewer, server):
    """No handle: press on the upper arm itself and pull; the link is held at that point."""
    page, client = viewer
    server.wait_for(lambda s: s["mode"] == "holding", 30, "the arm at rest")
    s = server.status()
    shoulder, elbow = np.array([0.0, 0.0, 0.31]), np.asarray(s["elbow"], float)
    on_arm = shoulder + 0.6 * (elbow - shoulder)  # on the orange upper arm, away from the handles
    # Sideways (the camera's right): across the upper arm, so the pull turns it about the
    # shoulder (a pull along the arm would only stretch the spring).
    _, r, _ = camera_axes(s, client)
    w, h = canvas_size(page)
    t_modes = s["t"]
    page.mouse.move(*project(s, client, on_arm, w, h))
    page.mouse.down()
    try:
        peak = slide(server, page, s, client, page.mouse.move, on_arm, 0.12 * r, "grab")
        s = pulled(server, peak, "grab", 1.0, "the grabbed point to pull")
        assert s["drag_owner"] == int(client)
        server.wait_for(
            lambda s: "gravity_compensation" in server.modes_since(s, t_modes), 10, "gravity compensation while held"
        )
        s = server.wait_for(
            lambda s: (np.asarray(s["elbow"]) - elbow) @ r > 0.02, 20, "the elbow to follow the grabbed upper arm"
        )
        shot(page, "02b_grabbed_arm")
    finally:
        page.mouse.up()
    s = server.wait_for(lambda s: s["drag_owner"] is None and s["forces"].get("grab", 0.0) == 0.0, 10, "letting go")
