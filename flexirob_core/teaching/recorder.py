"""The recorder: keeps training samples at a fixed spacing while the robot is in impedance mode.

The interaction controller hands every 1 kHz sample of the impedance (recording) phase to
:meth:`Recorder.offer`. Keeping all of them would give thousands of nearly identical points per
area; the paper's explorations have 150–300 points per area (Sec. V-A), so a sample is kept only
if the end-effector moved at least ``spacing_m`` from the last kept sample *and* at least
``min_interval_s`` of simulated time passed since it (the interval bounds the rate when the hand
moves fast). The first sample of an area is always kept.

Areas: :meth:`start_area` opens one at the posture ``q_init`` where impedance mode began,
:meth:`finish_area` closes it into an :class:`AreaRecord`, :meth:`discard_current` drops the open
one, :meth:`discard_last_area` drops the last finished one. :meth:`dataset` concatenates the
finished areas for training.

Non-finite samples (a NaN from a diverging plant or a bad sensor) are never stored; they are
counted in :attr:`Recorder.rejected`.

*Flagged samples.* A sample carries ``flags``, a bit set: :data:`OUTSIDE_AREA` (the hand was
outside the area's box) and :data:`COLLIDING` (a link touched an obstacle). Flagged samples are
kept — in the area, the journal and the session file, so nothing taught is lost — but
:meth:`Recorder.dataset` / :func:`concat_areas` leave them out of the training set; the open
area's counts of each (:attr:`Recorder.open_flag_counts`) are what the teaching page shows.

If a journal is given (:class:`~flexirob_core.persistence.journal.SessionJournal`), every kept sample,
area start/finish/discard and event is appended to it as it happens, so a crash loses at most
about a second of teaching.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from flexirob_core.errors import SessionError
from flexirob_core.teaching.events import Event

# Relative slack on the spacing/interval tests: float rounding of positions and times (e.g.
# 50 × 1e-4 m ≠ 5e-3 m exactly) must not shift a kept sample by one 1 kHz tick.
_SLACK = 1e-9

#: Sample flags (bits of ``Sample.flags`` / ``AreaRecord.flags``).
OUTSIDE_AREA = 1  # the hand was outside the area's box
COLLIDING = 2  # a link of the arm touched an obstacle (or the table)
FLAG_BITS = OUTSIDE_AREA | COLLIDING


def _vec(value: object, n: int, name: str) -> np.ndarray:
    a = np.array(value, dtype=np.float64).reshape(-1)  # a copy: samples must not alias caller buffers
    if a.shape != (n,):
        raise ValueError(f"{name} must have {n} elements, got shape {np.shape(value)}")  # type: ignore[call-overload]
    a.flags.writeable = False
    return a


@dataclass(frozen=True)
class Sample:
    """One 1 kHz sample of the robot during recording.

    Attributes:
        t: simulated time, s.
        x: end-effector (flange) position (3,), m, world frame.
        q: joint angles (7,), rad.
        dq: joint velocities (7,), rad/s.
        force: interaction force on the handle point (3,), N, world frame.
        mode: control mode the sample was taken in, e.g. ``"impedance"``.
        flags: :data:`OUTSIDE_AREA` | :data:`COLLIDING` bits, 0 for a clean sample.

    Arrays are copied to read-only float64 vectors; a wrong length raises :class:`ValueError`.
    Non-finite values are allowed here (the recorder rejects them and counts them).
    """

    t: float
    x: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    force: np.ndarray
    mode: str = "impedance"
    flags: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "t", float(self.t))
        flags = int(self.flags)
        if flags & ~FLAG_BITS or flags < 0:
            raise ValueError(f"flags must be a combination of OUTSIDE_AREA and COLLIDING (0..{FLAG_BITS}), got {flags}")
        object.__setattr__(self, "flags", flags)
        object.__setattr__(self, "x", _vec(self.x, 3, "x"))
        object.__setattr__(self, "q", _vec(self.q, 7, "q"))
        object.__setattr__(self, "dq", _vec(self.dq, 7, "dq"))
        object.__setattr__(self, "force", _vec(self.force, 3, "force"))

    def is_finite(self) -> bool:
        """True if time and every component are finite numbers."""
        return (
            math.isfinite(self.t)
            and bool(np.isfinite(self.x).all())
            and bool(np.isfinite(self.q).all())
            and bool(np.isfinite(self.dq).all())
            and bool(np.isfinite(self.force).all())
        )


@dataclass
class AreaRecord:
    """The kept samples of one taught workspace area.

    Attributes:
        name: display name, unique within a session (default ``"area 1"``, ``"area 2"`` …).
        q_init: posture where impedance mode (recording) began (7,), rad.
        t: sample times (n,), s.
        x: end-effector positions (n, 3), m.
        q: joint angles (n, 7), rad.
        dq: joint velocities (n, 7), rad/s.
        force: interaction forces (n, 3), N.
        flags: per sample :data:`OUTSIDE_AREA` | :data:`COLLIDING` bits (n,) uint8; None (an old
            session) means all clean.
    """

    name: str
    q_init: np.ndarray
    t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    x: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    q: np.ndarray = field(default_factory=lambda: np.zeros((0, 7)))
    dq: np.ndarray = field(default_factory=lambda: np.zeros((0, 7)))
    force: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    flags: np.ndarray | None = None

    ARRAYS = ("q_init", "t", "x", "q", "dq", "force")  # names of the float arrays, in file order

    def __post_init__(self) -> None:
        n = int(np.shape(self.t)[0]) if np.ndim(self.t) == 1 else 0
        if self.flags is None:
            self.flags = np.zeros(n, dtype=np.uint8)
        else:
            f = np.asarray(self.flags)
            if f.shape != (n,) or not np.isfinite(f).all() or np.any((f < 0) | (f > FLAG_BITS) | (f != np.round(f))):
                raise SessionError(
                    f"area {self.name!r}: flags must be {n} integers in 0..{FLAG_BITS}, got shape {f.shape}"
                )
            self.flags = f.astype(np.uint8)

    def __len__(self) -> int:
        return int(self.t.shape[0])

    @property
    def clean(self) -> np.ndarray:
        """Boolean mask (n,) of the samples without a flag: those that go into training."""
        assert self.flags is not None
        return self.flags == 0

    @property
    def outside_count(self) -> int:
        """Samples taken with the hand outside the area's box."""
        assert self.flags is not None
        return int(np.count_nonzero(self.flags & OUTSIDE_AREA))

    @property
    def colliding_count(self) -> int:
        """Samples taken while a link touched an obstacle."""
        assert self.flags is not None
        return int(np.count_nonzero(self.flags & COLLIDING))

    def check(self) -> None:
        """Raise :class:`SessionError` unless shapes agree and every value is finite."""
        n = self.t.shape[0] if self.t.ndim == 1 else -1
        expected = {"q_init": (7,), "t": (n,), "x": (n, 3), "q": (n, 7), "dq": (n, 7), "force": (n, 3)}
        for key, shape in expected.items():
            a = getattr(self, key)
            if not isinstance(a, np.ndarray) or a.shape != shape:
                raise SessionError(
                    f"area {self.name!r}: {key} must have shape {shape} (n = {n} samples), got {np.shape(a)}"
                )
            if not np.isfinite(a).all():
                raise SessionError(f"area {self.name!r}: {key} contains NaN or inf")
        f = self.flags
        if not isinstance(f, np.ndarray) or f.shape != (n,) or np.any(f > FLAG_BITS):
            raise SessionError(
                f"area {self.name!r}: flags must be {n} values in 0..{FLAG_BITS}, got {None if f is None else f.shape}"
            )

    @classmethod
    def from_samples(cls, name: str, q_init: np.ndarray, samples: Sequence[Sample]) -> AreaRecord:
        """Stack kept samples into an area."""
        n = len(samples)
        return cls(
            name=name,
            q_init=np.array(q_init, dtype=np.float64).reshape(7),
            t=np.array([s.t for s in samples], dtype=np.float64).reshape(n),
            x=np.array([s.x for s in samples], dtype=np.float64).reshape(n, 3),
            q=np.array([s.q for s in samples], dtype=np.float64).reshape(n, 7),
            dq=np.array([s.dq for s in samples], dtype=np.float64).reshape(n, 7),
            force=np.array([s.force for s in samples], dtype=np.float64).reshape(n, 3),
            flags=np.array([s.flags for s in samples], dtype=np.uint8).reshape(n),
        )

    def equals(self, other: AreaRecord) -> bool:
        """Exact equality: same name and bit-identical arrays (flags included)."""
        return self.name == other.name and all(
            getattr(self, k).shape == getattr(other, k).shape
            and getattr(self, k).tobytes() == getattr(other, k).tobytes()
            for k in (*self.ARRAYS, "flags")
        )


