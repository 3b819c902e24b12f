"""The drawing pad's geometry and its one set of settings (plane, offset, speed).

Planes. A drawing plane is one of two kinds, each with plane coordinates (a, b) in metres and a
depth d along its normal, so a world point is p = a·û + b·v̂ + d·n̂:

* ``vertical``   — û = −y (the user's right), v̂ = +z (up), n̂ = +x: depth = distance in front of
  the robot (the user stands behind the robot looking along +x; "left" = +y, SPEC/architecture);
* ``horizontal`` — û = −y, v̂ = +x (away from the user), n̂ = +z: depth = height above the table.

Each kind has a fixed *window* (the [0, 1]² of the pad's strokes): the square of the arm's reach
(``LWR_REACH − REACH_MARGIN`` around the shoulder), cut at the table (vertical) or behind the
base (horizontal). The *view* is the part of it worth showing first: the areas, obstacles and
robot base with a margin. The reachable extent of a plane at depth d is the disc section of the
reach sphere, radius r = √(R² − (d − d_shoulder)²).

Settings. :class:`DrawingSettings` is the server's single source of truth for the plane kind,
each kind's offset (depth) and the speed, shared by every pad and the 3D panel. Limits:

* speed: ``SPEED_MIN``–``SPEED_MAX`` m/s (0.01–0.5, what the executor is run with);
* offset: from ``OFFSET_MIN`` (vertical: 0.10 m in front of the base; horizontal: 0.05 m above
  the table) to the depth where the reach disc's radius falls to ``MIN_DISC_RADIUS`` (0.10 m).

Strokes. :func:`parse_points` checks a pad's points (count, type, finite, inside the window) and
:func:`stroke_task_path` turns them into the executed path (from the hand, arc-length resampled)
under the bounds ``MAX_STROKE_POINTS``, ``MAX_PATH_LENGTH`` and ``MAX_PATH_DURATION``, checked
before anything is resampled.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass

import numpy as np

from flexirob_core.cell.scene import LWR_REACH, LWR_SHOULDER, Scene
from flexirob_core.errors import AppError
from flexirob_core.execution.preview import Previewer, PreviewResult
from flexirob_core.execution.trajectory import DrawingPlane, resample_by_arc_length
from flexirob_core.execution.trajectory import Path as TaskPath

SPEED_MIN, SPEED_MAX, SPEED_DEFAULT = 0.01, 0.5, 0.10  # m/s
REACH_MARGIN = 0.02  # m, as check_reachable: the reach used is LWR_REACH − margin
MIN_DISC_RADIUS = 0.10  # m: the deepest offset leaves a reach disc at least this wide
OFFSET_MIN = {"vertical": 0.10, "horizontal": 0.05}  # m
VIEW_MARGIN = 0.08  # m around the areas/obstacles/base in the pad's first view
STROKE_SPACING = 0.005  # m between resampled path points
MAX_STROKE_POINTS = 5_000  # per request (a pen at 240 Hz for 20 s)
MAX_SEGMENTS = 50  # strokes joined into one path
MAX_PATH_LENGTH = 5.0  # m, the executed path (approach + stroke)
MAX_PATH_DURATION = 120.0  # s, at the chosen speed (T = 1.875 L / v)
BASE_RADIUS = 0.07  # m, the LWR base drawn on the pad

#: Plane kinds: (û, v̂, n̂) world unit axes, and the names of their directions on the pad.
KINDS: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] = {
    "vertical": (np.array([0.0, -1.0, 0.0]), np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])),
    "horizontal": (np.array([0.0, -1.0, 0.0]), np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])),
}
LABELS = {
    "vertical": {"left": "robot's left (+y)", "right": "robot's right (−y)", "up": "up (+z)", "down": "table"},
    "horizontal": {"left": "robot's left (+y)", "right": "robot's right (−y)", "up": "far (+x)", "down": "robot"},
}
DEPTH_NAME = {"vertical": "distance in front of the robot (x)", "horizontal": "height above the table (z)"}


def _reach() -> float:
    return float(LWR_REACH - REACH_MARGIN)


@dataclass(frozen=True)
class PlaneFrame:
    """One plane kind in one scene: window (a0, a1, b0, b1) m, view, offset range, default."""

    kind: str
    window: tuple[float, float, float, float]
    view: tuple[float, float, float, float]
    offset_range: tuple[float, float]
    default_offset: float

    @property
    def axes(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return KINDS[self.kind]

    def to_plane(self, p: np.ndarray) -> np.ndarray:
        """World points (n, 3) → (a, b, d) (n, 3)."""
        u, v, n = self.axes
        return np.asarray(p, float) @ np.column_stack([u, v, n])

    def drawing_plane(self, offset: float) -> DrawingPlane:
        """The :class:`DrawingPlane` whose [0, 1]² is this window at depth ``offset``."""
        a0, a1, b0, b1 = self.window
        u, v, n = self.axes
        origin = 0.5 * (a0 + a1) * u + 0.5 * (b0 + b1) * v + offset * n
        return DrawingPlane(tuple(origin.tolist()), tuple(u), tuple(v), a1 - a0, b1 - b0, name=self.kind)

    def reach_disc(self, offset: float) -> tuple[float, float, float]:
        """(a, b, r) of the reach sphere's section at depth ``offset`` (r = 0 if none)."""
        s = self.to_plane(LWR_SHOULDER[None, :])[0]
        d = offset - s[2]
        r2 = _reach() ** 2 - d * d
        return float(s[0]), float(s[1]), float(math.sqrt(r2)) if r2 > 0 else 0.0


