"""``flexirob sweep SPEC.toml`` runs a grid of experiments on Dask (an embedded LocalCluster, or
any cluster with ``--scheduler``); ``flexirob sweep-report DIR`` summarises it: mean ± std and
a 95 % t-interval per cell beside the paper's numbers, and figures with error bars
(docs/sweeps.md)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ._common import ArgumentValueError, parse_int


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("sweep", help="run a grid of experiments (setups × learners × seeds) on Dask")
    p.add_argument("spec", help="the sweep spec (TOML; see examples/sweeps/ and docs/sweeps.md)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS", help="a running Dask scheduler, tcp://host:8786")
    p.add_argument("--out", default=None, metavar="DIR", help="result folder (default: sweeps/<spec name>)")
    p.add_argument("--workers", default=None, help="embedded cluster only: worker processes (default: one per core)")
    p.add_argument("--dry-run", action="store_true", help="validate the spec, list the tasks still to run, exit")
    p.set_defaults(func=_sweep)
    r = subparsers.add_parser("sweep-report", help="mean ± std and 95 %% intervals of a sweep, with figures")
    r.add_argument("dir", help="a sweep's result folder")
    r.add_argument("--figures", default=None, metavar="DIR", help="figure folder (default: DIR/figures)")
    r.add_argument(
        "--markdown", action="store_true", help="print the Markdown tables (always written to DIR/report.md)"
    )
    r.set_defaults(func=_report)


def _sweep(args: argparse.Namespace) -> int:
    from flexirob_core.evaluation.sweep import ResultStore, expand, load_spec

    spec = load_spec(args.spec)  # every field checked before anything starts
    workers = parse_int("--workers", args.workers, 1)
    if workers is not None and args.scheduler is not None:
        raise ArgumentValueError("--workers applies to the embedded cluster only, not with --scheduler")
    if args.scheduler is not None and "://" not in args.scheduler:
        raise ArgumentValueError(f"--scheduler must be an address like tcp://host:8786, got {args.scheduler!r}")
    out = Path(args.out) if args.out else Path("sweeps") / spec.name
    if args.dry_run:
        tasks = expand(spec)
        done = ResultStore(out).results if out.is_dir() else {}
        todo = [t for t in tasks if t.key not in done]
        for t in todo:
            print(f"{t.key}  {t.setup or '-':<3} {t.learner:<10} seed {t.seed:<4} rep {t.repetition}  {t.options}")
        print(f"sweep {spec.name}: {len(tasks)} tasks, {len(tasks) - len(todo)} done in {out}, {len(todo)} to run")
        return 0
    from flexirob_core.evaluation.sweep_runner import run_sweep

    where = args.scheduler or f"an embedded LocalCluster ({workers or 'one worker per core'})"
    print(f"sweep {spec.name}: {spec.n_tasks} tasks on {where}, results in {out}", file=sys.stderr, flush=True)
    try:
        outcome = run_sweep(
            spec,
            out,
            scheduler=args.scheduler,
            n_workers=workers,
            progress=lambda line: print(line, file=sys.stderr, flush=True),
            spec_text=Path(args.spec).read_text(encoding="utf-8"),
        )
    except KeyboardInterrupt:
        print(f"sweep: interrupted; finished results are kept in {out} — rerun to continue", file=sys.stderr)
        raise
    print(
        f"sweep {spec.name}: {outcome.ran} run, {outcome.skipped} from earlier runs, {outcome.failed} failed "
        f"in {outcome.wall_s:.0f} s; table {outcome.table}"
    )
    if outcome.failed:
        print(f"sweep: failed tasks are in {out / 'failed'}; a rerun retries them", file=sys.stderr)
    return 1 if outcome.failed else 0


def _report(args: argparse.Namespace) -> int:
    from flexirob_core.evaluation.sweep_report import load_table, report_text, sweep_progress, write_figures
    from flexirob_core.evaluation.sweep_tables import markdown_tables

    directory = Path(args.dir)
    rows = load_table(directory)
    progress = sweep_progress(directory, rows)  # a partial sweep says "n of N tasks"
    text, tables = report_text(rows, progress), markdown_tables(rows, progress)
    print(tables.rstrip() if args.markdown else text)
    from flexirob_core.evaluation.sweep import write_text

    write_text(directory / "report.txt", text + "\n")
    write_text(directory / "report.md", tables)  # tables to paste into a README
    fig_dir = Path(args.figures) if args.figures else directory / "figures"
    if fig_dir.exists() and not fig_dir.is_dir():
        raise ArgumentValueError(f"--figures {fig_dir} is a file, not a folder")
    for path in write_figures(rows, fig_dir, progress):
        print(f"figure {path}", file=sys.stderr if args.markdown else sys.stdout)  # stdout: the tables alone
    return 0
