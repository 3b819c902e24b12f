"""Run a learner's ``fit`` in a separate process, stream its progress, cancel it at any moment.

Why a process: a fit is CPU-bound numpy; in a thread it would stall a web server's event loop
and could not be stopped. The child is started with the ``spawn`` context (safe from a parent
that has threads, unlike ``fork``) and talks to the caller over one ``multiprocessing`` pipe:

    child → caller:  ("progress", FitProgress fields) … then exactly one of
                     ("done", config, arrays, FitResult fields)    — the exported parameters
                     ("error", exception class name, message)

Nothing is written to disk by the child; the trained learner is rebuilt in the caller from the
exported parameters, so a cancel or a crash can never leave a half-written file. The dataset is
validated in the caller *before* the child starts, so bad data is a :class:`DatasetError` at
construction time. A child that dies without a final message (``os._exit``, a signal, an
out-of-memory kill) becomes a :class:`TrainingError` in the caller, never a hang.

The worker is the browser tool's way to train, so its fits start from :data:`TOOL_START` — for
the reservoir the documented fast start (:data:`~flexirob_core.learning.reservoir.FAST_START`,
docs/reservoir.md: the paper's criterion in well under a second on taught sessions where Table
I's start needs up to ≈ 900 epochs). The caller's options override it; ``tool_start=False`` gives
the learner's own defaults (the paper's values, as ``flexirob reproduce`` uses them). Every
worker's fit has a wall-time budget (``budget_s``, default :data:`TOOL_BUDGET_S`): a fit that
cannot meet its criterion in time stops, keeps its best epoch and says so in its result
(:meth:`~flexirob_core.learning.base.FitResult.describe`).

Use::

    w = TrainingWorker("reservoir", x, q, {"seed": 1}).start()
    for p in w.progress():          # or: w.poll(callback) from a GUI timer, or w.wait(callback)
        print(p.epoch, p.mse)
    learner = w.learner
"""

from __future__ import annotations

import dataclasses
import multiprocessing as mp
import threading
import time
from collections.abc import Callable, Iterator
from typing import TYPE_CHECKING, Any, TypeAlias, cast

import numpy as np

from flexirob_core import errors
from flexirob_core.errors import FlexirobError, LearnerError, TrainingCancelled, TrainingError
from flexirob_core.learning.base import (
    FitProgress,
    FitResult,
    Learner,
    check_budget,
    fit_within,
    learner_class,
    validate_dataset,
)
from flexirob_core.learning.reservoir import FAST_START

if TYPE_CHECKING:
    from multiprocessing.connection import Connection
    from multiprocessing.context import DefaultContext, ForkContext, ForkServerContext, SpawnContext
    from multiprocessing.process import BaseProcess

    # What ``mp.get_context(name)`` returns for a start method: a context with a ``Process``
    # class (the stubs type a context chosen by a runtime string as BaseContext, which has none).
    _StartContext: TypeAlias = DefaultContext | SpawnContext | ForkContext | ForkServerContext

TOOL_START: dict[str, dict[str, Any]] = {"reservoir": dict(FAST_START)}
"""Options a worker's fit starts from, per learner, under the caller's options (module docstring)."""

TOOL_BUDGET_S = 20.0
"""Wall-time budget of a worker's fit, s, unless the caller gives another (the browser tool's)."""

CANCEL_GRACE_S = 0.4
"""Seconds between SIGTERM and SIGKILL on cancel; the child is gone well within 1 s."""


