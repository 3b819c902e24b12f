"""What the browser tool shows, as typed values: the status the pages poll and the render snapshot.

:class:`AppStatus` is the JSON served at ``GET /api/status`` (the tablet page, the browser tests
and the benchmark read it) and handed to every panel's ``refresh``; :meth:`AppStatus.to_json`
keeps the field names the pages use. :class:`Snapshot` is what the 3D view draws in one frame.
Both are copies made under the façade's simulation lock and read outside it: nothing here
refers back to the live work cell.

Units: positions m, forces N, times s (``t`` simulated), errors mm, ``sim_max_gap_*`` wall ms.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from flexirob_core.cell.posture import PostureCheck
from flexirob_core.cell.scene import Scene
from flexirob_core.execution.executor import ExecutionResult
from flexirob_core.execution.trajectory import DrawingPlane
from flexirob_core.learning.base import FitProgress

StatusJSON = dict[str, Any]
"""The JSON form of :class:`AppStatus` (what ``/api/status`` serves and panels receive)."""


@dataclass
class TrajectoryRecord:
    """One executed (or refused) trajectory as the page shows it; ``result`` set when it ends."""

    label: str
    planned: np.ndarray  # (n, 3) m, the task-space path as planned
    result: ExecutionResult | None = None


@dataclass
class TrainingState:
    """The background training run as the app tracks it (mutated under the simulation lock)."""

    state: str = "idle"  # idle | running | done | failed | cancelled
    epoch: int = 0
    max_epochs: int = 0
    mse: float = float("nan")  # normalised MSE of the last epoch
    mse_rad: float = float("nan")  # MSE in rad²
    history: list[float] = field(default_factory=list)  # normalised MSE per epoch
    message: str = ""
    samples: int = 0
    budget_s: float | None = None  # the fit's wall-time budget, s
    elapsed_s: float = 0.0  # wall time of the fit at the last report, s

    def progress(self, p: FitProgress) -> None:
        """Take one progress report of the worker."""
        self.epoch, self.max_epochs, self.mse, self.mse_rad = p.epoch, p.max_epochs, p.mse, p.mse_rad
        self.elapsed_s = p.elapsed_s
        if p.budget_s is not None:
            self.budget_s = p.budget_s
        self.history.append(p.mse)

    def status(self) -> TrainingStatus:
        return TrainingStatus(
            self.state,
            self.epoch,
            self.max_epochs,
            self.mse,
            self.mse_rad,
            self.message,
            self.samples,
            self.budget_s,
            self.elapsed_s,
        )


@dataclass(frozen=True)
class TrainingStatus:
    state: str
    epoch: int
    max_epochs: int
    mse: float
    mse_rad: float
    message: str
    samples: int
    budget_s: float | None = None
    elapsed_s: float = 0.0

    def to_json(self) -> StatusJSON:
        return {
            "state": self.state,
            "epoch": self.epoch,
            "max_epochs": self.max_epochs,
            "mse": self.mse,
            "mse_rad": self.mse_rad,
            "message": self.message,
            "samples": self.samples,
            "budget_s": self.budget_s,
            "elapsed_s": self.elapsed_s,
        }


@dataclass(frozen=True)
class TrajectoryStatus:
    label: str
    points: int
    done: bool
    completed: bool
    stop_reason: str
    error_mean_mm: float | None
    error_max_mm: float | None
    collided: bool
    collision_pairs: tuple[str, ...]  # "link|obstacle"

    @classmethod
    def of(cls, record: TrajectoryRecord) -> TrajectoryStatus:
        r = record.result
        if r is None:
            return cls(record.label, len(record.planned), False, False, "", None, None, False, ())
        return cls(
            record.label,
            len(record.planned),
            True,
            bool(r.completed),
            r.stop_reason,
            r.error_mean_mm,
            r.error_max_mm,
            bool(r.collided),
            tuple(sorted(f"{a}|{b}" for a, b in r.collision_pairs)),
        )

    def to_json(self) -> StatusJSON:
        return {
            "label": self.label,
            "points": self.points,
            "done": self.done,
            "completed": self.completed,
            "stop_reason": self.stop_reason,
            "error_mean_mm": self.error_mean_mm,
            "error_max_mm": self.error_max_mm,
            "collided": self.collided,
            "collision_pairs": list(self.collision_pairs),
        }


@dataclass(frozen=True)
class AppStatus:
    """The whole status (see the module docstring); ``extra`` = what the server adds (render rate, cameras)."""

    scene: str
    scenes: tuple[str, ...]
    mode: str
    t: float
    recording_area: str | None
    sample_count: int
    areas: tuple[tuple[str, int], ...]  # finished areas: (name, samples)
    hand: np.ndarray
    elbow: np.ndarray
    q: np.ndarray
    forces: dict[str, float]  # |force| per handle, N
    drag_owner: int | None
    colliding_links: tuple[str, ...]
    colliding_obstacles: tuple[str, ...]
    training: TrainingStatus
    trained: bool
    executing: bool
    live_error_mm: float | None
    trajectories: tuple[TrajectoryStatus, ...]
    waypoints: tuple[np.ndarray, ...]
    planes: dict[str, tuple[float, float]]  # name → (width, height), m
    sim_rate: float  # simulated seconds per wall second
    sim_max_gap_ms: float  # longest wall time between two simulation chunks since the app started
    sim_max_gap_own_ms: float  # the same less the time the OS kept the simulation thread off the CPUs
    sim_max_lock_hold_ms: float  # longest hold of the simulation lock, less the holder's OS run-queue time
    drag_trace: dict[str, Any]
    messages: tuple[str, ...]
    mode_history: tuple[str, ...]
    #: The same changes with their simulated times: ((t, mode), …), newest last.
    mode_log: tuple[tuple[float, str], ...] = ()
    extra: dict[str, Any] = field(default_factory=dict)
    #: Live teaching feedback (see TeachingApp.app_status): the area the hand is in, the
    #: constraint in words and ✓/✗, why nothing records, flagged-sample counts, per-area quality.
    teaching: dict[str, Any] = field(default_factory=dict)

    @property
    def total_samples(self) -> int:
        return sum(k for _, k in self.areas)

    def to_json(self) -> StatusJSON:
        trajs = [r.to_json() for r in self.trajectories]
        return _finite(
            {
                "scene": self.scene,
                "scenes": list(self.scenes),
                "mode": self.mode,
                "t": self.t,
                "recording_area": self.recording_area,
                "sample_count": self.sample_count,
                "areas": [{"name": n, "samples": k} for n, k in self.areas],
                "total_samples": self.total_samples,
                "hand": self.hand.tolist(),
                "elbow": self.elbow.tolist(),
                "q": self.q.tolist(),
                "forces": dict(self.forces),
                "drag_owner": self.drag_owner,
                "colliding_links": list(self.colliding_links),
                "colliding_obstacles": list(self.colliding_obstacles),
                "training": self.training.to_json(),
                "trained": self.trained,
                "executing": self.executing,
                "live_error_mm": self.live_error_mm,
                "trajectories": trajs,
                "trajectories_with_collision": sum(1 for r in self.trajectories if r.collided),
                "waypoints": [w.tolist() for w in self.waypoints],
                "planes": {n: {"width": w, "height": h} for n, (w, h) in self.planes.items()},
                "sim_rate": self.sim_rate,
                "sim_max_gap_ms": self.sim_max_gap_ms,
                "sim_max_gap_own_ms": self.sim_max_gap_own_ms,
                "sim_max_lock_hold_ms": self.sim_max_lock_hold_ms,
                "drag_trace": self.drag_trace,
                "messages": list(self.messages),
                "mode_history": list(self.mode_history),
                "mode_log": [[t, m] for t, m in self.mode_log],
                "teaching": self.teaching,
                **self.extra,
            }
        )


@dataclass(frozen=True)
class Samples:
    """Recorded end-effector points: finished areas' (name, (n, 3) m) and the open area's (or None)."""

    key: tuple  # changes whenever the points shown must be redrawn
    done: tuple[tuple[str, np.ndarray], ...]
    open: np.ndarray | None


@dataclass(frozen=True)
class TrajectoryView:
    """The newest trajectory as drawn: planned path and the executed one so far ((n, 3) m each),
    with the executed points' contact flags ((n,) bool: the arm touched at that cycle)."""

    key: tuple  # changes whenever the lines must be redrawn
    planned: np.ndarray | None  # None: no trajectory
    executed: np.ndarray
    collided: bool
    colliding: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))


