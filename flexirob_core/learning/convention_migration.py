"""Trained models of the legacy LWR joint convention, converted exactly or refused (docs/robot.md).

A Table II model maps the hand position x (m) to joint angles q (rad). A model trained on
legacy-convention data (A2, A6 about +y, :mod:`flexirob_core.robot.joint_convention`) predicts
q_legacy; the same physical posture in today's convention is S q_legacy with
S = diag(1, −1, 1, 1, 1, −1, 1). Where the learner's output passes through an affine map we
can negate, the conversion is exact (bit for bit) and the network itself is left untouched:

* ``reservoir``, ``esn-ridge``: the output normaliser q = z·h + c (z the network's normalised
  output). Negating c_j and h_j for A2 and A6 gives q_j' = z·(−h_j) + (−c_j) = −q_j, with every
  neuron, weight and normalised training target unchanged (so further training from the
  converted model behaves exactly as before, mirrored). Such a model has h_j < 0 there.
* ``issgpr``: q = φ(x)ᵀ W is linear in the weight columns; the sufficient statistics are
  R (features only, unchanged) and C = Φᵀ Y (negated with Y), as are the samples kept for the
  length-scale fit (their marginal likelihood is even in Y, so the fit is unchanged).

``lwpr`` and ``xcsf`` keep y inside receptive fields / classifiers whose statistics we do not
convert; their models are refused with a message saying they must be retrained (the samples
they were trained on are converted and kept). Inputs are hand positions, which no convention
changes.
"""

from __future__ import annotations

import numpy as np

from flexirob_core.errors import JointConventionError
from flexirob_core.robot.joint_convention import LEGACY_FLIPPED_JOINTS, N_JOINTS

#: Learners whose legacy models are converted exactly, and the output arrays negated per joint:
#: array name → axis along which the joints lie.
EXACT: dict[str, dict[str, int]] = {
    "reservoir": {"q_centre": 0, "q_half_range": 0},
    "esn-ridge": {"q_centre": 0, "q_half_range": 0},
    "issgpr": {"c": 1, "w": 1, "fit_y": 1},
}


def legacy_model_to_public(
    learner_name: str, config: dict, arrays: dict[str, np.ndarray]
) -> tuple[dict, dict[str, np.ndarray]]:
    """(config, arrays) of a legacy-convention x → q model, converted to the public convention.

    Raises :class:`JointConventionError` with the reason if the learner's model is not converted
    (module docstring). Returns new arrays; the input is not modified."""
    plan = EXACT.get(learner_name)
    if plan is None:
        raise JointConventionError(
            f"a {learner_name!r} model trained in the legacy joint convention cannot be converted exactly; "
            "retrain it on the (converted) samples"
        )
    out = {k: np.array(v, copy=True) for k, v in arrays.items()}
    for name, axis in plan.items():
        a = out.get(name)
        if a is None:
            continue  # e.g. issgpr's fit_y exists only while it still collects for the fit
        if a.ndim <= axis or a.shape[axis] != N_JOINTS or a.dtype.kind != "f":
            raise JointConventionError(
                f"{learner_name} model array {name!r} of shape {a.shape} has no axis of {N_JOINTS} joints"
            )
        index: list[slice | list[int]] = [slice(None)] * a.ndim
        index[axis] = list(LEGACY_FLIPPED_JOINTS)
        a[tuple(index)] *= -1
    return config, out
