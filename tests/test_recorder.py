"""Recorder: spacing of kept samples, area handling, discard paths, NaN rejection, journal calls."""

from __future__ import annotations

import numpy as np
import pytest

from flexirob_core.errors import SessionError
from flexirob_core.teaching.events import Event
from flexirob_core.teaching.recorder import AreaRecord, Recorder, Sample

Q0 = np.linspace(0.1, 0.7, 7)


def line_stream(n: int, speed: float, t0: float = 0.0, dt: float = 1e-3, start=(0.5, 0.0, 0.3)):
    """n samples at 1 kHz of the hand moving along +x at ``speed`` m/s."""
    for i in range(n):
        x = np.array(start) + np.array([speed * i * dt, 0.0, 0.0])
        yield Sample(t=t0 + i * dt, x=x, q=Q0 + i * 1e-5, dq=np.full(7, 0.01), force=[1.0, 0.0, 0.0])


def test_spacing_governs_on_slow_straight_line():
    # 0.1 m/s for 3 s: 0.3 m of travel at 5 mm spacing → a sample every 50 ticks → 60 kept
    # (ticks 0, 50, …, 2950); the 20 ms interval (20 ticks) never binds.
    rec = Recorder(spacing_m=0.005, min_interval_s=0.02)
    rec.start_area(q_init=Q0, t=0.0)
    kept = [s for s in line_stream(3000, 0.1) if rec.offer(s)]
    assert len(kept) == 60 == rec.sample_count
    assert np.allclose(np.diff([s.t for s in kept]), 0.05)
    area = rec.finish_area()
    assert len(area) == 60 and area.x.shape == (60, 3) and area.q.shape == (60, 7)
    assert np.allclose(np.diff(area.x[:, 0]), 0.005)


def test_min_interval_governs_on_fast_motion():
    # 1 m/s: 1 mm per tick, spacing alone would keep every 5th; the 20 ms interval keeps every 20th.
    rec = Recorder(spacing_m=0.005, min_interval_s=0.02)
    rec.start_area(q_init=Q0)
    n = sum(rec.offer(s) for s in line_stream(1000, 1.0))
    assert n == 50


def test_still_hand_keeps_only_first_sample():
    rec = Recorder()
    rec.start_area(q_init=Q0)
    n = sum(rec.offer(s) for s in line_stream(2000, 0.0))
    assert n == 1


def test_area_yields_paper_sized_exploration():
    # A helix-like 10 s wiggle (paper: 150–300 points per area) at ~ 0.1 m/s.
    rec = Recorder()
    rec.start_area(q_init=Q0)
    for i in range(10_000):
        t = i * 1e-3
        x = [0.5 + 0.05 * np.cos(2 * t), 0.05 * np.sin(2 * t), 0.3 + 0.01 * t]
        rec.offer(Sample(t, x, Q0, np.zeros(7), np.zeros(3)))
    assert 150 <= rec.sample_count <= 300


def test_nan_samples_rejected_and_counted():
    rec = Recorder()
    rec.start_area(q_init=Q0)
    good = list(line_stream(200, 0.1))
    bad = [
        Sample(0.0, [np.nan, 0, 0], Q0, np.zeros(7), np.zeros(3)),
        Sample(np.inf, [0, 0, 0], Q0, np.zeros(7), np.zeros(3)),
        Sample(0.1, [0, 0, 0], Q0, np.full(7, np.nan), np.zeros(3)),
        Sample(0.1, [0, 0, 0], Q0, np.zeros(7), [0, np.inf, 0]),
    ]
    assert not any(rec.offer(s) for s in bad)
    for s in good:
        rec.offer(s)
    assert rec.rejected == 4
    area = rec.finish_area()
    for k in AreaRecord.ARRAYS:
        assert np.isfinite(getattr(area, k)).all()


def test_sample_shape_checked():
    with pytest.raises(ValueError, match="q must have 7"):
        Sample(0.0, [0, 0, 0], np.zeros(6), np.zeros(7), np.zeros(3))


