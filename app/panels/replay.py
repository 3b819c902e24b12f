"""Replay panel: scrub a recording in the 3D view — a second, translucent magenta arm, its handle
forces, the samples recorded so far and the path running — without touching the live robot.

The recording is the current session's state stream so far, or the last recovered or imported
session's (:meth:`TeachingApp.replay <app.teaching_app.TeachingApp.replay>`); what is shown at a
time comes from :meth:`Replay.frame <app.replay.Replay.frame>`. Controls: a time slider and a
"go to" field, play/pause with a speed, previous/next event. Everything the replay draws is under
``/replay`` in the viser scene and is hidden again by *Back to the live robot*; the live arm,
its handles and the panels keep working meanwhile (the replay only reads a copy).

The panel's text states the replayed time, mode and the hand and elbow positions (m) — what the
replay arm shows — so a person (and the browser test) can read where the arm is.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import viser
import yourdfpy
from viser.extras import ViserUrdf

from flexirob_core.errors import FlexirobError
from flexirob_core.robot.model import LWR_SPEC
from flexirob_core.teaching.events import Event

from ..replay import Replay, ReplayFrame
from ..status import StatusJSON

if TYPE_CHECKING:
    from ..scene_view import SceneView
    from ..teaching_app import TeachingApp

SOURCES = {"this session": "current", "loaded session": "loaded"}
SPEEDS = {"0.25×": 0.25, "0.5×": 0.5, "1×": 1.0, "2×": 2.0, "4×": 4.0}
PLAY_HZ = 20.0  # frames a second while playing
FORCE_M_PER_N = 0.005  # a force arrow is 5 mm per N (as in the MCAP export)
ARM_COLOR = (0.85, 0.15, 0.85, 0.55)  # translucent magenta: clearly not the live arm
SAMPLE_COLOR = (243, 156, 18)


def event_words(e: Event) -> str:
    """An event in a few words: the mode it switched to, or what happened."""
    if e.kind == "mode":
        return str(e.to_mode).replace("_", " ")
    return str(e.kind).replace("_", " ")


def _segments(points: np.ndarray) -> np.ndarray:
    return np.stack([points[:-1], points[1:]], axis=1)


def _xyz(v: np.ndarray) -> str:
    return "(" + ", ".join(f"{float(c):.3f}" for c in v) + ")"


class ReplayPanel:
    def __init__(self, server: viser.ViserServer, app: TeachingApp, view: SceneView | None = None) -> None:
        self.app, self.server = app, server
        gui = server.gui
        with gui.add_folder("Replay", expand_by_default=False):
            self.source = gui.add_dropdown("Recording", tuple(SOURCES), initial_value="this session")
            self.enter = gui.add_button("Start replay")
            self.leave = gui.add_button("Back to the live robot", visible=False)
            self.time = gui.add_slider("Time (s)", 0.0, 1.0, 0.01, 0.0, disabled=True)
            self.goto = gui.add_number("Go to (s)", 0.0, step=0.01, disabled=True)
            self.play = gui.add_button("▶ Play", disabled=True)
            self.speed = gui.add_dropdown("Speed", tuple(SPEEDS), initial_value="1×")
            self.jump = gui.add_button_group("Event", ("◀ previous", "next ▶"))
            self.info = gui.add_markdown("Replay what was recorded: the arm, forces, samples and paths.")
        self._replay: Replay | None = None
        self._robot: ViserUrdf | None = None
        self._draw_lock = threading.Lock()
        self._playing = threading.Event()
        self._player: threading.Thread | None = None

        self.enter.on_click(lambda e: self._start(e))
        self.leave.on_click(lambda e: self.stop())
        self.time.on_update(lambda e: self._on_time())
        self.goto.on_update(lambda e: self._go_to(float(self.goto.value)))
        self.play.on_click(lambda e: self._toggle_play())
        self.jump.on_click(lambda e: self._jump(-1 if str(self.jump.value).startswith("◀") else 1))

    # -- entering and leaving ----------------------------------------------------------------
    def _start(self, event: Any) -> None:
        try:
            replay = self.app.replay(SOURCES[str(self.source.value)])
        except FlexirobError as exc:
            if event.client is not None:
                event.client.add_notification("Nothing to replay", str(exc), color="red", auto_close_seconds=6.0)
            return
        self.start(replay)

    def start(self, replay: Replay) -> None:
        """Show ``replay`` from its start (the live robot stays where it is)."""
        self._playing.clear()
        self._replay = replay
        if self._robot is None:
            urdf = yourdfpy.URDF.load(
                Path(LWR_SPEC.urdf),
                build_scene_graph=True,
                load_meshes=True,
                build_collision_scene_graph=False,
                load_collision_meshes=False,
                filename_handler=lambda f: yourdfpy.filename_handler_magic(f, dir=Path(LWR_SPEC.urdf).parent),
            )
            self._robot = ViserUrdf(self.server, urdf, root_node_name="/replay/robot", mesh_color_override=ARM_COLOR)
        self._robot.show_visual = True
        with self.server.atomic():
            self.time.min, self.time.max = replay.t_start, max(replay.t_end, replay.t_start + 0.01)
            for h in (self.time, self.goto, self.play):
                h.disabled = False
            self.enter.visible, self.leave.visible = False, True
        self._set_time(replay.t_start)
        self.show(replay.t_start)

    def stop(self) -> None:
        """Leave replay: stop playing, hide everything the replay drew (the live robot is as it was)."""
        self._playing.clear()
        self._replay = None
        if self._robot is not None:
            self._robot.show_visual = False
        self.server.scene.remove_by_name("/replay/forces")
        self.server.scene.remove_by_name("/replay/samples")
        self.server.scene.remove_by_name("/replay/planned")
        self.server.scene.remove_by_name("/replay/executed")
        for h in (self.time, self.goto, self.play):
            h.disabled = True
        self.play.label = "▶ Play"
        self.jump.options = ("◀ previous", "next ▶")  # type: ignore[misc]
        self.enter.visible, self.leave.visible = True, False
        self.info.content = "Replay what was recorded: the arm, forces, samples and paths."

    # -- scrubbing ---------------------------------------------------------------------------
    def _set_time(self, t: float) -> None:
        """Move the slider (its update callback draws the frame)."""
        self.time.value = float(t)  # type: ignore[misc]  # settable at run time (viser 1.1 types say read-only)

    def _on_time(self) -> None:
        self.show(float(self.time.value))

    def _go_to(self, t: float) -> None:
        replay = self._replay
        if replay is not None and np.isfinite(t):
            self._set_time(float(np.clip(t, replay.t_start, replay.t_end)))

    def _jump(self, direction: int) -> None:
        replay = self._replay
        if replay is None:
            return
        t = replay.next_event(float(self.time.value), direction)
        if t is not None:
            self._set_time(t)

    def _name_events(self, replay: Replay, t: float) -> None:
        """The event buttons name the event they jump to ("◀ 12.3 s gravity compensation")."""
        prev, nxt = replay.event_after(t, -1), replay.event_after(t, 1)
        options = (
            "◀ previous: none" if prev is None else f"◀ {prev.t:.1f} s {event_words(prev)}",
            "next ▶: none" if nxt is None else f"{nxt.t:.1f} s {event_words(nxt)} ▶",
        )
        if tuple(self.jump.options) != options:
            self.jump.options = options  # type: ignore[misc]

    def _toggle_play(self) -> None:
        if self._playing.is_set():
            self._playing.clear()
            return
        if self._replay is None:
            return
        self._playing.set()
        self.play.label = "⏸ Pause"
        self._player = threading.Thread(target=self._run_player, name="flexirob-replay", daemon=True)
        self._player.start()

    def _run_player(self) -> None:
        last = time.monotonic()
        while self._playing.is_set():
            time.sleep(1.0 / PLAY_HZ)
            replay = self._replay
            if replay is None:
                break
            now = time.monotonic()
            t = float(self.time.value) + (now - last) * SPEEDS.get(str(self.speed.value), 1.0)
            last = now
            self._set_time(min(t, replay.t_end))
            if t >= replay.t_end:
                break
        self._playing.clear()
        self.play.label = "▶ Play"

    def show(self, t: float) -> ReplayFrame | None:
        """Draw the replay at ``t`` (s); the frame drawn, or None when not replaying."""
        replay = self._replay
        if replay is None or self._robot is None:
            return None
        with self._draw_lock:
            frame = replay.frame(t)
            self._draw(frame)
            self._name_events(replay, frame.t)
        return frame

    def _draw(self, f: ReplayFrame) -> None:
        scene = self.server.scene
        assert self._robot is not None
        with self.server.atomic():
            self._robot.update_cfg(np.asarray(f.state.q, float))
            arrows = [
                (f.attach[h], f.attach[h] + FORCE_M_PER_N * force)
                for h, force in f.state.force.items()
                if h in f.attach and float(np.linalg.norm(force)) > 0.05
            ]
            if arrows:
                scene.add_line_segments(
                    "/replay/forces", np.array(arrows), colors=(192, 57, 43), thickness=6.0, thickness_units="screen"
                )
            else:
                scene.remove_by_name("/replay/forces")
            if len(f.samples):
                scene.add_point_cloud(
                    "/replay/samples",
                    f.samples.astype(np.float32),
                    np.tile(np.array(SAMPLE_COLOR, np.uint8), (len(f.samples), 1)),
                    point_size=0.008,
                    point_shape="circle",
                )
            else:
                scene.remove_by_name("/replay/samples")
            if f.planned is not None and len(f.planned) >= 2:
                scene.add_line_segments(
                    "/replay/planned",
                    _segments(f.planned),
                    colors=(127, 140, 141),
                    thickness=3.0,
                    thickness_units="screen",
                )
            else:
                scene.remove_by_name("/replay/planned")
            if len(f.executed) >= 2:
                scene.add_line_segments(
                    "/replay/executed",
                    _segments(f.executed),
                    colors=(231, 76, 60) if f.collided else (39, 174, 96),
                    thickness=5.0,
                    thickness_units="screen",
                )
            else:
                scene.remove_by_name("/replay/executed")
        s = f.state
        forces = ", ".join(f"{h} {np.linalg.norm(v):.1f} N" for h, v in s.force.items() if np.linalg.norm(v) > 0.05)
        assert self._replay is not None
        text = (
            f"**Replay t = {s.t:.2f} s** of {self._replay.t_start:.2f}–{self._replay.t_end:.2f} s · "
            f"{s.mode.replace('_', ' ')}  \n"
            f"hand {_xyz(s.hand_position)} m  \nelbow {_xyz(s.elbow_position)} m  \n"
            f"forces: {forces or 'none'} · samples so far: {len(f.samples)}"
            + (f"  \n⚠ contact: {', '.join(f'{a}–{b}' for a, b in s.collision_pairs)}" if s.collision_pairs else "")
        )
        self.info.content = text

    def refresh(self, status: StatusJSON) -> None:
        """Nothing of the live status shows here: a replay reads only its recording."""
