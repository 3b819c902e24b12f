"""Joint conventions of the LWR IV: which way each joint angle turns, and converting old arrays.

Our URDF follows the public LWR IV descriptions (CentroEPiaggio/kuka-lwr, kuka-isir/rtt_lwr;
SPEC §3): in the zero pose (arm pointing up) the axes are A1 +z, A2 −y, A3 +z, A4 +y, A5 +z,
A6 −y, A7 +z. That convention is called :data:`JOINT_CONVENTION` (``"lwr4-public"``) in files.

Before it, the project's URDF turned A2 and A6 about +y (:data:`LEGACY_CONVENTION`). A rotation
by q about −y equals a rotation by −q about +y, so the same physical posture is

    q_public = S q_legacy,    S = diag(1, −1, 1, 1, 1, −1, 1)

and the same for joint velocities (q̇) and anything else per joint that turns with the angle.
S is its own inverse. Link frames, hand and elbow positions and orientations are unchanged
(the base → A2 offset also moved from 0.31 to 0.3105 m, which no joint array records).
docs/robot.md, "Joint conventions", says what is migrated where.
"""

from __future__ import annotations

import numpy as np

from flexirob_core.errors import JointConventionError

#: The convention of the project's URDF and of every file it writes.
JOINT_CONVENTION = "lwr4-public"
#: Sessions and model files without a ``joint_convention`` field were written in this one (a
#: dataset .npz without it is read in :data:`JOINT_CONVENTION`; ``"legacy"`` marks an old one).
LEGACY_CONVENTION = "legacy"
KNOWN_CONVENTIONS = (JOINT_CONVENTION, LEGACY_CONVENTION)
#: 0-based indices of the joints whose sign differs between the two (A2, A6).
LEGACY_FLIPPED_JOINTS = (1, 5)
N_JOINTS = 7
#: S of the module docstring.
LEGACY_SIGNS = np.array([1.0, -1.0, 1.0, 1.0, 1.0, -1.0, 1.0])


def check_convention(value: object, where: str) -> str:
    """The convention named by a session's or model file's field (None: the legacy one); else
    JointConventionError. (A dataset without the field is read in today's: learning/dataset.py.)"""
    if value is None:
        return LEGACY_CONVENTION
    if not isinstance(value, str) or value not in KNOWN_CONVENTIONS:
        shown = repr(value)[:40]
        raise JointConventionError(
            f"{where}: joint_convention {shown} is unknown (this flexirob reads {', '.join(map(repr, KNOWN_CONVENTIONS))})"
        )
    return value


def legacy_to_public(q: np.ndarray) -> np.ndarray:
    """Joint arrays (..., 7) of the legacy convention in the public one (a new array, same dtype).

    Works for angles (rad), velocities (rad/s) and any per-joint quantity that turns with the
    angle. Negation is exact in floating point, so converting twice gives the input back."""
    a = np.asarray(q)
    if a.ndim == 0 or a.shape[-1] != N_JOINTS:
        raise JointConventionError(f"joint array of shape {a.shape} has no last axis of {N_JOINTS} joints")
    out = a.copy()
    out[..., list(LEGACY_FLIPPED_JOINTS)] *= -1
    return out
