"""Elbow-posture constraints: checking them and finding a reference posture that satisfies one.

*Where is the elbow?* Measured relative to the shoulder–wrist line (shoulder = A2 centre,
wrist = A6 centre, elbow = A4 centre): the elbow's offset o from its foot point on that line.
"up"/"down" = o points within 60° of world +z / −z; "left"/"right" = within 60° of world +y /
−y (left = +y, the user's left looking along +x). The sectors overlap on purpose: an elbow up
and a little to the left is both "up" and "left". An elbow closer than 1 cm to the line (arm
stretched) has no configuration and satisfies none of the four. Height bounds compare the
elbow's world z (m) with ``elbow_z_max`` / ``elbow_z_min``.

*Reference posture*: the posture a tutor would push the arm into before exploring an area —
hand at the area centre, constraint satisfied, collision free with the best clearance. It is
found by trying a family of elbow swivel angles φ about the shoulder–wrist line (φ = 0 elbow
up, +90° left, −90° right, 180° down): for each, a small two-task IK (hand exact, elbow pulled
toward the swivel point) gives a joint-space target, and
:meth:`HierarchicalController.solve` turns it into the posture the execution controller would
settle in. The candidate with the largest clearance that satisfies the constraint wins.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flexirob_core.cell.scene import Area, PostureConstraint, Scene
from flexirob_core.errors import SceneError, UnreachableTarget
from flexirob_core.execution.hierarchical_controller import HierarchicalController
from flexirob_core.robot.collision import CollisionMonitor
from flexirob_core.robot.model import RobotModel

SECTOR_COS = 0.5  # cos 60°: half-width of the up/down/left/right sectors
MIN_OFFSET = 0.01  # m: an elbow closer than this to the shoulder–wrist line has no configuration
MIN_CLEARANCE = 0.01  # m: teaching must keep at least this distance to every obstacle
SWIVEL_DEG = tuple(range(-180, 180, 15))  # candidate swivel angles (deg)
REFINE_TOP = 6  # candidates checked at the area corners


def elbow_offset(robot: RobotModel, q: np.ndarray) -> np.ndarray:
    """Offset (3,) m of the elbow from its foot point on the shoulder–wrist line."""
    s, e, w = robot.shoulder_position(q), robot.elbow_position(q), robot.wrist_position(q)
    d = w - s
    n = np.linalg.norm(d)
    if n < 1e-9:
        return e - s
    d /= n
    v = e - s
    return v - (v @ d) * d


def elbow_configuration(robot: RobotModel, q: np.ndarray) -> set[str]:
    """The elbow configurations ({"up", "left"}, …) posture q is in (see module docstring)."""
    o = elbow_offset(robot, q)
    n = float(np.linalg.norm(o))
    if n < MIN_OFFSET:
        return set()
    out = set()
    if o[2] > SECTOR_COS * n:
        out.add("up")
    if -o[2] > SECTOR_COS * n:
        out.add("down")
    if o[1] > SECTOR_COS * n:
        out.add("left")
    if -o[1] > SECTOR_COS * n:
        out.add("right")
    return out


def constraint_satisfied(robot: RobotModel, q: np.ndarray, constraint: PostureConstraint) -> bool:
    """True if posture q (rad) satisfies the taught constraint (configuration and height)."""
    z = float(robot.elbow_position(q)[2])
    if constraint.elbow_z_max is not None and z > constraint.elbow_z_max:
        return False
    if constraint.elbow_z_min is not None and z < constraint.elbow_z_min:
        return False
    return constraint.elbow is None or constraint.elbow in elbow_configuration(robot, q)


def constraint_words(constraint: PostureConstraint) -> str:
    """The constraint as a teacher says it: "elbow up", "elbow below 0.45 m", "elbow right, below 0.50 m"."""
    parts = []
    if constraint.elbow:
        parts.append(f"elbow {constraint.elbow}")
    bounds = []
    if constraint.elbow_z_max is not None:
        bounds.append(f"below {constraint.elbow_z_max:.2f} m")
    if constraint.elbow_z_min is not None:
        bounds.append(f"above {constraint.elbow_z_min:.2f} m")
    if bounds:
        parts.append(("elbow " if not parts else "") + " and ".join(bounds))
    return ", ".join(parts) or "any posture"


def constraint_problems(robot: RobotModel, q: np.ndarray, constraint: PostureConstraint) -> list[str]:
    """What posture q (rad) lacks of the constraint, in words (empty: satisfied).

    Same tests as :func:`constraint_satisfied`, e.g. ["the elbow is at 0.52 m, above 0.45 m"]."""
    out = []
    z = float(robot.elbow_position(q)[2])
    # In cm above/below the bound: "0.50 m, above 0.50 m" said nothing when 4 mm too high.
    if constraint.elbow_z_max is not None and z > constraint.elbow_z_max:
        over = max(1, round(100 * (z - constraint.elbow_z_max)))
        out.append(f"the elbow is {over} cm too high (at {z:.2f} m, above {constraint.elbow_z_max:.2f} m)")
    if constraint.elbow_z_min is not None and z < constraint.elbow_z_min:
        under = max(1, round(100 * (constraint.elbow_z_min - z)))
        out.append(f"the elbow is {under} cm too low (at {z:.2f} m, below {constraint.elbow_z_min:.2f} m)")
    if constraint.elbow is not None:
        now = elbow_configuration(robot, q)
        if constraint.elbow not in now:
            where = " and ".join(sorted(now)) if now else "in line with the arm (stretched)"
            out.append(f"the elbow is {where}, not {constraint.elbow}")
    return out


def area_at(scene: Scene, x: np.ndarray) -> str | None:
    """Name of the training area whose box holds the point x (m), or None."""
    return next((n for n, a in scene.training_areas.items() if a.contains(x)), None)


def nearest_training_area(scene: Scene, x: np.ndarray) -> Area:
    """The training area whose box is nearest to the point x (m) (0 inside)."""
    x = np.asarray(x, float)
    return min(scene.training_areas.values(), key=lambda a: float(np.linalg.norm(a.offset_to(x))))


@dataclass(frozen=True)
class PostureCheck:
    """Live teaching feedback for posture q: which area the hand is in and whether q keeps its constraint.

    ``area``: the training area whose box holds the hand, else the nearest one (``inside`` False);
    ``constraint``: that area's constraint in words; ``satisfied``: q meets it; ``problems``: what
    is missing, in words (empty if satisfied); ``distance``: hand to the box, m (0 inside);
    ``to_box``: the shortest move (m, world) that brings the hand into the box (0 inside);
    ``to_centre``: the move (m, world) from the hand to the box's centre."""

    area: str
    inside: bool
    distance: float
    constraint: str
    satisfied: bool
    problems: tuple[str, ...]
    to_box: tuple[float, float, float] = (0.0, 0.0, 0.0)
    to_centre: tuple[float, float, float] = (0.0, 0.0, 0.0)


