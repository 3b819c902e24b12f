"""Helpers of the browser tests: start ``flexirob serve`` on free ports, poll its status, launch
Debian's Chromium through Playwright, project 3D points to page pixels from the camera the
server set, and drag transform-control handles with the mouse."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
ARTIFACTS = ROOT / "test-artifacts"


def shot(page, name: str) -> Path:
    """Screenshot the page into ``test-artifacts/<name>.png``; returns its path."""
    ARTIFACTS.mkdir(exist_ok=True)
    path = ARTIFACTS / f"{name}.png"
    page.screenshot(path=str(path))
    return path


def refresh_doc_picture(screenshot: Path, name: str) -> None:
    """Copy a test's screenshot over ``docs/<name>`` — only when FLEXIROB_REFRESH_DOCS=1, so a
    test run leaves the working tree as it found it (the screenshot stays in test-artifacts/)."""
    if os.environ.get("FLEXIROB_REFRESH_DOCS") == "1":
        (ROOT / "docs" / name).write_bytes(Path(screenshot).read_bytes())


CHROMIUM = "/usr/bin/chromium"
CHROMIUM_FLAGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
]
VIEW_QUERY = ""  # e.g. "?fixedDpr=0.5" (viser: render the 3D canvas at lower resolution)
HANDLE_SCALE = 0.35  # app.handles.HANDLE_SCALE
SQUARE_AT = 0.243  # app.handles.SQUARE_AT: a gizmo's plane square centre, in units of its scale


def free_port_pair() -> int:
    """A port p such that p and p + 1 are free on 127.0.0.1."""
    for _ in range(50):
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            p = s.getsockname()[1]
        if p < 65000:
            try:
                with socket.socket() as s2:
                    s2.bind(("127.0.0.1", p + 1))
                return p
            except OSError:
                continue
    raise RuntimeError("no free port pair")


class ServerProcess:
    def __init__(
        self,
        sessions: Path,
        max_epochs: int = 40,
        scene: str = "A",
        extra: tuple[str, ...] = (),
        port: int | None = None,
    ) -> None:
        self.port = free_port_pair() if port is None else port
        self.url = f"http://127.0.0.1:{self.port}/"
        self.tablet_url = f"http://127.0.0.1:{self.port + 1}/"
        self.log = open(sessions.parent / f"serve-{self.port}.log", "a")
        self.proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "app",
                "serve",
                "--scene",
                scene,
                "--port",
                str(self.port),
                "--sessions",
                str(sessions),
                "--max-epochs",
                str(max_epochs),
                *extra,
            ],
            cwd=ROOT,
            stdout=self.log,
            stderr=subprocess.STDOUT,
        )
        deadline = time.monotonic() + 60
        while True:
            if self.proc.poll() is not None:
                raise RuntimeError(f"flexirob serve exited with {self.proc.returncode}; see {self.log.name}")
            try:
                self.status()
                break
            except OSError:
                if time.monotonic() > deadline:
                    self.stop()
                    raise RuntimeError("flexirob serve did not become ready within 60 s")
                time.sleep(0.2)

    def modes_since(self, s: dict, t0: float) -> list[str]:
        """The modes the arm switched to after simulated time ``t0`` (the status keeps the last 12)."""
        return [m for t, m in s["mode_log"] if t > t0]

    def status(self) -> dict:
        with urllib.request.urlopen(self.tablet_url + "api/status", timeout=5) as r:
            return json.load(r)

    def wait_for(self, predicate, timeout: float, what: str, interval: float = 0.1) -> dict:
        deadline = time.monotonic() + timeout
        while True:
            s = self.status()
            if predicate(s):
                return s
            if time.monotonic() > deadline:
                raise AssertionError(
                    f"timed out after {timeout} s waiting for {what}; last status: "
                    f"mode={s['mode']} samples={s['sample_count']} areas={s['areas']} "
                    f"drag_owner={s.get('drag_owner')} teaching={s.get('teaching', {}).get('blocked')} "
                    f"training={s['training']} messages={s['messages']} forces={s.get('forces')} "
                    f"hand={s.get('hand')} elbow={s.get('elbow')} t={s.get('t')} mode_log={s.get('mode_log', [])[-4:]}"
                )
            time.sleep(interval)

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(15)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self.log.close()


def project(status: dict, client: str, point, width: int, height: int) -> tuple[float, float]:
    """Pixel (x, y) in the 3D canvas of a world point, from the camera the server reports."""
    cam = status["cameras"][client]
    pos, look, up = (np.asarray(cam[k], float) for k in ("position", "look_at", "up"))
    f = look - pos
    f /= np.linalg.norm(f)
    r = np.cross(f, up)
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    d = np.asarray(point, float) - pos
    xc, yc, zc = d @ r, d @ u, d @ f
    t = np.tan(cam["fov"] / 2.0)
    return (xc / (zc * t * width / height) + 1) / 2 * width, (1 - yc / (zc * t)) / 2 * height


def slide(
    server: ServerProcess, page, status: dict, client: str, move, start, delta, force: str, steps: int = 10
) -> float:
    """Move the pointer (``move(x, y)``: the mouse's or a finger's) from world point ``start`` by
    ``delta`` (m) in ``steps`` steps of 50 ms, as projected on the page; returns the largest pull
    on ``force`` (N) the status showed meanwhile — a pull is transient: the arm catches up with
    a pointer that stops."""
    w, h = canvas_size(page)
    peak = 0.0
    for k in range(1, steps + 1):
        move(*project(status, client, np.asarray(start) + k / steps * np.asarray(delta), w, h))
        time.sleep(0.05)
        peak = max(peak, server.status()["forces"].get(force, 0.0))
    return peak


def pulled(server: ServerProcess, peak: float, force: str, above: float, what: str) -> dict:
    """The status once ``force`` has pulled with more than ``above`` N (during the slide or after)."""
    return server.wait_for(lambda s: max(peak, s["forces"].get(force, 0.0)) > above, 10, what)


def canvas_size(page) -> tuple[int, int]:
    """CSS size of viser's 3D canvas (the largest canvas on the page)."""
    return tuple(
        page.evaluate(
            "() => { const c = [...document.querySelectorAll('canvas')].sort((a, b) => b.clientWidth * b.clientHeight"
            " - a.clientWidth * a.clientHeight)[0]; return [c.clientWidth, c.clientHeight]; }"
        )
    )