@dataclass(frozen=True)
class Snapshot:
    """What the render loop draws in one frame, copied out under the simulation lock.

    ``samples`` and ``trajectory`` are None when their key equals the one the caller passed
    (nothing to redraw), so a frame copies point arrays only when they changed."""

    scene_id: int  # changes when the work cell is replaced (scene start/switch/reset/import)
    scene: Scene
    planes: dict[str, DrawingPlane]
    q: np.ndarray
    t: float
    mode: str
    handles: dict[str, np.ndarray]
    forces: dict[str, np.ndarray]
    targets: dict[str, np.ndarray | None]
    dragging: frozenset[str]
    colliding_links: frozenset[str]
    colliding_obstacles: frozenset[str]
    min_distance: float
    recording: str | None
    recording_count: int
    area_sizes: tuple[tuple[str, int], ...]
    executing: bool
    waypoints: tuple[np.ndarray, ...]
    samples: Samples | None
    trajectory: TrajectoryView | None
    feedback: PostureCheck | None = None  # the area the hand is in / nearest, and its constraint


@dataclass(frozen=True)
class ExecutionTrail:
    """The newest trajectory for a live view (the pad): its record and the hand's measured
    positions from index ``since`` on, in m (one row per 12 ms control cycle)."""

    record: TrajectoryRecord | None  # None: no trajectory yet
    executing: bool  # ``record`` is being executed now
    trail: np.ndarray  # (k, 3) m, measured hand positions since the index asked for
    cycles: int  # measured positions so far (the index of the next one)
    colliding: bool  # a link collides now
    cycle_colliding: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))  # (cycles,) contact per cycle


def _finite(obj: Any) -> Any:
    """JSON-safe copy: NaN/inf become None."""
    if isinstance(obj, float):
        return obj if np.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_finite(v) for v in obj]
    return obj
