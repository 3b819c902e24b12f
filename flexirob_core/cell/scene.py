"""Work-cell scenes: the table, the obstacles, the training areas and the interpolation area.

A scene is a human-editable TOML file (format: ``docs/scenes.md``). :func:`load_scene` parses
it, validates *everything* and either returns a frozen :class:`Scene` or raises one
:class:`~flexirob_core.errors.SceneError` listing every problem of the file, one line each,
each line naming the file and the field (``scenes/bad.toml: obstacles[1].size: must be
positive, got -0.1``).

Conventions: world frame = robot base frame, z up, metres and radians. The robot stands on
the table top at z = 0. "Left" is +y and "right" is −y: the user stands behind the robot and
looks along +x, as in the paper's Fig. 5 ("from the user's viewpoint").
"""

from __future__ import annotations

import math
import os
import reprlib
import tomllib
from collections import OrderedDict
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

import flexirob_core
from flexirob_core import limits
from flexirob_core.errors import SceneError

#: The shipped scenes' names and file stems (D* is not a portable file name), in the order the
#: catalogue lists them first. The catalogue itself comes from the folder (:func:`scene_catalogue`).
SCENE_FILES: OrderedDict[str, str] = OrderedDict([("A", "A"), ("B", "B"), ("C", "C"), ("D", "D"), ("D*", "Dstar")])
SHAPES: dict[str, int] = {"box": 3, "cylinder": 2, "sphere": 1}  # shape -> size arity
SIZE_MEANING = {"box": "(lx, ly, lz)", "cylinder": "(radius, length)", "sphere": "(radius,)"}
ELBOW_CONFIGS = ("up", "down", "left", "right")
#: Reach of the KUKA LWR IV from its shoulder (A2 axis) and the shoulder height (m, SPEC §3).
#: Used to reject areas nothing of which the arm can reach; kept here (not from the URDF) so
#: validating a file does not need to load the robot model.
LWR_SHOULDER = np.array([0.0, 0.0, 0.3105])
LWR_REACH = 0.40 + 0.39 + 0.078
#: The LWR IV's joint limits (rad, SPEC §3) that a scene's ``start_q`` must respect.
LWR_JOINT_LIMITS = tuple(math.radians(d) for d in (170, 120, 170, 120, 170, 120, 170))


#: Bounds of the scene's values (flexirob_core.limits): positions, sizes, angles.
POSITION_BOUND = (-limits.SCENE_MAX_ABS_POSITION, limits.SCENE_MAX_ABS_POSITION, "m")
#: Sizes are checked for sign first (a clearer message), then against these.
SIZE_BOUND = (limits.SCENE_MIN_SIZE, limits.SCENE_MAX_SIZE, "m")
ANGLE_BOUND = (-limits.SCENE_MAX_ABS_ANGLE, limits.SCENE_MAX_ABS_ANGLE, "rad")


def scenes_dir(directory: str | os.PathLike[str] | None = None) -> Path:
    """The scenes folder: ``directory`` if given, else ``$FLEXIROB_SCENES``, else the shipped ``scenes/``."""
    if directory is not None:
        return Path(directory)
    env = os.environ.get("FLEXIROB_SCENES")
    if env:
        return Path(env)
    return Path(flexirob_core.__file__).resolve().parents[1] / "scenes"


