"""The browser tool's sessions folder: autosave, the live journal, recovery, export/import, dated copies.

Files in ``sessions_dir``:

* ``last.flexirob`` — the autosave, rewritten (atomically) whenever the session's content changes;
* ``journal.jsonl`` — the live :class:`~flexirob_core.persistence.journal.SessionJournal` of the
  work cell in use (a crash loses at most ~0.5 s of recording);
* ``session-<scene>-<stamp>.flexirob`` — the session as it was before a scene switch or an import;
  the newest :data:`KEEP_PREVIOUS_FILES` (20) are kept, and older ones are deleted while they
  take more than :data:`KEEP_PREVIOUS_BYTES` (512 MiB) together — never the newest, the one the
  "previous session" button brings back;
* ``quarantine/<stamp>-<name>`` — a journal or autosave that failed validation at start-up, moved
  aside so that the tool starts (on the next good file, or afresh); bounded the same way
  (:data:`QUARANTINE_KEEP_FILES`, :data:`QUARANTINE_KEEP_BYTES`; the newest is always kept).

The live journal is compacted (:meth:`SessionStore.compact_journal`) once it holds more than
:data:`~flexirob_core.persistence.journal.COMPACT_DEAD_BYTES` of records of dropped data.

Nothing from outside is trusted: an upload is validated completely — the file's bounds and
fields, the embedded scene, its collision geometry built, the network rebuilt — in a private
temporary folder *before* the sessions folder or the live state changes
(:meth:`SessionStore.read_upload`); recovery validates each candidate the same way
(:meth:`SessionStore.recover`).

:class:`SessionStore` does file work only; the façade (:class:`~app.teaching_app.TeachingApp`)
decides when, under its scene lock, so that exactly one journal is open at a time and it is the
file on disk. Saves are serialised by :attr:`SessionStore.save_lock`: a save that took its copy
of the session later also writes later, so the autosave never goes back to an older state.
"""

from __future__ import annotations

import os
import re
import tempfile
import threading
from collections.abc import Callable
from datetime import datetime
from pathlib import Path
from typing import Any

from flexirob_core.cell.scene import Scene, load_scene, scene_path
from flexirob_core.errors import FlexirobError, SessionError
from flexirob_core.evaluation.pipeline import scene_from_session, trained_learner
from flexirob_core.learning.base import Learner
from flexirob_core.persistence.journal import COMPACT_DEAD_BYTES, JOURNAL_NAME, JournalState, SessionJournal
from flexirob_core.persistence.session import (
    MAX_FILE_BYTES,
    Session,
    save_session,
    validate_session,
    validate_session_file,
)

AUTOSAVE_NAME = "last.flexirob"
SESSION_SUFFIX = ".flexirob"
MAX_UPLOAD_BYTES = MAX_FILE_BYTES
"""Largest session file accepted for import, bytes (checked before it is written anywhere)."""
MAX_UPLOAD_NAME = 120
"""Characters of an upload's name kept for messages (the file is never stored under that name)."""
QUARANTINE_DIR = "quarantine"
KEEP_PREVIOUS_FILES = 20
"""Dated ``session-*.flexirob`` copies kept in the sessions folder (the newest)."""
KEEP_PREVIOUS_BYTES = 512 * 1024 * 1024
"""Bytes the dated copies may take together (older ones are deleted beyond it; never the newest)."""
QUARANTINE_KEEP_FILES = 20
"""Files kept in ``quarantine/`` (the newest)."""
QUARANTINE_KEEP_BYTES = 512 * 1024 * 1024
"""Bytes ``quarantine/`` may take (older files are deleted beyond it; never the newest)."""
_UNSAFE_NAME_CHARS = re.compile(r"[\x00-\x1f\x7f/\\]")


def _stamp() -> str:
    return datetime.now().strftime("%Y%m%d-%H%M%S")


def prune(files: list[Path], keep_files: int, keep_bytes: int, protect: Path | None = None) -> list[Path]:
    """Delete the oldest of ``files`` (by modification time, then name) beyond the newest
    ``keep_files`` and while all of them take more than ``keep_bytes``; never ``protect`` nor the
    newest. The deleted paths (a file that cannot be deleted is skipped)."""
    dated: list[tuple[float, str, int, Path]] = []
    for f in files:
        try:
            st = f.stat()
        except OSError:
            continue  # gone meanwhile
        dated.append((st.st_mtime, f.name, st.st_size, f))
    dated.sort()
    total = sum(size for _, _, size, _ in dated)
    deleted: list[Path] = []
    for _, _, size, f in dated[:-1]:  # the newest stays
        if len(dated) - len(deleted) <= keep_files and total <= keep_bytes:
            break
        if protect is not None and f == protect:
            continue
        try:
            f.unlink()
        except OSError:
            continue
        total -= size
        deleted.append(f)
    return deleted


def _file_scene_name(scene_name: str) -> str:
    """A scene name as a file-name part: letters, digits, ``-``, ``_`` and ``.`` only (≤ 40)."""
    return re.sub(r"[^A-Za-z0-9_.-]", "_", scene_name.replace("*", "star"))[:40] or "scene"


