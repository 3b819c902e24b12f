"""Deterministic synthetic teaching data: two helix explorations with two distinct elbow postures.

Stands in for a person's kinesthetic teaching (paper Sec. V-A: "each of the training areas is
explored in a 3D helix-like trajectory of 150 up to 300 points"). It uses pinocchio directly on
the LWR IV URDF so it does not depend on :mod:`flexirob_core.robot.model`.

For every helix point p_k the joint configuration is found by damped-least-squares IK started
from the previous solution, with a null-space pull toward a posture q_ref:

    dq = J^T (J J^T + λ² I)^-1 e  +  (I − J^+ J) · k_ns (q_ref − q),     e = p_k − fk(q)

so each area keeps "its" elbow configuration, as a tutor's taught constraint would. Everything
is deterministic (no randomness except an optional seeded jitter of the helix).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin

URDF = Path(__file__).resolve().parents[1] / "flexirob_core" / "robot" / "robots" / "kuka_lwr4.urdf"

#: Elbow-up posture for the left area (+y): the elbow above the shoulder–wrist line.
Q_REF_LEFT = np.array([0.54, -0.6, 0.0, 1.6, 0.0, 0.6, 0.0])
#: Elbow swung sideways ("elbow right") for the right area (−y): joint 3 rotated by ~1.2 rad.
Q_REF_RIGHT = np.array([-0.1, -0.6, -1.2, 1.5, 0.5, 0.6, 0.0])

CENTRE_LEFT = np.array([0.5, 0.3, 0.35])
CENTRE_RIGHT = np.array([0.5, -0.3, 0.35])


class _Kinematics:
    """Minimal pinocchio wrapper: flange position and its positional Jacobian (world frame)."""

    def __init__(self, urdf: Path = URDF) -> None:
        self.model = pin.buildModelFromUrdf(str(urdf))
        self.data = self.model.createData()
        self.ee = self.model.getFrameId("lwr_flange")
        self.elbow = self.model.getFrameId("lwr_link_4")
        self.lower = self.model.lowerPositionLimit.copy()
        self.upper = self.model.upperPositionLimit.copy()

    def fk(self, q: np.ndarray, frame: int | None = None) -> np.ndarray:
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[self.ee if frame is None else frame].translation.copy()

    def jac(self, q: np.ndarray) -> np.ndarray:
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        J = pin.getFrameJacobian(self.model, self.data, self.ee, pin.LOCAL_WORLD_ALIGNED)
        return J[:3].copy()


def helix(centre: np.ndarray, n: int, radius: float = 0.06, turns: float = 3.0, height: float = 0.15) -> np.ndarray:
    """n points (m) on a vertical helix around ``centre``: radius, turns, total height."""
    t = np.linspace(0.0, 1.0, n)
    th = 2.0 * np.pi * turns * t
    return np.column_stack(
        [
            centre[0] + radius * np.cos(th),
            centre[1] + radius * np.sin(th),
            centre[2] - height / 2.0 + height * t,
        ]
    )


def ik_follow(
    kin: _Kinematics,
    targets: np.ndarray,
    q_ref: np.ndarray,
    iters: int = 60,
    damping: float = 0.02,
    k_ns: float = 0.2,
    tol: float = 1e-5,
) -> np.ndarray:
    """Joint solutions (n×7, rad) tracking ``targets`` (n×3, m) with a null-space pull to q_ref."""
    q = q_ref.copy()
    out = np.empty((len(targets), 7))
    for k, p in enumerate(targets):
        n_it = iters * 5 if k == 0 else iters  # the first point starts from q_ref, farther away
        for _ in range(n_it):
            e = p - kin.fk(q)
            J = kin.jac(q)
            JJt = J @ J.T + damping**2 * np.eye(3)
            J_pinv = J.T @ np.linalg.inv(J @ J.T + 1e-9 * np.eye(3))
            dq = J.T @ np.linalg.solve(JJt, e) + (np.eye(7) - J_pinv @ J) @ (k_ns * (q_ref - q))
            step = np.linalg.norm(dq)
            if step > 0.1:  # keep the linearisation valid far from the target
                dq *= 0.1 / step
            q = np.clip(q + dq, kin.lower, kin.upper)
            if np.linalg.norm(e) < tol and np.linalg.norm(dq) < tol:
                break
        out[k] = q
    return out


def two_area_dataset(n_per_area: int = 180, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Two helix explorations: x (2n×3, m), q (2n×7, rad), area (2n,) int in {0 (left), 1 (right)}.

    The x of each sample is the forward kinematics of its q (exact, not the IK target). ``seed``
    adds a deterministic ±2 mm jitter to the helix targets (seed 0: none).
    """
    kin = _Kinematics()
    rng = np.random.default_rng(seed)
    xs, qs, areas = [], [], []
    for area, (centre, q_ref) in enumerate(((CENTRE_LEFT, Q_REF_LEFT), (CENTRE_RIGHT, Q_REF_RIGHT))):
        targets = helix(centre, n_per_area)
        if seed:
            targets = targets + rng.uniform(-0.002, 0.002, targets.shape)
        q = ik_follow(kin, targets, q_ref)
        xs.append(np.array([kin.fk(qi) for qi in q]))
        qs.append(q)
        areas.append(np.full(n_per_area, area, dtype=np.int64))
    return np.vstack(xs), np.vstack(qs), np.concatenate(areas)