def plane_frames(scene: Scene) -> dict[str, PlaneFrame]:
    """Both plane kinds for ``scene`` (module docstring)."""
    boxes = [*scene.training_areas.values(), scene.interpolation]
    lo = np.min([b.min for b in boxes], axis=0)
    hi = np.max([b.max for b in boxes], axis=0)
    centre = 0.5 * (lo + hi)
    frames = {}
    for kind in KINDS:
        frame0 = PlaneFrame(kind, (0, 1, 0, 1), (0, 1, 0, 1), (0, 1), 0)
        s = frame0.to_plane(LWR_SHOULDER[None, :])[0]
        r = _reach()
        below = -0.05 if kind == "vertical" else -0.25  # a strip of table / behind the base
        window = (s[0] - r, s[0] + r, max(s[1] - r, below), s[1] + r)
        pts = [frame0.to_plane(np.array([b.min, b.max])) for b in boxes]
        pts += [frame0.to_plane(_vertices(o)) for o in scene.obstacles]
        pts.append(frame0.to_plane(np.array([[0, BASE_RADIUS, 0.0], [0, -BASE_RADIUS, LWR_SHOULDER[2]]])))
        ab = np.vstack(pts)[:, :2]
        vlo, vhi = ab.min(axis=0) - VIEW_MARGIN, ab.max(axis=0) + VIEW_MARGIN
        view = (
            max(vlo[0], window[0]),
            min(vhi[0], window[1]),
            max(vlo[1], window[2]),
            min(vhi[1], window[3]),
        )
        depth_s = s[2]
        hi_off = depth_s + math.sqrt(r * r - MIN_DISC_RADIUS**2)
        rng = (float(OFFSET_MIN[kind]), round(float(hi_off), 3))
        default = float(np.clip(frame0.to_plane(centre[None, :])[0, 2], *rng))
        frames[kind] = PlaneFrame(kind, tuple(map(float, window)), tuple(map(float, view)), rng, round(default, 3))
    return frames