# --------------------------------------------------------------------------------------------
# Data model
# --------------------------------------------------------------------------------------------
def _rpy_matrix(rpy: tuple[float, float, float]) -> np.ndarray:
    """Rotation matrix of roll–pitch–yaw (rad) about fixed x, y, z: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


@dataclass(frozen=True)
class Obstacle:
    """A fixed obstacle (satisfies :class:`flexirob_core.robot.collision.ObstacleLike`).

    ``position`` is the centre (m, world frame). ``size``: box — full extents (lx, ly, lz) m;
    cylinder — (radius, length) m, the length along the local z axis; sphere — (radius,) m.
    ``rpy`` is the orientation as roll, pitch, yaw (rad) about the fixed world axes.
    """

    name: str
    shape: str
    position: np.ndarray
    size: tuple[float, ...]
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def rotation(self) -> np.ndarray:
        """Rotation matrix (3, 3) of the obstacle frame in the world."""
        return _rpy_matrix(self.rpy)

    def aabb(self) -> tuple[np.ndarray, np.ndarray]:
        """World axis-aligned bounding box (min, max) of the obstacle, m."""
        R = self.rotation()
        if self.shape == "box":
            half = np.abs(R) @ (np.asarray(self.size) / 2.0)
        elif self.shape == "cylinder":
            rad, length = self.size
            axis = R[:, 2]
            # Extent of a disc of radius rad perpendicular to axis, plus the half length.
            half = np.abs(axis) * length / 2.0 + rad * np.sqrt(np.clip(1.0 - axis**2, 0.0, 1.0))
        else:
            half = np.full(3, self.size[0])
        return self.position - half, self.position + half

    def contains(self, p: np.ndarray) -> bool:
        """True if the point p (m) lies inside the obstacle (closed set)."""
        local = self.rotation().T @ (np.asarray(p, float) - self.position)
        if self.shape == "box":
            return bool(np.all(np.abs(local) <= np.asarray(self.size) / 2.0 + 1e-12))
        if self.shape == "cylinder":
            rad, length = self.size
            return bool(math.hypot(local[0], local[1]) <= rad + 1e-12 and abs(local[2]) <= length / 2.0 + 1e-12)
        return bool(np.linalg.norm(local) <= self.size[0] + 1e-12)


@dataclass(frozen=True)
class PostureConstraint:
    """The posture a tutor teaches in an area (see :mod:`flexirob_core.cell.posture`).

    ``elbow``: "up" | "down" | "left" | "right" — where the elbow lies relative to the
    shoulder–wrist line, or None if only a height bound is taught. ``elbow_z_max`` /
    ``elbow_z_min``: bounds of the elbow height (m, world z), or None.
    """

    elbow: str | None = None
    elbow_z_max: float | None = None
    elbow_z_min: float | None = None

    def describe(self) -> str:
        parts = []
        if self.elbow:
            parts.append(f"elbow {self.elbow}")
        if self.elbow_z_max is not None:
            parts.append(f"elbow z <= {self.elbow_z_max:.2f} m")
        if self.elbow_z_min is not None:
            parts.append(f"elbow z >= {self.elbow_z_min:.2f} m")
        return ", ".join(parts) or "none"


@dataclass(frozen=True)
class Area:
    """An axis-aligned box of the workspace (m). Training areas carry a posture constraint."""

    name: str
    min: np.ndarray
    max: np.ndarray
    constraint: PostureConstraint | None = None
    description: str = ""

    @property
    def center(self) -> np.ndarray:
        """Box centre (3,), m."""
        return (self.min + self.max) / 2.0

    @property
    def size(self) -> np.ndarray:
        """Box extents (3,), m."""
        return self.max - self.min

    def contains(self, x: np.ndarray) -> bool:
        """True if the point x (3,) m lies in the closed box."""
        x = np.asarray(x, float)
        return bool(np.all(x >= self.min) and np.all(x <= self.max))

    def offset_to(self, x: np.ndarray) -> np.ndarray:
        """The shortest move (3,) m that brings the point x into the closed box (0 inside):
        the nearest point of the box minus x."""
        x = np.asarray(x, float)
        return np.clip(x, self.min, self.max) - x

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """n points (n, 3) drawn uniformly from the box with the generator rng."""
        return rng.uniform(self.min, self.max, size=(int(n), 3))


@dataclass(frozen=True)
class Scene:
    """A validated work cell. ``training_areas`` keeps the file's order (left, [middle,] right)."""

    name: str
    description: str
    table: Obstacle
    obstacles: tuple[Obstacle, ...]
    training_areas: OrderedDict[str, Area]
    interpolation: Area
    path: Path | None = field(default=None, compare=False)
    #: Posture (7 joint angles, rad) the robot starts in, or None: the robot's home posture
    #: (:func:`flexirob_core.cell.posture.start_posture` checks that it is collision-free).
    start_q: tuple[float, ...] | None = None

    @property
    def collision_objects(self) -> list[Obstacle]:
        """Everything the collision monitor checks against: the obstacles and the table."""
        return [*self.obstacles, self.table]

    def area(self, name: str) -> Area:
        """A training area by name, or "interpolation"."""
        if name == "interpolation":
            return self.interpolation
        try:
            return self.training_areas[name]
        except KeyError:
            raise SceneError(
                f"{self.name}: no area {name!r} (areas: {', '.join(self.training_areas)}, interpolation)"
            ) from None

    @property
    def evaluation_areas(self) -> OrderedDict[str, Area]:
        """Training areas followed by the interpolation area (the evaluation's regions)."""
        out = OrderedDict(self.training_areas)
        out["interpolation"] = self.interpolation
        return out


