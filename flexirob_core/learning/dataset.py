"""Loading a training DATASET: x (n×3, m) → q (n×7, rad), optionally the area index of each sample.

Formats:

* ``.npz`` (read with ``allow_pickle=False``): arrays ``x`` (n×3), ``q`` (n×7) and optionally an
  integer ``area`` (n,) and a 0-d string ``joint_convention`` (≤ 32 characters): ``"lwr4-public"``
  (the LWR IV's signs today — the URDF that ships, other LWR tooling,
  :mod:`flexirob_core.robot.joint_convention`) or ``"legacy"`` (A2, A6 about +y, files written
  by flexirob before 0.3.0: q converted on load, A2 and A6 negated). A file *without* it is read
  in today's convention, as written from the shipped URDF (since 0.3.0; it was read as legacy
  before), and :attr:`Dataset.notes` says how to mark an old file ``joint_convention = "legacy"``.
  Sessions are another matter: they migrate by their own manifest (persistence/session.py).
* anything else is handed to ``flexirob_core.persistence.session.load_training_data(path)`` if that function
  exists (session files), which must return ``(x, q, area_or_None)``; otherwise it is rejected.

Every problem becomes a :class:`~flexirob_core.errors.DatasetError` naming the file.
"""

from __future__ import annotations

import importlib
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from flexirob_core import limits
from flexirob_core.errors import DatasetError, JointConventionError
from flexirob_core.learning.base import validate_dataset
from flexirob_core.persistence.safe_zip import NpyHeader, read_npz
from flexirob_core.robot.joint_convention import (
    JOINT_CONVENTION,
    LEGACY_CONVENTION,
    check_convention,
    legacy_to_public,
)

#: The optional name of the joint-convention entry of a dataset .npz, and its longest value.
CONVENTION_KEY = "joint_convention"
CONVENTION_MAX_CHARS = 32


@dataclass(frozen=True)
class Dataset:
    """Validated training data."""

    x: np.ndarray  # (n, 3) end-effector positions, m
    q: np.ndarray  # (n, 7) joint angles, rad
    area: np.ndarray | None  # (n,) int area index, or None
    notes: tuple[str, ...] = ()  # what loading converted (a legacy joint convention)

    @property
    def n(self) -> int:
        return len(self.x)


def make_dataset(x: np.ndarray, q: np.ndarray, area: np.ndarray | None = None, source: str = "dataset") -> Dataset:
    """Validate arrays into a :class:`Dataset`; errors name ``source``."""
    try:
        x, q = validate_dataset(x, q)
    except DatasetError as exc:
        raise DatasetError(f"{source}: {exc}") from None
    if area is not None:
        area = np.asarray(area)
        if area.shape != (len(x),) or not np.issubdtype(area.dtype, np.integer):
            raise DatasetError(f"{source}: 'area' must be {len(x)} integers, got shape {area.shape} dtype {area.dtype}")
        area = area.astype(np.int64)
    return Dataset(x, q, area)


def load_dataset(path: str | Path) -> Dataset:
    """Load and validate a dataset file (see the module docstring)."""
    p = Path(path)
    try:
        if not p.is_file():
            raise DatasetError(f"{p}: no such file")
        size = p.stat().st_size
    except (OSError, ValueError) as exc:  # ValueError: a NUL in the name
        raise DatasetError(f"{p}: cannot read the file ({exc})") from None
    if size > limits.FILE_MAX_BYTES:
        raise DatasetError(f"{p}: file of {size} bytes is larger than the {limits.FILE_MAX_BYTES} byte limit")
    if p.suffix.lower() == ".npz":
        x, q, area, convention = _read_npz_dataset(p)
        data = make_dataset(x, q, area, str(p))
        if convention is None:
            return Dataset(data.x, data.q, data.area, (unmarked_note(p),))
        if convention != LEGACY_CONVENTION:
            return data
        note = f"{p}: joint_convention = {LEGACY_CONVENTION!r}: q converted to today's LWR convention (A2, A6 negated)"
        return Dataset(data.x, legacy_to_public(data.q), data.area, (note,))
    loader = _session_loader()
    if loader is None:
        raise DatasetError(f"{p}: not a dataset (expected an .npz with arrays x and q)")
    x, q, area = loader(p)
    return make_dataset(x, q, area, str(p))


