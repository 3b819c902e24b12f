"""The soak driver: hours of simulated use of the browser tool's façade, faster than real time.

A headless :class:`~app.teaching_app.TeachingApp` (never ``start()``-ed) is stepped with
:meth:`~app.teaching_app.TeachingApp.advance` — the simulation thread's 10 ms chunks without
its wall-clock pacing — while a seeded random user works with it through the façade only:

* **teach** — pull hand, elbow and wrist (``drag_start`` / ``drag_to`` / ``drag_end``: spring
  forces on the simulated arm) along a smooth path into a training area's reference posture,
  let go, wait for impedance mode (recording), wiggle the hand through the hand spring, then
  ``finish_area`` (or ``discard``); now and then discard a finished area and ``undo_discard`` it;
* **hold** — leave the arm alone in holding mode for a while and measure how far the hand moves
  (the held arm's drift);
* **train** — ``start_training`` (a separate process, wall-clock time), then ``cancel_training``
  or wait until it completes, the simulation stepping meanwhile;
* **execute** — ``execute_stroke`` of a random stroke on the vertical plane, stepped until done;
* **export / import** — ``export_bytes``; ``import_bytes`` of the last export or of the shipped
  trained session (which bounds the data kept, as a user reloading a saved session does);
* **reset** and, rarely, a scene switch (A ↔ B) and back.

Every ``sample_every_s`` of simulated time a :class:`SoakSample` is taken: process RSS (MB),
the live journal's size and its bytes of dropped data, the sessions folder's size, areas /
samples / events / trajectories kept, threads, open file descriptors and child processes.
:func:`check` states the bounds.

The soak lowers two bounds so that hours exercise what would otherwise take days: the
journal is compacted once it holds :data:`SOAK_COMPACT_BYTES` of dropped data (not 16 MiB),
and the session keeps the newest :data:`SOAK_EVENTS_KEPT` events (not 10 000).

Drift: over every hold window (the arm in holding mode, no handle pulled, no mode change) the
hand's displacement ‖x(t₁) − x(t₀)‖ is recorded; the rate is Σ displacement / Σ hold time,
in mm per simulated hour. The holding mode is a joint position servo at the posture where the
arm stopped, so the expected drift is the numerical noise of the plant (≪ 1 µm).

Used by ``benchmarks/soak.py`` (the long run, a table) and ``tests/test_soak.py`` (a short one).
"""

from __future__ import annotations

import multiprocessing
import os
import random
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import app.teaching_app as teaching_app_module
import flexirob_core.persistence.journal as journal_module
from app.session_store import KEEP_PREVIOUS_BYTES, KEEP_PREVIOUS_FILES
from app.teaching_app import TeachingApp
from flexirob_core.cell.posture import reference_posture
from flexirob_core.cell.workcell import WorkCell
from flexirob_core.errors import AppError, CommandRefused, DatasetError, ExecutionRefused, UnreachableTarget
from flexirob_core.limits import JOURNAL_MAX_BYTES
from flexirob_core.persistence.journal import JOURNAL_NAME, _replay

ROOT = Path(__file__).resolve().parents[1]
BASE_SESSION = ROOT / "tests" / "data" / "trained_A.flexirob"  # the virtual tutor's session, trained

#: Refusals a user meets in normal use (each says why); any other exception fails the soak.
EXPECTED = (AppError, CommandRefused, DatasetError, ExecutionRefused, UnreachableTarget)

# Bounds the soak asserts (see check()).
RSS_MB_PER_HOUR = 50.0  # RSS growth after the warm-up, MB per simulated hour (slope)
RSS_GROWTH_MB = 100.0  # RSS growth after the warm-up, MB, at any sample
RSS_MAX_MB = 1000.0  # RSS at any sample
DRIFT_WINDOW_MM = 0.1  # hand displacement over one hold window, mm
DRIFT_MM_PER_HOUR = 1.0  # Σ displacement / Σ hold time, mm per simulated hour
TRAINING_WALL_S = 120.0  # longest wall time a training run may take before it is cancelled
SOAK_COMPACT_BYTES = 256 * 1024  # the journal's compaction bound in the soak (the app's: 16 MiB)
SOAK_EVENTS_KEPT = 300  # events the session keeps in the soak (the app's: 10 000)
# Dropped data a journal may hold at a sample: the bound plus what one area's recording and the
# records before the next autosave add (the autosave thread compacts, asynchronously).
DEAD_SLACK_BYTES = 2 * 1024 * 1024
# The sessions folder: the dated copies, the autosave, the journal (and a temporary file of either).
DIR_MAX_FILES = KEEP_PREVIOUS_FILES + 4


