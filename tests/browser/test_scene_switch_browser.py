"""Switching scenes from the page, as a user does (only what the page shows): pick B in the Teach
panel's Scene dropdown, confirm the dialog, see scene B's name and obstacles (the panel's words
and the 3D labels), then *Back to the previous session* brings scene A and what was taught back. The panel refreshes
the dropdown five times a second; the switch must take the scene chosen, not the one the refresh
put back (it once switched "to A": nothing happened)."""

from __future__ import annotations

import pytest

from .helpers import ServerProcess, open_viewer, shot

pytestmark = pytest.mark.browser
sync_api = pytest.importorskip("playwright.sync_api")


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    srv = ServerProcess(tmp_path_factory.mktemp("serve") / "sessions", extra=("--light",))
    yield srv
    srv.stop()


def _choose_scene(page, name: str) -> None:
    page.get_by_label("Scene", exact=True).first.click()
    page.get_by_role("option", name=name, exact=True).click()


def test_switch_to_b_from_the_dropdown_and_back(browser, server):
    page, _client = open_viewer(browser, server)
    try:
        page.get_by_text("Scene A:").first.wait_for(timeout=10_000)
        # Teach a little first, by the page's own button: *Bring the hand to the left area* pulls
        # the hand into the box (A's left posture, elbow up, holds), recording starts once still.
        page.get_by_role("button", name="Bring the hand to the left area").click()
        server.wait_for(lambda s: s["mode"] == "impedance" and s["sample_count"] >= 1, 60, "recording in the left box")
        page.get_by_role("button", name="Finish area").click()
        page.get_by_role("dialog").get_by_role("button", name="Finish area").click()
        server.wait_for(lambda s: [a["name"] for a in s["areas"]] == ["left"], 20, "the left area finished")
        # Cancel first: nothing changes, the dropdown says A again.
        _choose_scene(page, "B")
        dialog = page.get_by_role("dialog")
        dialog.get_by_text("Switching to scene B starts afresh").wait_for(timeout=10_000)
        page.wait_for_timeout(600)  # three refreshes of the panel while the dialog is open
        dialog.get_by_role("button", name="Cancel").click()
        dialog.wait_for(state="hidden", timeout=10_000)
        page.wait_for_timeout(600)
        assert server.status()["scene"] == "A"
        page.get_by_label("Scene", exact=True).first.wait_for(timeout=5000)
        # Now switch: the dialog waits a few refreshes, then Switch takes B.
        _choose_scene(page, "B")
        dialog = page.get_by_role("dialog")
        dialog.get_by_text("Switching to scene B starts afresh").wait_for(timeout=10_000)
        page.wait_for_timeout(1000)
        dialog.get_by_role("button", name="Switch").click()
        server.wait_for(lambda s: s["scene"] == "B", 30, "scene B after pressing Switch")
        page.get_by_text("Scene B:").first.wait_for(timeout=15_000)
        # Scene B's obstacles are named in the panel (and labelled in the 3D view: the screenshot).
        page.get_by_text("obstacles: post, ceiling").first.wait_for(timeout=10_000)
        assert page.get_by_text("obstacles: crate_left").count() == 0  # scene A's are gone
        assert server.status()["teaching"]["scene_obstacles"] == ["post", "ceiling"]
        shot(page, "switch_01_scene_b")
        # Back to the previous session: scene A again.
        back = page.get_by_role("button", name="Back to the previous session (scene A)")
        back.wait_for(timeout=10_000)
        back.click()
        s = server.wait_for(lambda s: s["scene"] == "A", 30, "scene A after Back to the previous session")
        assert [a["name"] for a in s["areas"]] == ["left"]  # the session taught before the switch
        page.get_by_text("Scene A:").first.wait_for(timeout=15_000)
        page.get_by_text("obstacles: crate_left, crate_right").first.wait_for(timeout=10_000)
        shot(page, "switch_02_back_to_a")
    finally:
        page.context.close()
