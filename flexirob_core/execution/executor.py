"""Execution of task-space paths on the work cell: the network decides the posture, the
hierarchical controller tracks the path (SPEC §6, the paper's Fig. 4).

Every outer cycle (12 ms) the :class:`Executor` takes x_des and ẋ_des from the path, asks the
posture source (the trained network, or the untaught home posture) for q_des, and integrates
the hierarchical control law from the previous command — the paper's outer loop is open loop
on the commanded joint state. Inside the cycle the plant's joint position mode tracks the
command linearly interpolated at 1 kHz, with the commanded velocity as feedforward.

Measured each cycle: the task error ‖x_des(t) − x(t)‖ of the simulated robot (m) and the
collision monitor's report. A path whose points the arm cannot reach is refused before it
starts (:class:`UnreachableTarget`); a run whose error grows beyond ``abort_error`` stops in
place, and so does one where a person grabs the arm.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from flexirob_core.errors import ExecutionRefused
from flexirob_core.execution.hierarchical_controller import HierarchicalController
from flexirob_core.execution.trajectory import Path, check_reachable
from flexirob_core.robot.backend import JointState
from flexirob_core.robot.control_modes import JointPositionMode
from flexirob_core.teaching.interaction_controller import Mode

PostureSource = Callable[[np.ndarray], np.ndarray]
"""x_des (3,) → q_des (7,): the learner's ``predict_one``, or a constant home posture."""


@dataclass
class ExecutionResult:
    """What one executed path did. Errors in m; ``collision_pairs`` = (link, obstacle) seen.

    ``errors``, ``x_actual``, ``x_target`` and ``cycle_colliding`` have one entry per outer
    cycle of ``cycle_s`` s (12 ms; ``cycle_colliding[k]``: the arm was in contact at cycle k, the
    path's time k · ``cycle_s``)."""

    errors: list[float] = field(default_factory=list)
    collided: bool = False
    collision_pairs: set[tuple[str, str]] = field(default_factory=set)
    collision_cycles: int = 0
    cycles: int = 0
    completed: bool = False
    stop_reason: str = ""
    x_actual: list[np.ndarray] = field(default_factory=list)
    x_target: list[np.ndarray] = field(default_factory=list)
    cycle_colliding: list[bool] = field(default_factory=list)
    cycle_s: float = 0.012

    @property
    def error_mean_mm(self) -> float:
        return 1000.0 * float(np.mean(self.errors)) if self.errors else float("nan")

    @property
    def error_max_mm(self) -> float:
        return 1000.0 * float(np.max(self.errors)) if self.errors else float("nan")


