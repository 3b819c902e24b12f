"""The browser tool's recording and replay, without web code: the live state stream and what a
replay shows at a time.

:class:`LiveStream` records the live work cell into a bounded
:class:`~flexirob_core.persistence.stream.StreamRecorder` (50 Hz). The simulation thread calls
:meth:`LiveStream.poll` right after each 10 ms chunk, *outside* the simulation lock: only that
thread steps the cell, so its state is consistent there, and a poll costs one forward
kinematics (~20 µs) every other chunk. The recorder has its own lock; a poll that finds it held
(an export copying the stream) is skipped — the next chunk samples instead, so the arm never
waits for a copy. :meth:`LiveStream.stream` is that copy (what an exported session carries).

A session's recording outlives the work cell: a reset, a recovered or an imported session
starts a new cell whose clock starts at 0 again, so the recording so far (or the loaded
session's stream) becomes the *base* and the new cell's rows follow it, shifted to one sample
period after its end (:func:`concat_streams`); at most :data:`MAX_ROWS` rows are kept (the oldest
go first, as in the recorder). A scene switch starts a recording afresh (a new session).

:class:`Replay` is a loaded recording (a stream and the session's areas) and answers
:meth:`Replay.frame`: the arm's posture, the handles' forces at their attach points, the
samples recorded so far, the path running (planned, and executed so far) at time t. It touches
no work cell: a replay never changes the live robot.
"""

from __future__ import annotations

import dataclasses
import threading
from dataclasses import dataclass

import numpy as np

from flexirob_core.cell.interaction_force import HandlePoint
from flexirob_core.errors import AppError
from flexirob_core.persistence.stream import MAX_ROWS, StateStream, StreamRecorder, StreamState
from flexirob_core.robot.model import RobotModel
from flexirob_core.teaching.events import Event
from flexirob_core.teaching.recorder import AreaRecord

CONTROL_CYCLE_S = 0.012  # an executed path's points are one per 12 ms control cycle


class LiveStream:
    """The live cell's state stream (module docstring). Thread-safe."""

    def __init__(self, rate_hz: float = 50.0) -> None:
        self.rate_hz = rate_hz
        self._lock = threading.Lock()
        self._recorder = StreamRecorder(rate_hz)
        self._cell: object | None = None  # the cell being recorded (set by restart)
        self._base: StateStream | None = None  # the recording before this cell
        self.skipped = 0  # polls skipped because a copy held the recorder

    def restart(self, cell: object, keep: bool = False, base: StateStream | None = None) -> None:
        """Record ``cell`` from now on (the work cell was replaced; its clock goes on from the old one's).

        ``keep``: the recording so far goes on (a reset); else ``base`` (a loaded session's
        stream, or None) is what comes before. Polls of any other cell are ignored from now on
        (the old cell's last chunk may still come)."""
        with self._lock:
            if keep:
                base = self._stream_locked()
            self._base = base if base is not None and len(base) else None
            self._recorder = StreamRecorder(self.rate_hz)
            self._cell = cell

    def poll(self, cell: object) -> None:
        """Sample ``cell`` if a period passed (simulation thread, outside the simulation lock)."""
        if not self._lock.acquire(blocking=False):
            self.skipped += 1
            return
        try:
            if cell is not self._cell:
                return  # the old cell's last chunk after a replacement: not this recording's
            self._recorder.poll(cell)  # type: ignore[arg-type]  # a WorkCell
        finally:
            self._lock.release()

    def stream(self) -> StateStream | None:
        """A copy of the recording so far, or None if nothing was recorded yet."""
        with self._lock:
            return self._stream_locked()

    def _stream_locked(self) -> StateStream | None:
        live = self._recorder.stream() if self._recorder.rows else None
        if self._base is None:
            return live
        return self._base if live is None else concat_streams(self._base, live)


def concat_streams(a: StateStream, b: StateStream, max_rows: int = MAX_ROWS) -> StateStream:
    """``a`` then ``b``: ``b``'s times (rows, events, paths) shifted to start at least one sample
    period after ``a`` ends; mode and pair codes merged; the oldest rows dropped beyond
    ``max_rows``. Streams of different robots or handles do not join: ``b`` alone is returned."""
    if not len(a):
        return b
    if not len(b) or a.joint_names != b.joint_names or a.handles != b.handles:
        return b if len(b) else a
    shift = max(0.0, a.t_end + 1.0 / a.rate_hz - b.t_start)
    modes = list(a.modes) + [m for m in b.modes if m not in a.modes]
    pairs = list(a.pair_names) + [p for p in b.pair_names if p not in a.pair_names]
    mode_map = np.array([modes.index(m) for m in b.modes] or [0], np.uint8)
    pair_map = np.array([pairs.index(p) for p in b.pair_names] or [0], np.int32)
    cols = {k: np.concatenate([a.columns[k], b.columns[k]]) for k in a.columns}
    cols["t"] = np.concatenate([a.columns["t"], b.columns["t"] + shift])
    cols["mode"] = np.concatenate([a.columns["mode"], mode_map[b.columns["mode"]]]).astype(np.uint8)
    moved = [dataclasses.replace(e, t=e.t + shift) for e in b.events]
    paths = [
        dataclasses.replace(
            tr, t_start=tr.t_start + shift, t_end=tr.t_end + shift, pairs=tuple(int(pair_map[k]) for k in tr.pairs)
        )
        for tr in b.trajectories
    ]
    out = StateStream(
        rate_hz=a.rate_hz,
        joint_names=a.joint_names,
        handles=a.handles,
        modes=tuple(modes),
        columns=cols,
        pair_names=tuple(pairs),
        collision_row=np.concatenate([a.collision_row, b.collision_row + len(a)]).astype(np.int32),
        collision_pair=np.concatenate([a.collision_pair, pair_map[b.collision_pair]]).astype(np.int32),
        events=[*a.events, *moved],
        trajectories=[*a.trajectories, *paths],
        tool_offset=a.tool_offset,
        dropped_rows=a.dropped_rows + b.dropped_rows,
    )
    return _tail(out, max_rows)


