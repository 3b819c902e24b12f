"""The collision monitor: the robot's link geometry against the scene's obstacles, on python-fcl.

As in the paper's simulation monitor, obstacles are virtual for the physics: the arm moves
through them and the monitor reports, every control cycle, which (link, obstacle) pairs are in
contact and the minimum distance between any link and any obstacle (m; 0 while in contact).

Robot geometry is read from the URDF's ``<collision>`` elements (through pinocchio's geometry
model, so link placements come from the same kinematics the controllers use). A URDF cylinder
becomes an FCL capsule of the same radius and length: the capsule covers the joint housings at
both ends, which a bare cylinder would leave out (SPEC §3). Boxes and spheres map one to one,
meshes become BVH models.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any, Protocol

import fcl
import numpy as np
import pinocchio as pin

from flexirob_core import limits
from flexirob_core.errors import SceneError
from flexirob_core.robot.model import RobotModel


class ObstacleLike(Protocol):
    """What the monitor needs of an obstacle (see :class:`flexirob_core.cell.scene.Obstacle`).

    Read-only properties, so that frozen dataclasses satisfy it too.
    """

    @property
    def name(self) -> str: ...
    @property
    def shape(self) -> str: ...  # "box" | "cylinder" | "sphere"
    @property
    def position(self) -> np.ndarray: ...  # (3,) m, centre
    @property
    def size(self) -> tuple[float, ...]: ...  # box: full extents (3); cylinder: (radius, length); sphere: (radius,)

    def rotation(self) -> np.ndarray: ...  # (3, 3)


@dataclass(frozen=True)
class CollisionReport:
    """Result of one check: the colliding pairs and the minimum link–obstacle distance (m)."""

    pairs: tuple[tuple[str, str], ...]
    min_distance: float
    closest_pair: tuple[str, str] | None = None

    @property
    def in_collision(self) -> bool:
        return bool(self.pairs)

    @property
    def links(self) -> set[str]:
        return {link for link, _ in self.pairs}

    @property
    def obstacles(self) -> set[str]:
        return {obstacle for _, obstacle in self.pairs}


@dataclass(frozen=True)
class Touch:
    """A link in contact with an obstacle, or nearer to it than a margin.

    ``distance``: m (0 in contact); ``away``: the unit vector (world) along which moving the
    link frees it — the contact normal reversed, or from the obstacle's nearest point to the
    link's."""

    link: str
    obstacle: str
    distance: float
    away: tuple[float, float, float]


def check_obstacle_bounds(name: str, size: Iterable[float], position: Iterable[float]) -> None:
    """Refuse sizes / positions outside ``flexirob_core.limits`` before FCL sees them.

    Scene files are validated against the same bounds on load; this is the last guard for
    obstacles built in code (FCL crashes the process on sizes near the float maximum).
    """
    size_v = tuple(float(s) for s in size)
    pos_v = tuple(float(p) for p in position)
    if not all(math.isfinite(s) and limits.SCENE_MIN_SIZE <= s <= limits.SCENE_MAX_SIZE for s in size_v):
        raise SceneError(
            f"obstacle {name!r}: size {size_v} outside [{limits.SCENE_MIN_SIZE:g}, {limits.SCENE_MAX_SIZE:g}] m"
        )
    if len(pos_v) != 3 or not all(math.isfinite(p) and abs(p) <= limits.SCENE_MAX_ABS_POSITION for p in pos_v):
        raise SceneError(f"obstacle {name!r}: position {pos_v} outside ±{limits.SCENE_MAX_ABS_POSITION:g} m")


def obstacle_geometry(shape: str, size: Iterable[float]) -> fcl.CollisionGeometry:
    """FCL geometry for an obstacle shape (sizes in m; box takes full extents)."""
    size = tuple(float(s) for s in size)
    check_obstacle_bounds(shape, size, (0.0, 0.0, 0.0))
    if shape == "box":
        return fcl.Box(*size)
    if shape == "cylinder":
        return fcl.Cylinder(size[0], size[1])
    if shape == "sphere":
        return fcl.Sphere(size[0])
    raise ValueError(f"unknown obstacle shape {shape!r} (box, cylinder or sphere)")


