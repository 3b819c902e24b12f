"""Export a session to MCAP with Foxglove's well-known schemas, so Foxglove and Rerun open it as is.

Written with the ``foxglove-sdk`` package (Foxglove's own SDK: typed classes of every
well-known schema, protobuf-encoded under the schema names Foxglove and Rerun recognise,
``foxglove.FrameTransforms`` …, and an MCAP writer; one wheel, no Python dependencies). The
writer uses its own :class:`foxglove.Context`, so nothing is logged to a global sink.

Time: every message's log time (and its ``timestamp`` field) is ``base + t``, with ``t`` the
session's simulated clock (s) and ``base`` the session's ``created`` time (UTC, ns since the
Unix epoch; 0 if it cannot be parsed) — see :func:`time_base_ns`.

Topics (schema) — from the state stream (format version 2), one message per stream row unless
said otherwise:

==========================  ========================  =========================================
``/joint_states``           foxglove.JointStates      q (rad), q̇ (rad/s) of the 7 joints
``/tf``                     foxglove.FrameTransforms  world → link 0 → … → link 7 → flange →
                                                      ``hand`` (tool point): each link in its
                                                      parent (a serial chain), from our FK
``/hand/pose``              foxglove.PoseInFrame      end-effector pose in ``world``
``/elbow/pose``             foxglove.PoseInFrame      elbow frame pose in ``world``
``/interaction/forces``     foxglove.SceneUpdate      an arrow per pulled handle, 5 mm per N
``/interaction/force/<h>``  foxglove.Vector3          handle h's force, N (for plots)
``/mode``                   foxglove.Log              one per mode change of the stream rows
``/trajectories``           foxglove.SceneUpdate      planned path (grey) at its start; planned
                                                      + executed (green, red if it collided) at
                                                      its end
``/collisions``             foxglove.Log              a warning when a (link, obstacle) pair
                                                      starts touching, info when it stops
``/collisions/links``       foxglove.SceneUpdate      the touching links drawn red, on change
==========================  ========================  =========================================

From every session (version 1 too): ``/scene`` (foxglove.SceneUpdate, once: table, obstacles,
training and interpolation areas), ``/robot`` (foxglove.SceneUpdate, once: each link's collision
cylinder, frame-locked to its link so it moves with ``/tf``), ``/events`` (foxglove.Log: the
interaction events, mode switches and area finished/discarded, at their times) and
``/samples`` (foxglove.PointCloud: the recorded samples so far, fields x, y, z, area; at most
:data:`MAX_SAMPLE_CLOUDS` messages).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np

from flexirob_core.errors import ExportError, SceneError
from flexirob_core.persistence.session import Session
from flexirob_core.persistence.stream import StateStream

MAX_SAMPLE_CLOUDS = 600
FORCE_ARROW_M_PER_N = 0.005
AREA_COLOURS = [(0.95, 0.45, 0.1), (0.2, 0.5, 0.95), (0.2, 0.75, 0.3), (0.75, 0.3, 0.8), (0.9, 0.8, 0.2)]
WORLD = "world"
HAND_FRAME = "hand"


@dataclass
class McapExportReport:
    """What an export wrote: message counts by topic, and whether the session had a stream."""

    path: Path
    counts: dict[str, int] = field(default_factory=dict)
    has_stream: bool = False
    notes: list[str] = field(default_factory=list)

    @property
    def messages(self) -> int:
        return sum(self.counts.values())


def time_base_ns(session: Session) -> int:
    """The session's ``created`` time in ns since the Unix epoch (UTC assumed if no zone), or 0."""
    try:
        dt = datetime.fromisoformat(session.created)
    except (TypeError, ValueError):
        return 0
    if dt.tzinfo is None:
        from datetime import UTC

        dt = dt.replace(tzinfo=UTC)
    return int(round(dt.timestamp() * 1e3)) * 1_000_000  # created has ms precision


def _robot_for(session: Session, stream: StateStream | None) -> Any:
    from flexirob_core.robot.model import LWR_SPEC, RobotModel, iiwa_spec

    specs = {LWR_SPEC.name: LWR_SPEC}
    if session.robot not in specs:
        try:
            specs[iiwa_spec().name] = iiwa_spec()
        except ImportError:
            pass
    spec = specs.get(session.robot)
    if spec is None:
        raise ExportError(f"robot {session.robot!r} of the session is not known to this flexirob")
    tool = None if stream is None else np.asarray(stream.tool_offset, float)
    return RobotModel(spec, tool)


