"""A drag's events reach the façade in the order the browser sent them (app/gestures.py).

viser awaits an async callback in message order on its event loop and hands a sync one to its
thread pool, fire and forget (its ``_handle_node_drag`` docstring). ``dispatch`` below does the
same, so these tests see what a busy server does: a slow ``drag_start`` (the façade waits for
the simulation's lock) must not lose the updates behind it nor let an older position win.
"""

from __future__ import annotations

import asyncio
import inspect
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from types import SimpleNamespace

import numpy as np
import pytest

from app.gestures import GestureQueue
from app.handles import TabHandles, _TabHandles
from app.robot_meshes import RobotMeshes


class Gizmo:
    """A transform control's callbacks and position, as viser's handle keeps them."""

    def __init__(self) -> None:
        self.position, self.wxyz = (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0)
        self.callbacks: dict[str, list] = {"start": [], "update": [], "end": []}

    def on_drag_start(self, cb):
        self.callbacks["start"].append(cb)
        return cb

    def on_update(self, cb):
        self.callbacks["update"].append(cb)
        return cb

    def on_drag_end(self, cb):
        self.callbacks["end"].append(cb)
        return cb


async def dispatch(pool: ThreadPoolExecutor, callbacks, event) -> None:
    """viser's rule: await a coroutine function, submit anything else to the thread pool (whose
    threads start in no particular order: here up to 2 ms late, at random)."""
    for cb in callbacks:
        if inspect.iscoroutinefunction(cb):
            await cb(event)
        else:
            delay = 0.002 * np.random.default_rng().random()
            pool.submit(lambda cb=cb, delay=delay: (time.sleep(delay), cb(event)))


class SlowApp:
    """The façade's drag API; ``drag_start`` takes a while, as under the simulation's lock."""

    def __init__(self, start_s: float = 0.1) -> None:
        self.start_s, self.calls, self.lock = start_s, [], threading.Lock()

    def drag_start(self, client_id, handle):
        time.sleep(self.start_s)
        with self.lock:
            self.calls.append(("start", handle))

    def drag_to(self, client_id, handle, p):
        time.sleep(0.002 * np.random.default_rng().random())  # jitter: threads would interleave
        with self.lock:
            self.calls.append(("to", handle, tuple(float(v) for v in p)))

    def drag_end(self, client_id, handle):
        with self.lock:
            self.calls.append(("end", handle))

    def handle_position(self, name):
        return np.zeros(3)

    def say(self, text):
        with self.lock:
            self.calls.append(("say", text))


def test_the_queue_runs_handlers_one_at_a_time_in_submission_order():
    q, seen, running = GestureQueue(), [], []
    overlap = []

    def handler(k):
        running.append(k)
        overlap.append(len(running) > 1)
        time.sleep(0.05 if k == 0 else 0.001)
        seen.append(k)
        running.remove(k)

    for k in range(20):
        q.submit(handler, k)
    assert q.drain(10)
    assert seen == list(range(20)) and not any(overlap)
    q.close()


def test_a_failing_handler_is_reported_and_the_next_event_still_runs():
    errors, seen = [], []
    q = GestureQueue(on_error=errors.append)
    q.submit(lambda: 1 / 0)
    q.submit(seen.append, "next")
    assert q.drain(5)
    assert seen == ["next"]
    assert errors == ["gesture handler failed: ZeroDivisionError: division by zero"]
    q.close()


@pytest.mark.parametrize("start_s", [0.0, 0.1])
def test_every_update_of_a_gizmo_drag_reaches_the_facade_in_order(start_s):
    app, gestures = SlowApp(start_s), GestureQueue()
    handles = TabHandles.__new__(TabHandles)
    handles.app, handles._tabs, handles._lock = app, {}, threading.Lock()
    handles._on_received, handles._gestures = lambda name: None, gestures
    g = Gizmo()
    tab = _TabHandles(SimpleNamespace(client_id=1), {"hand": g}, Gizmo())
    handles._wire(tab, "hand", g)
    positions = [(0.5 + 0.01 * k, 0.0, 0.4) for k in range(1, 16)]

    async def drag():
        with ThreadPoolExecutor(8) as pool:  # viser's thread pool
            await dispatch(pool, g.callbacks["start"], None)
            for p in positions:
                g.position = p  # viser sets the handle's pose, then fires the update
                await dispatch(pool, g.callbacks["update"], None)
            await dispatch(pool, g.callbacks["end"], None)

    asyncio.run(drag())
    assert gestures.drain(10)
    kinds = [c[0] for c in app.calls]
    assert kinds == ["start"] + ["to"] * len(positions) + ["end"], kinds
    assert [c[2] for c in app.calls[1:-1]] == positions  # none lost, none out of order
    gestures.close()


def test_a_press_on_a_link_reaches_the_grab_in_order():
    gestures, presses = GestureQueue(), []

    def link_pressed(press):
        if press.phase == "start":
            time.sleep(0.1)  # the façade attaching the grab
        presses.append((press.phase, tuple(press.pointer)))

    meshes = RobotMeshes.__new__(RobotMeshes)
    meshes._on_grab = gestures.in_order(link_pressed)
    node = SimpleNamespace(callbacks=[])
    node.on_drag = lambda cb: node.callbacks.append(cb) or cb
    meshes._wire("lwr_arm_3_link", node)

    def event(phase, k):
        return SimpleNamespace(
            client_id=2,
            phase=phase,
            start_position=(0.3, 0.0, 0.6),
            end_position=(0.3 + 0.01 * k, 0.0, 0.6),
            start_screen_pos=(0.5, 0.5),
        )

    phases = ["start"] + ["update"] * 10 + ["end"]

    async def drag():
        with ThreadPoolExecutor(8) as pool:
            for k, phase in enumerate(phases):
                await dispatch(pool, node.callbacks, event(phase, k))

    asyncio.run(drag())
    assert gestures.drain(10)
    assert [p for p, _ in presses] == phases
    assert [x for (_, (x, _, _)) in presses] == pytest.approx([0.3 + 0.01 * k for k in range(len(phases))])
    gestures.close()
