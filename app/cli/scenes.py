"""``flexirob scenes``: list the shipped work cells, validate scene files, show one scene."""

from __future__ import annotations

import argparse
import sys

import numpy as np

from flexirob_core.cell.scene import Scene, list_scenes, load_scene, scene_path
from flexirob_core.errors import FlexirobError, SceneError


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("scenes", help="list, validate and show work-cell scene files")
    sub = p.add_subparsers(dest="scenes_cmd", metavar="COMMAND")
    sub.required = True
    ls = sub.add_parser("list", help="the shipped scenes (A, B, C, D, D*)")
    ls.set_defaults(func=_list)
    val = sub.add_parser(
        "validate",
        help="check scene files; one line per problem (a colliding start posture is a warning: "
        "the tools start collision-free)",
    )
    val.add_argument("paths", nargs="+", metavar="PATH")
    val.set_defaults(func=_validate)
    show = sub.add_parser("show", help="a readable summary of one scene")
    show.add_argument("name", help="scene name (A, B, C, D, D*) or a path to a .toml file")
    show.add_argument("--no-baseline", action="store_true", help="skip the untaught-baseline check")
    show.set_defaults(func=_show)


def _list(args: argparse.Namespace) -> int:
    for scene in list_scenes():
        print(f"{scene.name:<3} {scene.description}")
    return 0


def _validate(args: argparse.Namespace) -> int:
    """Exit 1 if a file is invalid or no collision-free start posture exists. A start posture
    that collides is a warning — the same words ``flexirob serve`` and ``teach`` print, as they
    start collision-free instead (:func:`~flexirob_core.cell.posture.collision_free_start`)."""
    failed = False
    for path in args.paths:
        try:
            scene = load_scene(path)
            # The robot must be able to start outside every obstacle (needs the robot model and FCL).
            from flexirob_core.cell.posture import collision_free_start
            from flexirob_core.robot.model import RobotModel

            _, note = collision_free_start(RobotModel.lwr(), scene)
        except SceneError as exc:
            failed = True
            print(str(exc), file=sys.stderr)
        else:
            print(f"{path}: ok" if note is None else f"{path}: ok, with a warning: {note}")
    return 1 if failed else 0


def _fmt(v: np.ndarray | tuple[float, ...]) -> str:
    return "(" + ", ".join(f"{x:.3f}" for x in v) + ")"


def _show(args: argparse.Namespace) -> int:
    name = args.name
    scene = load_scene(name if name.endswith(".toml") else scene_path(name))
    _print_scene(scene)
    if not args.no_baseline:
        _print_baseline(scene)
    return 0


def _print_scene(scene: Scene) -> None:
    print(f"scene {scene.name}: {scene.description}")
    print(f"  file: {scene.path}")
    lo, hi = scene.table.aabb()
    print(f"  table: box from {_fmt(lo)} to {_fmt(hi)} m (top at z = 0)")
    print("  obstacles:")
    for ob in scene.obstacles:
        rpy = f", rpy {_fmt(ob.rpy)} rad" if any(ob.rpy) else ""
        print(f"    {ob.name}: {ob.shape} at {_fmt(ob.position)} m, size {_fmt(ob.size)} m{rpy}")
    print("  areas:")
    for area in scene.evaluation_areas.values():
        what = f"teach {area.constraint.describe()}" if area.constraint else "untrained (interpolation)"
        print(f"    {area.name}: {_fmt(area.min)} .. {_fmt(area.max)} m; {what}")


def _print_baseline(scene: Scene) -> None:
    """Untaught baseline (null space pulled to home) at 25 points per area: ~1 s per scene."""
    try:
        from flexirob_core.cell.posture import baseline_collisions, scene_monitor
        from flexirob_core.robot.model import RobotModel

        robot = RobotModel.lwr()
        monitor = scene_monitor(robot, scene)
        print("  untaught baseline (null space toward home), colliding or unreachable of 25 points:")
        for name in scene.evaluation_areas:
            bad, n = baseline_collisions(robot, scene, name, monitor=monitor)
            print(f"    {name}: {bad}/{n}")
    except FlexirobError as exc:
        print(f"  baseline check not available: {exc}")
