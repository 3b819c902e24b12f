"""The drag handles of the 3D view, one set per browser tab, each facing that tab's camera.

A handle is a viser transform control that shows only one plane square, turned so that the
square lies in the plane through the handle point facing the camera: dragging it moves the
point in two dimensions at once, the way the mouse moves on the screen. The square sits up and
to the side of the point (outside the arm's surface), carries a coloured ball and a label —
the hand orange (its square drawn red), the elbow blue — and a short stick to the point it
pulls (the ball sits on the stick). drei's gizmo highlights the square under the pointer. Depth has its own handle: the
hand's shadow on the table, a square lying flat on the floor; dragging it moves the hand
toward or away from the viewer at the height it had when the drag began.

Geometry (viser's gizmo, measured): a plane square of a gizmo of scale S is centred at
(0.243 S, 0.243 S) in its two local axes and is ≈ 0.23 S wide. With the camera's forward f,
right r = f × up and true up u = r × f, the hand's gizmo has the local axes (x, y, z) =
(−f, r, u) (its square is the y–z one: world offset 0.243 S (r + u), up and right of the
hand) and the elbow's (−r, u, f) (x–y square: offset 0.243 S (−r + u), up and left).
``tests/browser/helpers.py`` computes the same pixels from the camera in the status.

Only viser's public API: client-scoped scene nodes, ``client.camera.on_update``, and the
transform controls' drag callbacks (async, handing each event to a :class:`GestureQueue`).
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import viser
import viser.transforms as vtf

from flexirob_core.errors import DragRefused

from .gestures import GestureQueue

HANDLE_SCALE = 0.35  # gizmo scale S: a square ≈ 8 cm wide, 8.5 cm up/aside of the point
SQUARE_AT = 0.243  # square centre along each of its plane's axes, in units of S
SQUARE_WIDTH = 0.23  # the square's side, in units of S
FLOOR_Z = 0.002  # m: the floor handle lies just above the table top (z = 0)
COLORS = {"hand": (230, 126, 34), "elbow": (52, 152, 219)}
LABELS = {"hand": "hand — drag the square", "elbow": "elbow — drag the square"}
_HANDLE_OF = {"hand_floor": "hand"}  # gizmo → the façade's handle it pulls


def camera_axes(position, look_at, up) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(f, r, u): the camera's forward, right and true-up unit vectors (world)."""
    f = np.asarray(look_at, float) - np.asarray(position, float)
    f /= max(float(np.linalg.norm(f)), 1e-9)
    r = np.cross(f, np.asarray(up, float))
    if np.linalg.norm(r) < 1e-9:  # looking straight along "up"
        r = np.cross(f, np.array([0.0, 1.0, 0.0]))
    r /= np.linalg.norm(r)
    return f, r, np.cross(r, f)


