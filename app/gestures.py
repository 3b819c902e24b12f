"""A drag's events handled in the order the browser sent them.

viser runs a plain (sync) callback in its thread pool, fire and forget: a drag's start, its
updates and its end can run in any order, at the same time (viser's own note on
``_handle_node_drag`` says so). For a drag that order is the meaning — an update that runs
before its start is dropped, an older pointer position that runs after a newer one pulls the
arm back to where the finger was. Under load (a busy machine, a tablet sending a burst of
touch moves) this is what a person sees as "the arm did not follow".

An ``async`` callback is awaited on viser's event loop in message order, but the façade's calls
take its lock, which the simulation holds while it steps: they must not run on the event loop.
So a :class:`GestureQueue` is both: viser calls an async callback, which hands the event to the
queue at once; one worker thread runs the handlers one after another, in that order.
"""

from __future__ import annotations

import threading
import traceback
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any


class GestureQueue:
    """Run handlers one at a time on one worker thread, first submitted first run.

    ``on_error(text)`` hears a handler's exception (one line); the queue goes on with the next
    event — one bad event must not stall every drag after it."""

    def __init__(self, on_error: Callable[[str], None] | None = None, name: str = "flexirob-gestures") -> None:
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix=name)
        self._on_error = on_error
        self._closed = threading.Event()

    def submit(self, handler: Callable[..., None], *args: Any) -> None:
        """Queue ``handler(*args)`` behind everything submitted before; returns at once."""
        if self._closed.is_set():
            return
        self._pool.submit(handler, *args).add_done_callback(self._report)

    def in_order(self, handler: Callable[[Any], None]) -> Callable[[Any], None]:
        """``handler`` as a function that queues its event and returns at once."""

        def queue_event(event: Any) -> None:
            self.submit(handler, event)

        return queue_event

    def drain(self, timeout: float = 5.0) -> bool:
        """Wait until every event submitted so far has been handled; False on timeout."""
        done = threading.Event()
        self.submit(done.set)
        return done.wait(timeout)

    def close(self) -> None:
        self._closed.set()
        self._pool.shutdown(wait=False, cancel_futures=True)

    def _report(self, future: Future) -> None:
        exc = None if future.cancelled() else future.exception()
        if exc is None:
            return
        line = f"gesture handler failed: {type(exc).__name__}: {exc}"
        if self._on_error is not None:
            self._on_error(line)
        else:
            traceback.print_exception(exc)
