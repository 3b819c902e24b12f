"""Recording survives a crash: the journal is recovered after SIGKILL, a torn tail is tolerated."""

from __future__ import annotations

import os
import queue
import signal
import subprocess
import sys
import tempfile
import textwrap
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from flexirob_core.errors import SessionError
from flexirob_core.persistence.journal import JOURNAL_NAME, SessionJournal
from flexirob_core.persistence.session import load_session, save_session
from flexirob_core.teaching.events import Event
from flexirob_core.teaching.recorder import Recorder, Sample

ROOT = Path(__file__).resolve().parents[1]

# The child records at real-time pace (1 simulated ms per wall ms): area 1 for 0.6 s, an event,
# then area 2 until it is killed. The hand follows a helix at ~0.3 m/s, so the 20 ms interval
# binds and ~50 samples/s are kept. Every 0.1 s of simulated time it prints what it has kept.
CHILD = textwrap.dedent("""
    import sys, time
    import numpy as np
    from flexirob_core.teaching.events import Event
    from flexirob_core.teaching.recorder import Recorder, Sample
    from flexirob_core.persistence.journal import SessionJournal

    def sample(t):
        x = [0.5 + 0.05 * np.cos(6 * t), 0.05 * np.sin(6 * t), 0.3 + 0.02 * t]
        return Sample(t, x, np.full(7, t), np.full(7, 0.1), [0.0, 0.0, 5.0])

    rec = Recorder(journal=SessionJournal(sys.argv[1]))
    start = time.monotonic()
    i = 0
    area1 = None
    rec.start_area(q_init=np.zeros(7), t=0.0)
    while True:
        t = i * 1e-3
        ahead = t - (time.monotonic() - start)
        if ahead > 0:
            time.sleep(ahead)
        if i == 600:
            area1 = len(rec.finish_area())
            rec.log_event(Event(t, "mode", "impedance", "impedance", "next area"))
            rec.start_area(q_init=np.ones(7), t=t)
        rec.offer(sample(t))
        if i % 100 == 0:
            print(f"{area1} {rec.sample_count} {t:.3f}", flush=True)
        i += 1
""")


def expected_sample(t: float) -> np.ndarray:
    return np.array([0.5 + 0.05 * np.cos(6 * t), 0.05 * np.sin(6 * t), 0.3 + 0.02 * t])


def _reader(stream, q: queue.Queue) -> None:
    for line in stream:
        q.put(line)
    q.put(None)


