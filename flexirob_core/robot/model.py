"""The robot model: kinematics, Jacobians and gravity of a serial arm from its URDF, on pinocchio.

This is the controllers' model of the robot (the plant is a separate simulation). Data is kept
apart from the model, as in pinocchio: one :class:`RobotModel` holds the kinematic tree and
one ``pinocchio.Data`` scratch buffer; it is not thread-safe, so give each thread its own
model (:meth:`RobotModel.copy`).

Conventions: world frame = robot base frame, z up; positions in metres, angles in radians,
torques in N·m. Jacobians are the translational part in the world-aligned frame at the
point: ``ẋ = J(q) q̇`` with J of shape (3, nq).

Terms of the paper: *end-effector* = the flange point plus an optional tool offset in the
flange frame; *elbow* = the centre of joint A4.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from flexirob_core.errors import RobotModelError

ROBOTS_DIR = Path(__file__).resolve().parent / "robots"
LWR_URDF = ROBOTS_DIR / "kuka_lwr4.urdf"

#: The untaught posture (rad): hand forward at about (0.57, 0, 0.5) m pointing down, elbow up
#: in the base x–z plane. The baseline of the evaluation pulls the null space toward it.
#: Joint signs of the public LWR IV descriptions (A2 and A6 turn about −y: leaning the upper arm
#: forward is q2 < 0; docs/robot.md "Joint conventions").
LWR_HOME = np.array([0.0, -0.5, 0.0, 1.3, 0.0, -1.2, 0.0])

#: The iiwa's home: the same numbers as the LWR's before its joint convention changed (the
#: iiwa's URDF has its own axes; its behaviour is unchanged).
IIWA_HOME = (0.0, 0.5, 0.0, 1.3, 0.0, 1.2, 0.0)


@dataclass(frozen=True)
class RobotSpec:
    """Which URDF and which of its frames play the paper's roles."""

    urdf: Path
    ee_frame: str
    elbow_frame: str
    shoulder_frame: str
    wrist_frame: str
    home: tuple[float, ...]
    name: str = "robot"


LWR_SPEC = RobotSpec(
    urdf=LWR_URDF,
    ee_frame="lwr_flange",
    elbow_frame="lwr_link_4",
    shoulder_frame="lwr_link_2",
    wrist_frame="lwr_link_6",
    home=tuple(LWR_HOME),
    name="kuka_lwr4",
)


def iiwa_spec() -> RobotSpec:
    """pybullet's bundled KUKA LBR iiwa — a second 7-DOF arm, to show nothing is LWR-specific."""
    import pybullet_data

    return RobotSpec(
        urdf=Path(pybullet_data.getDataPath()) / "kuka_iiwa" / "model.urdf",
        ee_frame="lbr_iiwa_link_7",
        elbow_frame="lbr_iiwa_link_4",
        shoulder_frame="lbr_iiwa_link_2",
        wrist_frame="lbr_iiwa_link_6",
        home=IIWA_HOME,
        name="kuka_iiwa",
    )