def handle_frame(name: str, f: np.ndarray, r: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(rotation matrix of the gizmo, world offset of its square's centre from the point) for a camera."""
    if name == "hand":
        R = np.column_stack([-f, r, u])
        off = r + u
    else:
        R = np.column_stack([-r, u, f])
        off = -r + u
    return R, SQUARE_AT * HANDLE_SCALE * off


@dataclass
class _TabHandles:
    """One tab's handles: the facing gizmos, the floor (depth) gizmo, and what it drags now."""

    client: viser.ClientHandle
    gizmos: dict[str, viser.TransformControlsHandle]
    floor: viser.TransformControlsHandle
    dragging: set[str] = field(default_factory=set)
    floor_z: float = 0.0  # hand height when the floor drag began
    shown: dict[str, np.ndarray] = field(default_factory=dict)  # last positions sent
    #: A press on a link that landed on one of this tab's squares (drawn in front of the arm):
    #: (gizmo name, the square's centre at the press, its plane's normal) — see take_press.
    pressed: tuple[str, np.ndarray, np.ndarray] | None = None


class TabHandles:
    """The handles of every connected tab; see the module docstring.

    ``app`` provides drag_start / drag_to / drag_end / say (the façade's drag API); every call
    to it runs on ``gestures``' thread, in the order the tab sent the events. A press on a link
    (:meth:`take_press`) must be handed in from that same queue."""

    def __init__(
        self, server: viser.ViserServer, app, on_received: Callable[[str], None], gestures: GestureQueue
    ) -> None:
        self.server = server
        self.app = app
        self._on_received = on_received
        self._gestures = gestures
        self._tabs: dict[int, _TabHandles] = {}
        self._lock = threading.Lock()
        server.on_client_connect(self._connect)
        server.on_client_disconnect(self._disconnect)

    # -- per tab --------------------------------------------------------------------------------
    def _connect(self, client: viser.ClientHandle) -> None:
        scene = client.scene
        gizmos = {}
        for name in ("hand", "elbow"):
            active = (False, True, True) if name == "hand" else (True, True, False)
            g = scene.add_transform_controls(
                f"/handles/{name}",
                scale=HANDLE_SCALE,
                active_axes=active,
                disable_axes=True,
                disable_rotations=True,
                depth_test=False,
                line_width=3.0,
            )
            local = SQUARE_AT * HANDLE_SCALE * (np.array([0, 1, 1.0]) if name == "hand" else np.array([1, 1, 0.0]))
            # The ball on the stick between the point and the square (the square, drawn on top of
            # everything, would hide a ball at its centre).
            scene.add_icosphere(f"/handles/{name}/ball", radius=0.022, color=COLORS[name], position=tuple(0.55 * local))
            scene.add_line_segments(
                f"/handles/{name}/stick",
                np.array([[[0, 0, 0], local]], np.float32),
                colors=COLORS[name],
                thickness=3.0,
                thickness_units="screen",
            )
            scene.add_label(f"/handles/{name}/label", LABELS[name], position=tuple(1.35 * local))
            gizmos[name] = g
        floor = scene.add_transform_controls(
            "/handles/hand_floor",
            scale=HANDLE_SCALE,
            active_axes=(True, True, False),
            disable_axes=True,
            disable_rotations=True,
            depth_test=False,
            line_width=2.0,
        )
        scene.add_label("/handles/hand_floor/label", "hand depth — drag on the floor", position=(0.09, 0.09, 0.03))
        tab = _TabHandles(client, gizmos, floor)
        with self._lock:
            self._tabs[client.client_id] = tab
        for name, g in gizmos.items():
            self._wire(tab, name, g)
        self._wire(tab, "hand_floor", floor)

        @client.camera.on_update
        def _(camera: viser.CameraHandle) -> None:
            self._orient(tab)

        self._orient(tab)

    def _disconnect(self, client: viser.ClientHandle) -> None:
        with self._lock:
            self._tabs.pop(client.client_id, None)

    def _orient(self, tab: _TabHandles) -> None:
        """Turn the tab's facing gizmos to its camera (not while it drags one: the square would jump)."""
        cam = tab.client.camera
        try:
            f, r, u = camera_axes(cam.position, cam.look_at, cam.up_direction)
        except Exception:  # the camera state has not arrived yet
            return
        for name, g in tab.gizmos.items():
            if name in tab.dragging:
                continue
            R, _ = handle_frame(name, f, r, u)
            g.wxyz = tuple(vtf.SO3.from_matrix(R).wxyz)

    def _wire(self, tab: _TabHandles, name: str, g: viser.TransformControlsHandle) -> None:
        handle = _HANDLE_OF.get(name, name)

        # Async: viser awaits these in message order; the façade's work goes to the gesture
        # queue's one thread, in that order (app/gestures.py: a sync callback may run before
        # the drag's start, or an older position after a newer one).
        gestures = self._gestures

        @g.on_drag_start
        async def _(event: viser.TransformControlsEvent) -> None:
            gestures.submit(self._start, tab, name)

        @g.on_update
        async def _(event: viser.TransformControlsEvent) -> None:
            self._on_received(handle)  # the drag trace's "recv"
            gestures.submit(self._to, tab, name, np.asarray(g.position, float))  # this update's position

        @g.on_drag_end
        async def _(event: viser.TransformControlsEvent) -> None:
            gestures.submit(self._end, tab, name)

    def _start(self, tab: _TabHandles, name: str) -> None:
        """A drag of gizmo ``name`` begins (its square pressed)."""
        app, handle = self.app, _HANDLE_OF.get(name, name)
        try:
            app.drag_start(tab.client.client_id, handle)
        except DragRefused as exc:
            app.say(f"tab {tab.client.client_id}: drag of the {handle} refused ({exc})")
            tab.client.add_notification("Robot busy", str(exc), color="orange", auto_close_seconds=6.0)
            return
        tab.dragging.add(name)
        if name == "hand_floor":
            tab.floor_z = float(app.handle_position("hand")[2])

    def _to(self, tab: _TabHandles, name: str, p: np.ndarray) -> None:
        """Gizmo ``name`` is at ``p`` (its point, world m): pull the handle there."""
        if name not in tab.dragging:
            return
        if name == "hand_floor":
            p = np.array([p[0], p[1], tab.floor_z])  # the floor moves the hand at its height
        self.app.drag_to(tab.client.client_id, _HANDLE_OF.get(name, name), p)

    def _end(self, tab: _TabHandles, name: str) -> None:
        if name in tab.dragging:
            tab.dragging.discard(name)
            self.app.drag_end(tab.client.client_id, _HANDLE_OF.get(name, name))
            self._orient(tab)

    # -- a press on the arm that lands on a square ----------------------------------------------
    def take_press(self, client_id: int, phase: str, screen: np.ndarray, pointer: np.ndarray) -> bool:
        """Route a press on a link that lies under one of the tab's squares to that square.

        The squares are drawn in front of everything, but the browser hands a press to the
        nearest object it hits, which may be the link behind a square: what one sees on top
        must be what one drags. ``screen`` is the press in OpenCV screen coordinates (0..1),
        ``pointer`` the pointer on the camera-facing plane through the pressed point (world,
        m). Returns True if the press is (or was, for its updates and end) a square's drag:
        the pointer's ray from the camera is intersected with that square's plane, and the
        handle's point follows the square as in a drag of the square itself."""
        with self._lock:
            tab = self._tabs.get(client_id)
        if tab is None:
            return False
        if phase == "start":
            name = self._square_under(tab, np.asarray(screen, float))
            if name is None:
                return False
            centre, normal = self._square(tab, name)
            tab.pressed = (name, centre, normal)
            self._start(tab, name)
            return True
        if tab.pressed is None:
            return False
        name, centre, normal = tab.pressed
        if phase == "update" and name in tab.dragging:
            cam = np.asarray(tab.client.camera.position, float)
            ray = np.asarray(pointer, float) - cam
            denom = float(ray @ normal)
            if abs(denom) > 1e-9:
                hit = cam + ray * float((centre - cam) @ normal) / denom
                point0 = tab.shown[name]
                target = point0 + (hit - centre)
                g = tab.floor if name == "hand_floor" else tab.gizmos[name]
                g.position = (float(target[0]), float(target[1]), float(target[2]))  # the square follows
                self._to(tab, name, target)
        elif phase == "end":
            tab.pressed = None
            self._end(tab, name)
        return True

    def _offset(self, tab: _TabHandles, name: str) -> np.ndarray:
        """World offset of gizmo ``name``'s square from its point (module docstring)."""
        if name == "hand_floor":
            return SQUARE_AT * HANDLE_SCALE * np.array([1.0, 1.0, 0.0])
        cam = tab.client.camera
        f, r, u = camera_axes(cam.position, cam.look_at, cam.up_direction)
        return handle_frame(name, f, r, u)[1]

    def _square(self, tab: _TabHandles, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(centre, plane normal) of the square of gizmo ``name`` now (world)."""
        cam = tab.client.camera
        f, _, _ = camera_axes(cam.position, cam.look_at, cam.up_direction)
        normal = np.array([0.0, 0.0, 1.0]) if name == "hand_floor" else f
        return tab.shown[name] + self._offset(tab, name), normal

    def _square_under(self, tab: _TabHandles, screen: np.ndarray) -> str | None:
        """The gizmo whose square contains the screen point (OpenCV 0..1), nearest centre first."""
        cam = tab.client.camera
        try:
            f, r, u = camera_axes(cam.position, cam.look_at, cam.up_direction)
            t, aspect = float(np.tan(cam.fov / 2.0)), float(cam.aspect)
        except Exception:  # the camera state has not arrived yet
            return None
        pos = np.asarray(cam.position, float)

        def to_screen(x: np.ndarray) -> np.ndarray:
            d = x - pos
            z = max(float(d @ f), 1e-6)
            return np.array([(d @ r / (z * t * aspect) + 1) / 2, (1 - d @ u / (z * t)) / 2])

        best: tuple[float, str] | None = None
        half = 0.5 * SQUARE_WIDTH * HANDLE_SCALE
        for name in (*tab.gizmos, "hand_floor"):
            if name not in tab.shown:
                continue
            centre, normal = self._square(tab, name)
            a = np.cross(normal, r if abs(float(normal @ r)) < 0.9 else u)
            a /= np.linalg.norm(a)
            b = np.cross(normal, a)
            corners = [to_screen(centre + half * (sa * a + sb * b)) for sa in (-1, 1) for sb in (-1, 1)]
            lo, hi = np.min(corners, axis=0), np.max(corners, axis=0)
            if np.all(screen >= lo) and np.all(screen <= hi):
                dist = float(np.linalg.norm(screen - to_screen(centre)))
                if best is None or dist < best[0]:
                    best = (dist, name)
        return None if best is None else best[1]

    # -- per frame -------------------------------------------------------------------------------
    def update(self, points: dict[str, np.ndarray]) -> None:
        """Put every tab's handles on their points (m), except the ones that tab drags now."""
        with self._lock:
            tabs = list(self._tabs.values())
        for tab in tabs:
            for name, g in tab.gizmos.items():
                self._place(tab, name, g, points[name])
            hand = points["hand"]
            self._place(tab, "hand_floor", tab.floor, np.array([hand[0], hand[1], FLOOR_Z]))

    @staticmethod
    def _place(tab: _TabHandles, name: str, g: viser.TransformControlsHandle, p: np.ndarray) -> None:
        if name in tab.dragging:
            return
        last = tab.shown.get(name)
        if last is None or float(np.max(np.abs(last - p))) > 1e-4:
            g.position = (float(p[0]), float(p[1]), float(p[2]))
            tab.shown[name] = p.copy()