class Executor:
    """Runs one path at a time on a :class:`~flexirob_core.cell.workcell.WorkCell` (module docstring)."""

    def __init__(
        self,
        cell,
        posture: PostureSource,
        controller: HierarchicalController | None = None,
        reset_posture: Callable[[], None] | None = None,
        abort_error: float = 0.05,
        settle_s: float = 0.1,
    ) -> None:
        self.cell = cell
        self.posture = posture
        self.reset_posture = reset_posture
        self.controller = controller or HierarchicalController(cell.robot)
        self.abort_error = abort_error
        self.settle_s = settle_s
        self.path: Path | None = None
        self.result: ExecutionResult | None = None
        self._mode: JointPositionMode | None = None
        self._t0 = 0.0
        self._tc = 0.0
        self._q_cmd = np.zeros(cell.robot.nq)
        self._dq_cmd = np.zeros(cell.robot.nq)
        self._cycle = cell.CYCLE_STEPS * cell.backend.dt
        self._k = 0

    @property
    def active(self) -> bool:
        return self.path is not None

    def start(self, path: Path) -> None:
        """Check the path and begin executing it (the work cell's steps then advance it)."""
        robot = self.cell.robot
        check_reachable(path.points, robot.shoulder_position(self.cell.state.q), robot.reach)
        if self.cell.mode is not Mode.HOLDING:
            raise ExecutionRefused(f"cannot execute while {self.cell.mode.value}")
        self.cell.interaction.execute()
        s = self.cell.backend.state()
        self.path = path
        self.result = ExecutionResult(cycle_s=self._cycle)
        self._q_cmd, self._dq_cmd = s.q.copy(), np.zeros(robot.nq)
        self._mode = JointPositionMode(q_cmd=s.q.copy(), dq_cmd=np.zeros(robot.nq))
        self.cell.interaction.execution_control = self._mode
        self._t0 = self._tc = s.t
        self._k = 0
        if self.reset_posture is not None:
            self.reset_posture()
        self.cell.executor = self

    def tick(self, s: JointState) -> None:
        """Called by the work cell every millisecond while a path runs."""
        assert self.path is not None and self.result is not None and self._mode is not None
        if self.cell.mode is not Mode.EXECUTING:  # a person grabbed the arm
            self._finish(False, "stopped: the robot was grabbed")
            return
        if self._k % self.cell.CYCLE_STEPS == 0:
            self._outer_cycle(s)
        self._k += 1
        dt = s.t - self._tc
        self._mode.q_cmd = self._q_cmd + self._dq_cmd * dt
        self._mode.dq_cmd = self._dq_cmd

    def _outer_cycle(self, s: JointState) -> None:
        result, robot, path = self.result, self.cell.robot, self.path
        assert result is not None and path is not None  # set by start() before the first tick
        t = s.t - self._t0
        # Measure first: the task error and collisions of the robot as it is now.
        x_now_des, _ = path.sample(t)
        x_meas = robot.fk_ee(s.q)
        err = float(np.linalg.norm(x_now_des - x_meas))
        result.errors.append(err)
        result.x_actual.append(x_meas)
        result.x_target.append(x_now_des)
        result.cycles += 1
        report = self.cell.collision
        result.cycle_colliding.append(bool(report.in_collision))
        if report.in_collision:
            result.collided = True
            result.collision_cycles += 1
            result.collision_pairs.update(report.pairs)
        if err > self.abort_error:
            self._finish(False, f"stopped: task error {err * 1000:.0f} mm exceeds {self.abort_error * 1000:.0f} mm")
            return
        if t >= path.duration + self.settle_s:
            self._finish(True, "trajectory finished")
            return
        # Then command the next cycle. The feedback compares the command with the target at
        # the same instant (now); the feedforward is the path's mean velocity over the cycle
        # (midpoint rule), so the command lands on x_des(t + cycle) without a one-cycle lead.
        self._q_cmd = self._q_cmd + self._dq_cmd * (s.t - self._tc)
        _, dx_mid = path.sample(t + 0.5 * self._cycle)
        x_next, _ = path.sample(t + self._cycle)
        q_des = np.asarray(self.posture(x_next), float)
        dq = self.controller.velocity(self._q_cmd, x_now_des, dx_mid, q_des)
        q_next = robot.clip_to_limits(self._q_cmd + dq * self._cycle, self.controller.gains.limit_margin)
        self._dq_cmd = (q_next - self._q_cmd) / self._cycle
        self._tc = s.t

    def _finish(self, completed: bool, reason: str) -> None:
        assert self.result is not None
        self.result.completed = completed
        self.result.stop_reason = reason
        self.path = None
        self.cell.executor = None
        self.cell.interaction.execution_done(reason)

    def stop(self, reason: str = "stopped by the user") -> None:
        if self.active:
            self._finish(False, reason)

    def run(self, path: Path, timeout_s: float | None = None) -> ExecutionResult:
        """Execute ``path`` headless to the end and return the result."""
        self.start(path)
        limit = timeout_s if timeout_s is not None else path.duration + 5.0
        steps = int(limit / self.cell.backend.dt)
        for _ in range(steps):
            if not self.active:
                break
            self.cell.step()
        if self.active:
            self._finish(False, f"stopped: not finished after {limit:.1f} s")
        assert self.result is not None
        return self.result
