"""The 3D view: the work cell drawn with viser, refreshed by a render loop at ~30 Hz.

Static per scene: table, obstacles (grey; red while colliding), training and interpolation
areas (translucent boxes), drawing planes. Per frame: the robot (its links' poses,
:mod:`app.robot_meshes`; pressing on a link grabs it where pressed),
red overlays on colliding links (the URDF's collision geometry, one mesh per link, placed by
the URDF's forward kinematics), the drag handles (transform controls that sit on their link
unless a tab drags them — one set per tab, facing its camera: :mod:`app.handles`), force arrows,
drop lines and floor shadows under the hand and the elbow (their depth), the training area the
hand is in highlighted with its constraint ✓/✗ in words, recorded samples coloured by area,
planned and executed trajectories (red only where the arm touched: :mod:`app.path_lines`), waypoints.

Each frame takes one :class:`~app.status.Snapshot` from the façade (one short hold of its
simulation lock) and sends to viser outside it. Only public viser API is used: the robot's links
are frames with the URDF's visual meshes (``yourdfpy``), and the collision overlay is built from
the URDF's collision geometry with ``trimesh``.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import trimesh
import viser
import viser.transforms as vtf

from flexirob_core.cell.posture import constraint_words
from flexirob_core.cell.workcell import GRAB
from flexirob_core.execution.trajectory import DrawingPlane
from flexirob_core.robot.model import LWR_SPEC

from .gestures import GestureQueue
from .handles import TabHandles
from .path_lines import executed_lines
from .robot_meshes import LinkPress, RobotMeshes, load_urdf, meshes_per_link
from .status import Snapshot
from .teaching_app import GRAB_LINKS, TeachingApp

AREA_COLORS = [(52, 152, 219), (46, 204, 113), (155, 89, 182), (241, 196, 15), (230, 126, 34)]
INTERP_COLOR = (149, 165, 166)
OBSTACLE_COLOR = (120, 120, 130)
RED = (230, 40, 40)
SHADOW_COLOR = (90, 90, 100)
AREA_OPACITY, AREA_OPACITY_HOT = 0.18, 0.38  # a training box; the one the hand is in
REACH_COLOR = (243, 156, 18)  # the dashed line from the hand into the nearest box


def _label_above(obstacle) -> tuple[float, float, float]:
    """A point just above an obstacle's top (m): where its name is written."""
    p = np.asarray(obstacle.position, float)
    size = obstacle.size
    half = size[2] / 2 if obstacle.shape == "box" else (size[1] / 2 if obstacle.shape == "cylinder" else size[0])
    return (float(p[0]), float(p[1]), float(p[2] + half + 0.03))


def _obstacle_node(server: viser.ViserServer, name: str, obstacle, color, opacity=None):
    wxyz = vtf.SO3.from_matrix(obstacle.rotation()).wxyz
    if obstacle.shape == "box":
        return server.scene.add_box(
            name,
            color=color,
            dimensions=tuple(obstacle.size),
            wxyz=wxyz,
            position=tuple(obstacle.position),
            opacity=opacity,
        )
    if obstacle.shape == "cylinder":
        r, length = obstacle.size
        return server.scene.add_cylinder(
            name, radius=r, height=length, color=color, wxyz=wxyz, position=tuple(obstacle.position), opacity=opacity
        )
    return server.scene.add_icosphere(
        name, radius=obstacle.size[0], color=color, position=tuple(obstacle.position), opacity=opacity
    )


class CollisionOverlay:
    """Red copies of the links' collision geometry, one mesh node per link, shown while it collides.

    A link's meshes are put in its own frame once (``get_transform(geometry, link)``), merged,
    and then only the node's pose (base → link) is sent when the link is shown."""

    def __init__(self, server: viser.ViserServer, urdf_path: Path, root: str = "/robot_hit") -> None:
        self.urdf = load_urdf(urdf_path, visual=False, collision=True)
        per_link = meshes_per_link(self.urdf, collision=True)
        self.nodes: dict[str, viser.MeshHandle] = {}
        for link, meshes in per_link.items():
            merged: Any = trimesh.util.concatenate(meshes) if len(meshes) > 1 else meshes[0]
            self.nodes[link] = server.scene.add_mesh_simple(
                f"{root}/{link}", merged.vertices, merged.faces, color=RED, opacity=0.85, visible=False
            )
        self._shown: dict[str, bool] = {link: False for link in self.nodes}

    def update(self, q: np.ndarray | None, links: frozenset[str]) -> None:
        """Show ``links`` (hide the others); with ``q`` (7,) rad, move the shown ones there."""
        if q is not None and links:
            self.urdf.update_cfg(q)
        for link, node in self.nodes.items():
            show = link in links
            if show and q is not None:
                T = self.urdf.get_transform(link, self.urdf.base_link, collision_geometry=True)
                node.wxyz = vtf.SO3.from_matrix(T[:3, :3]).wxyz
                node.position = tuple(T[:3, 3])
            if show != self._shown[link]:
                self._shown[link] = show
                node.visible = show