def newest_client(status: dict) -> str:
    return max(status["cameras"], key=int)


def camera_axes(status: dict, client: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(forward, right, true up) of the tab's camera, as app.handles.camera_axes computes them."""
    cam = status["cameras"][client]
    f = np.asarray(cam["look_at"], float) - np.asarray(cam["position"], float)
    f /= np.linalg.norm(f)
    r = np.cross(f, np.asarray(cam["up"], float))
    r /= np.linalg.norm(r)
    return f, r, np.cross(r, f)


def square_offset(status: dict, client: str, handle: str) -> np.ndarray:
    """World offset of a handle's square (the part to grab) from its point (app.handles.handle_frame)."""
    if handle == "floor":
        return SQUARE_AT * HANDLE_SCALE * np.array([1.0, 1.0, 0.0])
    _, r, u = camera_axes(status, client)
    return SQUARE_AT * HANDLE_SCALE * ((r + u) if handle == "hand" else (-r + u))


def handle_grip(
    server: ServerProcess, page, client: str, handle: str, axis: int | None = None
) -> tuple[tuple[float, float], np.ndarray]:
    """Pixel of the handle's square (it faces the camera: a drag moves in that plane) and its world centre.

    ``handle``: "hand", "elbow", or "floor" (the hand's depth handle on the table). ``axis`` is
    kept for older callers and ignored."""
    s = server.status()
    w, h = canvas_size(page)
    p = np.asarray(s["hand" if handle == "floor" else handle], float)
    if handle == "floor":
        p = np.array([p[0], p[1], 0.002])
    grip = p + square_offset(s, client, handle)
    return project(s, client, grip, w, h), grip


def drag_handle(
    server: ServerProcess,
    page,
    client: str,
    handle: str,
    axis: int,
    offsets_m,
    step_s: float = 0.05,
    release: bool = True,
) -> None:
    """Grab the handle's square and move the mouse through the given offsets (m along world ``axis``;
    the handle moves by their part in the plane facing the camera)."""
    (gx, gy), grip = handle_grip(server, page, client, handle)
    s = server.status()
    w, h = canvas_size(page)
    ax = np.eye(3)[axis]
    page.mouse.move(gx, gy)
    time.sleep(0.1)
    page.mouse.down()
    for off in offsets_m:
        x, y = project(s, client, grip + off * ax, w, h)
        page.mouse.move(x, y, steps=2)
        time.sleep(step_s)
    if release:
        page.mouse.up()


def launch(playwright):
    return playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_FLAGS)


