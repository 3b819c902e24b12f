"""The interaction controller: the exploration/execution state machine of the paper's Fig. 2.

It is driven only by the forces acting on the robot and its observed motion, plus explicit
commands (finish area, discard area, train, execute, abort)::

    HOLDING ──force > f_on for t_on (or a held handle, if hold_switches)──▶ GRAVITY_COMPENSATION
    GRAVITY_COMPENSATION ──let go and still (no handle held, ‖q̇‖ < v_still, force < f_off) for t_still──▶
        IMPEDANCE (recording at q_init)   if recording is allowed,
        else HOLDING (TRAINING while training runs): the arm stays where it was put, nothing is recorded
    IMPEDANCE ──strong push (force > f_strong for t_strong)──▶ GRAVITY_COMPENSATION   (area finished)
    IMPEDANCE ──finish_area()──▶ HOLDING   (area finished)      ──discard_area()──▶ HOLDING
    HOLDING/GRAVITY_COMPENSATION ──start_training()──▶ TRAINING ──training_done()──▶ HOLDING
    TRAINING ──force > f_on for t_on──▶ GRAVITY_COMPENSATION   (training goes on in the background)
    HOLDING ──execute()──▶ EXECUTING ──execution_done()──▶ HOLDING
    EXECUTING ──force > f_on for t_on──▶ HOLDING   (a person grabbed the arm: stop)
    any ──abort()──▶ HOLDING

Hysteresis (f_on > f_off) and time windows keep sensor noise from flickering the modes. Every
transition is an :class:`~flexirob_core.teaching.events.Event` with the simulated time and the reason.

*The recording gate.* A pause with the mouse button still down is not "letting go": while a
person holds a handle (``update(..., held=True)``) the arm may be still and the spring force
zero, yet recording does not start. Recording is also off while training runs and while a
caller has blocked it (:meth:`block_recording`, e.g. a tab that does not own the robot); the
arm stays movable (gravity compensation) and :attr:`InteractionController.not_recording_reason`
says why nothing records, in the user's words.

The "force" is the magnitude of the interaction force acting on the robot (N). The simulation
knows it exactly (the handle springs); on the real LWR it would be the estimate from the joint
torque sensors.
"""

from __future__ import annotations

import enum
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from flexirob_core.errors import CommandRefused
from flexirob_core.robot.control_modes import ControlMode, GravityCompensation, Holding, ImpedanceMode
from flexirob_core.robot.model import RobotModel
from flexirob_core.teaching.events import Event


class Mode(str, enum.Enum):
    HOLDING = "holding"
    GRAVITY_COMPENSATION = "gravity_compensation"
    IMPEDANCE = "impedance"
    TRAINING = "training"
    EXECUTING = "executing"


#: Why a command is refused in each mode, in the user's words (``{what}``: "executing", "training").
_REFUSAL: dict[Mode, str] = {
    Mode.HOLDING: "",
    Mode.IMPEDANCE: "finish or discard the area you are recording before {what}",
    Mode.GRAVITY_COMPENSATION: "let go of the arm and wait until it is still before {what}",
    Mode.TRAINING: "wait until training has finished before {what}",
    Mode.EXECUTING: "wait until the trajectory has been executed (or stop it) before {what}",
}


@dataclass(frozen=True)
class InteractionThresholds:
    """Trigger thresholds (N, s, rad/s). See the module docstring for their roles."""

    force_on: float = 8.0
    force_off: float = 3.0
    time_on: float = 0.05
    still_speed: float = 0.05
    still_time: float = 1.0
    force_strong: float = 45.0
    time_strong: float = 0.4
    #: A held handle (``update(..., held=True)``) switches out of HOLDING / TRAINING / EXECUTING
    #: at once, whatever the force. True where the program *knows* a person holds the arm (a
    #: browser drag: the mouse button is down, so even a 2 cm drag giving 6 N moves the arm);
    #: False for force sensing alone (a real robot's noisy τ_ext estimate, the virtual tutor),
    #: where f_on keeps noise from switching.
    hold_switches: bool = False

    def __post_init__(self) -> None:
        if not self.force_off < self.force_on < self.force_strong:
            raise ValueError("thresholds need force_off < force_on < force_strong (hysteresis)")
        if min(self.time_on, self.still_time, self.time_strong, self.still_speed) <= 0:
            raise ValueError("time windows and still_speed must be positive")


