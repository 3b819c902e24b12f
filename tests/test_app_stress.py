"""The browser façade under concurrent commands: several threads switch scene, reset, import,
train, cancel and drag at once (as several tabs and a double-clicking user would) while two more
poll the status and the render snapshot. Afterwards: no thread saw an unexpected exception, the
simulation thread is alive and never froze the arm longer than 100 ms, exactly one journal is
open and it is the file on disk, and the autosave holds the final session."""

from __future__ import annotations

import json
import os
import random
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from app.teaching_app import TeachingApp
from flexirob_core.cell.posture import reference_posture
from flexirob_core.cell.workcell import WorkCell
from flexirob_core.errors import AppError, CommandRefused, DatasetError, ExecutionRefused
from flexirob_core.persistence.journal import JOURNAL_NAME
from flexirob_core.persistence.session import Session, load_session

pytestmark = pytest.mark.slow

STRESS_S = 20.0
MAX_FROZEN_MS = 100.0
#: Refusals a command may meet while others change the app under it (each says why); any other
#: exception — SessionError from a closed journal, AttributeError, KeyError … — is a race.
EXPECTED = (AppError, CommandRefused, DatasetError, ExecutionRefused)


def _wait(predicate, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout} s waiting for {what}")
        time.sleep(0.02)


def _drag(app: TeachingApp, client: int, offsets: np.ndarray, step_s: float = 0.02) -> int:
    """Pull the hand through ``offsets`` (k, 3) m from where it is; the number of accepted targets."""
    app.drag_start(client, "hand")
    accepted = 0
    try:
        h0 = app.handle_position("hand")
        for d in offsets:
            accepted += app.drag_to(client, "hand", h0 + d)
            time.sleep(step_s)
        return accepted
    finally:
        app.drag_end(client, "hand")


def _teach_one_area(app: TeachingApp) -> None:
    """Teach the left area the way a person does: pull hand, elbow and wrist along a path into
    the area's posture (as the virtual tutor does), let go, wiggle the hand while it records.
    (Samples outside the box or while colliding would be flagged and not trained on.)"""
    kinematics = WorkCell(app.scene)  # a headless cell, only for where the handles are at a posture q
    try:
        q_ref = reference_posture(kinematics.robot, app.scene, "left")
        q0 = app.snapshot().q
        handles = ("hand", "elbow", "wrist")
        for n in handles:
            app.drag_start(9, n)
        for a in np.linspace(0.0, 1.0, 80):
            q = q0 + (3 * a**2 - 2 * a**3) * (q_ref - q0)
            for n in handles:
                app.drag_to(9, n, kinematics.handles[n].point.position(kinematics.robot, q))
            time.sleep(0.025)
        goal = kinematics.handles["hand"].point.position(kinematics.robot, q_ref)
        # Hold on until the hand is there and still (let go of a moving arm and it coasts on in
        # gravity compensation — on a loaded machine out of the box).
        last = [app.handle_position("hand")]

        def there_and_still() -> bool:
            time.sleep(0.1)
            p = app.handle_position("hand")
            still = float(np.linalg.norm(p - last[0])) < 0.002
            last[0] = p
            return still and float(np.linalg.norm(p - goal)) < 0.02

        _wait(there_and_still, 30, "the hand to reach the area and keep still")
        for n in handles:
            app.drag_end(9, n)
    finally:
        kinematics.close()
    try:
        _wait(lambda: app.status()["mode"] == "impedance", 20, "recording to start after letting go")
    except AssertionError:
        return  # settled outside the box after all: the caller teaches again
    u = np.linspace(0, 4 * np.pi, 80)
    _drag(app, 9, 0.02 * np.stack([np.sin(u), np.cos(u) - 1, 0.5 * np.sin(0.5 * u)], axis=1))
    app.finish_area()


def _same_session(a: Session, b: Session) -> bool:
    return (
        a.scene_name == b.scene_name
        and len(a.areas) == len(b.areas)
        and all(x.equals(y) for x, y in zip(a.areas, b.areas, strict=True))
        and [e.to_dict() for e in a.events] == [e.to_dict() for e in b.events]
        and (a.model is None) == (b.model is None)
        and a.learner_name == b.learner_name
    )


def _quiet(app: TeachingApp, seconds: float = 1.5, timeout: float = 20.0) -> None:
    """Wait until training has ended and no mode change happened for ``seconds``."""
    deadline = time.monotonic() + timeout
    last, since = None, time.monotonic()
    while time.monotonic() < deadline:
        s = app.status()
        key = (s["mode"], tuple(map(tuple, s["mode_log"][-1:])), s["training"]["state"])
        if key != last:
            last, since = key, time.monotonic()
        elif (
            s["training"]["state"] != "running"
            and s["mode"] != "gravity_compensation"
            and time.monotonic() - since >= seconds
        ):
            return
        time.sleep(0.05)
    raise AssertionError(f"the app did not settle: {last}")


