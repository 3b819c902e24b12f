"""``flexirob train DATASET --learner NAME --out MODEL``: train a learner, show progress, save it.

Argument *values* are parsed here rather than by argparse so that a bad value is one error
line and exit 1 (argparse would print usage and exit 2).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from flexirob_core import limits
from flexirob_core.learning.base import FitProgress, fit_within, learner_class
from flexirob_core.learning.dataset import load_dataset
from flexirob_core.learning.model_file import save_model
from flexirob_core.learning.training_worker import TOOL_BUDGET_S, TOOL_START

from ._common import ArgumentValueError, parse_float, parse_int, write_text_atomic


class ProgressBar:
    """A one-line progress bar on stderr: epoch / cap, evaluation MSE, elapsed time of the budget."""

    def __init__(self, stream=None, width: int = 30) -> None:
        # resolved now, not at import: tests and GUIs swap sys.stderr
        self.stream, self.width, self.drawn = stream or sys.stderr, width, False

    def __call__(self, p: FitProgress) -> None:
        filled = int(self.width * p.epoch / max(p.max_epochs, 1))
        bar = "#" * filled + "." * (self.width - filled)
        self.stream.write(
            f"\rtrain [{bar}] epoch {p.epoch}/{p.max_epochs} mse {p.mse:.4f} ({p.mse_rad:.2e} rad²) {p.budget_words()}"
        )
        self.stream.flush()
        self.drawn = True

    def close(self) -> None:
        if self.drawn:
            self.stream.write("\n")
            self.stream.flush()


def learner_options(
    name: str,
    seed: int | None,
    max_epochs: int | None,
    threshold: float | None,
    cycles: int | None,
    paper_start: bool = False,
) -> dict:
    """Constructor options for the named learner (epoch options apply to the reservoir only).

    The start is the browser tool's (``TOOL_START``: the reservoir's fast start, so a session
    gives the same model here and in the tool) unless ``paper_start`` asks for Table I's."""
    opts: dict = {} if paper_start else dict(TOOL_START.get(name, {}))
    if seed is not None:
        opts["seed"] = seed
    if name == "reservoir":
        for key, v in (("max_epochs", max_epochs), ("mse_threshold", threshold), ("cycles", cycles)):
            if v is not None:
                opts[key] = v
    return opts


def run(args: argparse.Namespace) -> int:
    if not args.out:
        raise ArgumentValueError("--out MODEL is required")
    cls = learner_class(args.learner)
    seed = parse_int("--seed", args.seed, 0)
    max_epochs = parse_int("--max-epochs", args.max_epochs, 1)
    threshold = parse_float("--mse-threshold", args.mse_threshold, 0.0)
    cycles = parse_int("--cycles", args.cycles, 1)
    budget = parse_float("--budget", args.budget, 0.0)
    budget = TOOL_BUDGET_S if budget is None else budget
    if not 0.0 < budget <= limits.FIT_MAX_BUDGET_S:
        raise ArgumentValueError(f"--budget must be in (0, {limits.FIT_MAX_BUDGET_S:g}] s, got {args.budget}")
    for target in (args.out, args.json):  # fail before a long fit, not after it
        if target and not (Path(target).parent if str(Path(target).parent) else Path(".")).is_dir():
            raise ArgumentValueError(f"{target}: folder {Path(target).parent} does not exist")
    data = load_dataset(args.dataset)
    for note in data.notes:  # e.g. a legacy joint convention converted
        print(note, file=sys.stderr)
    learner = cls(**learner_options(args.learner, seed, max_epochs, threshold, cycles, args.paper_start))
    bar = ProgressBar()
    try:
        result = fit_within(learner, data.x, data.q, None if args.quiet else bar, budget)
    finally:
        bar.close()
    out = save_model(args.out, learner)
    report = {
        "learner": args.learner,
        "dataset": str(args.dataset),
        "model": str(out),
        "samples": result.samples,
        "epochs": result.epochs,
        "mse": result.mse,
        "mse_rad": result.mse_rad,
        "converged": result.converged,
        "stop_reason": result.stop_reason,
        "mse_threshold": result.mse_threshold,
        "best_epoch": result.best_epoch,
        "budget_s": result.budget_s,
        "seconds": result.seconds,
        "message": result.describe(),
    }
    if args.json:
        write_text_atomic(Path(args.json), json.dumps(report, indent=2) + "\n")
    print(f"{args.learner}: {result.describe()} → {out}")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("train", help="train a learner on a dataset and save the model")
    p.add_argument("dataset", help="DATASET: .npz with x (n×3, m) and q (n×7, rad), optional area")
    p.add_argument("--learner", default="reservoir", help="reservoir (default) or esn-ridge")
    p.add_argument("--seed", default=None, help="random seed (integer >= 0)")
    p.add_argument("--max-epochs", default=None, help="epoch cap (reservoir; default 1000)")
    p.add_argument("--mse-threshold", default=None, help="stop below this MSE (reservoir; default 0.2)")
    p.add_argument("--cycles", default=None, help="network iterations per sample (reservoir; default 10)")
    p.add_argument(
        "--budget",
        default=None,
        help=f"wall-time budget of the fit in seconds, 0 < S <= {limits.FIT_MAX_BUDGET_S:g} "
        f"(default {TOOL_BUDGET_S:g}, as in the browser tool); out of time, the best epoch so far is kept",
    )
    p.add_argument(
        "--paper-start",
        action="store_true",
        help="reservoir: start from Table I's gain, bias and learning rate (default: the browser tool's fast start)",
    )
    p.add_argument("--out", default=None, help="MODEL file to write (.npz)")
    p.add_argument("--json", default=None, help="write a JSON report here")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)
