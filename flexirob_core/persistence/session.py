"""Sessions: everything of one teaching session in one versioned file (SPEC §10).

A :class:`Session` holds the scene (its name and TOML text, so the file is self-contained), the
robot, the recorded areas, the interaction event log, the learner and its configuration, the
trained network (a learner's ``export_params()`` output) and evaluation results.

File format (docs/session-format.md): a zip archive with exactly two members,

* ``session.json`` — the manifest: ``{"format": "flexirob-session", "version": 1, ...}``
  with metadata, events, area names and sizes, learner, model config and array list, evaluation;
* ``arrays.npz`` — every array, written by ``np.savez`` under names ``areas/<i>/<field>`` and
  ``model/<name>`` (and ``stream/<name>``: the state stream, format version 2, read and
  validated by :mod:`flexirob_core.persistence.stream`).

A session with a state stream is written as version 2, one without as version 1 (so older
readers still open it); both versions are read.

Joint convention: the manifest's ``joint_convention`` says which LWR IV joint signs its joint
arrays use (``"lwr4-public"``, :mod:`flexirob_core.robot.joint_convention`); a file without it
was written before the change (``"legacy"``: A2, A6 about +y). :func:`load_session` converts a
legacy ``kuka_lwr4`` session on load (:func:`migrate_legacy_session`): every sample's q_init, q
and q̇, the stream's q and q̇, the embedded scene's ``start_q`` and the trained model (exactly,
or dropped with a note that it must be retrained); :attr:`Session.migration_notes` says what
was done. Saving writes the current convention, so a migrated session is saved converted.

:func:`save_session` writes atomically (temp file in the same folder, fsync, ``os.replace``), so a
failed save leaves the previous file intact. :func:`load_session` is pure and validates
everything before building anything; any problem raises :class:`SessionError` naming the file and
the problem. No pickle anywhere: arrays are read with ``allow_pickle=False`` and must be numeric.
"""

from __future__ import annotations

import io
import json
import re
import reprlib
import zipfile
from collections import Counter
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from flexirob_core import __version__, limits
from flexirob_core.errors import FlexirobError, JointConventionError, LearnerError, SceneError, SessionError
from flexirob_core.persistence.atomic_file import atomic_write
from flexirob_core.persistence.safe_zip import (
    READ_ERRORS,
    NpyHeader,
    check_directory,
    check_member_sizes,
    read_capped,
    read_npz,
    unsafe_name,
)
from flexirob_core.persistence.stream import ARRAY_KEY as _STREAM_KEY
from flexirob_core.persistence.stream import (
    StateStream,
    StreamInfo,
    expected_stream_arrays,
    stream_from_members,
    stream_to_members,
)
from flexirob_core.robot.joint_convention import (
    JOINT_CONVENTION,
    LEGACY_CONVENTION,
    N_JOINTS,
    check_convention,
    legacy_to_public,
)
from flexirob_core.teaching.events import Event
from flexirob_core.teaching.recorder import AreaRecord, concat_areas

FORMAT = "flexirob-session"
VERSION = 2  # with a state stream; a session without one is written as version 1
SUPPORTED_VERSIONS = (1, 2)
MANIFEST = "session.json"
ARRAYS = "arrays.npz"
MEMBERS = (MANIFEST, ARRAYS)

# Bounds on what an import may cost (flexirob_core/limits.py, docs/limits.md); checked on the
# zip's declared sizes *before* extracting, and again while reading (a member may lie).
MAX_TOTAL_BYTES = limits.SESSION_MAX_TOTAL_BYTES  # uncompressed, all members together
MAX_MANIFEST_BYTES = limits.SESSION_MAX_MANIFEST_BYTES
MAX_FILE_BYTES = limits.FILE_MAX_BYTES  # the archive itself on disk
MAX_SAMPLES = limits.SESSION_MAX_SAMPLES  # over all areas
MAX_AREAS = limits.SESSION_MAX_AREAS
MAX_ARRAY_MEMBERS = limits.NPZ_MAX_MEMBERS

_AREA_KEY = re.compile(r"^areas/(0|[1-9][0-9]{0,5})/(q_init|t|x|q|dq|force|flags)$")
#: Area arrays a file may lack (written since sample flags exist; an old file's samples are all clean).
_OPTIONAL_AREA_ARRAYS = ("flags",)
_MODEL_KEY = re.compile(r"^model/([A-Za-z0-9_][A-Za-z0-9_.\-]{0,127})$")
_NUMERIC_KINDS = "biuf"  # bool, signed/unsigned int, float; never object, string, void, complex


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="milliseconds")


