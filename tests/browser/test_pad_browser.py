"""The drawing pad in a real headless Chromium with touch (SPEC §12, issue 11).

One ``flexirob serve`` (recovering a trained session of scene A) for the module; the tests run
in file order: the work cell drawn at 1024×768 (canvas pixels of obstacles, areas and the base
where the scene's geometry says), then at 768×1024 a stroke through a crate previewed as
colliding and one round the crates executed without collision, then a restart on the same
port that the open pad recovers from without a reload. Screenshots go to ``test-artifacts/``
and, with FLEXIROB_REFRESH_DOCS=1, refresh ``docs/pad-landscape.png`` and ``docs/pad-portrait.png``.
"""

from __future__ import annotations

import shutil
import sys
import time

import numpy as np
import pytest

from .helpers import (
    TRAINED_A,
    ServerProcess,
    not_blank,
    open_viewer,
    refresh_doc_picture,
    restart_on_same_port,
    shot,
    touch_stroke,
)

pytestmark = pytest.mark.browser
sync_api = pytest.importorskip("playwright.sync_api")

EXTRA = ("--light",)


@pytest.fixture(scope="module")
def sessions(tmp_path_factory):
    d = tmp_path_factory.mktemp("pad") / "sessions"
    d.mkdir()
    shutil.copy(TRAINED_A, d / "last.flexirob")
    return d


@pytest.fixture(scope="module")
def server(sessions):
    holder = {"srv": ServerProcess(sessions, extra=EXTRA)}
    yield holder  # the restart test replaces the server
    holder["srv"].stop()


def open_pad(browser, srv: ServerProcess, width: int, height: int):
    ctx = browser.new_context(viewport={"width": width, "height": height}, has_touch=True, device_scale_factor=1)
    page = ctx.new_page()
    page.goto(srv.tablet_url)
    page.wait_for_function("() => window.pad && window.pad.state().scene && window.pad.state().live", timeout=20_000)
    time.sleep(0.3)
    return page


def pixel(page, a: float, b: float) -> np.ndarray:
    """RGB of the pad canvas at plane point (a, b) m."""
    return np.array(
        page.evaluate(
            "([a, b]) => { const [x, y] = window.pad.toPx(a, b); const d = window.devicePixelRatio || 1;"
            " return Array.from(document.getElementById('pad').getContext('2d')"
            ".getImageData(Math.round(x * d), Math.round(y * d), 1, 1).data).slice(0, 3); }",
            [a, b],
        ),
        float,
    )


def css_rgb(color: str) -> np.ndarray:
    """#rrggbb or rgb(r,g,b) → array."""
    if color.startswith("#"):
        return np.array([int(color[i : i + 2], 16) for i in (1, 3, 5)], float)
    return np.array([float(c) for c in color[4:-1].split(",")], float)


def centroid(poly) -> tuple[float, float]:
    p = np.asarray(poly, float)
    return float(p[:, 0].mean()), float(p[:, 1].mean())


def pad_px(page, a: float, b: float) -> tuple[float, float]:
    """Page pixel of plane point (a, b)."""
    x, y = page.evaluate("([a, b]) => window.pad.toPx(a, b)", [a, b])
    box = page.locator("#pad").bounding_box()
    return box["x"] + x, box["y"] + y


def stroke_px(page, pts_ab):
    return [pad_px(page, a, b) for a, b in pts_ab]


def set_setting(page, button: str, done) -> None:
    """Tap a pad button until ``done(settings)`` holds (each tap is one server round trip)."""
    for _ in range(30):
        s = page.evaluate("() => window.pad.state().settings")
        if done(s):
            return
        page.locator(button).tap()
        page.wait_for_function("(v) => window.pad.state().settings.version > v", arg=s["version"], timeout=15_000)
    raise AssertionError(f"{button}: setting not reached")


