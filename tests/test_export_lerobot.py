"""flexirob export --to lerobot: a LeRobotDataset v3.0 folder, read back with pyarrow against the layout."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from recorded_session import record_session

from app.cli import main
from flexirob_core.errors import ExportError
from flexirob_core.persistence.export_lerobot import export_lerobot
from flexirob_core.persistence.session import Session, save_session

pa = pytest.importorskip("pyarrow")
pq = pytest.importorskip("pyarrow.parquet")

FILES = [
    "meta/info.json",
    "meta/stats.json",
    "meta/tasks.parquet",
    "meta/episodes/chunk-000/file-000.parquet",
    "data/chunk-000/file-000.parquet",
]
INDEX = {
    "timestamp": pa.float32(),
    "frame_index": pa.int64(),
    "episode_index": pa.int64(),
    "index": pa.int64(),
    "task_index": pa.int64(),
}


@pytest.fixture(scope="module")
def recorded():
    session, cell = record_session()
    yield session, cell
    cell.close()


@pytest.fixture(scope="module")
def exported(recorded, tmp_path_factory):
    # The scripted run's samples lie outside the scene's boxes; named as scene A's left area, the
    # area takes that area's constraint as its task.
    session = dataclasses.replace(recorded[0], areas=[dataclasses.replace(a, name="left") for a in recorded[0].areas])
    out = tmp_path_factory.mktemp("lr") / "dataset"
    path = save_session(session, out.parent / "s.flexirob")
    assert main(["export", str(path), "--to", "lerobot", "--out", str(out)]) == 0
    return session, out


def test_layout_files_columns_and_dtypes(exported):
    session, out = exported
    s = session.stream
    found = sorted(str(p.relative_to(out)) for p in out.rglob("*") if p.is_file())
    assert found == sorted(FILES)
    info = json.loads((out / "meta/info.json").read_text())
    assert info["codebase_version"] == "v3.0" and info["fps"] == 50
    assert info["data_path"] == "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
    assert info["splits"] == {"train": f"0:{info['total_episodes']}"}
    feats = info["features"]
    assert feats["observation.state"] == {"dtype": "float32", "shape": [7], "names": list(s.joint_names)}
    assert feats["action"]["names"] == list(s.joint_names)
    assert feats["observation.force"]["names"][:3] == ["hand.x", "hand.y", "hand.z"]
    assert feats["observation.mode"]["info"]["codes"] == list(s.modes)
    data = pq.read_table(out / "data/chunk-000/file-000.parquet")
    assert set(data.column_names) == set(feats)
    for name, typ in INDEX.items():
        assert data.schema.field(name).type == typ, name
    for name, ft in feats.items():
        typ = data.schema.field(name).type
        if name in INDEX or ft["shape"] == [1]:
            assert typ == pa.type_for_alias(ft["dtype"]), name
        else:
            assert pa.types.is_fixed_size_list(typ) and typ.list_size == ft["shape"][0], name
            assert typ.value_type == pa.type_for_alias(ft["dtype"]) == pa.float32(), name
    assert data.num_rows == info["total_frames"]
    tasks = pq.read_table(out / "meta/tasks.parquet")
    assert tasks.column_names == ["task_index", "task"]
    assert json.loads(tasks.schema.metadata[b"pandas"])["index_columns"] == ["task"]
    assert tasks.num_rows == info["total_tasks"]


def test_episodes_match_the_areas_paths_and_data_rows(exported):
    session, out = exported
    s = session.stream
    data = pq.read_table(out / "data/chunk-000/file-000.parquet").to_pydict()
    eps = pq.read_table(out / "meta/episodes/chunk-000/file-000.parquet").to_pydict()
    tasks = pq.read_table(out / "meta/tasks.parquet").to_pydict()
    task_of = dict(zip(tasks["task"], tasks["task_index"], strict=True))
    # One episode per taught area (its constraint in words) and per executed path.
    assert len(eps["episode_index"]) == len(session.areas) + len(s.trajectories) == 2
    assert eps["tasks"] == [["elbow up"], ["path 1"]]
    assert data["index"] == list(range(len(data["index"])))
    assert eps["dataset_from_index"][0] == 0 and eps["dataset_to_index"][-1] == len(data["index"])
    t = s.t
    for e, (lo, hi) in enumerate(zip(eps["dataset_from_index"], eps["dataset_to_index"], strict=True)):
        assert hi - lo == eps["length"][e]
        assert set(data["episode_index"][lo:hi]) == {e}
        assert data["frame_index"][lo:hi] == list(range(hi - lo))
        assert set(data["task_index"][lo:hi]) == {task_of[eps["tasks"][e][0]]}
        np.testing.assert_allclose(data["timestamp"][lo:hi], np.arange(hi - lo) / 50.0, atol=1e-6)
        # The frames are the stream's rows over the episode's time range.
        first = int(np.searchsorted(t, eps["flexirob/t_start"][e]))
        q = np.array(data["observation.state"][lo:hi])
        assert np.array_equal(q, s.columns["q"][first : first + hi - lo])
        assert np.array_equal(
            np.array(data["observation.hand_position"][lo:hi]), s.columns["hand_position"][first : first + hi - lo]
        )
        # action = the next measured joints; the last frame repeats its own.
        act = np.array(data["action"][lo:hi])
        assert np.array_equal(act[:-1], q[1:]) and np.array_equal(act[-1], q[-1])
    area = session.areas[0]
    lo, hi = eps["dataset_from_index"][0], eps["dataset_to_index"][0]
    first = int(np.searchsorted(t, eps["flexirob/t_start"][0]))
    last = first + (hi - lo) - 1
    # The rows within the area's recording time: the first at or after its first sample, the last
    # at or before its last one.
    assert t[first] >= area.t[0] and (first == 0 or t[first - 1] < area.t[0])
    assert t[last] <= area.t[-1] and (last + 1 == len(t) or t[last + 1] > area.t[-1])
    tr = s.trajectories[0]
    assert eps["flexirob/t_start"][1] == pytest.approx(tr.t_start)
    modes = set(np.array(data["observation.mode"])[eps["dataset_from_index"][1] : eps["dataset_to_index"][1]])
    assert modes == {s.modes.index("executing")}


def test_stats_are_those_of_the_data(exported):
    _, out = exported
    info = json.loads((out / "meta/info.json").read_text())
    stats = json.loads((out / "meta/stats.json").read_text())
    data = pq.read_table(out / "data/chunk-000/file-000.parquet")
    eps = pq.read_table(out / "meta/episodes/chunk-000/file-000.parquet").to_pydict()
    assert set(stats) == set(info["features"])
    for name in info["features"]:
        v = np.array(data.column(name).to_pylist(), np.float64).reshape(data.num_rows, -1)
        st = stats[name]
        assert st["count"] == [data.num_rows]
        np.testing.assert_allclose(st["mean"], v.mean(axis=0), rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(st["std"], v.std(axis=0), rtol=1e-9, atol=1e-12)
        assert st["min"] == v.min(axis=0).tolist() and st["max"] == v.max(axis=0).tolist()
        for e, (lo, hi) in enumerate(zip(eps["dataset_from_index"], eps["dataset_to_index"], strict=True)):
            assert eps[f"stats/{name}/count"][e] == [hi - lo]
            assert eps[f"stats/{name}/max"][e] == v[lo:hi].max(axis=0).tolist()


def test_an_area_in_no_box_keeps_its_name_as_task(recorded, tmp_path):
    session, _ = recorded
    report = export_lerobot(session, tmp_path / "ds")
    assert report.tasks == ["area 1", "path 1"]
    assert any("none of the scene's training areas" in n for n in report.notes)


def test_a_session_without_a_stream_is_refused_naming_what_is_missing(recorded, tmp_path, capsys):
    session, _ = recorded
    v1 = Session(
        scene_name=session.scene_name, scene_text=session.scene_text, areas=session.areas, events=session.events
    )
    with pytest.raises(ExportError, match="50 Hz state stream .*joint angles.*has none"):
        export_lerobot(v1, tmp_path / "never")
    assert not (tmp_path / "never").exists()
    path = save_session(v1, tmp_path / "v1.flexirob")
    assert main(["export", str(path), "--to", "lerobot", "--out", str(tmp_path / "never")]) == 1
    assert "needs the session's 50 Hz state stream" in capsys.readouterr().err
    assert not (tmp_path / "never").exists()
    # An existing, non-empty folder is refused too, and left as it was.
    full = tmp_path / "full"
    full.mkdir()
    (full / "keep.txt").write_text("mine")
    ok = save_session(session, tmp_path / "s.flexirob")
    assert main(["export", str(ok), "--to", "lerobot", "--out", str(full)]) == 1
    assert "not an empty folder" in capsys.readouterr().err
    assert [p.name for p in full.iterdir()] == ["keep.txt"]


def test_bounds_are_checked_before_anything_is_written(recorded, tmp_path, monkeypatch):
    from flexirob_core import limits

    session, _ = recorded
    monkeypatch.setattr(limits, "LEROBOT_MAX_FRAMES", 10)
    with pytest.raises(ExportError, match="frames exceed the limit of 10"):
        export_lerobot(session, tmp_path / "big")
    assert not (tmp_path / "big").exists()