def upload_name(name: object) -> str:
    """The name an upload is shown under: its last path part, without control characters, NUL or
    separators, at most :data:`MAX_UPLOAD_NAME` characters; ``"upload.flexirob"`` if nothing is left
    (``""``, ``"."``, ``".."``). Only for messages: uploads are stored under a fixed name."""
    text = str(name) if name is not None else ""
    text = re.split(r"[/\\]", text)[-1]
    text = _UNSAFE_NAME_CHARS.sub("", text).strip()
    if text in ("", ".", ".."):
        return "upload.flexirob"
    return text if len(text) <= MAX_UPLOAD_NAME else text[: MAX_UPLOAD_NAME - 1] + "…"


class SessionStore:
    """File operations on one sessions folder (see the module docstring). Thread-safe."""

    def __init__(self, sessions_dir: str | Path) -> None:
        self.dir = Path(sessions_dir)
        self.dir.mkdir(parents=True, exist_ok=True)
        self.save_lock = threading.Lock()
        self._journals: list[SessionJournal] = []  # every journal opened here (to check that one is live)
        self.compact_dead_bytes = COMPACT_DEAD_BYTES  # given to each journal opened here (the soak lowers it)
        self.compactions = 0  # journal compactions done

    @property
    def autosave_path(self) -> Path:
        return self.dir / AUTOSAVE_NAME

    # -- journal ---------------------------------------------------------------------------
    def open_journal(self, session: Session) -> SessionJournal:
        """A new live journal carrying ``session``; it atomically replaces the one on disk.

        The previous journal is left open for its work cell until the caller closes it."""
        journal = SessionJournal(
            self.dir, session=session, replace_incomplete=True, compact_dead_bytes=self.compact_dead_bytes
        )
        self._journals = [j for j in self._journals if not j.closed] + [journal]
        return journal

    def open_journals(self) -> list[SessionJournal]:
        """The journals opened here and not closed yet (one while the app runs)."""
        return [j for j in self._journals if not j.closed]

    def compact_journal(self, journal: SessionJournal, state: Callable[[], JournalState], lock: Any) -> bool:
        """Rewrite ``journal`` from ``state()`` (read under ``lock``) if it holds more than its bound of
        records of dropped data; True if it was rewritten. The caller keeps other journals from
        replacing the file meanwhile (the façade holds its scene lock)."""
        done = journal.needs_compaction and journal.compact(state, lock)
        self.compactions += done
        return done

    # -- autosave and recovery -------------------------------------------------------------
    def autosave(self, snapshot: Callable[[], Session], mark: Callable[[Path], None]) -> Path:
        """Save ``snapshot()`` to ``last.flexirob``, then ``mark(path)`` (note it in the journal).

        The snapshot is taken inside :attr:`save_lock`, so saves land in snapshot order."""
        path = self.autosave_path
        with self.save_lock:
            save_session(snapshot(), path)
            mark(path)
        return path

    def recover(self) -> tuple[tuple[Session, Scene, Learner | None] | None, list[str]]:
        """The session to start on, validated and rebuilt (session, scene, network), or None; and
        what went wrong, in words.

        Candidates in order: an interrupted journal, then the autosave. Each is validated
        completely (:func:`validate_session` / :func:`validate_session_file`, collision geometry
        built, network rebuilt); one that fails is moved to ``quarantine/`` (:meth:`quarantine`,
        named in the problems) and the next is tried. None: start a fresh session."""
        problems: list[str] = []
        journal_path = self.dir / JOURNAL_NAME
        recovered: Session | None = None
        try:
            recovered = SessionJournal.recover(self.dir)
            if recovered is not None:
                validate_session(recovered, str(journal_path))
        except FlexirobError as exc:
            problems.append(f"the journal could not be recovered: {_one_line(exc)}")
            recovered = None
            problems.append(self._quarantine_note(journal_path))
        saved: Session | None = None
        if self.autosave_path.is_file():
            try:
                saved = validate_session_file(self.autosave_path)
            except FlexirobError as exc:
                problems.append(f"the autosaved session could not be loaded: {_one_line(exc)}")
                problems.append(self._quarantine_note(self.autosave_path))
        if recovered is not None:
            # The journal holds the recording, not the network or the stream: take them from the autosave.
            if (
                saved is not None
                and saved.scene_name == recovered.scene_name
                and len(saved.areas) <= len(recovered.areas)
            ):
                if saved.model is not None:
                    recovered.model, recovered.learner_name = saved.model, saved.learner_name
                    recovered.learner_config = saved.learner_config
                recovered.stream = saved.stream
            try:
                return (recovered, *rebuild(recovered)), problems
            except FlexirobError as exc:
                problems.append(f"the journal's session cannot be restored: {_one_line(exc)}")
                problems.append(self._quarantine_note(journal_path))
        if saved is not None:
            try:
                return (saved, *rebuild(saved)), problems
            except FlexirobError as exc:
                problems.append(f"the autosaved session cannot be restored: {_one_line(exc)}")
                problems.append(self._quarantine_note(self.autosave_path))
        return None, problems

    def quarantine(self, path: Path) -> Path | None:
        """Move ``path`` into ``quarantine/`` as ``<stamp>-<name>`` (never overwriting); its new path,
        or None if it could not be moved (then it is left where it is)."""
        if not path.exists():
            return None
        folder = self.dir / QUARANTINE_DIR
        stamp = datetime.now().strftime("%Y%m%d-%H%M%S-%f")
        try:
            folder.mkdir(exist_ok=True)
            target = folder / f"{stamp}-{path.name}"
            os.replace(path, target)
        except OSError:
            return None
        prune([p for p in folder.iterdir() if p.is_file()], QUARANTINE_KEEP_FILES, QUARANTINE_KEEP_BYTES, target)
        return target

    def _quarantine_note(self, path: Path) -> str:
        moved = self.quarantine(path)
        if moved is None:
            return f"{path.name} could not be moved aside; it was left in {self.dir}"
        return f"{path.name} was moved aside to {moved} (the tool starts without it)"

    def keep_previous(self, session: Session) -> Path | None:
        """Save ``session`` as a dated file if it holds anything; its path, or None.

        The name is unique (a counter is added within one second), and older dated copies are
        pruned (:data:`KEEP_PREVIOUS_FILES`, :data:`KEEP_PREVIOUS_BYTES`) — never this one."""
        if session.sample_count == 0 and session.model is None:
            return None
        stem = f"session-{_file_scene_name(session.scene_name)}-{_stamp()}"
        path = self.dir / f"{stem}{SESSION_SUFFIX}"
        k = 1
        while path.exists():
            k += 1
            path = self.dir / f"{stem}-{k}{SESSION_SUFFIX}"
        save_session(session, path)
        prune(self.previous_files(), KEEP_PREVIOUS_FILES, KEEP_PREVIOUS_BYTES, protect=path)
        return path

    def previous_files(self) -> list[Path]:
        """The dated copies ``session-*.flexirob`` in the sessions folder."""
        return [p for p in self.dir.glob(f"session-*{SESSION_SUFFIX}") if p.is_file()]

    # -- export / import -------------------------------------------------------------------
    @staticmethod
    def export_bytes(session: Session) -> tuple[str, bytes]:
        """A download's file name and content."""
        with tempfile.TemporaryDirectory() as d:
            path = Path(d) / "session.flexirob"
            save_session(session, path)
            data = path.read_bytes()
        return f"flexirob-{_file_scene_name(session.scene_name)}-{_stamp()}{SESSION_SUFFIX}", data

    @staticmethod
    def read_upload(name: str, data: bytes) -> tuple[Session, Scene, Learner | None]:
        """Validate an uploaded session completely: SessionError naming the upload (never a temporary
        path) on any problem. Writes only into a private temporary folder, under a fixed name.

        Checks, in order: the size (≤ :data:`MAX_UPLOAD_BYTES`, before anything is written), every
        bound and field of the file, the embedded scene and its collision geometry
        (:func:`validate_session_file`), then the scene and the network are rebuilt (:func:`rebuild`).
        ``name`` is shown as :func:`upload_name` makes it."""
        shown = upload_name(name)
        if not isinstance(data, bytes | bytearray | memoryview):
            raise SessionError(f"{shown}: the upload holds no file content")
        if len(data) > MAX_UPLOAD_BYTES:
            raise SessionError(f"{shown}: {len(data)} bytes is larger than the {MAX_UPLOAD_BYTES} bytes accepted")
        with tempfile.TemporaryDirectory(prefix="flexirob-upload-") as d:
            path = Path(d) / "upload.flexirob"
            try:
                path.write_bytes(bytes(data))
                session = validate_session_file(path)
            except FlexirobError as exc:
                raise SessionError(_renamed(exc, path, shown)) from None
            except OSError as exc:
                raise SessionError(f"{shown}: cannot be read ({exc.strerror or exc})") from None
        try:
            scene, learner = rebuild(session)
        except FlexirobError as exc:
            raise SessionError(f"{shown}: {_one_line(exc)}") from None
        return session, scene, learner


def _one_line(exc: BaseException) -> str:
    lines = str(exc).splitlines() or [type(exc).__name__]
    return lines[0] + (f" (and {len(lines) - 1} more lines)" if len(lines) > 1 else "")


def _renamed(exc: BaseException, path: Path, shown: str) -> str:
    """``exc``'s message with the temporary ``path`` (and its folder) replaced by the upload's name."""
    text = _one_line(exc).replace(str(path), shown).replace(str(path.parent), "")
    return text if text.startswith(shown) else f"{shown}: {text}"


def rebuild(session: Session) -> tuple[Scene, Learner | None]:
    """The scene and trained network a session describes (SceneError, LearnerError … if invalid)."""
    scene = scene_from_session(session) if session.scene_text else load_scene(scene_path(session.scene_name))
    learner = trained_learner(session) if session.model is not None and session.learner_name else None
    return scene, learner
