"""Scene files: loading, the data model, validation messages, the `flexirob scenes` CLI."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import app.cli
from flexirob_core.cell.scene import Area, Obstacle, list_scenes, load_scene, scene_names, scene_path, scenes_dir
from flexirob_core.errors import SceneError
from flexirob_core.robot.collision import CollisionMonitor
from flexirob_core.robot.model import RobotModel

BAD = Path(__file__).parent / "data" / "bad_scenes"
NAMES = ["A", "B", "C", "D", "D*"]


@pytest.mark.parametrize("name", NAMES)
def test_shipped_scene_loads(name: str) -> None:
    scene = load_scene(scene_path(name))
    assert scene.name == name
    assert next(iter(scene.training_areas)) == "left" and list(scene.training_areas)[-1] == "right"
    assert scene.collision_objects[-1].name == "table"
    left, right = scene.training_areas["left"], scene.training_areas["right"]
    assert left.center[1] > scene.interpolation.center[1] > right.center[1]  # left = +y
    for area in scene.training_areas.values():
        assert area.constraint is not None
        assert np.all(area.size >= 0.1) and np.all(area.size <= 0.25)


def test_list_scenes_order() -> None:
    assert [s.name for s in list_scenes()] == NAMES
    assert scene_path("D*").name == "Dstar.toml"
    with pytest.raises(SceneError, match="unknown scene"):
        scene_path("E")


def test_scenes_dir_env_override(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # The catalogue comes from the folder, each file named by its own `name` field.
    (tmp_path / "cell_one.toml").write_text(scene_path("B").read_text().replace('name = "B"', 'name = "my cell"'))
    (tmp_path / "A.toml").write_text(scene_path("A").read_text())
    (tmp_path / "broken.toml").write_text("name = [")
    monkeypatch.setenv("FLEXIROB_SCENES", str(tmp_path))
    assert scenes_dir() == tmp_path
    assert scene_names() == ["A", "my cell"]  # shipped names first; the broken file is left out
    assert scene_path("my cell") == tmp_path / "cell_one.toml"
    assert [s.name for s in list_scenes()] == ["A", "my cell"]
    with pytest.raises(SceneError, match="unknown scene 'B'"):
        scene_path("B")
    monkeypatch.delenv("FLEXIROB_SCENES")
    assert scene_names(tmp_path) == ["A", "my cell"] and scene_names() == NAMES
    (tmp_path / "again.toml").write_text(scene_path("A").read_text())
    with pytest.raises(SceneError, match="also declared by"):
        scene_names(tmp_path)


def test_area_geometry() -> None:
    area = Area("a", np.array([0.0, 0.0, 0.0]), np.array([0.2, 0.1, 0.4]))
    assert np.allclose(area.center, [0.1, 0.05, 0.2])
    assert area.contains([0.1, 0.1, 0.0]) and not area.contains([0.21, 0.0, 0.0])
    pts = area.sample(np.random.default_rng(3), 100)
    assert pts.shape == (100, 3) and all(area.contains(p) for p in pts)
    again = area.sample(np.random.default_rng(3), 100)
    assert np.array_equal(pts, again)


def test_obstacle_rotation_and_contains() -> None:
    ob = Obstacle("bar", "box", np.array([0.0, 0.0, 0.0]), (1.0, 0.1, 0.1), (0.0, 0.0, np.pi / 2))
    assert np.allclose(ob.rotation() @ [1, 0, 0], [0, 1, 0], atol=1e-12)
    assert ob.contains([0.0, 0.45, 0.0]) and not ob.contains([0.45, 0.0, 0.0])
    _lo, hi = ob.aabb()
    assert np.allclose(hi, [0.05, 0.5, 0.05])
    cyl = Obstacle("c", "cylinder", np.zeros(3), (0.1, 1.0))
    assert cyl.contains([0.09, 0.0, 0.49]) and not cyl.contains([0.0, 0.11, 0.0])


def test_obstacles_work_with_the_collision_monitor() -> None:
    robot = RobotModel.lwr()
    scene = load_scene(scene_path("B"))
    report = CollisionMonitor(robot, scene.collision_objects).check(robot.home)
    assert "ceiling" in {o for _, o in report.pairs} or report.min_distance >= 0.0


# --- malformed files: each with its specific message -----------------------------------------
BAD_CASES = [
    ("negative_size.toml", "obstacles[1].size: must be positive, got -0.1"),
    ("unknown_shape.toml", "obstacles[0].shape: unknown shape 'cone'"),
    ("size_arity.toml", "obstacles[0].size: a sphere takes 1 value(s) (radius,), got 2"),
    ("wrong_type.toml", "obstacles[0].position: must be a list of numbers, got a string 'middle'"),
    ("missing_name.toml", "obstacles[0].name: missing field"),
    ("duplicate_name.toml", "obstacles[1].name: duplicate obstacle name 'post'"),
    ("unknown_constraint.toml", "areas.left.constraint.elbow: unknown constraint 'sideways'"),
    ("constraint_wrong_type.toml", "areas.right.constraint.elbow: must be a string, got an integer 3"),
    ("min_ge_max.toml", "areas.left: min must be below max on every axis, got x: min 0.4 >= max 0.35"),
    ("unreachable_area.toml", "areas.left: nothing in it is reachable"),
    ("below_table.toml", "areas.right: lies entirely below the table top"),
    ("missing_right.toml", "areas.right: missing training area [areas.right]"),
    ("interpolation_outside.toml", "interpolation: must lie between the right and the left area"),
    ("area_inside_obstacle.toml", "areas.left: lies entirely inside obstacle 'block'"),
    ("invalid_toml.toml", "invalid TOML: Unclosed array (at line 5"),
    ("missing_scene_name.toml", "name: missing field"),
    ("table_not_at_zero.toml", "table: its top must be at z = 0"),
]


def test_bad_suite_is_complete() -> None:
    assert {f.name for f in BAD.glob("*.toml")} == {name for name, _ in BAD_CASES}


@pytest.mark.parametrize(("fname", "message"), BAD_CASES)
def test_bad_scene_message(fname: str, message: str) -> None:
    path = BAD / fname
    with pytest.raises(SceneError) as info:
        load_scene(path)
    lines = str(info.value).splitlines()
    assert all(line.startswith(f"{path}: ") for line in lines), lines
    assert any(message in line for line in lines), lines
    assert len(lines) == 1, lines  # one problem per file, no follow-up noise


def test_all_problems_of_a_file_are_collected(tmp_path: Path) -> None:
    text = (BAD / "negative_size.toml").read_text().replace('shape = "cylinder"', 'shape = "cone"')
    text = text.replace('elbow = "left"', 'elbow = "sideways"')
    path = tmp_path / "many.toml"
    path.write_text(text)
    with pytest.raises(SceneError) as info:
        load_scene(path)
    lines = str(info.value).splitlines()
    assert len(lines) == 3, lines
    assert all(line.startswith(f"{path}: ") for line in lines)


@pytest.mark.parametrize("kind", ["missing", "directory", "binary"])
def test_unreadable_files(tmp_path: Path, kind: str) -> None:
    path = tmp_path / "x.toml"
    if kind == "directory":
        path.mkdir()
    elif kind == "binary":
        path.write_bytes(b"\x00\xff\xfe binary")
    with pytest.raises(SceneError, match=str(path)):
        load_scene(path)


# --- CLI ---------------------------------------------------------------------------------------
def test_cli_list(capsys: pytest.CaptureFixture[str]) -> None:
    assert app.cli.main(["scenes", "list"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines] == NAMES
    assert all(len(line.split(maxsplit=1)) == 2 for line in lines)


def test_cli_validate_ok(capsys: pytest.CaptureFixture[str]) -> None:
    paths = [str(scene_path(n)) for n in NAMES]
    assert app.cli.main(["scenes", "validate", *paths]) == 0
    assert capsys.readouterr().out.splitlines() == [f"{p}: ok" for p in paths]


def test_cli_validate_bad(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    binary = tmp_path / "bin.toml"
    binary.write_bytes(bytes(range(256)))
    bad = [BAD / "negative_size.toml", tmp_path / "missing.toml", tmp_path, binary]
    good = scene_path("A")
    assert app.cli.main(["scenes", "validate", str(good), *map(str, bad)]) == 1
    out, err = capsys.readouterr()
    assert out.splitlines() == [f"{good}: ok"]
    lines = err.splitlines()
    assert "Traceback" not in err
    assert len(lines) == len(bad)
    for line, path in zip(lines, bad, strict=False):
        assert line.startswith(f"{path}: ")


def test_cli_show(capsys: pytest.CaptureFixture[str]) -> None:
    assert app.cli.main(["scenes", "show", "D*", "--no-baseline"]) == 0
    out = capsys.readouterr().out
    assert "post_left: cylinder" in out and "middle:" in out and "elbow up" in out


def test_cli_show_unknown(capsys: pytest.CaptureFixture[str]) -> None:
    assert app.cli.main(["scenes", "show", "E"]) == 1
    assert "unknown scene 'E'" in capsys.readouterr().err


def _scene_with(tmp_path: Path, name: str, extra: str) -> Path:
    """Scene A's file with ``extra`` TOML inserted before its first table (top-level keys)."""
    text = scene_path("A").read_text()
    head, sep, rest = text.partition("[table]")
    path = tmp_path / name
    path.write_text(head + extra + "\n" + sep + rest)
    return path


