"""The soak run: hours of simulated use of the browser tool, compressed. A script, not a test:

    python benchmarks/soak.py [--hours 0.5] [--seed 0] [--sample-min 5] [--warmup-min 10] [--wall-min M] [--keep DIR]

A headless façade is stepped faster than real time (``TeachingApp.advance``) while a seeded
random user drags hand and elbow, records, finishes and discards areas, trains (cancelled or
completed), executes strokes, exports, imports, resets and switches scene (the driver is
``tests/soak_driver.py``). Prints a table of RSS, journal and sessions-folder size, data kept,
threads, file descriptors and child processes per sample, the held arm's drift, the action
counts and refusals, then the bounds checked (exit status 1 if one is broken).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests import soak_driver  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--hours", type=float, default=0.5, help="simulated hours (default 0.5)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--sample-min", type=float, default=5.0, help="simulated minutes between samples")
    ap.add_argument("--warmup-min", type=float, default=10.0, help="simulated minutes before RSS is judged")
    ap.add_argument("--wall-min", type=float, default=float("inf"), help="stop after this many wall minutes")
    ap.add_argument("--max-epochs", type=int, default=3, help="training epochs (the worker's wall time)")
    ap.add_argument("--keep", type=Path, help="sessions folder to use and keep (default: a temporary one)")
    ap.add_argument(
        "--compact-kib",
        type=int,
        default=soak_driver.SOAK_COMPACT_BYTES // 1024,
        help="journal compaction bound, KiB of dropped data (default: the soak's 256; the app's is 16384)",
    )
    ap.add_argument(
        "--events-kept",
        type=int,
        default=soak_driver.SOAK_EVENTS_KEPT,
        help="events the session keeps (default: the soak's 300; the app's is 10000)",
    )
    args = ap.parse_args()
    if not (0 < args.hours <= 1000 and args.sample_min > 0):
        ap.error("--hours must be in (0, 1000] and --sample-min > 0")
    if not (0 <= args.compact_kib <= 1024 * 1024 and 1 <= args.events_kept <= 100_000):
        ap.error("--compact-kib must be in [0, 1048576] and --events-kept in [1, 100000]")

    def progress(s: soak_driver.SoakSample) -> None:
        print(
            f"  {s.sim_h:6.3f} h simulated, {s.wall_s:6.0f} s wall, RSS {s.rss_mb:6.1f} MB, journal "
            f"{s.journal_bytes / 1024:.0f} KiB ({s.journal_dead / 1024:.0f} dropped, {s.compactions} compactions), "
            f"folder {s.dir_files} files {s.dir_bytes / 1e6:.1f} MB, events {s.events}, "
            f"load {os.getloadavg()[0]:.1f}",
            flush=True,
        )

    t0, c0 = time.perf_counter(), time.process_time()
    with tempfile.TemporaryDirectory() as tmp:
        folder = args.keep if args.keep is not None else Path(tmp) / "sessions"
        result = soak_driver.soak(
            args.hours * 3600.0,
            folder,
            seed=args.seed,
            sample_every_s=60.0 * args.sample_min,
            max_epochs=args.max_epochs,
            wall_limit_s=60.0 * args.wall_min,
            progress=progress,
            compact_bytes=1024 * args.compact_kib,
            events_kept=args.events_kept,
        )
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    warmup_h = max(args.warmup_min / 60.0, result.warmup_h)
    print()
    print(result.table())
    print()
    after = result.rss_after_warmup(warmup_h)
    growth = (max(s.rss_mb for s in after) - after[0].rss_mb) if after else 0.0
    print(
        f"{result.sim_hours:.3f} h simulated in {wall:.0f} s wall ({3600 * result.sim_hours / wall:.1f}x real time; "
        f"this process {cpu:.0f} s CPU; load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs)"
    )
    print(
        f"RSS after the warm-up ({warmup_h:.3f} h): {after[0].rss_mb if after else 0:.1f} MB, grew {growth:.1f} MB, "
        f"slope {result.rss_slope_mb_per_h(warmup_h):.1f} MB/h; peak {max(s.rss_mb for s in result.samples):.1f} MB"
    )
    print(
        f"journal: largest {result.max_journal_bytes / 1e6:.2f} MB (limit {soak_driver.JOURNAL_MAX_BYTES / 1e6:.0f} MB); "
        f"replays to the app's session at the end: {result.journal_ok} {result.journal_problem}"
    )
    last = result.samples[-1]
    print(
        f"journal compaction: bound {result.compact_bytes / 1024:.0f} KiB of dropped data, largest held "
        f"{result.max_journal_dead / 1024:.0f} KiB, {last.compactions} compactions; events kept ≤ "
        f"{result.events_kept}, largest {max(s.events for s in result.samples)}"
    )
    print(
        f"sessions folder: largest {max(s.dir_files for s in result.samples)} files, "
        f"{max(s.dir_bytes for s in result.samples) / 1e6:.1f} MB; at the end {last.dir_files} files, "
        f"{last.dir_bytes / 1e6:.1f} MB"
    )
    hold_s = sum(w for w, _ in result.drift_mm)
    print(
        f"held arm: {len(result.drift_mm)} hold windows, {hold_s / 60:.1f} min in all; largest displacement "
        f"{result.max_drift_mm:.2e} mm; drift {result.drift_rate_mm_per_h:.2e} mm per simulated hour"
    )
    print("actions:", ", ".join(f"{k} {v}" for k, v in sorted(result.counts.items())))
    print("refusals:", *(f"{v} × {k}" for k, v in sorted(result.refusals.items())), sep="\n  ")
    problems = soak_driver.check(result, warmup_h)
    print("bounds:", "all held" if not problems else "", *problems, sep="\n  ")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