@pytest.mark.parametrize("kill_after_s", [1.45, 2.3])
def test_recover_after_sigkill_mid_area(tmp_path, kill_after_s):
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    child = subprocess.Popen(
        [sys.executable, "-c", CHILD, str(tmp_path)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env
    )
    lines: queue.Queue = queue.Queue()
    threading.Thread(target=_reader, args=(child.stdout, lines), daemon=True).start()
    last = None
    deadline = time.monotonic() + 60
    try:
        while time.monotonic() < deadline:
            try:
                line = lines.get(timeout=30)
            except queue.Empty:
                break
            if line is None:
                break
            last = line.split()
            if float(last[2]) >= kill_after_s:
                child.send_signal(signal.SIGKILL)  # right after a report: we know what it had kept
                break
    finally:
        child.kill()
        child.wait(timeout=10)
        child.stdout.close()
        err = child.stderr.read()
        child.stderr.close()
    assert last is not None and float(last[2]) >= kill_after_s, f"child did not report: {err}"
    area1_kept, area2_kept = int(last[0]), int(last[1])

    session, report = SessionJournal.recover_with_report(tmp_path)
    assert session is not None and report.open_area == "area 2"
    assert [a.name for a in session.areas] == ["area 1", "area 2"]
    assert len(session.areas[0]) == area1_kept  # finished areas are synced at once: nothing lost
    assert session.events == [Event(0.6, "mode", "impedance", "impedance", "next area")]
    recovered = len(session.areas[1])
    lost = area2_kept - recovered
    # Samples kept in the last second are at most 50 (20 ms interval); the journal syncs every 0.5 s.
    # The child goes on recording between its report and the kill (longer on a loaded machine),
    # so it may have journaled a few more than it reported — but never duplicates (the content
    # check below compares every recovered sample with what the child computed for its time).
    assert lost <= 50, (area2_kept, recovered)
    assert recovered <= area2_kept + 25, (area2_kept, recovered)
    print(
        f"kill at {kill_after_s} s: child had {area2_kept} samples in area 2, recovered {recovered} "
        f"(lost {lost}, ≈ {max(lost, 0) * 0.02:.2f} s of teaching)"
    )
    # Recovered samples are exactly the ones recorded, bit for bit.
    for area in session.areas:
        assert np.array_equal(area.x, np.array([expected_sample(t) for t in area.t]))
        assert np.array_equal(area.q, np.repeat(area.t[:, None], 7, axis=1))
    # ... and the recovered session saves and loads like any other.
    again = load_session(save_session(session, tmp_path / "recovered.flexirob"))
    assert all(a.equals(b) for a, b in zip(session.areas, again.areas, strict=False))


def _teach(journal: SessionJournal, n_areas: int = 2) -> Recorder:
    rec = Recorder(journal=journal)
    for k in range(n_areas):
        rec.start_area(q_init=np.full(7, k), t=k)
        for i in range(400):
            t = k + i * 1e-3
            rec.offer(Sample(t, [0.5 + 1e-4 * i, 0.1 * k, 0.3], np.full(7, t), np.zeros(7), np.zeros(3)))
        rec.finish_area()
    return rec


def test_torn_and_corrupt_lines_tolerated(tmp_path):
    j = SessionJournal(tmp_path)
    rec = _teach(j)
    j.flush()
    path = tmp_path / JOURNAL_NAME
    lines = path.read_bytes().splitlines(keepends=True)
    # corrupt one sample line in the middle of area 1, then tear the last record
    k = next(i for i, ln in enumerate(lines) if b'"k":"s"' in ln)
    lines[k] = lines[k].replace(b"0.5", b"0.6", 1)
    path.write_bytes(b"".join(lines) + lines[k + 1][: len(lines[k + 1]) // 2])
    session, report = SessionJournal.recover_with_report(tmp_path)
    assert report.torn_tail and report.corrupt == 1
    assert len(session.areas[0]) == len(rec.areas[0]) - 1
    assert session.areas[1].equals(rec.areas[1])


def test_clean_close_and_saved_recover_to_none(tmp_path):
    with SessionJournal(tmp_path / "a") as j:
        _teach(j)
    assert SessionJournal.recover(tmp_path / "a") is None
    j = SessionJournal(tmp_path / "b")
    _teach(j)
    j.mark_saved(tmp_path / "b.flexirob")
    assert SessionJournal.recover(tmp_path / "b") is None  # the saved file holds everything
    j.append_event(Event(9.0, "mode", "holding", "gravity_compensation", "push"))
    assert SessionJournal.recover(tmp_path / "b") is not None  # something new since the save
    assert SessionJournal.recover(tmp_path / "nothing") is None


def test_unrecovered_journal_is_not_overwritten(tmp_path):
    j = SessionJournal(tmp_path)
    rec = _teach(j, 1)
    j.flush()  # (no close: as if killed)
    with pytest.raises(SessionError, match="unrecovered journal"):
        SessionJournal(tmp_path)
    recovered = SessionJournal.recover(tmp_path)
    assert recovered.areas[0].equals(rec.areas[0])
    # continue teaching on top of the recovered session: the new journal carries the old areas
    j2 = SessionJournal(tmp_path, recovered)
    rec2 = Recorder(journal=j2, areas=recovered.areas, events=recovered.events)
    rec2.start_area(q_init=np.zeros(7), t=50.0)
    rec2.offer(Sample(50.0, [0, 0, 0], np.zeros(7), np.zeros(7), np.zeros(3)))
    rec2.finish_area()
    again = SessionJournal.recover(tmp_path)
    assert [a.name for a in again.areas] == ["area 1", "area 2"]
    assert again.areas[0].equals(rec.areas[0]) and again.created == recovered.created
    SessionJournal(tmp_path, replace_incomplete=True).close()
    assert SessionJournal.recover(tmp_path) is None


def test_sync_interval_bounds_unsynced_records(tmp_path, monkeypatch):
    clock = [100.0]
    monkeypatch.setattr("flexirob_core.persistence.journal.time.monotonic", lambda: clock[0])
    j = SessionJournal(tmp_path, sync_interval_s=0.5)
    syncs = []
    real_fsync = os.fsync
    monkeypatch.setattr(
        "flexirob_core.persistence.journal.os.fsync", lambda fd: (syncs.append(clock[0]), real_fsync(fd))
    )
    rec = Recorder(journal=j)
    rec.start_area(q_init=np.zeros(7))
    syncs.clear()
    for i in range(3000):  # 3 s at 1 kHz
        clock[0] = 100.0 + i * 1e-3
        rec.offer(Sample(i * 1e-3, [1e-3 * i, 0, 0], np.zeros(7), np.zeros(7), np.zeros(3)))
    assert 5 <= len(syncs) <= 6 and all(np.diff(syncs) >= 0.5 - 1e-9)
    # a hand held still: nothing kept, yet the last kept sample is synced on time by tick()
    n = rec.sample_count
    for i in range(3000, 3700):
        clock[0] = 100.0 + i * 1e-3
        rec.offer(Sample(i * 1e-3, [3.0, 0, 0], np.zeros(7), np.zeros(7), np.zeros(3)))
    assert len(SessionJournal.recover(tmp_path).areas[0]) == n + 1


# -- compaction: the journal stays bounded by its live content ---------------------------------
def _recording(rec: Recorder, t0: float, n: int, step: float = 1e-4, flags: int = 0) -> None:
    for i in range(n):
        t = t0 + i * 0.02
        x = [0.5 + step * i, 0.1, 0.3 + 1e-3 * t0]
        rec.offer(Sample(t, x, np.full(7, t), np.full(7, 0.1), [0.0, 0.0, 5.0], flags=flags if i % 3 == 0 else 0))


def _state(rec: Recorder):
    return lambda: (rec.areas, rec.events, rec.current)


def _same(a, b) -> bool:
    return len(a.areas) == len(b.areas) and all(x.equals(y) for x, y in zip(a.areas, b.areas, strict=True))


def test_discarded_recordings_trigger_a_compaction_that_replays_the_same(tmp_path):
    j = SessionJournal(tmp_path, compact_dead_bytes=50_000)
    rec = Recorder(journal=j)
    rec.start_area(q_init=np.zeros(7), t=0.0)
    _recording(rec, 0.0, 100, flags=1)
    rec.finish_area()
    k = 0
    while not j.needs_compaction:  # discarded recordings: dead records
        rec.start_area(q_init=np.ones(7), t=10.0 + k)
        _recording(rec, 10.0 + k, 100)
        rec.discard_current()
        rec.log_event(Event(10.0 + k, "mode", "impedance", "holding", "discarded"))
        k += 1
    rec.start_area(q_init=np.full(7, 2.0), t=99.0)
    rec.finish_area()  # an empty area
    rec.discard_last_area()  # removed again
    j.set_meta(learner_name="reservoir")
    rec.start_area(q_init=np.full(7, 3.0), t=100.0)  # open while compacting
    _recording(rec, 100.0, 40)
    j.flush()
    path = tmp_path / JOURNAL_NAME
    before, _ = SessionJournal.recover_with_report(tmp_path)
    size = path.stat().st_size
    assert j.compact(_state(rec), threading.Lock())
    after, report = SessionJournal.recover_with_report(tmp_path)
    assert path.stat().st_size < size / 4, (size, path.stat().st_size)
    assert j.dead_bytes == 0 and not j.needs_compaction and report.corrupt == 0
    assert _same(before, after) and after.events == before.events == rec.events
    assert after.learner_name == "reservoir" and after.created == before.created and report.open_area == "area 2"
    assert j.bytes == path.stat().st_size  # the accounts follow the new file
    # recording goes on into the compacted file; a removal there is dead again
    _recording(rec, 101.0, 10)
    rec.finish_area()
    j.flush()
    again = SessionJournal.recover(tmp_path)
    assert [a.name for a in again.areas] == ["area 1", "area 2"] and again.areas[1].equals(rec.areas[1])
    rec.discard_last_area()
    assert j.dead_bytes > 0


def test_records_appended_during_a_compaction_are_kept(tmp_path):
    """The snapshot is taken under the owner's lock; what is appended while the new file is
    written (outside it) lands after the snapshot in the new file."""
    j = SessionJournal(tmp_path)
    rec = _teach(j, 2)
    j.mark_saved(tmp_path / "x.flexirob")  # clean: compacted, it stays clean
    lock = threading.Lock()

    def state():
        areas, events, cur = _state(rec)()
        threading.Thread(target=late, daemon=True).start()  # blocks on the lock until state() is done
        return areas, events, cur

    def late() -> None:
        with lock:
            rec.log_event(Event(7.0, "mode", "holding", "gravity_compensation", "late push"))

    real_header = j._header

    def slow_header(*args):
        time.sleep(0.2)  # the late event is appended meanwhile
        return real_header(*args)

    j._header = slow_header  # type: ignore[method-assign]
    assert j.compact(state, lock)
    j.flush()
    session = SessionJournal.recover(tmp_path)
    assert session is not None and _same(session, rec) and [e.reason for e in session.events] == ["late push"]


def test_compaction_of_a_clean_journal_stays_clean_and_never_replaces_another(tmp_path):
    j = SessionJournal(tmp_path)
    rec = _teach(j, 1)
    j.mark_saved(tmp_path / "x.flexirob")
    assert j.compact(_state(rec))
    assert SessionJournal.recover(tmp_path) is None  # the saved file still holds everything
    assert SessionJournal.recover_with_report(tmp_path)[1].saved_path == str(tmp_path / "x.flexirob")
    other = SessionJournal(tmp_path, replace_incomplete=True)  # another journal took the file
    assert not j.compact(_state(rec))
    assert not list(tmp_path.glob(".*.tmp"))
    other.close()
    j.close()
    assert not j.compact(_state(rec))


def test_events_are_bounded_to_the_newest(tmp_path, monkeypatch):
    monkeypatch.setattr("flexirob_core.persistence.journal.EVENTS_KEPT", 5)
    j = SessionJournal(tmp_path)
    rec = Recorder(journal=j)
    for i in range(12):
        rec.log_event(Event(float(i), "mode", "holding", "holding", f"e{i}"))
    assert [e.reason for e in SessionJournal.recover(tmp_path).events] == [f"e{i}" for i in range(7, 12)]


# -- the sessions folder: dated copies and quarantine are bounded ------------------------------
def _small_session():
    from flexirob_core.persistence.session import Session

    rec = _teach(SessionJournal(Path(tempfile.mkdtemp())), 1)
    return Session(scene_name="A", areas=list(rec.areas))


def test_dated_copies_are_pruned_but_never_the_newest(tmp_path, monkeypatch):
    import app.session_store as store_mod

    store = store_mod.SessionStore(tmp_path)
    session = _small_session()
    paths = []
    for _ in range(store_mod.KEEP_PREVIOUS_FILES + 5):
        paths.append(store.keep_previous(session))
        assert paths[-1].is_file() and paths[-1] not in paths[-store_mod.KEEP_PREVIOUS_FILES : -1]  # never overwritten
    kept = store.previous_files()
    assert sorted(kept) == sorted(paths[-store_mod.KEEP_PREVIOUS_FILES :])  # the newest 20
    (tmp_path / "mine.flexirob").write_bytes(b"x")  # not a dated copy: never touched
    size = paths[-1].stat().st_size
    monkeypatch.setattr(store_mod, "KEEP_PREVIOUS_BYTES", 3 * size)
    newest = store.keep_previous(session)
    assert len(store.previous_files()) == 3 and newest in store.previous_files()
    monkeypatch.setattr(store_mod, "KEEP_PREVIOUS_BYTES", 0)  # even then the newest stays
    newest = store.keep_previous(session)
    assert store.previous_files() == [newest] and (tmp_path / "mine.flexirob").is_file()


def test_quarantine_is_bounded(tmp_path, monkeypatch):
    import app.session_store as store_mod

    monkeypatch.setattr(store_mod, "QUARANTINE_KEEP_FILES", 3)
    store = store_mod.SessionStore(tmp_path)
    moved = []
    for i in range(5):
        bad = tmp_path / "last.flexirob"
        bad.write_bytes(b"broken %d" % i)
        moved.append(store.quarantine(bad))
    left = sorted((tmp_path / store_mod.QUARANTINE_DIR).iterdir())
    assert left == sorted(moved[-3:]) and left[-1].read_bytes() == b"broken 4"
