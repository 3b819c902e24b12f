"""Export to MCAP (read back with the mcap reader) and CSV, from a real recorded session."""

from __future__ import annotations

import csv

import numpy as np
import pytest
from recorded_session import record_session

from app.cli import main
from flexirob_core.persistence.export_csv import EVENT_HEADER, SAMPLE_HEADER, export_csv
from flexirob_core.persistence.export_mcap import export_mcap, time_base_ns
from flexirob_core.persistence.session import Session, save_session

mcap_reader = pytest.importorskip("mcap.reader")
mcap_protobuf = pytest.importorskip("mcap_protobuf.decoder")
mcap_ros2 = pytest.importorskip("mcap_ros2.decoder")

STREAM_TOPICS = {
    "/joint_states": "sensor_msgs/msg/JointState",
    "/tf": "foxglove.FrameTransforms",
    "/tf_static": "foxglove.FrameTransforms",
    "/hand/pose": "foxglove.PoseInFrame",
    "/elbow/pose": "foxglove.PoseInFrame",
    "/interaction/forces": "foxglove.SceneUpdate",
    "/interaction/force/hand": "foxglove.Vector3",
    "/interaction/force_series": "sensor_msgs/msg/JointState",
    "/mode": "foxglove.Log",
    "/trajectories": "foxglove.SceneUpdate",
    "/collisions": "foxglove.Log",
    "/collisions/links": "foxglove.SceneUpdate",
}
ALWAYS = {
    "/scene": "foxglove.SceneUpdate",
    "/robot": "foxglove.SceneUpdate",
    "/events": "foxglove.Log",
    "/samples": "foxglove.PointCloud",
    "/robot_description": "std_msgs/msg/String",
}


@pytest.fixture(scope="module")
def recorded():
    session, cell = record_session()
    yield session, cell
    cell.close()


def read_mcap(path):
    """{topic: (schema name, [(log_time, decoded message)])} via the mcap reader."""
    out: dict[str, tuple[str, list]] = {}
    with open(path, "rb") as f:
        reader = mcap_reader.make_reader(
            f, decoder_factories=[mcap_protobuf.DecoderFactory(), mcap_ros2.DecoderFactory()]
        )
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            out.setdefault(channel.topic, (schema.name, []))[1].append((message.log_time, decoded))
    return out