# ----------------------------------------------------------------------------------------------
# settings
class DrawingSettings:
    """Plane kind, per-kind offset (m) and speed (m/s): one object per server (module docstring).

    Thread-safe; ``version`` grows with every change, so pads and panels can tell theirs is
    stale. :meth:`bind` attaches a scene (a new scene resets the offsets to its defaults)."""

    def __init__(self, scene: Scene | None = None) -> None:
        self._lock = threading.Lock()
        self.version = 0
        self.plane = "vertical"
        self.speed = SPEED_DEFAULT
        self.offsets: dict[str, float] = {}
        self.frames: dict[str, PlaneFrame] = {}
        self._scene: Scene | None = None
        if scene is not None:
            self.bind(scene)

    def bind(self, scene: Scene) -> None:
        """Use ``scene``'s geometry; a different scene object resets the offsets."""
        with self._lock:
            if scene is self._scene:
                return
            self._scene = scene
            self.frames = plane_frames(scene)
            self.offsets = {k: f.default_offset for k, f in self.frames.items()}
            self.version += 1

    @property
    def scene(self) -> Scene | None:
        return self._scene

    def update(self, plane: object = None, offset: object = None, speed: object = None) -> dict:
        """Change any of the three (None = keep); raise :class:`AppError` naming a bad value,
        changing nothing. ``offset`` applies to the plane kind after the change."""
        with self._lock:
            kind = self.plane if plane is None else plane
            if kind not in KINDS:
                raise AppError(f"unknown drawing plane {kind!r} (planes: {', '.join(KINDS)})")
            new_offset = self.offsets.get(kind, 0.0)
            if offset is not None:
                lo, hi = self.frames[kind].offset_range
                off = _number("offset", offset)
                if not lo <= off <= hi:
                    raise AppError(f"offset of the {kind} plane must be between {lo:.2f} and {hi:.2f} m, got {off}")
                new_offset = off
            new_speed = self.speed
            if speed is not None:
                new_speed = _number("speed", speed)
                if not SPEED_MIN <= new_speed <= SPEED_MAX:
                    raise AppError(f"speed must be between {SPEED_MIN} and {SPEED_MAX} m/s, got {new_speed}")
            changed = (kind, new_offset, new_speed) != (self.plane, self.offsets.get(kind), self.speed)
            self.plane, self.speed = str(kind), new_speed
            self.offsets[kind] = new_offset
            if changed:
                self.version += 1
        return self.to_json()

    def drawing_plane(self, kind: str | None = None) -> DrawingPlane:
        with self._lock:
            k = self.plane if kind is None else kind
            return self.frames[k].drawing_plane(self.offsets[k])

    def planes(self) -> dict[str, DrawingPlane]:
        """Every kind's :class:`DrawingPlane` at its current offset (what the 3D view shows)."""
        with self._lock:
            return {k: f.drawing_plane(self.offsets[k]) for k, f in self.frames.items()}

    def display_planes(self) -> dict[str, DrawingPlane]:
        """Every kind's *view* rectangle at its current offset: what the 3D view outlines (the
        part of the plane the pad shows first; the drawable window is the reach square)."""
        with self._lock:
            out = {}
            for k, f in self.frames.items():
                a0, a1, b0, b1 = f.view
                u, v, n = f.axes
                origin = 0.5 * (a0 + a1) * u + 0.5 * (b0 + b1) * v + self.offsets[k] * n
                out[k] = DrawingPlane(tuple(origin.tolist()), tuple(u), tuple(v), a1 - a0, b1 - b0, name=k)
            return out

    def to_json(self) -> dict:
        with self._lock:
            return {
                "version": self.version,
                "plane": self.plane,
                "offset": self.offsets.get(self.plane),
                "speed": self.speed,
                "offsets": dict(self.offsets),
                "limits": {
                    "speed": [SPEED_MIN, SPEED_MAX],
                    "offset": {k: list(f.offset_range) for k, f in self.frames.items()},
                    "stroke_points": MAX_STROKE_POINTS,
                    "path_length_m": MAX_PATH_LENGTH,
                    "path_duration_s": MAX_PATH_DURATION,
                },
                "depth_name": DEPTH_NAME[self.plane],
            }