def posture_check(robot: RobotModel, scene: Scene, q: np.ndarray) -> PostureCheck:
    """The feedback for posture q (rad) in ``scene`` (see :class:`PostureCheck`). O(1): one FK."""
    x = robot.fk_ee(q)
    area = nearest_training_area(scene, x)
    to_box = area.offset_to(x)
    d = float(np.linalg.norm(to_box))
    c = area.constraint or PostureConstraint()
    problems = constraint_problems(robot, q, c)
    to_centre = area.center - x
    return PostureCheck(
        area.name,
        d == 0.0,
        d,
        constraint_words(c),
        not problems,
        tuple(problems),
        (float(to_box[0]), float(to_box[1]), float(to_box[2])),
        (float(to_centre[0]), float(to_centre[1]), float(to_centre[2])),
    )


def start_posture(robot: RobotModel, scene: Scene, monitor: CollisionMonitor | None = None) -> np.ndarray:
    """The posture (rad) the robot starts in: the scene's ``start_q``, else the robot's home.

    Raises :class:`SceneError` naming the colliding links if that posture collides (a teacher
    must not find the arm inside an obstacle on arrival)."""
    q = robot.home.copy() if scene.start_q is None else np.array(scene.start_q, float)
    if q.shape != (robot.nq,):
        raise SceneError(f"{scene.name}: start_q has {q.size} joint angles, the robot has {robot.nq}")
    rep = (monitor or scene_monitor(robot, scene)).check(q, with_distance=False)
    if rep.in_collision:
        which = "start_q" if scene.start_q is not None else "the home posture (the scene gives no start_q)"
        pairs = ", ".join(f"{a}/{b}" for a, b in rep.pairs)
        raise SceneError(
            f"{scene.path or scene.name}: start_q: {which} collides ({pairs}); give a collision-free start_q = [7 angles in rad]"
        )
    return q


