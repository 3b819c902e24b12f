"""The arm as the kinematic loop sees it: joint-velocity commands in, joint angles out.

:class:`PhysicsArm` (the default) runs a robot backend — by default the pybullet plant — at
1 kHz under the joint-impedance velocity controller: over one control period T (10 ms) the desired posture advances
q*(t + k dt) = q*(t) + k dt q̇* and the plant's measured q lags behind it as a compliant
arm does. :class:`KinematicArm` integrates the command exactly, q ← q + T q̇* (no dynamics,
no lag): it is ~10× faster and is offered for long experiments (``--mode kinematic``).
Both clip the desired posture to the joint limits minus a margin.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from flexirob_core.errors import BackendError
from flexirob_core.robot.backend import RobotBackend
from flexirob_core.robot.model import RobotModel

from .joint_impedance import JointImpedanceVelocityController

LIMIT_MARGIN_RAD = 0.05


def joint_box(robot: RobotModel) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) rad: the box both arms clip the desired posture to (limits minus the margin)."""
    return robot.q_min + LIMIT_MARGIN_RAD, robot.q_max - LIMIT_MARGIN_RAD


class Arm(ABC):
    """A joint-velocity-commanded arm stepping at the control period ``period_s``."""

    period_s: float
    t: float

    @abstractmethod
    def q(self) -> np.ndarray:
        """Measured joint angles (rad)."""

    @abstractmethod
    def command(self, dq_des: np.ndarray) -> None:
        """Apply the desired joint velocity q̇* (rad/s) for one control period and advance."""

    @abstractmethod
    def reset(self, q: np.ndarray) -> None:
        """Place the arm at rest at q."""

    def close(self) -> None:
        pass


class KinematicArm(Arm):
    """q ← clip(q + T q̇*) (module docstring)."""

    def __init__(self, robot: RobotModel, q0: np.ndarray, period_s: float = 0.01) -> None:
        self.robot = robot
        self.period_s = period_s
        self.t = 0.0
        self._lo, self._hi = joint_box(robot)
        self._q: np.ndarray = np.asarray(q0, float).copy()

    def q(self) -> np.ndarray:
        return self._q.copy()

    def command(self, dq_des: np.ndarray) -> None:
        self._q = np.clip(self._q + self.period_s * np.asarray(dq_des, float), self._lo, self._hi)
        self.t += self.period_s

    def reset(self, q: np.ndarray) -> None:
        self._q = np.asarray(q, float).copy()


class PhysicsArm(Arm):
    """A robot backend under the joint-impedance velocity controller (module docstring).

    ``backend`` None builds a :class:`~flexirob_core.robot.pybullet_plant.PybulletPlant` at
    ``dt`` (s); a given backend brings its own ``dt`` (then ``dt`` must be left at its
    default). The arm is reset to ``q0`` either way and closes the backend in :meth:`close`.
    """

    def __init__(
        self,
        robot: RobotModel,
        q0: np.ndarray,
        period_s: float = 0.01,
        dt: float = 1e-3,
        *,
        backend: RobotBackend | None = None,
    ) -> None:
        self.robot = robot
        if backend is None:
            from flexirob_core.robot.pybullet_plant import PybulletPlant  # only this path needs pybullet

            backend = PybulletPlant(robot.spec, dt=dt, q0=q0)
        elif dt != 1e-3 and dt != backend.dt:
            raise BackendError(f"dt {dt} s differs from the backend's {backend.dt} s: set it on the backend")
        elif backend.nq != robot.nq:
            raise BackendError(f"backend has {backend.nq} joints, the robot model {robot.nq}")
        dt = backend.dt
        self.backend: RobotBackend = backend
        self.controller = JointImpedanceVelocityController(robot)
        self.steps = max(1, int(round(period_s / dt)))
        self.period_s = self.steps * dt
        self.dt = dt
        self.t = 0.0
        self._lo, self._hi = joint_box(robot)
        self._q_des: np.ndarray = np.asarray(q0, float).copy()
        self.reset(q0)

    @property
    def plant(self) -> RobotBackend:
        """The backend under its old name."""
        return self.backend

    def q(self) -> np.ndarray:
        return self.backend.state().q

    def command(self, dq_des: np.ndarray) -> None:
        dq_des = np.asarray(dq_des, float)
        for _ in range(self.steps):
            nxt = self._q_des + self.dt * dq_des
            # At a limit the desired posture stops, and so does its velocity (no wind-up).
            clipped = np.clip(nxt, self._lo, self._hi)
            v = np.where(clipped == nxt, dq_des, 0.0)
            self._q_des = clipped
            s = self.backend.state()
            self.backend.step(self.controller.torque(s.q, s.dq, self._q_des, v))
        self.t += self.period_s

    def reset(self, q: np.ndarray) -> None:
        q = np.asarray(q, float)
        self.backend.reset(q)
        self._q_des = q.copy()

    def close(self) -> None:
        self.backend.close()


def make_arm(
    mode: str, robot: RobotModel, q0: np.ndarray, period_s: float = 0.01, backend: RobotBackend | None = None
) -> Arm:
    """``mode`` = "physics" (default of the CLI) or "kinematic"; ``backend`` for "physics"
    (None = the pybullet plant)."""
    if backend is not None and mode != "physics":
        raise ValueError(f"a backend drives only the physics arm, not {mode!r}")
    if mode == "physics":
        return PhysicsArm(robot, q0, period_s, backend=backend)
    if mode == "kinematic":
        return KinematicArm(robot, q0, period_s)
    raise ValueError(f"unknown arm mode {mode!r} (physics, kinematic)")