def _number(what: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise AppError(f"{what} must be a number, got {value!r:.40}")
    x = float(value)
    if not math.isfinite(x):
        raise AppError(f"{what} must be a finite number, got {x}")
    return x


# ----------------------------------------------------------------------------------------------
# what the pad draws
def _vertices(ob) -> np.ndarray:
    """World vertices of an obstacle's convex hull (a cylinder as a 24-gon prism, a sphere as
    a ring of points: its section and silhouette are handled as circles)."""
    R, c = np.asarray(ob.rotation(), float), np.asarray(ob.position, float)
    if ob.shape == "box":
        h = 0.5 * np.asarray(ob.size, float)
        local = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float) * h
    elif ob.shape == "cylinder":
        r, length = ob.size
        ang = np.linspace(0, 2 * np.pi, 24, endpoint=False)
        ring = np.column_stack([r * np.cos(ang), r * np.sin(ang)])
        local = np.vstack([np.column_stack([ring, np.full(24, z)]) for z in (-length / 2, length / 2)])
    else:  # sphere: the axis-aligned octahedron's 6 points bound its extent
        r = ob.size[0]
        local = np.vstack([np.eye(3) * r, -np.eye(3) * r])
    return c + local @ R.T


def _hull(pts: np.ndarray) -> np.ndarray:
    """2D convex hull (Andrew's monotone chain), counter-clockwise, no repeated end point."""
    p = np.unique(np.round(np.asarray(pts, float), 9), axis=0)
    if len(p) < 3:
        return p

    def half(points):
        out: list = []
        for q in points:
            while len(out) >= 2 and _turn(out[-2], out[-1], q) <= 0:
                out.pop()
            out.append(q)
        return out

    lower, upper = half(p), half(p[::-1])
    return np.array(lower[:-1] + upper[:-1])


def _turn(o: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """z of (a − o) × (b − o): > 0 for a left turn o → a → b."""
    return float((a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]))


def _circle(a: float, b: float, r: float, n: int = 48) -> np.ndarray:
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.column_stack([a + r * np.cos(t), b + r * np.sin(t)])


def _section_and_silhouette(frame: PlaneFrame, offset: float, ob) -> tuple[np.ndarray | None, np.ndarray]:
    """The obstacle's section by the plane at ``offset`` (None if it misses) and its
    silhouette (orthogonal projection along n̂), both as (a, b) polygons in m.

    Section of a convex body = hull of the points where segments between its vertices on
    opposite sides cross the plane (the edges are among those segments; the others lie inside)."""
    if ob.shape == "sphere":
        c = frame.to_plane(np.asarray(ob.position, float)[None, :])[0]
        r = ob.size[0]
        d = offset - c[2]
        sec = _circle(c[0], c[1], math.sqrt(r * r - d * d)) if abs(d) < r else None
        return sec, _circle(c[0], c[1], r)
    abd = frame.to_plane(_vertices(ob))
    sil = _hull(abd[:, :2])
    side = abd[:, 2] - offset
    i, j = np.nonzero((side[:, None] < 0) & (side[None, :] >= 0))
    if len(i) == 0:
        return None, sil
    t = side[i] / (side[i] - side[j])
    cross = abd[i, :2] + t[:, None] * (abd[j, :2] - abd[i, :2])
    sec = _hull(cross)
    return (sec if len(sec) >= 3 else None), sil


def _box_polys(frame: PlaneFrame, offset: float, lo: np.ndarray, hi: np.ndarray) -> tuple[list | None, list]:
    abd = frame.to_plane(np.array([lo, hi]))
    a0, a1 = sorted(abd[:, 0])
    b0, b1 = sorted(abd[:, 1])
    d0, d1 = sorted(abd[:, 2])
    rect = [[a0, b0], [a1, b0], [a1, b1], [a0, b1]]
    return (rect if d0 <= offset <= d1 else None), rect