class InteractionController:
    """See the module docstring. Call :meth:`update` once per plant step (1 kHz).

    ``on_area_start(q_init, x_init, t)``, ``on_sample(t, q, dq, force)``, ``on_area_end(t,
    keep)`` connect the recorder; ``on_event(event)`` sees every event.
    """

    def __init__(
        self,
        robot: RobotModel,
        thresholds: InteractionThresholds | None = None,
        impedance: dict | None = None,
        on_event: Callable[[Event], None] | None = None,
        on_area_start: Callable[[np.ndarray, np.ndarray, float], None] | None = None,
        on_sample: Callable[[float, np.ndarray, np.ndarray, np.ndarray], None] | None = None,
        on_area_end: Callable[[float, bool], None] | None = None,
    ) -> None:
        self.robot = robot
        self.th = thresholds or InteractionThresholds()
        self._impedance_gains = impedance or {}
        self.on_event = on_event
        self.on_area_start = on_area_start
        self.on_sample = on_sample
        self.on_area_end = on_area_end
        self.mode = Mode.HOLDING
        self.events: list[Event] = []
        self.control: ControlMode = GravityCompensation()  # replaced at the first update
        self._held_since: float | None = None  # force above f_on since
        self._still_since: float | None = None
        self._strong_since: float | None = None
        self._t = 0.0
        self._needs_hold = True
        self._held = False  # a person holds a handle now (the last update's ``held``)
        self._moving = False  # the arm moved faster than still_speed at the last update
        self._training_running = False  # between start_training() and training_done()
        self._blocks: dict[str, str] = {}  # why recording is off: key -> reason in the user's words
        self.execution_control: ControlMode | None = None  # set by the executor

    # --- events ------------------------------------------------------------------------------
    def _emit(self, kind: str, to: Mode | None, reason: str) -> Event:
        event = Event(self._t, kind, self.mode.value, (to or self.mode).value, reason)
        self.events.append(event)
        if to is not None:
            self.mode = to
        if self.on_event is not None:
            self.on_event(event)
        return event

    def _switch(self, to: Mode, reason: str, q: np.ndarray | None = None, x: np.ndarray | None = None) -> None:
        self._emit("mode", to, reason)
        self._held_since = self._still_since = self._strong_since = None
        if to in (Mode.HOLDING, Mode.TRAINING):
            self._needs_hold = True
        elif to is Mode.GRAVITY_COMPENSATION:
            self.control = GravityCompensation()
        elif to is Mode.IMPEDANCE:
            assert q is not None and x is not None
            self.control = ImpedanceMode(x0=x.copy(), q0=q.copy(), **self._impedance_gains)

    # --- the 1 kHz update ------------------------------------------------------------------
    def update(
        self,
        t: float,
        q: np.ndarray,
        dq: np.ndarray,
        force: np.ndarray,
        magnitude: float | None = None,
        held: bool = False,
    ) -> ControlMode:
        """Advance the state machine; return the torque control mode to apply now.

        ``force`` is the interaction force vector (N, recorded with the samples); the triggers
        use ``magnitude`` if given (e.g. the sum over several contact points), else ‖force‖.
        ``held``: a person holds a handle (mouse button down), however small the force is —
        recording never starts while it is true.
        """
        self._t = t
        self._held = bool(held)
        f = float(np.linalg.norm(force)) if magnitude is None else float(magnitude)
        if self._needs_hold:  # hold wherever the arm is when holding starts
            self.control = Holding(q_cmd=q.copy())
            self._needs_hold = False
        if self.mode in (Mode.HOLDING, Mode.TRAINING, Mode.EXECUTING):
            pushed = self._above(f, self.th.force_on, "_held_since", self.th.time_on)
            if pushed or (self.th.hold_switches and self._held):
                why = (
                    f"force {f:.1f} N > {self.th.force_on:g} N for {self.th.time_on:g} s"
                    if pushed
                    else f"a person holds the arm (force {f:.1f} N)"
                )
                if self.mode is not Mode.EXECUTING:
                    self._switch(Mode.GRAVITY_COMPENSATION, why)
                else:
                    self.execution_control = None
                    self._switch(Mode.HOLDING, f"{why} during execution: stopped")
        elif self.mode is Mode.GRAVITY_COMPENSATION:
            speed = float(np.linalg.norm(dq))
            self._moving = speed >= self.th.still_speed
            quiet = not self._held and not self._moving and f < self.th.force_off
            if not quiet:
                self._still_since = None
            elif self._still_since is None:
                self._still_since = t
            elif t - self._still_since >= self.th.still_time:
                still = (
                    f"let go and still for {self.th.still_time:g} s "
                    f"(‖q̇‖ < {self.th.still_speed:g} rad/s, force < {self.th.force_off:g} N)"
                )
                blocked = self.recording_blocked_reason
                if blocked is not None:
                    # The arm stays where it was put and can be moved again; nothing records.
                    back = Mode.TRAINING if self._training_running else Mode.HOLDING
                    self._switch(back, f"{still}; not recording: {blocked}")
                else:
                    x = self.robot.fk_ee(q)
                    self._switch(Mode.IMPEDANCE, still, q, x)
                    if self.on_area_start is not None:
                        self.on_area_start(q.copy(), x, t)
        elif self.mode is Mode.IMPEDANCE:
            if self.on_sample is not None:
                self.on_sample(t, q, dq, np.asarray(force, float))
            if self._above(f, self.th.force_strong, "_strong_since", self.th.time_strong):
                self._end_area(
                    keep=True,
                    reason=f"strong push {f:.1f} N > {self.th.force_strong:g} N for {self.th.time_strong:g} s",
                )
                self._switch(Mode.GRAVITY_COMPENSATION, "strong push out of the area")
        if self.mode is Mode.EXECUTING and self.execution_control is not None:
            return self.execution_control
        return self.control

    def _above(self, f: float, threshold: float, attr: str, window: float) -> bool:
        """True once f has stayed above threshold for ``window`` seconds (resets otherwise)."""
        if f <= threshold:
            setattr(self, attr, None)
            return False
        since = getattr(self, attr)
        if since is None:
            setattr(self, attr, self._t)
            return window <= 0
        return self._t - since >= window

    def _end_area(self, keep: bool, reason: str) -> None:
        self._emit("area_finished" if keep else "area_discarded", None, reason)
        if self.on_area_end is not None:
            self.on_area_end(self._t, keep)

    # --- the recording gate --------------------------------------------------------------------
    def block_recording(self, key: str, reason: str) -> None:
        """Keep recording off (the arm stays movable) until :meth:`unblock_recording` ``(key)``.

        ``reason`` is shown to the user as it is (e.g. "another tab is moving the robot").
        An area being recorded is not affected: it ends by the usual commands."""
        self._blocks[str(key)] = str(reason)

    def unblock_recording(self, key: str) -> None:
        """Lift the block ``key`` (no-op if there is none)."""
        self._blocks.pop(str(key), None)

    @property
    def recording_blocked_reason(self) -> str | None:
        """Why a still arm would not start recording now (training or a block), or None."""
        if self._training_running:
            return "training is running — the arm moves, but nothing is recorded until it ends"
        if self._blocks:
            return next(iter(self._blocks.values()))
        return None

    @property
    def held(self) -> bool:
        """A person held a handle at the last update."""
        return self._held

    @property
    def not_recording_reason(self) -> str | None:
        """Why nothing is being recorded now, in the user's words; None while recording."""
        if self.mode is Mode.IMPEDANCE:
            return None
        if self.mode is Mode.EXECUTING:
            return "the robot is executing a trajectory"
        blocked = self.recording_blocked_reason
        if self.mode is Mode.GRAVITY_COMPENSATION and self._held:  # the first thing to do, whatever else
            if blocked is not None:  # letting go here would not record either: say why
                return f"you are holding the arm, and {blocked}"
            return "you are holding the arm — let go to start recording here"
        if blocked is not None:
            return blocked
        if self.mode is Mode.GRAVITY_COMPENSATION:
            if self._moving:
                return f"the arm is still moving — keep it still for {self.th.still_time:g} s to start recording"
            return f"keep the arm still for {self.th.still_time:g} s to start recording"
        return "move the arm into the posture to teach (drag the hand or the elbow), then let go"

    # --- explicit commands -------------------------------------------------------------------
    def refusal(self, what: str) -> str | None:
        """Why ``what`` ("executing", "training") cannot start in this mode, in the user's words; None if it can."""
        if what == "training" and self.mode is Mode.GRAVITY_COMPENSATION:
            return None
        if what == "training" and self.mode is Mode.TRAINING:
            return "training is running already"
        return _REFUSAL[self.mode].format(what=what) or None

    def finish_area(self) -> None:
        if self.mode is not Mode.IMPEDANCE:
            raise CommandRefused("no area is being recorded: there is nothing to finish")
        self._end_area(keep=True, reason="finish area")
        self._switch(Mode.HOLDING, "area finished")

    def discard_area(self) -> None:
        if self.mode is not Mode.IMPEDANCE:
            raise CommandRefused("no area is being recorded: there is nothing to discard")
        self._end_area(keep=False, reason="discard area")
        self._switch(Mode.HOLDING, "area discarded")

    def start_training(self) -> None:
        if self.mode not in (Mode.HOLDING, Mode.GRAVITY_COMPENSATION):
            raise CommandRefused(self.refusal("training") or "")
        self._training_running = True
        self._switch(Mode.TRAINING, "train")

    def training_done(self, reason: str = "training finished") -> None:
        """The background training ended; leave TRAINING if the robot is still in it."""
        self._training_running = False
        if self.mode is Mode.TRAINING:
            self._switch(Mode.HOLDING, reason)
        else:
            self._emit("training_finished", None, reason)

    def execute(self) -> None:
        if self.mode is not Mode.HOLDING:
            raise CommandRefused(self.refusal("executing") or "")
        self._switch(Mode.EXECUTING, "execute")

    def execution_done(self, reason: str = "trajectory finished") -> None:
        if self.mode is not Mode.EXECUTING:
            return  # already stopped (e.g. by a grab)
        self.execution_control = None
        self._switch(Mode.HOLDING, reason)

    def abort(self) -> None:
        if self.mode is Mode.IMPEDANCE:
            self._end_area(keep=False, reason="abort")
        self.execution_control = None
        if self.mode is not Mode.HOLDING:
            self._switch(Mode.HOLDING, "abort")