def rss_mb() -> float:
    """Resident set size of this process, MB (Linux /proc; 0.0 elsewhere)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return 0.0


def open_fds() -> int:
    try:
        return len(os.listdir("/proc/self/fd"))
    except OSError:
        return -1


def children() -> int:
    """Live child processes of this process other than multiprocessing's resource tracker (started
    once by the first ``spawn``): training workers running or not joined."""
    n = 0
    for p in Path("/proc").iterdir():
        try:
            if not p.name.isdigit() or (p / "stat").read_text().rsplit(")", 1)[1].split()[1] != str(os.getpid()):
                continue
            n += b"resource_tracker" not in (p / "cmdline").read_bytes()
        except (OSError, IndexError):
            continue  # it ended meanwhile
    return n


def dir_bytes(d: Path) -> tuple[int, int]:
    """(files, bytes) in folder ``d`` (not recursive)."""
    files = [p for p in d.iterdir() if p.is_file()]
    return len(files), sum(p.stat().st_size for p in files)


@dataclass
class SoakSample:
    sim_h: float  # simulated hours since the start
    wall_s: float
    rss_mb: float
    journal_bytes: int
    journal_dead: int  # bytes of records of dropped data in the live journal
    compactions: int  # compactions of the live journals so far
    dir_files: int
    dir_bytes: int
    areas: int
    samples: int
    events: int
    trajectories: int
    threads: int
    fds: int
    children: int


@dataclass
class SoakResult:
    samples: list[SoakSample] = field(default_factory=list)
    counts: dict[str, int] = field(default_factory=dict)
    refusals: dict[str, int] = field(default_factory=dict)
    drift_mm: list[tuple[float, float]] = field(default_factory=list)  # (window s, displacement mm)
    max_journal_bytes: int = 0
    max_journal_dead: int = 0
    compact_bytes: int = SOAK_COMPACT_BYTES
    events_kept: int = SOAK_EVENTS_KEPT
    children_after_close: int = 0  # training processes left once the app has closed
    warmup_h: float = 0.0  # simulated hours until the first round of every action had run
    journal_ok: bool = False  # the live journal replays to the app's session at the end
    journal_problem: str = ""

    @property
    def sim_hours(self) -> float:
        return self.samples[-1].sim_h if self.samples else 0.0

    @property
    def drift_rate_mm_per_h(self) -> float:
        hold_s = sum(w for w, _ in self.drift_mm)
        return 3600.0 * sum(d for _, d in self.drift_mm) / hold_s if hold_s > 0 else 0.0

    @property
    def max_drift_mm(self) -> float:
        return max((d for _, d in self.drift_mm), default=0.0)

    def rss_after_warmup(self, warmup_h: float) -> list[SoakSample]:
        return [s for s in self.samples if s.sim_h >= warmup_h]

    def rss_slope_mb_per_h(self, warmup_h: float) -> float:
        """Least-squares slope of RSS over simulated time after the warm-up, MB/h."""
        s = self.rss_after_warmup(warmup_h)
        if len(s) < 3 or s[-1].sim_h - s[0].sim_h <= 0:
            return 0.0
        t = np.array([x.sim_h for x in s])
        r = np.array([x.rss_mb for x in s])
        return float(np.polyfit(t, r, 1)[0])

    def table(self) -> str:
        head = (
            f"{'sim h':>6} {'wall s':>7} {'RSS MB':>7} {'journal KB':>10} {'dead KB':>7} {'cmp':>3} "
            f"{'dir files':>9} {'dir MB':>7} "
            f"{'areas':>5} {'samples':>7} {'events':>6} {'traj':>4} {'thr':>3} {'fds':>4} {'kids':>4}"
        )
        rows = [
            f"{s.sim_h:6.3f} {s.wall_s:7.0f} {s.rss_mb:7.1f} {s.journal_bytes / 1024:10.1f} "
            f"{s.journal_dead / 1024:7.1f} {s.compactions:3d} {s.dir_files:9d} "
            f"{s.dir_bytes / 1e6:7.2f} {s.areas:5d} {s.samples:7d} {s.events:6d} {s.trajectories:4d} "
            f"{s.threads:3d} {s.fds:4d} {s.children:4d}"
            for s in self.samples
        ]
        return "\n".join([head, *rows])


class SoakUser:
    """A seeded random user of ``app`` (see the module docstring); :meth:`run` drives it."""

    def __init__(self, app: TeachingApp, seed: int = 0, sample_every_s: float = 60.0) -> None:
        self.app = app
        self.rng = random.Random(seed)
        self.sample_every_s = sample_every_s
        self.result = SoakResult()
        self._sim_s = 0.0  # simulated seconds stepped by this driver
        self._next_sample = 0.0
        self._wall0 = time.perf_counter()
        self._kinematics: dict[str, WorkCell] = {}  # per scene: a cell for handle positions at a posture
        self._q_ref: dict[tuple[str, str], np.ndarray] = {}
        self._last_export: tuple[str, bytes] | None = None
        self._base = (BASE_SESSION.name, BASE_SESSION.read_bytes())

    # -- time ------------------------------------------------------------------------------
    def step(self, seconds: float) -> None:
        """Advance the simulation ``seconds`` (simulated), taking samples on the way."""
        left = seconds
        while left > 1e-9:
            dt = min(left, max(0.01, self._next_sample - self._sim_s), 1.0)
            self.app.advance(dt)
            self._sim_s += dt
            left -= dt
            if self._sim_s >= self._next_sample - 1e-9:
                self.sample()
                self._next_sample += self.sample_every_s

    def step_until(self, done: Callable[[], bool], timeout_s: float, chunk_s: float = 0.05) -> bool:
        """Advance until ``done()`` or ``timeout_s`` simulated seconds; whether it came true."""
        waited = 0.0
        while not done():
            if waited >= timeout_s:
                return False
            self.step(chunk_s)
            waited += chunk_s
        return True

    def sample(self) -> None:
        app = self.app
        session = app.session()
        journal = app.store.dir / JOURNAL_NAME
        jb = journal.stat().st_size if journal.is_file() else 0
        self.result.max_journal_bytes = max(self.result.max_journal_bytes, jb)
        live = app.store.open_journals()
        dead = max((j.dead_bytes for j in live), default=0)
        self.result.max_journal_dead = max(self.result.max_journal_dead, dead)
        compactions = app.store.compactions
        files, size = dir_bytes(app.store.dir)
        self.result.samples.append(
            SoakSample(
                sim_h=self._sim_s / 3600.0,
                wall_s=time.perf_counter() - self._wall0,
                rss_mb=rss_mb(),
                journal_bytes=jb,
                journal_dead=dead,
                compactions=compactions,
                dir_files=files,
                dir_bytes=size,
                areas=len(session.areas),
                samples=session.sample_count,
                events=len(session.events),
                trajectories=len(app.trajectories),
                threads=threading.active_count(),
                fds=open_fds(),
                children=children(),
            )
        )

    # -- the user's actions ----------------------------------------------------------------
    def _mode(self) -> str:
        return self.app.status()["mode"]

    def _kin(self) -> WorkCell:
        name = self.app.scene_name
        if name not in self._kinematics:
            self._kinematics[name] = WorkCell(self.app.scene)  # only for where the handles are at a posture
        return self._kinematics[name]

    def teach(self) -> None:
        """Pull the arm into a training area's posture, let go, wiggle the hand while it records."""
        app, rng = self.app, self.rng
        if self._mode() not in ("holding", "training"):
            return
        kin = self._kin()
        area = rng.choice(sorted(app.scene.training_areas))
        key = (app.scene_name, area)
        if key not in self._q_ref:
            self._q_ref[key] = reference_posture(kin.robot, app.scene, area)
        q_ref = self._q_ref[key] + np.array([rng.gauss(0.0, 0.005) for _ in range(7)])
        q0 = app.snapshot().q
        handles = ("hand", "elbow", "wrist")
        client = 9
        for n in handles:
            app.drag_start(client, n)
        try:
            for a in np.linspace(0.0, 1.0, 80):
                q = q0 + (3 * a**2 - 2 * a**3) * (q_ref - q0)
                for n in handles:
                    app.drag_to(client, n, kin.handles[n].point.position(kin.robot, q))
                self.step(0.025)
            goal = kin.handles["hand"].point.position(kin.robot, q_ref)
            self.step_until(lambda: bool(np.linalg.norm(app.handle_position("hand") - goal) < 0.01), 10.0)
            self.step(1.0)  # let the arm settle on the springs before letting go
        finally:
            for n in handles:
                app.drag_end(client, n)
        if not self.step_until(lambda: self._mode() == "impedance", 5.0):
            self._count("teach: no recording")  # e.g. training runs: the arm holds, nothing records
            return
        u = np.linspace(0, 4 * np.pi, 80)
        offsets = 0.015 * np.stack([np.sin(u), np.cos(u) - 1, 0.5 * np.sin(0.5 * u)], axis=1)
        app.drag_start(client, "hand")
        try:
            h0 = app.handle_position("hand")
            for d in offsets:
                app.drag_to(client, "hand", h0 + d)
                self.step(0.025)
        finally:
            app.drag_end(client, "hand")
        self.step(0.3)
        if rng.random() < 0.75:
            app.finish_area()
            self._count("area finished")
            if rng.random() < 0.2:
                app.discard()  # the finished area …
                self._count("area discarded")
                if rng.random() < 0.5:
                    app.undo_discard()  # … and back
                    self._count("area undone")
        else:
            app.discard()
            self._count("recording discarded")

    def hold(self, seconds: float) -> None:
        """Leave the arm alone in holding mode; record the hand's displacement (mm)."""
        app = self.app
        if self._mode() != "holding" or any(app.handle_target(n) is not None for n in ("hand", "elbow", "wrist")):
            return
        events = len(app.session().events)
        x0 = app.handle_position("hand")
        self.step(seconds)
        if self._mode() == "holding" and len(app.session().events) == events:
            self.result.drift_mm.append((seconds, 1000.0 * float(np.linalg.norm(app.handle_position("hand") - x0))))

    def train(self, cancel: bool | None = None) -> None:
        """Start training; cancel it (``cancel``, default: at random), or step until it has finished."""
        app = self.app
        app.start_training()
        self._count("training started")
        if cancel if cancel is not None else self.rng.random() < 0.4:
            self.step(self.rng.uniform(0.2, 2.0))
            try:
                app.cancel_training()
                self._count("training cancelled")
            except AppError:
                self._count("training ended before cancel")
            return
        deadline = time.perf_counter() + TRAINING_WALL_S
        while app.status()["training"]["state"] == "running":
            if time.perf_counter() > deadline:
                app.cancel_training()
                raise AssertionError(f"training did not end within {TRAINING_WALL_S} s wall")
            self.step(0.1)
            time.sleep(0.002)  # give the watcher thread the GIL to relay the result
        state = app.status()["training"]["state"]
        self._count(f"training {state}")

    def execute(self) -> None:
        """Execute a random stroke on the vertical plane and step until it has ended."""
        app, rng = self.app, self.rng
        n = rng.randint(2, 6)
        uv = np.array([[rng.uniform(0.1, 0.9), rng.uniform(0.2, 0.8)] for _ in range(n)])
        rec = app.execute_stroke(uv, "vertical", rng.uniform(0.1, 0.3))
        duration = rec.planned.shape[0] * 0.005 / 0.1 + 30.0  # generous: ≤ 5 mm spacing at ≥ 0.1 m/s
        if not self.step_until(lambda: not app.status()["executing"], duration, chunk_s=0.1):
            app.stop_execution()
            raise AssertionError(f"a stroke did not end within {duration:.0f} s simulated")
        self._count("stroke executed")

    def export_import(self, what: str | None = None) -> None:
        """``what``: "export", "import" (the last export), "import base" (the shipped session); default random."""
        app, rng = self.app, self.rng
        if what is None:
            what = (
                "export" if rng.random() < 0.5 or self._last_export is None else rng.choice(["import", "import base"])
            )
        if what == "export" or (what == "import" and self._last_export is None):
            self._last_export = app.export_bytes()
            self._count("exported")
        else:
            name, data = self._last_export if what == "import" and self._last_export else self._base
            app.import_bytes(name, data)
            self._count("imported")

    def reset_or_switch(self) -> None:
        app = self.app
        if self.rng.random() < 0.15:
            other = "B" if app.scene_name == "A" else "A"
            app.switch_scene(other)
            self._count("scene switched")
        else:
            app.reset()
            self._count("reset")
        self.step(0.5)

    # -- the loop --------------------------------------------------------------------------
    def _count(self, what: str) -> None:
        self.result.counts[what] = self.result.counts.get(what, 0) + 1

    def run(self, sim_seconds: float, wall_limit_s: float = float("inf")) -> SoakResult:
        """Use the app for ``sim_seconds`` of simulated time (at least one round of every action;
        at most ``wall_limit_s`` of wall time after that round);
        unexpected exceptions propagate."""
        actions: list[tuple[float, Callable[[], None]]] = [
            (4.0, self.teach),
            (3.0, lambda: self.hold(self.rng.uniform(5.0, 20.0))),
            (0.7, self.train),
            (2.0, self.execute),
            (1.5, self.export_import),
            (0.7, self.reset_or_switch),
        ]
        weights = [w for w, _ in actions]
        self.sample()
        self._next_sample = self.sample_every_s
        # First a full round of every action, so that a short run exercises them all. The
        # warm-up is its first three: they load what stays loaded (the network, the executor's
        # controller, the training worker's machinery).
        warmup: list[Callable[[], None]] = [lambda: self.export_import("import base"), self.execute]
        warmup += [lambda: self.train(cancel=False)]
        schedule: list[Callable[[], None]] = [*warmup, self.teach, lambda: self.hold(10.0)]
        schedule += [lambda: self.export_import("export"), self.teach, lambda: self.train(cancel=True)]
        schedule += [self.execute, self.reset_or_switch, lambda: self.export_import("import")]
        n_warmup = len(warmup)
        while (self._sim_s < sim_seconds and time.perf_counter() - self._wall0 < wall_limit_s) or schedule:
            if n_warmup == 0 and not self.result.warmup_h:
                self.result.warmup_h = self._sim_s / 3600.0
                self.sample()  # the first sample after the warm-up: the base of the RSS growth
            n_warmup -= 1
            action = schedule.pop(0) if schedule else self.rng.choices(actions, weights)[0][1]
            try:
                action()
            except EXPECTED as exc:
                what = f"{type(exc).__name__}: {str(exc)[:70]}"
                self.result.refusals[what] = self.result.refusals.get(what, 0) + 1
            self.step(self.rng.uniform(0.5, 3.0))  # the user thinks
        self.sample()
        self._check_journal()
        return self.result

    def _check_journal(self) -> None:
        """The live journal replays to what the app holds (areas, events) after the whole run."""
        app = self.app
        journal = app.store.open_journals()
        if len(journal) != 1:
            self.result.journal_problem = f"{len(journal)} journals are open"
            return
        journal[0].flush()
        replayed, _ = _replay(journal[0].path)
        live = app.session()
        if replayed is None:
            self.result.journal_problem = "the journal has no header"
            return
        same_areas = len(replayed.areas) == len(live.areas) and all(
            a.equals(b) for a, b in zip(replayed.areas, live.areas, strict=True)
        )
        same_events = [e.to_dict() for e in replayed.events] == [e.to_dict() for e in live.events]
        self.result.journal_ok = same_areas and same_events
        if not self.result.journal_ok:
            self.result.journal_problem = (
                f"journal {len(replayed.areas)} areas / {len(replayed.events)} events, "
                f"app {len(live.areas)} / {len(live.events)}"
            )

    def close(self) -> None:
        for cell in self._kinematics.values():
            cell.close()