def _tail(s: StateStream, max_rows: int) -> StateStream:
    """The last ``max_rows`` rows of ``s`` (events and paths before them dropped too)."""
    drop = len(s) - max_rows
    if drop <= 0:
        return s
    t0 = float(s.t[drop])
    keep = s.collision_row >= drop
    return dataclasses.replace(
        s,
        columns={k: v[drop:].copy() for k, v in s.columns.items()},
        collision_row=(s.collision_row[keep] - drop).astype(np.int32),
        collision_pair=s.collision_pair[keep],
        events=[e for e in s.events if e.t >= t0],
        trajectories=[tr for tr in s.trajectories if tr.t_start >= t0],
        dropped_rows=s.dropped_rows + drop,
    )


@dataclass(frozen=True)
class ReplayFrame:
    """What a replay shows at time ``t`` (s of the recording's clock). Positions m, forces N."""

    t: float
    state: StreamState
    attach: dict[str, np.ndarray]  # handle -> where its force acts (3,)
    samples: np.ndarray  # (n, 3) end-effector points of the samples recorded up to t
    planned: np.ndarray | None  # (k, 3) the path running (or last run) at t, as planned
    executed: np.ndarray  # (m, 3) its executed points up to t
    collided: bool


class Replay:
    """A recording to scrub (module docstring): ``stream`` and the session's finished ``areas``."""

    def __init__(self, stream: StateStream, areas: list[AreaRecord] | tuple[AreaRecord, ...] = ()) -> None:
        if len(stream) == 0:
            raise AppError("the recording is empty: nothing to replay")
        self.stream = stream
        self._robot = RobotModel.lwr()
        spec = self._robot.spec
        frames = {"hand": spec.ee_frame, "elbow": spec.elbow_frame, "wrist": spec.wrist_frame}
        self._points = {
            h: HandlePoint(frames[h], stream.tool_offset if h == "hand" else (0.0, 0.0, 0.0))
            for h in stream.handles
            if h in frames
        }
        t = [a.t for a in areas if len(a)]
        x = [a.x for a in areas if len(a)]
        self._sample_t = np.concatenate(t) if t else np.zeros(0)
        self._sample_x = np.concatenate(x).reshape(-1, 3) if x else np.zeros((0, 3))
        order = np.argsort(self._sample_t, kind="stable")
        self._sample_t, self._sample_x = self._sample_t[order], self._sample_x[order]

    @property
    def t_start(self) -> float:
        return self.stream.t_start

    @property
    def t_end(self) -> float:
        return self.stream.t_end

    @property
    def events(self) -> list[Event]:
        return self.stream.events

    def event_times(self) -> np.ndarray:
        """Times of the events within the recording, s, sorted."""
        ts = np.array(sorted(e.t for e in self.stream.events), float)
        return ts[(ts >= self.t_start) & (ts <= self.t_end)]

    def next_event(self, t: float, direction: int) -> float | None:
        """The first event time after ``t`` (``direction`` > 0) or before it (< 0), or None.

        Times within 1 ms of ``t`` count as ``t`` itself, so repeated jumps move on."""
        e = self.event_after(t, direction)
        return None if e is None else float(e.t)

    def event_after(self, t: float, direction: int) -> Event | None:
        """The first event after ``t`` (``direction`` > 0) or before it (< 0), or None (see :meth:`next_event`)."""
        inside = [e for e in self.stream.events if self.t_start <= e.t <= self.t_end]
        if direction > 0:
            later = [e for e in inside if e.t > t + 1e-3]
            return min(later, key=lambda e: e.t) if later else None
        earlier = [e for e in inside if e.t < t - 1e-3]
        return max(earlier, key=lambda e: e.t) if earlier else None

    def frame(self, t: float) -> ReplayFrame:
        """The recording at ``t`` (clamped to it)."""
        t = min(max(float(t), self.t_start), self.t_end)
        state = self.stream.at(t)
        attach = {"hand": state.hand_position, "elbow": state.elbow_position}
        for h, point in self._points.items():
            if h not in attach:
                attach[h] = np.asarray(point.position(self._robot, state.q), float)
        samples = self._sample_x[: int(np.searchsorted(self._sample_t, t, side="right"))]
        planned, executed, collided = None, np.zeros((0, 3)), False
        started = [tr for tr in self.stream.trajectories if tr.t_start <= t]
        if started:
            tr = started[-1]
            planned = tr.planned.astype(float)
            n = len(tr.executed) if t >= tr.t_end else int((t - tr.t_start) / CONTROL_CYCLE_S) + 1
            executed = tr.executed[: max(0, min(n, len(tr.executed)))].astype(float)
            collided = bool(tr.collided) and t >= tr.t_end
        return ReplayFrame(t, state, attach, samples, planned, executed, collided)