def test_default_names_and_dataset_order():
    rec = Recorder()
    for k in range(3):
        assert rec.start_area(q_init=Q0 + k, t=10.0 * k) == f"area {k + 1}"
        for s in line_stream(500, 0.1, t0=10.0 * k, start=(0.5, 0.1 * k, 0.3)):
            rec.offer(s)
        rec.finish_area()
    x, q, area = rec.dataset()
    sizes = [len(a) for a in rec.areas]
    assert x.shape == (sum(sizes), 3) and q.shape == (sum(sizes), 7)
    assert list(np.bincount(area)) == sizes
    assert np.array_equal(x[area == 1], rec.areas[1].x)
    assert rec.start_area("left", q_init=Q0) == "left"
    with pytest.raises(SessionError, match="still being recorded"):
        rec.start_area(q_init=Q0)


def test_discard_paths():
    rec = Recorder()
    rec.start_area(q_init=Q0)
    for s in line_stream(500, 0.1):
        rec.offer(s)
    rec.discard_current()
    assert rec.current is None and rec.sample_count == 0 and rec.areas == []
    rec.discard_current()  # no-op
    assert rec.discard_last_area() is None
    rec.start_area(q_init=Q0)
    for s in line_stream(500, 0.1):
        rec.offer(s)
    snap = rec.current
    assert snap is not None and len(snap) == rec.sample_count == 10
    first = rec.finish_area()
    assert first.name == "area 1"
    rec.start_area(q_init=Q0)
    rec.offer(next(line_stream(1, 0.1)))
    second = rec.finish_area()
    assert rec.discard_last_area() is second
    assert rec.areas == [first]
    assert rec.start_area(q_init=Q0) == "area 2"  # the name is free again


def test_duplicate_name_and_misuse():
    rec = Recorder()
    with pytest.raises(SessionError, match="no area"):
        rec.offer(next(line_stream(1, 0.1)))
    with pytest.raises(SessionError, match="nothing to finish"):
        rec.finish_area()
    rec.start_area("a", q_init=Q0)
    rec.finish_area()
    with pytest.raises(SessionError, match="exists already"):
        rec.start_area("a", q_init=Q0)
    with pytest.raises(ValueError):
        Recorder(spacing_m=0.0)


class FakeJournal:
    def __init__(self) -> None:
        self.calls: list[tuple] = []
        self.ticks = 0

    def append_area_start(self, name, q_init, t):
        self.calls.append(("start", name))

    def append_sample(self, area_name, sample):
        self.calls.append(("s", area_name))

    def append_area_finish(self, name, n):
        self.calls.append(("finish", name, n))

    def append_area_discard(self, name):
        self.calls.append(("discard", name))

    def append_area_removed(self, name):
        self.calls.append(("remove", name))

    def append_area_restored(self, record):
        self.calls.append(("restore", record.name))

    def append_event(self, event):
        self.calls.append(("event", event.kind))

    def tick(self):
        self.ticks += 1


def test_journal_receives_every_change():
    j = FakeJournal()
    rec = Recorder(journal=j)
    rec.start_area(q_init=Q0)
    for s in line_stream(101, 0.1):
        rec.offer(s)
    rec.finish_area()
    rec.log_event(Event(0.2, "mode", "impedance", "holding", "strong push"))
    rec.start_area(q_init=Q0)
    rec.discard_current()
    rec.discard_last_area()
    assert j.calls == [
        ("start", "area 1"),
        ("s", "area 1"),
        ("s", "area 1"),
        ("s", "area 1"),
        ("finish", "area 1", 3),
        ("event", "mode"),
        ("start", "area 2"),
        ("discard", "area 2"),
        ("remove", "area 1"),
    ]
    assert j.ticks == 101


# --- flagged samples: kept with their flags, counted, left out of training ---------------------
def _flagged_area(rec: Recorder) -> AreaRecord:
    """Six samples 1 cm apart: two outside the box, one colliding, one both."""
    from flexirob_core.teaching.recorder import COLLIDING, OUTSIDE_AREA

    rec.start_area(q_init=Q0)
    flags = [0, OUTSIDE_AREA, 0, COLLIDING, OUTSIDE_AREA | COLLIDING, 0]
    for i, f in enumerate(flags):
        rec.offer(Sample(t=0.1 * i, x=[0.5 + 0.01 * i, 0, 0.3], q=Q0, dq=np.zeros(7), force=np.zeros(3), flags=f))
    assert rec.open_flag_counts == (2, 2)
    return rec.finish_area()


