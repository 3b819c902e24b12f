"""Replay in a real headless Chromium (issue 13, item 2): scrub a recorded session and see the
replay arm where the state stream says, while the live robot stays where it is.

The recording is made by the browser tool's own façade, headless: a joint slider's spring pull
swings the arm (A1 → 0.9 rad) for 3 s; closing autosaves the session with its stream. The server
starts on that folder (recovering it), the page starts the replay, types a time into *Go to*, and
the test checks (1) the pose the replay panel shows equals ``stream.at(t)`` of the saved file and
(2) translucent-magenta replay-arm pixels lie at the projection of the stream's elbow position
at that time — and not there at a time when the arm was elsewhere. The screenshot of the replay
becomes docs/replay.png with FLEXIROB_REFRESH_DOCS=1.
"""

from __future__ import annotations

import re
import time

import numpy as np
import pytest

from .helpers import ARTIFACTS, ServerProcess, canvas_size, launch, open_viewer, project, refresh_doc_picture

pytestmark = pytest.mark.browser
sync_api = pytest.importorskip("playwright.sync_api")

POSE = re.compile(r"Replay t = ([0-9.]+) s.*?hand \(([-0-9.]+), ([-0-9.]+), ([-0-9.]+)\) m", re.S)


def record_session(sessions) -> None:
    from app.teaching_app import TeachingApp

    app = TeachingApp("A", sessions_dir=sessions)
    try:
        app.advance(0.3)
        app.pull_joint(1, 0, 0.9)  # a spring pull: the physics swings the arm
        app.advance(3.0)
    finally:
        app.close()  # autosaves last.flexirob with the stream


def magenta_mask(png) -> np.ndarray:
    from PIL import Image

    im = np.asarray(Image.open(png).convert("RGB"), int)
    r, g, b = im[..., 0], im[..., 1], im[..., 2]
    return (r - g > 45) & (b - g > 45)


def magenta_near(mask: np.ndarray, xy: tuple[float, float], radius: int) -> int:
    x, y = int(round(xy[0])), int(round(xy[1]))
    h, w = mask.shape
    return int(mask[max(0, y - radius) : min(h, y + radius), max(0, x - radius) : min(w, x + radius)].sum())


def test_scrubbing_shows_the_replay_arm_where_the_stream_says(tmp_path):
    from flexirob_core.persistence.session import load_session

    sessions = tmp_path / "sessions"
    record_session(sessions)
    stream = load_session(sessions / "last.flexirob").stream
    assert stream is not None and stream.duration > 3.0
    server = ServerProcess(sessions, extra=("--light",))
    try:
        with sync_api.sync_playwright() as p:
            browser = launch(p)
            page, client = open_viewer(browser, server)
            live_hand = np.array(server.status()["hand"])
            page.get_by_text("Replay", exact=True).first.click()  # open the folder
            page.get_by_role("button", name="Start replay").click()
            page.wait_for_function("() => document.body.innerText.includes('Replay t =')", timeout=15_000)
            goto = page.locator("xpath=//*[normalize-space(text())='Go to (s)']/following::input[1]").first
            w, h = canvas_size(page)
            seen = {}
            for t in (2.0, 0.2):
                goto.fill(f"{t}")
                goto.press("Enter")
                page.wait_for_function(
                    f"() => document.body.innerText.includes('Replay t = {t:.2f} s')", timeout=15_000
                )
                time.sleep(1.0)  # the frame renders
                m = POSE.search(page.inner_text("body"))
                assert m, "the replay panel shows no pose"
                expected = stream.at(t)
                assert float(m.group(1)) == pytest.approx(t, abs=0.006)
                shown = np.array([float(m.group(k)) for k in (2, 3, 4)])
                assert np.allclose(shown, expected.hand_position, atol=1.5e-3), (shown, expected.hand_position)
                ARTIFACTS.mkdir(exist_ok=True)
                png = ARTIFACTS / f"replay_{t:.1f}.png"
                page.screenshot(path=str(png), clip={"x": 0, "y": 0, "width": w, "height": h})
                seen[t] = (magenta_mask(png), expected)
            s = server.status()
            swung = project(s, client, stream.at(2.0).elbow_position, w, h)
            home = project(s, client, stream.at(0.2).elbow_position, w, h)
            assert np.hypot(swung[0] - home[0], swung[1] - home[1]) > 40  # the two poses are apart on screen
            assert magenta_near(seen[2.0][0], swung, 14) > 20, "no replay arm at the stream's elbow (t = 2 s)"
            assert magenta_near(seen[0.2][0], swung, 14) < magenta_near(seen[2.0][0], swung, 14) / 4
            assert magenta_near(seen[0.2][0], home, 14) > 20, "no replay arm at the stream's elbow (t = 0.2 s)"
            # The live robot was not touched by the replay.
            assert np.allclose(server.status()["hand"], live_hand, atol=2e-3)
            # The documentation's screenshot: the swung replay arm beside the live one.
            goto.fill("2.0")
            goto.press("Enter")
            page.wait_for_function("() => document.body.innerText.includes('Replay t = 2.00 s')", timeout=15_000)
            page.get_by_text("Replay t =").first.scroll_into_view_if_needed()
            time.sleep(1.0)
            page.screenshot(path=str(ARTIFACTS / "replay.png"))
            page.get_by_role("button", name="Back to the live robot").click()
            page.wait_for_function("() => !document.body.innerText.includes('Replay t =')", timeout=15_000)
            browser.close()
    finally:
        server.stop()
    refresh_doc_picture(ARTIFACTS / "replay.png", "replay.png")