def quat_matrix(q) -> np.ndarray:
    x, y, z, w = q.x, q.y, q.z, q.w
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def test_mcap_topics_counts_times_and_transforms(recorded, tmp_path):
    session, cell = recorded
    s = session.stream
    report = export_mcap(session, tmp_path / "s.mcap")
    assert report.has_stream and not report.notes
    topics = read_mcap(tmp_path / "s.mcap")
    for topic, schema in {**STREAM_TOPICS, **ALWAYS}.items():
        assert topic in topics, topic
        assert topics[topic][0] == schema, topic
    assert {t: len(m) for t, (_, m) in topics.items()} == report.counts
    base = time_base_ns(session)
    expected_ns = [base + int(round(float(t) * 1e9)) for t in s.t]
    for topic in ("/joint_states", "/tf", "/hand/pose", "/elbow/pose"):
        assert [ns for ns, _ in topics[topic][1]] == expected_ns, topic
    # The file is in log-time order (what players stream best).
    with open(tmp_path / "s.mcap", "rb") as f:
        times = [m.log_time for _, _, m in mcap_reader.make_reader(f).iter_messages(log_time_order=False)]
    assert times == sorted(times)
    js = topics["/joint_states"][1]
    assert list(js[0][1].name) == list(s.joint_names)
    assert np.array_equal(js[-1][1].position, s.columns["q"][-1].astype(float))
    assert np.array_equal(js[-1][1].velocity, s.columns["dq"][-1].astype(float))
    assert (js[-1][1].header.stamp.sec, js[-1][1].header.stamp.nanosec) == divmod(expected_ns[-1], 1_000_000_000)
    # /tf_static: the fixed frames once; /tf: only the moving ones, every row.
    ((static_ns, static),) = topics["/tf_static"][1]
    assert static_ns == expected_ns[0]
    fixed = {t.child_frame_id: t for t in static.transforms}
    assert set(fixed) == {"lwr_link_0", "lwr_flange", "hand"}
    moving = {t.child_frame_id for t in topics["/tf"][1][0][1].transforms}
    assert moving == {f"lwr_link_{k}" for k in range(1, 8)}
    assert not moving & set(fixed)
    # Compose /tf_static + /tf from world to each frame and compare with our forward kinematics.
    robot = cell.robot
    for i in range(0, len(s), 29):
        tf = dict(fixed)
        tf.update({t.child_frame_id: t for t in topics["/tf"][1][i][1].transforms})
        assert all(
            t.timestamp.seconds * 1_000_000_000 + t.timestamp.nanos == expected_ns[i]
            for t in topics["/tf"][1][i][1].transforms
        )
        assert tf["lwr_link_0"].parent_frame_id == "world"
        q = s.columns["q"][i].astype(float)
        for frame, (p_fk, R_fk) in robot.link_poses(q).items():
            chain, f = [], frame
            while f != "world":
                chain.append(tf[f])
                f = tf[f].parent_frame_id
            R, p = np.eye(3), np.zeros(3)
            for t in reversed(chain):  # world → … → frame
                p = p + R @ np.array([t.translation.x, t.translation.y, t.translation.z])
                R = R @ quat_matrix(t.rotation)
            assert np.abs(p - p_fk).max() < 1e-6, frame
            assert np.abs(R - R_fk).max() < 1e-6, frame
        hand = tf["hand"]
        assert hand.parent_frame_id == robot.spec.ee_frame
        assert [hand.translation.x, hand.translation.y, hand.translation.z] == list(s.tool_offset)
        pose = topics["/hand/pose"][1][i][1]
        assert pose.frame_id == "world"
        assert np.allclose(
            [pose.pose.position.x, pose.pose.position.y, pose.pose.position.z], s.columns["hand_position"][i], atol=1e-7
        )
    # Forces: the full series can be rebuilt from the kept rows (a row is kept where it changes).
    k = s.handles.index("hand")
    kept = topics["/interaction/force/hand"][1]
    kept_t = np.array([ns for ns, _ in kept], float)
    kept_f = np.array([[v.x, v.y, v.z] for _, v in kept])
    full = s.columns["force"][:, k].astype(float)
    for axis in range(3):
        assert np.allclose(np.interp(np.array(expected_ns, float), kept_t, kept_f[:, axis]), full[:, axis], atol=1e-9)
    assert len(kept) < len(s)  # the still stretches are not repeated
    # ... and as one ROS 2 JointState of all handles (effort = force, N), Rerun's scalar series.
    series = topics["/interaction/force_series"][1]
    assert list(series[0][1].name) == [f"{h}.{a}" for h in s.handles for a in "xyz"]
    assert not series[0][1].position and not series[0][1].velocity
    ser_t = np.array([ns for ns, _ in series], float)
    ser_f = np.array([m.effort for _, m in series])
    flat = s.columns["force"].reshape(len(s), -1).astype(float)
    for col in range(flat.shape[1]):
        assert np.allclose(np.interp(np.array(expected_ns, float), ser_t, ser_f[:, col]), flat[:, col], atol=1e-9)
    arrows = topics["/interaction/forces"][1]
    pulled = np.linalg.norm(s.columns["force"], axis=2).max(axis=1) > 1e-6
    assert len(arrows) >= int(pulled.sum()) > 0
    assert not arrows[-1][1].entities[0].arrows  # the last update, after letting go, clears them
    # Events and collisions as logs; the trajectory drawn at its start and end.
    assert len(topics["/events"][1]) == len(s.events)
    assert any("collision: " in m.message for _, m in topics["/collisions"][1])
    assert len(topics["/trajectories"][1]) == 2
    assert topics["/samples"][1][-1][1].point_stride == 16
    assert len(topics["/samples"][1][-1][1].data) == 16 * session.sample_count


def test_robot_description_is_the_urdf_with_every_link(recorded, tmp_path):
    import xml.etree.ElementTree as ET

    session, cell = recorded
    export_mcap(session, tmp_path / "s.mcap")
    topics = read_mcap(tmp_path / "s.mcap")
    ((ns, msg),) = topics["/robot_description"][1]
    assert ns == time_base_ns(session) + int(round(session.stream.t_start * 1e9))
    urdf = ET.fromstring(msg.data)
    links = {link.get("name") for link in urdf.iter("link")}
    assert set(cell.robot.link_names) <= links
    assert msg.data == open(cell.robot.spec.urdf, encoding="utf-8").read()
    # Every link /tf and /tf_static name is one of the URDF's, so a URDF viewer finds its frames.
    tf_frames = {t.child_frame_id for _, m in topics["/tf"][1][:1] + topics["/tf_static"][1] for t in m.transforms}
    assert tf_frames - {"hand"} <= links
    assert not urdf.findall(".//mesh")  # primitives only: nothing a viewer must resolve