class RobotModel:
    """Kinematics and gravity of a fixed-base serial arm (see the module docstring)."""

    def __init__(self, spec: RobotSpec, tool_offset: np.ndarray | None = None) -> None:
        if not Path(spec.urdf).is_file():
            raise RobotModelError(f"{spec.urdf}: URDF file not found")
        try:
            self.model: pin.Model = pin.buildModelFromUrdf(str(spec.urdf))
        except Exception as exc:  # pinocchio raises plain RuntimeError/ValueError
            raise RobotModelError(f"{spec.urdf}: cannot be loaded: {exc}") from None
        self.spec = spec
        self.data: pin.Data = self.model.createData()
        self.nq: int = self.model.nq
        for role in ("ee_frame", "elbow_frame", "shoulder_frame", "wrist_frame"):
            frame = getattr(spec, role)
            if not self.model.existFrame(frame):
                raise RobotModelError(f"{spec.urdf}: has no frame {frame!r} (needed as {role})")
        self._ee = self.model.getFrameId(spec.ee_frame)
        self._elbow = self.model.getFrameId(spec.elbow_frame)
        self._shoulder = self.model.getFrameId(spec.shoulder_frame)
        self._wrist = self.model.getFrameId(spec.wrist_frame)
        self.tool_offset = np.zeros(3) if tool_offset is None else np.asarray(tool_offset, float).reshape(3)
        self.q_min = self.model.lowerPositionLimit.copy()
        self.q_max = self.model.upperPositionLimit.copy()
        self.home = np.asarray(spec.home, dtype=float)
        if self.home.shape != (self.nq,):
            raise RobotModelError(f"home posture has {self.home.size} values, the robot has {self.nq} joints")
        #: Names of the links (bodies) in kinematic order, excluding the universe.
        self.link_names: list[str] = [f.name for f in self.model.frames if f.type == pin.FrameType.BODY]
        # The 1 kHz loop asks for positions and Jacobians of several points at the same q;
        # remember the q that ``data`` holds so each is computed once per step.
        self._kin_q: np.ndarray | None = None
        self._jac_ready = False
        self._lower = np.tril_indices(self.nq, -1)

    @classmethod
    def lwr(cls, tool_offset: np.ndarray | None = None) -> RobotModel:
        """The project's KUKA LWR IV."""
        return cls(LWR_SPEC, tool_offset)

    def copy(self) -> RobotModel:
        """An independent model (own scratch data) for use in another thread or process."""
        return RobotModel(self.spec, self.tool_offset)

    # --- kinematics -------------------------------------------------------------------------
    def _check_q(self, q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        if q.shape != (self.nq,):
            raise ValueError(f"q must have shape ({self.nq},), got {q.shape}")
        return q

    def forward(self, q: np.ndarray) -> None:
        """Update all frame placements for q (called by the accessors below; cached per q)."""
        q = self._check_q(q)
        if self._kin_q is not None and np.array_equal(q, self._kin_q):
            return
        pin.framesForwardKinematics(self.model, self.data, q)
        self._kin_q = q.copy()
        self._jac_ready = False

    def _other_q(self, q: np.ndarray) -> np.ndarray:
        """For algorithms that recompute placements in ``data``: drop the cache if q differs."""
        q = self._check_q(q)
        if self._kin_q is not None and not np.array_equal(q, self._kin_q):
            self._kin_q = None
            self._jac_ready = False
        return q

    def link_poses(self, q: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """World pose (position (3,), rotation (3,3)) of every link frame."""
        self.forward(q)
        out = {}
        for name in self.link_names:
            m = self.data.oMf[self.model.getFrameId(name)]
            out[name] = (m.translation.copy(), m.rotation.copy())
        return out

    def frame_position(self, q: np.ndarray, frame: str) -> np.ndarray:
        self.forward(q)
        return self.data.oMf[self.model.getFrameId(frame)].translation.copy()

    def fk_ee(self, q: np.ndarray) -> np.ndarray:
        """End-effector position x (3,), m: flange point plus the tool offset."""
        self.forward(q)
        return self.data.oMf[self._ee].act(self.tool_offset).copy()

    def ee_rotation(self, q: np.ndarray) -> np.ndarray:
        self.forward(q)
        return self.data.oMf[self._ee].rotation.copy()

    def elbow_position(self, q: np.ndarray) -> np.ndarray:
        """Elbow (A4 centre) position (3,), m."""
        self.forward(q)
        return self.data.oMf[self._elbow].translation.copy()

    def shoulder_position(self, q: np.ndarray) -> np.ndarray:
        self.forward(q)
        return self.data.oMf[self._shoulder].translation.copy()

    def wrist_position(self, q: np.ndarray) -> np.ndarray:
        self.forward(q)
        return self.data.oMf[self._wrist].translation.copy()

    def point_jacobian(self, q: np.ndarray, frame: str, offset: np.ndarray | None = None) -> np.ndarray:
        """Translational Jacobian (3, nq) of a point fixed in ``frame`` (offset in that frame)."""
        fid = self.model.getFrameId(frame)
        self.forward(q)
        if not self._jac_ready:
            pin.computeJointJacobians(self.model, self.data, self._kin_q)
            pin.updateFramePlacements(self.model, self.data)
            self._jac_ready = True
        J6 = pin.getFrameJacobian(self.model, self.data, fid, pin.LOCAL_WORLD_ALIGNED)
        J = J6[:3].copy()
        if offset is not None and np.any(offset):
            # v_p = v_o + ω × (R p): the offset's lever arm in world coordinates.
            r = self.data.oMf[fid].rotation @ np.asarray(offset, float)
            J -= _skew(r) @ J6[3:]
        return J

    def jacobian_ee(self, q: np.ndarray) -> np.ndarray:
        """End-effector translational Jacobian (3, nq)."""
        return self.point_jacobian(q, self.spec.ee_frame, self.tool_offset)

    def jacobian_elbow(self, q: np.ndarray) -> np.ndarray:
        return self.point_jacobian(q, self.spec.elbow_frame)

    # --- dynamics ---------------------------------------------------------------------------
    def gravity(self, q: np.ndarray) -> np.ndarray:
        """Gravity torque g(q) (nq,), N·m: the torque that holds the arm still."""
        return pin.computeGeneralizedGravity(self.model, self.data, self._other_q(q)).copy()

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        M = pin.crba(self.model, self.data, self._other_q(q)).copy()
        M[self._lower] = M.T[self._lower]  # crba fills the upper triangle
        return M

    def rnea(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """Inverse dynamics τ = M(q) q̈ + C(q, q̇) q̇ + g(q)."""
        return pin.rnea(self.model, self.data, self._other_q(q), np.asarray(dq, float), np.asarray(ddq, float)).copy()

    # --- limits -----------------------------------------------------------------------------
    def within_limits(self, q: np.ndarray, margin: float = 0.0) -> bool:
        q = self._check_q(q)
        return bool(np.all(q >= self.q_min + margin) and np.all(q <= self.q_max - margin))

    def clip_to_limits(self, q: np.ndarray, margin: float = 0.0) -> np.ndarray:
        return np.clip(self._check_q(q), self.q_min + margin, self.q_max - margin)

    @property
    def reach(self) -> float:
        """Upper bound of the distance from shoulder to end-effector (m), from the zero posture."""
        q0 = np.zeros(self.nq)
        return float(np.linalg.norm(self.fk_ee(q0) - self.shoulder_position(q0)))


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