def scene_drawing(scene: Scene, settings: DrawingSettings) -> dict:
    """What the pad draws for the current plane and offset (GET /api/scene), in plane metres.

    ``obstacles``: name, ``section`` polygon (or null) and ``silhouette`` polygon; ``areas``:
    training areas and the interpolation area likewise (rectangles); ``table`` (its polygon),
    ``base`` (a polygon), ``reach`` disc (a, b, r), ``window``/``view`` (a0, a1, b0, b1)."""
    s = settings.to_json()
    frame = settings.frames[s["plane"]]
    off = float(s["offset"])

    def poly(p):
        return None if p is None else np.round(np.asarray(p, float), 4).tolist()

    obstacles = []
    for ob in scene.obstacles:
        sec, sil = _section_and_silhouette(frame, off, ob)
        obstacles.append({"name": ob.name, "shape": ob.shape, "section": poly(sec), "silhouette": poly(sil)})
    areas = []
    for name, area in [*scene.training_areas.items(), ("interpolation", scene.interpolation)]:
        sec, sil = _box_polys(frame, off, np.asarray(area.min), np.asarray(area.max))
        areas.append(
            {
                "name": name,
                "kind": "interpolation" if name == "interpolation" else "training",
                "section": poly(sec),
                "silhouette": poly(sil),
            }
        )
    tsec, tsil = _section_and_silhouette(frame, off, scene.table)
    if frame.kind == "vertical":
        base = [
            [-BASE_RADIUS, 0.0],
            [BASE_RADIUS, 0.0],
            [BASE_RADIUS, LWR_SHOULDER[2]],
            [-BASE_RADIUS, LWR_SHOULDER[2]],
        ]
    else:
        base = _circle(0.0, 0.0, BASE_RADIUS, 24)
    return {
        "scene": scene.name,
        "settings": s,
        "window": list(frame.window),
        "view": list(frame.view),
        "reach": list(frame.reach_disc(off)),
        "shoulder": frame.to_plane(LWR_SHOULDER[None, :])[0, :2].tolist(),
        "table": poly(tsec if frame.kind == "vertical" else tsil),
        "base": poly(base),
        "obstacles": obstacles,
        "areas": areas,
        "labels": LABELS[frame.kind],
        "floor_b": 0.0 if frame.kind == "vertical" else None,
    }


# ----------------------------------------------------------------------------------------------
# strokes
def parse_points(points: object) -> np.ndarray:
    """A pad's ``points`` as an (n, 2) array in [0, 1]²; raise :class:`AppError` naming the
    first problem (never clipped: a point outside the pad is refused)."""
    if not isinstance(points, list):
        raise AppError("points must be a list of [u, v] pairs")
    if not 2 <= len(points) <= MAX_STROKE_POINTS:
        raise AppError(f"a stroke needs 2 to {MAX_STROKE_POINTS} points, got {len(points)}")
    for i, p in enumerate(points):
        if not (isinstance(p, list) and len(p) == 2):
            raise AppError(f"point {i} must be a [u, v] pair")
        for c in p:
            if isinstance(c, bool) or not isinstance(c, (int, float)):
                raise AppError(f"point {i} has a non-number coordinate {c!r:.40}")
    try:
        uv = np.array(points, dtype=float)
    except (OverflowError, ValueError):
        raise AppError("a point has a coordinate out of range") from None
    bad = ~np.isfinite(uv).all(axis=1)
    if bad.any():
        raise AppError(f"point {int(np.argmax(bad))} has a non-finite coordinate")
    outside = ((uv < 0) | (uv > 1)).any(axis=1)
    if outside.any():
        raise AppError(f"point {int(np.argmax(outside))} lies outside the pad ([0, 1] in both directions)")
    return uv


def parse_segments(segments: object, settings: DrawingSettings) -> np.ndarray:
    """A joined path drawn plane by plane: ``[{"plane", "offset", "points": [[u, v], …]}, …]``
    → its world points (n, 3) m, each stroke mapped on its own plane at its own offset (so a
    3D path can be drawn stroke by stroke at several depths). At most ``MAX_SEGMENTS`` strokes
    and ``MAX_STROKE_POINTS`` points in all; raise :class:`AppError` naming the first problem."""
    if not isinstance(segments, list) or not 1 <= len(segments) <= MAX_SEGMENTS:
        raise AppError(f"segments must be a list of 1 to {MAX_SEGMENTS} strokes")
    if not all(isinstance(g, dict) and isinstance(g.get("points"), list) for g in segments):
        raise AppError("each segment needs plane, offset and points")
    total = sum(len(g["points"]) for g in segments)
    if total > MAX_STROKE_POINTS:
        raise AppError(f"a path has at most {MAX_STROKE_POINTS} points, got {total}")
    world = []
    for i, g in enumerate(segments):
        kind = g.get("plane")
        if kind not in settings.frames:
            raise AppError(f"segment {i}: unknown drawing plane {kind!r:.40} (planes: {', '.join(KINDS)})")
        off = _number(f"segment {i}: offset", g.get("offset"))
        lo, hi = settings.frames[kind].offset_range
        if not lo <= off <= hi:
            raise AppError(f"segment {i}: offset of the {kind} plane must be between {lo:.2f} and {hi:.2f} m")
        try:
            uv = parse_points(g["points"])
        except AppError as exc:
            raise AppError(f"segment {i}: {exc}") from None
        world.append(settings.frames[kind].drawing_plane(off).to_world(uv))
    return np.vstack(world)