def test_fast_transforms_match_the_per_row_kinematics(recorded):
    from flexirob_core.persistence.export_mcap import _chain_local, _chain_local_slow, _chain_parts

    _, cell = recorded
    parts = _chain_parts(cell.robot)
    assert parts is not None and sum(p.joint is not None for p in parts) == cell.robot.nq
    q = np.random.default_rng(3).uniform(cell.robot.q_min, cell.robot.q_max, (50, cell.robot.nq))
    fast_t, fast_q = _chain_local(parts, q)
    slow_t, slow_q = _chain_local_slow(cell.robot, q)
    assert np.abs(fast_t - slow_t).max() < 1e-9
    # the same rotation: q and −q
    assert np.abs(np.abs(np.sum(fast_q * slow_q, axis=2)) - 1.0).max() < 1e-9


def test_csv_headers_and_row_counts(recorded, tmp_path):
    session, _ = recorded
    report = export_csv(session, tmp_path)
    with open(report.samples_path, newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0] == SAMPLE_HEADER and "t_s" in rows[0] and "fx_N" in rows[0]
    assert len(rows) - 1 == session.sample_count > 10
    assert float(rows[1][1]) == session.areas[0].t[0]
    with open(report.events_path, newline="") as f:
        events = list(csv.reader(f))
    assert events[0] == EVENT_HEADER and len(events) - 1 == len(session.events)


def test_version_1_session_exports_without_a_stream_and_says_so(recorded, tmp_path, capsys):
    session, _ = recorded
    v1 = Session(
        scene_name=session.scene_name, scene_text=session.scene_text, areas=session.areas, events=session.events
    )
    path = save_session(v1, tmp_path / "v1.flexirob")
    assert main(["export", str(path), "--to", "mcap", "--out", str(tmp_path / "v1.mcap")]) == 0
    assert "no stream" in capsys.readouterr().err
    topics = read_mcap(tmp_path / "v1.mcap")
    assert set(topics) == set(ALWAYS)
    assert main(["export", str(path), "--to", "csv", "--out", str(tmp_path)]) == 0
    assert "no stream" in capsys.readouterr().err
    assert (tmp_path / "samples.csv").is_file() and (tmp_path / "events.csv").is_file()


def test_csv_export_creates_its_folder_and_parents(recorded, tmp_path, capsys):
    path = save_session(recorded[0], tmp_path / "s.flexirob")
    out = tmp_path / "new" / "deeper" / "csv"
    assert not out.parent.exists()
    assert main(["export", str(path), "--to", "csv", "--out", str(out)]) == 0
    with open(out / "samples.csv", newline="") as f:
        assert len(list(csv.reader(f))) - 1 == recorded[0].sample_count
    assert (out / "events.csv").is_file()
    # A session that fails to load leaves no folder behind.
    assert main(["export", str(tmp_path / "nope.flexirob"), "--to", "csv", "--out", str(tmp_path / "never")]) == 1
    assert "no such session file" in capsys.readouterr().err
    assert not (tmp_path / "never").exists()


def test_export_cli_refuses_bad_arguments_plainly(recorded, tmp_path, capsys):
    path = save_session(recorded[0], tmp_path / "s.flexirob")
    assert main(["export", str(path), "--to", "bag", "--out", str(tmp_path / "x")]) == 1
    assert "--to must be one of mcap, csv" in capsys.readouterr().err
    a_file = tmp_path / "a_file"
    a_file.write_text("not a folder")
    assert main(["export", str(path), "--to", "csv", "--out", str(a_file)]) == 1
    assert f"--out {a_file}: is a file, not a folder" in capsys.readouterr().err
    assert main(["export", str(path), "--to", "csv", "--out", str(a_file / "sub")]) == 1
    assert f"--out {a_file / 'sub'}: the folder cannot be created" in capsys.readouterr().err
    assert a_file.read_text() == "not a folder"
    assert main(["export", str(tmp_path / "nope.flexirob"), "--out", str(tmp_path / "a.mcap")]) == 1
    assert "no such session file" in capsys.readouterr().err
