"""``flexirob export SESSION --to mcap --out FILE.mcap`` / ``--to csv --out DIR`` / ``--to lerobot
--out DIR``: a session in formats other tools open (MCAP with Foxglove's schemas for Foxglove and
Rerun; CSV for spreadsheets; a LeRobotDataset v3.0 folder for robot learning). See docs/export.md."""

from __future__ import annotations

import sys
from pathlib import Path

from flexirob_core.persistence.session import load_session

from ._common import ArgumentValueError, check_output_path

FORMATS = ("mcap", "csv", "lerobot")


def run(args) -> int:
    if args.to not in FORMATS:
        raise ArgumentValueError(f"--to must be one of {', '.join(FORMATS)}, got {args.to!r}")
    if args.out is None:
        raise ArgumentValueError("--out is required (FILE.mcap for --to mcap, a folder for --to csv and --to lerobot)")
    if args.to == "lerobot":
        out = Path(args.out)
        if out.exists() and (not out.is_dir() or any(out.iterdir())):
            raise ArgumentValueError(f"--out {out}: exists and is not an empty folder (--to lerobot writes a new one)")
    elif args.to == "csv":
        out = Path(args.out)
        if out.exists() and not out.is_dir():
            raise ArgumentValueError(f"--out {out}: is a file, not a folder (for --to csv, --out names a folder)")
    else:
        out = check_output_path(args.out, "--out")
    session = load_session(args.session)
    if args.to == "lerobot":
        from flexirob_core.persistence.export_lerobot import export_lerobot

        lreport = export_lerobot(session, out)  # refuses a session without a stream, writing nothing
        for note in lreport.notes:
            print(f"flexirob export: {note}", file=sys.stderr)
        print(
            f"{lreport.frames} frames in {lreport.episodes} episodes, {len(lreport.tasks)} tasks → {out} "
            "(LeRobotDataset v3.0)"
        )
        return 0
    if session.stream is None:
        print(
            f"flexirob export: {args.session}: format version {session.format_version} session with no stream: "
            "exporting samples and events only (no joint states, transforms, forces)",
            file=sys.stderr,
        )
    if args.to == "csv":
        from flexirob_core.persistence.export_csv import export_csv

        _make_folder(out)  # after the session loaded: a bad session leaves no empty folder behind
        report = export_csv(session, out)
        print(f"{report.samples} samples → {report.samples_path}, {report.events} events → {report.events_path}")
        return 0
    from flexirob_core.persistence.export_mcap import export_mcap

    mreport = export_mcap(session, out)
    for note in mreport.notes:
        if session.stream is not None:  # the no-stream note was said above
            print(f"flexirob export: {note}", file=sys.stderr)
    print(f"{mreport.messages} messages on {len(mreport.counts)} topics → {out}")
    return 0


def _make_folder(out: Path) -> None:
    """Create the CSV folder ``out`` and its parents (nothing if it exists); one line if it cannot be."""
    try:
        out.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise ArgumentValueError(f"--out {out}: is a file, not a folder (for --to csv, --out names a folder)") from None
    except OSError as exc:
        raise ArgumentValueError(f"--out {out}: the folder cannot be created ({exc.strerror or exc})") from None


def register(subparsers) -> None:
    p = subparsers.add_parser("export", help="export a session to MCAP (Foxglove, Rerun), CSV or a LeRobot dataset")
    p.add_argument("session", help="SESSION file (.flexirob)")
    p.add_argument("--to", default="mcap", help="mcap (default), csv or lerobot")
    p.add_argument(
        "--out",
        default=None,
        help="FILE.mcap for mcap; a folder for csv (created if missing) and lerobot (new or empty)",
    )
    p.set_defaults(func=run)