def test_landscape_pad_shows_the_work_cell(browser, server):
    srv = server["srv"]
    page = open_pad(browser, srv, 1024, 768)
    try:
        st = page.evaluate("() => window.pad.state()")
        scene, colors = st["scene"], page.evaluate("() => window.pad.colors")
        assert scene["scene"] == "A" and st["live"]["trained"]
        # Every control is a finger-sized target, and the canvas fills the page below the bar.
        sizes = page.evaluate(
            "() => [...document.querySelectorAll('button')].map(b => [b.id, b.getBoundingClientRect().width,"
            " b.getBoundingClientRect().height])"
        )
        assert all(w >= 44 and h >= 44 for _, w, h in sizes), sizes
        box = page.locator("#pad").bounding_box()
        assert box["width"] >= 1000 and box["height"] >= 550, box
        # The crates (off the default plane): their silhouettes where the geometry puts them.
        for ob in scene["obstacles"]:
            assert ob["section"] is None
            got = pixel(page, *centroid(ob["silhouette"]))
            assert np.abs(got - css_rgb(colors["obstacleSilhouette"])).max() <= 3, (ob["name"], got)
        # The training areas cut by the plane, in their 3D-view colours (tinted).
        left = next(a for a in scene["areas"] if a["name"] == "left")
        assert left["section"] is not None
        want = css_rgb(
            colors["areas"] and "rgb(" + ",".join(str(round(255 - (255 - c) * 0.35)) for c in colors["areas"][0]) + ")"
        )
        got = pixel(page, *centroid(left["section"]))
        assert np.abs(got - want).max() <= 3, got
        got = pixel(page, *centroid(scene["base"]))
        assert np.abs(got - css_rgb(colors["base"])).max() <= 3, got
        # Left and right as the user sees them: the left area (+y) is drawn on the left.
        assert pad_px(page, *centroid(left["section"]))[0] < box["x"] + box["width"] / 2
        path = shot(page, "pad_landscape")
        refresh_doc_picture(path, "pad-landscape.png")
    finally:
        page.context.close()


@pytest.mark.parametrize("width, height", [(1280, 800), (390, 844)])
def test_a_message_does_not_move_the_pad(browser, server, width, height):
    """The message line's space is kept: the canvas (and so the drawing on it) stays where it was
    when a message appears, also one that wraps over several lines on a phone."""
    page = open_pad(browser, server["srv"], width, height)
    try:
        msg = page.locator("#msg")
        page.wait_for_function("() => document.getElementById('msg').textContent === ''", timeout=10_000)
        before = page.locator("#pad").bounding_box()
        page.locator("#join").tap()  # says what Join does, in one long sentence
        page.wait_for_function("() => document.getElementById('msg').textContent.startsWith('Join on')", timeout=5000)
        after = page.locator("#pad").bounding_box()
        shown = msg.bounding_box()
        assert after == before, (before, after)
        assert shown["height"] > 10 and shown["y"] + shown["height"] <= height + 0.5, shown  # visible, on screen
        shot(page, f"pad_message_{width}x{height}")
        page.locator("#join").tap()  # back to Join: off
        page.wait_for_function("() => document.getElementById('msg').textContent.startsWith('Join off')", timeout=5000)
        assert page.locator("#pad").bounding_box() == before
    finally:
        page.context.close()


def test_every_pad_shows_the_same_settings(browser, server):
    srv = server["srv"]
    tablet = open_pad(browser, srv, 1024, 768)
    phone = open_pad(browser, srv, 390, 844)
    try:
        sizes = phone.evaluate(
            "() => [...document.querySelectorAll('button')].map(b => [b.getBoundingClientRect().width,"
            " b.getBoundingClientRect().height])"
        )
        assert all(w >= 44 and h >= 44 for w, h in sizes), sizes
        assert phone.evaluate("() => document.scrollingElement.scrollHeight <= window.innerHeight + 1")
        phone.locator("#plane-horizontal").tap()
        tablet.wait_for_function(
            "() => document.getElementById('plane-horizontal').classList.contains('on')"
            " && window.pad.state().scene.settings.plane === 'horizontal'",
            timeout=5000,
        )
        assert srv.status()["planes"] and phone.evaluate("() => window.pad.state().settings.plane") == "horizontal"
        tablet.locator("#plane-vertical").tap()
        phone.wait_for_function(
            "() => document.getElementById('plane-vertical').classList.contains('on')", timeout=5000
        )
    finally:
        phone.context.close()
        tablet.context.close()


