"""A kinematic preview of a path before it is executed: where the arm will collide, and which
stretches it cannot follow.

The preview runs the execution phase's control law without physics: every outer cycle
(12 ms, as in :class:`~flexirob_core.execution.executor.Executor`) the posture source (the
trained learner's ``predict_one``) gives q_des for x_des(t + cycle), and the hierarchical
controller's commanded velocity is integrated from the previous command,

    q_{k+1} = clip(q_k + q̇_cmd(q_k, x_des(t_k), ẋ_des(t_k + cycle/2), q_des) · cycle),

which is what the executor commands; in execution the plant's joint position mode then tracks
that command, so the preview differs from the run only by the plant's tracking error. At every
cycle the robot at q_k is checked by a :class:`~flexirob_core.robot.collision.CollisionMonitor`
and its task error ‖x_des(t_k) − x(q_k)‖ is measured.

Per path segment (between consecutive path points) the preview reports:

* ``colliding`` — the cycle nearest the segment (by arc length) had the arm in contact;
* ``unreachable`` — a segment end lies beyond the reach (``reach − margin`` from the shoulder)
  or below ``floor_z`` (the executor refuses such a path before it starts), or the kinematic
  run's task error there exceeds ``follow_tol`` (joint limits or a singularity stop the arm
  from following exactly).

A drawn path starts with the *approach*: the straight stretch from where the hand is to the
stroke's first point (``approach`` segments, 0 or 1 from the pad). The preview judges it as a
stretch of its own (:attr:`PreviewResult.stretches`): its segments, whether it collides or cannot
be followed, and its share of the contact time, so that contact on the way to the stroke is not
taken for contact on the stroke. A cycle belongs to the approach while x_des(t) lies on it
(:func:`on_approach`).

Only two of those make the path one the executor will not run (``PreviewResult.executable``
is False): an end out of reach or below the floor (refused before it starts), or a predicted
task error beyond the executor's ``abort_error`` (50 mm: it would stop there). A stretch that
is merely followed less exactly than ``follow_tol`` is shown, not forbidden.

Integration is cheap (no plant, no 1 kHz inner loop), so a preview runs many times faster than
real time; ``PreviewResult.seconds`` says how long it took.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from flexirob_core.execution.hierarchical_controller import HierarchicalController
from flexirob_core.execution.trajectory import Path
from flexirob_core.robot.collision import CollisionMonitor
from flexirob_core.robot.model import RobotModel

PostureSource = Callable[[np.ndarray], np.ndarray]

#: Bounds of one preview (checked before anything runs): the number of outer cycles (12 ms
#: each: 10 000 cycles = a 120 s path) and of path points.
MAX_PREVIEW_CYCLES = 10_000
MAX_PREVIEW_POINTS = 20_000


def on_approach(path: Path, approach: int, times: np.ndarray) -> np.ndarray:
    """Which instants ``times`` (s) have x_des(t) on the path's first ``approach`` segments
    (the approach from the hand to the stroke's start); bool array like ``times``."""
    times = np.asarray(times, float)
    if approach <= 0 or len(path.points) < 2:
        return np.zeros(times.shape, dtype=bool)
    end = float(path.arc_lengths[min(approach, len(path.points) - 1)])
    arc = np.array([path.arc_length(float(t)) for t in times.reshape(-1)]).reshape(times.shape)
    return arc < end - 1e-9


@dataclass(frozen=True)
class Stretch:
    """One stretch of a previewed path: the ``approach`` from the hand or the drawn ``stroke``.

    ``segments``: its path segments [first, stop); ``colliding`` / ``unreachable``: any of them
    flagged; ``colliding_fraction``: its cycles in contact over all cycles of the path (the
    stretches' shares add up to :attr:`PreviewResult.colliding_fraction`); ``length`` m;
    ``pairs``: the (link, obstacle) pairs in contact on it."""

    kind: str
    segments: tuple[int, int]
    colliding: bool
    unreachable: bool
    colliding_fraction: float
    length: float
    pairs: frozenset[tuple[str, str]] = frozenset()


@dataclass
class PreviewResult:
    """Per-segment flags of a previewed path (module docstring) and per-cycle measurements.

    ``colliding`` and ``unreachable`` have one entry per path segment (len(points) − 1);
    ``cycle_errors`` (m) and ``cycle_colliding`` one per 12 ms cycle.
    """

    points: np.ndarray
    colliding: np.ndarray
    unreachable: np.ndarray
    cycle_errors: np.ndarray
    cycle_colliding: np.ndarray
    collision_pairs: set[tuple[str, str]] = field(default_factory=set)
    seconds: float = 0.0
    duration: float = 0.0
    #: Segments with an end beyond the reach or below the floor (the executor refuses them).
    out_of_reach: np.ndarray | None = None
    #: The executor's abort threshold on the task error (m).
    abort_error: float = 0.05
    #: Leading segments that are the approach from the hand (module docstring), and per cycle
    #: whether x_des was on it.
    approach: int = 0
    cycle_on_approach: np.ndarray | None = None
    #: Pairs in contact on the approach and on the stroke.
    approach_pairs: set[tuple[str, str]] = field(default_factory=set)
    stroke_pairs: set[tuple[str, str]] = field(default_factory=set)

    @property
    def colliding_fraction(self) -> float:
        """Fraction of the cycles with the arm in contact (comparable with an execution's
        ``collision_cycles / cycles``)."""
        return float(np.mean(self.cycle_colliding)) if len(self.cycle_colliding) else 0.0

    @property
    def unreachable_fraction(self) -> float:
        """Fraction of the segments flagged unreachable."""
        return float(np.mean(self.unreachable)) if len(self.unreachable) else 0.0

    @property
    def max_error(self) -> float:
        """The largest predicted task error ‖x_des − x‖ over the run (m)."""
        return float(self.cycle_errors.max()) if len(self.cycle_errors) else 0.0

    @property
    def stretches(self) -> list[Stretch]:
        """The approach (if the path has one) and the stroke, each judged on its own."""
        n_seg = len(self.colliding)
        k = min(max(self.approach, 0), n_seg)
        n_cyc = len(self.cycle_colliding)
        on = self.cycle_on_approach if self.cycle_on_approach is not None else np.zeros(n_cyc, dtype=bool)
        seg_len = np.linalg.norm(np.diff(self.points, axis=0), axis=1) if len(self.points) > 1 else np.zeros(0)
        out = []
        for kind, lo, hi, cycles, pairs in (
            ("approach", 0, k, on, self.approach_pairs),
            ("stroke", k, n_seg, ~on, self.stroke_pairs),
        ):
            if hi <= lo:
                continue
            share = float(np.count_nonzero(self.cycle_colliding & cycles)) / n_cyc if n_cyc else 0.0
            out.append(
                Stretch(
                    kind,
                    (lo, hi),
                    bool(self.colliding[lo:hi].any()),
                    bool(self.unreachable[lo:hi].any()),
                    share,
                    float(seg_len[lo:hi].sum()),
                    frozenset(pairs),
                )
            )
        return out

    @property
    def executable(self) -> bool:
        """False if the executor would refuse the path (an end out of reach or below the floor)
        or abort it (a predicted task error beyond ``abort_error``)."""
        refused = self.out_of_reach if self.out_of_reach is not None else self.unreachable
        return not bool(np.any(refused)) and self.max_error <= self.abort_error


class Previewer:
    """Owns its robot model copy and collision monitor, so a preview can run in any thread
    while the work cell runs its own (pinocchio's data and FCL objects are not shared)."""

    def __init__(
        self,
        robot: RobotModel,
        obstacles,
        controller: HierarchicalController | None = None,
        floor_z: float = 0.02,
        margin: float = 0.02,
        follow_tol: float = 0.01,
        abort_error: float = 0.05,
    ) -> None:
        self.robot = robot.copy()
        self.monitor = CollisionMonitor(self.robot, obstacles)
        gains = controller.gains if controller is not None else None
        self.controller = HierarchicalController(self.robot, gains)
        self.floor_z = floor_z
        self.margin = margin
        self.follow_tol = follow_tol
        self.abort_error = abort_error

    def preview(
        self,
        path: Path,
        q_start: np.ndarray,
        posture: PostureSource,
        reset_posture: Callable[[], None] | None = None,
        approach: int = 0,
    ) -> PreviewResult:
        """Run ``path`` kinematically from ``q_start`` with ``posture`` as the q_des source;
        its first ``approach`` segments are the approach from the hand (module docstring)."""
        cycle = self.controller.gains.cycle_s
        n_cycles = int(np.ceil(path.duration / cycle)) + 1
        if n_cycles > MAX_PREVIEW_CYCLES:
            raise ValueError(
                f"the path lasts {path.duration:.0f} s; a preview covers at most {MAX_PREVIEW_CYCLES * cycle:.0f} s"
            )
        if len(path.points) > MAX_PREVIEW_POINTS:
            raise ValueError(f"the path has {len(path.points)} points; a preview takes at most {MAX_PREVIEW_POINTS}")
        t_wall = time.perf_counter()
        robot = self.robot
        if reset_posture is not None:
            reset_posture()
        q = robot.clip_to_limits(np.asarray(q_start, float), 0.0)
        errors = np.zeros(n_cycles)
        hits = np.zeros(n_cycles, dtype=bool)
        arc = np.zeros(n_cycles)
        pairs: set[tuple[str, str]] = set()
        on_appr = on_approach(path, approach, np.arange(n_cycles) * cycle)
        stretch_pairs: tuple[set[tuple[str, str]], set[tuple[str, str]]] = (set(), set())
        for k in range(n_cycles):
            t = k * cycle
            x_des, _ = path.sample(t)
            arc[k] = path.arc_length(t)
            errors[k] = float(np.linalg.norm(x_des - robot.fk_ee(q)))
            report = self.monitor.check(q, with_distance=False)
            if report.in_collision:
                hits[k] = True
                pairs.update(report.pairs)
                stretch_pairs[0 if on_appr[k] else 1].update(report.pairs)
            _, dx_mid = path.sample(t + 0.5 * cycle)
            x_next, _ = path.sample(t + cycle)
            q_des = np.asarray(posture(x_next), float)
            dq = self.controller.velocity(q, x_des, dx_mid, q_des)
            q = robot.clip_to_limits(q + dq * cycle, self.controller.gains.limit_margin)
        colliding, far = self._per_segment(path, arc, hits, errors)
        out_of_reach = self._out_of_reach(path.points, q_start)
        return PreviewResult(
            points=path.points.copy(),
            colliding=colliding,
            unreachable=far | out_of_reach,
            cycle_errors=errors,
            cycle_colliding=hits,
            collision_pairs=pairs,
            seconds=time.perf_counter() - t_wall,
            duration=path.duration,
            out_of_reach=out_of_reach,
            abort_error=self.abort_error,
            approach=max(0, min(int(approach), len(path.points) - 1)),
            cycle_on_approach=on_appr,
            approach_pairs=stretch_pairs[0],
            stroke_pairs=stretch_pairs[1],
        )

    def _per_segment(
        self, path: Path, arc: np.ndarray, hits: np.ndarray, errors: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Each segment takes the flags of the cycles whose x_des lies on it, or, if the path
        moves faster than one segment per cycle, of the cycle nearest its midpoint."""
        s = path.arc_lengths
        mids = 0.5 * (s[:-1] + s[1:])
        order = np.clip(np.searchsorted(arc, mids), 1, len(arc) - 1)
        nearest = np.where(np.abs(arc[order - 1] - mids) <= np.abs(arc[order] - mids), order - 1, order)
        colliding = hits[nearest].copy()
        far = errors[nearest] > self.follow_tol
        # Cycles inside a segment (slow paths: many cycles per segment) all count.
        seg_of_cycle = np.clip(np.searchsorted(s, arc, side="right") - 1, 0, len(s) - 2)
        np.logical_or.at(colliding, seg_of_cycle, hits)
        np.logical_or.at(far, seg_of_cycle, errors > self.follow_tol)
        return colliding, far

    def _out_of_reach(self, points: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Segments with an end beyond the reach or below the floor (as ``check_reachable``)."""
        shoulder = self.robot.shoulder_position(np.asarray(q, float))
        bad = (np.linalg.norm(points - shoulder, axis=1) > self.robot.reach - self.margin) | (
            points[:, 2] < self.floor_z
        )
        return bad[:-1] | bad[1:]
