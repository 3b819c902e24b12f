"""The robot drawn link by link, each link a node one can take hold of where one clicks.

One frame node per link (``/robot/<link>``) carries that link's visual geometry from the URDF
(one mesh per geometry, placed in the link's frame once); per frame only the links' poses
(base → link, from the URDF's forward kinematics) are sent. Every movable link's meshes take
viser's scene-node drags: pressing on a link and moving the pointer grabs the link *at the
point under the pointer* (``SceneNodeDragEvent.start_position``, world) and pulls that point
toward the pointer projected on the plane through it facing the camera
(``end_position``) — two dimensions at once, as the mouse moves. What a grab does is the
caller's (``on_grab(LinkPress)``); here it is only drawing and events. ``on_grab`` is called
on viser's event loop, in the order the tab sent the events, and must return at once (hand the
press to a :class:`app.gestures.GestureQueue`).

Only public viser API (scene frames, ``add_mesh_trimesh``, ``on_drag``) and yourdfpy's URDF.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
import trimesh
import viser
import viser.transforms as vtf
import yourdfpy


@dataclass(frozen=True)
class LinkPress:
    """One event of a press-and-drag on a link (viser's ``SceneNodeDragEvent``, world m)."""

    client_id: int
    link: str
    phase: str  # "start" | "update" | "end"
    point: np.ndarray  # the pressed point on the link's surface (live: it moves with the link)
    pointer: np.ndarray  # the pointer on the camera-facing plane through the pressed point
    screen: np.ndarray  # where the press began on the screen, OpenCV coordinates 0..1


GrabCallback = Callable[[LinkPress], None]


def load_urdf(path: Path, visual: bool, collision: bool) -> yourdfpy.URDF:
    """The URDF with its visual and/or collision scene (meshes relative to the file)."""
    return yourdfpy.URDF.load(
        path,
        build_scene_graph=visual,
        build_collision_scene_graph=collision,
        load_meshes=visual,
        load_collision_meshes=collision,
        filename_handler=partial(yourdfpy.filename_handler_magic, dir=path.parent),
    )


def meshes_per_link(urdf: yourdfpy.URDF, collision: bool) -> dict[str, list[trimesh.Trimesh]]:
    """Each link's geometries, each already placed in its link's frame."""
    scene = urdf.collision_scene if collision else urdf.scene
    assert scene is not None
    parents = scene.graph.transforms.parents
    per_link: dict[str, list[trimesh.Trimesh]] = {}
    for geom, mesh in scene.geometry.items():
        link = parents[geom]
        m = mesh.copy()
        m.apply_transform(urdf.get_transform(geom, link, collision_geometry=collision))
        per_link.setdefault(link, []).append(m)
    return per_link


class RobotMeshes:
    """See the module docstring. ``movable`` = the links one may grab (not the fixed base)."""

    def __init__(
        self,
        server: viser.ViserServer,
        urdf_path: Path,
        movable: tuple[str, ...],
        on_grab: GrabCallback | None = None,
        root: str = "/robot",
    ) -> None:
        self.urdf = load_urdf(urdf_path, visual=True, collision=False)
        self.frames: dict[str, viser.FrameHandle] = {}
        self.meshes: dict[str, list[Any]] = {}
        for link, meshes in meshes_per_link(self.urdf, collision=False).items():
            frame = server.scene.add_frame(f"{root}/{link}", show_axes=False)
            self.frames[link] = frame
            self.meshes[link] = [server.scene.add_mesh_trimesh(f"{root}/{link}/g{k}", m) for k, m in enumerate(meshes)]
        self._sent: dict[str, np.ndarray] = {}  # the last pose sent per link (base → link)
        self._on_grab = on_grab
        for link in movable:
            for node in self.meshes.get(link, []):
                self._wire(link, node)

    def _wire(self, link: str, node: Any) -> None:
        on_grab = self._on_grab
        if on_grab is None:
            return

        @node.on_drag
        async def _(event: Any) -> None:  # awaited in message order (app/gestures.py)
            on_grab(
                LinkPress(
                    int(event.client_id),
                    link,
                    str(event.phase),
                    np.asarray(event.start_position, float),
                    np.asarray(event.end_position, float),
                    np.asarray(event.start_screen_pos, float),
                )
            )

    def update(self, q: np.ndarray) -> None:
        """Move every link to posture ``q`` (rad). Only links whose pose changed are sent (each
        pose is two messages to every tab; a wrist motion leaves the upper arm where it was)."""
        self.urdf.update_cfg(np.asarray(q, float))
        base = self.urdf.base_link
        for link, frame in self.frames.items():
            T = self.urdf.get_transform(link, base)
            last = self._sent.get(link)
            if last is not None and float(np.max(np.abs(T - last))) < 1e-6:
                continue
            self._sent[link] = T.copy()
            frame.wxyz = tuple(vtf.SO3.from_matrix(T[:3, :3]).wxyz)
            frame.position = tuple(T[:3, 3])