def stroke_task_path(plane: DrawingPlane, uv: np.ndarray, speed: float, start: np.ndarray) -> TaskPath:
    """The executed path of a stroke: from the hand at ``start`` straight to the stroke's first
    point, then the stroke resampled every ``STROKE_SPACING``; bounded before resampling."""
    return world_task_path(plane.to_world(uv), speed, start)


def world_task_path(points: np.ndarray, speed: float, start: np.ndarray) -> TaskPath:
    """As :func:`stroke_task_path` for world points (n, 3) m (a path joined plane by plane)."""
    if not (math.isfinite(speed) and SPEED_MIN <= speed <= SPEED_MAX):
        raise AppError(f"speed must be between {SPEED_MIN} and {SPEED_MAX} m/s, got {speed}")
    world = np.vstack([np.asarray(start, float)[None, :], np.asarray(points, float)])
    length = float(np.sum(np.linalg.norm(np.diff(world, axis=0), axis=1)))
    if length > MAX_PATH_LENGTH:
        raise AppError(f"the path is {length:.1f} m long; at most {MAX_PATH_LENGTH:.0f} m")
    if 1.875 * length / speed > MAX_PATH_DURATION:
        raise AppError(
            f"the path would take {1.875 * length / speed:.0f} s at {speed} m/s; at most {MAX_PATH_DURATION:.0f} s"
        )
    if length < 1e-4:
        raise AppError("the stroke has no length")
    stroke = resample_by_arc_length(world[1:], STROKE_SPACING) if len(world) > 2 else world[1:]
    return TaskPath(np.vstack([world[:1], stroke]), v_max=float(speed))


# ----------------------------------------------------------------------------------------------
# previews
class PreviewService:
    """Previews for the pad: one at a time, on a :class:`Previewer` per scene, with a copy of
    the trained learner (so the executing one's state is not disturbed)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._previewer: Previewer | None = None
        self._scene: Scene | None = None
        self.last: list[tuple[bytes, PreviewResult]] = []  # recent previews by stroke key

    def run(self, app, scene: Scene, path: TaskPath, key: bytes, approach: int = 0) -> PreviewResult:
        """Preview ``path`` (its first ``approach`` segments: the approach from the hand)."""
        if not self._lock.acquire(timeout=10.0):
            raise AppError("the server is busy with other previews; try again")
        try:
            learner = _learner_copy(app)
            q = app.snapshot().q
            if learner is None:
                raise AppError("train the network first (the preview needs the learned posture)")
            if self._scene is not scene:
                from flexirob_core.robot.model import RobotModel

                self._previewer, self._scene = Previewer(RobotModel.lwr(), scene.collision_objects), scene
            assert self._previewer is not None
            try:
                res = self._previewer.preview(path, q, learner.predict_one, learner.reset, approach=approach)
            except ValueError as exc:
                raise AppError(f"bad stroke: {exc}") from None
            self.last = [*self.last[-7:], (key, res)]
            return res
        finally:
            self._lock.release()

    def find(self, key: bytes) -> PreviewResult | None:
        return next((r for k, r in reversed(self.last) if k == key), None)


def _learner_copy(app):
    """A copy of the façade's trained learner (None if untrained): previews run the network
    from its reset state without touching the one an execution uses."""
    return app.learner_copy()