class _Writer:
    """The foxglove-sdk writer, its channels by topic, and the message counts."""

    def __init__(self, path: Path, base_ns: int) -> None:
        import foxglove

        self.fg = foxglove
        self.m = foxglove.messages
        self.base_ns = base_ns
        self.ctx = foxglove.Context()
        try:
            self.mcap = foxglove.open_mcap(str(path), allow_overwrite=True, context=self.ctx)
        except Exception as exc:  # the SDK raises its own exception types for I/O failures
            raise ExportError(f"{path}: cannot write the MCAP file ({exc})") from None
        self.channels: dict[str, Any] = {}
        self.counts: dict[str, int] = {}

    def ns(self, t: float) -> int:
        return self.base_ns + int(round(t * 1e9))

    def stamp(self, t: float) -> Any:
        ns = self.ns(t)
        return self.m.Timestamp(sec=ns // 1_000_000_000, nsec=ns % 1_000_000_000)

    def log(self, topic: str, kind: str, msg: Any, t: float) -> None:
        ch = self.channels.get(topic)
        if ch is None:
            ch = self.channels[topic] = getattr(self.fg.channels, f"{kind}Channel")(topic, context=self.ctx)
        ch.log(msg, log_time=self.ns(t))
        self.counts[topic] = self.counts.get(topic, 0) + 1

    def close(self) -> None:
        self.mcap.close()


def _vec(m: Any, v: Any) -> Any:
    return m.Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def _quat(m: Any, xyzw: Any) -> Any:
    return m.Quaternion(x=float(xyzw[0]), y=float(xyzw[1]), z=float(xyzw[2]), w=float(xyzw[3]))


def _pose(m: Any, p: Any, xyzw: Any = (0.0, 0.0, 0.0, 1.0)) -> Any:
    return m.Pose(position=_vec(m, p), orientation=_quat(m, xyzw))


def _colour(m: Any, rgb: tuple[float, float, float], a: float = 1.0) -> Any:
    return m.Color(r=rgb[0], g=rgb[1], b=rgb[2], a=a)


def _quat_of(R: np.ndarray) -> np.ndarray:
    from flexirob_core.persistence.stream import quaternion_xyzw

    return quaternion_xyzw(R)


def _arrow_quat(d: np.ndarray) -> np.ndarray:
    """Quaternion (x, y, z, w) turning +x onto the unit vector d (an arrow's direction)."""
    x = np.array([1.0, 0.0, 0.0])
    c = float(x @ d)
    if c < -1.0 + 1e-9:
        return np.array([0.0, 0.0, 1.0, 0.0])
    axis = np.cross(x, d)
    q = np.array([axis[0], axis[1], axis[2], 1.0 + c])
    return q / np.linalg.norm(q)


# ---------------------------------------------------------------------------------------------
# static content: scene and robot


def _scene_update(w: _Writer, session: Session, t0: float, notes: list[str]) -> None:
    from flexirob_core.cell.scene import scene_from_text

    m = w.m
    if not session.scene_text:
        notes.append("the session carries no scene text: no /scene")
        return
    try:
        scene = scene_from_text(session.scene_text, f"<session scene {session.scene_name}>")
    except SceneError as exc:
        notes.append(f"the session's scene cannot be read ({exc}): no /scene")
        return
    stamp = w.stamp(t0)
    entities = []

    def solid(name: str, ob: Any, rgb: tuple[float, float, float], a: float) -> Any:
        pose = _pose(m, ob.position, _quat_of(ob.rotation()))
        col = _colour(m, rgb, a)
        kw: dict[str, Any] = {}
        if ob.shape == "box":
            kw["cubes"] = [m.CubePrimitive(pose=pose, size=_vec(m, ob.size), color=col)]
        elif ob.shape == "cylinder":
            r, length = ob.size
            kw["cylinders"] = [
                m.CylinderPrimitive(
                    pose=pose, size=_vec(m, (2 * r, 2 * r, length)), bottom_scale=1, top_scale=1, color=col
                )
            ]
        else:
            d = 2 * ob.size[0]
            kw["spheres"] = [m.SpherePrimitive(pose=pose, size=_vec(m, (d, d, d)), color=col)]
        return m.SceneEntity(timestamp=stamp, frame_id=WORLD, id=name, frame_locked=True, **kw)

    entities.append(solid("table", scene.table, (0.55, 0.45, 0.35), 1.0))
    for ob in scene.obstacles:
        entities.append(solid(f"obstacle/{ob.name}", ob, (0.5, 0.5, 0.55), 0.9))
    areas = [*scene.training_areas.values(), scene.interpolation]
    for k, area in enumerate(areas):
        rgb = (0.7, 0.7, 0.7) if area is scene.interpolation else AREA_COLOURS[k % len(AREA_COLOURS)]
        cube = m.CubePrimitive(pose=_pose(m, area.center), size=_vec(m, area.size), color=_colour(m, rgb, 0.15))
        entities.append(
            m.SceneEntity(timestamp=stamp, frame_id=WORLD, id=f"area/{area.name}", frame_locked=True, cubes=[cube])
        )
    w.log("/scene", "SceneUpdate", m.SceneUpdate(entities=entities), t0)


def _robot_update(w: _Writer, robot: Any, t0: float) -> None:
    """Each link's collision cylinder (as the collision monitor sees it), locked to its link frame."""
    import pinocchio as pin

    m = w.m
    geom = pin.buildGeomFromUrdf(robot.model, str(robot.spec.urdf), pin.GeometryType.COLLISION)
    entities = []
    for k, go in enumerate(geom.geometryObjects):
        g = go.geometry
        frame = robot.model.frames[go.parentFrame].name
        pose = _pose(m, go.placement.translation, _quat_of(go.placement.rotation))
        col = _colour(m, (0.85, 0.55, 0.2), 1.0)
        kind = type(g).__name__
        kw: dict[str, Any] = {}
        if kind in ("Cylinder", "Capsule"):
            r, length = float(g.radius), 2.0 * float(g.halfLength)
            kw["cylinders"] = [
                m.CylinderPrimitive(
                    pose=pose, size=_vec(m, (2 * r, 2 * r, length)), bottom_scale=1, top_scale=1, color=col
                )
            ]
        elif kind == "Sphere":
            d = 2.0 * float(g.radius)
            kw["spheres"] = [m.SpherePrimitive(pose=pose, size=_vec(m, (d, d, d)), color=col)]
        elif kind == "Box":
            kw["cubes"] = [m.CubePrimitive(pose=pose, size=_vec(m, 2.0 * np.asarray(g.halfSide)), color=col)]
        else:
            continue  # meshes: the transforms still show the link
        entities.append(
            m.SceneEntity(timestamp=w.stamp(t0), frame_id=frame, id=f"link/{k}/{frame}", frame_locked=True, **kw)
        )
    w.log("/robot", "SceneUpdate", m.SceneUpdate(entities=entities), t0)


# ---------------------------------------------------------------------------------------------
# the timed content


def _events(w: _Writer, events: list[Any]) -> None:
    m = w.m
    for e in events:
        text = f"{e.kind}: {e.from_mode} → {e.to_mode}" if e.kind == "mode" else f"{e.kind}"
        if e.reason:
            text += f" ({e.reason})"
        msg = m.Log(timestamp=w.stamp(e.t), level=m.LogLevel.Info, message=text, name="flexirob.interaction")
        w.log("/events", "Log", msg, e.t)


def _samples(w: _Writer, session: Session) -> None:
    """Cumulative point clouds of the kept samples (x, y, z, area as float32)."""
    m = w.m
    if session.sample_count == 0:
        return
    t = np.concatenate([a.t for a in session.areas])
    x = np.concatenate([a.x for a in session.areas])
    area = np.concatenate([np.full(len(a), i, np.float32) for i, a in enumerate(session.areas)])
    order = np.argsort(t, kind="stable")
    t, x, area = t[order], x[order], area[order]
    span = float(t[-1] - t[0])
    step = max(1.0, span / MAX_SAMPLE_CLOUDS)
    times = sorted({*np.arange(float(t[0]) + step, float(t[-1]), step).tolist(), float(t[-1])})
    packed = np.zeros((len(t), 4), np.float32)
    packed[:, :3], packed[:, 3] = x, area
    F = m.PackedElementFieldNumericType.Float32
    fields = [m.PackedElementField(name=n, offset=4 * k, type=F) for k, n in enumerate(("x", "y", "z", "area"))]
    for tc in times:
        n = int(np.searchsorted(t, tc, side="right"))
        cloud = m.PointCloud(
            timestamp=w.stamp(tc),
            frame_id=WORLD,
            pose=_pose(m, (0, 0, 0)),
            point_stride=16,
            fields=fields,
            data=packed[:n].tobytes(),
        )
        w.log("/samples", "PointCloud", cloud, tc)


def _link_chain(robot: Any) -> list[tuple[str, str]]:
    """(parent, child) frames of the serial chain: world → link 0 → … → flange."""
    names = list(robot.link_names)
    return [(WORLD, names[0]), *itertools.pairwise(names)]


def _stream(w: _Writer, s: StateStream, robot: Any) -> None:
    m = w.m
    c = s.columns
    chain = _link_chain(robot)
    ee = robot.spec.ee_frame
    attach = {"hand": None, "elbow": robot.spec.elbow_frame, "wrist": robot.spec.wrist_frame}
    tool = np.asarray(s.tool_offset, float)
    prev_mode = -1
    prev_pairs: set[tuple[str, str]] = set()
    # (time, trajectory, is its end), in time order; a start sorts before its end.
    marks = sorted(
        [(tr.t_start, j, False) for j, tr in enumerate(s.trajectories)]
        + [(tr.t_end, j, True) for j, tr in enumerate(s.trajectories)]
    )
    k_traj = 0
    for i in range(len(s)):
        t = float(c["t"][i])
        stamp = w.stamp(t)
        q = c["q"][i].astype(np.float64)
        dq = c["dq"][i].astype(np.float64)
        joints = [
            m.JointState(name=n, position=float(q[k]), velocity=float(dq[k])) for k, n in enumerate(s.joint_names)
        ]
        w.log("/joint_states", "JointStates", m.JointStates(timestamp=stamp, joints=joints), t)
        poses = robot.link_poses(q)
        poses[WORLD] = (np.zeros(3), np.eye(3))
        tfs = []
        for parent, child in chain:
            pp, pR = poses[parent]
            cp, cR = poses[child]
            tfs.append(
                m.FrameTransform(
                    timestamp=stamp,
                    parent_frame_id=parent,
                    child_frame_id=child,
                    translation=_vec(m, pR.T @ (cp - pp)),
                    rotation=_quat(m, _quat_of(pR.T @ cR)),
                )
            )
        tfs.append(
            m.FrameTransform(
                timestamp=stamp,
                parent_frame_id=ee,
                child_frame_id=HAND_FRAME,
                translation=_vec(m, tool),
                rotation=_quat(m, (0.0, 0.0, 0.0, 1.0)),
            )
        )
        w.log("/tf", "FrameTransforms", m.FrameTransforms(transforms=tfs), t)
        for part in ("hand", "elbow"):
            pose = _pose(m, c[f"{part}_position"][i], c[f"{part}_orientation"][i])
            w.log(f"/{part}/pose", "PoseInFrame", m.PoseInFrame(timestamp=stamp, frame_id=WORLD, pose=pose), t)
        arrows = []
        for k, h in enumerate(s.handles):
            f = c["force"][i, k].astype(np.float64)
            w.log(f"/interaction/force/{h}", "Vector3", _vec(m, f), t)
            norm = float(np.linalg.norm(f))
            if norm < 1e-6:
                continue
            if h not in attach:  # a point grabbed on a link: where on it is not in the stream
                continue
            frame = attach[h]
            p = c["hand_position"][i] if frame is None else poses[frame][0]
            length = FORCE_ARROW_M_PER_N * norm
            arrows.append(
                m.ArrowPrimitive(
                    pose=_pose(m, p, _arrow_quat(f / norm)),
                    shaft_length=0.8 * length,
                    shaft_diameter=0.01,
                    head_length=0.2 * length,
                    head_diameter=0.025,
                    color=_colour(m, (0.9, 0.1, 0.1)),
                )
            )
        entity = m.SceneEntity(timestamp=stamp, frame_id=WORLD, id="forces", arrows=arrows)
        w.log("/interaction/forces", "SceneUpdate", m.SceneUpdate(entities=[entity]), t)
        mode = int(c["mode"][i])
        if mode != prev_mode:
            text = f"mode: {s.modes[mode]}"
            w.log("/mode", "Log", m.Log(timestamp=stamp, level=m.LogLevel.Info, message=text, name="flexirob.mode"), t)
            prev_mode = mode
        pairs = set(s.pairs_of_row(i))
        if pairs != prev_pairs:
            for a, b in sorted(pairs - prev_pairs):
                msg = m.Log(
                    timestamp=stamp,
                    level=m.LogLevel.Warning,
                    message=f"collision: {a} × {b}",
                    name="flexirob.collision",
                )
                w.log("/collisions", "Log", msg, t)
            for a, b in sorted(prev_pairs - pairs):
                msg = m.Log(
                    timestamp=stamp,
                    level=m.LogLevel.Info,
                    message=f"contact ended: {a} × {b}",
                    name="flexirob.collision",
                )
                w.log("/collisions", "Log", msg, t)
            _collision_links(w, robot, sorted({a for a, _ in pairs}), t)
            prev_pairs = pairs
        while k_traj < len(marks) and marks[k_traj][0] <= t:  # path starts and ends due by now
            _, j, ended = marks[k_traj]
            _trajectory(w, j, s.trajectories[j], t, executed=ended)
            k_traj += 1


def _collision_links(w: _Writer, robot: Any, links: list[str], t: float) -> None:
    """Replace the red link markers: a sphere at each touching link's frame origin."""
    m = w.m
    entities = [
        m.SceneEntity(
            timestamp=w.stamp(t),
            frame_id=link,
            id=f"collision/{link}",
            frame_locked=True,
            spheres=[
                m.SpherePrimitive(
                    pose=_pose(m, (0, 0, 0)), size=_vec(m, (0.14, 0.14, 0.14)), color=_colour(m, (1, 0, 0), 0.6)
                )
            ],
        )
        for link in links
    ]
    deletions = [m.SceneEntityDeletion(timestamp=w.stamp(t), type=m.SceneEntityDeletionType.All)]
    w.log("/collisions/links", "SceneUpdate", m.SceneUpdate(deletions=deletions, entities=entities), t)


def _trajectory(w: _Writer, j: int, tr: Any, t: float, executed: bool) -> None:
    m = w.m
    strip = m.LinePrimitiveLineType.LineStrip

    def line(points: np.ndarray, rgb: tuple[float, float, float]) -> Any:
        pts = [m.Point3(x=float(p[0]), y=float(p[1]), z=float(p[2])) for p in points]
        return m.LinePrimitive(
            type=strip,
            pose=_pose(m, (0, 0, 0)),
            thickness=0.004,
            scale_invariant=False,
            points=pts,
            color=_colour(m, rgb),
        )

    lines = [line(tr.planned, (0.25, 0.25, 0.3))]
    if executed and len(tr.executed) >= 2:
        lines.append(line(tr.executed, (0.9, 0.1, 0.1) if tr.collided else (0.1, 0.75, 0.2)))
    entity = m.SceneEntity(timestamp=w.stamp(t), frame_id=WORLD, id=f"trajectory/{j}", frame_locked=True, lines=lines)
    w.log("/trajectories", "SceneUpdate", m.SceneUpdate(entities=[entity]), t)


def export_mcap(session: Session, path: str | Path) -> McapExportReport:
    """Write ``session`` to ``path`` as MCAP (module docstring); return what was written.

    A session without a state stream (format version 1) gives the scene, robot, events and
    samples only; the report's ``has_stream`` is False and its notes say so. Raises
    :class:`ExportError` if the file cannot be written or the robot is unknown.
    """
    p = Path(path)
    if not p.parent.is_dir():
        raise ExportError(f"{p}: folder {p.parent} does not exist")
    stream: StateStream | None = getattr(session, "stream", None)
    report = McapExportReport(path=p, has_stream=stream is not None and len(stream) > 0)
    robot = _robot_for(session, stream)
    if not report.has_stream:
        report.notes.append(
            f"the session (format version {session.format_version}) has no state stream: only the scene, "
            "robot, events and samples are exported (no joint states, transforms or forces)"
        )
    t0 = (
        stream.t_start
        if stream is not None and len(stream)
        else min((a.t[0] for a in session.areas if len(a)), default=0.0)
    )
    w = _Writer(p, time_base_ns(session))
    try:
        _scene_update(w, session, t0, report.notes)
        _robot_update(w, robot, t0)
        _events(w, stream.events if stream is not None and report.has_stream else session.events)
        _samples(w, session)
        if stream is not None and report.has_stream:
            _stream(w, stream, robot)
    finally:
        w.close()
    report.counts = dict(w.counts)
    return report
