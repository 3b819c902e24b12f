"""The robot backend: what the controllers need from a robot, simulated or real.

A backend gives the measured joint state, takes a joint torque command for one period ``dt``
and advances; it also reports the measured external joint torque τ_ext. Two kinds exist:

- :class:`RobotBackend` — what every robot offers, and all that
  :class:`~flexirob_core.cell.workcell.WorkCell` and the study's arm may use: ``dt``, ``t``,
  :meth:`~RobotBackend.state`, :meth:`~RobotBackend.step`, :meth:`~RobotBackend.reset`,
  :meth:`~RobotBackend.external_torque`, :meth:`~RobotBackend.close`. A real LWR over FRI
  implements exactly this (``docs/extending.md``).
- :class:`SimulatedBackend` — a simulation additionally lets the program *apply* an external
  force at a link point (the browser's drag handles, the virtual tutor). On a real robot that
  force is a person's hand and only its effect, τ_ext, is measured.

Wall-clock pacing of a simulation is not part of either interface: it is an option of the
simulated backends (:class:`~flexirob_core.robot.pacing.WallClockPacer`); a real robot is paced
by its own 1 kHz clock.

Units: q in rad, q̇ in rad/s, τ in N·m (per joint), forces in N (world frame), points in m
(world frame), time in s.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from flexirob_core import limits
from flexirob_core.errors import BackendError


def check_start_time(t0: float) -> float:
    """The simulated time (s) a backend's clock starts at: finite, 0 ≤ t0 ≤ limits.SIM_MAX_START_S.

    A session's clock goes on across a reset of the robot, so a new backend may start late."""
    t0 = float(t0)
    if not (math.isfinite(t0) and 0.0 <= t0 <= limits.SIM_MAX_START_S):
        raise BackendError(f"t0 must be a time in [0, {limits.SIM_MAX_START_S:g}] s, got {t0}")
    return t0


@dataclass(frozen=True)
class JointState:
    """Measured joint positions q (rad) and velocities dq (rad/s) at simulated time t (s)."""

    t: float
    q: np.ndarray
    dq: np.ndarray


class RobotBackend(ABC):
    """What a robot offers the controllers: state, torque command, τ_ext, stepping at ``dt``.

    The contract of one control period: read :meth:`state` (and :meth:`external_torque`),
    compute τ, call :meth:`step` (τ) — the robot applies τ for ``dt`` seconds and ``t`` grows
    by ``dt``.
    """

    @property
    @abstractmethod
    def dt(self) -> float:
        """The control period (s): how long one :meth:`step` lasts (1e-3 for the LWR's 1 kHz)."""

    @property
    @abstractmethod
    def t(self) -> float:
        """The robot's clock (s): ``dt`` times the number of steps since the backend was made.

        Simulated seconds for a simulation (not wall time); :meth:`reset` does not rewind it.
        """

    @property
    @abstractmethod
    def nq(self) -> int:
        """Number of joints (7 for the LWR)."""

    @abstractmethod
    def state(self) -> JointState:
        """The current measured joint state (q, q̇ at ``t``)."""

    @abstractmethod
    def step(self, tau: np.ndarray) -> None:
        """Apply joint torques tau (N·m, shape (nq,)) for one period ``dt`` and advance.

        Raises :class:`~flexirob_core.errors.BackendError` if tau has the wrong shape.
        """

    @abstractmethod
    def reset(self, q: np.ndarray) -> None:
        """Place the robot at rest (q̇ = 0) at q (rad, shape (nq,))."""

    @abstractmethod
    def external_torque(self) -> np.ndarray:
        """Measured external joint torque τ_ext (N·m, shape (nq,)) of the last step.

        τ_ext = Σ_c J_c(q)ᵀ F_c over the external forces F_c (N) acting at points p_c of the
        links, J_c the translational Jacobian (3, nq) of p_c. A real LWR estimates it from its
        joint torque sensors (FRI's ``estExtJntTrq``); a simulation computes it from the
        forces it applied during the last :meth:`step`. Zero before the first step.
        """

    @abstractmethod
    def close(self) -> None:
        """Release the robot (disconnect, free the simulation). Calling it twice is harmless."""

    def _check_tau(self, tau: np.ndarray) -> np.ndarray:
        """tau as a float array of shape (nq,), or a BackendError naming the shape."""
        tau = np.asarray(tau, dtype=float)
        if tau.shape != (self.nq,):
            raise BackendError(f"torque command must have shape ({self.nq},), got {tau.shape}")
        return tau

    def _check_q(self, q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        if q.shape != (self.nq,):
            raise BackendError(f"joint posture must have shape ({self.nq},), got {q.shape}")
        return q


class SimulatedBackend(RobotBackend):
    """A simulated robot: it also takes external forces the program applies (module docstring)."""

    @abstractmethod
    def apply_external_force(self, link: str, point: np.ndarray, force: np.ndarray) -> None:
        """Apply ``force`` (N, world frame) at ``point`` (m, world) of ``link`` during the next step.

        Forces add up until the next :meth:`step`, which consumes them; their joint torques
        Jᵀ F (at the q of this call) are what :meth:`external_torque` then reports. Raises
        :class:`~flexirob_core.errors.BackendError` for an unknown link or a wrong shape.
        """

    @staticmethod
    def _check_vec3(name: str, v: np.ndarray) -> np.ndarray:
        v = np.asarray(v, dtype=float)
        if v.shape != (3,):
            raise BackendError(f"{name} must have shape (3,), got {v.shape}")
        return v