def concat_areas(
    areas: Sequence[AreaRecord], include_flagged: bool = False
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The training set of ``areas`` in order: x (n, 3) m, q (n, 7) rad, area index (n,) int64.

    Flagged samples (outside the box, colliding) are left out unless ``include_flagged``."""
    if not areas:
        return np.zeros((0, 3)), np.zeros((0, 7)), np.zeros(0, dtype=np.int64)
    keep = [np.ones(len(a), bool) if include_flagged else a.clean for a in areas]
    x = np.concatenate([a.x[k] for a, k in zip(areas, keep, strict=True)], axis=0).reshape(-1, 3)
    q = np.concatenate([a.q[k] for a, k in zip(areas, keep, strict=True)], axis=0).reshape(-1, 7)
    idx = np.concatenate([np.full(int(k.sum()), i, dtype=np.int64) for i, k in enumerate(keep)])
    return x, q, idx


#: An area with fewer clean samples than this, or fewer than half its samples clean, gives the
#: network too little to learn its posture from (a taught helix yields 150–300).
MIN_TRAINED_SAMPLES = 30


def undertrained_areas(areas: Sequence[AreaRecord]) -> list[str]:
    """Per finished area that training would barely see, what to say (``MIN_TRAINED_SAMPLES``):
    e.g. "area 'left': only 3 of 181 samples are trained on (flagged: 178 while colliding)". Without its
    samples the network carries another area's posture there."""
    out = []
    for a in areas:
        n, k = len(a), int(np.count_nonzero(a.clean))
        if n and (k < MIN_TRAINED_SAMPLES or 2 * k < n):
            why = ", ".join(
                f"{c} {w}"
                for w, c in (("outside the box", a.outside_count), ("while colliding", a.colliding_count))
                if c
            )
            out.append(
                f"area {a.name!r}: only {k} of {n} samples are trained on" + (f" (flagged: {why})" if why else "")
            )
    return out


class RecordingJournal(Protocol):
    """What the recorder needs from a journal (implemented by ``SessionJournal``)."""

    def append_area_start(self, name: str, q_init: np.ndarray, t: float) -> None: ...
    def append_sample(self, area_name: str, sample: Sample) -> None: ...
    def append_area_finish(self, name: str, n_samples: int) -> None: ...
    def append_area_discard(self, name: str) -> None: ...
    def append_area_removed(self, name: str) -> None: ...
    def append_area_restored(self, record: AreaRecord) -> None: ...
    def append_event(self, event: Event) -> None: ...
    def tick(self) -> None: ...


class _OpenArea:
    """The area being recorded: kept samples in a list (cheap appends at 1 kHz)."""

    def __init__(self, name: str, q_init: np.ndarray, t: float) -> None:
        self.name = name
        self.q_init = q_init
        self.t_start = t
        self.samples: list[Sample] = []
        self.outside = 0  # kept samples flagged OUTSIDE_AREA
        self.colliding = 0  # kept samples flagged COLLIDING


class Recorder:
    """Keeps samples at ``spacing_m`` (m) and at least ``min_interval_s`` (s) apart; see the module doc.

    Args:
        spacing_m: minimum end-effector distance between kept samples, m (> 0).
        min_interval_s: minimum simulated time between kept samples, s (≥ 0).
        journal: optional journal that receives every change as it happens.
        areas: finished areas to continue from (e.g. of a recovered session).
        events: event log to continue from.
    """

    def __init__(
        self,
        spacing_m: float = 0.005,
        min_interval_s: float = 0.02,
        journal: RecordingJournal | None = None,
        *,
        areas: Sequence[AreaRecord] = (),
        events: Sequence[Event] = (),
    ) -> None:
        if not (math.isfinite(spacing_m) and spacing_m > 0):
            raise ValueError(f"spacing_m must be a positive number of metres, got {spacing_m!r}")
        if not (math.isfinite(min_interval_s) and min_interval_s >= 0):
            raise ValueError(f"min_interval_s must be >= 0 s, got {min_interval_s!r}")
        self.spacing_m = float(spacing_m)
        self.min_interval_s = float(min_interval_s)
        self.journal = journal
        self.areas: list[AreaRecord] = list(areas)
        self.events: list[Event] = list(events)
        self.rejected = 0  # non-finite samples refused (never stored)
        self._open: _OpenArea | None = None
        self._last_x: np.ndarray | None = None
        self._last_t = -math.inf

    # -- areas -----------------------------------------------------------------------------
    def _default_name(self) -> str:
        used = {a.name for a in self.areas}
        k = len(self.areas) + 1
        while f"area {k}" in used:
            k += 1
        return f"area {k}"

    def start_area(self, name: str | None = None, q_init: np.ndarray | None = None, t: float = 0.0) -> str:
        """Open a new area at posture ``q_init`` (7,) rad, simulated time ``t`` s; return its name.

        Raises :class:`SessionError` if an area is already open or the name is taken.
        """
        if self._open is not None:
            raise SessionError(
                f"cannot start an area: {self._open.name!r} is still being recorded (finish or discard it first)"
            )
        if q_init is None:
            raise ValueError("q_init (the posture where recording starts, 7 joint angles in rad) is required")
        q0 = np.array(q_init, dtype=np.float64).reshape(-1)
        if q0.shape != (7,) or not np.isfinite(q0).all():
            raise ValueError(f"q_init must be 7 finite joint angles, got {q_init!r}")
        name = self._default_name() if name is None else str(name)
        if not name.strip():
            raise SessionError("an area name must not be empty")
        if any(a.name == name for a in self.areas):
            raise SessionError(f"an area named {name!r} exists already")
        self._open = _OpenArea(name, q0, float(t))
        self._last_x, self._last_t = None, -math.inf
        if self.journal is not None:
            self.journal.append_area_start(name, q0, float(t))
        return name

    def offer(self, sample: Sample) -> bool:
        """Offer one sample of the open area; keep it if it is far and late enough. Return whether kept.

        Raises :class:`SessionError` if no area is open (the controller must call :meth:`start_area`).
        """
        if self.journal is not None:
            self.journal.tick()  # lets the journal flush on time even while nothing is kept
        area = self._open
        if area is None:
            raise SessionError("no area is being recorded (call start_area first)")
        if not sample.is_finite():
            self.rejected += 1
            return False
        if self._last_x is not None:
            if sample.t - self._last_t < self.min_interval_s * (1 - _SLACK):
                return False
            d = float(np.linalg.norm(sample.x - self._last_x))
            if d < self.spacing_m * (1 - _SLACK):
                return False
        area.samples.append(sample)
        area.outside += bool(sample.flags & OUTSIDE_AREA)
        area.colliding += bool(sample.flags & COLLIDING)
        self._last_x, self._last_t = sample.x, sample.t
        if self.journal is not None:
            self.journal.append_sample(area.name, sample)
        return True

    def finish_area(self) -> AreaRecord:
        """Close the open area and return it (it is appended to :attr:`areas`)."""
        area = self._open
        if area is None:
            raise SessionError("no area is being recorded, nothing to finish")
        record = AreaRecord.from_samples(area.name, area.q_init, area.samples)
        self.areas.append(record)
        self._open = None
        if self.journal is not None:
            self.journal.append_area_finish(record.name, len(record))
        return record

    def discard_current(self) -> None:
        """Drop the open area and its samples (no-op if none is open)."""
        if self._open is None:
            return
        name = self._open.name
        self._open = None
        if self.journal is not None:
            self.journal.append_area_discard(name)

    def discard_last_area(self) -> AreaRecord | None:
        """Remove and return the last finished area (None if there is none)."""
        if not self.areas:
            return None
        record = self.areas.pop()
        if self.journal is not None:
            self.journal.append_area_removed(record.name)
        return record

    def log_event(self, event: Event) -> None:
        """Append an interaction event to the log (and the journal)."""
        self.events.append(event)
        if self.journal is not None:
            self.journal.append_event(event)

    # -- views -----------------------------------------------------------------------------
    @property
    def current(self) -> AreaRecord | None:
        """A snapshot of the area being recorded, or None. O(n): for display, not the 1 kHz loop."""
        if self._open is None:
            return None
        return AreaRecord.from_samples(self._open.name, self._open.q_init, self._open.samples)

    def current_points(self) -> np.ndarray | None:
        """End-effector positions (n, 3) m kept so far in the open area, or None (for display)."""
        if self._open is None or not self._open.samples:
            return None
        return np.array([s.x for s in self._open.samples])

    @property
    def current_name(self) -> str | None:
        """Name of the area being recorded, or None."""
        return None if self._open is None else self._open.name

    @property
    def current_key(self) -> tuple[str, float] | None:
        """(name, start time s) of the area being recorded, or None: tells a recording from an
        earlier one of the same name (discarded, then started again)."""
        return None if self._open is None else (self._open.name, self._open.t_start)

    @property
    def sample_count(self) -> int:
        """Number of samples kept so far in the open area (0 if none is open)."""
        return 0 if self._open is None else len(self._open.samples)

    def open_samples(self, since: int = 0) -> list[Sample]:
        """The open area's kept samples from index ``since`` on (a new list; [] if none is open)."""
        return [] if self._open is None else self._open.samples[max(0, int(since)) :]

    @property
    def open_flag_counts(self) -> tuple[int, int]:
        """(outside the box, colliding) kept samples of the open area so far; (0, 0) if none is open."""
        return (0, 0) if self._open is None else (self._open.outside, self._open.colliding)

    def restore_area(self, record: AreaRecord, index: int | None = None) -> None:
        """Put a finished area back (Undo of :meth:`discard_last_area`), at ``index`` (default: last).

        Raises :class:`SessionError` if an area of that name exists already."""
        if any(a.name == record.name for a in self.areas):
            raise SessionError(f"an area named {record.name!r} exists already")
        record.check()
        k = len(self.areas) if index is None else max(0, min(int(index), len(self.areas)))
        self.areas.insert(k, record)
        if self.journal is not None:
            self.journal.append_area_restored(record)

    def dataset(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Finished areas' clean samples in order: x (n, 3) m, q (n, 7) rad, area index (n,) int64."""
        return concat_areas(self.areas)