def _link_geometry(geometry: Any, mesh_path: str, scale: np.ndarray) -> fcl.CollisionGeometry:
    kind = type(geometry).__name__
    if kind == "Cylinder":
        return fcl.Capsule(geometry.radius, 2.0 * geometry.halfLength)
    if kind == "Capsule":
        return fcl.Capsule(geometry.radius, 2.0 * geometry.halfLength)
    if kind == "Sphere":
        return fcl.Sphere(geometry.radius)
    if kind == "Box":
        return fcl.Box(*(2.0 * np.asarray(geometry.halfSide)))
    if mesh_path:
        import trimesh  # only robots with mesh collision geometry need it

        mesh: Any = trimesh.load(mesh_path, force="mesh")
        bvh = fcl.BVHModel()
        bvh.beginModel(len(mesh.vertices), len(mesh.faces))
        bvh.addSubModel(np.asarray(mesh.vertices) * scale, np.asarray(mesh.faces, dtype=np.int32))
        bvh.endModel()
        return bvh
    raise ValueError(f"unsupported collision geometry {kind}")


@dataclass
class _Body:
    name: str
    geometry: fcl.CollisionGeometry
    obj: fcl.CollisionObject
    frame_id: int = -1
    placement: pin.SE3 = field(default_factory=pin.SE3.Identity)


