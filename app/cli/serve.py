"""``flexirob serve [--scene A|FILE.toml] [--scenes DIR] [--host 127.0.0.1] [--port 8080] [--sessions DIR]``:
the browser tool.

``--scene`` wins over a recovered session of another scene (that session is kept as a dated file in
the sessions folder, one click away: *Back to the previous session*); without it the recovered
session's scene is started. ``--scene FILE.toml`` starts in a scene file of the user's own; ``--scenes DIR`` (default
``$FLEXIROB_SCENES``, else the shipped ``scenes/``) is the folder whose valid ``*.toml`` files
the scene selector offers. A file that fails validation stops the start with one message
naming the file and the field."""

from __future__ import annotations

import signal
from pathlib import Path

from ._common import ArgumentValueError, parse_int


def run(args) -> int:
    port = parse_int("--port", args.port, 1)
    tablet_port = parse_int("--tablet-port", args.tablet_port, 1)
    if port > 65535 or (tablet_port is not None and tablet_port > 65535):
        raise ArgumentValueError("ports must be <= 65535")
    max_epochs = parse_int("--max-epochs", args.max_epochs, 1)
    if args.scenes is not None and not Path(args.scenes).is_dir():
        raise ArgumentValueError(f"--scenes {args.scenes}: not a folder")
    if args.scene is not None and str(args.scene).lower().endswith(".toml") and not Path(args.scene).is_file():
        raise ArgumentValueError(f"--scene {args.scene}: no such scene file")
    from app.server import serve  # after the argument checks: it takes seconds to import

    # SIGTERM (e.g. from a test fixture or systemd) ends like Ctrl-C: autosave, clean journal.
    signal.signal(signal.SIGTERM, _interrupt)
    return serve(
        scene=args.scene,
        host=args.host,
        port=port,
        tablet_port=tablet_port,
        sessions=args.sessions,
        max_epochs=max_epochs,
        learner=args.learner,
        light=args.light,
        scenes=args.scenes,
    )


def _interrupt(signum, frame) -> None:
    raise KeyboardInterrupt


def register(subparsers) -> None:
    p = subparsers.add_parser("serve", help="start the browser teaching tool (3D view + tablet page)")
    p.add_argument(
        "--scene",
        default=None,
        help=(
            "scene to start in: A, B, C, D, D*, a name of --scenes, or a FILE.toml (default: the recovered "
            "session's, else A); a recovered session of another scene is kept, one click away"
        ),
    )
    p.add_argument(
        "--scenes",
        default=None,
        help="folder of scene files the scene selector offers (default $FLEXIROB_SCENES, else the shipped scenes/)",
    )
    p.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1: this machine only)")
    p.add_argument("--port", default="8080", help="port of the 3D view (default 8080)")
    p.add_argument("--tablet-port", default=None, help="port of the tablet page (default: --port + 1)")
    p.add_argument("--sessions", default="sessions", help="folder for autosave and crash recovery (default sessions/)")
    p.add_argument("--learner", default="reservoir", help="learner to train (default reservoir)")
    p.add_argument("--max-epochs", default=None, help="cap on training epochs (default: the learner's own)")
    p.add_argument(
        "--light",
        action="store_true",
        help="cheaper rendering (no shadows, no environment light) for software WebGL or slow tablets",
    )
    p.set_defaults(func=run)
