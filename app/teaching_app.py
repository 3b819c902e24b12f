"""The browser teaching tool's façade: one work cell, shared by every browser tab.

:class:`TeachingApp` owns the :class:`~flexirob_core.cell.workcell.WorkCell` and everything
around it that is not drawing: the drag-ownership rule (one tab drags at a time), the
background training worker, the executor, waypoints and messages. The simulation thread is
:mod:`app.sim_loop`, the files (autosave, journal, recovery, export/import) are
:mod:`app.session_store`, and what the pages show is typed in :mod:`app.status`. The panels,
the 3D view (:mod:`app.scene_view`) and the tablet endpoint call only the methods and
read-only properties here; none of them touches the work cell or a lock.

Locks, always taken in this order (never the other way round):

``_scene_lock``
    serialises what replaces the work cell or changes the session's data — scene start,
    switch, reset, import, finish/discard an area, start training, execute. The new journal is
    created inside it, so exactly one journal is live and it is the file on disk.
``store.save_lock``
    serialises autosaves (a later copy of the session is also written later).
``_lock`` (the simulation lock)
    held by the simulation thread for one 10 ms chunk, and by commands and the render loop
    for a short copy. Nothing slow runs under it: processes are started, cancelled and joined,
    work cells built, files written and the viser scene updated outside it.

Robotics lives in :mod:`flexirob_core`; this module only wires it up.
"""

from __future__ import annotations

import dataclasses
import os
import sys
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from flexirob_core.cell.guided_pull import GuidedPull
from flexirob_core.cell.posture import (
    collision_free_start,
    constraint_satisfied,
    constraint_words,
    elbow_swivel,
    posture_check,
    swivel_target,
)
from flexirob_core.cell.scene import Scene
from flexirob_core.cell.workcell import GRAB, WorkCell
from flexirob_core.errors import AppError, DragRefused, FlexirobError, SceneError
from flexirob_core.execution.executor import Executor
from flexirob_core.execution.trajectory import DrawingPlane
from flexirob_core.execution.trajectory import Path as TaskPath
from flexirob_core.learning.base import FitProgress, Learner
from flexirob_core.learning.training_worker import TOOL_START, TrainingWorker
from flexirob_core.persistence.journal import EVENTS_KEPT, SessionJournal
from flexirob_core.persistence.session import Session
from flexirob_core.persistence.stream import StateStream
from flexirob_core.teaching.events import Event
from flexirob_core.teaching.interaction_controller import CommandRefused, InteractionThresholds, Mode
from flexirob_core.teaching.recorder import AreaRecord, Recorder, undertrained_areas

from .drag_trace import DragTrace
from .drawing import DrawingSettings, stroke_task_path
from .replay import LiveStream, Replay
from .scene_choice import SceneChoice
from .session_store import AUTOSAVE_NAME, SESSION_SUFFIX, SessionStore, upload_name
from .sim_loop import CHUNK_MS, SimLoop, TimedRLock
from .status import (
    AppStatus,
    ExecutionTrail,
    Samples,
    Snapshot,
    StatusJSON,
    TrainingState,
    TrajectoryRecord,
    TrajectoryStatus,
    TrajectoryView,
)
from .wording import link_words, way_words

__all__ = [
    "AUTOSAVE_NAME",
    "SESSION_SUFFIX",
    "AppError",
    "DragRefused",
    "Snapshot",
    "TeachingApp",
    "TrajectoryRecord",
]

SIM_CHUNK_MS = CHUNK_MS
TRAINING_NICE = 10  # the training process yields the CPU to the UI (simulation, render loop, browser)
MAX_TRAJECTORIES = 20  # trajectories kept for the page
MAX_WAYPOINTS = 200
MAX_MESSAGES = 50
MIN_SPEED, MAX_SPEED = 0.01, 0.5  # m/s, a stroke's or waypoint path's speed
PULL_S = 2.0  # s (simulated): a slider's spring pull lasts this long after the slider last moved
PULL_HANDLES = ("hand", "elbow", "wrist")  # the points a slider's pull acts on
#: The links a press in the 3D view can take hold of (every link that moves; not the base).
GRAB_LINKS = tuple(f"lwr_link_{k}" for k in range(1, 8))
NOT_OWNER = "not-owner"  # the recording block of a tab that is not the one teaching
OUTSIDE_BOXES = "outside-boxes"  # the recording block while the hand is in no training box
CONTACT = "contact"  # the recording block while the arm touches (or nearly touches) an obstacle
CONTACT_MARGIN_M = 0.002  # m: recording does not start with a link nearer than this to an obstacle
SHAPE_POSTURE = "shape-posture"  # the recording block after *Bring the hand* left the posture ✗
BRING_SPEED = 0.2  # m/s: peak speed of *Bring the hand*'s target
SETTLE_S = 3.0  # s (simulated): at most this long a let-go handle's spring holds where the pointer left it
SETTLE_TOLERANCE_M = 0.005  # m: ... or until the point is this near it and the arm still
#: The browser knows when a person holds the arm (a handle's mouse button is down), so a drag
#: switches to gravity compensation however small its spring force (docs/teaching.md).
BROWSER_THRESHOLDS = InteractionThresholds(hold_switches=True)


def _check_speed(speed: float) -> float:
    speed = float(speed)
    if not (np.isfinite(speed) and MIN_SPEED <= speed <= MAX_SPEED):
        raise AppError(f"speed must be between {MIN_SPEED} and {MAX_SPEED} m/s, got {speed}")
    return speed