class CollisionMonitor:
    """Check the robot at joint angles q against a fixed set of obstacles.

    ``ignore`` lists (link, obstacle) pairs that are always in contact by construction and
    are not collisions (always ignored: the base and the first moving link against the table).
    """

    def __init__(
        self,
        robot: RobotModel,
        obstacles: Iterable[ObstacleLike],
        ignore: Iterable[tuple[str, str]] = (),
    ) -> None:
        self.robot = robot
        geom_model = pin.buildGeomFromUrdf(robot.model, str(robot.spec.urdf), pin.GeometryType.COLLISION)
        self._links: list[_Body] = []
        for go in geom_model.geometryObjects:
            frame = robot.model.frames[go.parentFrame]
            geometry = _link_geometry(go.geometry, go.meshPath, np.asarray(go.meshScale))
            self._links.append(_Body(frame.name, geometry, fcl.CollisionObject(geometry), go.parentFrame, go.placement))
        self._obstacles: list[_Body] = []
        obstacles = list(obstacles)
        if len(obstacles) > limits.SCENE_MAX_OBSTACLES + 1:  # + the table
            raise SceneError(f"{len(obstacles)} obstacles, more than the limit of {limits.SCENE_MAX_OBSTACLES}")
        for ob in obstacles:
            check_obstacle_bounds(ob.name, ob.size, ob.position)
            rotation = np.asarray(ob.rotation(), float)
            if rotation.shape != (3, 3) or not np.all(np.isfinite(rotation)):
                raise SceneError(f"obstacle {ob.name!r}: its rotation is not a finite 3x3 matrix")
            geometry = obstacle_geometry(ob.shape, ob.size)
            pose = fcl.Transform(rotation, np.asarray(ob.position, float))
            self._obstacles.append(_Body(ob.name, geometry, fcl.CollisionObject(geometry, pose)))
        # The base stands on the table, and the first moving link only turns about the
        # vertical axis above it: their (constant) contact or distance to the table top says
        # nothing about a posture and would mask every other clearance.
        base, first = robot.link_names[0], robot.link_names[1]
        self.ignore: set[tuple[str, str]] = set(ignore) | {(base, "table"), (first, "table")}
        self._names = {id(b.geometry): b.name for b in self._links + self._obstacles}
        self._is_link = {id(b.geometry) for b in self._links}
        self._obstacle_manager = fcl.DynamicAABBTreeCollisionManager()
        self._obstacle_manager.registerObjects([b.obj for b in self._obstacles])
        self._obstacle_manager.setup()
        self._robot_manager = fcl.DynamicAABBTreeCollisionManager()
        self._robot_manager.registerObjects([b.obj for b in self._links])
        self._robot_manager.setup()

    @property
    def link_names(self) -> list[str]:
        return [b.name for b in self._links]

    @property
    def obstacle_names(self) -> list[str]:
        return [b.name for b in self._obstacles]

    def _place_links(self, q: np.ndarray) -> None:
        self.robot.forward(q)
        for body in self._links:
            m = self.robot.data.oMf[body.frame_id] * body.placement
            body.obj.setTransform(fcl.Transform(m.rotation, m.translation))
        self._robot_manager.update()

    def _pair(self, g1: object, g2: object) -> tuple[str, str]:
        a, b = self._names[id(g1)], self._names[id(g2)]
        return (a, b) if id(g1) in self._is_link else (b, a)

    def check(self, q: np.ndarray, with_distance: bool = True) -> CollisionReport:
        """Colliding (link, obstacle) pairs at q and, if asked, the minimum distance (m)."""
        if not self._obstacles:
            return CollisionReport((), float("inf"))
        self._place_links(q)
        data = fcl.CollisionData(request=fcl.CollisionRequest(num_max_contacts=64, enable_contact=True))
        self._robot_manager.collide(self._obstacle_manager, data, fcl.defaultCollisionCallback)
        pairs = set()
        for contact in data.result.contacts:
            pair = self._pair(contact.o1, contact.o2)
            if pair not in self.ignore:
                pairs.add(pair)
        if pairs:
            return CollisionReport(tuple(sorted(pairs)), 0.0, min(pairs))
        if not with_distance:
            return CollisionReport((), float("nan"))
        return self._min_distance()

    def touches(self, q: np.ndarray, margin: float) -> tuple[Touch, ...]:
        """Every (link, obstacle) pair at q in contact or within ``margin`` m, nearest first,
        with the way out (:class:`Touch`). One FCL collide or distance query per pair: call it
        at a decision (recording is about to start), not in the 1 kHz loop."""
        if not self._obstacles:
            return ()
        self._place_links(q)
        found: list[Touch] = []
        for link in self._links:
            for ob in self._obstacles:
                if (link.name, ob.name) in self.ignore:
                    continue
                result = fcl.CollisionResult()
                request = fcl.CollisionRequest(num_max_contacts=1, enable_contact=True)
                if fcl.collide(link.obj, ob.obj, request, result):
                    away = -np.asarray(result.contacts[0].normal, float)  # the normal points link → obstacle
                    found.append(Touch(link.name, ob.name, 0.0, _unit(away, link, ob)))
                    continue
                dres = fcl.DistanceResult()
                d = fcl.distance(link.obj, ob.obj, fcl.DistanceRequest(enable_nearest_points=True), dres)
                if d < margin:
                    p_link, p_ob = (np.asarray(p, float) for p in dres.nearest_points)
                    found.append(Touch(link.name, ob.name, max(float(d), 0.0), _unit(p_link - p_ob, link, ob)))
        return tuple(sorted(found, key=lambda t: t.distance))

    def _min_distance(self) -> CollisionReport:
        best, best_pair = float("inf"), None
        request = fcl.DistanceRequest()
        for link in self._links:
            for ob in self._obstacles:
                if (link.name, ob.name) in self.ignore:
                    continue
                result = fcl.DistanceResult()
                d = fcl.distance(link.obj, ob.obj, request, result)
                if d < best:
                    best, best_pair = d, (link.name, ob.name)
        return CollisionReport((), max(best, 0.0), best_pair)


def _unit(v: np.ndarray, link: _Body, ob: _Body) -> tuple[float, float, float]:
    """v made a unit vector; if it is degenerate (deep contact), from the obstacle's centre to the link's."""
    n = float(np.linalg.norm(v))
    if not np.isfinite(n) or n < 1e-9:
        v = np.asarray(link.obj.getTranslation(), float) - np.asarray(ob.obj.getTranslation(), float)
        n = float(np.linalg.norm(v))
        if n < 1e-9:
            return (0.0, 0.0, 1.0)
    u = v / n
    return (float(u[0]), float(u[1]), float(u[2]))