def test_portrait_preview_and_execution(browser, server):
    srv = server["srv"]
    page = open_pad(browser, srv, 768, 1024)
    try:
        assert page.locator("#pad").bounding_box()["height"] >= 700
        # The vertical plane through the crates (x = 0.19 m): their sections appear.
        set_setting(page, "#off-minus", lambda s: s["offset"] <= 0.196)
        page.wait_for_function("() => window.pad.state().scene.obstacles.every(o => o.section)", timeout=5000)
        scene = page.evaluate("() => window.pad.state().scene")
        crate = next(o for o in scene["obstacles"] if o["name"] == "crate_left")
        a_c, _ = centroid(crate["section"])
        # A stroke through the crate, below its top (b = z = 0.33 m).
        pts = [(a_c - 0.18 + 0.30 * k / 24, 0.33) for k in range(25)]
        touch_stroke(page, stroke_px(page, pts))
        page.wait_for_function("() => window.pad.state().preview", timeout=30_000)
        pv = page.evaluate("() => window.pad.state().preview")
        assert any(pv["colliding"]) and any("crate_left" in p for p in pv["collision_pairs"])
        i = pv["colliding"].index(1)
        mid = np.mean(pv["points"][i : i + 2], axis=0)
        time.sleep(0.2)
        got = pixel(page, *mid)
        assert np.abs(got - css_rgb(page.evaluate("() => window.pad.colors.colliding"))).max() <= 40, got
        shot(page, "pad_portrait_colliding")

        # Back to the areas' plane, faster, and round the crates: previewed clear, executed clean.
        set_setting(page, "#off-plus", lambda s: s["offset"] >= 0.39)
        set_setting(page, "#spd-plus", lambda s: s["speed"] >= 0.3)
        pts = [(-0.25 + 0.5 * k / 30, 0.50 + 0.03 * np.sin(np.pi * k / 30)) for k in range(31)]
        touch_stroke(page, stroke_px(page, pts))
        page.wait_for_function("() => window.pad.state().preview", timeout=30_000)
        pv = page.evaluate("() => window.pad.state().preview")
        assert not any(pv["colliding"]) and pv["executable"], pv["collision_pairs"]
        page.locator("#send:not([disabled])").wait_for(timeout=5000)
        path = shot(page, "pad_portrait_preview")
        refresh_doc_picture(path, "pad-portrait.png")
        n = len(srv.status()["trajectories"])
        page.locator("#send").tap()
        s = srv.wait_for(lambda s: len(s["trajectories"]) > n and s["trajectories"][-1]["done"], 60, "the stroke")
        last = s["trajectories"][-1]
        assert last["completed"] and not last["collided"], last
        # The pad says it is done (the "executing" message cleared) and compares with the preview.
        page.wait_for_function(
            "() => /predicted 0 %, actual 0 %/.test(document.getElementById('msg').textContent)", timeout=10_000
        )
        assert "Executing" not in page.locator("#msg").text_content()
        trail = page.evaluate("() => window.pad.state().trail")
        assert len(trail["pts"]) > 10 and not trail["hits"]
        print(f"pad stroke: {last['stop_reason']}, {last['error_mean_mm']:.1f} mm mean", file=sys.stderr)
        shot(page, "pad_portrait_executed")
    finally:
        page.context.close()


def test_restart_on_the_same_port_the_open_pages_recover(browser, server, sessions):
    srv = server["srv"]
    viewer, _client = open_viewer(browser, srv)  # the 3D view: viser's own client reconnects
    page = open_pad(browser, srv, 1024, 768)
    try:
        boot = page.evaluate("() => window.pad.state().live.server")
        t0 = time.monotonic()
        server["srv"] = srv = restart_on_same_port(srv, sessions, EXTRA)
        t_up = time.monotonic() - t0
        # The pad noticed the outage (banner) and comes back by itself, on the new server.
        page.wait_for_function(
            "(b) => { const s = window.pad.state(); return s.live && s.live.server !== b && s.scene &&"
            " document.getElementById('banner').hidden && s.live.trained; }",
            arg=boot,
            timeout=15_000,
        )
        t_back = time.monotonic() - t0
        print(f"restart: server up after {t_up:.1f} s, pad resynchronised after {t_back:.1f} s", file=sys.stderr)
        assert page.evaluate("() => window.pad.state().scene.scene") == "A"
        assert t_back - t_up < 5.0
        # The 3D tab reconnects too (viser's client retries) and gets the scene again.
        srv.wait_for(lambda s: s["cameras"], 20, "the 3D tab to reconnect")
        t_3d = time.monotonic() - t0
        print(f"restart: 3D tab reconnected after {t_3d:.1f} s", file=sys.stderr)
        time.sleep(1.0)
        assert not_blank(shot(viewer, "pad_restart_3d")) > 10.0
    finally:
        page.context.close()
        viewer.context.close()