def test_concurrent_commands_keep_one_live_journal_and_a_moving_arm(tmp_path: Path) -> None:
    app = TeachingApp("A", sessions_dir=tmp_path / "sessions", max_epochs=3).start()
    errors: list[str] = []
    counts: dict[str, int] = {}
    refusals: set[str] = set()
    stop = threading.Event()
    try:
        for _attempt in range(3):  # on a loaded machine the arm may settle off the box: teach again
            _teach_one_area(app)
            if len(app.session().dataset()[0]) >= 10:
                break
            if app.session().areas:
                app.discard()
        name, data = app.export_bytes()
        assert len(load_session_bytes(tmp_path, data).dataset()[0]) >= 10  # samples fit for training

        def worker(label: str, action, pause: tuple[float, float], seed: int) -> None:
            rng = random.Random(seed)
            while not stop.is_set():
                try:
                    action(rng)
                    counts[label] = counts.get(label, 0) + 1
                except EXPECTED as exc:
                    counts[f"{label} refused"] = counts.get(f"{label} refused", 0) + 1
                    refusals.add(f"{label}: {type(exc).__name__}: {str(exc)[:80]}")
                except Exception as exc:  # a race: reported after the run
                    errors.append(f"{label}: {type(exc).__name__}: {exc}")
                stop.wait(rng.uniform(*pause))

        def switch(rng: random.Random) -> None:
            app.switch_scene("B" if app.scene_name == "A" else "A")

        def train(rng: random.Random) -> None:
            app.start_training()
            if rng.random() < 0.6:
                stop.wait(rng.uniform(0.1, 1.0))
                app.cancel_training()

        def drag(rng: random.Random) -> None:
            client = rng.choice([1, 2])  # two tabs: one of them is refused while the other drags
            u = np.linspace(0, 2 * np.pi, 25)
            offsets = 0.05 * np.stack([np.zeros_like(u), np.sin(u), 0.5 * (1 - np.cos(u))], axis=1)
            if _drag(app, client, offsets, step_s=rng.uniform(0.01, 0.03)):
                counts["drag moved"] = counts.get("drag moved", 0) + 1

        def teach(rng: random.Random) -> None:
            rng.choice([app.finish_area, app.discard])()

        def observe(rng: random.Random) -> None:
            app.status()
            app.snapshot(None, None)

        plan = [
            ("switch", switch, (0.5, 1.5)),
            ("reset", lambda rng: app.reset(), (0.2, 0.8)),
            ("import", lambda rng: app.import_bytes(name, data), (0.5, 1.5)),
            ("train", train, (0.5, 2.0)),
            ("drag", drag, (0.0, 0.3)),
            ("drag", drag, (0.0, 0.3)),
            ("teach", teach, (1.0, 3.0)),
            ("observe", observe, (0.02, 0.04)),
        ]
        threads = [
            threading.Thread(target=worker, args=(label, f, pause, k), name=f"stress-{label}-{k}", daemon=True)
            for k, (label, f, pause) in enumerate(plan)
        ]
        app.reset_sim_gap()
        for t in threads:
            t.start()
        time.sleep(STRESS_S)
        stop.set()
        for t in threads:
            t.join(30)
        assert not any(t.is_alive() for t in threads), "a command thread hangs"
        gap, gap_own = app.sim_max_gap_ms, app.sim_max_gap_own_ms
        hold, holder = app.sim_max_lock_hold_ms
        load = os.getloadavg()[0]
        print(f"\nstress {STRESS_S:.0f} s: {dict(sorted(counts.items()))}")
        print("refusals:", *sorted(refusals), sep="\n  ")
        print(
            f"simulation's longest gap: {gap:.0f} ms wall, {gap_own:.0f} ms without its OS run-queue waits; "
            f"longest lock hold {hold:.0f} ms ({holder}); load average {load:.1f} on {os.cpu_count()} CPUs"
        )

        assert not errors, "\n".join(errors)
        assert app.sim_error is None
        # Training needs areas, which a switch to the other scene takes away until an import
        # brings them back: on a loaded machine one successful start in 20 s is what to expect.
        for label, least in (("switch", 2), ("reset", 2), ("import", 2), ("train", 1), ("drag moved", 2)):
            assert counts.get(label, 0) >= least, f"the stress did not exercise {label!r}: {counts}"
        # The arm was never frozen longer than 100 ms by a command holding the simulation lock
        # (measured by the holder, less its own run-queue time: independent of the machine's load).
        assert hold <= MAX_FROZEN_MS, f"{holder} held the simulation lock for {hold:.0f} ms"
        # Nor by anything else in the process (the GIL held by a C extension, the loop's own work).
        # On a machine with more runnable work than cores, GIL and lock holders are preempted and
        # the simulation waits for them asleep, so the gap is only asserted when there is room.
        if load <= (os.cpu_count() or 1):
            assert gap_own <= MAX_FROZEN_MS, f"the simulation stalled {gap_own:.0f} ms"

        # One live journal, and it is the file on disk: a record it writes now lands in the file.
        live = app.store.open_journals()
        assert len(live) == 1, f"{len(live)} journals are open"
        on_disk = tmp_path / "sessions" / JOURNAL_NAME
        header = _records(on_disk)[0]
        assert header["k"] == "open" and header["scene_name"] == app.scene_name
        live[0].mark_saved(tmp_path / "stress-marker.flexirob")
        assert _records(on_disk)[-1] == {"k": "saved", "path": str(tmp_path / "stress-marker.flexirob")}

        # The autosave holds the final state (areas, events, trained network).
        _quiet(app)
        assert app.flush_autosave(10.0)
        final = app.session()
        saved = load_session(app.store.autosave_path)
        assert _same_session(saved, final), (
            f"autosave {saved.scene_name} {len(saved.areas)} areas {len(saved.events)} events, "
            f"app {final.scene_name} {len(final.areas)} areas {len(final.events)} events"
        )
    finally:
        stop.set()
        app.close()


def load_session_bytes(tmp_path: Path, data: bytes) -> Session:
    path = tmp_path / "exported.flexirob"
    path.write_bytes(data)
    return load_session(path)


def _records(journal: Path) -> list[dict]:
    """The journal's records (each line: 8 hex digits of CRC, a space, the JSON object)."""
    return [json.loads(line[9:]) for line in journal.read_text().splitlines() if len(line) > 9]