@dataclass
class Session:
    """One teaching session. See the module docstring; units as in :class:`AreaRecord`.

    Attributes:
        scene_name: name of the work-cell scene (e.g. ``"setup_A"``).
        scene_text: the scene file's TOML text, verbatim.
        robot: robot identifier, e.g. ``"kuka_lwr4"``.
        areas: finished recorded areas, in teaching order.
        events: interaction event log, in time order.
        learner_name: registry name of the learner (``None`` before one is chosen).
        learner_config: the learner's construction options (JSON-able).
        model: the trained network as ``(config, arrays)`` from ``Learner.export_params()``, or None.
        evaluation: evaluation results (JSON-able dict) or None.
        created, modified: ISO-8601 UTC timestamps.
        stream: the state stream (format version 2), or None (version 1 files have none).
        format_version: file format version the session was read from (a new session: 1; it
            is written as 2 once it has a stream).
        migration_notes: what loading converted (a legacy joint convention: module docstring);
            empty for a current file. Not saved.
    """

    scene_name: str = ""
    scene_text: str = ""
    robot: str = "kuka_lwr4"
    areas: list[AreaRecord] = field(default_factory=list)
    events: list[Event] = field(default_factory=list)
    learner_name: str | None = None
    learner_config: dict = field(default_factory=dict)
    model: tuple[dict, dict[str, np.ndarray]] | None = None
    evaluation: dict | None = None
    created: str = field(default_factory=_now)
    modified: str = field(default_factory=_now)
    format_version: int = 1
    stream: StateStream | None = None
    migration_notes: list[str] = field(default_factory=list)

    def touch(self) -> None:
        """Set :attr:`modified` to now (save_session does not change its argument)."""
        self.modified = _now()

    def dataset(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Training data of all areas: x (n, 3) m, q (n, 7) rad, area index (n,) int64."""
        return concat_areas(self.areas)

    @property
    def sample_count(self) -> int:
        return sum(len(a) for a in self.areas)


# ---------------------------------------------------------------------------------------------
# manifest schema (pydantic v2): strict, no unknown keys, finite floats


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False)


class _Scene(_Strict):
    name: str = Field(max_length=limits.SCENE_MAX_NAME_CHARS)
    text: str = Field(max_length=limits.SCENE_MAX_BYTES)


class _AreaInfo(_Strict):
    name: str = Field(min_length=1, max_length=limits.SESSION_MAX_NAME_CHARS)
    samples: int = Field(ge=0, le=limits.SESSION_MAX_SAMPLES_PER_AREA)


class _EventInfo(_Strict):
    t: float = Field(strict=False)  # JSON "1" for 1.0 is harmless
    kind: str
    from_mode: str
    to_mode: str
    reason: str


class _Learner(_Strict):
    name: str | None
    config: dict[str, Any]


class _ArrayInfo(_Strict):
    shape: list[int]
    dtype: str


class _Model(_Strict):
    config: dict[str, Any]
    arrays: dict[str, _ArrayInfo]


class _Manifest(_Strict):
    format: str
    version: int
    generator: str
    created: str
    modified: str
    robot: str
    scene: _Scene
    areas: list[_AreaInfo] = Field(max_length=MAX_AREAS)
    events: list[_EventInfo] = Field(max_length=limits.SESSION_MAX_EVENTS)
    learner: _Learner
    model: _Model | None
    evaluation: dict[str, Any] | None
    stream: StreamInfo | None = None  # format version 2 only
    joint_convention: str | None = Field(default=None, max_length=32)  # None: legacy (module docstring)


# ---------------------------------------------------------------------------------------------
# save


def _json_dumps(obj: Any, what: str) -> str:
    try:
        return json.dumps(obj, allow_nan=False, ensure_ascii=False, indent=1)
    except (TypeError, ValueError) as exc:
        raise SessionError(f"cannot save the session: {what} is not JSON-able with finite numbers ({exc})") from None


def _session_to_members(session: Session) -> tuple[bytes, dict[str, np.ndarray]]:
    """Validate ``session`` and return (manifest bytes, arrays by npz key)."""
    names = [a.name for a in session.areas]
    if len(set(names)) != len(names):
        raise SessionError(f"cannot save the session: area names are not unique ({names})")
    arrays: dict[str, np.ndarray] = {}
    for i, area in enumerate(session.areas):
        area.check()
        for key in AreaRecord.ARRAYS:
            arrays[f"areas/{i}/{key}"] = np.ascontiguousarray(getattr(area, key), dtype=np.float64)
        if area.flags is not None and area.flags.any():  # a clean area is written as before
            arrays[f"areas/{i}/flags"] = np.ascontiguousarray(area.flags, dtype=np.float64)
    model_json = None
    if session.model is not None:
        if session.learner_name is None:
            raise SessionError("cannot save the session: it has a model but no learner_name")
        config, model_arrays = session.model
        infos = {}
        for name, a in model_arrays.items():
            a = np.asarray(a)
            if not _MODEL_KEY.match(f"model/{name}"):
                raise SessionError(f"cannot save the session: model array name {name!r} is not allowed")
            if a.dtype.kind not in _NUMERIC_KINDS:
                raise SessionError(f"cannot save the session: model array {name!r} has non-numeric dtype {a.dtype}")
            if a.dtype.kind == "f" and not np.isfinite(a).all():
                raise SessionError(f"cannot save the session: model array {name!r} contains NaN or inf")
            arrays[f"model/{name}"] = a
            infos[name] = {"shape": list(a.shape), "dtype": a.dtype.str}
        model_json = {"config": config, "arrays": infos}
    stream_json = None
    if session.stream is not None:
        stream_json, stream_arrays = stream_to_members(session.stream)
        arrays.update(stream_arrays)
    manifest = {
        "format": FORMAT,
        "version": VERSION if session.stream is not None else 1,
        "generator": f"flexirob {__version__}",
        "created": session.created,
        "modified": session.modified,
        "robot": session.robot,
        "joint_convention": JOINT_CONVENTION,
        "scene": {"name": session.scene_name, "text": session.scene_text},
        "areas": [{"name": a.name, "samples": len(a)} for a in session.areas],
        "events": [e.to_dict() for e in session.events],
        "learner": {"name": session.learner_name, "config": session.learner_config},
        "model": model_json,
        "evaluation": session.evaluation,
    }
    if stream_json is not None:
        manifest["stream"] = stream_json
    text = _json_dumps(manifest, "the manifest (learner config, model config or evaluation)")
    data = text.encode("utf-8")
    # Refuse to write what load_session would refuse to read.
    total = len(data) + sum(a.nbytes for a in arrays.values())
    if len(data) > MAX_MANIFEST_BYTES or total > MAX_TOTAL_BYTES:
        raise SessionError(f"cannot save the session: {total} bytes exceed the {MAX_TOTAL_BYTES} byte limit")
    if session.sample_count > MAX_SAMPLES:
        raise SessionError(f"cannot save the session: {session.sample_count} samples exceed the limit of {MAX_SAMPLES}")
    if len(session.areas) > MAX_AREAS or len(session.events) > limits.SESSION_MAX_EVENTS:
        raise SessionError(
            f"cannot save the session: {len(session.areas)} areas / {len(session.events)} events exceed the "
            f"limits of {MAX_AREAS} / {limits.SESSION_MAX_EVENTS}"
        )
    return data, arrays


def save_session(session: Session, path: str | Path) -> Path:
    """Write ``session`` to ``path`` as one file, atomically; return the path.

    Raises :class:`SessionError` if the session is invalid (nothing is written then) or the
    folder does not exist. On any failure the previous file at ``path`` is left as it was.
    """
    p = Path(path)
    manifest, arrays = _session_to_members(session)
    npz = io.BytesIO()
    np.savez(npz, **arrays)  # type: ignore[arg-type]  # numpy stubs type **kwds as allow_pickle
    with atomic_write(p, "wb", SessionError) as f:
        # Level 1: a 2 h stream (64 MB of arrays) deflates in 0.9 s instead of 2.0 s at level 6, to
        # 15.7 MB instead of 15.5 — every autosave, and the one a stop waits for, writes it whole.
        with zipfile.ZipFile(f, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=1) as zf:
            zf.writestr(MANIFEST, manifest)
            zf.writestr(ARRAYS, npz.getvalue())
    return p


# ---------------------------------------------------------------------------------------------
# load


def _unsafe_name(name: str) -> bool:
    """True for member names that could escape an extraction folder or confuse a reader."""
    return unsafe_name(name)


def _reject_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a finite number")


def _parse_manifest(data: bytes, where: str) -> _Manifest:
    try:
        obj = json.loads(data.decode("utf-8"), parse_constant=_reject_constant)
    except UnicodeDecodeError as exc:
        raise SessionError(f"{where}: {MANIFEST} is not UTF-8 text ({exc})") from None
    except json.JSONDecodeError as exc:
        raise SessionError(
            f"{where}: {MANIFEST} is not valid JSON (line {exc.lineno}, column {exc.colno}: {exc.msg})"
        ) from None
    except ValueError as exc:  # NaN / Infinity tokens
        raise SessionError(f"{where}: {MANIFEST} contains a non-finite number ({exc})") from None
    except RecursionError:
        raise SessionError(f"{where}: {MANIFEST} is nested too deeply") from None
    if not isinstance(obj, dict):
        raise SessionError(f"{where}: {MANIFEST} must hold a JSON object, got {type(obj).__name__}")
    fmt = obj.get("format")
    if fmt != FORMAT:
        raise SessionError(f"{where}: not a flexirob session (format {_short(fmt)}, expected {FORMAT!r})")
    version = obj.get("version")
    if isinstance(version, bool) or not isinstance(version, int) or version not in SUPPORTED_VERSIONS:
        supported = ", ".join(str(v) for v in SUPPORTED_VERSIONS)
        raise SessionError(
            f"{where}: session format version {_short(version)} is not supported "
            f"(this flexirob reads version {supported})"
        )
    try:
        return _Manifest.model_validate(obj)
    except RecursionError:
        raise SessionError(f"{where}: {MANIFEST} is nested too deeply") from None
    except ValidationError as exc:
        problems = "; ".join(
            f"{'.'.join(str(p) for p in e['loc']) or '(top)'}: {_short(e['msg'])}" for e in exc.errors()[:5]
        )
        more = "" if exc.error_count() <= 5 else f" (and {exc.error_count() - 5} more)"
        raise SessionError(f"{where}: {MANIFEST} does not match the session schema: {problems}{more}") from None


def _short(v: Any) -> str:
    """A bounded one-line repr for messages (values come from hostile files)."""
    return _REPR.repr(v).replace("\n", " ")


_REPR = reprlib.Repr()  # attributes, not keywords: Python 3.11 has no keyword form
_REPR.maxstring = 80
_REPR.maxother = 80
_REPR.maxlevel = 3
_REPR.maxlist = 5
_REPR.maxdict = 5


def _area_shapes(n: int) -> dict[str, tuple[int, ...]]:
    return {"q_init": (7,), "t": (n,), "x": (n, 3), "q": (n, 7), "dq": (n, 7), "force": (n, 3), "flags": (n,)}


def _expected_arrays(m: _Manifest, where: str) -> dict[str, tuple[tuple[int, ...], np.dtype]]:
    """Every array the manifest declares: npz key -> (shape, dtype)."""
    expected: dict[str, tuple[tuple[int, ...], np.dtype]] = {}
    f64 = np.dtype(np.float64)
    for i, info in enumerate(m.areas):
        for k, shape in _area_shapes(info.samples).items():
            expected[f"areas/{i}/{k}"] = (shape, f64)
    if m.model is not None:
        for k, ainfo in m.model.arrays.items():
            if not _MODEL_KEY.match(f"model/{k}"):
                raise SessionError(f"{where}: {MANIFEST}: model.arrays: array name {_short(k)} is not allowed")
            try:
                dtype = np.dtype(ainfo.dtype)
            except (TypeError, ValueError):
                raise SessionError(
                    f"{where}: {MANIFEST}: model.arrays.{k}.dtype: {_short(ainfo.dtype)} is not a dtype"
                ) from None
            if dtype.kind not in limits.NPY_NUMERIC_KINDS or dtype.fields is not None or dtype.subdtype is not None:
                raise SessionError(f"{where}: {MANIFEST}: model.arrays.{k}.dtype: {dtype} is not numeric")
            if len(ainfo.shape) > limits.NPY_MAX_NDIM or any(d < 0 for d in ainfo.shape):
                raise SessionError(f"{where}: {MANIFEST}: model.arrays.{k}.shape: {_short(ainfo.shape)} is not allowed")
            expected[f"model/{k}"] = (tuple(ainfo.shape), dtype)
    if m.stream is not None:
        if m.version < 2:
            raise SessionError(f"{where}: {MANIFEST}: stream: a version {m.version} session has no state stream")
        expected.update(expected_stream_arrays(m.stream, f"{where}: {MANIFEST}: stream"))
    return expected


def _check_learner_bounds(m: _Manifest, expected: dict[str, tuple[tuple[int, ...], np.dtype]], where: str) -> None:
    """The learner's declared sizes (config and array shapes) within bounds, before any allocation."""
    from flexirob_core.learning.base import Learner, learner_class

    try:  # the generic bounds first: refusing needs no learner module imported
        Learner.check_params_bounds(m.learner.config, {})
        if m.model is not None:
            Learner.check_params_bounds(m.model.config, {})
    except LearnerError as exc:
        raise SessionError(f"{where}: {MANIFEST}: learner.config: {exc}") from None
    cls: Any = Learner  # the interface's generic bounds when the learner is not installed
    if m.learner.name is not None:
        try:
            cls = learner_class(m.learner.name)
        except LearnerError:
            cls = Learner  # a learner this installation lacks: the generic bounds still apply
    try:
        cls.check_params_bounds(m.learner.config, {})
    except LearnerError as exc:
        raise SessionError(f"{where}: {MANIFEST}: learner.config: {exc}") from None
    if m.model is not None:
        shapes = {k[6:]: (shape, dtype) for k, (shape, dtype) in expected.items() if k.startswith("model/")}
        try:
            cls.check_params_bounds(m.model.config, shapes)
        except LearnerError as exc:
            raise SessionError(f"{where}: {MANIFEST}: model: {exc}") from None


def _read_arrays(npz: io.BytesIO, m: _Manifest, where: str, budget: int) -> dict[str, np.ndarray]:
    """Parse ``arrays.npz`` against the manifest: every header checked before any data is read."""
    expected = _expected_arrays(m, where)
    areas = {f"areas/{i}": (i, info) for i, info in enumerate(m.areas)}

    def key_check(key: str) -> None:
        if not (_AREA_KEY.match(key) or _MODEL_KEY.match(key) or _STREAM_KEY.match(key)):
            raise SessionError(f"{where}: {ARRAYS} has an unknown array {_short(key)}")
        if key not in expected:
            raise SessionError(f"{where}: {ARRAYS} has array(s) {key} not listed in {MANIFEST}")

    def header_check(key: str, h: NpyHeader) -> None:
        shape, dtype = expected[key]
        if key.startswith("areas/"):
            i, info = areas[key.rsplit("/", 1)[0]]
            field_name = key.rsplit("/", 1)[1]
            if h.dtype != dtype:
                raise SessionError(f"{where}: array {key} must be float64, got {h.dtype}")
            if h.shape != shape:
                raise SessionError(
                    f"{where}: area {i} ({info.name!r}): {field_name} has shape {h.shape}, expected "
                    f"{shape} ({info.samples} samples per the manifest)"
                )
        elif key.startswith("stream/"):
            if h.shape != shape or h.dtype != dtype:
                raise SessionError(
                    f"{where}: state stream array {key[7:]} is {h.dtype}{h.shape}, the manifest implies {dtype}{shape}"
                )
        elif h.shape != shape or h.dtype.str != dtype.str:
            raise SessionError(
                f"{where}: model array {key[6:]!r} is {h.dtype.str}{list(h.shape)} but the "
                f"manifest says {dtype.str}{list(shape)}"
            )

    arrays = read_npz(
        npz,
        where,
        SessionError,
        max_members=limits.NPZ_MAX_MEMBERS,
        budget=budget,
        key_check=key_check,
        header_check=header_check,
        what=ARRAYS,
    )
    missing = sorted(k for k in expected.keys() - arrays.keys() if k.rsplit("/", 1)[-1] not in _OPTIONAL_AREA_ARRAYS)
    if missing:
        raise SessionError(
            f"{where}: {ARRAYS} lacks array(s) {', '.join(missing[:5])}"
            f"{' …' if len(missing) > 5 else ''} listed in {MANIFEST}"
        )
    for key, arr in arrays.items():
        if arr.dtype.kind == "f" and not np.isfinite(arr).all():
            raise SessionError(f"{where}: array {key!r} contains NaN or inf")
    return arrays


def _build_session(m: _Manifest, arrays: dict[str, np.ndarray], where: str) -> Session:
    """Build the Session from a checked manifest and its checked arrays (copied: owned, writable)."""
    areas = []
    for i, info in enumerate(m.areas):
        a = {k: np.array(arrays[f"areas/{i}/{k}"]) for k in AreaRecord.ARRAYS}
        flags = arrays.get(f"areas/{i}/flags")
        try:
            areas.append(AreaRecord(name=info.name, **a, flags=None if flags is None else np.array(flags)))
        except SessionError as exc:
            raise SessionError(f"{where}: {exc}") from None
    model = None
    if m.model is not None:
        if m.learner.name is None:
            raise SessionError(f"{where}: the session has a model but no learner name")
        marrays = {k: np.array(arrays[f"model/{k}"]) for k in m.model.arrays}
        _check_model(m.learner.name, m.model.config, marrays, where)
        model = (m.model.config, marrays)
    stream = None
    if m.stream is not None:
        stream_arrays = {k: np.array(v) for k, v in arrays.items() if k.startswith("stream/")}
        stream = stream_from_members(m.stream, stream_arrays, where)
    return Session(
        scene_name=m.scene.name,
        scene_text=m.scene.text,
        robot=m.robot,
        areas=areas,
        events=[Event(t=e.t, kind=e.kind, from_mode=e.from_mode, to_mode=e.to_mode, reason=e.reason) for e in m.events],
        learner_name=m.learner.name,
        learner_config=m.learner.config,
        model=model,
        evaluation=m.evaluation,
        created=m.created,
        modified=m.modified,
        format_version=m.version,
        stream=stream,
    )


# ---------------------------------------------------------------------------------------------
# joint-convention migration (module docstring; docs/robot.md "Joint conventions")

#: Robots whose joint convention changed (the URDFs of other robots never did).
MIGRATED_ROBOTS = ("kuka_lwr4",)
_START_Q_LINE = re.compile(r"^(\s*start_q\s*=\s*)\[[^\]]*\]", re.MULTILINE)


def migrate_legacy_session(session: Session, where: str) -> list[str]:
    """Convert ``session`` (read in the legacy joint convention) in place; return and record notes.

    Sessions of robots other than the LWR IV are unchanged. Every joint array is converted by
    :func:`~flexirob_core.robot.joint_convention.legacy_to_public` (exact: a sign flip); the
    trained model by :func:`~flexirob_core.learning.convention_migration.legacy_model_to_public`,
    or dropped (the samples stay) if its learner's models cannot be converted exactly. Raises
    :class:`SessionError` if the embedded scene's ``start_q`` cannot be rewritten."""
    if session.robot not in MIGRATED_ROBOTS:
        return []
    notes = []
    n = 0
    for area in session.areas:
        area.q_init = legacy_to_public(area.q_init)
        area.q = legacy_to_public(area.q)
        area.dq = legacy_to_public(area.dq)
        n += len(area)
    if session.areas:
        notes.append(f"{n} samples of {len(session.areas)} areas converted (A2, A6 negated)")
    stream = session.stream
    if stream is not None and len(stream.joint_names) == N_JOINTS:
        for key in ("q", "dq"):
            stream.columns[key] = legacy_to_public(stream.columns[key])
        notes.append(f"state stream: q and q̇ of {len(stream)} rows converted")
    text = _legacy_scene_text(session.scene_text, where)
    if text != session.scene_text:
        session.scene_text = text
        notes.append("scene start_q converted")
    if session.model is not None and session.learner_name is not None:
        from flexirob_core.learning.convention_migration import legacy_model_to_public

        config, arrays = session.model
        try:
            session.model = legacy_model_to_public(session.learner_name, config, arrays)
            notes.append(f"{session.learner_name} model converted exactly")
        except JointConventionError as exc:
            session.model = None
            notes.append(f"trained model dropped: {exc}")
    session.migration_notes = [f"legacy joint convention: {m}" for m in notes]
    return session.migration_notes


def _legacy_scene_text(text: str, where: str) -> str:
    """The scene text with its ``start_q`` (if any) converted from the legacy convention."""
    if "start_q" not in text:
        return text
    from flexirob_core.cell.scene import scene_from_text

    try:
        scene = scene_from_text(text, f"{where}: scene")
    except SceneError:
        return text  # validation (import) reports it; nothing to convert in a broken scene
    if scene.start_q is None:
        return text
    new_q = legacy_to_public(np.array(scene.start_q, float))
    values = "[" + ", ".join(repr(float(v)) for v in new_q) + "]"
    out, count = _START_Q_LINE.subn(lambda m: m.group(1) + values, text, count=1)
    try:
        got = scene_from_text(out, f"{where}: scene").start_q
        ok = count == 1 and got is not None and np.array_equal(np.array(got), new_q)
    except SceneError:
        ok = False
    if not ok:
        raise SessionError(
            f"{where}: {MANIFEST}: scene.text: start_q of the legacy joint convention cannot be rewritten "
            "(write it as one array `start_q = [...]` at the top of the scene)"
        )
    return out


def _check_model(learner_name: str, config: dict, arrays: dict[str, np.ndarray], where: str) -> None:
    """Rebuild the network with its learner, if that learner is available, to catch mismatches."""
    from flexirob_core.learning.base import learner_class

    try:
        cls = learner_class(learner_name)
    except LearnerError:
        return  # a learner this installation lacks: the structural checks above must do
    try:
        cls.check_params_bounds(config, {k: (v.shape, v.dtype) for k, v in arrays.items()})
        cls.import_params(config, {k: v.copy() for k, v in arrays.items()})
    except LearnerError as exc:
        raise SessionError(f"{where}: the model does not fit learner {learner_name!r}: {_one_line(exc)}") from None
    except (TypeError, ValueError, KeyError, AttributeError, OverflowError, MemoryError, RecursionError) as exc:
        raise SessionError(
            f"{where}: the model does not fit learner {learner_name!r} ({type(exc).__name__}: {_one_line(exc)})"
        ) from None


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return text[:300] + ("…" if len(text) > 300 else "")


def _check_counts(m: _Manifest, where: str) -> None:
    """Totals over the manifest's areas (each one is bounded by the schema)."""
    total = sum(a.samples for a in m.areas)
    if total > MAX_SAMPLES:
        raise SessionError(f"{where}: {MANIFEST}: areas: {total} samples, more than the limit of {MAX_SAMPLES}")
    names = [a.name for a in m.areas]
    if len(set(names)) != len(names):
        raise SessionError(f"{where}: {MANIFEST}: areas: area names are not unique")


def _check_scene_text(m: _Manifest, where: str) -> None:
    """The embedded scene parses and validates (bounds included); SessionError naming the field."""
    if not m.scene.text:
        return
    from flexirob_core.cell.scene import scene_from_text

    try:
        scene_from_text(m.scene.text, f"{where}: {MANIFEST}: scene.text")
    except SceneError as exc:
        lines = str(exc).splitlines()
        more = f" (and {len(lines) - 3} more problems)" if len(lines) > 3 else ""
        raise SessionError("; ".join(lines[:3]) + more) from None


def load_session(path: str | Path) -> Session:
    """Read and fully validate a session file; raise :class:`SessionError` naming file and problem.

    Pure: reads the file, writes nothing. Every bound of ``flexirob_core.limits`` is checked
    before the data it bounds is read (see docs/session-format.md, "what import checks").
    """
    p = Path(path)
    where = str(p)
    try:
        if not p.is_file():
            raise SessionError(f"{where}: no such session file")
        size = p.stat().st_size
        f = open(p, "rb")  # closed by the with below
    except (OSError, ValueError) as exc:  # ValueError: a NUL in the name
        raise SessionError(f"{where}: cannot read the file ({_one_line(exc)})") from None
    with f:
        if size > MAX_FILE_BYTES:
            raise SessionError(f"{where}: file of {size} bytes is larger than the {MAX_FILE_BYTES} byte limit")
        manifest, manifest_size, npz_bytes = _read_members(f, where)
    _check_counts(manifest, where)
    _check_scene_text(manifest, where)
    _check_learner_bounds(manifest, _expected_arrays(manifest, where), where)
    try:
        convention = check_convention(manifest.joint_convention, f"{where}: {MANIFEST}")
    except JointConventionError as exc:
        raise SessionError(str(exc)) from None
    arrays = _read_arrays(npz_bytes, manifest, where, MAX_TOTAL_BYTES - manifest_size)
    del npz_bytes  # the arrays are views of it until _build_session copies them
    session = _build_session(manifest, arrays, where)
    if convention == LEGACY_CONVENTION:
        migrate_legacy_session(session, where)
    return session


def _read_members(f: Any, where: str) -> tuple[_Manifest, int, io.BytesIO]:
    """The parsed manifest, its size and the raw ``arrays.npz`` of the open session archive."""
    check_directory(
        f, where, "the archive", limits.SESSION_MAX_MEMBERS, limits.SESSION_MAX_CENTRAL_DIRECTORY, SessionError
    )
    try:
        zf = zipfile.ZipFile(f)
    except READ_ERRORS:
        raise SessionError(
            f"{where}: not a flexirob session file (not a zip archive, or the file is truncated)"
        ) from None
    with zf:
        infos = zf.infolist()
        for info in infos:
            if _unsafe_name(info.filename):
                raise SessionError(
                    f"{where}: unsafe member name {_short(info.filename)} in the archive "
                    "(absolute path or '..' are never accepted)"
                )
        counts = Counter(i.filename for i in infos)
        dup = sorted(n for n, c in counts.items() if c > 1)
        if dup:
            raise SessionError(f"{where}: member(s) {', '.join(dup[:5])} appear more than once")
        missing = [n for n in MEMBERS if n not in counts]
        if missing:
            raise SessionError(
                f"{where}: missing member(s) {', '.join(missing)} (a session holds {MANIFEST} and {ARRAYS})"
            )
        extra = sorted(set(counts) - set(MEMBERS))
        if extra:
            raise SessionError(
                f"{where}: unknown member(s) {', '.join(_short(n) for n in extra[:5])} "
                f"(a session holds only {MANIFEST} and {ARRAYS})"
            )
        by_name = {i.filename: i for i in infos}
        if by_name[MANIFEST].file_size > MAX_MANIFEST_BYTES:
            raise SessionError(
                f"{where}: {MANIFEST} declares {by_name[MANIFEST].file_size} bytes, more than "
                f"the {MAX_MANIFEST_BYTES} byte limit"
            )
        check_member_sizes(infos, where, "the archive's members", MAX_TOTAL_BYTES, SessionError)
        try:
            manifest_bytes = read_capped(
                zf, by_name[MANIFEST], by_name[MANIFEST].file_size, where, SessionError
            ).getvalue()
            manifest = _parse_manifest(manifest_bytes, where)
            npz_bytes = read_capped(zf, by_name[ARRAYS], by_name[ARRAYS].file_size, where, SessionError)
        except SessionError:
            raise
        except READ_ERRORS as exc:
            raise SessionError(f"{where}: corrupt or truncated archive member ({_one_line(exc)})") from None
    return manifest, len(manifest_bytes), npz_bytes


def validate_session(session: Session, where: str, robot: Any = None) -> Any:
    """Everything an import needs of an in-memory session (e.g. one recovered from a journal).

    Checks the bounds of ``flexirob_core.limits`` (areas, samples, events, the learner's sizes),
    parses the embedded scene and builds its collision geometry (a
    :class:`~flexirob_core.robot.collision.CollisionMonitor` with the scene's obstacles) — so
    FCL is known to accept it. Returns the scene (None if the session names a scene without
    carrying its text). Touches no file. Raises :class:`SessionError` naming ``where``.
    """
    from flexirob_core.cell.scene import scene_from_text
    from flexirob_core.learning.base import Learner, learner_class

    if len(session.areas) > limits.SESSION_MAX_AREAS:
        raise SessionError(f"{where}: {len(session.areas)} areas, more than the limit of {limits.SESSION_MAX_AREAS}")
    if session.sample_count > MAX_SAMPLES:
        raise SessionError(f"{where}: {session.sample_count} samples, more than the limit of {MAX_SAMPLES}")
    if len(session.events) > limits.SESSION_MAX_EVENTS:
        raise SessionError(f"{where}: {len(session.events)} events, more than the limit of {limits.SESSION_MAX_EVENTS}")
    try:
        for area in session.areas:
            area.check()
    except FlexirobError as exc:
        raise SessionError(f"{where}: {_one_line(exc)}") from None
    cls: Any = Learner  # the interface's generic bounds when the learner is not installed
    if session.learner_name is not None:
        try:
            cls = learner_class(session.learner_name)
        except LearnerError:
            cls = Learner
    try:
        cls.check_params_bounds(session.learner_config, {})
    except LearnerError as exc:
        raise SessionError(f"{where}: learner config: {exc}") from None
    if session.model is not None and session.learner_name is not None:
        config, marrays = session.model
        _check_model(session.learner_name, config, {k: np.asarray(v) for k, v in marrays.items()}, where)
    if not session.scene_text:
        return None
    try:
        scene = scene_from_text(session.scene_text, f"{where}: scene")
    except SceneError as exc:
        lines = str(exc).splitlines()
        raise SessionError("; ".join(lines[:3]) + (f" (and {len(lines) - 3} more)" if len(lines) > 3 else "")) from None
    _build_collision_geometry(scene, where, robot)
    return scene


def _build_collision_geometry(scene: Any, where: str, robot: Any) -> None:
    """Build the scene's FCL collision geometry once (it is what the work cell will do)."""
    from flexirob_core.robot.collision import CollisionMonitor
    from flexirob_core.robot.model import RobotModel

    try:
        CollisionMonitor(robot if robot is not None else RobotModel.lwr(), scene.collision_objects)
    except FlexirobError as exc:
        raise SessionError(f"{where}: the scene's collision geometry cannot be built: {_one_line(exc)}") from None


def validate_session_file(path: str | Path, robot: Any = None) -> Session:
    """Everything an import needs, without touching any file: returns the loaded session.

    :func:`load_session` (every bound and field) plus :func:`validate_session` (the embedded
    scene validated and its collision geometry built). The browser tool calls it before it
    changes its sessions folder, and start-up recovery calls it on each candidate file (a file
    that fails is quarantined). ``robot``: a :class:`~flexirob_core.robot.model.RobotModel` to
    reuse (built once otherwise). Raises :class:`SessionError` naming the file and the field.
    """
    session = load_session(path)
    validate_session(session, str(path), robot)
    return session


def load_training_data(path: str | Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """x (n, 3) m, q (n, 7) rad and area index (n,) of a session file, for the training CLI.

    Raises :class:`SessionError` if the file is invalid or holds no samples.
    """
    session = load_session(path)
    if session.sample_count == 0:
        raise SessionError(f"{path}: the session holds no recorded samples")
    return session.dataset()
