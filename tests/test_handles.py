"""The browser handles' geometry, without a browser: a press on a link that lands on a square
drags that square's handle, following the pointer in the square's plane (app/handles.py)."""

from __future__ import annotations

import threading
from types import SimpleNamespace

import numpy as np
import pytest

from app.handles import HANDLE_SCALE, SQUARE_AT, TabHandles, _TabHandles, camera_axes, handle_frame


class FakeApp:
    def __init__(self) -> None:
        self.calls: list[tuple] = []

    def drag_start(self, client_id, handle):
        self.calls.append(("start", handle))

    def drag_to(self, client_id, handle, p):
        self.calls.append(("to", handle, np.asarray(p, float)))

    def drag_end(self, client_id, handle):
        self.calls.append(("end", handle))

    def handle_position(self, name):
        return np.array([0.5, 0.0, 0.4])

    def say(self, text):
        self.calls.append(("say", text))


def _setup():
    camera = SimpleNamespace(
        position=np.array([1.6, -1.2, 1.1]), look_at=np.array([0.3, 0.0, 0.4]), up_direction=np.array([0, 0, 1.0])
    )
    camera.fov, camera.aspect = np.radians(60.0), 1.6
    client = SimpleNamespace(client_id=3, camera=camera)
    gizmo = lambda: SimpleNamespace(position=(0, 0, 0), wxyz=(1, 0, 0, 0))  # noqa: E731
    tab = _TabHandles(client, {"hand": gizmo(), "elbow": gizmo()}, gizmo())
    tab.shown = {
        "hand": np.array([0.5, 0.0, 0.4]),
        "elbow": np.array([0.1, 0.0, 0.7]),
        "hand_floor": np.array([0.5, 0.0, 0.002]),
    }
    handles = TabHandles.__new__(TabHandles)
    handles.app, handles._tabs, handles._lock = FakeApp(), {3: tab}, threading.Lock()
    return handles, tab, camera


def _screen(camera, x):
    f, r, u = camera_axes(camera.position, camera.look_at, camera.up_direction)
    d = np.asarray(x, float) - camera.position
    z, t = d @ f, np.tan(camera.fov / 2)
    return np.array([(d @ r / (z * t * camera.aspect) + 1) / 2, (1 - d @ u / (z * t)) / 2])


@pytest.mark.parametrize("name", ["hand", "elbow"])
def test_a_press_on_a_square_drags_its_handle_in_the_square_plane(name):
    handles, tab, camera = _setup()
    f, r, u = camera_axes(camera.position, camera.look_at, camera.up_direction)
    centre = tab.shown[name] + handle_frame(name, f, r, u)[1]
    assert handles.take_press(3, "start", _screen(camera, centre), centre)
    d = 0.04 * r - 0.03 * u  # 5 cm in the square's plane
    # The pointer on the plane through the (deeper) link point, on the ray through centre + d.
    pointer = camera.position + 1.3 * (centre + d - camera.position)
    assert handles.take_press(3, "update", _screen(camera, centre), pointer)
    assert handles.take_press(3, "end", _screen(camera, centre), pointer)
    kinds = [c[0] for c in handles.app.calls]
    assert kinds == ["start", "to", "end"] and handles.app.calls[0][1] == name
    np.testing.assert_allclose(handles.app.calls[1][2], tab.shown[name] + d, atol=1e-9)


def test_the_floor_square_moves_the_hand_on_the_floor_at_its_height():
    handles, tab, camera = _setup()
    centre = tab.shown["hand_floor"] + SQUARE_AT * HANDLE_SCALE * np.array([1.0, 1.0, 0.0])
    assert handles.take_press(3, "start", _screen(camera, centre), centre)
    d = np.array([-0.05, 0.03, 0.0])
    pointer = camera.position + 0.8 * (centre + d - camera.position)
    handles.take_press(3, "update", _screen(camera, centre), pointer)
    start, to = handles.app.calls[0], handles.app.calls[1]
    assert start == ("start", "hand") and to[1] == "hand"
    np.testing.assert_allclose(to[2], [0.5 + d[0], d[1], 0.4], atol=1e-9)  # at the height the drag began


def test_a_press_away_from_every_square_is_left_to_the_link():
    handles, _tab, camera = _setup()
    shoulder = np.array([0.0, 0.0, 0.3105])
    assert not handles.take_press(3, "start", _screen(camera, shoulder), shoulder)
    assert not handles.take_press(3, "update", _screen(camera, shoulder), shoulder)
    assert not handles.take_press(7, "start", np.array([0.5, 0.5]), shoulder)  # an unknown tab
    assert handles.app.calls == []