# --------------------------------------------------------------------------------------------
# Loading and validation
# --------------------------------------------------------------------------------------------
#: Problems of one file listed at most (the rest are counted).
MAX_PROBLEMS_SHOWN = 30


class _Problems:
    """Collects the problems of one file; every message is prefixed with the file name."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.items: list[str] = []

    def add(self, where: str, what: str) -> None:
        self.items.append(f"{self.path}: {where}: {what}" if where else f"{self.path}: {what}")

    def raise_if_any(self) -> None:
        if self.items:
            shown = self.items[:MAX_PROBLEMS_SHOWN]
            if len(self.items) > MAX_PROBLEMS_SHOWN:
                shown.append(f"{self.path}: and {len(self.items) - MAX_PROBLEMS_SHOWN} more problems")
            raise SceneError("\n".join(shown))


def _type_name(v: Any) -> str:
    return {
        str: "a string",
        bool: "a boolean",
        int: "an integer",
        float: "a number",
        list: "a list",
        dict: "a table",
    }.get(type(v), type(v).__name__)


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


_REPR = reprlib.Repr()  # attributes, not keywords: Python 3.11 has no keyword form
_REPR.maxstring = 60
_REPR.maxother = 60
_REPR.maxlevel = 2
_REPR.maxlist = 6
_REPR.maxdict = 4


def _short(v: Any) -> str:
    """A bounded one-line repr of a value from the file, for messages."""
    return _REPR.repr(v).replace("\n", " ")


def _bad_chars(text: str) -> bool:
    """Control characters (newlines, NUL, …) that would break a one-line message or a file name."""
    return any(ord(c) < 32 or ord(c) == 127 for c in text)


class _Reader:
    """Typed field access on a TOML table that records problems instead of raising."""

    def __init__(self, probs: _Problems) -> None:
        self.p = probs

    def table(self, d: dict, key: str, where: str, required: bool = True) -> dict | None:
        if key not in d:
            if required:
                self.p.add(
                    where, f"missing table [{where}]" if "." not in where and "[" not in where else "missing field"
                )
            return None
        v = d[key]
        if not isinstance(v, dict):
            self.p.add(where, f"must be a table, got {_type_name(v)}")
            return None
        return v

    def string(self, d: dict, key: str, where: str, required: bool = True, default: str | None = None) -> str | None:
        if key not in d:
            if required:
                self.p.add(where, "missing field")
            return default
        v = d[key]
        if not isinstance(v, str):
            self.p.add(where, f"must be a string, got {_type_name(v)} {_short(v)}")
            return default
        return v

    def name(self, d: dict, key: str, where: str, required: bool = True) -> str | None:
        """A one-line name of at most SCENE_MAX_NAME_CHARS characters."""
        v = self.string(d, key, where, required)
        if v is None:
            return None
        if not v.strip() or len(v) > limits.SCENE_MAX_NAME_CHARS or _bad_chars(v):
            self.p.add(
                where,
                f"must be 1 to {limits.SCENE_MAX_NAME_CHARS} characters on one line, got {_short(v)} ({len(v)} chars)",
            )
            return None
        return v

    def number(self, d: dict, key: str, where: str, required: bool = True) -> float | None:
        if key not in d:
            if required:
                self.p.add(where, "missing field")
            return None
        v = d[key]
        if not _is_number(v):
            self.p.add(where, f"must be a number, got {_type_name(v)} {_short(v)}")
            return None
        if not math.isfinite(v):
            self.p.add(where, f"must be finite, got {_short(v)}")
            return None
        if abs(v) > limits.SCENE_MAX_ABS_POSITION:
            self.p.add(where, f"must be within ±{limits.SCENE_MAX_ABS_POSITION:g} m, got {v:g}")
            return None
        return float(v)

    def vector(
        self,
        d: dict,
        key: str,
        where: str,
        n: int | None = 3,
        required: bool = True,
        bound: tuple[float, float, str] | None = POSITION_BOUND,
    ) -> tuple[float, ...] | None:
        """A list of numbers; n = expected length (None: 1 to 3); each in ``bound`` (lo, hi, unit)."""
        if key not in d:
            if required:
                self.p.add(where, "missing field")
            return None
        v = d[key]
        if not isinstance(v, list):
            self.p.add(where, f"must be a list of numbers, got {_type_name(v)} {_short(v)}")
            return None
        if n is not None and len(v) != n:
            self.p.add(where, f"must have {n} values, got {len(v)}")
            return None
        if len(v) > 3:  # no field of a scene has more than three values
            self.p.add(where, f"must have at most 3 values, got {len(v)}")
            return None
        bad = [x for x in v if not _is_number(x)]
        if bad:
            self.p.add(where, f"must be a list of numbers, got {_type_name(bad[0])} {_short(bad[0])} in it")
            return None
        if any(not math.isfinite(x) for x in v):
            self.p.add(where, f"must contain finite numbers, got {_short(v)}")
            return None
        if not v:
            self.p.add(where, "must not be empty")
            return None
        if bound is not None:
            lo, hi, unit = bound
            out = [x for x in v if not lo <= x <= hi]
            if out:
                self.p.add(where, f"must be within [{lo:g}, {hi:g}] {unit}, got {out[0]:g}")
                return None
        return tuple(float(x) for x in v)

    def unknown_keys(self, d: dict, allowed: Iterable[str], where: str) -> None:
        allowed = set(allowed)
        unknown = [k for k in d if k not in allowed]
        prefix = f"{where}." if where else ""
        for k in unknown[:5]:
            self.p.add(f"{prefix}{_short(k)}", f"unknown field (allowed: {', '.join(sorted(allowed))})")
        if len(unknown) > 5:
            self.p.add(where, f"and {len(unknown) - 5} more unknown fields")


def _read_obstacle(rd: _Reader, d: Any, where: str) -> Obstacle | None:
    if not isinstance(d, dict):
        rd.p.add(where, f"must be a table, got {_type_name(d)}")
        return None
    rd.unknown_keys(d, ("name", "shape", "position", "rpy", "size"), where)
    name = rd.name(d, "name", f"{where}.name")
    shape = rd.string(d, "shape", f"{where}.shape")
    if shape is not None and shape not in SHAPES:
        rd.p.add(f"{where}.shape", f"unknown shape {_short(shape)} (box, cylinder or sphere)")
        shape = None
    position = rd.vector(d, "position", f"{where}.position")
    rpy = rd.vector(d, "rpy", f"{where}.rpy", required=False, bound=ANGLE_BOUND) or (0.0, 0.0, 0.0)
    size = _read_size(rd, d, f"{where}.size", n=None)
    if size is not None and shape is not None and len(size) != SHAPES[shape]:
        rd.p.add(f"{where}.size", f"a {shape} takes {SHAPES[shape]} value(s) {SIZE_MEANING[shape]}, got {len(size)}")
        size = None
    if None in (name, shape, position, size):
        return None
    return Obstacle(name, shape, np.array(position), tuple(size), tuple(rpy))  # type: ignore[arg-type]


def _read_size(rd: _Reader, d: dict, where: str, n: int | None) -> tuple[float, ...] | None:
    """Dimensions (m): positive, then within [SCENE_MIN_SIZE, SCENE_MAX_SIZE]."""
    size = rd.vector(d, "size", where, n=n, bound=None)
    if size is None:
        return None
    nonpos = [s for s in size if s <= 0]
    if nonpos:
        rd.p.add(where, f"must be positive, got {nonpos[0]:g}")
        return None
    lo, hi, unit = SIZE_BOUND
    out = [s for s in size if not lo <= s <= hi]
    if out:
        rd.p.add(where, f"must be within [{lo:g}, {hi:g}] {unit}, got {out[0]:g}")
        return None
    return size


def _read_constraint(rd: _Reader, d: dict, where: str) -> PostureConstraint | None:
    rd.unknown_keys(d, ("elbow", "elbow_z_max", "elbow_z_min"), where)
    elbow = rd.string(d, "elbow", f"{where}.elbow", required=False)
    if elbow is not None and elbow not in ELBOW_CONFIGS:
        rd.p.add(f"{where}.elbow", f"unknown constraint {_short(elbow)} (up, down, left or right)")
        return None
    zmax = rd.number(d, "elbow_z_max", f"{where}.elbow_z_max", required=False)
    zmin = rd.number(d, "elbow_z_min", f"{where}.elbow_z_min", required=False)
    if not any(k in d for k in ("elbow", "elbow_z_max", "elbow_z_min")):
        rd.p.add(where, 'empty constraint: give elbow = "up"|"down"|"left"|"right" and/or elbow_z_max / elbow_z_min')
        return None
    if zmax is not None and zmin is not None and zmin >= zmax:
        rd.p.add(where, f"elbow_z_min ({zmin:g}) must be below elbow_z_max ({zmax:g})")
        return None
    return PostureConstraint(elbow, zmax, zmin)


def _read_area(rd: _Reader, d: Any, name: str, where: str, training: bool) -> Area | None:
    if not isinstance(d, dict):
        rd.p.add(where, f"must be a table, got {_type_name(d)}")
        return None
    allowed = ("min", "max", "description") + (("constraint",) if training else ())
    rd.unknown_keys(d, allowed, where)
    lo = rd.vector(d, "min", f"{where}.min")
    hi = rd.vector(d, "max", f"{where}.max")
    desc = _description(rd, d, f"{where}.description")
    constraint = None
    ok = True
    if training:
        c = rd.table(d, "constraint", f"{where}.constraint")
        if c is None:
            ok = False
        else:
            constraint = _read_constraint(rd, c, f"{where}.constraint")
            ok = constraint is not None
    if lo is None or hi is None:
        return None
    bad_axes = [ax for ax, a, b in zip("xyz", lo, hi, strict=False) if a >= b]
    if bad_axes:
        ax = bad_axes[0]
        i = "xyz".index(ax)
        rd.p.add(where, f"min must be below max on every axis, got {ax}: min {lo[i]:g} >= max {hi[i]:g}")
        return None
    return Area(name, np.array(lo), np.array(hi), constraint, desc) if ok else None


def _description(rd: _Reader, d: dict, where: str) -> str:
    desc = rd.string(d, "description", where, required=False, default="") or ""
    if len(desc) > limits.SCENE_MAX_DESCRIPTION_CHARS:
        rd.p.add(where, f"must be at most {limits.SCENE_MAX_DESCRIPTION_CHARS} characters, got {len(desc)}")
        return ""
    return desc


def _box_distance(p: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> float:
    """Distance (m) from the point p to the box [lo, hi] (0 inside)."""
    return float(np.linalg.norm(np.maximum(np.maximum(lo - p, 0.0), p - hi)))


def _check_area_geometry(probs: _Problems, area: Area, where: str, obstacles: list[Obstacle]) -> None:
    if area.max[2] <= 0.0:
        probs.add(where, f"lies entirely below the table top (max z {area.max[2]:g} m <= 0)")
        return
    d = _box_distance(LWR_SHOULDER, area.min, area.max)
    if d > LWR_REACH:
        probs.add(
            where,
            f"nothing in it is reachable: its nearest point is {d:.2f} m from the shoulder "
            f"{LWR_SHOULDER.tolist()}, the arm reaches {LWR_REACH:.3f} m",
        )
    # An area inside an obstacle: all 8 corners and the centre inside one convex obstacle.
    corners = [
        np.array([a, b, c])
        for a in (area.min[0], area.max[0])
        for b in (area.min[1], area.max[1])
        for c in (area.min[2], area.max[2])
    ]
    for ob in obstacles:
        if all(ob.contains(p) for p in corners):
            probs.add(where, f"lies entirely inside obstacle {ob.name!r}")


def _between(interp: Area, left: Area, right: Area) -> str | None:
    """Why the interpolation area is not between left (+y) and right (−y), or None."""
    if not (right.center[1] < interp.center[1] < left.center[1]):
        return (
            f"must lie between the right and the left area in y (centre y {interp.center[1]:g} m, "
            f"right {right.center[1]:g} m, left {left.center[1]:g} m)"
        )
    if interp.min[1] < right.min[1] - 1e-9 or interp.max[1] > left.max[1] + 1e-9:
        return "must not extend beyond the left/right areas in y"
    return None


def parse_scene(data: dict, path: Path) -> Scene:
    """Validate a parsed TOML document (``path`` only names the file in messages)."""
    probs = _Problems(path)
    rd = _Reader(probs)
    rd.unknown_keys(data, ("name", "description", "start_q", "table", "obstacles", "areas", "interpolation"), "")
    name = rd.name(data, "name", "name")
    description = _description(rd, data, "description")
    start_q = _read_start_q(probs, data)

    table = None
    t = rd.table(data, "table", "table")
    if t is not None:
        rd.unknown_keys(t, ("position", "size"), "table")
        pos = rd.vector(t, "position", "table.position")
        size = _read_size(rd, t, "table.size", n=3)
        if pos is not None and size is not None:
            top = pos[2] + size[2] / 2.0
            if abs(top) > 1e-6:
                probs.add("table", f"its top must be at z = 0 (the robot stands on it), got z = {top:g} m")
            table = Obstacle("table", "box", np.array(pos), tuple(size))

    obstacles: list[Obstacle] = []
    raw_obs = data.get("obstacles", [])
    if not isinstance(raw_obs, list):
        probs.add("obstacles", f"must be an array of tables [[obstacles]], got {_type_name(raw_obs)}")
        raw_obs = []
    if len(raw_obs) > limits.SCENE_MAX_OBSTACLES:
        probs.add("obstacles", f"{len(raw_obs)} obstacles, more than the limit of {limits.SCENE_MAX_OBSTACLES}")
        raw_obs = []  # nothing of them is read: the file is refused
    seen: dict[str, int] = {}
    for i, d in enumerate(raw_obs):
        ob = _read_obstacle(rd, d, f"obstacles[{i}]")
        if ob is None:
            continue
        if ob.name == "table":
            probs.add(f"obstacles[{i}].name", "'table' is reserved for the [table]")
        elif ob.name in seen:
            probs.add(f"obstacles[{i}].name", f"duplicate obstacle name {ob.name!r} (also obstacles[{seen[ob.name]}])")
        else:
            seen[ob.name] = i
        obstacles.append(ob)

    areas: OrderedDict[str, Area] = OrderedDict()
    a = rd.table(data, "areas", "areas")
    if a is not None:
        for key in ("left", "right"):
            if key not in a:
                probs.add(f"areas.{key}", f"missing training area [areas.{key}]")
        for key, d in a.items():
            if key not in ("left", "middle", "right"):
                probs.add(f"areas.{_short(key)}", "unknown training area (left, middle or right)")
                continue
            area = _read_area(rd, d, key, f"areas.{key}", training=True)
            if area is not None:
                areas[key] = area
    interp = None
    it = rd.table(data, "interpolation", "interpolation")
    if it is not None:
        interp = _read_area(rd, it, "interpolation", "interpolation", training=False)

    for key, area in areas.items():
        _check_area_geometry(probs, area, f"areas.{key}", obstacles)
    if interp is not None:
        _check_area_geometry(probs, interp, "interpolation", obstacles)
        if "left" in areas and "right" in areas:
            why = _between(interp, areas["left"], areas["right"])
            if why:
                probs.add("interpolation", why)
            if "middle" in areas and not (
                areas["right"].center[1] < areas["middle"].center[1] < areas["left"].center[1]
            ):
                probs.add("areas.middle", "must lie between the right and the left area in y")

    probs.raise_if_any()
    # Training areas ordered left (+y) → right (−y), whatever the file's order.
    ordered = OrderedDict((k, areas[k]) for k in ("left", "middle", "right") if k in areas)
    assert name is not None and table is not None and interp is not None
    return Scene(name, description, table, tuple(obstacles), ordered, interp, path, start_q)


def _read_start_q(probs: _Problems, data: dict) -> tuple[float, ...] | None:
    """The optional ``start_q``: 7 finite joint angles (rad) within the LWR IV's limits."""
    if "start_q" not in data:
        return None
    v = data["start_q"]
    n = len(LWR_JOINT_LIMITS)
    if not isinstance(v, list) or len(v) != n or not all(_is_number(x) for x in v):
        probs.add("start_q", f"must be a list of {n} joint angles (rad), got {_type_name(v)} {_short(v)}")
        return None
    for i, (x, lim) in enumerate(zip(v, LWR_JOINT_LIMITS, strict=True)):
        if not (math.isfinite(x) and abs(x) <= lim):
            probs.add("start_q", f"A{i + 1} must be a finite angle within ±{lim:.3f} rad, got {_short(x)}")
            return None
    return tuple(float(x) for x in v)


