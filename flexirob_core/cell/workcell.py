"""The work cell: the simulated robot in its scene, with everything that acts on it each millisecond.

One :class:`WorkCell` owns the robot backend, the controllers' robot model, the interaction
controller with its recorder, the collision monitor and the interaction handles (the hand, the
elbow, the wrist and a point grabbed anywhere on a link, each pulled by a capped spring). :meth:`WorkCell.step` is the 1 kHz loop::

    state → handle forces → interaction controller (mode) → executor (if executing)
          → torque of the mode → backend step;  every 12 ms: collision check

The backend is injected (``WorkCell(backend=...)``); by default it is a
:class:`~flexirob_core.robot.pybullet_plant.PybulletPlant`. The cell uses only what
:class:`~flexirob_core.robot.backend.RobotBackend` declares. The handles are simulated hands:
their spring forces are applied through
:meth:`~flexirob_core.robot.backend.SimulatedBackend.apply_external_force`, so they exist only
on a simulated backend — on a real robot a person pushes the arm itself, and
:meth:`WorkCell.set_handle` refuses.

The browser app and the headless tutor drive the same object; nothing here knows about either.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from flexirob_core.cell.interaction_force import HandlePoint, SpringHandleGains, spring_force
from flexirob_core.cell.scene import Area
from flexirob_core.errors import BackendError, CommandRefused
from flexirob_core.robot.backend import JointState, RobotBackend, SimulatedBackend
from flexirob_core.robot.collision import CollisionMonitor, CollisionReport
from flexirob_core.robot.model import RobotModel
from flexirob_core.teaching.events import Event
from flexirob_core.teaching.interaction_controller import InteractionController, InteractionThresholds, Mode
from flexirob_core.teaching.recorder import COLLIDING, OUTSIDE_AREA, Recorder, Sample

#: The handle a person takes hold of anywhere on a link (see :meth:`WorkCell.attach_grab`).
GRAB = "grab"
#: A grabbed point lies within this distance of its link's frame origin (m).
MAX_GRAB_OFFSET_M = 0.5


@dataclass
class Handle:
    """A draggable handle: where it attaches, and where it is pulled to (None = released)."""

    point: HandlePoint
    link: str
    target: np.ndarray | None = None
    force: np.ndarray = field(default_factory=lambda: np.zeros(3))  # last applied force, N


class WorkCell:
    """See the module docstring. ``scene`` provides ``collision_objects``; None = empty cell.

    ``backend`` is the robot to drive; None builds a :class:`PybulletPlant` for ``robot`` at
    ``q0`` (default: the home posture), paced to the wall clock if ``realtime``, its clock
    starting at ``t0`` s (a session's clock goes on across a reset). A given backend is used
    where it stands — its posture, clock and pacing are its own, so ``q0``, ``t0`` and
    ``realtime`` are refused with it — and the cell closes it in :meth:`close`.
    """

    CYCLE_STEPS = 12  # outer control / collision cycle: 12 ms at 1 kHz (paper)

    def __init__(
        self,
        scene=None,
        robot: RobotModel | None = None,
        q0: np.ndarray | None = None,
        realtime: bool = False,
        recorder: Recorder | None = None,
        thresholds: InteractionThresholds | None = None,
        spring: SpringHandleGains | None = None,
        on_event: Callable[[Event], None] | None = None,
        *,
        backend: RobotBackend | None = None,
        t0: float = 0.0,
    ) -> None:
        self.robot = robot or RobotModel.lwr()
        self.scene = scene
        if backend is None:
            # Imported here so that a cell on another backend never loads pybullet.
            from flexirob_core.robot.pybullet_plant import PybulletPlant

            q0 = self.robot.home.copy() if q0 is None else np.asarray(q0, float)
            backend = PybulletPlant(self.robot.spec, realtime=realtime, q0=q0, t0=t0)
        elif q0 is not None or realtime or t0:
            raise BackendError("q0, realtime and t0 belong to the backend: set them when building it")
        elif backend.nq != self.robot.nq:
            raise BackendError(f"backend has {backend.nq} joints, the robot model {self.robot.nq}")
        self.backend: RobotBackend = backend
        q0 = backend.state().q
        self.monitor = CollisionMonitor(self.robot, scene.collision_objects if scene is not None else [])
        self.recorder = recorder or Recorder()
        self.spring = spring or SpringHandleGains()
        self.next_area_name: str | None = None
        self._on_event = on_event
        self.interaction = InteractionController(
            self.robot,
            thresholds,
            on_event=self._event,
            on_area_start=self._area_start,
            on_sample=self._sample,
            on_area_end=self._area_end,
        )
        self.handles: dict[str, Handle] = {
            "hand": Handle(HandlePoint.at(self.robot.spec.ee_frame, self.robot.tool_offset), self.robot.spec.ee_frame),
            "elbow": Handle(HandlePoint(self.robot.spec.elbow_frame), self.robot.spec.elbow_frame),
            # The wrist (A6 centre): the virtual tutor steadies it, as a person holding the
            # robot's hand also sets which way the hand points.
            "wrist": Handle(HandlePoint(self.robot.spec.wrist_frame), self.robot.spec.wrist_frame),
            # A point a person took hold of anywhere on a link (the browser's press on the arm):
            # re-attached by attach_grab before each grab.
            GRAB: Handle(HandlePoint(self.robot.spec.elbow_frame), self.robot.spec.elbow_frame),
        }
        self.executor = None  # an Executor while one runs (see execution.py)
        #: Also compute the minimum link–obstacle distance each cycle (the UI shows it; the
        #: headless evaluation only counts contacts and switches it off).
        self.collision_distance = True
        self.collision: CollisionReport = self.monitor.check(q0)
        self._open_box: Area | None = None  # the scene area whose box the open area's samples are checked against
        self._steps = 0
        self.state: JointState = self.backend.state()

    @property
    def plant(self) -> RobotBackend:
        """The backend under its old name (kept for callers written before the seam)."""
        return self.backend

    @property
    def simulated(self) -> bool:
        """True if the backend is a simulation (the handles can pull it)."""
        return isinstance(self.backend, SimulatedBackend)

    # --- wiring of the interaction controller to the recorder ---------------------------------
    def _event(self, event: Event) -> None:
        if self._on_event is not None:
            self._on_event(event)

    def _area_start(self, q_init: np.ndarray, x_init: np.ndarray, t: float) -> None:
        name = self.next_area_name or f"area {len(self.recorder.areas) + 1}"
        self.recorder.start_area(name, q_init, t)
        # Samples are checked against the scene area of that name, else the nearest one.
        self._open_box = None
        if self.scene is not None:
            from flexirob_core.cell.posture import nearest_training_area

            self._open_box = self.scene.training_areas.get(name) or nearest_training_area(self.scene, x_init)

    def _sample(self, t: float, q: np.ndarray, dq: np.ndarray, force: np.ndarray) -> None:
        x = self.robot.fk_ee(q)
        # Flags (kept, excluded from training): hand outside the area's box; a link colliding
        # at the last 12 ms collision check.
        flags = COLLIDING if self.collision.in_collision else 0
        if self._open_box is not None and not self._open_box.contains(x):
            flags |= OUTSIDE_AREA
        self.recorder.offer(Sample(t, x, q, dq, force, "impedance", flags))

    def _area_end(self, t: float, keep: bool) -> None:
        if self.recorder.current is None:
            return
        if keep:
            self.recorder.finish_area()
        else:
            self.recorder.discard_current()

    # --- handles -------------------------------------------------------------------------------
    def set_handle(self, name: str, target: np.ndarray | None) -> None:
        """Pull handle ``name`` ("hand", "elbow", "wrist", "grab") toward ``target`` (m), or release it (None)."""
        if name not in self.handles:
            raise ValueError(f"unknown handle {name!r} (one of {', '.join(self.handles)})")
        if target is not None and not self.simulated:
            raise CommandRefused(
                f"handle {name!r} pulls only a simulated robot; this backend "
                f"({type(self.backend).__name__}) is moved by pushing the real arm"
            )
        self.handles[name].target = None if target is None else np.asarray(target, float).copy()

    def attach_grab(self, link: str, point: np.ndarray) -> np.ndarray:
        """Attach the grab handle to ``link`` at the world point ``point`` (m) of its surface,
        where a person took hold of it; returns the point's offset in the link's frame (m).

        Refused while the grab handle pulls, for a link that does not move (the base), and for
        a point farther than :data:`MAX_GRAB_OFFSET_M` from the link's frame origin (no link
        is that large: a point there is not on it)."""
        robot = self.robot
        if self.handles[GRAB].target is not None:
            raise CommandRefused("the arm is already held at a grabbed point; let go first")
        if not robot.model.existFrame(link):
            raise ValueError(f"unknown link {link!r}")
        fid = robot.model.getFrameId(link)
        if robot.model.frames[fid].parentJoint == 0:
            raise CommandRefused(f"{link} does not move: take hold of the arm above the base")
        p = np.asarray(point, float)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ValueError(f"the grab point must be 3 finite numbers, got {point!r}")
        robot.forward(self.state.q)
        offset = robot.data.oMf[fid].actInv(p)
        if float(np.linalg.norm(offset)) > MAX_GRAB_OFFSET_M:
            raise ValueError(
                f"the grab point is {np.linalg.norm(offset):.2f} m from {link}'s origin; "
                f"a point on the link is within {MAX_GRAB_OFFSET_M} m"
            )
        self.handles[GRAB] = Handle(HandlePoint.at(link, offset), link)
        return offset

    def release_all(self) -> None:
        for h in self.handles.values():
            h.target = None

    def handle_position(self, name: str) -> np.ndarray:
        return self.handles[name].point.position(self.robot, self.state.q)

    # --- the 1 kHz loop --------------------------------------------------------------------------
    @property
    def t(self) -> float:
        """The backend's clock (s)."""
        return self.backend.t

    @property
    def mode(self) -> Mode:
        return self.interaction.mode

    def step(self, n: int = 1) -> None:
        for _ in range(n):
            self._step_once()

    def _step_once(self) -> None:
        s = self.backend.state()
        self.state = s
        total, magnitude = np.zeros(3), 0.0
        # Only a simulated backend can have a handle target (set_handle refuses otherwise).
        sim = self.backend if isinstance(self.backend, SimulatedBackend) else None
        for h in self.handles.values():
            if h.target is None or sim is None:
                h.force = np.zeros(3)
                continue
            p = h.point.position(self.robot, s.q)
            h.force = spring_force(h.target, p, h.point.velocity(self.robot, s.q, s.dq), self.spring)
            sim.apply_external_force(h.link, p, h.force)
            total += h.force
            magnitude = max(magnitude, float(np.linalg.norm(h.force)))
        if self.executor is not None:
            self.executor.tick(s)  # updates the position set point of this millisecond
        # The trigger is the strongest single contact: a push on the elbow and a pull on the
        # hand in opposite directions cancel in the sum but are still an interaction, and
        # steadying the arm with a second hand does not add up to a "strong push".
        # A handle with a target is held (a mouse button down): recording never starts then.
        held = any(h.target is not None for h in self.handles.values())
        mode = self.interaction.update(s.t, s.q, s.dq, total, magnitude, held)
        self.backend.step(mode.torque(self.robot, s.q, s.dq))
        self._steps += 1
        if self._steps % self.CYCLE_STEPS == 0:
            self.collision = self.monitor.check(self.backend.state().q, with_distance=self.collision_distance)

    def run(self, seconds: float) -> None:
        self.step(int(round(seconds / self.backend.dt)))

    def close(self) -> None:
        self.backend.close()
