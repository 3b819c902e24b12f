"""The physics plant: a torque-controlled arm stepping at 1 kHz, the simulated robot backend.

:class:`PybulletPlant` implements :class:`~flexirob_core.robot.backend.SimulatedBackend`: joint
state in, joint torque out, the measured external joint torque τ_ext, and — because it is a
simulation — external forces applied at link points. The plant knows no control law; see
:mod:`~flexirob_core.robot.control_modes`.

The pybullet plant runs in DIRECT mode (no window), with the URDF's own inertias, no implicit
joint damping (the control modes add their own), fixed base at the world origin. Obstacles are
not in the physics: as in the paper, the collision monitor counts contacts while the arm moves.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from flexirob_core.errors import BackendError
from flexirob_core.robot.backend import JointState, SimulatedBackend, check_start_time
from flexirob_core.robot.model import RobotSpec
from flexirob_core.robot.pacing import WallClockPacer


@contextlib.contextmanager
def _quiet_native_output() -> Iterator[None]:
    """Point file descriptors 1 and 2 at /dev/null for the duration.

    pybullet's C code prints "pybullet build time: …" (to stderr) on import and on connect, which
    would show in every CLI command's output. Python-level errors are still raised normally.
    """
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    try:
        with open(os.devnull, "w") as devnull:
            os.dup2(devnull.fileno(), 1)
            os.dup2(devnull.fileno(), 2)
            yield
            ctypes.CDLL(None).fflush(None)  # what C buffered goes to /dev/null too
    finally:
        for fd, copy in zip((1, 2), saved, strict=True):
            os.dup2(copy, fd)
            os.close(copy)


with _quiet_native_output():
    import pybullet as pb


@dataclass(frozen=True)
class _Contact:
    """One applied force F (N) at a world point (m) of link ``link``, with what pybullet's
    ``getLinkState`` said of the link then (its centre-of-mass pose in the world, the
    centre of mass in the link frame) and the joint posture q at that moment."""

    link: int
    point: np.ndarray
    force: np.ndarray
    link_state: tuple
    q: list[float]


def _rotation(quaternion: tuple[float, float, float, float]) -> np.ndarray:
    return np.array(pb.getMatrixFromQuaternion(quaternion)).reshape(3, 3)


class PybulletPlant(SimulatedBackend):
    """The simulated robot: pybullet DIRECT, joint torque control at ``dt`` (default 1 ms).

    ``realtime=True`` paces :meth:`step` to the wall clock with a
    :class:`~flexirob_core.robot.pacing.WallClockPacer` (for the browser); headless it runs as
    fast as it can.
    """

    def __init__(
        self,
        spec: RobotSpec,
        dt: float = 1e-3,
        realtime: bool = False,
        q0: np.ndarray | None = None,
        t0: float = 0.0,
    ) -> None:
        if not 0.0 < dt <= 0.1:
            raise BackendError(f"dt must be in (0, 0.1] s, got {dt}")
        t0 = check_start_time(t0)
        self.spec = spec
        self._dt = float(dt)
        self.realtime = realtime
        self._pacer = WallClockPacer()
        with _quiet_native_output():
            self._client = pb.connect(pb.DIRECT)
        pb.setGravity(0, 0, -9.81, physicsClientId=self._client)
        pb.setTimeStep(dt, physicsClientId=self._client)
        self.body = pb.loadURDF(
            str(spec.urdf),
            useFixedBase=True,
            flags=pb.URDF_USE_INERTIA_FROM_FILE,
            physicsClientId=self._client,
        )
        self.joint_indices: list[int] = []
        self.link_index: dict[str, int] = {}
        base_name = pb.getBodyInfo(self.body, physicsClientId=self._client)[0].decode()
        self.link_index[base_name] = -1
        for j in range(pb.getNumJoints(self.body, physicsClientId=self._client)):
            info = pb.getJointInfo(self.body, j, physicsClientId=self._client)
            self.link_index[info[12].decode()] = j
            if info[2] == pb.JOINT_REVOLUTE:
                self.joint_indices.append(j)
            pb.changeDynamics(
                self.body, j, linearDamping=0.0, angularDamping=0.0, jointDamping=0.0, physicsClientId=self._client
            )
        # Switch off the default velocity motors so that torque control is what moves the joints.
        pb.setJointMotorControlArray(
            self.body,
            self.joint_indices,
            pb.VELOCITY_CONTROL,
            forces=[0.0] * len(self.joint_indices),
            physicsClientId=self._client,
        )
        self._nq = len(self.joint_indices)
        self._t = t0  # a session's clock goes on across a reset of the robot (SPEC: one clock per session)
        self._pending: list[_Contact] = []  # applied since the last step
        self._acted: list[_Contact] = []  # acted during the last step: what τ_ext reports
        self._q_now: list[float] | None = None  # q as last read by state(), until the robot moves
        self.reset(np.zeros(self._nq) if q0 is None else q0)

    @property
    def dt(self) -> float:
        return self._dt

    @property
    def t(self) -> float:
        return self._t

    @property
    def nq(self) -> int:
        return self._nq

    def reset(self, q: np.ndarray) -> None:
        q = self._check_q(q)
        for j, qi in zip(self.joint_indices, q, strict=True):
            pb.resetJointState(self.body, j, float(qi), 0.0, physicsClientId=self._client)
        self._pending, self._acted = [], []
        self._q_now = None
        self._pacer.restart()

    def state(self) -> JointState:
        states = pb.getJointStates(self.body, self.joint_indices, physicsClientId=self._client)
        q = np.fromiter((s[0] for s in states), float, self.nq)
        dq = np.fromiter((s[1] for s in states), float, self.nq)
        self._q_now = [s[0] for s in states]
        return JointState(self._t, q, dq)

    def apply_external_force(self, link: str, point: np.ndarray, force: np.ndarray) -> None:
        try:
            idx = self.link_index[link]
        except KeyError:
            raise BackendError(f"unknown link {link!r}; links: {sorted(self.link_index)}") from None
        point = self._check_vec3("point", point)
        force = self._check_vec3("force", force)
        if idx >= 0:  # a force on the fixed base moves no joint: it adds nothing to τ_ext
            # Remember what τ_ext needs at this q; the Jacobian itself is only computed if asked.
            ls = pb.getLinkState(self.body, idx, computeForwardKinematics=True, physicsClientId=self._client)
            q = self._q_now if self._q_now is not None else list(map(float, self.state().q))
            self._pending.append(_Contact(idx, point.copy(), force.copy(), ls, q))
        pb.applyExternalForce(
            self.body,
            idx,
            [float(f) for f in force],
            [float(p) for p in point],
            pb.WORLD_FRAME,
            physicsClientId=self._client,
        )

    def external_torque(self) -> np.ndarray:
        """τ_ext = Σ J_cᵀ F_c over the forces that acted during the last step (N·m).

        J_c is pybullet's translational Jacobian of the contact point at the q the force was
        applied at (a computation independent of the controllers' pinocchio model). It is
        computed here, on demand, so that applying forces stays cheap in the 1 kHz loop.
        """
        tau = np.zeros(self._nq)
        zeros = [0.0] * self._nq
        for c in self._acted:
            # calculateJacobian wants the point in the URDF link frame. getLinkState gives that
            # frame's pose only in single precision, so go through the centre of mass (double):
            # R_link = R_com R_inᵀ and p_local = R_linkᵀ (p − p_com) + p_in, where (p_in, R_in)
            # is the centre-of-mass frame in the link frame.
            p_com, q_com, p_in, q_in = c.link_state[:4]
            R_link = _rotation(q_com) @ _rotation(q_in).T
            local = R_link.T @ (c.point - np.asarray(p_com)) + np.asarray(p_in)
            J_lin, _ = pb.calculateJacobian(
                self.body, c.link, [float(v) for v in local], c.q, zeros, zeros, physicsClientId=self._client
            )
            tau += np.asarray(J_lin).T @ c.force
        return tau

    def step(self, tau: np.ndarray) -> None:
        tau = self._check_tau(tau)
        pb.setJointMotorControlArray(
            self.body,
            self.joint_indices,
            pb.TORQUE_CONTROL,
            forces=[float(t) for t in tau],
            physicsClientId=self._client,
        )
        pb.stepSimulation(physicsClientId=self._client)
        self._acted, self._pending = self._pending, []
        self._q_now = None
        self._t += self._dt
        if self.realtime:
            self._pacer.wait(self._t)

    # --- ground truth for tests -------------------------------------------------------------
    def link_frame(self, link: str) -> tuple[np.ndarray, np.ndarray]:
        """pybullet's world pose (position, 3×3 rotation) of a URDF link frame."""
        idx = self.link_index[link]
        if idx == -1:
            # pybullet reports the base's inertial frame; step back to the URDF link frame.
            pos, orn = pb.getBasePositionAndOrientation(self.body, physicsClientId=self._client)
            local = pb.getDynamicsInfo(self.body, -1, physicsClientId=self._client)[3]
            R = np.array(pb.getMatrixFromQuaternion(orn)).reshape(3, 3)
            return np.array(pos) - R @ np.array(local), R
        else:
            ls = pb.getLinkState(self.body, idx, computeForwardKinematics=True, physicsClientId=self._client)
            pos, orn = ls[4], ls[5]
        R = np.array(pb.getMatrixFromQuaternion(orn)).reshape(3, 3)
        return np.array(pos), R

    def inverse_dynamics(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        return np.array(
            pb.calculateInverseDynamics(
                self.body,
                list(map(float, q)),
                list(map(float, dq)),
                list(map(float, ddq)),
                physicsClientId=self._client,
            )
        )

    def close(self) -> None:
        if self._client is not None and pb.isConnected(self._client):
            pb.disconnect(self._client)
        self._client = None

    def __del__(self) -> None:  # pybullet clients are process-global; free ours
        try:
            self.close()
        except Exception:
            pass