def toml_nesting_depth(text: str, limit: int) -> int:
    """Deepest nesting of TOML arrays and inline tables in ``text``, scanning at most to ``limit``+1.

    A cheap character scan (strings and comments skipped; table headers ``[a]``/``[[a]]`` count
    while open) run before ``tomllib``, which recurses once per level and would exhaust Python's
    stack on 100 000 nested brackets. Returns as soon as the depth exceeds ``limit``.
    """
    depth = deepest = 0
    i, n = 0, len(text)
    while i < n:
        c = text[i]
        if c in "[{":
            depth += 1
            if depth > deepest:
                deepest = depth
                if deepest > limit:
                    return deepest
        elif c in "]}":
            depth = max(depth - 1, 0)
        elif c == "#":
            j = text.find("\n", i)
            i = n if j < 0 else j
            continue
        elif c in "\"'":
            triple = text.startswith(c * 3, i)
            quote = c * 3 if triple else c
            j = i + len(quote)
            while j < n:
                if c == '"' and text[j] == "\\":
                    j += 2
                    continue
                if text.startswith(quote, j):
                    break
                if not triple and text[j] == "\n":
                    break  # an unterminated one-line string: tomllib will say so
                j += 1
            i = j + len(quote)
            continue
        i += 1
    return deepest


