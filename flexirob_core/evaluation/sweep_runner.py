"""Run a sweep on Dask distributed — the only module of flexirob that imports dask.

Without a scheduler address an embedded :class:`distributed.LocalCluster` starts (one worker
process per core, one thread each, bound to 127.0.0.1, no dashboard); with one, the client
connects to any running Dask cluster (``dask scheduler`` + ``dask worker``, dask-jobqueue…).

Fault tolerance: a task that raises is retried ``spec.retries`` times (Dask's ``retries``);
a task whose worker dies is rescheduled by the scheduler on another worker (up to
``distributed.scheduler.allowed-failures``, default 3). Each result is written atomically to
DIR/raw/<key>.json as it arrives, and results.csv rewritten (atomically) from them, so an
interrupted sweep loses only the tasks that were still running; a rerun skips every task whose
result exists (:class:`flexirob_core.evaluation.sweep.ResultStore`).
"""

from __future__ import annotations

import contextlib
import logging
import os
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

from flexirob_core.errors import SweepError
from flexirob_core.evaluation.sweep import (
    ResultStore,
    SweepSpec,
    SweepTask,
    TaughtSetup,
    expand,
    run_baseline,
    run_study_task,
    run_table2_cell,
    teach_setup,
)

Progress = Callable[[str], None]


@dataclass
class SweepOutcome:
    """What a run did: tasks in the grid, found done before, run now, failed; wall time (s)."""

    total: int
    skipped: int
    ran: int
    failed: int
    wall_s: float
    table: Path


def _duration(s: float) -> str:
    s = max(0.0, s)
    if s < 90:
        return f"{s:.0f} s"
    if s < 5400:
        return f"{s / 60:.1f} min"
    return f"{s / 3600:.1f} h"


def progress_line(done: int, total: int, skipped: int, failed: int, elapsed: float) -> str:
    """ "done/total", the share, elapsed time and an ETA from this run's mean time per task."""
    ran = done - skipped
    remaining = total - done - failed
    eta = elapsed / ran * remaining if ran > 0 else None
    width = 20
    filled = int(width * done / total) if total else width
    bar = "#" * filled + "." * (width - filled)
    parts = [f"sweep [{bar}] {done}/{total} tasks"]
    if skipped:
        parts.append(f"{skipped} from earlier runs")
    if failed:
        parts.append(f"{failed} failed")
    parts.append(f"elapsed {_duration(elapsed)}")
    parts.append("ETA —" if eta is None else f"ETA {_duration(eta)}")
    return " · ".join(parts)


