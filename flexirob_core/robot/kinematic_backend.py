"""A pybullet-free simulated backend: the controllers' own rigid-body model, integrated.

:class:`KinematicBackend` proves the backend seam (the work cell runs on it without pybullet)
and is cheap enough for faster-than-real-time previews. Each step integrates the forward
dynamics of the controllers' pinocchio model (:class:`~flexirob_core.robot.model.RobotModel`)::

    q̈ = M(q)⁻¹ (τ + τ_ext − h(q, q̇) − d q̇),    h = C(q, q̇) q̇ + g(q) = rnea(q, q̇, 0)
    q̇ ← q̇ + dt q̈,    q ← clip(q + dt q̇, q_min, q_max)      (semi-implicit Euler)

with τ_ext = Σ_c J_c(q)ᵀ F_c over the forces applied since the last step, d ≥ 0 an optional
viscous joint damping (N·m·s/rad; default 0, like the pybullet plant) and a joint that reaches
a limit stopped there (q̇_i = 0). The gravity torque the control modes command, g(q), cancels
the model's exactly — unlike a real robot or pybullet, the model has no error, no friction
and no contact with obstacles: it is a preview, not a second opinion on the physics.
"""

from __future__ import annotations

import numpy as np

from flexirob_core.errors import BackendError
from flexirob_core.robot.backend import JointState, SimulatedBackend, check_start_time
from flexirob_core.robot.model import RobotModel
from flexirob_core.robot.pacing import WallClockPacer


class KinematicBackend(SimulatedBackend):
    """Forward dynamics of ``robot``'s model at ``dt`` (s), see the module docstring.

    ``robot`` is copied (the backend keeps its own pinocchio scratch data); ``realtime=True``
    paces :meth:`step` to the wall clock as :class:`PybulletPlant` does.
    """

    def __init__(
        self,
        robot: RobotModel,
        dt: float = 1e-3,
        q0: np.ndarray | None = None,
        damping: float = 0.0,
        realtime: bool = False,
        t0: float = 0.0,
    ) -> None:
        if not 0.0 < dt <= 0.1:
            raise BackendError(f"dt must be in (0, 0.1] s, got {dt}")
        t0 = check_start_time(t0)
        if not damping >= 0.0:
            raise BackendError(f"damping must be >= 0 N·m·s/rad, got {damping}")
        self.robot = robot.copy()
        self._dt = float(dt)
        self._nq = self.robot.nq
        self.damping = float(damping)
        self.realtime = realtime
        self._pacer = WallClockPacer()
        self._t = t0
        self._links = set(self.robot.link_names)
        self._tau_pending = np.zeros(self._nq)  # Σ Jᵀ F applied since the last step
        self._tau_ext = np.zeros(self._nq)  # what acted during the last step
        self._q = np.zeros(self._nq)
        self._dq = np.zeros(self._nq)
        self.reset(self.robot.home if q0 is None else q0)

    @property
    def dt(self) -> float:
        return self._dt

    @property
    def t(self) -> float:
        return self._t

    @property
    def nq(self) -> int:
        return self._nq

    def state(self) -> JointState:
        return JointState(self._t, self._q.copy(), self._dq.copy())

    def reset(self, q: np.ndarray) -> None:
        self._q = self._check_q(q).copy()
        self._dq = np.zeros(self._nq)
        self._tau_pending = np.zeros(self._nq)
        self._tau_ext = np.zeros(self._nq)
        self._pacer.restart()

    def apply_external_force(self, link: str, point: np.ndarray, force: np.ndarray) -> None:
        if link not in self._links:
            raise BackendError(f"unknown link {link!r}; links: {sorted(self._links)}")
        point = self._check_vec3("point", point)
        force = self._check_vec3("force", force)
        # The point as an offset in the link frame, r = Rᵀ (p − o), then its Jacobian at q.
        self.robot.forward(self._q)
        frame = self.robot.data.oMf[self.robot.model.getFrameId(link)]
        J = self.robot.point_jacobian(self._q, link, frame.rotation.T @ (point - frame.translation))
        self._tau_pending += J.T @ force

    def external_torque(self) -> np.ndarray:
        return self._tau_ext.copy()

    def step(self, tau: np.ndarray) -> None:
        tau = self._check_tau(tau)
        q, dq = self._q, self._dq
        h = self.robot.rnea(q, dq, np.zeros(self._nq))  # C(q, q̇) q̇ + g(q)
        ddq = np.linalg.solve(self.robot.mass_matrix(q), tau + self._tau_pending - h - self.damping * dq)
        dq = dq + self._dt * ddq
        q_next = q + self._dt * dq
        at_limit = (q_next < self.robot.q_min) | (q_next > self.robot.q_max)
        self._q = np.clip(q_next, self.robot.q_min, self.robot.q_max)
        self._dq = np.where(at_limit, 0.0, dq)
        self._tau_ext, self._tau_pending = self._tau_pending, np.zeros(self._nq)
        self._t += self._dt
        if self.realtime:
            self._pacer.wait(self._t)

    def close(self) -> None:
        """Nothing to release (no simulator process or connection)."""
