"""How long ``flexirob serve`` takes to be ready after a restart: onto a new sessions folder, and onto a
recovered session (the autosave of a few minutes of teaching, with its 50 Hz state stream).

    python benchmarks/bench_restart.py [--minutes 5] [--runs 3] [--tab] [--keep DIR] [--stream-hours H]

First a sessions folder is made the way the browser tool makes one: a headless
:class:`~app.teaching_app.TeachingApp` in scene A is taught through its façade by a scripted user
(as the soak's, ``tests/soak_driver.py``: it pulls hand, elbow and wrist through the handle
springs into each area's posture and lets go; then it wiggles the hand in 2 cm circles for
``--wiggle`` simulated seconds while the area records, and finishes it), the network is trained,
three strokes are executed, and the arm is left holding until ``--minutes`` of simulated time are
recorded; then the app is closed (the autosave ``last.flexirob`` with the stream, the journal).
``--stream-hours H`` then repeats the stream up to H hours (a folder used for hours: each restart
carries the stream on, up to its 2 h bound).

Then, ``--runs`` times for each kind (``new folder``, ``recovered session``), ``flexirob serve``
is started as a subprocess on free ports, stopped with SIGTERM, and started again on the same
ports — on a new empty folder, or on a fresh copy of the recovered one. With ``--tab`` a headless
Chromium tab (Playwright, ``/usr/bin/chromium``) is open on the 3D view across the restart, as a
teacher's would be: it reconnects by itself. The second start is timed from the spawn to

* ``ready``: it prints "flexirob serve: ready" (its URLs are printed just before);
* ``answers``: the tablet port's ``/api/status`` and the viser port both answer HTTP 200;
* ``CPU``: the CPU seconds the server process had used when it printed "ready" (what it costs,
  whatever the machine's load).

Prints one line per run and the medians.
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import statistics
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path[:0] = [str(HERE), str(HERE.parent)]

from serve_process import Served, serve  # noqa: E402


def teach_area(user, area: str, wiggle_s: float) -> bool:
    """As the soak's user teaches (``SoakUser.teach``): pull hand, elbow and wrist through their
    springs into ``area``'s reference posture, let go, wait for recording; then wiggle the hand in
    2 cm circles for ``wiggle_s`` simulated seconds and finish the area. True if it was recorded."""
    import numpy as np

    from flexirob_core.cell.posture import reference_posture

    app, kin, client = user.app, user._kin(), 9
    q_ref = reference_posture(kin.robot, app.scene, area)
    q0 = app.snapshot().q
    handles = ("hand", "elbow", "wrist")
    for n in handles:
        app.drag_start(client, n)
    try:
        for a in np.linspace(0.0, 1.0, 80):
            q = q0 + (3 * a**2 - 2 * a**3) * (q_ref - q0)
            for n in handles:
                app.drag_to(client, n, kin.handles[n].point.position(kin.robot, q))
            user.step(0.025)
        goal = kin.handles["hand"].point.position(kin.robot, q_ref)
        user.step_until(lambda: bool(np.linalg.norm(app.handle_position("hand") - goal) < 0.01), 10.0)
        user.step(1.0)
    finally:
        for n in handles:
            app.drag_end(client, n)
    if not user.step_until(lambda: app.status()["mode"] == "impedance", 5.0):
        return False
    h0 = app.handle_position("hand")
    app.drag_start(client, "hand")
    try:
        for u in np.arange(0.0, wiggle_s, 0.025):
            w = 2 * np.pi * u / 4.0  # one circle every 4 s
            app.drag_to(client, "hand", h0 + 0.02 * np.array([np.sin(w), np.cos(w) - 1, 0.3 * np.sin(w)]))
            user.step(0.025)
    finally:
        app.drag_end(client, "hand")
    user.step(0.3)
    app.finish_area()
    return True


def make_session(folder: Path, minutes: float, wiggle_s: float, seed: int = 0) -> str:
    """A sessions folder holding the autosave of ``minutes`` simulated minutes of teaching (module
    docstring); a one-line summary of what it holds."""
    from app.teaching_app import TeachingApp
    from tests.soak_driver import SoakUser

    app = TeachingApp("A", sessions_dir=folder, max_epochs=20, seed=seed, recover=False)
    user = SoakUser(app, seed=seed, sample_every_s=1e9)
    try:
        for area in sorted(app.scene.training_areas):
            for _ in range(3):
                if teach_area(user, area, wiggle_s):
                    break
                user.step(2.0)
        user.train(cancel=False)
        for _ in range(3):
            try:
                user.execute()
            except Exception as exc:  # a refused stroke (unreachable …) is part of normal use
                print(f"  (a stroke was refused: {type(exc).__name__}: {exc})")
            user.step(1.0)
        left = minutes * 60.0 - user._sim_s
        if left > 0:
            user.step(left)
        session = app.session()
    finally:
        user.close()
        app.close()
    stream = session.stream
    rows = len(stream) if stream is not None else 0
    size = (folder / "last.flexirob").stat().st_size
    return (
        f"{len(session.areas)} areas, {session.sample_count} samples, {len(session.events)} events, "
        f"{'trained' if session.model is not None else 'untrained'}, stream {rows} rows "
        f"({rows / 50.0:.0f} s at 50 Hz), last.flexirob {size / 1e6:.1f} MB"
    )


def lengthen_stream(folder: Path, hours: float) -> str:
    """Make the autosave's stream ``hours`` long by repeating it (each restart carries the stream on,
    so a sessions folder used for hours recovers a stream of hours; the bound is 2 h)."""
    from app.replay import concat_streams
    from flexirob_core.persistence.session import load_session, save_session

    path = folder / "last.flexirob"
    session = load_session(path)
    assert session.stream is not None and len(session.stream)
    one = session.stream
    while session.stream.duration < hours * 3600.0 and len(session.stream) < 360_000:
        session.stream = concat_streams(session.stream, one)
    save_session(session, path)
    return f"stream {len(session.stream)} rows ({session.stream.duration / 60:.0f} min), {path.stat().st_size / 1e6:.1f} MB"


def restart(first: Path, second: Path, browser=None) -> Served:
    """Start on ``first``, (open a tab,) SIGTERM, start on ``second`` on the same ports: the second start."""
    one = serve(first)
    page = None
    if browser is not None:
        page = browser.new_context(viewport={"width": 1280, "height": 860}).new_page()
        page.goto(f"http://127.0.0.1:{one.port}/")
        page.wait_for_selector("canvas", timeout=60_000)
        time.sleep(3.0)  # the scene arrives, frames render
    one.proc.send_signal(signal.SIGTERM)
    one.wait()
    two = serve(second, port=one.port)
    if page is not None:
        time.sleep(2.0)  # the tab reconnects and draws (its cost is in the next start, not this one)
        page.context.close()
    two.proc.send_signal(signal.SIGTERM)
    two.wait()
    return two


def main() -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--minutes", type=float, default=5.0, help="simulated minutes the recovered session holds")
    ap.add_argument("--wiggle", type=float, default=40.0, help="simulated seconds of recording per area")
    ap.add_argument("--runs", type=int, default=3, help="restarts of each kind (default 3)")
    ap.add_argument("--tab", action="store_true", help="a headless Chromium tab stays open across the restart")
    ap.add_argument("--keep", type=Path, help="sessions folder to make (or reuse if it has last.flexirob) and keep")
    ap.add_argument("--stream-hours", type=float, help="repeat the recovered stream to this length (≤ the 2 h bound)")
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="flexirob-bench-restart-"))
    browser = pw = None
    try:
        folder = args.keep or tmp / "sessions"
        if not (folder / "last.flexirob").is_file():
            t0 = time.perf_counter()
            print(f"making a recovered session: {args.minutes:g} simulated minutes of teaching in scene A …")
            summary = make_session(folder, args.minutes, args.wiggle)
            print(f"  {summary} ({time.perf_counter() - t0:.0f} s)")
        pristine = tmp / "pristine"
        shutil.copytree(folder, pristine)  # every run restarts on the same files
        if args.stream_hours:
            print(f"  lengthened: {lengthen_stream(pristine, args.stream_hours)}")
        if args.tab:
            from playwright.sync_api import sync_playwright

            pw = sync_playwright().start()
            browser = pw.chromium.launch(executable_path="/usr/bin/chromium", args=["--no-sandbox"])
        results: dict[str, list[Served]] = {"new folder": [], "recovered session": []}
        for k in range(args.runs):
            for kind in results:
                first, second = tmp / f"run-{k}-{kind[:3]}-1", tmp / f"run-{k}-{kind[:3]}-2"
                if kind == "recovered session":
                    shutil.copytree(pristine, first)
                    shutil.copytree(pristine, second)
                two = restart(first, second, browser)
                results[kind].append(two)
                said = next((ln for ln in two.lines if "recovered" in ln), "")
                print(
                    f"  {kind:18s} run {k + 1}: ready {two.ready_s:5.2f} s, both ports answer {two.answers_s:5.2f} s, "
                    f"CPU {two.cpu_ready_s:4.2f} s  {said}",
                    flush=True,
                )
        print(f"load average {os.getloadavg()[0]:.1f}; {'a tab open' if args.tab else 'no tab'}; medians:")
        for kind, rs in results.items():
            print(
                f"  {kind:18s} ready {statistics.median(r.ready_s for r in rs):5.2f} s, "
                f"answers {statistics.median(r.answers_s for r in rs):5.2f} s, "
                f"CPU {statistics.median(r.cpu_ready_s for r in rs):4.2f} s"
            )
    finally:
        if browser is not None:
            browser.close()
        if pw is not None:
            pw.stop()
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