def unmarked_note(p: Path | str) -> str:
    """The note of a dataset without ``joint_convention``: how it was read, how to mark an old file."""
    return (
        f"{p}: no joint_convention: q read in today's LWR convention ({JOINT_CONVENTION!r}, the URDF that ships). "
        f"A file written by flexirob before 0.3.0 is in the old one: mark it with "
        f"joint_convention = {LEGACY_CONVENTION!r} (np.savez(..., joint_convention=np.array({LEGACY_CONVENTION!r}))) "
        f"and its A2, A6 are converted on load"
    )


#: Row width of each dataset array (None: a vector (n,)).
_COLUMNS = {"x": 3, "q": 7, "area": None}


def _read_npz_dataset(p: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, str | None]:
    """x, q, the optional area and the joint convention (None: not given) of a dataset .npz;
    shapes checked on the .npy headers first."""
    try:
        f = open(p, "rb")  # closed by the with below
    except OSError as exc:
        raise DatasetError(f"{p}: cannot read the file ({exc})") from None
    with f:
        if not zipfile.is_zipfile(f):  # numpy would call any other file "pickled data"
            raise DatasetError(f"{p}: not an .npz file (not a zip archive of arrays)")
        rows: dict[str, int] = {}

        def header_check(key: str, h: NpyHeader) -> None:
            if key == CONVENTION_KEY:
                if h.dtype.kind != "U" or h.shape != () or h.dtype.itemsize // 4 > CONVENTION_MAX_CHARS:
                    raise DatasetError(
                        f"{p}: {CONVENTION_KEY} must be one string of ≤ {CONVENTION_MAX_CHARS} characters"
                    )
                return
            if h.dtype.kind == "U":
                raise DatasetError(f"{p}: array {key!r} holds strings; only {CONVENTION_KEY} may")
            if key not in _COLUMNS:
                return  # other arrays are ignored (but read: their size is bounded too)
            cols = _COLUMNS[key]
            if h.shape[:1] and h.shape[0] > limits.DATASET_MAX_ROWS:
                raise DatasetError(
                    f"{p}: array {key!r} declares {h.shape[0]} rows, more than the limit of {limits.DATASET_MAX_ROWS}"
                )
            if cols is not None and (len(h.shape) != 2 or h.shape[1] != cols):
                raise DatasetError(f"{p}: {key} must have shape (n, {cols}), got {h.shape}")
            if cols is None and len(h.shape) != 1:
                raise DatasetError(f"{p}: 'area' must be a vector of integers, got shape {h.shape}")
            rows[key] = h.shape[0]
            if len(set(rows.values())) > 1:
                raise DatasetError(f"{p}: arrays differ in length ({', '.join(f'{k} {n}' for k, n in rows.items())})")

        arrays = read_npz(
            f,
            str(p),
            DatasetError,
            max_members=limits.DATASET_MAX_MEMBERS,
            budget=limits.FILE_MAX_BYTES,
            header_check=header_check,
            kinds=limits.NPY_NUMERIC_KINDS + "U",
            what="the dataset",
        )
    missing = [k for k in ("x", "q") if k not in arrays]
    if missing:
        names = sorted(arrays)[:8]
        raise DatasetError(f"{p}: not a dataset (missing array {', '.join(missing)}; has {names})")
    try:
        tag = arrays.get(CONVENTION_KEY)
        convention = None if tag is None else check_convention(str(tag), str(p))
    except JointConventionError as exc:
        raise DatasetError(str(exc)) from None
    return arrays["x"], arrays["q"], arrays.get("area"), convention


def _session_loader():
    """``flexirob_core.persistence.session.load_training_data`` if the session module provides it."""
    try:
        module = importlib.import_module("flexirob_core.persistence.session")
    except ModuleNotFoundError as exc:
        if exc.name != "flexirob_core.persistence.session":
            raise
        return None
    return getattr(module, "load_training_data", None)
