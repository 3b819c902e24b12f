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

==========================  ==========================  =======================================
``/joint_states``           sensor_msgs/msg/JointState  q (rad), q̇ (rad/s) of the 7 joints (ROS 2,
                            (ROS 2, CDR)                the type Rerun turns into scalar series)
``/tf``                     foxglove.FrameTransforms    each moving link in its parent (link 1 …
                                                        link 7), from our kinematics
``/tf_static``              foxglove.FrameTransforms    once: the fixed frames (world → link 0,
                                                        link 7 → flange, flange → ``hand``)
``/hand/pose``              foxglove.PoseInFrame        end-effector pose in ``world``
``/elbow/pose``             foxglove.PoseInFrame        elbow frame pose in ``world``
``/interaction/forces``     foxglove.SceneUpdate        an arrow per pulled handle, 5 mm per N,
                                                        while any pulls (one empty update after)
``/interaction/force/<h>``  foxglove.Vector3            handle h's force, N (for plots): each
                                                        row where it changes and the rows either
                                                        side (the 50 Hz series' lines exactly)
``/interaction/force_series``  sensor_msgs/msg/JointState  every handle's force as ``effort`` (N),
                            (ROS 2, CDR)                named ``hand.x`` … ``wrist.z``: Rerun's
                                                        scalar series; rows as for the Vector3s
``/mode``                   foxglove.Log                one per mode change of the stream rows
``/trajectories``           foxglove.SceneUpdate        planned path (grey) at its start; planned
                                                        + executed (green, red if it collided) at
                                                        its end
``/collisions``             foxglove.Log                a warning when a (link, obstacle) pair
                                                        starts touching, info when it stops
``/collisions/links``       foxglove.SceneUpdate        the touching links drawn red, on change
==========================  ==========================  =======================================

From every session (version 1 too): ``/robot_description`` (std_msgs/msg/String, ROS 2 CDR,
once: the robot's URDF text), ``/scene`` (foxglove.SceneUpdate, once: table, obstacles,
training and interpolation areas), ``/robot`` (foxglove.SceneUpdate, once: each link's collision
cylinder, frame-locked to its link so it moves with ``/tf``), ``/events`` (foxglove.Log: the
interaction events, mode switches and area finished/discarded, at their times) and
``/samples`` (foxglove.PointCloud: the recorded samples so far, fields x, y, z, area; at most
:data:`MAX_SAMPLE_CLOUDS` messages).

Speed: the 50 Hz topics are encoded in bulk with numpy (protobuf and CDR written here, field by
field as the schemas number them; the links' transforms from a closed form per joint, checked
against the model's kinematics) and written row by row in log-time order; the sparse typed
messages are encoded by the SDK. ``benchmarks/bench_export.py`` measures it.
"""

from __future__ import annotations

import heapq
import itertools
import math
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
    """The foxglove-sdk MCAP writer, a channel per topic, the message counts, written in time order.

    Every message goes out as encoded bytes on a :class:`foxglove.Channel` with the well-known
    schema (``SchemaClass.get_schema()``, what the SDK's typed channels register too). The
    50 Hz topics are encoded in bulk and written row by row (:meth:`log_bytes`); the sparse
    typed messages (:meth:`log`: scene, events, logs, paths, contacts) wait in a heap and are
    written when the rows reach their time, so the file is in log-time order.
    """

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
        self.pending: list[tuple[int, int, str, Any, str, bytes]] = []
        self._seq = 0

    def ns(self, t: float) -> int:
        return self.base_ns + int(round(t * 1e9))

    def stamp(self, t: float) -> Any:
        ns = self.ns(t)
        return self.m.Timestamp(sec=ns // 1_000_000_000, nsec=ns % 1_000_000_000)

    def channel(self, topic: str, schema: Any, encoding: str) -> Any:
        ch = self.channels.get(topic)
        if ch is None:
            ch = self.channels[topic] = self.fg.Channel(
                topic, schema=schema, message_encoding=encoding, context=self.ctx
            )
        return ch

    def log(self, topic: str, kind: str, msg: Any, t: float) -> None:
        """Queue a typed message (``kind``: its class name in ``foxglove.messages``) at time t."""
        schema = getattr(self.m, kind).get_schema()
        heapq.heappush(self.pending, (self.ns(t), self._seq, topic, schema, "protobuf", msg.encode()))
        self._seq += 1

    def log_bytes(self, topic: str, schema: Any, encoding: str, data: bytes, t: float, ns: int | None = None) -> None:
        """Write an encoded message now (after every queued one due by then)."""
        ns = self.ns(t) if ns is None else ns
        self.flush(ns)
        self.channel(topic, schema, encoding).log(data, log_time=ns)
        self.counts[topic] = self.counts.get(topic, 0) + 1

    def flush(self, until_ns: int | None = None) -> None:
        pending = self.pending
        while pending and (until_ns is None or pending[0][0] <= until_ns):
            ns, _, topic, schema, encoding, data = heapq.heappop(pending)
            self.channel(topic, schema, encoding).log(data, log_time=ns)
            self.counts[topic] = self.counts.get(topic, 0) + 1

    def close(self) -> None:
        try:
            self.flush()
        finally:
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
    c = float(d[0])
    if c < -1.0 + 1e-9:
        return np.array([0.0, 0.0, 1.0, 0.0])
    q = (0.0, -float(d[2]), float(d[1]), 1.0 + c)  # x × d, and 1 + x·d
    return np.asarray(q) / math.sqrt(q[1] * q[1] + q[2] * q[2] + q[3] * q[3])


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


def _robot_description(w: _Writer, robot: Any, t0: float) -> None:
    """``/robot_description``: the robot's URDF text once, as a ROS 2 ``std_msgs/msg/String``.

    The topic and type a ROS robot_state_publisher latches; Rerun loads a URDF from it and draws
    the links on the frames ``/tf`` drives, and Foxglove's 3D panel URDF layer reads it with the
    source "Topic". Our URDF has primitive geometry only (cylinders, spheres): no mesh to resolve.
    """
    text = Path(robot.spec.urdf).read_text(encoding="utf-8")
    schema = w.fg.Schema(name="std_msgs/msg/String", encoding="ros2msg", data=ROS2_STRING_SCHEMA)
    w.log_bytes("/robot_description", schema, "cdr", ros2_string_cdr(text), t0)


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


# ---------------------------------------------------------------------------------------------
# fast encoders: the 50 Hz topics are encoded here in bulk (numpy), not one typed object per field


def _varint(v: int) -> bytes:
    out = bytearray()
    while True:
        b = v & 0x7F
        v >>= 7
        if v:
            out.append(b | 0x80)
        else:
            out.append(b)
            return bytes(out)


def _ld(field_no: int, payload: bytes) -> bytes:
    """A protobuf length-delimited field (a string or a sub-message)."""
    return bytes([(field_no << 3) | 2]) + _varint(len(payload)) + payload


def _pb_timestamp(ns: int) -> bytes:
    """google.protobuf.Timestamp (seconds = 1, nanos = 2) as the field 1 of its parent message."""
    sec, nsec = divmod(ns, 1_000_000_000)
    return _ld(1, b"\x08" + _varint(sec) + b"\x10" + _varint(nsec))


def _pb_doubles(values: np.ndarray, field_base: int = 1) -> np.ndarray:
    """Rows of k doubles as protobuf fields ``field_base…`` (fixed64): an (n, 9k) uint8 array.

    Every field is written, zeros too (a proto3 reader accepts explicit defaults), so each row
    has the same length and all rows are encoded at once.
    """
    v = np.ascontiguousarray(values, dtype="<f8")
    n, k = v.shape
    out = np.empty((n, k, 9), np.uint8)
    out[:, :, 0] = [((field_base + j) << 3) | 1 for j in range(k)]
    out[:, :, 1:] = v.view(np.uint8).reshape(n, k, 8)
    return out.reshape(n, 9 * k)


def _pb_rows(parts: list[np.ndarray | bytes], n: int) -> np.ndarray:
    """Concatenate per-row byte blocks ((n, w) uint8 arrays) and constant bytes into (n, Σw)."""
    cols = [np.broadcast_to(np.frombuffer(p, np.uint8), (n, len(p))) if isinstance(p, bytes) else p for p in parts]
    return np.ascontiguousarray(np.concatenate(cols, axis=1))


def _stamped_rows(stamps: list[bytes], pieces: list[tuple[bytes, np.ndarray]]) -> list[bytes]:
    """Per row i: the concatenation over pieces (tag, rest) of ``tag, len, stamps[i], rest[i]``.

    Each piece is a length-delimited sub-message that starts with the row's timestamp field
    (whose varint length varies) and ends with fixed-length bytes ``rest`` ((n, w) uint8). Rows
    are grouped by the timestamp's length so each group is assembled by numpy at once.
    """
    n = len(stamps)
    lengths = np.fromiter((len(b) for b in stamps), np.int64, n)
    out: list[bytes] = [b""] * n
    for L in np.unique(lengths):
        idx = np.flatnonzero(lengths == L)
        ts = np.frombuffer(b"".join(stamps[i] for i in idx), np.uint8).reshape(len(idx), int(L))
        parts: list[np.ndarray | bytes] = []
        for tag, rest in pieces:
            parts += [tag + _varint(int(L) + rest.shape[1]), ts, rest[idx]]
        rows = _pb_rows(parts, len(idx))
        flat = rows.tobytes()
        w = rows.shape[1]
        for j, i in enumerate(idx):
            out[i] = flat[j * w : (j + 1) * w]
    return out


def _cdr_string(buf: bytearray, text: str) -> None:
    while (len(buf) - 4) % 4:
        buf.append(0)
    data = text.encode() + b"\x00"
    buf += len(data).to_bytes(4, "little") + data


def _cdr_array_header(buf: bytearray, count: int, align: int) -> int:
    """Append a sequence length (uint32) and pad to ``align``; return the offset of the first element.

    An empty sequence gets no padding: CDR aligns an element, and there is none.
    """
    while (len(buf) - 4) % 4:
        buf.append(0)
    buf += count.to_bytes(4, "little")
    while count and (len(buf) - 4) % align:
        buf.append(0)
    return len(buf)


ROS2_STRING_SCHEMA = b"string data"
ROS2_JOINT_STATE_SCHEMA = b"""std_msgs/Header header
string[] name
float64[] position
float64[] velocity
float64[] effort
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
"""


def ros2_string_cdr(text: str) -> bytes:
    """A ROS 2 ``std_msgs/msg/String`` in CDR (little-endian, the encapsulation header first)."""
    buf = bytearray(b"\x00\x01\x00\x00")
    _cdr_string(buf, text)
    return bytes(buf)


def _joint_state_rows(
    names: tuple[str, ...],
    ns: np.ndarray,
    position: np.ndarray | None,
    velocity: np.ndarray | None,
    effort: np.ndarray | None = None,
) -> list[bytes]:
    """ROS 2 ``sensor_msgs/msg/JointState`` messages in CDR, one per row of ``ns``.

    ``position``, ``velocity``, ``effort``: (n, len(names)) arrays or None (an empty sequence).
    Every row has the same layout, so all are written into one (n, L) byte array at once.
    """
    k = len(names)
    buf = bytearray(b"\x00\x01\x00\x00")
    buf += bytes(8)  # header.stamp: sec (int32), nanosec (uint32), filled in per row
    _cdr_string(buf, "")  # header.frame_id
    while (len(buf) - 4) % 4:
        buf.append(0)
    buf += k.to_bytes(4, "little")
    for name in names:
        _cdr_string(buf, name)
    at: list[tuple[int, np.ndarray]] = []
    for values in (position, velocity, effort):
        count = 0 if values is None else k
        offset = _cdr_array_header(buf, count, 8)
        buf += bytes(8 * count)
        if values is not None:
            at.append((offset, values))
    n = len(ns)
    rows = np.tile(np.frombuffer(bytes(buf), np.uint8), (n, 1))
    sec, nsec = np.divmod(ns, 1_000_000_000)
    stamp = np.empty((n, 2), "<u4")
    stamp[:, 0] = sec.astype("<i4").view("<u4")
    stamp[:, 1] = nsec
    rows[:, 4:12] = stamp.view(np.uint8).reshape(n, 8)
    for offset, values in at:
        rows[:, offset : offset + 8 * k] = np.ascontiguousarray(values, "<f8").view(np.uint8).reshape(n, 8 * k)
    return _split_rows(rows)


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton products of (…, 4) quaternions (x, y, z, w)."""
    ax, ay, az, aw = np.moveaxis(a, -1, 0)
    bx, by, bz, bw = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ],
        axis=-1,
    )


@dataclass
class _ChainPart:
    parent: str
    child: str
    translation: np.ndarray  # child origin in the parent frame, m (constant for a revolute joint)
    rotation0: np.ndarray  # child orientation in the parent at q = 0, (x, y, z, w)
    joint: int | None = None  # index into q of the joint between them (None: fixed)
    axis: np.ndarray | None = None  # its axis in the child frame


def _chain_parts(robot: Any) -> list[_ChainPart] | None:
    """Each link in its parent as a constant part and one revolute joint, or None if that fails.

    Found numerically (the local transform at q = 0, and how it turns when one joint moves) and
    checked against the model's forward kinematics at a random posture; a robot that does not
    fit (a prismatic joint, a link frame off its joint) gets None and per-row kinematics.
    """
    nq = robot.nq

    def local(q: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        poses = robot.link_poses(q)
        poses[WORLD] = (np.zeros(3), np.eye(3))
        return {
            c: (pR.T @ (poses[c][0] - pp), pR.T @ poses[c][1]) for (p, c) in _link_chain(robot) for pp, pR in [poses[p]]
        }

    zero = local(np.zeros(nq))
    parts = []
    for parent, child in _link_chain(robot):
        p0, R0 = zero[child]
        part = _ChainPart(parent, child, p0, _quat_of(R0))
        for j in range(nq):
            dq = np.zeros(nq)
            dq[j] = 0.5
            p1, R1 = local(dq)[child]
            rel = R0.T @ R1
            if np.abs(rel - np.eye(3)).max() > 1e-9:
                if part.joint is not None or np.abs(p1 - p0).max() > 1e-9:
                    return None
                w = np.array([rel[2, 1] - rel[1, 2], rel[0, 2] - rel[2, 0], rel[1, 0] - rel[0, 1]])
                part.joint, part.axis = j, w / np.linalg.norm(w)
        parts.append(part)
    q = np.random.default_rng(0).uniform(-1.0, 1.0, nq)
    check = local(q)
    trans, quat = _chain_local(parts, q[None, :])
    for k, part in enumerate(parts):
        R = _quat_matrix(quat[0, k])
        if np.abs(trans[0, k] - check[part.child][0]).max() > 1e-9 or np.abs(R - check[part.child][1]).max() > 1e-9:
            return None
    return parts


def _quat_matrix(xyzw: np.ndarray) -> np.ndarray:
    x, y, z, w = xyzw
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def _chain_local(parts: list[_ChainPart], q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Translations (n, K, 3) and rotations (n, K, 4) of each part at the postures q (n, nq)."""
    n, K = len(q), len(parts)
    trans = np.empty((n, K, 3))
    quat = np.empty((n, K, 4))
    for k, part in enumerate(parts):
        trans[:, k] = part.translation
        if part.joint is None or part.axis is None:
            quat[:, k] = part.rotation0
            continue
        half = 0.5 * q[:, part.joint]
        turn = np.concatenate([np.sin(half)[:, None] * part.axis, np.cos(half)[:, None]], axis=1)
        quat[:, k] = _quat_mul(np.broadcast_to(part.rotation0, turn.shape), turn)
    return trans, quat


def _chain_local_slow(robot: Any, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The same from the model's forward kinematics row by row (robots :func:`_chain_parts` cannot split)."""
    chain = _link_chain(robot)
    trans = np.empty((len(q), len(chain), 3))
    quat = np.empty((len(q), len(chain), 4))
    for i in range(len(q)):
        poses = robot.link_poses(q[i])
        poses[WORLD] = (np.zeros(3), np.eye(3))
        for k, (parent, child) in enumerate(chain):
            pp, pR = poses[parent]
            cp, cR = poses[child]
            trans[i, k] = pR.T @ (cp - pp)
            quat[i, k] = _quat_of(pR.T @ cR)
    return trans, quat


def _frame_transform_bytes(stamp: bytes, parent: str, child: str, trans: bytes, rot: bytes) -> bytes:
    """foxglove.FrameTransform: timestamp 1, parent 2, child 3, translation 4, rotation 5."""
    return stamp + _ld(2, parent.encode()) + _ld(3, child.encode()) + _ld(4, trans) + _ld(5, rot)


def _tf_static(w: _Writer, robot: Any, tool: np.ndarray, parts: list[_ChainPart] | None, t0: float) -> set[str]:
    """The fixed frames once, on ``/tf_static``; returns the child frames it holds."""
    stamp = _pb_timestamp(w.ns(t0))
    fixed: list[tuple[str, str, np.ndarray, np.ndarray]] = []
    if parts is not None:
        fixed = [(p.parent, p.child, p.translation, p.rotation0) for p in parts if p.joint is None]
    fixed.append((robot.spec.ee_frame, HAND_FRAME, tool, np.array([0.0, 0.0, 0.0, 1.0])))
    body = b"".join(
        _ld(
            1,
            _frame_transform_bytes(
                stamp, parent, child, _pb_doubles(p[None, :]).tobytes(), _pb_doubles(r[None, :]).tobytes()
            ),
        )
        for parent, child, p, r in fixed
    )
    w.log_bytes("/tf_static", w.m.FrameTransforms.get_schema(), "protobuf", body, t0)
    return {child for _, child, _, _ in fixed}


def _stream(w: _Writer, s: StateStream, robot: Any, t0: float) -> None:
    m = w.m
    c = s.columns
    n = len(s)
    t = np.asarray(c["t"], np.float64)
    ns = w.base_ns + np.round(t * 1e9).astype(np.int64)
    tool = np.asarray(s.tool_offset, float)
    q = c["q"].astype(np.float64)
    # Fixed frames once on /tf_static; /tf carries the joints' frames at the stream rate.
    parts = _chain_parts(robot)
    static = _tf_static(w, robot, tool, parts, t0)
    if parts is not None:
        trans, quat = _chain_local(parts, q)
    else:
        trans, quat = _chain_local_slow(robot, q)
    chain = _link_chain(robot)
    moving = [k for k, (_, child) in enumerate(chain) if child not in static]
    # The sparse topics wait in the writer's heap; the rows below write them in time order.
    _force_arrows(w, s, robot, q, t)
    _timed_changes(w, s, robot, t)
    stamps = [_pb_timestamp(int(v)) for v in ns]
    # /tf: foxglove.FrameTransforms, a FrameTransform (field 1) per moving link: timestamp 1,
    # parent 2, child 3, translation 4 (Vector3), rotation 5 (Quaternion).
    pieces = []
    for k in moving:
        head = _ld(2, chain[k][0].encode()) + _ld(3, chain[k][1].encode())
        tr, rot = _pb_doubles(trans[:, k]), _pb_doubles(quat[:, k])
        rest = _pb_rows([head, bytes([0x22, tr.shape[1]]), tr, bytes([0x2A, rot.shape[1]]), rot], n)
        pieces.append((b"\x0a", rest))
    tf = _stamped_rows(stamps, pieces)
    # Joint states: ROS 2 sensor_msgs/msg/JointState (Foxglove plots it, Rerun turns it into scalar series).
    js_schema = w.fg.Schema(name="sensor_msgs/msg/JointState", encoding="ros2msg", data=ROS2_JOINT_STATE_SCHEMA)
    js = _joint_state_rows(tuple(s.joint_names), ns, q, c["dq"].astype(np.float64))
    # Hand and elbow poses: foxglove.PoseInFrame (timestamp 1, frame_id 2, pose 3 = position 1, orientation 2).
    world = _ld(2, WORLD.encode())
    poses = {}
    for part in ("hand", "elbow"):
        pos = _pb_doubles(c[f"{part}_position"].astype(np.float64))
        ori = _pb_doubles(c[f"{part}_orientation"].astype(np.float64))
        pose = _pb_rows(
            [
                world,
                bytes([0x1A, 4 + pos.shape[1] + ori.shape[1]]),
                bytes([0x0A, pos.shape[1]]),
                pos,
                bytes([0x12, ori.shape[1]]),
                ori,
            ],
            n,
        )
        poses[f"/{part}/pose"] = [st + r for st, r in zip(stamps, _split_rows(pose), strict=True)]
    # Each handle's force as foxglove.Vector3 (x 1, y 2, z 3), for plots: every row where it
    # changes and the rows either side, so a plot's lines are those of the full 50 Hz series.
    force = c["force"].astype(np.float64)
    forces = []
    for k, h in enumerate(s.handles):
        f = force[:, k]
        moved = np.r_[True, (f[1:] != f[:-1]).any(axis=1)]
        keep = moved | np.r_[moved[1:], True]
        forces.append((f"/interaction/force/{h}", keep, _split_rows(_pb_doubles(f))))
    # All handles' forces as one ROS 2 JointState (names hand.x … wrist.z, effort = force, N):
    # the type Rerun turns into scalar series (it does not plot a Foxglove Vector3), on the rows
    # where any handle's force changes and the rows either side.
    any_keep = np.logical_or.reduce([keep for _, keep, _ in forces]) if forces else np.zeros(n, bool)
    force_names = tuple(f"{h}.{a}" for h in s.handles for a in "xyz")
    sel = np.flatnonzero(any_keep)
    series_rows = _joint_state_rows(force_names, ns[sel], None, None, force[sel].reshape(len(sel), -1))
    series: list[bytes] = [b""] * n
    for j, row in enumerate(sel.tolist()):
        series[row] = series_rows[j]
    forces.append(("/interaction/force_series", any_keep, series))
    tf_schema, pose_schema, vec_schema = (
        m.FrameTransforms.get_schema(),
        m.PoseInFrame.get_schema(),
        m.Vector3.get_schema(),
    )
    # One row at a time, in time order; the SDK's native log call directly (this loop is the export's cost).
    rows: list[tuple[str, Any, str, list[bytes], np.ndarray | None]] = [
        ("/tf", tf_schema, "protobuf", tf, None),
        ("/joint_states", js_schema, "cdr", js, None),
        *((topic, pose_schema, "protobuf", r, None) for topic, r in poses.items()),
        *(
            (topic, js_schema if topic == "/interaction/force_series" else vec_schema, enc, r, keep)
            for topic, keep, r in forces
            for enc in ["cdr" if topic == "/interaction/force_series" else "protobuf"]
        ),
    ]
    every = [(w.channel(topic, schema, enc).base.log, data) for topic, schema, enc, data, keep in rows if keep is None]
    some = [
        (w.channel(topic, schema, enc).base.log, data, keep)
        for topic, schema, enc, data, keep in rows
        if keep is not None
    ]
    pending = w.pending
    for i in range(n):
        ni = int(ns[i])
        if pending and pending[0][0] <= ni:
            w.flush(ni)
        for log, data in every:
            log(data[i], ni, None)
        for log, data, keep in some:
            if keep[i]:
                log(data[i], ni, None)
    for topic, _, _, _, keep in rows:
        w.counts[topic] = w.counts.get(topic, 0) + (n if keep is None else int(keep.sum()))


def _split_rows(rows: np.ndarray) -> list[bytes]:
    flat = rows.tobytes()
    w = rows.shape[1]
    return [flat[j * w : (j + 1) * w] for j in range(rows.shape[0])]


def _force_arrows(w: _Writer, s: StateStream, robot: Any, q: np.ndarray, t: np.ndarray) -> None:
    """``/interaction/forces``: the arrows whenever a handle pulls, and one empty update when all let go."""
    m = w.m
    c = s.columns
    attach = {"hand": None, "elbow": robot.spec.elbow_frame, "wrist": robot.spec.wrist_frame}
    force = c["force"].astype(np.float64)
    norms = np.linalg.norm(force, axis=2)
    drawn = [k for k, h in enumerate(s.handles) if h in attach]  # a point grabbed on a link: not in the stream
    pulling = (norms[:, drawn] >= 1e-6).any(axis=1) if drawn else np.zeros(len(s), bool)
    was = False
    for i in range(len(s)):
        if not pulling[i] and not was:
            continue
        was = bool(pulling[i])
        ti = float(t[i])
        arrows = []
        wrist = "wrist" in s.handles and norms[i, s.handles.index("wrist")] >= 1e-6
        poses = robot.link_poses(q[i]) if wrist else {}
        for k in drawn:
            norm = float(norms[i, k])
            if norm < 1e-6:
                continue
            f = force[i, k]
            frame = attach[s.handles[k]]
            if frame is None:
                p = c["hand_position"][i]
            elif frame == robot.spec.elbow_frame:
                p = c["elbow_position"][i]  # the stream's elbow is that frame's origin
            else:
                p = poses[frame][0]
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
        entity = m.SceneEntity(timestamp=w.stamp(ti), frame_id=WORLD, id="forces", arrows=arrows)
        w.log("/interaction/forces", "SceneUpdate", m.SceneUpdate(entities=[entity]), ti)


def _timed_changes(w: _Writer, s: StateStream, robot: Any, t: np.ndarray) -> None:
    """Mode changes, contacts starting and ending, and path starts and ends, at their rows' times."""
    m = w.m
    c = s.columns
    mode = c["mode"]
    changes = np.flatnonzero(np.r_[True, mode[1:] != mode[:-1]]) if len(s) else np.zeros(0, int)
    for i in changes:
        ti = float(t[i])
        text = f"mode: {s.modes[int(mode[i])]}"
        w.log(
            "/mode", "Log", m.Log(timestamp=w.stamp(ti), level=m.LogLevel.Info, message=text, name="flexirob.mode"), ti
        )
    # Rows where the set of touching pairs changes: the rows with contacts and the row after each.
    rows = np.unique(s.collision_row)
    check = np.unique(np.r_[rows, rows + 1])
    check = check[check < len(s)]
    prev_pairs: set[tuple[str, str]] = set()
    for i in check:
        pairs = set(s.pairs_of_row(int(i)))
        if pairs == prev_pairs:
            continue
        ti = float(t[i])
        for a, b in sorted(pairs - prev_pairs):
            msg = m.Log(
                timestamp=w.stamp(ti),
                level=m.LogLevel.Warning,
                message=f"collision: {a} × {b}",
                name="flexirob.collision",
            )
            w.log("/collisions", "Log", msg, ti)
        for a, b in sorted(prev_pairs - pairs):
            msg = m.Log(
                timestamp=w.stamp(ti),
                level=m.LogLevel.Info,
                message=f"contact ended: {a} × {b}",
                name="flexirob.collision",
            )
            w.log("/collisions", "Log", msg, ti)
        _collision_links(w, robot, sorted({a for a, _ in pairs}), ti)
        prev_pairs = pairs
    # A path is drawn at the first row at or after its start, and again at its end.
    marks = sorted(
        [(tr.t_start, j, False) for j, tr in enumerate(s.trajectories)]
        + [(tr.t_end, j, True) for j, tr in enumerate(s.trajectories)]
    )
    for t_mark, j, ended in marks:
        i = int(np.searchsorted(t, t_mark - 1e-12))
        if i >= len(s):
            continue
        _trajectory(w, j, s.trajectories[j], float(t[i]), executed=ended)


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
        _robot_description(w, robot, t0)
        if stream is not None and report.has_stream:
            _stream(w, stream, robot, t0)
    finally:
        w.close()
    report.counts = dict(w.counts)
    return report
