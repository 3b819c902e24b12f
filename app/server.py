"""``flexirob serve``: the viser 3D view with its panels, and the tablet endpoint beside it.

:func:`serve` builds one :class:`~app.teaching_app.TeachingApp`, the :class:`~app.scene_view.SceneView`
render loop, the GUI panels (refreshed at ~5 Hz), and the Starlette tablet server on the next
port, prints both URLs and runs until interrupted.
"""

from __future__ import annotations

import os
import signal
import socket
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import viser

from flexirob_core.errors import ServeError

from .panels.execute import ExecutePanel
from .panels.replay import ReplayPanel
from .panels.session import SessionPanel
from .panels.teach import TeachPanel
from .panels.train import TrainPanel
from .path_lines import preview_lines
from .scene_view import SceneView
from .tablet import TabletServer
from .teaching_app import TeachingApp

VISER_STOP_WAIT_S = 0.5  # s: how long a stop waits for viser's server thread (see Running.stop)
PERF_EVERY_S = 2.0  # how often the performance line under the panels is refreshed
HOME_CAMERA = dict(position=(-0.9, -1.2, 1.1), look_at=(0.35, 0.0, 0.3), fov=0.8)  # fov: vertical, rad


def _port_free(host: str, port: int) -> bool:
    """True if a server could listen on (host, port) now.

    Binds the way the real servers do (asyncio and uvicorn set SO_REUSEADDR): connections of
    a stopped server left in TIME_WAIT do not block a restart on the same port, a live
    listener does."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind((host, port))
        except OSError:
            return False
    return True


def _url_host(host: str) -> str:
    return socket.gethostname() if host in ("0.0.0.0", "") else host


@dataclass
class Running:
    app: TeachingApp
    server: viser.ViserServer
    view: SceneView
    tablet: TabletServer
    url: str
    tablet_url: str

    def stop(self, viser_wait_s: float = VISER_STOP_WAIT_S) -> None:
        """The pads first (they show "reconnecting" at once), then the simulation and the
        autosave, then viser; the whole stop stays well within 2 s.

        viser's own stop waits up to 6 s for its event loop, which waits for every accepted
        HTTP connection that has not closed (a browser keeps idle keep-alive connections open:
        the loop waits for them until their 10 s opening timeout). Nothing is left to save by
        then, so viser is stopped in a daemon thread and waited for at most ``viser_wait_s``;
        :func:`serve` then ends the process, which closes those sockets."""
        self.tablet.stop()
        self.view.stop()
        self.app.close()
        stopping = threading.Thread(target=self.server.stop, name="flexirob-viser-stop", daemon=True)
        stopping.start()
        stopping.join(viser_wait_s)


def start(
    scene: str | None = None,
    host: str = "127.0.0.1",
    port: int = 8080,
    tablet_port: int | None = None,
    sessions: str | Path = "sessions",
    max_epochs: int | None = None,
    learner: str = "reservoir",
    render_hz: float = 30.0,
    light: bool = False,
    scenes: str | Path | None = None,
) -> Running:
    tablet_port = port + 1 if tablet_port is None else tablet_port
    for p, what in ((port, "--port"), (tablet_port, "--tablet-port")):
        if not _port_free(host, p):
            raise ServeError(f"{what} {p}: port {p} on {host} is in use")
    # ``scene`` None: --scene was not given — A, unless a recovered session says otherwise.
    app = TeachingApp(
        "A" if scene is None else scene,
        sessions_dir=sessions,
        learner=learner,
        max_epochs=max_epochs,
        scenes_dir=scenes,
        scene_asked=scene is not None,
    )
    server = viser.ViserServer(host=host, port=port, label="flexirob", verbose=False)
    server.gui.configure_theme(control_layout="collapsible", control_width="large", dark_mode=False, show_logo=False)
    if light:
        # Cheaper frames for software WebGL and small tablets: no shadow maps, no environment map.
        server.scene.configure_default_lights(enabled=True, cast_shadow=False)
        server.scene.configure_environment_map(None)
        server.scene.add_light_hemisphere(
            "/lights/sky", sky_color=(255, 255, 255), ground_color=(120, 110, 100), intensity=2.0
        )
    view = SceneView(server, app, rate_hz=render_hz)
    tablet_url = f"http://{_url_host(host)}:{tablet_port}/"
    panels = [
        TeachPanel(server, app, view),
        TrainPanel(server, app, view),
        ExecutePanel(server, app, view, tablet_url),
        SessionPanel(server, app, view),
        ReplayPanel(server, app, view),
    ]
    perf = server.gui.add_markdown("")

    @server.on_client_connect
    def _(client: viser.ClientHandle) -> None:
        client.camera.position = HOME_CAMERA["position"]
        client.camera.look_at = HOME_CAMERA["look_at"]
        client.camera.fov = HOME_CAMERA["fov"]

    @server.on_client_disconnect
    def _(client: viser.ClientHandle) -> None:
        app.client_left(client.client_id)

    def gui_loop() -> None:
        # Panels send only what changed; the performance line changes every time, so it goes
        # out every PERF_EVERY_S (each GUI message costs the page a React re-render).
        perf_t = 0.0
        while True:
            try:
                status = app.status()
                for p in panels:
                    p.refresh(status)
                if time.monotonic() - perf_t >= PERF_EVERY_S:
                    perf_t = time.monotonic()
                    text = (
                        f"<small>render {view.fps:.0f} Hz · simulation ×{app.sim_rate:.2f} real time · "
                        f"{len(server.get_clients())} tab(s)</small>"
                    )
                    if text != perf.content:
                        perf.content = text
            except Exception as exc:  # never let the GUI loop die
                print(f"flexirob serve: GUI refresh error: {type(exc).__name__}: {exc}", file=sys.stderr)
            time.sleep(0.2)

    def extra_status() -> dict:
        cams = {}
        for cid, c in server.get_clients().items():
            cam = c.camera
            cams[str(cid)] = {
                "position": list(map(float, cam.position)),
                "look_at": list(map(float, cam.look_at)),
                "up": list(map(float, cam.up_direction)),
                "fov": float(cam.fov),
                "aspect": float(cam.aspect),
            }
        return {"render_hz": view.fps, "clients": len(cams), "cameras": cams}

    app.extra_status = extra_status
    app.start()
    view.start()
    threading.Thread(target=gui_loop, name="flexirob-gui", daemon=True).start()

    def show_preview(points, colliding, unreachable, approach: int = 0) -> None:
        # The pad's latest preview in 3D too: clear green, contact red, out of reach grey; the
        # approach from the hand to the stroke's start dashed (app/path_lines.py).
        if points is None:
            server.scene.remove_by_name("/scene/preview")
            return
        segs, colors = preview_lines(points, colliding, unreachable, approach)
        server.scene.add_line_segments("/scene/preview", segs, colors, thickness=5.0, thickness_units="screen")

    tablet = TabletServer(
        app, host, tablet_port, settings=getattr(app, "drawing", None), on_preview=show_preview
    ).start()
    return Running(app, server, view, tablet, f"http://{_url_host(host)}:{port}/", tablet_url)


def _ignore_stop_signals() -> dict[int, Any]:
    """From now on SIGINT and SIGTERM do nothing (the stop is under way and bounded); the handlers
    they had. Only the main thread may set handlers: elsewhere nothing changes."""
    if threading.current_thread() is not threading.main_thread():
        return {}
    return {sig: signal.signal(sig, signal.SIG_IGN) for sig in (signal.SIGINT, signal.SIGTERM)}


def serve(fast_exit: bool = True, **kwargs) -> int:
    """Run until Ctrl-C or SIGTERM, then stop everything (autosave included) and exit.

    ``fast_exit``: after the clean stop, end the process at once (``os._exit``): the
    interpreter's own teardown of the native libraries (pybullet, pinocchio, FCL, viser's
    event loop) takes seconds more and saves nothing, and a teacher restarting the server (or
    a supervisor's SIGTERM) expects it gone within 2 s."""
    running = start(**kwargs)
    for message in running.app.messages:  # what start-up did: recovery, a quarantined file …
        print(f"flexirob serve: {message}", flush=True)
    print(f"flexirob serve: 3D view   {running.url}", flush=True)
    print(f"flexirob serve: tablet    {running.tablet_url}", flush=True)
    print(f"flexirob serve: status    {running.tablet_url}api/status", flush=True)
    print("flexirob serve: ready (Ctrl-C to stop)", flush=True)
    try:
        while True:
            time.sleep(0.5)
    except KeyboardInterrupt:
        pass
    finally:
        handlers = _ignore_stop_signals()  # a second Ctrl-C or SIGTERM must not cut the autosave short
        running.stop()
        print("flexirob serve: stopped (session saved)", flush=True)
    if fast_exit:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(0)
    for sig, handler in handlers.items():
        signal.signal(sig, handler)
    return 0