def collision_free_start(robot: RobotModel, scene: Scene) -> tuple[np.ndarray, str | None]:
    """A start posture (rad) that does not collide, and a note for the user if it is not the scene's own.

    In order: :func:`start_posture` (the scene's ``start_q`` or the home posture); the home
    posture if ``start_q`` collides; the clearest posture with the hand at a training area's
    centre (:func:`reference_posture`). Raises :class:`SceneError` if every one collides."""
    monitor = scene_monitor(robot, scene)
    try:
        return start_posture(robot, scene, monitor), None
    except SceneError as exc:
        first = str(exc)
    if scene.start_q is not None and not monitor.check(robot.home, with_distance=False).in_collision:
        return robot.home.copy(), f"{first} — starting at the home posture instead"
    for name, area in scene.training_areas.items():
        if area.constraint is None:
            continue
        try:
            q = reference_posture(robot, scene, name, monitor)
        except SceneError:
            continue
        return q, f"{first} — starting with the hand in the {name!r} area instead (a collision-free posture)"
    raise SceneError(f"{first}; no collision-free posture to start from (home and every training area collide)")


def _swivel_frame(robot: RobotModel, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(foot point of the elbow on the shoulder–wrist line, u, v, offset o) for posture q.

    u = world +z made perpendicular to the line (φ = 0: elbow up), v = u × d, as in
    :func:`swivel_elbow_point`: for a line along +x, v = +y (φ = +90°: elbow left)."""
    s, e, w = robot.shoulder_position(q), robot.elbow_position(q), robot.wrist_position(q)
    d = w - s
    d /= max(float(np.linalg.norm(d)), 1e-9)
    foot = s + ((e - s) @ d) * d
    z = np.array([0.0, 0.0, 1.0])
    u = z - (z @ d) * d
    u = u / np.linalg.norm(u) if np.linalg.norm(u) > 1e-6 else np.array([1.0, 0.0, 0.0])
    v = np.cross(u, d)
    return foot, u, v, e - foot


def elbow_swivel(robot: RobotModel, q: np.ndarray) -> float:
    """The elbow's swivel angle φ (rad) about the shoulder–wrist line: 0 up, +π/2 left, −π/2 right."""
    _, u, v, o = _swivel_frame(robot, q)
    return float(np.arctan2(o @ v, o @ u))


def swivel_target(robot: RobotModel, q: np.ndarray, phi: float) -> np.ndarray:
    """Where the elbow (m) would be at swivel angle φ (rad) with shoulder and wrist as in posture q.

    The arm's self-motion: pulling the elbow there while the hand and wrist are held still
    turns the arm about the shoulder–wrist line."""
    foot, u, v, o = _swivel_frame(robot, q)
    r = max(float(np.linalg.norm(o)), MIN_OFFSET)
    return foot + r * (np.cos(phi) * u + np.sin(phi) * v)


def swivel_elbow_point(robot: RobotModel, x: np.ndarray, phi: float) -> np.ndarray:
    """Where the elbow would be at swivel angle φ (rad) for the hand at x (m).

    Assumes the wrist straight above the hand (hand pointing down), the usual teaching pose.
    """
    q0 = np.zeros(robot.nq)
    s = robot.shoulder_position(q0)
    upper = float(np.linalg.norm(robot.elbow_position(q0) - s))
    fore = float(np.linalg.norm(robot.wrist_position(q0) - robot.elbow_position(q0)))
    hand = float(np.linalg.norm(robot.fk_ee(q0) - robot.wrist_position(q0)))
    w = np.asarray(x, float) + np.array([0.0, 0.0, hand])
    d = w - s
    L = float(np.linalg.norm(d))
    d /= L
    L = min(L, upper + fore - 1e-3)
    a = (upper**2 - fore**2 + L**2) / (2 * L)
    rho = np.sqrt(max(upper**2 - a**2, 0.0))
    z = np.array([0.0, 0.0, 1.0])
    u = z - (z @ d) * d
    u = u / np.linalg.norm(u) if np.linalg.norm(u) > 1e-6 else np.array([1.0, 0.0, 0.0])
    v = np.cross(u, d)  # for d along +x this is +y: φ = +90° is "left"
    return s + a * d + rho * (np.cos(phi) * u + np.sin(phi) * v)


def _two_task_ik(
    robot: RobotModel,
    x: np.ndarray,
    elbow: np.ndarray,
    q0: np.ndarray,
    iters: int = 60,
    w_elbow: float = 0.5,
    damping: float = 0.05,
) -> np.ndarray:
    """Damped least squares on [hand; w·elbow]: hand at x, elbow as near the given point as it goes."""
    q = q0.copy()
    lam2 = damping**2
    for _ in range(iters):
        e_x = x - robot.fk_ee(q)
        e_e = elbow - robot.elbow_position(q)
        if np.linalg.norm(e_x) < 1e-4 and np.linalg.norm(e_e) < 1e-3:
            break
        J = np.vstack([robot.jacobian_ee(q), w_elbow * robot.jacobian_elbow(q)])
        e = np.concatenate([e_x, w_elbow * e_e])
        dq = J.T @ np.linalg.solve(J @ J.T + lam2 * np.eye(6), e)
        step = np.max(np.abs(dq))
        if step > 0.3:
            dq *= 0.3 / step
        q = robot.clip_to_limits(q + dq, 0.05)
    return q


def _seeds(x: np.ndarray, phi: float) -> list[np.ndarray]:
    """Start postures for the IK: arm plane facing x; elbow-up branch (q4 > 0), and for swivels
    of ±135° and beyond the elbow-down branch (q4 < 0), which needs no A3 rotation near its ±170° limit.

    Joint signs of the public LWR IV descriptions (A2, A6 about −y): the upper arm leans
    forward for q2 < 0, and the wrist bends the hand forward-down for q6 < 0 when q4 > 0."""
    a1 = float(np.arctan2(x[1], x[0]))
    # Two wrist bends: hand pointing forward-down and pointing back toward the robot (the
    # latter lifts the wrist and forearm, which reaching over an obstacle needs).
    out = [np.array([a1, -0.6, 0.0, 1.5, 0.0, q6, 0.0]) for q6 in (-0.9, -1.9)]
    if abs(phi) >= np.radians(135.0) - 1e-9:
        out.append(np.array([a1, -1.4, 0.0, -1.5, 0.0, 0.9, 0.0]))
    return out


@dataclass(frozen=True)
class PostureCandidate:
    """One candidate posture: swivel angle (deg), posture q (rad), clearance (m), constraint ok."""

    swivel_deg: float
    q: np.ndarray
    clearance: float
    satisfied: bool


def posture_candidates(
    robot: RobotModel,
    monitor: CollisionMonitor,
    x: np.ndarray,
    constraint: PostureConstraint,
    controller: HierarchicalController | None = None,
) -> list[PostureCandidate]:
    """Candidate postures with the hand at x (m) over the swivel family (module docstring)."""
    controller = controller or HierarchicalController(robot)
    x = np.asarray(x, float)
    out = []
    for deg in SWIVEL_DEG:
        phi = np.radians(deg)
        target = swivel_elbow_point(robot, x, phi)
        for seed in _seeds(x, phi):
            q_des = _two_task_ik(robot, x, target, robot.clip_to_limits(seed, 0.05))
            try:
                q = controller.solve(x, q_des, q_des)
            except UnreachableTarget:
                continue
            rep = monitor.check(q)
            out.append(PostureCandidate(float(deg), q, rep.min_distance, constraint_satisfied(robot, q, constraint)))
    return out


def scene_monitor(robot: RobotModel, scene: Scene) -> CollisionMonitor:
    """Collision monitor for the scene's obstacles and table."""
    return CollisionMonitor(robot, scene.collision_objects)


def _training_area(scene: Scene, area_name: str) -> tuple[Area, PostureConstraint]:
    """The named area and its posture constraint; SceneError if it has none to teach."""
    area = scene.area(area_name)
    if area.constraint is None:
        raise SceneError(f"{scene.name}: area {area_name!r} has no posture constraint to teach")
    return area, area.constraint


def reference_posture(
    robot: RobotModel, scene: Scene, area_name: str, monitor: CollisionMonitor | None = None
) -> np.ndarray:
    """Posture (rad) with the hand at the area centre, the area's constraint satisfied and the
    largest clearance from obstacles and table. Raises SceneError if no candidate satisfies the
    constraint without collision."""
    return _cached_reference(robot, scene, area_name, monitor).copy()


# Reference postures are pure functions of (robot, scene, area): cache them per object id,
# which the frozen scene makes safe; tests and the tutor ask for the same ones repeatedly.
_CACHE: dict[tuple[int, int, str], tuple[object, object, np.ndarray]] = {}


def _cached_reference(robot: RobotModel, scene: Scene, area_name: str, monitor: CollisionMonitor | None) -> np.ndarray:
    key = (id(robot), id(scene), area_name)
    hit = _CACHE.get(key)
    if hit is not None and hit[0] is robot and hit[1] is scene:
        return hit[2]
    area, constraint = _training_area(scene, area_name)
    monitor = monitor or scene_monitor(robot, scene)
    cands = posture_candidates(robot, monitor, area.center, constraint)
    good = sorted((c for c in cands if c.satisfied and c.clearance > 0.0), key=lambda c: -c.clearance)
    if not good:
        raise SceneError(
            f"{scene.name}: area {area_name!r}: no collision-free posture with {constraint.describe()} "
            f"at the area centre {np.round(area.center, 3).tolist()}"
        )
    # The best clearance at the centre alone may sit on the edge of the constraint's sector;
    # rank the leading candidates by their worst case over the area's corners instead.
    controller = HierarchicalController(robot)
    corners = [
        np.array([a, b, c])
        for a in (area.min[0], area.max[0])
        for b in (area.min[1], area.max[1])
        for c in (area.min[2], area.max[2])
    ]
    best_q, best_score = good[0].q, -np.inf
    for cand in good[:REFINE_TOP]:
        score = cand.clearance
        for x in corners:
            try:
                q = controller.solve(x, cand.q, cand.q)
            except UnreachableTarget:
                score = -1.0
                break
            score = min(score, monitor.check(q).min_distance if constraint_satisfied(robot, q, constraint) else -1.0)
            if score <= best_score:
                break
        if score > best_score:
            best_q, best_score = cand.q, score
    _CACHE[key] = (robot, scene, best_q)
    return best_q


def area_is_teachable(
    robot: RobotModel,
    scene: Scene,
    area_name: str,
    n: int = 25,
    seed: int = 0,
    min_clearance: float = MIN_CLEARANCE,
    monitor: CollisionMonitor | None = None,
) -> tuple[bool, str]:
    """Can a tutor explore the area keeping its constraint? (ok, human-readable detail).

    From the reference posture, solve with q_des = reference at n random points of the area
    (seeded); every solution must satisfy the constraint and keep ``min_clearance`` (m).
    """
    area, constraint = _training_area(scene, area_name)
    monitor = monitor or scene_monitor(robot, scene)
    try:
        q_ref = reference_posture(robot, scene, area_name, monitor)
    except SceneError as exc:
        return False, str(exc)
    controller = HierarchicalController(robot)
    rng = np.random.default_rng(seed)
    problems: list[str] = []
    worst = float("inf")
    for x in area.sample(rng, n):
        try:
            q = controller.solve(x, q_ref, q_ref)
        except UnreachableTarget as exc:
            problems.append(str(exc))
            continue
        rep = monitor.check(q)
        worst = min(worst, rep.min_distance)
        if not constraint_satisfied(robot, q, constraint):
            problems.append(f"at {np.round(x, 3).tolist()} constraint {constraint.describe()} lost")
        elif rep.min_distance < min_clearance:
            what = (
                f"collides ({', '.join('/'.join(p) for p in rep.pairs)})"
                if rep.pairs
                else f"clearance {rep.min_distance * 1000:.0f} mm ({'/'.join(rep.closest_pair or ())})"
            )
            problems.append(f"at {np.round(x, 3).tolist()} {what}")
    if problems:
        return False, f"{len(problems)} of {n} points fail; first: {problems[0]}"
    return True, f"{n} of {n} points keep {constraint.describe()}, min clearance {worst * 1000:.0f} mm"


def baseline_collisions(
    robot: RobotModel, scene: Scene, area_name: str, n: int = 25, seed: int = 0, monitor: CollisionMonitor | None = None
) -> tuple[int, int]:
    """The untaught baseline in an area: (colliding or unreachable points, n).

    Redundancy resolved toward the fixed home posture: solve(x, q_des=home, q_start=home).
    """
    area = scene.area(area_name)
    monitor = monitor or scene_monitor(robot, scene)
    controller = HierarchicalController(robot)
    rng = np.random.default_rng(seed)
    bad = 0
    for x in area.sample(rng, n):
        try:
            q = controller.solve(x, robot.home, robot.home)
        except UnreachableTarget:
            bad += 1
            continue
        if monitor.check(q, with_distance=False).in_collision:
            bad += 1
    return bad, n
