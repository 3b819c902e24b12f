"""The session journal: recording saved as it happens, so a crash loses at most ~1 s of teaching.

While the tutor teaches, the :class:`~flexirob_core.teaching.recorder.Recorder` appends every change to a
:class:`SessionJournal` — area start, each kept sample, area finish/discard, each interaction
event. On the next start, :meth:`SessionJournal.recover` rebuilds the session from it.

File: ``<directory>/journal.jsonl``, one record per line::

    <crc32 of the JSON text, 8 hex digits> <space> <JSON object> \\n

The first record is the header ``{"k": "open", "format": "flexirob-journal", "version": 1, ...}``;
``"k"`` names the record kind (see docs/session-format.md). Floats are written with Python's
shortest round-trip repr, so recovered arrays are bit-identical to the recorded ones.

Durability: records are buffered in memory and written + flushed + fsync'ed at most every
``sync_interval_s`` (0.5 s by default, wall clock) — checked on every record and on every
:meth:`tick`, which the recorder calls for every offered 1 kHz sample — and at once on area
start/finish/discard and on events (rare, and worth keeping). A SIGKILL therefore loses at most
the records of the last ``sync_interval_s``. A torn last line (the process died mid-write) fails
its checksum or lacks its newline and is dropped on recovery.

A clean :meth:`close` appends ``{"k": "close"}``; a closed journal recovers to ``None``.
:meth:`mark_saved` notes that the session was saved to a file; if nothing happened after it, the
journal also recovers to ``None`` (the file holds everything).

Bounded size (compaction). Appending alone would keep every record of data the session no longer
holds — a discarded recording's samples, a removed area, superseded metadata and "saved" marks.
The journal counts those bytes (:attr:`SessionJournal.dead_bytes`, by replaying its own record
kinds); once they exceed :data:`COMPACT_DEAD_BYTES` (16 MiB), :attr:`SessionJournal.needs_compaction`
is True and the owner calls :meth:`SessionJournal.compact` with the session's current state: the
journal is rewritten as one header (metadata, finished areas, events), the open area's start and
samples, and a "saved" mark if the last record was one — exactly what replaying the old file
gives — into a temporary file that atomically replaces it (a crash during compaction leaves the
old journal). So the file stays ≤ its live content + 16 MiB + the records written since the
owner last checked. Only the newest :data:`EVENTS_KEPT` events are kept, here and on replay.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
import threading
import time
import zlib
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from flexirob_core import limits
from flexirob_core.errors import SessionError
from flexirob_core.persistence.atomic_file import atomic_write
from flexirob_core.teaching.events import Event
from flexirob_core.teaching.recorder import AreaRecord, Sample

JOURNAL_NAME = "journal.jsonl"
FORMAT = "flexirob-journal"
VERSION = 1
MAX_JOURNAL_BYTES = limits.JOURNAL_MAX_BYTES  # refuse to recover absurd files (≈ 2 M samples at ~450 B)
COMPACT_DEAD_BYTES = limits.JOURNAL_COMPACT_DEAD_BYTES  # records of dropped data that trigger a rewrite
EVENTS_KEPT = limits.SESSION_KEEP_EVENTS  # newest events a live session (and its journal's replay) keeps
_META_FIELDS = ("scene_name", "scene_text", "robot", "learner_name", "learner_config")

#: What :meth:`SessionJournal.compact` rewrites the journal from: finished areas, events, and the
#: open area so far (or None), read under the owner's lock.
JournalState = tuple[Sequence[AreaRecord], Sequence[Event], AreaRecord | None]


def _encode(record: dict[str, Any]) -> str:
    text = json.dumps(record, allow_nan=False, separators=(",", ":"), ensure_ascii=False)
    return f"{zlib.crc32(text.encode('utf-8')):08x} {text}\n"


def _decode(line: bytes) -> dict[str, Any] | None:
    """The record of one line, or None if the line is torn or corrupt."""
    if not line.endswith(b"\n") or len(line) < 11 or line[8:9] != b" ":
        return None
    body = line[9:-1]
    try:
        crc = int(line[:8], 16)
    except ValueError:
        return None
    if zlib.crc32(body) != crc:
        return None
    try:
        rec = json.loads(body.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError):  # deep nesting: corrupt, not a crash
        return None
    return rec if isinstance(rec, dict) and isinstance(rec.get("k"), str) else None


def _ends_closed(path: Path) -> bool:
    """True if the last line of the journal at ``path`` is a good ``close`` record: it ended cleanly,
    known from its tail alone (a restart after a clean stop need not replay the whole file)."""
    try:
        with open(path, "rb") as f:
            f.seek(0, os.SEEK_END)
            size = f.tell()
            f.seek(max(0, size - _TAIL_BYTES))
            tail = f.read()
    except OSError:
        return False
    if not tail.endswith(b"\n"):
        return False
    last = tail[tail.rfind(b"\n", 0, len(tail) - 1) + 1 :]
    rec = _decode(last)
    return rec is not None and rec["k"] == "close"


_TAIL_BYTES = 256  # a close record is 23 bytes


def _is_complete(path: Path) -> bool:
    """True if the journal at ``path`` ended cleanly (last good record is close, or saved with nothing after)."""
    _, report = _replay(path)
    return report.complete


@dataclass
class RecoveryReport:
    """What :meth:`SessionJournal.recover_with_report` found.

    Attributes:
        records: good records replayed.
        torn_tail: True if the last line was torn (dropped).
        corrupt: lines in the middle that failed their checksum (skipped).
        open_area: name of an area that was still being recorded (kept as a finished area), or None.
        complete: True if the journal ended cleanly (closed, or nothing after the last save).
        saved_path: the file of the last :meth:`SessionJournal.mark_saved`, or None.
    """

    records: int = 0
    torn_tail: bool = False
    corrupt: int = 0
    open_area: str | None = None
    complete: bool = False
    saved_path: str | None = None
    samples: int = 0


@dataclass
class _Open:
    name: str
    q_init: np.ndarray
    samples: list[Sample] = field(default_factory=list)


def _replay(path: Path):
    """Rebuild (Session, RecoveryReport) from a journal file; None session if no header."""
    from flexirob_core.persistence.session import (
        Session,  # session imports recorder only; import here to keep layers simple
    )

    report = RecoveryReport()
    size = path.stat().st_size
    if size > MAX_JOURNAL_BYTES:
        raise SessionError(f"{path}: journal of {size} bytes exceeds the {MAX_JOURNAL_BYTES} byte limit")
    session: Session | None = None
    areas: list[AreaRecord] = []
    events: deque[Event] = deque(maxlen=EVENTS_KEPT)  # the newest only, as the live session keeps
    cur: _Open | None = None
    dirty_since_save = False
    finished = 0  # samples of the finished areas; with the open area's, bounded by the session limit
    for line, last in _lines(path):
        rec = _decode(line)
        if rec is None:
            if last:
                report.torn_tail = True
            else:
                report.corrupt += 1
            continue
        report.records += 1
        k = rec["k"]
        try:
            if k == "open":
                if rec.get("format") != FORMAT or rec.get("version") != VERSION:
                    raise SessionError(
                        f"{path}: journal format {rec.get('format')!r} version "
                        f"{rec.get('version')!r} is not supported (expected {FORMAT} {VERSION})"
                    )
                session = Session(
                    created=rec["created"], modified=rec["created"], **{f: rec[f] for f in _META_FIELDS if f in rec}
                )
                areas = [_area_from_json(a) for a in rec.get("areas", [])]
                events = deque((Event.from_dict(e) for e in rec.get("events", [])), maxlen=EVENTS_KEPT)
                finished = sum(len(a) for a in areas)
                cur = None
            elif session is None:
                continue  # records before a header: nothing to attach them to
            elif k == "meta":
                for f in _META_FIELDS:
                    if f in rec:
                        setattr(session, f, rec[f])
            elif k == "start":
                cur = _Open(rec["a"], np.array(rec["q_init"], dtype=np.float64))
            elif k == "s":
                if cur is not None and rec["a"] == cur.name:
                    if finished + len(cur.samples) >= limits.SESSION_MAX_SAMPLES:
                        raise SessionError(
                            f"{path}: journal holds more than {limits.SESSION_MAX_SAMPLES} samples (the session limit)"
                        )
                    cur.samples.append(
                        Sample(t=rec["t"], x=rec["x"], q=rec["q"], dq=rec["dq"], force=rec["f"], flags=rec.get("fl", 0))
                    )
            elif k == "finish":
                if cur is not None and rec["a"] == cur.name:
                    areas.append(AreaRecord.from_samples(cur.name, cur.q_init, cur.samples))
                    finished += len(areas[-1])
                cur = None
            elif k == "discard":
                cur = None
            elif k == "remove":
                if areas and areas[-1].name == rec["a"]:
                    finished -= len(areas.pop())
            elif k == "restore":  # Undo of a removal: the area comes back, last
                areas.append(_area_from_json(rec["area"]))
                finished += len(areas[-1])
            elif k == "event":
                events.append(Event.from_dict(rec["e"]))
            elif k == "saved":
                report.saved_path = rec.get("path")
                dirty_since_save = False
                continue
            elif k == "close":
                report.complete = True
                continue
            dirty_since_save = True
            report.complete = False
        except (KeyError, TypeError, ValueError, AttributeError, OverflowError, RecursionError) as exc:
            # A record with a valid checksum but a bad shape was written by a buggy writer: skip it.
            report.corrupt += 1
            report.records -= 1
            _ = exc
    if session is None:
        return None, report
    if report.saved_path is not None and not dirty_since_save:
        report.complete = True
    if cur is not None:
        # Killed mid-area: what was taught is kept as a finished area.
        report.open_area = cur.name
        areas.append(AreaRecord.from_samples(cur.name, cur.q_init, cur.samples))
    session.areas = areas
    session.events = list(events)
    session.touch()
    report.samples = session.sample_count
    return session, report


def _area_to_json(a: AreaRecord) -> dict[str, Any]:
    """A finished area as a JSON-able record (the flags only if any sample has one)."""
    out: dict[str, Any] = {"name": a.name, **{k: getattr(a, k).tolist() for k in AreaRecord.ARRAYS}}
    if a.flags is not None and a.flags.any():
        out["flags"] = a.flags.tolist()
    return out


def _area_from_json(a: dict[str, Any]) -> AreaRecord:
    return AreaRecord(
        name=a["name"],
        **{key: np.array(a[key], dtype=np.float64).reshape(shape) for key, shape in _area_shapes(len(a["t"])).items()},
        flags=None if "flags" not in a else np.array(a["flags"], dtype=np.float64).reshape(len(a["t"])),
    )


def _lines(path: Path):
    """(line, is_last) of the journal, read as a stream (not the whole file at once)."""
    with open(path, "rb") as f:
        prev = f.readline()
        while prev:
            line = f.readline()
            yield prev, not line
            prev = line


def _open_records(area: AreaRecord | None) -> list[dict[str, Any]]:
    """The start and sample records that replay to the open ``area`` (bit-identical floats)."""
    if area is None:
        return []
    t0 = float(area.t[0]) if len(area) else 0.0
    out: list[dict[str, Any]] = [{"k": "start", "a": area.name, "q_init": area.q_init.tolist(), "t": t0}]
    assert area.flags is not None
    for i in range(len(area)):
        fl = int(area.flags[i])
        out.append(
            {
                "k": "s",
                "a": area.name,
                "t": float(area.t[i]),
                "x": area.x[i].tolist(),
                "q": area.q[i].tolist(),
                "dq": area.dq[i].tolist(),
                "f": area.force[i].tolist(),
                **({"fl": fl} if fl else {}),
            }
        )
    return out


def _same_file(path: Path, f: Any) -> bool:
    """True if ``path`` is the file open as ``f`` (no other journal replaced it)."""
    try:
        a, b = os.stat(path), os.fstat(f.fileno())
    except OSError:
        return False
    return (a.st_dev, a.st_ino) == (b.st_dev, b.st_ino)


def _area_shapes(n: int) -> dict[str, tuple[int, ...]]:
    return {"q_init": (7,), "t": (n,), "x": (n, 3), "q": (n, 7), "dq": (n, 7), "force": (n, 3)}


class SessionJournal:
    """Append-only journal of one teaching session in ``directory``; see the module docstring.

    Args:
        directory: folder of the journal (created if missing).
        session: a session to continue (e.g. one just recovered): its metadata, areas and events
            are written into the new journal's header, so nothing recovered is lost again.
        replace_incomplete: start afresh even if ``directory`` holds a journal that did not end
            cleanly. Without it (and without ``session``) that raises :class:`SessionError`, so an
            unrecovered crash is never overwritten by accident.
        sync_interval_s: longest time records stay in memory before write+fsync, s (wall clock).
        compact_dead_bytes: bytes of records of dropped data above which :attr:`needs_compaction`
            is True (default :data:`COMPACT_DEAD_BYTES`; ≥ 0).
    """

    def __init__(
        self,
        directory: str | Path,
        session: Any | None = None,
        *,
        replace_incomplete: bool = False,
        sync_interval_s: float = 0.5,
        compact_dead_bytes: int = COMPACT_DEAD_BYTES,
    ) -> None:
        self.directory = Path(directory)
        self.directory.mkdir(parents=True, exist_ok=True)
        self.path = self.directory / JOURNAL_NAME
        self.sync_interval_s = float(sync_interval_s)
        if not (isinstance(compact_dead_bytes, int) and compact_dead_bytes >= 0):
            raise ValueError(f"compact_dead_bytes must be an integer >= 0, got {compact_dead_bytes!r}")
        self.compact_dead_bytes = compact_dead_bytes
        self.compactions = 0  # rewrites done (for the soak's report)
        if self.path.exists() and session is None and not replace_incomplete and not _is_complete(self.path):
            raise SessionError(
                f"{self.path}: an unrecovered journal of an interrupted session is there; "
                "call SessionJournal.recover() first (or pass replace_incomplete=True)"
            )
        if session is not None:
            self._meta: dict[str, Any] = {f: getattr(session, f) for f in _META_FIELDS}
            self._created: str = session.created
            areas, events = list(session.areas), list(session.events)[-EVENTS_KEPT:]
        else:
            from flexirob_core.persistence.session import _now

            self._meta, self._created, areas, events = {}, _now(), [], []
        header, area_bytes = self._header(areas, events)
        # The header replaces any old journal atomically: a crash here leaves the old one intact.
        with atomic_write(self.path, "wb", SessionError) as f:
            f.write(header)
        self._file = open(self.path, "ab")
        self._buffer: list[str] = []
        self._last_sync = time.monotonic()
        self._lock = threading.Lock()  # one compaction at a time
        self._io = threading.Lock()  # the file handle: writes, close and a compaction's swap
        self._tail: list[tuple[dict[str, Any], str]] | None = None  # records since a compaction's snapshot
        self._reset_accounts(len(header), area_bytes, None)
        self.closed = False

    # -- size accounting (what replaying would drop) ---------------------------------------
    def _reset_accounts(self, size: int, area_bytes: list[int], open_bytes: int | None) -> None:
        self.bytes = size  # the file's size plus what is buffered, bytes
        self.dead_bytes = 0  # bytes of records whose data the session no longer holds
        self._area_bytes = area_bytes  # per finished area: the bytes that carry it
        self._open_bytes = open_bytes  # the open area's start and samples, bytes (None: no open area)
        self._saved: str | None = None  # the path of a "saved" record that is the last one

    def _account(self, record: dict[str, Any], n: int) -> None:
        """Book ``n`` bytes of ``record`` as live or dead, mirroring what :func:`_replay` keeps."""
        self.bytes += n
        k = record["k"]
        dead = 0
        if k == "start":
            dead, self._open_bytes = self._open_bytes or 0, n  # a second start drops the first
        elif k == "s" and self._open_bytes is not None:
            self._open_bytes += n
        elif k == "finish" and self._open_bytes is not None:
            self._area_bytes.append(self._open_bytes + n)
            self._open_bytes = None
        elif k == "discard":
            dead, self._open_bytes = (self._open_bytes or 0) + n, None
        elif k == "remove" and self._area_bytes:
            dead = self._area_bytes.pop() + n
        elif k == "restore":
            self._area_bytes.append(n)
        elif k == "event":
            pass  # live (the oldest beyond EVENTS_KEPT are dropped, a few hundred bytes each)
        else:  # meta, saved, or a record replay ignores: the compacted header carries what counts
            dead = n
        self.dead_bytes += dead
        self._saved = str(record.get("path")) if k == "saved" else None

    @property
    def needs_compaction(self) -> bool:
        """True once the records of dropped data exceed :attr:`compact_dead_bytes` (cheap)."""
        return not self.closed and self.dead_bytes > self.compact_dead_bytes

    def _header(self, areas: Sequence[AreaRecord], events: Sequence[Event]) -> tuple[bytes, list[int]]:
        """The encoded header line carrying ``areas`` and ``events``, and each area's bytes in it."""
        head = {"k": "open", "format": FORMAT, "version": VERSION, **self._meta, "created": self._created}
        texts = [json.dumps(_area_to_json(a), allow_nan=False, separators=(",", ":")) for a in areas]
        ev = json.dumps([e.to_dict() for e in events], allow_nan=False, separators=(",", ":"), ensure_ascii=False)
        # Spliced by hand so that each area's share of the line is known (the same JSON json.dumps gives).
        body = json.dumps(head, allow_nan=False, separators=(",", ":"), ensure_ascii=False)[:-1]
        text = f'{body},"areas":[{",".join(texts)}],"events":{ev}}}'
        line = f"{zlib.crc32(text.encode('utf-8')):08x} {text}\n".encode()
        return line, [len(t) + 1 for t in texts]

    # -- writing ---------------------------------------------------------------------------
    def _append(self, record: dict[str, Any], sync: bool = False) -> None:
        if self.closed:
            raise SessionError(f"{self.path}: the journal is closed")
        line = _encode(record)
        self._buffer.append(line)
        n = len(line.encode("utf-8")) if not line.isascii() else len(line)
        self._account(record, n)
        if self._tail is not None:
            self._tail.append((record, line))
        if sync:
            self.flush()
        else:
            self.tick()

    def tick(self) -> None:
        """Write and fsync buffered records if ``sync_interval_s`` passed since the last sync (cheap)."""
        if self._buffer and time.monotonic() - self._last_sync >= self.sync_interval_s:
            self.flush()

    def flush(self) -> None:
        """Write, flush and fsync every buffered record now."""
        with self._io:
            self._write_buffer()

    def _write_buffer(self) -> None:
        """Under ``_io``: write, flush and fsync the buffer (no-op once closed)."""
        if self.closed:
            return
        if self._buffer:
            self._file.write("".join(self._buffer).encode("utf-8"))
            self._buffer.clear()
            self._file.flush()
            os.fsync(self._file.fileno())
        self._last_sync = time.monotonic()

    def set_meta(self, **fields: Any) -> None:
        """Record changed session metadata (scene_name, scene_text, robot, learner_name, learner_config)."""
        unknown = set(fields) - set(_META_FIELDS)
        if unknown:
            raise ValueError(f"unknown journal metadata {sorted(unknown)} (known: {list(_META_FIELDS)})")
        self._meta.update(fields)
        self._append({"k": "meta", **fields}, sync=True)

    def append_area_start(self, name: str, q_init: np.ndarray, t: float) -> None:
        """Record that area ``name`` started at posture ``q_init`` (7,) rad, time ``t`` s."""
        self._append(
            {"k": "start", "a": name, "q_init": np.asarray(q_init, dtype=np.float64).tolist(), "t": float(t)}, sync=True
        )

    def append_sample(self, area_name: str, sample: Sample) -> None:
        """Record one kept sample of the open area."""
        self._append(
            {
                "k": "s",
                "a": area_name,
                "t": sample.t,
                "x": sample.x.tolist(),
                "q": sample.q.tolist(),
                "dq": sample.dq.tolist(),
                "f": sample.force.tolist(),
                **({"fl": sample.flags} if sample.flags else {}),
            }
        )

    def append_area_finish(self, name: str, n_samples: int) -> None:
        """Record that the open area was finished with ``n_samples`` samples (synced at once)."""
        self._append({"k": "finish", "a": name, "n": int(n_samples)}, sync=True)

    def append_area_discard(self, name: str) -> None:
        """Record that the open area was dropped."""
        self._append({"k": "discard", "a": name}, sync=True)

    def append_area_removed(self, name: str) -> None:
        """Record that the last finished area was dropped."""
        self._append({"k": "remove", "a": name}, sync=True)

    def append_area_restored(self, record: AreaRecord) -> None:
        """Record that a dropped area was put back (Undo), with its data (synced at once)."""
        self._append({"k": "restore", "area": _area_to_json(record)}, sync=True)

    def append_event(self, event: Event) -> None:
        """Record one interaction event (synced at once: events are rare)."""
        self._append({"k": "event", "e": event.to_dict()}, sync=True)

    def mark_saved(self, path: str | Path) -> None:
        """Note that the session was saved to ``path``; with nothing after it, recovery returns None."""
        self._append({"k": "saved", "path": str(path)}, sync=True)

    def close(self) -> None:
        """Mark the journal complete (a clean end) and close the file. Idempotent."""
        with self._io:
            if self.closed:
                return
            self._buffer.append(_encode({"k": "close"}))
            self._write_buffer()
            self._file.close()
            self.closed = True

    # -- compaction ------------------------------------------------------------------------
    def compact(self, state: Callable[[], JournalState], lock: Any = None) -> bool:
        """Rewrite the journal from the session's current ``state()``; True if it was rewritten.

        ``state()`` and the swap run under ``lock`` — the owner's lock that every append holds
        (the simulation lock), so the snapshot is exactly what the records before it replay to;
        encoding and writing the new file run outside it, and the records appended meanwhile go
        after the snapshot into the new file at the swap. The new file (fsync'ed) replaces the old
        one with ``os.replace``: a crash at any point leaves one whole journal. False, nothing
        changed, if the journal was closed meanwhile or its file is no longer the one on disk."""
        guard: Any = lock if lock is not None else contextlib.nullcontext()
        with self._lock:
            with guard:
                if self.closed:
                    return False
                areas, events, open_area = state()
                areas, events = list(areas), list(events)[-EVENTS_KEPT:]
                saved, self._tail = self._saved, []
            tmp: str | None = None
            try:
                header, area_bytes = self._header(areas, events)
                body = [header, *(_encode(r).encode("utf-8") for r in _open_records(open_area))]
                open_bytes = None if open_area is None else sum(len(b) for b in body[1:])
                fd, tmp = tempfile.mkstemp(prefix=f".{JOURNAL_NAME}.", suffix=".tmp", dir=self.directory)
                with os.fdopen(fd, "wb") as f:
                    f.writelines(body)
                    f.flush()
                    os.fsync(f.fileno())  # the bulk: outside the owner's lock
                    with guard, self._io:
                        if self.closed or not _same_file(self.path, self._file):
                            return False
                        tail = self._tail
                        records = (
                            [({"k": "saved", "path": saved}, _encode({"k": "saved", "path": saved}))]
                            if saved is not None
                            else []
                        ) + tail
                        f.write("".join(line for _, line in records).encode("utf-8"))
                        f.flush()
                        os.fsync(f.fileno())
                        os.replace(tmp, self.path)
                        tmp = None
                        self._file.close()
                        self._file = open(self.path, "ab")
                        self._buffer.clear()  # every buffered record is in the tail, now written
                        self._last_sync = time.monotonic()
                        self._reset_accounts(sum(len(b) for b in body), area_bytes, open_bytes)
                        for record, line in records:
                            self._account(record, len(line.encode("utf-8")))
                        self.compactions += 1
                        return True
            except OSError as exc:
                raise SessionError(f"{self.path}: the journal could not be compacted ({exc.strerror or exc})") from None
            finally:
                self._tail = None
                if tmp is not None:
                    with contextlib.suppress(OSError):
                        os.unlink(tmp)

    def __enter__(self) -> SessionJournal:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- recovery --------------------------------------------------------------------------
    @staticmethod
    def recover_with_report(directory: str | Path):
        """(Session or None, RecoveryReport) from the journal in ``directory``; see :meth:`recover`."""
        path = Path(directory) / JOURNAL_NAME
        if not path.is_file():
            return None, RecoveryReport(complete=True)
        session, report = _replay(path)
        if report.complete:
            return None, report
        if session is not None and session.sample_count == 0 and not session.events:
            return None, report  # nothing was taught: nothing to recover
        return session, report

    @staticmethod
    def recover(directory: str | Path):
        """The session of an interrupted journal in ``directory``, or None if there is none to recover.

        None means: no journal, or it ended cleanly (closed, or saved with nothing after). A torn
        last record is dropped; an area still open at the crash comes back as a finished area.
        A journal whose last record is ``close`` is not read further (nothing to recover).
        """
        if _ends_closed(Path(directory) / JOURNAL_NAME):
            return None
        return SessionJournal.recover_with_report(directory)[0]