def soak(
    sim_seconds: float,
    sessions_dir: Path,
    seed: int = 0,
    sample_every_s: float = 60.0,
    max_epochs: int = 3,
    learner: str = "reservoir",
    wall_limit_s: float = float("inf"),
    progress: Callable[[SoakSample], None] | None = None,
    compact_bytes: int = SOAK_COMPACT_BYTES,
    events_kept: int = SOAK_EVENTS_KEPT,
) -> SoakResult:
    """Run the soak for ``sim_seconds`` simulated seconds in a fresh app in ``sessions_dir``, with the
    journal's compaction bound ``compact_bytes`` and ``events_kept`` events kept (module docstring)."""
    saved_kept = (teaching_app_module.EVENTS_KEPT, journal_module.EVENTS_KEPT)
    teaching_app_module.EVENTS_KEPT = journal_module.EVENTS_KEPT = events_kept  # restored below
    try:
        return _soak(
            sim_seconds,
            sessions_dir,
            seed,
            sample_every_s,
            max_epochs,
            learner,
            wall_limit_s,
            progress,
            compact_bytes,
            events_kept,
        )
    finally:
        teaching_app_module.EVENTS_KEPT, journal_module.EVENTS_KEPT = saved_kept


def _soak(
    sim_seconds: float,
    sessions_dir: Path,
    seed: int,
    sample_every_s: float,
    max_epochs: int,
    learner: str,
    wall_limit_s: float,
    progress: Callable[[SoakSample], None] | None,
    compact_bytes: int,
    events_kept: int,
) -> SoakResult:
    app = TeachingApp("A", sessions_dir=sessions_dir, learner=learner, max_epochs=max_epochs, seed=seed, recover=False)
    app.store.compact_dead_bytes = compact_bytes
    for j in app.store.open_journals():
        j.compact_dead_bytes = compact_bytes
    user = SoakUser(app, seed=seed, sample_every_s=sample_every_s)
    user.result.compact_bytes, user.result.events_kept = compact_bytes, events_kept
    if progress is not None:
        orig = user.sample

        def sample_and_report() -> None:
            orig()
            progress(user.result.samples[-1])

        user.sample = sample_and_report  # type: ignore[method-assign]
    try:
        result = user.run(sim_seconds, wall_limit_s)
    finally:
        user.close()
        app.close()
    # A finished worker is joined with a 1 s timeout (TrainingWorker._finish); on a loaded machine
    # its child may still be exiting then, and multiprocessing reaps it at the next start. Give
    # it a few seconds (reaping as multiprocessing does) before counting what is left.
    deadline = time.perf_counter() + 10.0
    while children() and time.perf_counter() < deadline:
        multiprocessing.active_children()  # joins children that have exited
        time.sleep(0.2)
    result.children_after_close = children()
    return result