class SceneView:
    """See the module docstring. ``rate_hz`` = render loop rate."""

    def __init__(self, server: viser.ViserServer, app: TeachingApp, rate_hz: float = 30.0) -> None:
        self.server = server
        self.app = app
        self.rate_hz = rate_hz
        self.frame_times: list[float] = []  # wall times of recent frames (for the status line)
        self._stop = threading.Event()
        self._wake = threading.Event()  # set when a drag target has been applied (see _loop)
        self._scene_id: int | None = None
        self._sample_key: tuple | None = None
        self._traj_key: tuple | None = None
        self._wp_key: tuple | None = None
        self._obstacle_nodes: dict[str, Any] = {}  # box / cylinder / icosphere handles (all have .color)
        self._obstacle_red: dict[str, bool] = {}
        self._base_colors: dict[str, tuple[int, int, int]] = {}
        self._last_q: np.ndarray | None = None
        self._red_stale = True
        server.scene.set_up_direction("+z")
        server.scene.add_grid(
            "/grid",
            width=2.0,
            height=2.0,
            cell_size=0.1,
            position=(0.3, 0.0, 0.001),
            cell_color=(200, 200, 200),
            section_color=(170, 170, 170),
        )
        # The robot link by link; a press on a moving link grabs it there (app.grab).
        # A drag's events reach the façade on one thread, in the order the tab sent them.
        self.gestures = GestureQueue(on_error=app.say)
        self.robot = RobotMeshes(server, LWR_SPEC.urdf, GRAB_LINKS, on_grab=self.gestures.in_order(self._link_pressed))
        self.robot_red = CollisionOverlay(server, LWR_SPEC.urdf)
        self.handle_names = ("hand", "elbow")
        self.tab_handles = TabHandles(server, app, app.note_drag_received, self.gestures)
        self._area_nodes: dict[str, Any] = {}
        self._area_labels: dict[str, Any] = {}
        self._hot: tuple | None = None  # (area, inside, ok) drawn
        self._shadow_q: np.ndarray | None = None
        self.drop_lines = server.scene.add_line_segments(
            "/depth/drop_lines",
            np.zeros((2, 2, 3), np.float32),
            colors=SHADOW_COLOR,
            thickness=1.5,
            thickness_units="screen",
        )
        self.reach_line = server.scene.add_line_segments(
            "/depth/reach_line",
            np.zeros((1, 2, 3), np.float32),
            colors=REACH_COLOR,
            thickness=3.0,
            thickness_units="screen",
            visible=False,
        )
        self.shadows = {
            n: server.scene.add_cylinder(
                f"/depth/shadow_{n}",
                radius=0.03,
                height=0.002,
                color=SHADOW_COLOR,
                opacity=0.5,
                cast_shadow=False,
                receive_shadow=False,
            )
            for n in self.handle_names
        }
        self.force_names = (*self.handle_names, GRAB)  # force arrows and targets: also a grabbed point
        self.arrows = {
            n: server.scene.add_arrows(
                f"/forces/{n}",
                points=np.zeros((1, 2, 3)),
                colors=(255, 60, 60),
                shaft_radius=0.006,
                head_radius=0.015,
                head_length=0.03,
                visible=False,
            )
            for n in self.force_names
        }
        self.targets = {
            n: server.scene.add_icosphere(
                f"/targets/{n}", radius=0.015, color=(255, 60, 60), opacity=0.6, visible=False
            )
            for n in self.force_names
        }
        self.waypoint_gizmo = server.scene.add_transform_controls(
            "/waypoint_gizmo", scale=0.12, disable_rotations=True, depth_test=False, visible=False
        )
        server.scene.add_icosphere("/waypoint_gizmo/ball", radius=0.015, color=(241, 196, 15))

    # ------------------------------------------------------------------------------------------
    def _draw_scene(self, snap: Snapshot) -> None:
        """(Re)draw what belongs to the scene: table, obstacles, areas, drawing planes."""
        s, planes, server = snap.scene, snap.planes, self.server
        for node in self._obstacle_nodes.values():
            node.remove()
        self._obstacle_nodes, self._obstacle_red = {}, {}
        self._base_colors = {o.name: ((190, 170, 140) if o is s.table else OBSTACLE_COLOR) for o in s.collision_objects}
        server.scene.remove_by_name("/scene/obstacle_labels")
        for o in s.collision_objects:
            self._obstacle_nodes[o.name] = _obstacle_node(
                server, f"/scene/obstacles/{o.name}", o, self._base_colors[o.name]
            )
            self._obstacle_red[o.name] = False
            if o is not s.table:  # named as the messages name them ("the elbow touches the post")
                server.scene.add_label(f"/scene/obstacle_labels/{o.name}", o.name, position=_label_above(o))
        server.scene.remove_by_name("/scene/areas")
        self._area_nodes, self._area_labels, self._hot = {}, {}, None
        for i, (name, a) in enumerate(s.training_areas.items()):
            self._area_nodes[name] = server.scene.add_box(
                f"/scene/areas/{name}",
                color=AREA_COLORS[i % len(AREA_COLORS)],
                dimensions=tuple(a.size),
                position=tuple(a.center),
                opacity=AREA_OPACITY,
                cast_shadow=False,
                receive_shadow=False,
            )
            # On the table at the box footprint's near edge: the hand's label sits by the hand (in a
            # box while teaching) and an obstacle's name above the obstacle, so none of them overlap.
            self._area_labels[name] = server.scene.add_label(
                f"/scene/areas/{name}_label",
                f"{name} area",
                position=(float(a.min[0]) - 0.03, float(a.center[1]), 0.002),
            )
            # The box's footprint on the table: with the hand's shadow it shows depth at a glance.
            lo, hi = a.min, a.max
            foot = np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])
            ring = np.column_stack([foot, np.full(4, 0.002)])
            server.scene.add_line_segments(
                f"/scene/areas/{name}_footprint",
                np.stack([ring, np.roll(ring, -1, axis=0)], axis=1).astype(np.float32),
                colors=AREA_COLORS[i % len(AREA_COLORS)],
                thickness=2.0,
                thickness_units="screen",
            )
        ia = s.interpolation
        server.scene.add_box(
            "/scene/areas/interpolation",
            color=INTERP_COLOR,
            dimensions=tuple(ia.size),
            position=tuple(ia.center),
            opacity=0.12,
            cast_shadow=False,
            receive_shadow=False,
        )
        for name, plane in planes.items():
            self._add_plane(name, plane, visible=(name == "vertical"))
        self._wp_key = None
        self.waypoint_gizmo.position = tuple(ia.center)

    def _add_plane(self, name: str, plane: DrawingPlane, visible: bool) -> None:
        c = plane.corners()
        self.server.scene.add_line_segments(
            f"/scene/planes/{name}",
            np.stack([c, np.roll(c, -1, axis=0)], axis=1),
            colors=(243, 156, 18),
            thickness=3.0,
            thickness_units="screen",
            visible=visible,
        )

    def show_plane(self, name: str) -> None:
        for n, plane in self.app.planes.items():
            self._add_plane(n, plane, visible=(n == name))

    # ------------------------------------------------------------------------------------------
    def start(self) -> SceneView:
        threading.Thread(target=self._loop, name="flexirob-render", daemon=True).start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self.gestures.close()

    def _loop(self) -> None:
        """Render at ``rate_hz`` on a fixed schedule; a drag target the simulation has just
        applied wakes the loop early (no sooner than half a period after the last frame), so
        the page sees the arm respond without waiting for the next tick."""
        period = 1.0 / self.rate_hz
        self.app.on_force_applied(self._wake.set)
        next_t = time.perf_counter()
        while not self._stop.is_set():
            try:
                self.render()
            except Exception as exc:  # keep rendering; report once per kind
                self.app.say(f"render error: {type(exc).__name__}: {exc}")
                time.sleep(0.5)
            last = time.perf_counter()
            self.frame_times.append(last)
            del self.frame_times[:-60]
            next_t += period
            if last - next_t > period:  # more than a frame behind: drop the backlog
                next_t = last
            while not self._stop.is_set():
                remaining = next_t - time.perf_counter()
                if remaining <= 0:
                    break
                if self._wake.wait(remaining):
                    self._wake.clear()
                    next_t = max(last + 0.5 * period, time.perf_counter())  # the schedule shifts
                    time.sleep(max(0.0, next_t - time.perf_counter()))
                    break

    def _link_pressed(self, press: LinkPress) -> None:
        """A press on a link grabs it there — unless it lies under one of the tab's squares
        (drawn in front of the arm): then it drags that square."""
        if self.tab_handles.take_press(press.client_id, press.phase, press.screen, press.pointer):
            return
        self.app.grab(press.client_id, press.link, press.phase, press.point, press.pointer)

    @property
    def fps(self) -> float:
        ft = self.frame_times
        return (len(ft) - 1) / (ft[-1] - ft[0]) if len(ft) > 1 and ft[-1] > ft[0] else 0.0

    def render(self) -> None:
        """One frame: one snapshot from the façade (under its lock), then viser updates (outside it)."""
        snap = self.app.snapshot(self._sample_key, self._traj_key)
        if snap.scene_id != self._scene_id:
            self._scene_id = snap.scene_id
            self._draw_scene(snap)
        sent_q = False
        with self.server.atomic():
            # Send joint updates only when the arm moved; the red overlay only while something collides.
            if self._last_q is None or np.max(np.abs(snap.q - self._last_q)) > 1e-5:
                self.robot.update(snap.q)
                self._last_q = snap.q.copy()
                self._red_stale = True
                sent_q = True
            move_red = bool(snap.colliding_links) and self._red_stale
            self.robot_red.update(snap.q if move_red else None, snap.colliding_links)
            if move_red:
                self._red_stale = False
            for name, red in self._obstacle_red.items():
                now_red = name in snap.colliding_obstacles
                if now_red != red:
                    self._obstacle_red[name] = now_red
                    self._obstacle_nodes[name].color = RED if now_red else self._base_colors[name]
            self.tab_handles.update({n: snap.handles[n] for n in self.handle_names})
            if sent_q or self._shadow_q is None:
                self._draw_depth(snap)
            self._draw_hot_area(snap)
            self._draw_reach(snap)
            for name in self.force_names:
                p = snap.handles[name]
                f = snap.forces[name]
                mag = float(np.linalg.norm(f))
                arrow = self.arrows[name]
                if mag > 0.5:
                    tip = p + f * (0.25 / 60.0)  # 60 N ↔ 25 cm
                    arrow.points = np.array([[p, tip]], dtype=np.float32)
                    arrow.visible = True
                elif arrow.visible:
                    arrow.visible = False
                tgt = snap.targets[name]
                self.targets[name].visible = tgt is not None
                if tgt is not None:
                    self.targets[name].position = tuple(tgt)
            self._draw_samples(snap)
            self._draw_trajectories(snap)
            self._draw_waypoints(snap)
        if sent_q:
            self.app.note_update_sent()

    def _draw_depth(self, snap: Snapshot) -> None:
        """Drop lines from the hand and the elbow to the table, and their shadows on it (depth cues)."""
        self._shadow_q = snap.q
        pts = [snap.handles[n] for n in self.handle_names]
        segs = np.array([[p, (p[0], p[1], 0.0)] for p in pts], np.float32)
        self.drop_lines.points = segs
        for n, p in zip(self.handle_names, pts, strict=True):
            self.shadows[n].position = (float(p[0]), float(p[1]), 0.001)

    def _draw_reach(self, snap: Snapshot) -> None:
        """The depth cue of the box the hand is nearest: a dashed line from the hand to the box's
        nearest point (the way in), hidden once the hand is inside."""
        fb = snap.feedback
        if fb is None or fb.inside:
            if self.reach_line.visible:
                self.reach_line.visible = False
            return
        hand = snap.handles["hand"]
        end = hand + np.asarray(fb.to_box, float)
        n = max(2, min(24, int(np.linalg.norm(end - hand) / 0.02)))  # dashes of ≈ 1 cm
        pts = hand + np.linspace(0.0, 1.0, 2 * n)[:, None] * (end - hand)
        self.reach_line.points = pts.reshape(n, 2, 3).astype(np.float32)
        self.reach_line.visible = True

    def _draw_hot_area(self, snap: Snapshot) -> None:
        """Highlight the training box the hand is in, its label saying the constraint and ✓/✗."""
        fb = snap.feedback
        hot = None if fb is None else (fb.area, fb.inside, fb.satisfied)
        if hot == self._hot:
            return
        self._hot = hot
        for name, node in self._area_nodes.items():
            inside = fb is not None and fb.inside and fb.area == name
            node.opacity = AREA_OPACITY_HOT if inside else AREA_OPACITY
            if fb is not None and fb.area == name:
                mark = "✓" if fb.satisfied else "✗"
                text = f"{name} area — {fb.constraint} {mark}" + (" (hand inside)" if fb.inside else "")
            else:
                area = snap.scene.training_areas[name]
                text = f"{name} area — {constraint_words(area.constraint) if area.constraint else ''}"
            self._area_labels[name].text = text

    def _draw_samples(self, snap: Snapshot) -> None:
        samples = snap.samples
        if samples is None:  # unchanged since the last frame
            return
        self._sample_key = samples.key
        names = list(snap.scene.training_areas)
        pts, cols = [np.zeros((0, 3))], [np.zeros((0, 3), np.uint8)]
        for i, (name, x) in enumerate(samples.done):
            k = names.index(name) if name in names else i
            pts.append(x)
            cols.append(np.tile(np.array(AREA_COLORS[k % len(AREA_COLORS)], np.uint8), (len(x), 1)))
        if samples.open is not None:
            pts.append(samples.open)
            cols.append(np.tile(np.array((231, 76, 60), np.uint8), (len(samples.open), 1)))
        P = np.concatenate(pts).astype(np.float32)
        C = np.concatenate(cols)
        if len(P) == 0:
            P, C = np.zeros((1, 3), np.float32), np.zeros((1, 3), np.uint8)
        self.server.scene.add_point_cloud(
            "/samples",
            P,
            C,
            point_size=0.008,
            point_shape="circle",
            visible=len(samples.done) > 0 or samples.open is not None,
        )

    def _draw_trajectories(self, snap: Snapshot) -> None:
        tv = snap.trajectory
        if tv is None:  # unchanged since the last frame
            return
        self._traj_key = tv.key
        scene = self.server.scene
        if tv.planned is None:
            scene.add_line_segments("/trajectories/planned", np.zeros((1, 2, 3)), (0, 0, 0), visible=False)
            scene.add_line_segments("/trajectories/executed", np.zeros((1, 2, 3)), (0, 0, 0), visible=False)
            return
        planned = tv.planned
        segs = np.stack([planned[:-1], planned[1:]], axis=1)
        scene.add_line_segments(
            "/trajectories/planned", segs, colors=(52, 73, 94), thickness=3.0, thickness_units="screen"
        )
        executed = tv.executed
        if len(executed) >= 2:
            # Red only where the arm was in contact (per 12 ms cycle), green elsewhere.
            segs, colors = executed_lines(executed, tv.colliding)
            scene.add_line_segments(
                "/trajectories/executed", segs, colors=colors, thickness=5.0, thickness_units="screen"
            )
        else:
            scene.add_line_segments("/trajectories/executed", np.zeros((1, 2, 3)), (0, 0, 0), visible=False)

    def _draw_waypoints(self, snap: Snapshot) -> None:
        wps = snap.waypoints
        key = tuple(tuple(np.round(w, 4)) for w in wps)
        if key == self._wp_key:
            return
        self._wp_key = key
        if wps:
            self.server.scene.add_point_cloud(
                "/waypoints",
                np.array(wps, np.float32),
                np.tile(np.array((241, 196, 15), np.uint8), (len(wps), 1)),
                point_size=0.03,
                point_shape="circle",
            )
        else:
            self.server.scene.add_point_cloud(
                "/waypoints", np.zeros((1, 3), np.float32), np.zeros((1, 3), np.uint8), visible=False
            )