def _child_main(
    conn: Connection, name: str, options: dict[str, Any], x: np.ndarray, q: np.ndarray, budget_s: float | None = None
) -> None:
    """Entry point of the child process (top level so that ``spawn`` can import it)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C belongs to the caller, who cancels us
    try:
        learner = learner_class(name)(**options)
        result = fit_within(learner, x, q, lambda p: conn.send(("progress", dataclasses.asdict(p))), budget_s)
        config, arrays = learner.export_params()
        conn.send(("done", config, arrays, dataclasses.asdict(result)))
    except BaseException as exc:  # report everything; the caller decides what it means
        try:
            conn.send(("error", type(exc).__name__, str(exc)))
        except Exception:
            pass
    finally:
        conn.close()


class TrainingWorker:
    """One background training run (see the module docstring). Thread-safe."""

    def __init__(
        self,
        learner: str,
        x: np.ndarray,
        q: np.ndarray,
        options: dict[str, Any] | None = None,
        context: str = "spawn",
        *,
        tool_start: bool = True,
        budget_s: float | None = TOOL_BUDGET_S,
    ) -> None:
        learner_class(learner)  # unknown name → LearnerError now, not in the child
        self.budget_s = check_budget(budget_s, "the training budget")  # out of bounds → LearnerError now
        self.x, self.q = validate_dataset(x, q)  # bad data → DatasetError now
        self.learner_name = learner
        start = TOOL_START.get(learner, {}) if tool_start else {}
        self.options = {**start, **(options or {})}
        self._ctx = cast("_StartContext", mp.get_context(context))
        self._lock = threading.RLock()
        self._proc: BaseProcess | None = None
        self._conn: Connection | None = None
        self.state = "pending"  # pending → running → done | failed | cancelled
        self.latest: FitProgress | None = None
        self.result: FitResult | None = None
        self._learner: Learner | None = None
        self._error: FlexirobError | None = None
        self._started_at = 0.0

    # --- lifecycle ---------------------------------------------------------------------------
    def start(self) -> TrainingWorker:
        with self._lock:
            if self.state != "pending":
                raise LearnerError(f"training worker already {self.state}")
            parent, child = self._ctx.Pipe(duplex=False)
            self._proc = self._ctx.Process(
                target=_child_main,
                name=f"flexirob-train-{self.learner_name}",
                args=(child, self.learner_name, self.options, self.x, self.q, self.budget_s),
                daemon=True,
            )
            self._started_at = time.monotonic()
            self._proc.start()
            child.close()  # only the child holds the sending end now: EOF means it is gone
            self._conn = parent
            self.state = "running"
        return self

    def cancel(self) -> None:
        """Stop the run now: the child process is terminated (killed if needed) and joined."""
        with self._lock:
            if self.state not in ("pending", "running"):
                return
            self._stop_process()
            self.state = "cancelled"
            self._error = TrainingCancelled("training was cancelled")

    def _stop_process(self) -> None:
        proc = self._proc
        if proc is not None and proc.is_alive():
            proc.terminate()
            proc.join(CANCEL_GRACE_S)
            if proc.is_alive():
                proc.kill()
                proc.join(1.0)
        self._close()

    def _join_child(self, timeout: float) -> int | None:
        """Wait up to ``timeout`` s for the child to exit; its exit code (None: still running)."""
        if self._proc is None:  # only before start(); every caller runs after it
            return None
        self._proc.join(timeout)
        return self._proc.exitcode

    def _close(self) -> None:
        if self._conn is not None:
            self._conn.close()
            self._conn = None
        if self._proc is not None and not self._proc.is_alive():
            self._proc.join(0)

    @property
    def running(self) -> bool:
        return self.state == "running"

    @property
    def pid(self) -> int | None:
        return None if self._proc is None else self._proc.pid

    @property
    def elapsed_s(self) -> float:
        return 0.0 if not self._started_at else time.monotonic() - self._started_at

    # --- messages ----------------------------------------------------------------------------
    def poll(self, callback: Callable[[FitProgress], None] | None = None, timeout: float = 0.0) -> list[FitProgress]:
        """Handle the messages that arrived (waiting up to ``timeout`` s for the first one).

        ``callback`` is invoked in the calling thread for each progress report. Returns the
        reports handled. After the final message :attr:`state` is ``done`` or ``failed``.
        """
        got: list[FitProgress] = []
        with self._lock:
            if self.state != "running":
                return got
            wait = timeout
            while self._conn is not None and self._conn.poll(wait):
                wait = 0.0
                try:
                    msg = self._conn.recv()
                except (EOFError, OSError):
                    self._fail_crashed()
                    break
                kind = msg[0]
                if kind == "progress":
                    p = FitProgress(**msg[1])
                    self.latest = p
                    got.append(p)
                elif kind == "done":
                    self._finish(msg[1], msg[2], msg[3])
                    break
                elif kind == "error":
                    self._fail(msg[1], msg[2])
                    break
        for p in got:
            if callback is not None:
                callback(p)
        return got

    def _finish(self, config: dict, arrays: dict, result: dict) -> None:
        try:
            self._learner = learner_class(self.learner_name).import_params(config, arrays)
            self.result = FitResult(**{**result, "mse_history": tuple(result["mse_history"])})
            self.state = "done"
        except FlexirobError as exc:
            self._error = TrainingError(f"the trained parameters could not be imported: {exc}")
            self.state = "failed"
        self._join_child(1.0)
        self._close()

    def _fail(self, cls_name: str, message: str) -> None:
        cls = getattr(errors, cls_name, None)
        if isinstance(cls, type) and issubclass(cls, FlexirobError):
            self._error = cls(message)  # DatasetError, LearnerError … keep their meaning
        else:
            self._error = TrainingError(f"training failed: {cls_name}: {message}")
        self.state = "failed"
        self._join_child(1.0)
        self._stop_process()

    def _fail_crashed(self) -> None:
        code = self._join_child(1.0)
        self._error = TrainingError(f"the training process died unexpectedly (exit code {code})")
        self.state = "failed"
        self._stop_process()

    # --- blocking helpers --------------------------------------------------------------------
    def progress(self, interval: float = 0.1) -> Iterator[FitProgress]:
        """Yield progress reports until the run ends; then raise its error, if any."""
        while True:
            yield from self.poll(timeout=interval)
            if self.state != "running":
                break
        self._raise_if_failed()

    def wait(self, callback: Callable[[FitProgress], None] | None = None, timeout: float | None = None) -> Learner:
        """Block (calling ``callback`` per report) until done; return the trained learner.

        Raises the run's error (:class:`DatasetError`, :class:`TrainingCancelled`,
        :class:`TrainingError` …) or :class:`TrainingError` after ``timeout`` seconds (the run
        keeps going; call :meth:`cancel` to stop it).
        """
        deadline = None if timeout is None else time.monotonic() + timeout
        while self.state == "running":
            if deadline is not None and time.monotonic() > deadline:
                raise TrainingError(f"training did not finish within {timeout} s")
            self.poll(callback, timeout=0.1)
        if self.state == "pending":
            raise LearnerError("training worker was not started")
        return self.learner

    def _raise_if_failed(self) -> None:
        if self._error is not None:
            raise self._error

    @property
    def learner(self) -> Learner:
        """The trained learner; raises the run's error if it did not finish successfully."""
        self._raise_if_failed()
        if self._learner is None:
            raise LearnerError(f"training is {self.state}, no trained learner yet")
        return self._learner

    @property
    def error(self) -> FlexirobError | None:
        return self._error

    def __enter__(self) -> TrainingWorker:
        return self

    def __exit__(self, *exc: object) -> None:
        self.cancel()