def scene_from_text(text: str, source: str | os.PathLike[str] = "<scene>") -> Scene:
    """Parse and validate scene TOML text (a file's or a session's); ``source`` names it in messages.

    Bounds (flexirob_core.limits) come first: the text's size and its nesting depth are checked
    before ``tomllib`` parses it.
    """
    path = Path(source)
    nbytes = len(text.encode("utf-8", errors="replace")) if len(text) * 4 > limits.SCENE_MAX_BYTES else len(text)
    if nbytes > limits.SCENE_MAX_BYTES:
        raise SceneError(f"{source}: {nbytes} bytes, more than the {limits.SCENE_MAX_BYTES} byte limit of a scene")
    # Counted on the text, so 10 000 obstacles are refused without parsing them all.
    headers = text.count("[[obstacles]]")
    if headers > limits.SCENE_MAX_OBSTACLES:
        raise SceneError(
            f"{source}: obstacles: {headers} obstacles, more than the limit of {limits.SCENE_MAX_OBSTACLES}"
        )
    depth = toml_nesting_depth(text, limits.SCENE_MAX_DEPTH)
    if depth > limits.SCENE_MAX_DEPTH:
        raise SceneError(
            f"{source}: arrays or inline tables nested more than {limits.SCENE_MAX_DEPTH} deep (refused before parsing)"
        )
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        # tomllib's message already carries "(at line L, column C)".
        raise SceneError(f"{source}: invalid TOML: {exc}") from None
    except RecursionError:
        raise SceneError(f"{source}: invalid TOML: nested too deeply") from None
    try:
        return parse_scene(data, path)
    except RecursionError:
        raise SceneError(f"{source}: nested too deeply") from None


