"""Reference forward kinematics of the KUKA LWR IV from two public descriptions (no pinocchio).

Writes ``tests/data/lwr_public_fk.json``: joint vectors q (rad) → the A4 centre (our "elbow")
and the flange point (m) in the base frame, computed with hand-written homogeneous transforms
from the joint origins and axes of the public xacro files, transcribed below.
``tests/test_lwr_conventions.py`` compares our URDF's pinocchio FK with these numbers (1e-9 m).

Provenance (the commit each value was read at):

* CentroEPiaggio/kuka-lwr, ``lwr_description/model/kuka_lwr.urdf.xacro``,
  commit f9b638a3afe41e8bd6efc0a2e8b47b3d5e4c5f6c (2018-08-01); joints ``${name}_a1_joint, _a2_joint, _e1_joint,
  _a3_joint, _a4_joint, _a5_joint, _a6_joint`` (the ``*_stiffness`` pseudo-joints are not part of the chain).
* kuka-isir/rtt_lwr, ``lwr_description/urdf/lwr.urdf.xacro``,
  commit b832697be9fb196607c5ed7aadad6964a880db49 (2020-07-17); joints ``joint_0`` … ``joint_6``.

Both descriptions put every joint origin on the arm's axis with rpy = 0, so the chain is

    T(q) = Π_i  Trans(0, 0, d_i) · Rot(a_i, q_i),     A4 centre = origin of frame 4,
                                                       flange    = origin of frame 7,

with d the joint origins' z offsets and a the joint axes (unit vectors, zero pose). They
differ only in where A1, A3, A5 sit along the axis (0.11/0.2005 vs 0.102/0.2085 m …), which
moves no A2/A4/A6/flange point: base → A2 0.3105, A2 → A4 0.40, A4 → A6 0.39, A6 → A7 0.078 m
in both. This script computes both chains and refuses to write if they disagree.

    python tools/lwr_public_fk.py                      # writes tests/data/lwr_public_fk.json
    python tools/lwr_public_fk.py --verify GITDIR...   # re-reads the xacros from bare mirrors
                                                       # (git --git-dir=GITDIR show COMMIT:PATH)
                                                       # and checks the transcription
"""

from __future__ import annotations

import argparse
import json
import math
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

#: (repo, path, commit, [(joint name, origin z (m), axis)]) as transcribed from the xacro files.
DESCRIPTIONS: list[dict] = [
    {
        "repo": "CentroEPiaggio/kuka-lwr",
        "path": "lwr_description/model/kuka_lwr.urdf.xacro",
        "commit": "f9b638a3afe41e8bd6efc0a2e8b47b3d5e4c5f6c",
        "joints": [
            ("a1_joint", 0.11, (0, 0, 1)),
            ("a2_joint", 0.2005, (0, -1, 0)),
            ("e1_joint", 0.20, (0, 0, 1)),
            ("a3_joint", 0.20, (0, 1, 0)),
            ("a4_joint", 0.20, (0, 0, 1)),
            ("a5_joint", 0.19, (0, -1, 0)),
            ("a6_joint", 0.078, (0, 0, 1)),
        ],
    },
    {
        "repo": "kuka-isir/rtt_lwr",
        "path": "lwr_description/urdf/lwr.urdf.xacro",
        "commit": "b832697be9fb196607c5ed7aadad6964a880db49",
        "joints": [
            ("joint_0", 0.102, (0, 0, 1)),
            ("joint_1", 0.2085, (0, -1, 0)),
            ("joint_2", 0.1915, (0, 0, 1)),
            ("joint_3", 0.2085, (0, 1, 0)),
            ("joint_4", 0.1915, (0, 0, 1)),
            ("joint_5", 0.1985, (0, -1, 0)),
            ("joint_6", 0.078, (0, 0, 1)),
        ],
    },
]
#: Joint limits of both descriptions (deg): ±170, ±120 alternating.
LIMITS_DEG = (170, 120, 170, 120, 170, 120, 170)
OUT = Path(__file__).resolve().parents[1] / "tests" / "data" / "lwr_public_fk.json"
N_RANDOM = 24
SEED = 20240512


def rotation(axis: tuple[float, float, float], angle: float) -> np.ndarray:
    """Rodrigues: R = I + sin θ K + (1 − cos θ) K², K = [a]×, a a unit axis."""
    a = np.asarray(axis, float)
    a = a / np.linalg.norm(a)
    k = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    return np.eye(3) + math.sin(angle) * k + (1.0 - math.cos(angle)) * (k @ k)


def chain_points(joints: list[tuple[str, float, tuple[float, float, float]]], q: np.ndarray) -> dict[str, list[float]]:
    """A4 centre and flange point (m) of joint vector q (rad) for one transcribed chain."""
    t = np.eye(4)
    points = {}
    for i, ((_name, dz, axis), qi) in enumerate(zip(joints, q, strict=True), start=1):
        step = np.eye(4)
        step[2, 3] = dz
        step[:3, :3] = rotation(axis, float(qi))
        t = t @ step
        if i == 4:
            points["a4"] = t[:3, 3].tolist()
    points["flange"] = t[:3, 3].tolist()
    return points


