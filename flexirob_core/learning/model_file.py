"""MODEL files: a trained learner as one ``.npz`` (no pickle), written atomically.

Layout of the archive (``np.load(path, allow_pickle=False)`` reads it):

* ``__model__`` — a 0-d unicode array holding JSON
  ``{"format": "flexirob-model", "version": 1, "learner": <name>, "params": <export_params config>,
  "joint_convention": "lwr4-public"}``. Without ``joint_convention`` the model predicts joint
  angles of the legacy LWR convention (written before it changed): :func:`model_from_arrays`
  converts it exactly where the learner allows, else refuses it as to be retrained
  (:mod:`flexirob_core.learning.convention_migration`).
* ``arr.<name>`` — every array of :meth:`Learner.export_params`, float64.

:func:`model_to_arrays` / :func:`model_from_arrays` give the same mapping in memory, so a
session file can embed a model without a temporary file.
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np

from flexirob_core import limits
from flexirob_core.errors import FlexirobError, JointConventionError, LearnerError
from flexirob_core.learning.base import Learner, learner_class
from flexirob_core.learning.convention_migration import legacy_model_to_public
from flexirob_core.persistence.atomic_file import atomic_write
from flexirob_core.persistence.safe_zip import NpyHeader, read_npz
from flexirob_core.robot.joint_convention import JOINT_CONVENTION, LEGACY_CONVENTION, check_convention

FORMAT = "flexirob-model"
VERSION = 1
META_KEY = "__model__"
ARRAY_PREFIX = "arr."
MAX_FILE_BYTES = limits.FILE_MAX_BYTES  # refuse absurd files before reading them


def model_to_arrays(learner: Learner) -> dict[str, np.ndarray]:
    """The learner's parameters as named arrays (the JSON metadata included as a string array)."""
    config, arrays = learner.export_params()
    meta = {
        "format": FORMAT,
        "version": VERSION,
        "learner": learner.name,
        "params": config,
        "joint_convention": JOINT_CONVENTION,
    }
    out = {META_KEY: np.array(json.dumps(meta, allow_nan=False))}
    for k, v in arrays.items():
        out[ARRAY_PREFIX + k] = np.asarray(v, dtype=np.float64)
    return out


def model_from_arrays(arrays: dict[str, np.ndarray], source: str = "model") -> Learner:
    """Rebuild a learner from :func:`model_to_arrays` output; raise :class:`LearnerError` if invalid.

    The learner's declared sizes (its config and the arrays' shapes) are checked against
    ``flexirob_core.limits`` (:meth:`Learner.check_params_bounds`) before it is constructed.
    """
    if META_KEY not in arrays:
        raise LearnerError(f"{source}: not a flexirob model (no {META_KEY} entry)")
    meta_arr = np.asarray(arrays[META_KEY])
    if meta_arr.dtype.kind != "U" or meta_arr.shape != ():
        raise LearnerError(f"{source}: not a flexirob model (bad {META_KEY} entry)")
    if meta_arr.dtype.itemsize // 4 > limits.MODEL_MAX_META_CHARS:
        raise LearnerError(f"{source}: model metadata longer than {limits.MODEL_MAX_META_CHARS} characters")
    try:
        meta = json.loads(str(meta_arr))
    except json.JSONDecodeError as exc:
        raise LearnerError(f"{source}: corrupt model metadata ({exc})") from None
    except RecursionError:
        raise LearnerError(f"{source}: corrupt model metadata (nested too deeply)") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise LearnerError(f"{source}: not a flexirob model")
    if meta.get("version") != VERSION:
        raise LearnerError(f"{source}: model version {meta.get('version')!r} is not supported (expected {VERSION})")
    if not isinstance(meta.get("params"), dict) or not isinstance(meta.get("learner"), str):
        raise LearnerError(f"{source}: corrupt model metadata (learner/params)")
    try:
        cls = learner_class(meta["learner"])
    except LearnerError as exc:
        raise LearnerError(f"{source}: {exc}") from None
    params = {k[len(ARRAY_PREFIX) :]: np.asarray(v) for k, v in arrays.items() if k.startswith(ARRAY_PREFIX)}
    try:
        cls.check_params_bounds(meta["params"], {k: (v.shape, v.dtype) for k, v in params.items()})
        if check_convention(meta.get("joint_convention"), source) == LEGACY_CONVENTION:
            _, params = legacy_model_to_public(meta["learner"], meta["params"], params)
        return cls.import_params(meta["params"], params)
    except JointConventionError as exc:
        raise LearnerError(f"{source}: {exc}") from None
    except LearnerError as exc:
        raise LearnerError(f"{source}: {exc}") from None
    except (TypeError, ValueError, KeyError, AttributeError, OverflowError, MemoryError, RecursionError) as exc:
        # malformed config values reaching a learner's constructor
        raise LearnerError(f"{source}: invalid model parameters ({type(exc).__name__}: {exc})") from None


def save_model(path: str | Path, learner: Learner) -> Path:
    """Write ``learner`` to ``path`` atomically (temp file in the same folder, then os.replace)."""
    p = Path(path)
    if not learner.is_fitted:
        raise LearnerError("refusing to save an untrained learner")
    arrays = model_to_arrays(learner)
    with atomic_write(p, "wb", FlexirobError) as f:
        np.savez(f, **arrays)  # type: ignore[arg-type]  # numpy stubs type **kwds as allow_pickle
    return p


def load_model(path: str | Path) -> Learner:
    """Read a MODEL file; raise :class:`LearnerError` with one clear line if it is not one.

    Every array's .npy header (dtype, shape, bytes) is checked before its data is read, and the
    declared sizes go through :meth:`Learner.check_params_bounds` before the learner is built.
    """
    p = Path(path)
    try:
        if not p.is_file():
            raise LearnerError(f"{p}: no such model file")
        size = p.stat().st_size
        f = open(p, "rb")  # closed by the with below
    except (OSError, ValueError) as exc:
        raise LearnerError(f"{p}: cannot read the model file ({exc})") from None
    with f:
        if size > MAX_FILE_BYTES:
            raise LearnerError(f"{p}: file of {size} bytes is too large for a model (limit {MAX_FILE_BYTES})")
        if not zipfile.is_zipfile(f):
            raise LearnerError(f"{p}: not a readable model file (not an .npz archive)")

        def header_check(key: str, h: NpyHeader) -> None:
            if key == META_KEY:
                if h.dtype.kind != "U" or h.shape != () or h.dtype.itemsize // 4 > limits.MODEL_MAX_META_CHARS:
                    raise LearnerError(f"{p}: not a flexirob model (bad {META_KEY} entry)")
            elif h.dtype.kind not in limits.NPY_NUMERIC_KINDS:
                raise LearnerError(f"{p}: not a flexirob model (array {key!r} has non-numeric dtype {h.dtype})")

        arrays = read_npz(
            f,
            str(p),
            LearnerError,
            max_members=limits.MODEL_MAX_ARRAYS + 1,
            budget=limits.MODEL_MAX_BYTES + limits.MODEL_MAX_META_CHARS * 4,
            header_check=header_check,
            kinds=limits.NPY_NUMERIC_KINDS + "U",
            what="the model file",
        )
    return model_from_arrays(arrays, str(p))