def load_scene(path: str | os.PathLike[str]) -> Scene:
    """Read and validate a scene file; raises SceneError listing every problem of the file."""
    path = Path(path)
    try:
        if not path.exists():
            raise SceneError(f"{path}: no such file")
        if path.is_dir():
            raise SceneError(f"{path}: is a directory, not a scene file")
        size = path.stat().st_size
        if size > limits.SCENE_MAX_BYTES:
            raise SceneError(f"{path}: {size} bytes, more than the {limits.SCENE_MAX_BYTES} byte limit of a scene")
        with open(path, "rb") as f:
            raw = f.read(limits.SCENE_MAX_BYTES + 1)
    except (OSError, ValueError) as exc:  # ValueError: a NUL in the name
        raise SceneError(f"{path}: cannot be read: {getattr(exc, 'strerror', None) or exc}") from None
    if len(raw) > limits.SCENE_MAX_BYTES:
        raise SceneError(f"{path}: more than the {limits.SCENE_MAX_BYTES} byte limit of a scene")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise SceneError(f"{path}: not a text file (invalid UTF-8 at byte {exc.start})") from None
    if "\x00" in text:
        raise SceneError(f"{path}: not a text file (NUL byte at {text.index(chr(0))})")
    return scene_from_text(text, path)


# --------------------------------------------------------------------------------------------
# The catalogue: the scenes of a folder, by their own names
# --------------------------------------------------------------------------------------------
_CATALOGUES: dict[Path, tuple[tuple, OrderedDict[str, Path]]] = {}