def check(result: SoakResult, warmup_h: float = 0.0) -> list[str]:
    """The soak's bounds; the list of violations (empty: all held). See the constants above.

    RSS is judged after ``warmup_h`` simulated hours, and at least after the first round of
    every action (the first training, execution and import load their libraries)."""
    problems = []
    warmup_h = max(warmup_h, result.warmup_h)
    after = result.rss_after_warmup(warmup_h)
    if after:
        base = after[0].rss_mb
        growth = max(s.rss_mb for s in after) - base
        if growth > RSS_GROWTH_MB:
            problems.append(f"RSS grew {growth:.0f} MB after the warm-up (bound {RSS_GROWTH_MB:.0f} MB)")
        slope = result.rss_slope_mb_per_h(warmup_h)
        span = after[-1].sim_h - after[0].sim_h
        if span >= 0.25 and slope > RSS_MB_PER_HOUR:
            problems.append(f"RSS grows {slope:.0f} MB per simulated hour (bound {RSS_MB_PER_HOUR:.0f})")
    peak = max((s.rss_mb for s in result.samples), default=0.0)
    if peak > RSS_MAX_MB:
        problems.append(f"RSS reached {peak:.0f} MB (bound {RSS_MAX_MB:.0f} MB)")
    if result.max_journal_bytes > JOURNAL_MAX_BYTES:
        problems.append(f"the journal reached {result.max_journal_bytes} bytes (limit {JOURNAL_MAX_BYTES})")
    if result.max_journal_dead > result.compact_bytes + DEAD_SLACK_BYTES:
        problems.append(
            f"the journal held {result.max_journal_dead} bytes of dropped data "
            f"(bound {result.compact_bytes} + {DEAD_SLACK_BYTES} before the next compaction)"
        )
    for s in result.samples:
        if s.dir_files > DIR_MAX_FILES or s.dir_bytes > KEEP_PREVIOUS_BYTES + 2 * JOURNAL_MAX_BYTES:
            problems.append(f"the sessions folder held {s.dir_files} files, {s.dir_bytes} bytes at {s.sim_h:.3f} h")
            break
        if s.events > result.events_kept:
            problems.append(f"the session kept {s.events} events at {s.sim_h:.3f} h (bound {result.events_kept})")
            break
    if result.max_drift_mm > DRIFT_WINDOW_MM:
        problems.append(f"the held arm moved {result.max_drift_mm:.3f} mm in one window (bound {DRIFT_WINDOW_MM})")
    if result.drift_rate_mm_per_h > DRIFT_MM_PER_HOUR:
        problems.append(f"the held arm drifts {result.drift_rate_mm_per_h:.3f} mm per hour (bound {DRIFT_MM_PER_HOUR})")
    if not result.journal_ok:
        problems.append(f"the live journal does not replay to the app's session: {result.journal_problem}")
    if result.children_after_close:
        problems.append(f"{result.children_after_close} training processes are left after the app closed")
    return problems


__all__ = ["SoakResult", "SoakSample", "SoakUser", "check", "soak"]