def joint_vectors() -> list[tuple[str, list[float]]]:
    """Named postures (zero, single-joint signs, home) and seeded random ones within the limits."""
    out: list[tuple[str, list[float]]] = [("zero", [0.0] * 7)]
    for j in (1, 3, 5):
        q = [0.0] * 7
        q[j] = 0.5
        out.append((f"A{j + 1} +0.5", q))
    out.append(("home", [0.0, -0.5, 0.0, 1.3, 0.0, -1.2, 0.0]))
    lim = np.radians(LIMITS_DEG)
    rng = np.random.default_rng(SEED)
    for k in range(N_RANDOM):
        out.append((f"random {k}", rng.uniform(-lim, lim).round(6).tolist()))
    return out


def build() -> dict:
    cases = []
    for name, q in joint_vectors():
        per = [chain_points(d["joints"], np.array(q)) for d in DESCRIPTIONS]
        for key in ("a4", "flange"):
            gap = np.abs(np.subtract(per[0][key], per[1][key])).max()
            if gap > 1e-12:
                raise SystemExit(f"the two descriptions disagree at {name}: {key} differs by {gap:.3g} m")
        cases.append({"name": name, "q": q, "a4": per[0]["a4"], "flange": per[0]["flange"]})
    return {
        "what": "KUKA LWR IV forward kinematics from public descriptions: q (rad) -> A4 centre, flange (m)",
        "generator": "tools/lwr_public_fk.py",
        "sources": [
            {
                "repo": d["repo"],
                "path": d["path"],
                "commit": d["commit"],
                "joints": [{"name": n, "origin_z": z, "axis": list(a)} for n, z, a in d["joints"]],
            }
            for d in DESCRIPTIONS
        ],
        "limits_deg": list(LIMITS_DEG),
        "cases": cases,
    }


def _xacro_joints(text: str) -> list[tuple[str, float, tuple[float, float, float], float]]:
    """(name, origin z, axis, upper limit deg) of the revolute chain joints of a xacro text."""
    root = ET.fromstring(text)
    out = []
    for j in root.iter("joint"):
        name = j.get("name", "")
        if j.get("type") != "revolute" or name.endswith("_stiffness"):
            continue
        origin, axis, limit = j.find("origin"), j.find("axis"), j.find("limit")
        if origin is None or axis is None or limit is None:
            raise SystemExit(f"joint {name}: no origin/axis/limit")
        xyz = [float(v) for v in origin.get("xyz", "").split()]
        if xyz[:2] != [0.0, 0.0] or origin.get("rpy", "0 0 0").split() != ["0", "0", "0"]:
            raise SystemExit(f"joint {name}: origin {xyz} / rpy not on the axis")
        upper = re.fullmatch(r"\$\{\s*(-?\d+(?:\.\d+)?)\s*\*\s*M_PI\s*/\s*180\s*\}", limit.get("upper", ""))
        if upper is None:
            raise SystemExit(f"joint {name}: cannot read the upper limit {limit.get('upper')!r}")
        ax = tuple(float(v) for v in axis.get("xyz", "").split())
        out.append((name.split("}_")[-1], xyz[2], ax, float(upper.group(1))))
    return out


def verify(git_dirs: list[str]) -> None:
    """Check the transcription against the xacro files read from bare mirrors of the repos."""
    for d in DESCRIPTIONS:
        for g in git_dirs:
            r = subprocess.run(
                ["git", f"--git-dir={g}", "show", f"{d['commit']}:{d['path']}"], capture_output=True, text=True
            )
            if r.returncode == 0:
                break
        else:
            raise SystemExit(f"{d['repo']}@{d['commit']}: {d['path']} not found in {git_dirs}")
        got = _xacro_joints(r.stdout)
        want = [(n, z, tuple(float(v) for v in a)) for n, z, a in d["joints"]]
        if [(n, z, a) for n, z, a, _ in got] != want:
            raise SystemExit(f"{d['repo']}: transcription differs from the file:\n{got}\n{want}")
        if tuple(int(u) for *_, u in got) != LIMITS_DEG:
            raise SystemExit(f"{d['repo']}: limits {[u for *_, u in got]} differ from {LIMITS_DEG}")
        print(f"{d['repo']} {d['path']} @ {d['commit'][:12]}: 7 joints, origins, axes and limits as transcribed")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--verify", nargs="+", metavar="GITDIR", help="check the transcription against mirrors")
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args(argv)
    if args.verify:
        verify(args.verify)
        return 0
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(build(), indent=1) + "\n")
    print(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
