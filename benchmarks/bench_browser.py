"""Browser benchmark of ``flexirob serve``: scene update rate in the browser and drag-to-motion
latency, idle and while a training run is going (a script, not a test).

    python benchmarks/bench_browser.py [--seconds 5] [--no-light] [--quick]

What it does: teaches setup A with the virtual tutor (headless), puts that session where the
server recovers it, starts ``flexirob serve`` on free ports, opens the 3D view in Debian's
headless Chromium (software WebGL) and measures, once idle and once while training runs
(``--max-epochs 1000`` so that it lasts):

* **update rate**: viser message batches per second that reach the page while the robot
  moves (an init script counts the ``message`` events of viser's WebSocket worker), and the
  page's requestAnimationFrame rate;
* **drag-to-motion latency**: a mouse step on the hand handle's z arrow → the server applies a
  spring force (first ``/api/status`` with force > 0.5 N) → the hand has moved ≥ 1 mm.
  Each sample: mouse down on the arrow, one move of 4 cm, poll every ~2 ms, release.

Prints a JSON summary (medians and 90th percentiles).
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.browser.helpers import (HANDLE_SCALE, ServerProcess, canvas_size, handle_grip, launch,  # noqa: E402
                                   open_viewer, project)

COUNTER = """
(() => {
  // viser's client talks to its WebSocket inside a Web Worker: count what the worker hands the page.
  window.__wsMessages = 0;
  const Orig = window.Worker;
  window.Worker = function (...args) {
    const w = new Orig(...args);
    w.addEventListener('message', () => { window.__wsMessages++; });
    return w;
  };
  window.Worker.prototype = Orig.prototype;
})();
"""

RAF = ("(ms) => new Promise(r => { let n = 0; const t0 = performance.now();"
       " function f() { n++; if (performance.now() - t0 < ms) requestAnimationFrame(f); else r(n * 1000 / ms); }"
       " requestAnimationFrame(f); })")


def pct(v, q):
    return float(np.percentile(v, q)) if v else None


def update_rate(page, server, client, seconds: float) -> dict:
    """Messages/s reaching the page while the arm is kept moving by a slow back-and-forth drag."""
    (gx, gy), p = handle_grip(server, page, client, "hand", 1)
    s = server.status()
    w, h = canvas_size(page)
    grip = p + 0.85 * HANDLE_SCALE * np.eye(3)[1]
    page.mouse.move(gx, gy)
    page.mouse.down()
    n0 = page.evaluate("() => window.__wsMessages")
    t0 = time.perf_counter()
    k = 0
    while time.perf_counter() - t0 < seconds:
        off = 0.06 * np.sin(2 * np.pi * 0.5 * (time.perf_counter() - t0))
        x, y = project(s, client, grip + off * np.eye(3)[1], w, h)
        page.mouse.move(x, y)
        k += 1
        time.sleep(0.03)
    n1 = page.evaluate("() => window.__wsMessages")
    dt = time.perf_counter() - t0
    page.mouse.up()
    fps = page.evaluate(RAF, 2000)
    return {"ws_messages_per_s": (n1 - n0) / dt, "raf_fps": fps, "mouse_moves_per_s": k / dt,
            "server_render_hz": server.status().get("render_hz")}


def latencies(page, server, client, n: int) -> dict:
    force_ms, motion_ms = [], []
    for i in range(n):
        server.wait_for(lambda s: s["drag_owner"] is None and max(s["forces"].values()) < 0.5, 10, "release")
        time.sleep(0.6)
        (gx, gy), p = handle_grip(server, page, client, "hand", 2)
        s = server.status()
        w, h = canvas_size(page)
        grip = p + 0.85 * HANDLE_SCALE * np.eye(3)[2]
        page.mouse.move(gx, gy)
        page.mouse.down()
        time.sleep(0.3)  # drag start reaches the server
        x, y = project(s, client, grip + 0.04 * np.array([0, 0, 1.0 if i % 2 == 0 else -1.0]), w, h)
        hand0 = np.array(server.status()["hand"])
        t0 = time.perf_counter()
        page.mouse.move(x, y)
        t_force = t_motion = None
        while time.perf_counter() - t0 < 2.0 and t_motion is None:
            st = server.status()
            now = time.perf_counter()
            if t_force is None and st["forces"]["hand"] > 0.5:
                t_force = now
            if np.linalg.norm(np.array(st["hand"]) - hand0) >= 0.001:
                t_motion = now
            time.sleep(0.002)
        page.mouse.up()
        if t_force is not None:
            force_ms.append(1000 * (t_force - t0))
        if t_motion is not None:
            motion_ms.append(1000 * (t_motion - t0))
    return {"n": n, "to_force_ms_median": pct(force_ms, 50), "to_force_ms_p90": pct(force_ms, 90),
            "to_motion_ms_median": pct(motion_ms, 50), "to_motion_ms_p90": pct(motion_ms, 90),
            "missed": n - len(motion_ms)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--samples", type=int, default=8)
    ap.add_argument("--no-light", action="store_true", help="full rendering (shadows, environment map)")
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    if args.quick:
        args.seconds, args.samples = 2.0, 3
    from flexirob_core.pipeline import teach
    from flexirob_core.session import save_session
    from playwright.sync_api import sync_playwright

    work = Path(tempfile.mkdtemp(prefix="flexirob-bench-"))
    sessions = work / "sessions"
    sessions.mkdir()
    t = time.perf_counter()
    session = teach("A", seed=0)
    save_session(session, sessions / "last.flexirob")
    print(f"taught setup A headless ({session.sample_count} samples) in {time.perf_counter() - t:.1f} s",
          file=sys.stderr)
    server = ServerProcess(sessions, max_epochs=1000, extra=() if args.no_light else ("--light",))
    out = {"machine": f"{platform.machine()}, {os.cpu_count()} cores, {platform.python_version()}",
           "rendering": "full" if args.no_light else "--light", "browser": "headless chromium, swiftshader"}
    try:
        with sync_playwright() as p:
            b = launch(p)
            ctx = b.new_context(viewport={"width": 1280, "height": 860})
            ctx.add_init_script(COUNTER)
            page = ctx.new_page()
            before = set(server.status()["cameras"])
            page.goto(server.url)
            s = server.wait_for(lambda s: set(s["cameras"]) - before, 30, "client")
            client = max(set(s["cameras"]) - before, key=int)
            time.sleep(3)
            out["idle"] = {**update_rate(page, server, client, args.seconds),
                           **latencies(page, server, client, args.samples)}
            server.wait_for(lambda s: s["mode"] in ("holding", "impedance", "gravity_compensation"), 10, "mode")
            if server.status()["mode"] != "holding":
                page.get_by_role("button", name="Discard last area").click() if server.status()["mode"] == "impedance" else None
                server.wait_for(lambda s: s["mode"] == "holding", 10, "holding")
            page.get_by_role("button", name="Train network").click()
            server.wait_for(lambda s: s["training"]["state"] == "running" and s["training"]["epoch"] >= 1, 30,
                            "training to run")
            out["training"] = {**update_rate(page, server, client, args.seconds),
                               **latencies(page, server, client, args.samples)}
            st = server.status()["training"]
            out["training"]["still_training_at_end"] = st["state"] == "running"
            out["training"]["epoch_at_end"] = st["epoch"]
            b.close()
    finally:
        server.stop()
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
