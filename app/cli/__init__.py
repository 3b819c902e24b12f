"""The ``flexirob`` command line. Each verb group lives in its own module with a
``register(subparsers)`` function; errors a user can cause become one line and exit 1."""

from __future__ import annotations

import argparse
import importlib
import sys

from flexirob_core import __version__
from flexirob_core.errors import FlexirobError

# Verb modules, in the order `flexirob --help` lists them.
VERB_MODULES = ["scenes", "train", "predict", "teach", "evaluate", "reproduce", "serve", "study", "sweep", "export"]


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The parser of every verb, or of verb ``only`` alone (``main`` passes the verb typed: importing
    every verb's module would import the learners, numba … before ``flexirob serve`` starts)."""
    parser = argparse.ArgumentParser(
        prog="flexirob", description="Teach a simulated KUKA LWR IV null-space constraints by physical interaction."
    )
    parser.add_argument("--version", action="version", version=f"flexirob {__version__}")
    sub = parser.add_subparsers(dest="verb", metavar="VERB")
    sub.required = True
    for name in VERB_MODULES if only is None else [only]:
        try:
            module = importlib.import_module(f"app.cli.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"app.cli.{name}":
                continue  # verb not built yet
            raise
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    words = sys.argv[1:] if argv is None else argv
    verb = words[0] if words and words[0] in VERB_MODULES else None  # else: --help, --version, a typo
    parser = build_parser(verb)
    args = parser.parse_args(words)
    try:
        return int(args.func(args) or 0)
    except FlexirobError as exc:
        print(f"flexirob {args.verb}: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"flexirob {args.verb}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