def scene_catalogue(directory: str | os.PathLike[str] | None = None) -> OrderedDict[str, Path]:
    """Scene name → file of every valid ``*.toml`` in the scenes folder (:func:`scenes_dir`).

    Each file is named by its own ``name`` field. The shipped names come first in the order A,
    B, C, D, D*, then the others sorted by name. Files that fail validation are left out (``flexirob
    scenes validate`` says why); two files declaring one name raise :class:`SceneError`. Cached
    per folder until a file in it changes (its size or mtime).
    """
    folder = scenes_dir(directory)
    try:
        files = sorted(p for p in folder.glob("*.toml") if p.is_file())
        stamp = tuple((p.name, p.stat().st_mtime_ns, p.stat().st_size) for p in files)
    except OSError as exc:
        raise SceneError(f"{folder}: cannot list the scenes folder ({exc.strerror or exc})") from None
    cached = _CATALOGUES.get(folder)
    if cached is not None and cached[0] == stamp:
        return OrderedDict(cached[1])
    found: dict[str, Path] = {}
    for p in files:
        try:
            name = load_scene(p).name
        except SceneError:
            continue
        if name in found:
            raise SceneError(f"{p}: scene name {name!r} is also declared by {found[name]}")
        found[name] = p
    shipped = [n for n in SCENE_FILES if n in found]
    others = sorted(n for n in found if n not in SCENE_FILES)
    catalogue = OrderedDict((n, found[n]) for n in shipped + others)
    _CATALOGUES[folder] = (stamp, catalogue)
    return OrderedDict(catalogue)


def scene_names(directory: str | os.PathLike[str] | None = None) -> list[str]:
    """Names of the catalogue's scenes, in its order (A, B, C, D, D* first)."""
    return list(scene_catalogue(directory))


def scene_path(name: str, directory: str | os.PathLike[str] | None = None) -> Path:
    """The file of the scene called ``name`` in the scenes folder (see :func:`scene_catalogue`)."""
    catalogue = scene_catalogue(directory)
    if name not in catalogue:
        folder = scenes_dir(directory)
        raise SceneError(f"unknown scene {_short(name)} (known in {folder}: {', '.join(catalogue) or 'none'})")
    return catalogue[name]


def list_scenes(directory: str | os.PathLike[str] | None = None) -> list[Scene]:
    """The catalogue's scenes, loaded and validated, in its order (A, B, C, D, D* first)."""
    return [load_scene(p) for p in scene_catalogue(directory).values()]
