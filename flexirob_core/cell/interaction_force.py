"""The interaction force: a capped virtual spring-damper between a handle and a point of a link.

A person dragging a handle in the browser, or the virtual tutor's hand, pulls the robot's
elbow or end-effector through this spring (SPEC §4)::

    f = clip_‖·‖≤f_max ( k (p_handle − p) − d ṗ )

with p the attached point of the link (m, world) and ṗ its velocity (m/s). k in N/m, d in
N·s/m, f_max in N. The cap keeps a wild mouse from flinging the arm.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from flexirob_core.robot.model import RobotModel


@dataclass(frozen=True)
class SpringHandleGains:
    stiffness: float = 300.0  # N/m
    damping: float = 20.0  # N·s/m
    max_force: float = 60.0  # N


@dataclass(frozen=True)
class HandlePoint:
    """Where a handle attaches: a robot frame and an offset in that frame (m)."""

    frame: str
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @classmethod
    def at(cls, frame: str, offset: np.ndarray | Sequence[float]) -> HandlePoint:
        """A handle at ``offset`` (any 3-vector, m) in ``frame``, stored as three plain floats."""
        o = np.asarray(offset, float).reshape(3)
        return cls(frame, (float(o[0]), float(o[1]), float(o[2])))

    def position(self, robot: RobotModel, q: np.ndarray) -> np.ndarray:
        robot.forward(q)
        m = robot.data.oMf[robot.model.getFrameId(self.frame)]
        return m.act(np.asarray(self.offset, float)).copy()

    def velocity(self, robot: RobotModel, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        return robot.point_jacobian(q, self.frame, np.asarray(self.offset, float)) @ dq


def spring_force(
    handle: np.ndarray, point: np.ndarray, point_velocity: np.ndarray, gains: SpringHandleGains = SpringHandleGains()
) -> np.ndarray:
    """The capped spring-damper force (N) on the point (module docstring)."""
    f = gains.stiffness * (np.asarray(handle, float) - point) - gains.damping * point_velocity
    norm = float(np.linalg.norm(f))
    if norm > gains.max_force:
        f *= gains.max_force / norm
    return f