def test_cli_validate_warns_like_the_tools_on_a_colliding_start(tmp_path: Path, capsys) -> None:
    """Issue 27: a start_q that collides is a warning, not a refusal — serve (TeachingApp._start_q
    says collision_free_start's note) and teach start collision-free and print the same words."""
    from flexirob_core.cell.posture import collision_free_start
    from flexirob_core.robot.model import RobotModel

    path = _scene_with(tmp_path, "folded.toml", "start_q = [0.0, -1.9, 0.0, 1.2, 0.0, 0.0, 0.0]")
    scene = load_scene(path)
    _, note = collision_free_start(RobotModel.lwr(), scene)
    assert note is not None and "start_q" in note and "home posture instead" in note
    assert app.cli.main(["scenes", "validate", str(path)]) == 0
    out, err = capsys.readouterr()
    assert out.splitlines() == [f"{path}: ok, with a warning: {note}"] and err == ""
    # flexirob teach says the same (its tutor starts at the home posture)
    from app.cli.teach import start_warning

    said: list[str] = []
    start_warning(scene, said.append)
    assert said == [note]


def test_cli_validate_refuses_a_scene_without_a_collision_free_start(tmp_path: Path, capsys) -> None:
    """A box around the shoulder: every posture collides, so the tools cannot start free either."""
    path = _scene_with(tmp_path, "walled.toml", "")
    text = path.read_text() + (
        '\n[[obstacles]]\nname = "wall"\nshape = "box"\nposition = [0.0, 0.0, 0.3105]\nsize = [0.2, 0.2, 0.2]\n'
    )
    path.write_text(text)
    assert app.cli.main(["scenes", "validate", str(path)]) == 1
    out, err = capsys.readouterr()
    assert out == "" and "no collision-free posture to start from" in err