def elbow_positions(q: np.ndarray) -> np.ndarray:
    """Elbow (lwr_link_4 origin) positions (n×3, m) for joint configurations q (n×7)."""
    kin = _Kinematics()
    return np.array([kin.fk(qi, kin.elbow) for qi in q])


def two_posture_wiggles(
    n_per_posture: int = 160, amplitude: float = 0.18, turns: float = 3.0, seed: int = 0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Two postures with helix-like joint wiggles: x (2n×3, m), q (2n×7, rad), area (2n,).

    Around each posture q_ref (:data:`Q_REF_LEFT`, :data:`Q_REF_RIGHT`) joints 1–6 move as
    q_j(t) = q_ref,j + A sin(m_j θ(t) + φ_j), θ = 2π · turns · t, t ∈ [0, 1], with amplitude
    A = ``amplitude`` rad, harmonics m = (1, 1, 2, 2, 3, 3) in sine/cosine pairs (φ_j of a pair a
    quarter turn apart, hence helix-like) and a seeded random phase per posture; joint 7 (the
    flange roll) stays put. x is the flange position by forward kinematics. Much harder for a
    weakly non-linear learner than :func:`two_area_dataset`: q is far from affine in x.
    """
    kin = _Kinematics()
    rng = np.random.default_rng(seed)
    harmonics = np.array([1.0, 1.0, 2.0, 2.0, 3.0, 3.0])
    quarter = np.array([0.0, 0.5, 0.0, 0.5, 0.0, 0.5]) * np.pi
    th = 2.0 * np.pi * turns * np.linspace(0.0, 1.0, n_per_posture)
    xs, qs, areas = [], [], []
    for area, q_ref in enumerate((Q_REF_LEFT, Q_REF_RIGHT)):
        phase = rng.uniform(0.0, 2.0 * np.pi)
        q = np.tile(q_ref, (n_per_posture, 1))
        q[:, :6] += amplitude * np.sin(np.outer(th, harmonics) + quarter + phase)
        q = np.clip(q, kin.lower, kin.upper)
        xs.append(np.array([kin.fk(qi) for qi in q]))
        qs.append(q)
        areas.append(np.full(n_per_posture, area, dtype=np.int64))
    return np.vstack(xs), np.vstack(qs), np.concatenate(areas)


def off_helix_points(n_per_area: int = 60, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Held-out points *off* the training helices of :func:`two_area_dataset`: x, q, area.

    Uniform in each helix's cylinder (radius ≤ 5 cm inside the 6 cm helix, the helix's 15 cm
    height less 1 cm at each end), so they lie between the turns and inside the helix, where no
    training sample is. Each q is the IK solution reached from the area's q_ref with the same
    null-space pull as the training data (one point at a time, not path-followed).
    """
    kin = _Kinematics()
    rng = np.random.default_rng([seed, 7])
    xs, qs, areas = [], [], []
    for area, (centre, q_ref) in enumerate(((CENTRE_LEFT, Q_REF_LEFT), (CENTRE_RIGHT, Q_REF_RIGHT))):
        r = 0.05 * np.sqrt(rng.uniform(0.0, 1.0, n_per_area))
        th = rng.uniform(0.0, 2.0 * np.pi, n_per_area)
        z = rng.uniform(-0.065, 0.065, n_per_area)
        targets = centre + np.column_stack([r * np.cos(th), r * np.sin(th), z])
        q = np.array([ik_follow(kin, p[None, :], q_ref)[0] for p in targets])
        xs.append(np.array([kin.fk(qi) for qi in q]))
        qs.append(q)
        areas.append(np.full(n_per_area, area, dtype=np.int64))
    return np.vstack(xs), np.vstack(qs), np.concatenate(areas)


def free_joints_dataset(
    n_total: int = 300, joints: tuple[int, ...] = (0, 1, 3), spread: float = 0.8, seed: int = 0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Issue 27's hard map: x = FK(q) with three joints varying freely, two areas: x, q, area.

    Around each posture q_ref (:data:`Q_REF_LEFT`, :data:`Q_REF_RIGHT`; ``n_total // 2``
    samples each) the ``joints`` (0-based: A1, A2, A4 by default, the arm's positioning joints) are drawn independently and
    uniformly in q_ref ± ``spread`` rad, in random order; the other joints stay at q_ref. q is
    then a function of x within an area (three free joints, three coordinates), but a strongly
    non-linear one over a wide volume, with no smooth path through the samples — far harder for
    a weakly non-linear learner than a taught session (the fast-start reservoir is at MSE 0.27
    after 118 epochs on 300 samples; esn-ridge fits it in one pass).
    """
    kin = _Kinematics()
    rng = np.random.default_rng([seed, 27])
    xs, qs, areas = [], [], []
    for area, q_ref in enumerate((Q_REF_LEFT, Q_REF_RIGHT)):
        n = n_total // 2 + (n_total % 2 if area == 1 else 0)
        q = np.tile(q_ref, (n, 1))
        for j in joints:
            q[:, j] += rng.uniform(-spread, spread, n)
        q = np.clip(q, kin.lower, kin.upper)
        xs.append(np.array([kin.fk(qi) for qi in q]))
        qs.append(q)
        areas.append(np.full(n, area, dtype=np.int64))
    return np.vstack(xs), np.vstack(qs), np.concatenate(areas)


def wobbly_wiggles(
    n_per_posture: int = 160, wobble: float = 0.05, seed: int = 1
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`two_posture_wiggles` taught by a tutor whose arm wobbles: x, q, area.

    Every joint but the flange roll gets independent Gaussian noise of σ = ``wobble`` rad and x
    is recomputed by forward kinematics, so each sample is exact but neighbouring samples
    disagree about the posture (the elbow swivels back and forth): a map with an irreducible
    error, the "cleaner samples" case of a fit that cannot meet its criterion.
    """
    kin = _Kinematics()
    _, q, area = two_posture_wiggles(n_per_posture, seed=seed)
    rng = np.random.default_rng([seed, 28])
    q = q.copy()
    q[:, :6] += rng.normal(0.0, wobble, (len(q), 6))
    q = np.clip(q, kin.lower, kin.upper)
    return np.array([kin.fk(qi) for qi in q]), q, area
