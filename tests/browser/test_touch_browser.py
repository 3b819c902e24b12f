"""Teaching with a finger on a tablet-sized touch screen, in a real headless Chromium (issue 10).

A 1024×768 context with touch (no mouse): one finger on the hand's square drags the hand, one
finger pressed on the upper arm grabs the arm there and pulls it — the same interaction forces
and modes as the mouse. A finger on empty space turns the camera, as the 3D view does.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from .helpers import (
    Finger,
    ServerProcess,
    camera_axes,
    canvas_size,
    handle_grip,
    newest_client,
    open_viewer,
    project,
    pulled,
    shot,
    slide,
)

pytestmark = pytest.mark.browser
sync_api = pytest.importorskip("playwright.sync_api")

TABLET = {"width": 1024, "height": 768}


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    srv = ServerProcess(tmp_path_factory.mktemp("touch") / "sessions", max_epochs=40, extra=("--light",))
    yield srv
    srv.stop()


@pytest.fixture(scope="module")
def tablet(browser, server):
    page, client = open_viewer(browser, server, viewport=TABLET, has_touch=True, device_scale_factor=1)
    yield page, client
    page.context.close()


def test_a_finger_on_the_hand_square_drags_the_hand(tablet, server):
    page, client = tablet
    server.wait_for(lambda s: s["mode"] == "holding", 30, "the arm at rest")
    s = server.status()
    assert newest_client(s) == client
    hand0 = np.asarray(s["hand"], float)
    _, r, u = camera_axes(s, client)
    (gx, gy), grip = handle_grip(server, page, client, "hand")
    t0 = s["t"]
    finger = Finger(page, gx, gy)
    try:
        left_up = -0.08 * r + 0.04 * u  # 8 cm left, 4 cm up, in the plane facing the camera
        peak = slide(server, page, s, client, finger.move, grip, left_up, "hand")
        s = pulled(server, peak, "hand", 0.5, "the finger to pull the hand")
        assert s["drag_owner"] == int(client)
        server.wait_for(
            lambda s: "gravity_compensation" in server.modes_since(s, t0), 10, "gravity compensation under the finger"
        )
        s = server.wait_for(lambda s: (np.asarray(s["hand"]) - hand0) @ -r > 0.03, 20, "the hand to follow the finger")
        shot(page, "t01_finger_on_hand")
    finally:
        finger.lift()
    server.wait_for(lambda s: s["drag_owner"] is None and s["forces"].get("hand", 0.0) == 0.0, 10, "the finger lifted")


def test_a_finger_pressed_on_the_upper_arm_grabs_it_there(tablet, server):
    page, client = tablet
    server.wait_for(lambda s: s["mode"] in ("holding", "impedance"), 30, "the arm at rest")
    if server.status()["mode"] == "impedance":  # the last test's release may have started an area
        page.get_by_role("button", name="Discard last area").click()
        server.wait_for(lambda s: s["mode"] == "holding", 10, "the open area dropped")
    s = server.status()
    shoulder, elbow = np.array([0.0, 0.0, 0.3105]), np.asarray(s["elbow"], float)
    on_arm = shoulder + 0.6 * (elbow - shoulder)
    _, r, _ = camera_axes(s, client)
    w, h = canvas_size(page)
    finger = Finger(page, *project(s, client, on_arm, w, h))
    try:
        peak = slide(server, page, s, client, finger.move, on_arm, 0.12 * r, "grab")
        s = pulled(server, peak, "grab", 1.0, "the finger's grab to pull")
        assert s["drag_owner"] == int(client)
        server.wait_for(
            lambda s: (np.asarray(s["elbow"]) - elbow) @ r > 0.02, 20, "the elbow to follow the grabbed upper arm"
        )
        shot(page, "t02_finger_on_arm")
    finally:
        finger.lift()
    server.wait_for(lambda s: s["drag_owner"] is None and s["forces"].get("grab", 0.0) == 0.0, 10, "the finger lifted")


def test_a_finger_on_empty_space_turns_the_camera_and_moves_nothing(tablet, server):
    page, client = tablet
    s0 = server.status()
    cam0 = np.asarray(s0["cameras"][client]["position"], float)
    w, h = canvas_size(page)
    finger = Finger(page, 0.1 * w, 0.85 * h)  # the table's near corner: no robot, no handle
    for k in range(1, 11):
        finger.move(0.1 * w + 20 * k, 0.85 * h)
        time.sleep(0.05)
    finger.lift()
    s = server.wait_for(
        lambda s: np.linalg.norm(np.asarray(s["cameras"][client]["position"], float) - cam0) > 0.05,
        10,
        "the camera to turn",
    )
    assert not any(v > 0.0 for v in s["forces"].values()), s["forces"]