def test_flagged_samples_are_kept_counted_and_left_out_of_training():
    rec = Recorder()
    area = _flagged_area(rec)
    assert len(area) == 6 and area.outside_count == 2 and area.colliding_count == 2
    x, q, idx = rec.dataset()
    assert len(x) == len(q) == len(idx) == 3  # the clean ones
    assert np.allclose(x[:, 0], [0.50, 0.52, 0.55])
    from flexirob_core.teaching.recorder import concat_areas

    assert len(concat_areas(rec.areas, include_flagged=True)[0]) == 6
    with pytest.raises(ValueError, match="flags"):
        Sample(t=0, x=np.zeros(3), q=Q0, dq=np.zeros(7), force=np.zeros(3), flags=4)


def test_flags_survive_the_session_file_and_old_files_load_clean(tmp_path):
    import zipfile

    from flexirob_core.persistence.session import Session, load_session, save_session

    rec = Recorder()
    area = _flagged_area(rec)
    path = save_session(Session(scene_name="A", areas=[area]), tmp_path / "f.flexirob")
    back = load_session(path).areas[0]
    assert back.equals(area) and back.outside_count == 2 and back.colliding_count == 2
    # An old file (before flags): the same session without the flags array loads, all clean.
    old = tmp_path / "old.flexirob"
    with zipfile.ZipFile(path) as src, zipfile.ZipFile(old, "w") as dst:
        for info in src.infolist():
            data = src.read(info)
            if info.filename == "arrays.npz":
                import io

                npz = dict(np.load(io.BytesIO(data)))
                assert "areas/0/flags" in npz
                del npz["areas/0/flags"]
                buf = io.BytesIO()
                np.savez(buf, **npz)
                data = buf.getvalue()
            dst.writestr(info, data)
    old_area = load_session(old).areas[0]
    assert len(old_area) == 6 and not old_area.flags.any()


def test_flags_and_undo_survive_the_journal(tmp_path):
    from flexirob_core.persistence.journal import SessionJournal

    j = SessionJournal(tmp_path)
    rec = Recorder(journal=j)
    area = _flagged_area(rec)
    removed = rec.discard_last_area()
    assert removed is area and rec.areas == []
    rec.restore_area(removed)  # Undo
    j.tick()
    recovered = SessionJournal.recover(tmp_path)
    assert recovered is not None and len(recovered.areas) == 1
    assert recovered.areas[0].equals(area)
    with pytest.raises(SessionError, match="exists already"):
        rec.restore_area(area)


def test_an_area_training_would_barely_see_is_named():
    """Issue 23, item 5: an area whose samples are (nearly) all flagged leaves the network to carry
    the other area's posture there; training says so, with the counts."""
    from flexirob_core.teaching.recorder import COLLIDING, MIN_TRAINED_SAMPLES, OUTSIDE_AREA, undertrained_areas

    def area(name: str, flags: list[int]) -> AreaRecord:
        n = len(flags)
        return AreaRecord(
            name,
            Q0,
            np.arange(n) * 0.1,
            np.zeros((n, 3)),
            np.tile(Q0, (n, 1)),
            np.zeros((n, 7)),
            np.zeros((n, 3)),
            np.array(flags, np.uint8),
        )

    good = area("right", [0] * 150 + [COLLIDING] * 30)
    colliding = area("left", [COLLIDING] * 178 + [0] * 3)
    half = area("middle", [0] * 60 + [OUTSIDE_AREA] * 40 + [COLLIDING] * 30)  # 60 of 130: under half
    small = area("small", [0] * (MIN_TRAINED_SAMPLES - 1))
    assert undertrained_areas([good]) == []
    assert undertrained_areas([good, colliding, half, small]) == [
        "area 'left': only 3 of 181 samples are trained on (flagged: 178 while colliding)",
        "area 'middle': only 60 of 130 samples are trained on (flagged: 40 outside the box, 30 while colliding)",
        f"area 'small': only {MIN_TRAINED_SAMPLES - 1} of {MIN_TRAINED_SAMPLES - 1} samples are trained on",
    ]
