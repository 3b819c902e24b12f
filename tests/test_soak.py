"""The soak test's short version: every action of a long session (drags through the handle
springs, areas finished / discarded / undone, training completed and cancelled, strokes
executed, export, import, reset) runs at least once, the app stepped headless faster than real
time, and the soak's bounds hold (``soak_driver.check``): RSS growth after the warm-up
< 100 MB and < 1 GB in all, the journal within its limit, its dropped data within the
compaction bound (lowered to 8 KiB here so that the journal is compacted during the run) and
the journal replaying to the app's session at the end, the session's events within their bound
(lowered to 12), the sessions folder within its bounds, the held arm moving < 0.1 mm per hold
window and < 1 mm per simulated hour, no training process left.

The long version and its figures: ``python benchmarks/soak.py --hours H`` (docs/limits.md,
"Soak run")."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.soak_driver import check, soak

pytestmark = pytest.mark.slow


def test_short_soak_keeps_memory_journal_and_held_arm_bounded(tmp_path: Path) -> None:
    result = soak(
        20.0, tmp_path / "sessions", seed=1, sample_every_s=5.0, max_epochs=2, compact_bytes=8192, events_kept=12
    )
    print("\n" + result.table())
    print(result.counts, result.refusals, sep="\n")
    counts = result.counts
    for action in ("area finished", "training started", "stroke executed", "exported", "imported"):
        assert counts.get(action, 0) >= 1, f"the soak did not exercise {action!r}: {counts}"
    assert counts.get("training done", 0) + counts.get("training cancelled", 0) >= 1, counts
    assert counts.get("reset", 0) + counts.get("scene switched", 0) >= 1, counts
    assert result.drift_mm, "no hold window was measured"
    assert result.samples[-1].compactions >= 1, "the journal was never compacted"
    assert max(s.events for s in result.samples) == 12, "the event bound was not reached"
    assert len(result.samples) >= 5
    assert check(result) == []
