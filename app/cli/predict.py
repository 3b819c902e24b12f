"""``flexirob predict MODEL INPUT.npz --out OUT.npz``: run a trained model over a sequence x → q."""

from __future__ import annotations

import argparse
import zipfile
from pathlib import Path

import numpy as np

from flexirob_core import limits
from flexirob_core.errors import DatasetError
from flexirob_core.learning.model_file import load_model
from flexirob_core.persistence.atomic_file import atomic_write
from flexirob_core.persistence.safe_zip import NpyHeader, read_npz
from flexirob_core.robot.joint_convention import JOINT_CONVENTION

from ._common import ArgumentValueError


def load_inputs(path: Path) -> np.ndarray:
    """Array ``x`` (n×3, m, finite, n >= 1) from an .npz; :class:`DatasetError` otherwise.

    The .npy headers are checked (shape, dtype, rows within ``limits.DATASET_MAX_ROWS``) before
    any data is read.
    """
    try:
        if not path.is_file():
            raise DatasetError(f"{path}: no such file")
        f = open(path, "rb")  # closed by the with below
    except (OSError, ValueError) as exc:
        raise DatasetError(f"{path}: cannot read the file ({exc})") from None

    def header_check(key: str, h: NpyHeader) -> None:
        if key == "x" and h.dtype.kind not in limits.NPY_NUMERIC_KINDS:
            raise DatasetError(f"{path}: x must be finite numbers, got dtype {h.dtype}")
        if key == "x" and (len(h.shape) != 2 or h.shape[1] != 3 or not 1 <= h.shape[0] <= limits.DATASET_MAX_ROWS):
            raise DatasetError(
                f"{path}: x must have shape (n, 3) with 1 <= n <= {limits.DATASET_MAX_ROWS}, got {h.shape}"
            )

    with f:
        if not zipfile.is_zipfile(f):
            raise DatasetError(f"{path}: not a readable .npz file (not a zip archive of arrays)")
        arrays = read_npz(
            f,
            str(path),
            DatasetError,
            max_members=limits.DATASET_MAX_MEMBERS,
            budget=limits.FILE_MAX_BYTES,
            header_check=header_check,
            kinds=limits.NPY_NUMERIC_KINDS + "U",  # other arrays (e.g. a model's metadata) are ignored
            what="the input",
        )
    if "x" not in arrays:
        raise DatasetError(f"{path}: no array 'x' (expected an .npz with x of shape n×3)")
    x = arrays["x"]
    if not np.all(np.isfinite(x)):
        raise DatasetError(f"{path}: x must be finite numbers")
    return x.astype(np.float64)


def run(args: argparse.Namespace) -> int:
    if not args.out:
        raise ArgumentValueError("--out OUT.npz is required")
    learner = load_model(args.model)
    x = load_inputs(Path(args.input))
    q = learner.predict(x)
    out = Path(args.out)
    with atomic_write(out, "wb", ArgumentValueError) as f:
        np.savez(f, q=q, x=x, joint_convention=np.array(JOINT_CONVENTION))
    print(f"predicted {len(q)} joint configurations with {learner.name} → {out}")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("predict", help="predict joint angles q for end-effector positions x")
    p.add_argument("model", help="MODEL file written by `flexirob train`")
    p.add_argument("input", help="INPUT.npz with x (n×3, m), run as one sequence")
    p.add_argument("--out", default=None, help="OUT.npz to write (q: n×7 rad, and x)")
    p.set_defaults(func=run)