@contextlib.contextmanager
def dask_client(scheduler: str | None = None, n_workers: int | None = None) -> Iterator:
    """A Dask client: on ``scheduler`` (an address) or on an embedded LocalCluster."""
    from distributed import Client, LocalCluster

    if scheduler is not None:
        try:
            client = Client(scheduler, timeout="20s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise SweepError(f"--scheduler {scheduler}: cannot connect: {exc}") from None
        try:
            yield client
        finally:
            client.close()
        return
    workers = n_workers or os.cpu_count() or 1
    cluster = LocalCluster(
        n_workers=workers,
        threads_per_worker=1,  # our tasks are single-threaded CPU work: one process per core
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
        silence_logs=logging.ERROR,
    )
    try:
        client = Client(cluster)
        try:
            yield client
        finally:
            client.close()
    finally:
        cluster.close()


def _submit(client, todo: list[SweepTask], retries: int, store: ResultStore) -> tuple[dict, dict, int]:
    """Futures of the tasks' results; Table II cells depend on shared teach / baseline futures.

    Returns (cell/study futures → task, new teach futures → teach key, taught sessions reused
    from ``store``): a session taught before is sent to the workers instead of taught again."""
    teach: dict[str, object] = {}
    baseline: dict[str, object] = {}
    futures = {}
    new_teach = {}
    reused = 0
    for t in todo:
        if t.experiment == "study":
            fut = client.submit(run_study_task, t, key=f"flexirob-study-{t.key}", retries=retries, pure=False)
        else:
            tk = t.teach_key
            if tk not in teach and (known := store.taught(tk)) is not None:
                # A task returning its argument, not scatter: Dask can recompute it if the
                # worker holding it is lost.
                teach[tk] = client.submit(_as_taught, known, key=f"flexirob-taught-{tk}", pure=False)
                reused += 1
            if tk not in teach:
                teach[tk] = new_teach_future = client.submit(
                    teach_setup,
                    t.setup,
                    t.scene_text,
                    t.seed,
                    t.tutor_options,
                    key=f"flexirob-teach-{tk}",
                    retries=retries,
                    pure=False,
                )
                new_teach[new_teach_future] = tk
            bk = t.baseline_key
            if bk is not None and bk not in baseline:
                baseline[bk] = client.submit(
                    run_baseline,
                    teach[tk],
                    t.seed,
                    t.config["training_points"],
                    t.config["interpolation_points"],
                    key=f"flexirob-baseline-{bk}",
                    retries=retries,
                    pure=False,
                )
            fut = client.submit(
                run_table2_cell,
                t,
                teach[tk],
                baseline.get(bk) if bk is not None else None,
                key=f"flexirob-cell-{t.key}",
                retries=retries,
                pure=False,
            )
        futures[fut] = t
    # Only the cells (and new teachings, until stored) are held from here: Dask keeps a shared
    # teach/baseline result while a dependent cell still needs it, and recomputes it if the
    # worker holding it is lost.
    return futures, new_teach, reused


def _as_taught(taught: TaughtSetup) -> TaughtSetup:
    return taught


def _keep_taught(store: ResultStore, teach_key: str, fut, say: Progress) -> None:
    """Store a finished teaching (a failed one fails its cells, which report it)."""
    try:
        if fut.status == "finished":
            store.add_taught(teach_key, fut.result())
    except Exception as exc:  # a session that cannot be kept is taught again next run
        say(f"sweep: taught session {teach_key} not kept: {exc}")
    fut.release()


def run_sweep(
    spec: SweepSpec,
    out_dir: str | os.PathLike[str],
    scheduler: str | None = None,
    n_workers: int | None = None,
    progress: Progress | None = None,
    on_result: Callable[[dict, int, int], None] | None = None,
    spec_text: str | None = None,
) -> SweepOutcome:
    """Run every task of ``spec`` whose result is not in ``out_dir`` yet (module docstring).

    ``on_result(result, done, total)`` is called after each result has been stored.
    """
    from distributed import as_completed

    say = progress or (lambda line: None)
    t0 = time.perf_counter()
    tasks = expand(spec)
    store = ResultStore(out_dir)
    if spec_text is not None:
        store.write_spec(spec_text)
    todo = [t for t in tasks if t.key not in store]
    skipped = len(tasks) - len(todo)
    done, failed = skipped, 0
    table = store.write_table(tasks)
    say(progress_line(done, len(tasks), skipped, failed, 0.0))
    if todo:
        with dask_client(scheduler, n_workers) as client:
            futures, new_teach, reused = _submit(client, todo, spec.retries, store)
            if reused:
                say(f"sweep: {reused} taught session(s) reused from {store.dir / 'taught'}")
            for fut in as_completed([*futures, *new_teach]):
                if fut in new_teach:
                    _keep_taught(store, new_teach.pop(fut), fut, say)
                    continue
                task = futures.pop(fut)
                try:
                    result = fut.result()
                except Exception as exc:  # a failed task must not lose the others
                    failed += 1
                    store.fail(task, f"{type(exc).__name__}: {exc}")
                    say(f"sweep: task {task.key} ({task.setup or ''} {task.learner} seed {task.seed}) failed: {exc}")
                else:
                    store.add(result)
                    table = store.write_table(tasks)
                    done += 1
                    if on_result is not None:
                        on_result(result, done, len(tasks))
                fut.release()
                say(progress_line(done, len(tasks), skipped, failed, time.perf_counter() - t0))
    return SweepOutcome(len(tasks), skipped, done - skipped, failed, time.perf_counter() - t0, table)
