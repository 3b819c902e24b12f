"""``flexirob teach SCENE --out SESSION [--seed N]``: the virtual tutor teaches a scene headless."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from flexirob_core.cell.scene import load_scene, scene_path
from flexirob_core.persistence.session import save_session

from ._common import ArgumentValueError, check_output_path, parse_int


def resolve_scene(text: str):
    """A scene by name (A, B, C, D, D*) or by path to a TOML file."""
    p = Path(text)
    if p.suffix == ".toml" or p.exists():
        return load_scene(p)
    return load_scene(scene_path(text))


def start_warning(scene, say) -> None:
    """Say that the scene's start posture collides, in the words of ``serve`` and ``scenes
    validate`` (the tutor starts at the home posture; teaching collisions are not counted)."""
    from flexirob_core.cell.posture import collision_free_start
    from flexirob_core.errors import SceneError
    from flexirob_core.robot.model import RobotModel

    robot = RobotModel.lwr()
    try:
        q, note = collision_free_start(robot, scene)
    except SceneError as exc:  # home collides too: the tutor pulls the arm out of it
        say(f"{exc} — the tutor starts at the home posture")
        return
    if note is not None:  # the tutor always starts at home, the browser tool where the note says
        say(note if np.array_equal(q, robot.home) else f"{note.split(' — ')[0]} — the tutor starts at the home posture")


def run(args) -> int:
    from flexirob_core.evaluation.pipeline import teach

    if args.out is None:
        raise ArgumentValueError("--out SESSION is required")
    out = check_output_path(args.out, "--out")
    seed = parse_int("--seed", args.seed, 0) or 0
    scene = resolve_scene(args.scene)
    say = (lambda m: None) if args.quiet else (lambda m: print(f"teach: {m}", file=sys.stderr, flush=True))
    start_warning(scene, say)
    session = teach(scene, seed=seed, progress=say)
    save_session(session, out)
    counts = " + ".join(f"{a.name} {len(a)}" for a in session.areas)
    print(f"taught scene {scene.name}: {counts} samples, {len(session.events)} events → {out}")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("teach", help="the virtual tutor teaches a scene (headless)")
    p.add_argument("scene", help="scene name (A, B, C, D, D*) or path to a scene .toml")
    p.add_argument("--out", default=None, help="SESSION file to write")
    p.add_argument("--seed", default=None, help="random seed (integer >= 0)")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.set_defaults(func=run)
