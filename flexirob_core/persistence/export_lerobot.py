"""Export a session's state stream as a LeRobotDataset v3.0 folder, written with pyarrow alone.

The layout is that of LeRobot's ``codebase_version`` "v3.0" (huggingface/lerobot,
``lerobot/datasets``; no code of it is used — ``lerobot`` needs Python ≥ 3.12 and torch)::

    DIR/meta/info.json                              fps, features (dtype, shape, names), totals, path templates
    DIR/meta/stats.json                             per feature: mean, std, min, max, count over all frames
    DIR/meta/tasks.parquet                          task (the pandas index) → task_index
    DIR/meta/episodes/chunk-000/file-000.parquet    one row per episode: index range, task, length, stats
    DIR/data/chunk-000/file-000.parquet             one row per frame

Frames are the stream's rows (``fps`` = the stream's rate, 50 Hz). **Episodes**: one per taught
area — the stream rows from the area's first to its last kept sample (the time it was
recorded), its task the area's posture constraint in words ("elbow up", from the session's
scene) — and one per executed path — the rows it ran in, task ``"path N"`` (paths carry no
label of their own; N counts from 1 in stream order). Episodes follow each other in that order
(areas in teaching order, then paths); a row in two episodes' ranges is in both.

Per frame: ``timestamp`` (s from the episode's first frame, float32), ``frame_index``,
``episode_index``, ``index`` (over the dataset), ``task_index`` (int64) and the features
``observation.state`` (joint angles, rad, named by joint), ``observation.velocity`` (rad/s),
``observation.hand_position`` / ``observation.elbow_position`` (m, world = robot base frame),
``observation.hand_orientation`` / ``observation.elbow_orientation`` (quaternion x, y, z, w),
``observation.force`` (each handle's force, N, ``hand.x`` …), ``observation.mode`` (the
interaction mode's code, its names in ``info.json`` under the feature's ``info.codes``) and
``action`` = **the next measured joint positions** (row i + 1's ``q``; the episode's last frame
repeats its own): the stream records what the arm did, not what was commanded.

Bounds (``docs/limits.md``): at most :data:`~flexirob_core.limits.LEROBOT_MAX_EPISODES`
episodes and :data:`~flexirob_core.limits.LEROBOT_MAX_FRAMES` frames, counted from the episode
ranges before any frame array is built.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from flexirob_core import limits
from flexirob_core.errors import ExportError, SceneError
from flexirob_core.persistence.session import Session
from flexirob_core.persistence.stream import StateStream

CODEBASE_VERSION = "v3.0"
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
EPISODES_PATH = "meta/episodes/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
CHUNKS_SIZE = 1000  # LeRobot's default files per chunk (we write one file)
#: Index columns every LeRobot frame has, with their dtypes.
INDEX_COLUMNS = {
    "timestamp": "float32",
    "frame_index": "int64",
    "episode_index": "int64",
    "index": "int64",
    "task_index": "int64",
}


@dataclass
class LeRobotExportReport:
    """What an export wrote: the folder, frames, episodes, tasks and any notes."""

    directory: Path
    frames: int = 0
    episodes: int = 0
    tasks: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


@dataclass
class _Episode:
    lo: int  # first stream row
    hi: int  # one past the last
    task: str
    source: str  # "area NAME" or "path N"


def _area_tasks(session: Session, notes: list[str]) -> dict[str, str]:
    """Recorded area name → the posture constraint in words of the scene's training area it was taught in.

    A recorded area is matched to the scene's training area of the same name, else to the one
    whose box holds most of its samples' hand positions (the browser names areas "area 1" …);
    an area in no box keeps its name as its task (and a note says so).
    """
    from flexirob_core.cell.posture import constraint_words
    from flexirob_core.cell.scene import scene_from_text

    if not session.scene_text:
        notes.append("the session carries no scene text: areas' tasks are their names")
        return {}
    try:
        scene = scene_from_text(session.scene_text, f"<session scene {session.scene_name}>")
    except SceneError as exc:
        notes.append(f"the session's scene cannot be read ({exc}): areas' tasks are their names")
        return {}
    out: dict[str, str] = {}
    boxes = scene.training_areas
    for rec in session.areas:
        box = boxes.get(rec.name)
        if box is None and len(rec):
            inside = {name: int(np.sum([b.contains(x) for x in rec.x])) for name, b in boxes.items()}
            best = max(inside, key=inside.__getitem__, default=None)
            box = boxes[best] if best is not None and inside[best] > 0 else None
        if box is None:
            notes.append(
                f"area {rec.name!r}: its samples lie in none of the scene's training areas; its task is its name"
            )
        elif box.constraint is not None:
            out[rec.name] = constraint_words(box.constraint)
    return out


def _episodes(session: Session, s: StateStream, notes: list[str]) -> list[_Episode]:
    t = s.t
    tasks = _area_tasks(session, notes)
    out: list[_Episode] = []
    for area in session.areas:
        if not len(area):
            continue
        lo = int(np.searchsorted(t, float(area.t[0]) - 1e-9, side="left"))
        hi = int(np.searchsorted(t, float(area.t[-1]) + 1e-9, side="right"))
        if hi <= lo:
            notes.append(f"area {area.name!r} was recorded outside the stream (dropped or before it): no episode")
            continue
        out.append(_Episode(lo, hi, tasks.get(area.name, area.name), f"area {area.name}"))
    for j, tr in enumerate(s.trajectories):
        lo = int(np.searchsorted(t, tr.t_start - 1e-9, side="left"))
        hi = int(np.searchsorted(t, tr.t_end + 1e-9, side="right"))
        if hi <= lo:
            continue
        out.append(_Episode(lo, hi, f"path {j + 1}", f"path {j + 1}"))
    return out


def _features(s: StateStream) -> dict[str, dict[str, Any]]:
    joints = list(s.joint_names)
    xyz, quat = ["x", "y", "z"], ["qx", "qy", "qz", "qw"]
    forces = [f"{h}.{a}" for h in s.handles for a in "xyz"]

    def vec(names: list[str]) -> dict[str, Any]:
        return {"dtype": "float32", "shape": [len(names)], "names": names}

    feats: dict[str, dict[str, Any]] = {
        "observation.state": vec(joints),
        "observation.velocity": vec(joints),
        "observation.hand_position": vec(xyz),
        "observation.hand_orientation": vec(quat),
        "observation.elbow_position": vec(xyz),
        "observation.elbow_orientation": vec(quat),
        "observation.force": vec(forces),
        "observation.mode": {"dtype": "int64", "shape": [1], "names": ["mode"], "info": {"codes": list(s.modes)}},
        "action": vec(joints),
    }
    for name, dtype in INDEX_COLUMNS.items():
        feats[name] = {"dtype": dtype, "shape": [1], "names": None}
    return feats


def _stats(values: np.ndarray) -> dict[str, list[float] | list[int]]:
    """mean, std (population), min, max per dimension, and the count, of (n,) or (n, k) values."""
    v = values.astype(np.float64).reshape(len(values), -1)
    return {
        "mean": v.mean(axis=0).tolist(),
        "std": v.std(axis=0).tolist(),
        "min": v.min(axis=0).tolist(),
        "max": v.max(axis=0).tolist(),
        "count": [int(len(v))],
    }


def _write_json(path: Path, obj: Any) -> None:
    text = json.dumps(obj, indent=4, ensure_ascii=False, allow_nan=False)
    path.write_text(text + "\n", encoding="utf-8")


def export_lerobot(session: Session, directory: str | Path) -> LeRobotExportReport:
    """Write ``session`` as a LeRobotDataset v3.0 folder ``directory`` (module docstring).

    ``directory`` is created (with its parents) if missing and must otherwise be empty. Raises
    :class:`ExportError` — before writing anything — for a session without a state stream, one
    whose stream holds no taught area or path, more episodes or frames than the bounds, or a
    folder that exists and is not empty or cannot be created.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    d = Path(directory)
    s = getattr(session, "stream", None)
    if s is None or len(s) == 0:
        raise ExportError(
            f"a LeRobot dataset needs the session's 50 Hz state stream (joint angles and velocities, hand and "
            f"elbow poses, forces, modes), and this format version {session.format_version} session has "
            f"{'an empty one' if s is not None else 'none'}: record it in the browser tool (flexirob serve), "
            "or export --to mcap / csv for its samples and events"
        )
    report = LeRobotExportReport(directory=d)
    episodes = _episodes(session, s, report.notes)
    if not episodes:
        raise ExportError(
            "the session's state stream holds no taught area and no executed path: a LeRobot dataset has "
            "one episode per area or path, so there is nothing to export"
        )
    if len(episodes) > limits.LEROBOT_MAX_EPISODES:
        raise ExportError(f"{len(episodes)} episodes exceed the limit of {limits.LEROBOT_MAX_EPISODES}")
    frames = sum(e.hi - e.lo for e in episodes)
    if frames > limits.LEROBOT_MAX_FRAMES:
        raise ExportError(f"{frames} frames exceed the limit of {limits.LEROBOT_MAX_FRAMES}")
    if d.exists() and (not d.is_dir() or any(d.iterdir())):
        raise ExportError(f"{d}: exists and is not an empty folder (a LeRobot dataset gets a folder of its own)")
    try:
        for sub in ("meta/episodes/chunk-000", "data/chunk-000"):
            (d / sub).mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ExportError(f"{d}: the folder cannot be created ({exc.strerror or exc})") from None

    c = s.columns
    rows = np.concatenate([np.arange(e.lo, e.hi) for e in episodes])
    lengths = np.array([e.hi - e.lo for e in episodes], np.int64)
    starts = np.r_[0, np.cumsum(lengths)[:-1]]
    task_names: list[str] = list(dict.fromkeys(e.task for e in episodes))
    task_of = {name: k for k, name in enumerate(task_names)}
    episode_index = np.repeat(np.arange(len(episodes), dtype=np.int64), lengths)
    frame_index = np.arange(frames, dtype=np.int64) - np.repeat(starts, lengths)
    rate = float(s.rate_hz)
    # The next row's joints, within the episode (its last frame repeats its own).
    nxt = rows + 1
    last = np.cumsum(lengths) - 1
    nxt[last] = rows[last]
    n_handles = len(s.handles)
    values: dict[str, np.ndarray] = {
        "observation.state": c["q"][rows],
        "observation.velocity": c["dq"][rows],
        "observation.hand_position": c["hand_position"][rows],
        "observation.hand_orientation": c["hand_orientation"][rows],
        "observation.elbow_position": c["elbow_position"][rows],
        "observation.elbow_orientation": c["elbow_orientation"][rows],
        "observation.force": c["force"][rows].reshape(frames, 3 * n_handles),
        "observation.mode": c["mode"][rows].astype(np.int64),
        "action": c["q"][nxt],
        "timestamp": (frame_index / rate).astype(np.float32),
        "frame_index": frame_index,
        "episode_index": episode_index,
        "index": np.arange(frames, dtype=np.int64),
        "task_index": np.repeat(np.array([task_of[e.task] for e in episodes], np.int64), lengths),
    }
    features = _features(s)

    def column(name: str) -> Any:
        v = values[name]
        if v.ndim == 1:
            return pa.array(v)
        flat = pa.array(np.ascontiguousarray(v, np.float32).reshape(-1))
        return pa.FixedSizeListArray.from_arrays(flat, v.shape[1])

    order = [*INDEX_COLUMNS, *(k for k in features if k not in INDEX_COLUMNS)]
    data = pa.table({name: column(name) for name in order})
    pq.write_table(data, d / DATA_PATH.format(chunk_index=0, file_index=0))

    # Episodes: index ranges, task, length, where their frames are, and their own stats.
    ep_cols: dict[str, Any] = {
        "episode_index": pa.array(np.arange(len(episodes), dtype=np.int64)),
        "tasks": pa.array([[e.task] for e in episodes], pa.list_(pa.string())),
        "length": pa.array(lengths),
        "data/chunk_index": pa.array(np.zeros(len(episodes), np.int64)),
        "data/file_index": pa.array(np.zeros(len(episodes), np.int64)),
        "dataset_from_index": pa.array(starts.astype(np.int64)),
        "dataset_to_index": pa.array((starts + lengths).astype(np.int64)),
        "meta/episodes/chunk_index": pa.array(np.zeros(len(episodes), np.int64)),
        "meta/episodes/file_index": pa.array(np.zeros(len(episodes), np.int64)),
        "flexirob/source": pa.array([e.source for e in episodes]),
        "flexirob/t_start": pa.array([float(s.t[e.lo]) for e in episodes]),
    }
    per_episode = [
        {name: _stats(values[name][a : a + n]) for name in order} for a, n in zip(starts, lengths, strict=True)
    ]
    for name in order:
        for stat in ("min", "max", "mean", "std", "count"):
            typ = pa.list_(pa.int64()) if stat == "count" else pa.list_(pa.float64())
            ep_cols[f"stats/{name}/{stat}"] = pa.array([st[name][stat] for st in per_episode], typ)
    pq.write_table(pa.table(ep_cols), d / EPISODES_PATH.format(chunk_index=0, file_index=0))

    # Tasks: the task text is the (pandas) index, as LeRobot writes it with DataFrame.to_parquet.
    tasks = pa.table({"task_index": pa.array(np.arange(len(task_names), dtype=np.int64)), "task": task_names})
    pandas_meta = {
        "index_columns": ["task"],
        "column_indexes": [],
        "columns": [
            {
                "name": "task_index",
                "field_name": "task_index",
                "pandas_type": "int64",
                "numpy_type": "int64",
                "metadata": None,
            },
            {"name": "task", "field_name": "task", "pandas_type": "unicode", "numpy_type": "object", "metadata": None},
        ],
        "creator": {"library": "pyarrow", "version": pa.__version__},
        "pandas_version": "2.2.0",
    }
    tasks = tasks.replace_schema_metadata({b"pandas": json.dumps(pandas_meta).encode()})
    pq.write_table(tasks, d / "meta" / "tasks.parquet")

    _write_json(d / "meta" / "stats.json", {name: _stats(values[name]) for name in order})
    info = {
        "codebase_version": CODEBASE_VERSION,
        "robot_type": session.robot,
        "total_episodes": len(episodes),
        "total_frames": int(frames),
        "total_tasks": len(task_names),
        "chunks_size": CHUNKS_SIZE,
        "data_files_size_in_mb": 100,
        "video_files_size_in_mb": 200,
        "fps": int(rate) if rate.is_integer() else rate,
        "splits": {"train": f"0:{len(episodes)}"},
        "data_path": DATA_PATH,
        "video_path": None,
        "features": {name: features[name] for name in order},
    }
    _write_json(d / "meta" / "info.json", info)
    report.frames, report.episodes, report.tasks = int(frames), len(episodes), task_names
    return report