class TeachingApp:
    """See the module docstring. ``scene``: a scene name (A, B, C, D, D*, or one of ``scenes_dir``)
    or a .toml path; ``scenes_dir``: the scenes folder the selector offers (None: ``$FLEXIROB_SCENES``
    or the shipped one) — see :mod:`app.scene_choice`.

    ``recover``: start on the recovered session of ``sessions_dir`` (its interrupted journal or its
    autosave) if there is one, whatever ``scene`` says — unless ``scene_asked`` (the user typed
    ``--scene``) and the recovered session is of another scene: then ``scene`` starts afresh and the
    recovered session is kept as a dated file, one click away (*Back to the previous session*)."""

    def __init__(
        self,
        scene: str = "A",
        sessions_dir: str | Path = "sessions",
        learner: str = "reservoir",
        max_epochs: int | None = None,
        seed: int = 0,
        recover: bool = True,
        scenes_dir: str | Path | None = None,
        scene_asked: bool = False,
    ) -> None:
        self._lock = TimedRLock()
        self._scene_lock = threading.RLock()
        self.store = SessionStore(sessions_dir)
        self.learner_name = learner
        self.max_epochs = max_epochs
        self.seed = seed
        self._messages: list[str] = []  # what happened, newest last (shown in the page)
        self._messages_lock = threading.Lock()
        self._learner: Learner | None = None
        self._model: tuple[dict, dict[str, np.ndarray]] | None = None  # the learner's export (for saving)
        self._training = TrainingState()
        self._worker: TrainingWorker | None = None
        self._executor: Executor | None = None
        self._trajectories: list[TrajectoryRecord] = []
        self._current: TrajectoryRecord | None = None
        self._waypoints: list[np.ndarray] = []
        self._drag_owner: int | None = None
        self._dragging: set[str] = set()
        self._teacher: int | None = None  # the tab that teaches (its moves record); None: the next to drag
        self._pull: _Pull | None = None  # a spring pull on the arm (a slider, or *Bring the hand*)
        self._touch_q: np.ndarray | None = None  # the posture the contact gate's reason was computed at
        #: The teaching tab's camera direction (world; None: the start view): direction words face it.
        self.view_forward: np.ndarray | None = None
        self._undo: AreaRecord | None = None  # the last discarded finished area (Undo brings it back)
        self._previous: tuple[Path, str] | None = None  # the session kept at the last scene switch, its scene
        self._quality: dict[int, AreaQuality] = {}  # per finished area (by id): its teaching quality
        # The open area: (name, start time), samples checked, samples meeting the constraint.
        self._open_check: list[Any] = [None, 0, 0]
        self._busy: str | None = None  # a scene operation in progress: drags are refused
        self.trace = DragTrace()  # where a drag's time goes (status "drag_trace", the benchmark)
        self._scene_id = 0  # +1 whenever the work cell is replaced
        self._sample_version = 0  # +1 whenever the finished areas change
        self._cell: WorkCell | None = None
        self._journal: SessionJournal | None = None
        self._scene: Scene | None = None
        self._scene_text = ""
        self._planes: dict[str, DrawingPlane] = {}
        # --- drawing pad (issue 11): plane, offset and speed, one set for every pad and the panel
        self.drawing = DrawingSettings()
        self._created: str | None = None
        self._saved_key: tuple | None = None  # content key of the last requested autosave
        self.extra_status: Callable[[], dict[str, Any]] = lambda: {}  # the server adds render rate, tabs
        self._scenes = SceneChoice(scene, scenes_dir)  # validating every scene file: once, not per status
        self._scene_names = self._scenes.names()
        # The state stream (app/replay.py): polled by the simulation thread outside the lock.
        self._live_stream = LiveStream()
        self._loaded: Session | None = None  # the last recovered or imported session (replayable)
        self._sim = SimLoop(
            self._lock, self._live_cell, self._after_chunk, self.trace.chunk_done, observe=self._live_stream.poll
        )
        self._saver = _Autosaver(self._autosave_quietly)
        with self._scene_lock:
            recovered, set_aside = self._recover(scene_asked) if recover else (None, False)
            if recovered is not None:
                self._load_session(*recovered, why="recovered the last session")
            else:
                self._replace_cell(self._scenes.start_scene)
            with self._lock:
                self._saved_key = self._content_key()  # nothing to autosave yet
            if set_aside:  # the autosave holds the session set aside: it is the asked scene's from now on
                self.autosave()

    # ------------------------------------------------------------------------------------------
    # life cycle
    def start(self) -> TeachingApp:
        self._sim.start()
        return self

    def advance(self, seconds: float) -> None:
        """Step the simulation ``seconds`` of simulated time now, without wall-clock pacing.

        For a headless app that was not :meth:`start`-ed (the soak benchmark, tests): the same
        10 ms chunks under the simulation lock, each followed by the same bookkeeping as the
        simulation thread's, only as fast as the CPU allows. Refused while that thread runs."""
        if self._sim.alive:
            raise AppError("the simulation thread is running: advance() is for an app that was not started")
        for _ in range(max(0, round(float(seconds) * 1000.0 / SIM_CHUNK_MS))):
            with self._lock:
                cell = self._live_cell()
                cell.step(SIM_CHUNK_MS)
                self._after_chunk()
            self._live_stream.poll(cell)  # as the simulation thread does: outside the lock

    def close(self) -> None:
        self._sim.stop()
        self._saver.stop()
        with self._scene_lock:
            with self._lock:
                worker, self._worker = self._worker, None
            if worker is not None:
                worker.cancel()
            try:
                self.autosave()
            except FlexirobError as exc:
                self.say(f"autosave failed: {exc}")
            with self._lock:
                journal, cell = self._journal, self._cell
            if journal is not None:
                journal.close()
            if cell is not None:
                cell.close()

    def _live_cell(self) -> WorkCell:
        assert self._cell is not None  # set in __init__, replaced, never cleared
        return self._cell

    def _after_chunk(self) -> None:
        """Under the simulation lock after each chunk: executor end, area naming, autosave trigger."""
        cell = self._live_cell()
        ex = self._executor
        if ex is not None and not ex.active and self._current is not None:
            record, r = self._current, ex.result
            assert r is not None  # set by Executor.start
            record.result = r
            pairs = ", ".join(sorted(f"{a}–{b}" for a, b in r.collision_pairs))
            self.say(
                f"{record.label}: {r.stop_reason}; task error {r.error_mean_mm:.1f} mm mean, "
                f"{r.error_max_mm:.1f} mm max; {'collided: ' + pairs if r.collided else 'no collision'}"
            )
            self._current, self._executor = None, None
        if self._pull is not None and self._pull.guide is not None:
            self._guide_step(cell, self._pull)
        if self._pull is not None and cell.t >= self._pull.until:
            self._end_pull()
        if cell.mode is Mode.IMPEDANCE:
            self._check_open_samples(cell)
        events = cell.recorder.events
        if len(events) > EVENTS_KEPT and self._busy is None:  # the newest only, as its journal replays
            del events[: len(events) - EVENTS_KEPT]  # (not while a reset copies them: see carry_late_events)
        if cell.mode is Mode.GRAVITY_COMPENSATION:
            # A thin UI rule: an area taught in one of the scene's training boxes takes its name,
            # and a still arm records only with the hand in a box (a pause on the way there is
            # not an area: it would be recorded at the wrong place).
            x = cell.robot.fk_ee(cell.state.q)
            used = {a.name for a in cell.recorder.areas}
            boxes = self._live_scene().training_areas
            cell.next_area_name = next((n for n, a in boxes.items() if a.contains(x) and n not in used), None)
            if any(a.contains(x) for a in boxes.values()):
                cell.interaction.unblock_recording(OUTSIDE_BOXES)
            else:
                cell.interaction.block_recording(
                    OUTSIDE_BOXES,
                    f"the hand is outside every area's box — move it into the {' or '.join(boxes)} box to record",
                )
            self._gate_contact(cell)
        key = self._content_key()
        if key != self._saved_key:  # an area finished or an event happened: save it soon
            self._saved_key = key
            self._saver.request()

    def _gate_contact(self, cell: WorkCell) -> None:
        """Under the lock, in gravity compensation: recording never starts with the arm touching
        (or within CONTACT_MARGIN_M of) an obstacle — in impedance mode the arm would spring back
        into the contact, and every sample would be flagged. The block says what touches what
        and which way to move; the exact query runs only once the arm is let go and slow."""
        ic, rep = cell.interaction, cell.collision
        if not (rep.in_collision or rep.min_distance < CONTACT_MARGIN_M):
            ic.unblock_recording(CONTACT)
            self._touch_q = None
            return
        q = cell.state.q
        if ic.held or float(np.linalg.norm(cell.state.dq)) > 2 * ic.th.still_speed:
            pair = rep.pairs[0] if rep.pairs else rep.closest_pair
            how = "touches" if rep.in_collision else f"is {1000 * rep.min_distance:.0f} mm from"
            what = "the arm is near an obstacle" if pair is None else f"{self._link_words(pair[0])} {how} the {pair[1]}"
            ic.block_recording(CONTACT, f"{what} — move it clear before letting go")
            return
        if self._touch_q is not None and float(np.max(np.abs(q - self._touch_q))) < 0.005:
            return  # the arm has not moved: the reason stands
        self._touch_q = q.copy()
        touches = cell.monitor.touches(q, CONTACT_MARGIN_M)
        if not touches:
            ic.unblock_recording(CONTACT)
            return
        t = touches[0]
        part = self._link_words(t.link)
        how = "touches" if t.distance <= 0.0 else f"is {1000 * t.distance:.0f} mm from"
        ic.block_recording(
            CONTACT,
            f"{part} {how} the {t.obstacle} — move {part.removeprefix('the ')} {way_words(t.away, self.view_forward)} "
            "(away from it) before recording",
        )

    def _link_words(self, link: str) -> str:
        spec = self._live_cell().robot.spec
        return link_words(link, spec.elbow_frame, spec.wrist_frame, spec.ee_frame, self._live_cell().robot.link_names)

    def _guide_step(self, cell: WorkCell, pull: _Pull) -> None:
        """Under the lock: move a guided pull's target on; end it once the point is there and the arm still."""
        guide = pull.guide
        assert guide is not None
        still = float(np.linalg.norm(cell.state.dq)) < cell.interaction.th.still_speed
        point = cell.handle_position(pull.handle)
        if guide.arrived(cell.t, point, still) or guide.timed_out(cell.t):
            arrived = not guide.timed_out(cell.t) or float(np.linalg.norm(point - guide.goal)) <= guide.tolerance
            self._end_pull()
            if pull.area is not None:
                self._after_bring(cell, pull, arrived)
            return
        target = guide.target(cell.t)
        pull.targets[pull.handle] = target
        cell.set_handle(pull.handle, target)

    def _after_bring(self, cell: WorkCell, pull: _Pull, arrived: bool) -> None:
        """Under the lock: a guided pull ended. If the posture is not yet the area's, hold the arm
        there (no recording) until the person shapes it — the next move lifts the block."""
        area = pull.area or ""
        if not arrived:
            self.say(
                f"the hand could not get into the {area} box (something is in the way): drag it the rest of the way"
            )
            return
        check = posture_check(cell.robot, self._live_scene(), cell.state.q)
        if check.inside and not check.satisfied:
            cell.interaction.block_recording(
                SHAPE_POSTURE,
                f"the hand is in the {area} box; now shape the posture ({check.constraint}: "
                f"{'; '.join(check.problems)}) — drag the elbow or use the *Elbow swivel* slider, then let go",
            )
        self.say(f"the hand is in the {area} box")

    def face_view(self, forward: np.ndarray | list[float] | None) -> None:
        """Word directions ("toward you", "left") as seen along ``forward`` (the teaching tab's
        camera direction, world; None: the start view)."""
        f = None if forward is None else np.asarray(forward, float).reshape(3)
        self.view_forward = f if f is not None and np.all(np.isfinite(f)) else None

    def bring_hand(self, client_id: int, area: str) -> str:
        """*Bring the hand to an area*: pull the hand into the centre of training area ``area``'s
        box through its capped spring (a :class:`GuidedPull`; nothing sets a joint). It ends
        once the hand is there and the arm still, and stops as soon as the person drags."""
        with self._lock:
            cell = self._live_cell()
            boxes = self._live_scene().training_areas
            if area not in boxes:
                raise AppError(
                    f"there is no area {str(area)[:60]!r} in scene {self.scene_name} (areas: {', '.join(boxes)})"
                )
            if cell.mode in (Mode.IMPEDANCE, Mode.EXECUTING):
                raise AppError(cell.interaction.refusal("moving the hand") or "not possible now")
            hand = cell.handle_position("hand")
            guide = GuidedPull(hand, boxes[area].center, cell.t, speed=BRING_SPEED)
            self._start_pull(client_id, {"hand": hand}, None, guide, area)
        return f"bringing the hand into the {area} box"

    def _check_open_samples(self, cell: WorkCell) -> None:
        """Under the lock: count the open area's new samples that meet its constraint (for the page)."""
        rec = cell.recorder
        name = rec.current_name
        if self._open_check[0] != rec.current_key:  # a new recording (a discarded one's name may come back)
            self._open_check = [rec.current_key, 0, 0]
        new = rec.open_samples(self._open_check[1])
        if not new:
            return
        area = self._live_scene().training_areas.get(name or "")
        constraint = area.constraint if area is not None else None
        ok = sum(1 for smp in new if constraint is None or constraint_satisfied(cell.robot, smp.q, constraint))
        self._open_check[1] += len(new)
        self._open_check[2] += ok

    def _area_quality(self, cell: WorkCell, area: AreaRecord) -> AreaQuality:
        """Under the lock: the finished area's quality (computed once per area)."""
        hit = self._quality.get(id(area))
        if hit is not None and hit.area is area:
            return hit
        scene_area = self._live_scene().training_areas.get(area.name)
        constraint = scene_area.constraint if scene_area is not None else None
        n = len(area)
        ok = sum(1 for q in area.q if constraint is None or constraint_satisfied(cell.robot, q, constraint))
        quality = AreaQuality(area, n, area.outside_count, area.colliding_count, ok, n - area.outside_count)
        if len(self._quality) >= 2 * len(cell.recorder.areas) + 8:  # drop discarded areas' entries
            live = {id(a) for a in cell.recorder.areas}
            self._quality = {k: v for k, v in self._quality.items() if k in live}
        self._quality[id(area)] = quality
        return quality

    def _content_key(self) -> tuple:
        """Changes whenever what a session file holds changes (under the simulation lock)."""
        rec = self._live_cell().recorder
        last_event = id(rec.events[-1]) if rec.events else 0  # the count stops growing at EVENTS_KEPT
        return (self._scene_id, len(rec.areas), id(rec.areas[-1]) if rec.areas else 0, last_event, id(self._model))

    def _live_scene(self) -> Scene:
        assert self._scene is not None
        return self._scene

    # ------------------------------------------------------------------------------------------
    # scene and session: every method here runs under _scene_lock
    def _replace_cell(
        self,
        scene: Scene,
        scene_text: str | None = None,
        areas: list[AreaRecord] | tuple[AreaRecord, ...] = (),
        events: list[Event] | tuple[Event, ...] = (),
        learner: Learner | None = None,
        model: tuple[dict, dict[str, np.ndarray]] | None = None,
        learner_name: str | None = None,
        learner_config: dict | None = None,
        created: str | None = None,
        carry_late_events: bool = False,
        stream: StateStream | None = None,
    ) -> None:
        """Replace the work cell and its journal by fresh ones in ``scene`` holding the given data.

        The caller holds ``_scene_lock`` and has frozen the old cell (:meth:`_freeze`). The new
        journal replaces the file on disk first; the old cell, stepped until the swap, writes to
        its own (now unlinked) journal, which is closed after the swap. ``carry_late_events``
        (reset): events the old cell logged after ``events`` was copied go into the new one."""
        if scene_text is None:
            scene_text = scene.path.read_text() if scene.path is not None and scene.path.is_file() else ""
        kept_events = list(events)[-EVENTS_KEPT:]  # the newest only (the journal replays the same)
        session = Session(
            scene_name=scene.name,
            scene_text=scene_text,
            areas=list(areas),
            events=kept_events,
            learner_name=learner_name if learner is not None else None,
            learner_config=dict(learner_config or {}),
        )
        if created:
            session.created = created
        journal = self.store.open_journal(session)
        recorder = Recorder(journal=journal, areas=list(areas), events=list(kept_events))
        # One clock per session: it goes on across Reset robot, scene switches and loads, so
        # sample times, events, replay and exports keep increasing.
        t0 = _clock_after(self._cell, areas, events, stream)
        cell = WorkCell(
            scene,
            q0=self._start_q(scene),
            recorder=recorder,
            on_event=recorder.log_event,
            t0=t0,
            thresholds=BROWSER_THRESHOLDS,
        )
        self.drawing.bind(scene)  # drawing pad: a new scene resets the offsets
        planes = self.drawing.display_planes()
        with self._lock:
            old_cell, old_journal = self._cell, self._journal
            if carry_late_events and old_cell is not None:
                for e in old_cell.recorder.events[len(events) :]:
                    recorder.log_event(e)
            self._cell, self._journal, self._scene, self._scene_text = cell, journal, scene, scene_text
            # The recording goes on after a reset, continues a loaded session's, else starts afresh.
            self._live_stream.restart(cell, keep=carry_late_events, base=stream)
            self._created = session.created
            self._planes = planes
            self._learner, self._model = learner, model
            if learner is not None and learner_name:
                self.learner_name = learner_name
            self._training = TrainingState(state="done" if learner is not None else "idle")
            self._executor, self._current = None, None
            self._trajectories, self._waypoints = [], []
            self._drag_owner, self._dragging = None, set()
            self._pull, self._quality = None, {}
            self._scene_id += 1
            self._sample_version += 1
        if old_journal is not None:
            old_journal.close()
        if old_cell is not None:
            old_cell.close()

    def _start_q(self, scene: Scene) -> np.ndarray:
        """The scene's collision-free start posture; the robot's home (and a message) if it has none."""
        from flexirob_core.robot.model import RobotModel

        robot = RobotModel.lwr()
        try:
            q, note = collision_free_start(robot, scene)
        except SceneError as exc:
            self.say(f"{exc} — starting at the home posture")
            return robot.home.copy()
        if note is not None:
            self.say(note)
        return q

    def _freeze(self, what: str) -> None:
        """Before a scene operation: stop what moves the arm and what records, cancel training.

        Until :meth:`_thaw`, drags are refused, so the old cell's data no longer changes."""
        with self._lock:
            self._busy = what
            if self._executor is not None:
                self._executor.stop(what)
            cell = self._live_cell()
            cell.release_all()
            cell.interaction.abort()
            self._drag_owner, self._dragging = None, set()
            worker, self._worker = self._worker, None
        if worker is not None:  # terminating and joining a process: outside the simulation lock
            worker.cancel()

    def _thaw(self) -> None:
        with self._lock:
            self._busy = None

    def _recover(self, scene_asked: bool = False) -> tuple[tuple[Session, Scene, Learner | None] | None, bool]:
        """The validated session to start on (a failing file is quarantined by the store), or None;
        and whether a recovered session was set aside for the asked scene.

        ``scene_asked`` and a recovered session of another scene than the start scene: the asked
        scene wins — the recovered session is kept as a dated file (:meth:`_keep_previous`: *Back to
        the previous session* brings it back), one message says so, and None is returned."""
        recovered, problems = self.store.recover()
        for p in problems:
            self.say(p)
        if recovered is None or not scene_asked:
            return recovered, False
        session, asked = recovered[0], self._scenes.start_scene.name
        if session.scene_name == asked:
            return recovered, False
        what = (
            f"the recovered session of scene {session.scene_name} ({len(session.areas)} areas, "
            f"{session.sample_count} samples{', trained network' if recovered[2] is not None else ''})"
        )
        try:
            path = self._keep_previous(None, session)
        except (FlexirobError, OSError) as exc:  # cannot be kept: start on it rather than lose it
            self.say(f"scene {asked} was asked (--scene), but {what} could not be kept ({exc}): starting on it")
            return recovered, False
        if path is None:
            self.say(f"scene {asked} as asked (--scene); {what} held nothing taught and was not kept")
        else:
            self.say(
                f"scene {asked} as asked (--scene); {what} is kept as {path} — "
                "'Back to the previous session' in the Teach panel brings it back"
            )
        return None, True

    def _load_session(self, session: Session, scene: Scene, learner: Learner | None, why: str) -> None:
        self._replace_cell(
            scene,
            session.scene_text or None,
            session.areas,
            session.events,
            learner,
            session.model if learner is not None else None,
            session.learner_name,
            session.learner_config,
            session.created,
            stream=session.stream,
        )
        self._loaded = session
        self._scenes.remember(scene, session.scene_text)  # a scene of the user's own stays selectable
        self._scene_names = self._scenes.names()
        self.say(
            f"{why}: scene {scene.name}, {len(session.areas)} areas, {session.sample_count} samples"
            f"{', trained network' if learner is not None else ''}"
        )

    def session(self) -> Session:
        """The current session as a :class:`Session` (finished areas, events, trained network)."""
        return self._session_and_key()[0]

    def _session_and_key(self) -> tuple[Session, tuple, SessionJournal | None]:
        with self._lock:
            cell, scene = self._live_cell(), self._live_scene()
            rec = cell.recorder
            s = Session(
                scene_name=scene.name,
                scene_text=self._scene_text,
                robot=cell.robot.spec.name,
                areas=list(rec.areas),
                events=list(rec.events),
                learner_name=self.learner_name if self._learner is not None else None,
                learner_config=self._learner_options() if self._learner is not None else {},
                model=self._model,
            )
            if self._created:
                s.created = self._created
            key, journal = self._content_key(), self._journal
        s.stream = self._live_stream.stream()  # copied outside the simulation lock (format v2)
        return s, key, journal

    # -- replay (app/replay.py, app/panels/replay.py): reads recordings, never the live cell -------
    def replay(self, which: str = "current") -> Replay:
        """A replay of the current session's recording so far (``"current"``) or of the last
        recovered or imported session as it was loaded (``"loaded"``); AppError if there is none."""
        if which == "loaded":
            loaded = self._loaded
            if loaded is None or loaded.stream is None or not len(loaded.stream):
                raise AppError("no loaded session with a recording: import a session saved with its stream")
            return Replay(loaded.stream, loaded.areas)
        if which != "current":
            raise AppError(f"unknown recording {which!r} (current, loaded)")
        stream = self._live_stream.stream()
        if stream is None:
            raise AppError("nothing recorded yet")
        with self._lock:
            areas = list(self._live_cell().recorder.areas)
        return Replay(stream, areas)

    @property
    def loaded_recording(self) -> bool:
        """True if the last recovered or imported session carries a recording (``replay("loaded")``)."""
        loaded = self._loaded
        return loaded is not None and loaded.stream is not None and len(loaded.stream) > 0

    def autosave(self) -> Path:
        """Save the session to ``sessions/last.flexirob`` and note it in the journal."""
        taken: list[tuple[tuple, SessionJournal | None]] = []

        def snapshot() -> Session:
            session, key, journal = self._session_and_key()
            taken.append((key, journal))
            return session

        def mark(path: Path) -> None:
            key, journal = taken[0]
            with self._lock:
                # "Saved" tells recovery that the file holds everything: only if it still does.
                if (
                    journal is self._journal
                    and journal is not None
                    and not journal.closed
                    and key == self._content_key()
                    and self._live_cell().recorder.current is None
                ):
                    journal.mark_saved(path)

        return self.store.autosave(snapshot, mark)

    def _autosave_quietly(self) -> None:
        try:
            self.autosave()
        except FlexirobError as exc:
            self.say(f"autosave failed: {exc}")
        self._compact_journal()

    def _compact_journal(self) -> None:
        """Rewrite the live journal from the session if it holds too much dropped data (docs/limits.md).

        Under the scene lock (no other journal replaces the file meanwhile; skipped if a scene
        operation holds it — the next autosave tries again); the snapshot and the swap take the
        simulation lock, the writing runs outside it."""
        if not self._scene_lock.acquire(blocking=False):
            return
        try:
            journal = self._journal
            if journal is None:
                return

            def state() -> tuple[list[AreaRecord], list[Event], AreaRecord | None]:
                rec = self._live_cell().recorder
                return list(rec.areas), list(rec.events), rec.current

            self.store.compact_journal(journal, state, self._lock)
        except FlexirobError as exc:
            self.say(f"journal compaction failed: {exc}")
        finally:
            self._scene_lock.release()

    def flush_autosave(self, timeout: float = 10.0) -> bool:
        """Wait until every autosave requested so far has been written; False on timeout."""
        return self._saver.flush(timeout)

    def export_bytes(self) -> tuple[str, bytes]:
        """The session file's name and content (for a download)."""
        return self.store.export_bytes(self.session())

    def import_bytes(self, name: str, data: bytes) -> Session:
        """Validate and load an uploaded session; on any problem raise SessionError, change nothing."""
        session, scene, learner = self.store.read_upload(name, data)  # slow: outside every lock
        with self._scene_lock:
            self._freeze("importing a session")
            try:
                self._keep_previous("before import")
                self._load_session(session, scene, learner, why=f"imported {upload_name(name)}")
            finally:
                self._thaw()
            self.autosave()
        return session

    def _keep_previous(self, why: str | None, session: Session | None = None) -> Path | None:
        """Keep ``session`` (default: the current one) as a dated file that *Back to the previous
        session* brings back; its path, or None if it held nothing. ``why``: the message's start
        (None: no message)."""
        session = self.session() if session is None else session
        path = self.store.keep_previous(session)
        if path is not None:
            self._previous = (path, session.scene_name)
            if why is not None:
                self.say(f"{why}: the previous session was kept as {path}")
        return path

    @property
    def previous_session(self) -> str | None:
        """The scene of the session kept at the last scene switch or import (one click away), or None."""
        prev = self._previous
        return None if prev is None or not prev[0].is_file() else prev[1]

    def restore_previous(self) -> Session:
        """Go back to the session kept at the last scene switch or import (the current one is kept in turn)."""
        prev = self._previous
        if prev is None or not prev[0].is_file():
            raise AppError("there is no previous session to go back to")
        try:
            data = prev[0].read_bytes()
        except OSError as exc:
            raise AppError(f"the previous session cannot be read: {exc.strerror or exc}") from None
        return self.import_bytes(prev[0].name, data)

    def switch_scene(self, name: str) -> None:
        """Start afresh in scene ``name``; the current session is kept as a dated file."""
        scene, text = self._scenes.load(name)  # SceneError before anything changes
        with self._scene_lock:
            if name == self.scene_name:
                return
            self._freeze("switching scene")
            try:
                self._keep_previous("scene switch")
                self._replace_cell(scene, text)
            finally:
                self._thaw()
            self.autosave()
        self.say(f"scene {name}: {scene.description}")

    def reset(self) -> None:
        """Stop whatever runs, let go of the robot and put it back at home (the data stays)."""
        with self._scene_lock:
            self._freeze("reset")
            try:
                with self._lock:
                    rec = self._live_cell().recorder
                    areas, events, learner, model = list(rec.areas), list(rec.events), self._learner, self._model
                    name, config, created = self.learner_name, self._learner_options(), self._created
                    scene, text = self._live_scene(), self._scene_text
                self._replace_cell(
                    scene, text, areas, events, learner, model, name, config, created, carry_late_events=True
                )
            finally:
                self._thaw()
        self.say("reset: the robot is back at its home posture")

    # ------------------------------------------------------------------------------------------
    # dragging
    def drag_start(self, client_id: int, handle: str) -> None:
        with self._lock:
            self._may_move(client_id)
            self._end_pull()  # a drag takes over from a slider's pull
            if GRAB in self._dragging:  # and from a grab of the link behind the handle's square
                self._live_cell().set_handle(GRAB, None)
                self._dragging.discard(GRAB)
            self._drag_owner = client_id
            self._dragging.add(handle)

    def grab(self, client_id: int, link: str, phase: str, point: np.ndarray, pointer: np.ndarray) -> None:
        """A press on ``link`` in the 3D view (:mod:`app.robot_meshes`): at "start" the grab
        handle is attached where the link was pressed (``point``, world m), then pulled toward
        the pointer on the plane through that point facing the camera (``pointer``); "end"
        lets go. Nothing is set: the arm follows the spring's force, and records only once let
        go and still. A refusal goes to the tab as a message (no exception reaches viser)."""
        try:
            if phase == "start":
                with self._lock:
                    if self._drag_owner == client_id and self._dragging - {"pull", GRAB}:
                        return  # the press was on a handle's square in front of the link: that drag wins
                    self._may_move(client_id)
                    self._end_pull()
                    self._live_cell().attach_grab(link, point)
                    self._drag_owner = client_id
                    self._dragging.add(GRAB)
                self.trace.received(GRAB)
            elif phase == "update":
                self.trace.received(GRAB)
                self.drag_to(client_id, GRAB, pointer)
            elif phase == "end":
                self.drag_end(client_id, GRAB)
        except (FlexirobError, ValueError) as exc:
            self.say(f"tab {client_id}: could not take hold of {link} ({exc})")

    def _may_move(self, client_id: int) -> None:
        """Under the lock: refuse a move by ``client_id`` now, or note who moves (the recording gate)."""
        if self._busy is not None:
            raise DragRefused(f"{self._busy}: the robot cannot be moved for a moment")
        if self._drag_owner is not None and self._drag_owner != client_id:
            raise DragRefused("another browser tab is moving the robot right now; wait until it lets go")
        if self._teacher is None:
            self._teacher = client_id  # the first tab to move the robot teaches
        ic = self._live_cell().interaction
        ic.unblock_recording(SHAPE_POSTURE)  # a person moves the arm: it is theirs to shape
        if client_id == self._teacher:
            ic.unblock_recording(NOT_OWNER)
        else:
            ic.block_recording(
                NOT_OWNER,
                f"the arm was moved from a watching tab (tab {client_id}); only tab {self._teacher}'s moves are "
                "recorded (press “Teach from this tab” in the tab that should teach)",
            )

    def take_over(self, client_id: int) -> str:
        """Make tab ``client_id`` the one that teaches (its moves record from now on)."""
        with self._lock:
            if self._drag_owner is not None and self._drag_owner != client_id:
                raise AppError("another browser tab is moving the robot right now; wait until it lets go")
            self._teacher = client_id
            self._live_cell().interaction.unblock_recording(NOT_OWNER)
        return "this tab teaches now: its moves are recorded"

    @property
    def teacher(self) -> int | None:
        """The tab whose moves are recorded (None: the next tab to move the robot)."""
        return self._teacher

    # -- sliders: a spring pull on hand, elbow and wrist, which the physics follows ---------------
    def pull_joint(self, client_id: int, joint: int, angle: float) -> None:
        """Pull the arm toward posture q with joint ``joint`` (0-based) at ``angle`` rad.

        Nothing is set directly: hand, elbow and wrist are pulled by the handle springs toward
        where they are in that posture, for :data:`PULL_S` s after the last call; the arm
        follows in gravity compensation and records only after it is let go and still."""
        with self._lock:
            cell = self._live_cell()
            robot = cell.robot
            if not (0 <= int(joint) < robot.nq) or not np.isfinite(angle):
                raise AppError(f"joint must be 0..{robot.nq - 1} and the angle finite, got {joint}, {angle}")
            pull = self._pull
            base = pull.q_des if pull is not None and pull.q_des is not None else cell.state.q
            q_des = base.copy()
            q_des[int(joint)] = float(angle)
            q_des = robot.clip_to_limits(q_des, 0.02)
            targets = {n: cell.handles[n].point.position(robot, q_des) for n in PULL_HANDLES}
            self._start_pull(client_id, targets, q_des)

    def pull_swivel(self, client_id: int, phi: float) -> None:
        """Turn the elbow about the shoulder–wrist line to swivel angle ``phi`` (rad; 0 up, +π/2 left)
        with the hand and wrist held where they are: the arm's self-motion, through the springs."""
        if not np.isfinite(phi):
            raise AppError(f"the swivel angle must be finite, got {phi}")
        with self._lock:
            cell = self._live_cell()
            robot, q = cell.robot, cell.state.q
            pull = self._pull
            held = pull.targets if pull is not None and pull.q_des is None else None
            targets = {
                "hand": held["hand"] if held else cell.handle_position("hand"),
                "wrist": held["wrist"] if held else cell.handle_position("wrist"),
                "elbow": swivel_target(robot, q, float(phi)),
            }
            self._start_pull(client_id, targets, None)

    def _start_pull(
        self,
        client_id: int,
        targets: dict[str, np.ndarray],
        q_des: np.ndarray | None,
        guide: GuidedPull | None = None,
        area: str | None = None,
    ) -> None:
        """Under the lock: pull the handles toward ``targets`` until PULL_S after now — or, for a
        guided pull (moving the first target's handle), until the guide's timeout."""
        if self._dragging - {"pull"} and self._drag_owner == client_id:
            raise AppError("let go of the handle first")
        self._may_move(client_id)
        cell = self._live_cell()
        for n, x in targets.items():
            cell.set_handle(n, x)
        until = cell.t + (PULL_S if guide is None else guide.timeout)
        handle = next(iter(targets))
        self._pull = _Pull(client_id, q_des, {n: x.copy() for n, x in targets.items()}, until, guide, area, handle)
        self._drag_owner = client_id
        self._dragging.add("pull")

    def _end_pull(self) -> None:
        """Under the lock: release a slider's pull (the arm is let go)."""
        if self._pull is None:
            return
        cell = self._live_cell()
        for n in self._pull.targets:
            if n not in self._dragging:
                cell.set_handle(n, None)
        self._pull = None
        self._dragging.discard("pull")
        if not self._dragging:
            self._drag_owner = None

    def swivel(self) -> float:
        """The elbow's swivel angle now, rad (0 up, +π/2 left, −π/2 right)."""
        with self._lock:
            cell = self._live_cell()
            return elbow_swivel(cell.robot, cell.state.q)

    def drag_to(self, client_id: int, handle: str, target: np.ndarray) -> bool:
        with self._lock:
            if self._drag_owner != client_id or handle not in self._dragging:
                return False
            self._live_cell().set_handle(handle, np.asarray(target, float))
            self.trace.target_set(handle)
            return True

    def drag_end(self, client_id: int, handle: str) -> None:
        """Let go of ``handle``. A hand lets go gently: the spring holds the point where the
        pointer left it until the arm is still there (at most SETTLE_S), so the arm does not
        coast on in gravity compensation and a 2 cm drag moves it about 2 cm."""
        with self._lock:
            if self._drag_owner != client_id:
                return
            cell = self._live_cell()
            target = cell.handles[handle].target
            cell.set_handle(handle, None)
            self._dragging.discard(handle)
            if not self._dragging:
                self._drag_owner = None
            free = not self._dragging and self._pull is None and cell.mode is Mode.GRAVITY_COMPENSATION
            if target is not None and free:
                settle = GuidedPull(
                    target, target, cell.t, timeout=SETTLE_S, tolerance=SETTLE_TOLERANCE_M, min_duration=0.02
                )
                self._start_pull(client_id, {handle: target}, None, settle)

    def client_left(self, client_id: int) -> None:
        with self._lock:
            if self._drag_owner == client_id:
                self._end_pull()
                for h in list(self._dragging):
                    self._live_cell().set_handle(h, None)
                self._dragging, self._drag_owner = set(), None
            if self._teacher == client_id:  # the next tab to move the robot teaches
                self._teacher = None
                self._live_cell().interaction.unblock_recording(NOT_OWNER)

    def is_dragging(self, handle: str) -> bool:
        with self._lock:
            return handle in self._dragging

    @property
    def drag_owner(self) -> int | None:
        """The tab (viser client id) that drags the robot now, or None."""
        return self._drag_owner

    def handle_position(self, name: str) -> np.ndarray:
        """Where handle ``name`` (hand, elbow, wrist) is on the arm now, m (a copy)."""
        with self._lock:
            return self._live_cell().handle_position(name)

    def handle_target(self, name: str) -> np.ndarray | None:
        """Where handle ``name`` is pulled to, m, or None if it is released (a copy)."""
        with self._lock:
            t = self._live_cell().handles[name].target
            return None if t is None else t.copy()

    # drag trace (the benchmark's latency split): the view reports what it saw
    def note_drag_received(self, handle: str) -> None:
        self.trace.received(handle)

    def note_update_sent(self) -> None:
        self.trace.update_sent()

    def on_force_applied(self, callback: Callable[[], None]) -> None:
        """``callback()`` runs (on the simulation thread, outside the lock) when a drag target took effect."""
        self.trace.on_force = callback

    # ------------------------------------------------------------------------------------------
    # teaching commands
    def finish_area(self) -> None:
        with self._scene_lock, self._lock:
            try:
                self._live_cell().interaction.finish_area()
            except CommandRefused as exc:
                raise AppError(str(exc)) from None
            self._sample_version += 1
        self._saver.request()

    def discard(self) -> str:
        """Discard the area being recorded, or else the last finished one."""
        with self._scene_lock, self._lock:
            cell = self._live_cell()
            if cell.mode is Mode.IMPEDANCE:
                cell.interaction.discard_area()
                what = "the area being recorded was discarded"
            else:
                removed = cell.recorder.discard_last_area()
                if removed is None:
                    raise AppError("there is no area to discard")
                self._undo = removed
                what = f"area {removed.name!r} ({len(removed)} samples) was discarded — Undo brings it back"
            self._sample_version += 1
        self.say(what)
        self._saver.request()
        return what

    def undo_discard(self) -> str:
        """Bring back the last discarded finished area."""
        with self._scene_lock, self._lock:
            area = self._undo
            if area is None:
                raise AppError("there is no discarded area to bring back")
            try:
                self._live_cell().recorder.restore_area(area)
            except FlexirobError as exc:
                raise AppError(f"area {area.name!r} cannot come back: {exc}") from None
            self._undo = None
            self._sample_version += 1
        what = f"area {area.name!r} ({len(area)} samples) is back"
        self.say(what)
        self._saver.request()
        return what

    @property
    def undo_available(self) -> str | None:
        """Name of the area Undo would bring back, or None."""
        area = self._undo
        return None if area is None else area.name

    def area_summary(self, name: str | None = None) -> str:
        """The open (or the named finished) area's quality in words, for a confirmation."""
        with self._lock:
            cell = self._live_cell()
            rec = cell.recorder
            if name is None:
                if rec.current_name is None:
                    raise AppError("no area is being recorded: there is nothing to finish")
                n, (out, col) = rec.sample_count, rec.open_flag_counts
                ok = self._open_check[2] if self._open_check[0] == rec.current_key else 0
                label = rec.current_name
            else:
                area = next((a for a in rec.areas if a.name == name), None)
                if area is None:
                    raise AppError(f"there is no area {name!r}")
                qa = self._area_quality(cell, area)
                n, out, col, ok, label = qa.samples, qa.outside, qa.colliding, qa.meets, name
        pct = f"{100.0 * ok / n:.0f} %" if n else "—"
        return (
            f"area {label!r}: {n} samples, {pct} meet the posture, {out} outside the box, {col} while colliding "
            "(those are kept, but not trained on)"
        )

    # ------------------------------------------------------------------------------------------
    # training
    def _learner_options(self) -> dict:
        # The worker's start (TOOL_START) is recorded too, so the session says how it was trained.
        opts: dict[str, Any] = {**TOOL_START.get(self.learner_name, {}), "seed": self.seed}
        if self.max_epochs is not None:
            opts["max_epochs"] = int(self.max_epochs)
        return opts

    def start_training(self) -> None:
        """Train the learner on the finished areas in a background process.

        The process starts outside the simulation lock and is published under it afterwards;
        the scene lock keeps the data it trains on the data of the cell it is published to."""
        with self._scene_lock:
            with self._lock:
                if self._worker is not None:
                    raise AppError("training is already running")
                if self._live_cell().mode is Mode.IMPEDANCE:
                    raise AppError("finish or discard the area you are recording before training")
                rec = self._live_cell().recorder
                x, q, _ = rec.dataset()
                flagged = sum(len(a) for a in rec.areas) - len(x)
                undertrained = undertrained_areas(rec.areas)
            if len(x) == 0:
                raise AppError(
                    "teach an area first (finish it when its samples look right)"
                    if not flagged
                    else f"nothing to train on: all {flagged} samples were taken outside their area's box or "
                    "while colliding; teach the area again inside its box"
                )
            worker = TrainingWorker(self.learner_name, x, q, self._learner_options())  # DatasetError if bad
            _start_niced(worker, TRAINING_NICE)
            refused = None
            with self._lock:
                try:
                    self._live_cell().interaction.start_training()
                except CommandRefused as exc:  # the arm went into recording meanwhile
                    refused = exc
                else:
                    self._worker = worker
                    self._training = TrainingState(
                        state="running", max_epochs=int(self.max_epochs or 0), samples=len(x), budget_s=worker.budget_s
                    )
            if refused is not None:
                worker.cancel()
                raise AppError(str(refused))
        threading.Thread(target=self._watch_training, args=(worker,), name="flexirob-train-watch", daemon=True).start()
        self.say(f"training {self.learner_name} on {len(x)} samples in the background")
        for warning in undertrained:  # the network would carry another area's posture there
            self.say(f"{warning}: the network will hardly learn its posture — discard it and teach it again")

    def cancel_training(self) -> None:
        with self._lock:
            worker = self._worker
            if worker is None or not worker.running:
                raise AppError("no training is running")
        worker.cancel()  # terminates and joins the process (≤ 1.4 s): outside the lock
        model = _exported(worker)
        with self._lock:
            if self._worker is worker:
                self._training_ended(worker, model)

    def _watch_training(self, worker: TrainingWorker) -> None:
        """Relay the worker's progress until it ends (its own thread: receiving the result
        rebuilds the network and joins the process, which must not stall the simulation)."""
        try:
            while worker.running:
                worker.poll(lambda p: self._on_progress(worker, p), timeout=0.1)
        except Exception as exc:  # a broken pipe or a bug: end the run rather than hang it
            self.say(f"training monitor: {type(exc).__name__}: {exc}")
            worker.cancel()
        model = _exported(worker)
        with self._lock:
            if self._worker is worker:
                self._training_ended(worker, model)

    def _on_progress(self, worker: TrainingWorker, p: FitProgress) -> None:
        with self._lock:
            if self._worker is worker:
                self._training.progress(p)

    def _training_ended(self, w: TrainingWorker, model: tuple[dict, dict[str, np.ndarray]] | None) -> None:
        """Under the simulation lock: publish the worker's outcome."""
        self._worker = None
        t = self._training
        cell = self._live_cell()
        if w.state == "done" and model is not None and w.result is not None:
            self._learner, self._model = w.learner, model
            r = w.result
            t.state, t.mse, t.mse_rad, t.epoch = "done", r.mse, r.mse_rad, r.epochs
            t.message = r.describe()  # met or not, by how much, what to try
            cell.interaction.training_done("training finished")
        else:
            t.state = w.state
            t.message = f"training {w.state}: {w.error}"
            cell.interaction.training_done(f"training {w.state}")
        self.say(t.message)

    def training_history(self) -> list[float]:
        """The normalised MSE of each epoch of the current (or last) run (a copy)."""
        with self._lock:
            return list(self._training.history)

    @property
    def trained(self) -> bool:
        return self._learner is not None

    def learner_copy(self) -> Learner | None:
        """A fresh copy of the trained network (None if untrained), rebuilt from its export
        outside the lock: a preview runs it without touching the state of the executing one."""
        with self._lock:
            learner, model = self._learner, self._model
        if learner is None or model is None:
            return None
        return type(learner).import_params(*model)

    # ------------------------------------------------------------------------------------------
    # execution
    def execute(self, path: TaskPath, label: str) -> TrajectoryRecord:
        """Start executing ``path``; the record is shown at once even if execution is refused."""
        record = TrajectoryRecord(label, path.points.copy())
        with self._scene_lock, self._lock:
            self._trajectories = [*self._trajectories, record][-MAX_TRAJECTORIES:]
            if self._learner is None:
                raise AppError("train the network first (the robot needs a learned posture to execute)")
            if self._executor is not None and self._executor.active:
                raise AppError("a trajectory is already being executed")
            refusal = self._live_cell().interaction.refusal("executing")
            if refusal is not None:
                raise AppError(refusal)
            learner = self._learner
            executor = Executor(self._live_cell(), posture=learner.predict_one, reset_posture=learner.reset)
            executor.start(path)  # UnreachableTarget / ExecutionRefused
            self._executor, self._current = executor, record
        self.say(f"executing {label} ({path.length:.2f} m, {path.duration:.1f} s)")
        return record

    def execute_stroke(self, uv: np.ndarray, plane: str, speed: float) -> TrajectoryRecord:
        """Execute a stroke drawn on ``plane`` (points in [0, 1]² of its window) at the plane's
        current offset in :attr:`drawing`; the same path the pad's preview checks."""
        # --- drawing pad (issue 11): the plane and its bounds come from app/drawing.py
        if plane not in self.drawing.frames:
            raise AppError(f"unknown drawing plane {plane!r} (planes: {', '.join(self.drawing.frames)})")
        speed = _check_speed(speed)
        try:
            uv = np.asarray(uv, float)
            path = stroke_task_path(self.drawing.drawing_plane(plane), uv, speed, self.handle_position("hand"))
        except ValueError as exc:
            raise AppError(f"bad stroke: {exc}") from None
        return self.execute(path, f"stroke on the {plane} plane")

    def execute_waypoints(self, speed: float) -> TrajectoryRecord:
        speed = _check_speed(speed)
        with self._lock:
            if not self._waypoints:
                raise AppError("place at least one waypoint first")
            pts = np.vstack([self._live_cell().handle_position("hand"), *self._waypoints])
        return self.execute(TaskPath.through(pts, v_max=speed), f"{len(pts) - 1} waypoints")

    def stop_execution(self) -> None:
        with self._lock:
            if self._executor is None or not self._executor.active:
                raise AppError("nothing is being executed")
            self._executor.stop("stopped by the user")

    def add_waypoint(self, position: np.ndarray) -> None:
        """Append a waypoint (3,) m for :meth:`execute_waypoints`."""
        p = np.asarray(position, float).reshape(-1)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise AppError(f"a waypoint is three finite coordinates in m, got {position!r}")
        with self._lock:
            if len(self._waypoints) >= MAX_WAYPOINTS:
                raise AppError(f"at most {MAX_WAYPOINTS} waypoints; clear them first")
            self._waypoints.append(p.copy())

    def clear_waypoints(self) -> None:
        with self._lock:
            self._waypoints = []

    @property
    def waypoints(self) -> list[np.ndarray]:
        """The waypoints placed so far (copies)."""
        with self._lock:
            return [w.copy() for w in self._waypoints]

    @property
    def trajectories(self) -> list[TrajectoryRecord]:
        """The recent trajectories, oldest first (a copy of the list)."""
        with self._lock:
            return list(self._trajectories)

    # ------------------------------------------------------------------------------------------
    # observation
    @property
    def scene(self) -> Scene:
        """The current scene (immutable)."""
        return self._live_scene()

    @property
    def scene_name(self) -> str:
        return self._live_scene().name

    def scene_names(self) -> list[str]:
        """The scenes a user can switch to: the scenes folder's catalogue (read at start), a
        ``--scene`` file of the user's own, and the scenes loaded sessions carried in."""
        return list(self._scene_names)

    @property
    def planes(self) -> dict[str, DrawingPlane]:
        """The current scene's drawing planes by name (a copy of the mapping; planes are immutable)."""
        return self.drawing.display_planes()  # drawing pad: at the current offsets

    @property
    def sim_rate(self) -> float:
        """Simulated seconds per wall second over the last second (1.0 = real time)."""
        return self._sim.rate

    @property
    def sim_max_gap_ms(self) -> float:
        """Longest wall time between two simulation chunks since the start (how long the arm froze)."""
        return self._sim.max_gap_ms

    @property
    def sim_max_gap_own_ms(self) -> float:
        """:attr:`sim_max_gap_ms` less the time the OS kept the simulation thread off the CPUs."""
        return self._sim.max_gap_own_ms

    @property
    def sim_max_lock_hold_ms(self) -> tuple[float, str]:
        """The longest hold of the simulation lock (ms, less OS run-queue time) and its thread's name."""
        return self._lock.max_hold_ms, self._lock.max_hold_thread

    def reset_sim_gap(self) -> None:
        """Measure the simulation's longest gap and lock hold afresh from now on."""
        self._sim.reset_gap()
        self._lock.reset()

    @property
    def sim_error(self) -> BaseException | None:
        """What stopped the simulation thread, if anything did."""
        return self._sim.error

    @property
    def messages(self) -> list[str]:
        """What happened, newest last (a copy)."""
        with self._messages_lock:
            return list(self._messages)

    def snapshot(self, samples_key: tuple | None = None, trajectory_key: tuple | None = None) -> Snapshot:
        """Everything one frame of the 3D view draws, copied under the lock in one go (reads only).

        Recorded points and the trajectory lines are included only if their key differs from the
        one given (the caller's last), so an unchanged frame copies no point arrays."""
        with self._lock:
            cell = self._live_cell()
            s, rec, rep = cell.state, cell.recorder, cell.collision
            area_sizes = tuple((a.name, len(a)) for a in rec.areas)
            key = (self._scene_id, self._sample_version, area_sizes, rec.current_name, rec.sample_count)
            samples = None
            if key != samples_key:
                samples = Samples(key, tuple((a.name, a.x) for a in rec.areas), rec.current_points())
            return Snapshot(
                scene_id=self._scene_id,
                scene=self._live_scene(),
                planes=self.drawing.display_planes(),
                q=s.q.copy(),
                t=float(s.t),
                mode=cell.mode.value,
                handles={n: cell.handle_position(n) for n in cell.handles},
                forces={n: h.force.copy() for n, h in cell.handles.items()},
                targets={n: (None if h.target is None else h.target.copy()) for n, h in cell.handles.items()},
                dragging=frozenset(self._dragging),
                colliding_links=frozenset(rep.links),
                colliding_obstacles=frozenset(rep.obstacles),
                min_distance=float(rep.min_distance),
                recording=rec.current_name,
                recording_count=rec.sample_count,
                area_sizes=area_sizes,
                executing=self._executor is not None and self._executor.active,
                waypoints=tuple(w.copy() for w in self._waypoints),
                samples=samples,
                trajectory=self._trajectory_view(trajectory_key),
                feedback=posture_check(cell.robot, self._live_scene(), s.q),
            )

    def _trajectory_view(self, known: tuple | None) -> TrajectoryView | None:
        """Under the lock: the newest trajectory's lines, or None if ``known`` is still current."""
        recs, cur, ex = self._trajectories, self._current, self._executor
        live = ex.result if (cur is not None and ex is not None) else None
        n_exec = len(live.x_actual) if live is not None else -1
        key = (self._scene_id, tuple(id(r) for r in recs), tuple(r.result is not None for r in recs), n_exec // 5)
        if key == known:
            return None
        if not recs:
            return TrajectoryView(key, None, np.zeros((0, 3)), False)
        last = recs[-1]
        res = live if (last is cur and live is not None) else last.result
        executed = np.array(res.x_actual, float).reshape(-1, 3) if res is not None else np.zeros((0, 3))
        flags = np.array(res.cycle_colliding[: len(executed)], bool) if res is not None else np.zeros(0, bool)
        return TrajectoryView(key, last.planned, executed, last.result is not None and last.result.collided, flags)

    def execution_trail(self, since: int = 0) -> ExecutionTrail:
        """The newest trajectory and its executed points from index ``since`` (≥ 0) on."""
        since = max(0, int(since))
        with self._lock:
            cur, ex = self._current, self._executor
            rec = cur if cur is not None else (self._trajectories[-1] if self._trajectories else None)
            res = ex.result if (cur is not None and ex is not None) else (rec.result if rec is not None else None)
            pts = res.x_actual if res is not None else []
            trail = np.array(pts[since:], float).reshape(-1, 3)
            flags = np.array(res.cycle_colliding[: len(pts)], bool) if res is not None else np.zeros(0, bool)
            return ExecutionTrail(rec, cur is not None, trail, len(pts), bool(self._live_cell().collision.links), flags)

    def samples(self) -> tuple[list[tuple[str, np.ndarray]], np.ndarray | None]:
        """Finished areas' end-effector points, and the open area's (or None)."""
        snap = self.snapshot().samples
        assert snap is not None
        return list(snap.done), snap.open

    def app_status(self) -> AppStatus:
        """The typed status (see :mod:`app.status`); one short copy under the lock."""
        with self._lock:
            cell, scene = self._live_cell(), self._live_scene()
            s, rec, rep = cell.state, cell.recorder, cell.collision
            ex = self._executor
            live_err = None
            if self._current is not None and ex is not None and ex.result and ex.result.errors:
                live_err = 1000.0 * ex.result.errors[-1]
            mode_log = tuple((e.t, e.to_mode) for e in rec.events if e.kind == "mode")[-12:]
            status = AppStatus(
                scene=scene.name,
                scenes=self._scene_names,
                mode=cell.mode.value,
                t=float(s.t),
                recording_area=rec.current_name,
                sample_count=rec.sample_count,
                areas=tuple((a.name, len(a)) for a in rec.areas),
                hand=cell.handle_position("hand"),
                elbow=cell.handle_position("elbow"),
                q=s.q.copy(),
                forces={n: float(np.linalg.norm(h.force)) for n, h in cell.handles.items()},
                drag_owner=self._drag_owner,
                colliding_links=tuple(sorted(rep.links)),
                colliding_obstacles=tuple(sorted(rep.obstacles)),
                training=self._training.status(),
                trained=self._learner is not None,
                executing=ex is not None and ex.active,
                live_error_mm=live_err,
                trajectories=tuple(TrajectoryStatus.of(r) for r in self._trajectories),
                waypoints=tuple(w.copy() for w in self._waypoints),
                planes={n: (p.width, p.height) for n, p in self.drawing.display_planes().items()},
                sim_rate=self._sim.rate,
                sim_max_gap_ms=self._sim.max_gap_ms,
                sim_max_gap_own_ms=self._sim.max_gap_own_ms,
                sim_max_lock_hold_ms=self._lock.max_hold_ms,
                drag_trace={},
                messages=(),
                mode_history=tuple(m for _, m in mode_log),
                mode_log=mode_log,
                teaching=self._teaching_status(cell, scene),
            )
        # Outside the lock: the trace has its own lock, the server's extras read viser's state.
        status.teaching["previous"] = self.previous_session  # a file test: outside the lock
        return dataclasses.replace(
            status, drag_trace=self.trace.summary(), messages=tuple(self.messages[-8:]), extra=self.extra_status()
        )

    def _teaching_status(self, cell: WorkCell, scene: Scene) -> dict[str, Any]:
        """Under the lock: the live teaching feedback of the status (``status["teaching"]``)."""
        rec, ic = cell.recorder, cell.interaction
        check = posture_check(cell.robot, scene, cell.state.q)
        out, col = rec.open_flag_counts
        checked = self._open_check if self._open_check[0] == rec.current_key else [None, 0, 0]
        return {
            "area": check.area,  # the area whose box holds the hand, else the nearest
            "inside": check.inside,
            "distance_m": check.distance,
            "constraint": check.constraint,  # in words: "elbow up", "elbow below 0.45 m"
            "ok": check.satisfied,
            "problems": list(check.problems),
            "why_not_recording": ic.not_recording_reason,
            "held": ic.held,
            "outside": out,  # open area: samples with the hand outside the box
            "colliding": col,  # open area: samples taken while colliding
            "meets": checked[2],  # open area: samples meeting the constraint (of ``checked[1]``)
            "areas": [self._area_quality(cell, a).to_json() for a in rec.areas],
            "undo": self.undo_available,
            "teacher": self._teacher,
            "swivel": elbow_swivel(cell.robot, cell.state.q),
            "to_box": list(check.to_box),  # m, world: the shortest move that brings the hand into the box
            "to_centre": list(check.to_centre),  # m, world: from the hand to the box's centre
            "scene_areas": list(scene.training_areas),
            "scene_description": scene.description,
            "scene_obstacles": [o.name for o in scene.obstacles],
            "scene_constraints": {
                n: constraint_words(a.constraint) for n, a in scene.training_areas.items() if a.constraint
            },
        }

    def status(self) -> StatusJSON:
        """The JSON status the tablet page, the panels and the tests poll (GET /api/status)."""
        return self.app_status().to_json()

    # ------------------------------------------------------------------------------------------
    # Compatibility for app/tablet.py, which still reads these (it is being reworked): use
    # snapshot(), execution_trail(), trained and trajectories instead; to be removed.
    @property
    def lock(self) -> TimedRLock:
        """Deprecated: the simulation lock (code outside this module should not need it)."""
        return self._lock

    @property
    def executor(self) -> Executor | None:
        """Deprecated: see :meth:`execution_trail`."""
        return self._executor

    @property
    def current_trajectory(self) -> TrajectoryRecord | None:
        """Deprecated: see :meth:`execution_trail`."""
        return self._current

    @property
    def learner(self) -> Learner | None:
        """Deprecated: see :attr:`trained`."""
        return self._learner

    # ------------------------------------------------------------------------------------------
    def say(self, message: str) -> None:
        with self._messages_lock:
            self._messages.append(message)
            del self._messages[:-MAX_MESSAGES]


@dataclasses.dataclass
class _Pull:
    """A spring pull (a slider, or *Bring the hand*): who pulls, toward which posture (None: a
    swivel or a guided pull), the handle targets (m), and the simulated time it ends at the latest."""

    client: int
    q_des: np.ndarray | None
    targets: dict[str, np.ndarray]
    until: float
    guide: GuidedPull | None = None  # a guided pull: *Bring the hand*, or a let-go settling
    area: str | None = None  # *Bring the hand*: into this area's box (None: a let-go settling)
    handle: str = "hand"  # the handle a guided pull moves


@dataclasses.dataclass(frozen=True)
class AreaQuality:
    """A finished area as the teaching page judges it: samples, flagged ones, and how many meet
    the area's posture constraint / lie inside its box."""

    area: AreaRecord
    samples: int
    outside: int
    colliding: int
    meets: int  # samples whose posture meets the area's constraint
    inside: int  # samples with the hand inside the area's box

    def to_json(self) -> dict[str, Any]:
        n = max(self.samples, 1)
        return {
            "name": self.area.name,
            "samples": self.samples,
            "outside": self.outside,
            "colliding": self.colliding,
            "meets_pct": 100.0 * self.meets / n,
            "inside_pct": 100.0 * self.inside / n,
            "trained_on": int(np.count_nonzero(self.area.clean)),
        }


def _clock_after(
    cell: WorkCell | None,
    areas: list[AreaRecord] | tuple[AreaRecord, ...],
    events: list[Event] | tuple[Event, ...],
    stream: StateStream | None,
) -> float:
    """The simulated time (s) a new work cell's clock starts at: just after the old cell's time
    and every time the data it takes over holds (samples, events, the state stream)."""
    t = 0.0 if cell is None else float(cell.t)
    for a in areas:
        if len(a):
            t = max(t, float(np.max(a.t)))
    if events:
        t = max(t, max(float(e.t) for e in events))
    if stream is not None and len(stream):
        t = max(t, float(stream.t_end))
    return t + CHUNK_MS / 1000.0 if t > 0.0 else 0.0


def _exported(worker: TrainingWorker) -> tuple[dict, dict[str, np.ndarray]] | None:
    """The trained network's export (for saving), or None if the run did not succeed."""
    if worker.state != "done":
        return None
    try:
        return worker.learner.export_params()
    except FlexirobError:
        return None


class _Autosaver:
    """A daemon thread that runs ``save()`` after :meth:`request`, coalescing requests."""

    def __init__(self, save: Callable[[], None]) -> None:
        self._save = save
        self._cond = threading.Condition()
        self._requested = 0
        self._done = 0
        self._stop = False
        self._thread = threading.Thread(target=self._run, name="flexirob-autosave", daemon=True)
        self._thread.start()

    def request(self) -> None:
        with self._cond:
            self._requested += 1
            self._cond.notify_all()

    def flush(self, timeout: float) -> bool:
        with self._cond:
            target = self._requested
            return self._cond.wait_for(lambda: self._done >= target or self._stop, timeout)

    def stop(self) -> None:
        with self._cond:
            self._stop = True
            self._cond.notify_all()
        self._thread.join(5.0)

    def _run(self) -> None:
        while True:
            with self._cond:
                self._cond.wait_for(lambda: self._requested > self._done or self._stop)
                if self._stop:
                    return
                target = self._requested
            self._save()
            with self._cond:
                self._done = target
                self._cond.notify_all()


def _start_niced(worker: TrainingWorker, nice: int) -> TrainingWorker:
    """Start the worker's process at a lower CPU priority than ours.

    On Linux the nice value belongs to a thread and a forked child inherits its parent
    thread's: start the process from a short-lived thread that lowered its own priority, so
    the child and every thread it makes (numpy's BLAS pool) run niced from the first
    instruction. Elsewhere, renice the child right after it started."""
    if not hasattr(os, "setpriority"):
        return worker.start()
    if sys.platform.startswith("linux"):
        error: list[BaseException] = []

        def run() -> None:
            try:
                os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), nice)
            except OSError:
                pass
            try:
                worker.start()
            except BaseException as exc:  # re-raised in the caller
                error.append(exc)

        t = threading.Thread(target=run, name="flexirob-train-start")
        t.start()
        t.join()
        if error:
            raise error[0]
        return worker
    worker.start()
    if worker.pid:
        try:
            os.setpriority(os.PRIO_PROCESS, worker.pid, nice)
        except OSError:
            pass
    return worker