def open_viewer(browser, server: ServerProcess, previous: set[str] | None = None, query: str = VIEW_QUERY, **context):
    """A page on the 3D view, once the server sees its client; returns (page, client id).

    ``context``: Playwright context options (default a 1280×860 desktop window; e.g.
    ``viewport=…, has_touch=True`` for a tablet)."""
    # A context of its own per tab: like a separate browser window (no background-tab throttling).
    options = {"viewport": {"width": 1280, "height": 860}, "accept_downloads": True, **context}
    page = browser.new_context(**options).new_page()
    before = set(server.status()["cameras"]) if previous is None else previous
    page.goto(server.url + query)
    s = server.wait_for(lambda s: set(s["cameras"]) - before, 30, "the page's viser client to connect")
    client = max(set(s["cameras"]) - before, key=int)
    page.wait_for_selector("canvas", timeout=30_000)
    time.sleep(2.5)  # the scene arrives and the first frames render
    close = page.locator(".mantine-Notification-root button").first  # "software WebGL" notice
    if close.count():
        close.click()
    return page, client


def not_blank(png_path: Path) -> float:
    """Standard deviation of the screenshot's pixel values (0 = a blank image)."""
    from PIL import Image

    im = np.asarray(Image.open(png_path).convert("L"), float)
    return float(im.std())


# ---- the drawing pad (tests/browser/test_pad_browser.py) --------------------------------------
#: A session of scene A taught by the virtual tutor on the simulated robot and trained, made by
#: :func:`make_trained_session` (teaching takes minutes on a busy machine, so it is kept).
TRAINED_A = ROOT / "tests" / "data" / "trained_A.flexirob"


def make_trained_session(path: Path = TRAINED_A, max_epochs: int = 20) -> Path:
    """Teach scene A with the virtual tutor (forces on the simulated robot), train the
    reservoir for ``max_epochs`` epochs and save the session to ``path``."""
    from flexirob_core.evaluation.pipeline import teach, train
    from flexirob_core.persistence.session import save_session

    session = teach("A")
    train(session, "reservoir", max_epochs=max_epochs)
    return save_session(session, path)


def restart_on_same_port(server: ServerProcess, sessions: Path, extra: tuple[str, ...] = ()) -> ServerProcess:
    """Stop ``server`` and start a new ``flexirob serve`` on the same ports at once."""
    server.stop()
    return ServerProcess(sessions, extra=extra, port=server.port)


class Finger:
    """One finger on a touch screen (CDP touch events: the page sees pointer events of
    pointerType "touch", as on a tablet), down at page pixel (x, y) until :meth:`lift`.
    The context needs has_touch=True."""

    def __init__(self, page, x: float, y: float) -> None:
        self.page = page
        self.cdp = page.context.new_cdp_session(page)
        self._send("touchStart", [{"x": x, "y": y}])

    def _send(self, kind: str, points: list[dict]) -> None:
        self.cdp.send("Input.dispatchTouchEvent", {"type": kind, "touchPoints": points})

    def move(self, x: float, y: float) -> None:
        self._send("touchMove", [{"x": x, "y": y}])

    def lift(self) -> None:
        self._send("touchEnd", [])
        self.cdp.detach()


def touch_stroke(page, points_px, step_s: float = 0.01) -> None:
    """Draw with one finger through page pixels (see :class:`Finger`)."""
    finger = Finger(page, *points_px[0])
    for x, y in points_px[1:]:
        finger.move(x, y)
        time.sleep(step_s)
    finger.lift()


def pad_points_px(page, pts_ab, frame=None):
    """Page pixels of drawing-plane points (a, b) m on the pad (``frame``: the pad's iframe
    when it is embedded in the 3D view's panel; its ``window.pad.toPx`` maps plane metres to
    canvas pixels). Strokes drawn through these land where the scene's geometry says."""
    target = frame or page
    target.wait_for_function("() => window.pad && window.pad.state().scene", timeout=20_000)
    canvas = target.locator("#pad").bounding_box()  # in page coordinates, also inside a frame
    out = []
    for a, b in pts_ab:
        x, y = target.evaluate("([a, b]) => window.pad.toPx(a, b)", [float(a), float(b)])
        out.append((canvas["x"] + x, canvas["y"] + y))
    return out


def pad_frame(page):
    """The Frame of the pad embedded in the 3D view's panel."""
    return next(f for f in page.frames if "embedded=1" in f.url)
