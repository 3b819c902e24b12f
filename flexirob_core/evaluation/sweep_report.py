"""A sweep's summary: per cell (every parameter but the seed and the repetition) the mean, the
sample standard deviation and a 95 % confidence interval of each metric, beside the paper's
numbers, and figures with error bars.

For n values x_i of a metric in a cell: mean x̄, s = √(Σ(x_i − x̄)² / (n − 1)), and the 95 %
interval x̄ ± t_{0.975, n−1} · s / √n (Student's t: the seeds are few and the spread unknown).
With n = 1 there is no interval. Booleans count as 0/1; missing values (a learner that
finished no asterisk) are left out and n says how many remain.

Study only: ``final_vs_cad_ratio`` is derived per seed as the learner's last asterisk in A over
the CAD model's median asterisk in A of the same seed and options (< 1: better than CAD).

A partial sweep (interrupted, or still running) is reported as such: :func:`sweep_progress`
expands the folder's ``spec.toml`` (the spec of the last run) and counts which of its tasks have
a result, so the report and the figures say "n of N tasks" and list the cells' missing seeds.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from flexirob_core.errors import SweepError
from flexirob_core.evaluation.sweep import row_of

IDENTITY = ("key", "seed", "repetition", "wall_s", "worker", "finished")


@dataclass(frozen=True)
class Stat:
    n: int
    mean: float | None
    std: float | None
    ci: float | None  # half-width of the 95 % t-interval

    def text(self, fmt: str = "{:.2f}", interval: bool = True) -> str:
        """ "x̄ ± s [lo, hi]"; ``interval=False`` leaves out the t-interval."""
        if self.mean is None:
            return "—"
        s = fmt.format(self.mean)
        if self.n > 1 and self.std is not None:
            s += f" ± {fmt.format(self.std)}"
        if interval and self.ci is not None:
            s += f" [{fmt.format(self.mean - self.ci)}, {fmt.format(self.mean + self.ci)}]"
        return s


def stat(values: Sequence[Any]) -> Stat:
    """Mean, sample std and 95 % t half-width of the numbers among ``values`` (module docstring)."""
    from scipy.special import stdtrit  # the t quantile, without importing all of scipy.stats

    xs = [float(v) for v in values if isinstance(v, int | float) and v is not None and math.isfinite(float(v))]
    n = len(xs)
    if n == 0:
        return Stat(0, None, None, None)
    mean = sum(xs) / n
    if n == 1:
        return Stat(1, mean, None, None)
    std = math.sqrt(sum((x - mean) ** 2 for x in xs) / (n - 1))
    return Stat(n, mean, std, float(stdtrit(n - 1, 0.975)) * std / math.sqrt(n))


@dataclass(frozen=True)
class SweepProgress:
    """How much of the folder's spec has finished: ``missing`` names, per cell, the seeds not run."""

    finished: int
    total: int
    missing: tuple[str, ...]

    @property
    def complete(self) -> bool:
        return self.finished >= self.total

    def text(self) -> str:
        if self.complete:
            return f"{self.finished} of {self.total} tasks of spec.toml finished (complete)"
        return f"PARTIAL SWEEP: {self.finished} of {self.total} tasks of spec.toml finished; not yet run: " + "; ".join(
            self.missing
        )


def sweep_progress(directory: str | Path, rows: list[dict[str, Any]]) -> SweepProgress | None:
    """Which tasks of DIR/spec.toml (expanded with this code version) ``rows`` hold; None without
    a spec.toml. A result of another code version or scene is not one of the spec's tasks (its
    key differs), so it does not count: the spec's task reruns."""
    from flexirob_core.errors import SweepSpecError
    from flexirob_core.evaluation.sweep import expand, load_spec

    path = Path(directory) / "spec.toml"
    if not path.is_file():
        return None
    try:
        spec = load_spec(path)
    except SweepSpecError as exc:
        raise SweepError(f"{path}: the folder's spec cannot be read, so its progress is unknown: {exc}") from None
    done = {r["key"] for r in rows}
    tasks = expand(spec)
    missing: dict[str, list[int]] = {}
    for t in tasks:
        if t.key in done:
            continue
        swept = {k: t.config[k] for k in spec.config_axes}
        parts = [t.setup or "", t.learner, ", ".join(f"{k}={v}" for k, v in {**swept, **t.options}.items())]
        missing.setdefault(" ".join(p for p in parts if p), []).append(t.seed)
    return SweepProgress(
        finished=sum(t.key in done for t in tasks),
        total=len(tasks),
        missing=tuple(f"{c} seeds {', '.join(map(str, sorted(set(ss))))}" for c, ss in missing.items()),
    )


def load_table(directory: str | Path) -> list[dict[str, Any]]:
    """The rows of DIR/results.csv, typed, read back from their raw JSON."""
    d = Path(directory)
    table = d / "results.csv"
    if not table.is_file():
        raise SweepError(f"{d}: no results.csv (not a sweep folder, or no task has finished)")
    with table.open(newline="", encoding="utf-8") as f:
        keys = [r["key"] for r in csv.DictReader(f)]
    rows = []
    for key in keys:
        raw = d / "raw" / f"{key}.json"
        try:
            rows.append(row_of(json.loads(raw.read_text(encoding="utf-8"))))
        except (OSError, ValueError, KeyError) as exc:
            raise SweepError(f"{raw}: cannot be read: {exc}") from None
    if not rows:
        raise SweepError(f"{table}: no finished task yet")
    return rows


def derive_ratios(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Add the study's per-seed final_vs_cad_ratio (module docstring)."""

    def context(r: dict) -> tuple:
        return tuple(sorted((k, str(v)) for k, v in r.items() if k.startswith("config.") or k in ("seed", "version")))

    cad = {context(r): r.get("median_asterisk_s") for r in rows if r["learner"] == "cad"}
    out = []
    for r in rows:
        r = dict(r)
        if r["experiment"] == "study" and r["learner"] != "cad":
            c, last = cad.get(context(r)), r.get("final_asterisk_s")
            r["final_vs_cad_ratio"] = last / c if (c and last is not None) else None
        out.append(r)
    return out


def cells(rows: list[dict[str, Any]]) -> dict[tuple, list[dict[str, Any]]]:
    """Rows grouped by every parameter except the seed and the repetition, in first-seen order."""
    groups: dict[tuple, list[dict[str, Any]]] = {}
    for r in rows:
        ident = tuple((k, str(v)) for k, v in r.items() if k in ("setup", "learner", "version") or "." in k)
        groups.setdefault(ident, []).append(r)
    return groups


def varying_parameters(groups: dict[tuple, list]) -> list[str]:
    """Parameter columns whose value differs between cells (the others label nothing)."""
    seen: dict[str, set[str]] = {}
    for ident in groups:
        for k, v in ident:
            seen.setdefault(k, set()).add(v)
    return [k for k, vs in seen.items() if len(vs) > 1 and k not in ("setup", "learner")]


def cell_label(ident: tuple, varying: list[str]) -> str:
    d = dict(ident)
    extra = ", ".join(f"{k.split('.', 1)[1] if '.' in k else k}={d[k]}" for k in varying if k in d)
    return d["learner"] + (f" ({extra})" if extra else "")


#: Table II's areas in the order tables and figures show them.
AREA_ORDER = ("left", "middle", "right", "interpolation")


def by_learner_and_setup(groups: dict[tuple, list]) -> dict[str, dict[str, list[dict[str, Any]]]]:
    """Table II cells regrouped: learner label (with any swept parameter) → setup → rows."""
    varying = varying_parameters(groups)
    table: dict[str, dict[str, list[dict[str, Any]]]] = {}
    for ident, rs in groups.items():
        label = cell_label(tuple((k, v) for k, v in ident if k != "setup"), varying)
        table.setdefault(label, {}).setdefault(dict(ident)["setup"], []).extend(rs)
    return table


def paper_table2(setup: str, area: str) -> tuple | None:
    from flexirob_core.evaluation.pipeline import PAPER_TABLE_II

    return PAPER_TABLE_II.get(setup, {}).get("areas", {}).get(area)


def areas_in(rows: list[dict[str, Any]]) -> list[str]:
    names = []
    for r in rows:
        for k in r:
            if k.endswith("_collisions") and not k.endswith("baseline_collisions"):
                a = k[: -len("_collisions")]
                if a not in names:
                    names.append(a)
    return names


def _table2_text(groups: dict[tuple, list]) -> list[str]:
    from flexirob_core.evaluation.pipeline import PAPER_TABLE_II

    varying = varying_parameters(groups)
    lines = [
        "Table II sweep — ours: mean ± std [95 % t-interval] over seeds; errors in mm, collisions = "
        "trajectories with ≥ 1 collision (out of the 'trajectories' count)",
    ]
    for ident, rs in groups.items():
        d = dict(ident)
        setup = d["setup"]
        paper = PAPER_TABLE_II.get(setup, {})
        seeds = sorted({r["seed"] for r in rs})
        lines.append("")
        lines.append(
            f"setup {setup} · {cell_label(ident, varying)} · n = {len(rs)} (seeds {', '.join(map(str, seeds))})"
        )
        pts = paper.get("points")
        lines.append(
            f"  {'samples':<34} {stat([r['n_samples'] for r in rs]).text('{:.0f}'):<40} paper {sum(pts) if pts else '—'}"
        )
        lines.append(
            f"  {'epochs':<34} {stat([r['epochs'] for r in rs]).text('{:.0f}'):<40} paper {paper.get('epochs') or '—'}"
        )
        lines.append(
            f"  {'MSE (normalised)':<34} {stat([r['mse'] for r in rs]).text('{:.3f}'):<40} paper {paper.get('mse') or '—'}"
        )
        for area in areas_in(rs):
            p = paper_table2(setup, area)
            n_traj = stat([r.get(f"{area}_trajectories") for r in rs])
            err = stat([r.get(f"{area}_error_mm_mean") for r in rs]).text()
            p_err = f"{p[0]} ± {p[1]}" if p and p[0] is not None else "—"
            lines.append(f"  {area + ' error mm':<34} {err:<40} paper {p_err}")
            coll_stat = stat([r.get(f"{area}_collisions") for r in rs])
            coll = coll_stat.text("{:.1f}")
            p_coll = "—" if not p or p[2] is None else str(p[2])
            of = f" of {n_traj.mean:.0f}" if n_traj.mean is not None else ""
            lines.append(f"  {area + ' collisions' + of:<34} {coll:<40} paper {p_coll}")
            if coll_stat.std:  # a spread of counts can hide two kinds of seed (all clean, all colliding)
                by_seed = sorted(rs, key=lambda r: (r["seed"], r["repetition"]))
                counts = ", ".join(
                    "—" if r.get(f"{area}_collisions") is None else str(r[f"{area}_collisions"]) for r in by_seed
                )
                lines.append(f"  {'  per seed':<34} {counts}")
            base = stat([r.get(f"{area}_baseline_collisions") for r in rs])
            if base.n:
                lines.append(f"  {area + ' baseline collisions':<34} {base.text('{:.1f}')}")
        lines.append(f"  {'wall s (train + evaluate)':<34} {stat([r['wall_s'] for r in rs]).text('{:.0f}'):<40}")
        for key, text in (("cpu_s", "CPU s (train + evaluate)"), ("teach_cpu_s", "CPU s teaching (shared)")):
            if any(r.get(key) is not None for r in rs):
                lines.append(f"  {text:<34} {stat([r.get(key) for r in rs]).text('{:.0f}'):<40}")
    return lines


def paper_study(key: str | None, learner: str) -> Any:
    """The study paper's value of ``key`` for ``learner`` (None: not reported)."""
    from flexirob_core.study.experiments import PAPER

    table = PAPER.get(key) if key else None
    return table.get(learner) if isinstance(table, dict) else None


STUDY_METRICS: tuple[tuple[str, str, str | None], ...] = (
    ("first_asterisk_s", "first asterisk in A (s)", "first_asterisk_s"),
    ("final_asterisk_s", "last asterisk in A (s)", None),
    ("final_vs_cad_ratio", "last / CAD asterisk", None),
    ("median_asterisk_s", "median asterisk in A (s)", None),
    ("generalization_asterisks", "B, learning off: asterisks", "generalization_asterisks"),
    ("generalization_reaches", "B, learning off: reaches", "generalization_reaches"),
    ("tracking_error_mm", "C tracking error (mm)", None),
    ("robustness_first_asterisk_s", "B from scratch: 1st asterisk (s)", None),
    ("robustness_final_asterisk_s", "B from scratch: last asterisk (s)", None),
    ("update_ms_median", "learner update (ms)", None),
    ("cpu_s", "CPU s of the task", None),
)


def _study_text(groups: dict[tuple, list]) -> list[str]:
    varying = varying_parameters(groups)
    lines = ["iCub study sweep — ours: mean ± std [95 % t-interval] over seeds (paper: Droniou et al., 10 min)"]
    for ident, rs in groups.items():
        name = dict(ident)["learner"]
        lines.append("")
        lines.append(f"{cell_label(ident, varying)} · n = {len(rs)} (seeds {', '.join(str(r['seed']) for r in rs)})")
        for key, text, paper_key in STUDY_METRICS:
            s = stat([r.get(key) for r in rs])
            if s.n == 0:
                continue
            p = paper_study(paper_key, name)
            if key == "final_vs_cad_ratio":
                better = paper_study("ends_better_than_cad", name)
                p = None if better is None else ("< 1" if better else "≥ 1")
            shown = s.text() + (f" (n = {s.n})" if s.n != len(rs) else "")  # e.g. a seed whose CAD run is missing
            lines.append(f"  {text:<34} {shown:<40}" + (f" paper {p}" if p is not None else ""))
    return lines


def report_text(rows: list[dict[str, Any]], progress: SweepProgress | None = None) -> str:
    """The summary of a sweep's rows (module docstring), one block per cell; with ``progress``
    it says how many of the spec's tasks have finished — first thing if the sweep is partial."""
    rows = derive_ratios(rows)
    partial = progress is not None and not progress.complete
    out: list[str] = [progress.text(), ""] if partial and progress is not None else []
    for experiment, fmt in (("table2", _table2_text), ("study", _study_text)):
        rs = [r for r in rows if r["experiment"] == experiment]
        if rs:
            out += fmt(cells(rs)) + [""]
    out.append(_cost(rows))
    if progress is not None and not partial:
        out.append(progress.text())
    return "\n".join(out).rstrip()


def _cost(rows: list[dict[str, Any]]) -> str:
    """Total wall and CPU time of the tasks, the shared teaching and baselines counted once."""
    cpu = sum(r.get("cpu_s") or 0.0 for r in rows)
    shared: dict[tuple, float] = {}
    for r in rows:
        ident: tuple = (r.get("setup"), r["seed"], r["repetition"], r["version"])
        ident += tuple(sorted((k, str(v)) for k, v in r.items() if k.startswith("config.")))
        shared[ident + ("teach",)] = r.get("teach_cpu_s") or 0.0
        shared[ident + ("baseline",)] = r.get("baseline_cpu_s") or 0.0
    cpu += sum(shared.values())
    wall = sum(r["wall_s"] for r in rows)
    if not any(r.get("cpu_s") is not None for r in rows):
        return f"{len(rows)} tasks: CPU time not recorded, task wall sum {wall / 3600:.2f} h"
    return f"{len(rows)} tasks: {cpu / 3600:.2f} CPU-hours (teaching and baselines once), task wall sum {wall / 3600:.2f} h"


def _bars(ax, labels: list[str], series: dict[str, list[Stat]], paper: list[float | None] | None, ylabel: str):
    import numpy as np

    x = np.arange(len(labels))
    width = 0.8 / max(1, len(series))
    for i, (name, stats) in enumerate(series.items()):
        means = [s.mean if s.mean is not None else np.nan for s in stats]
        errs = [s.ci if s.ci is not None else 0.0 for s in stats]
        ax.bar(x + (i - (len(series) - 1) / 2) * width, means, width, yerr=errs, capsize=3, label=name)
    if paper is not None:
        px = [xi for xi, p in zip(x, paper, strict=True) if p is not None]
        py = [p for p in paper if p is not None]
        if px:
            ax.plot(px, py, "k_", markersize=22, markeredgewidth=2.5, label="paper")
    ax.set_xticks(x, labels)
    ax.set_ylabel(ylabel)
    ax.set_ylim(bottom=0)  # every plotted metric is a count, a duration or an error ≥ 0


def write_figures(rows: list[dict[str, Any]], fig_dir: str | Path, progress: SweepProgress | None = None) -> list[Path]:
    """Bar charts with 95 % t-interval error bars and the paper's values as black bars; a partial
    sweep's figures say "n of N tasks" in their title."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = derive_ratios(rows)
    partial = (
        "" if progress is None or progress.complete else f" — partial: {progress.finished} of {progress.total} tasks"
    )
    d = Path(fig_dir)
    d.mkdir(parents=True, exist_ok=True)
    paths: list[Path] = []
    t2 = [r for r in rows if r["experiment"] == "table2"]
    if t2:
        table = by_learner_and_setup(cells(t2))
        setups = list(dict.fromkeys(r["setup"] for r in t2))
        areas = [a for a in AREA_ORDER if a in areas_in(t2)]
        for metric, ylabel, paper_index in (
            ("collisions", "trajectories with a collision", 2),
            ("error_mm_mean", "task error (mm)", 0),
        ):
            fig, axes = plt.subplots(1, len(areas), figsize=(4.2 * len(areas), 3.6), squeeze=False)
            for ax, area in zip(axes[0], areas, strict=True):
                series = {
                    v: [stat([r.get(f"{area}_{metric}") for r in per_setup.get(setup, [])]) for setup in setups]
                    for v, per_setup in table.items()
                }
                paper = [(paper_table2(s, area) or (None, None, None))[paper_index] for s in setups]
                _bars(ax, setups, series, paper, ylabel)
                ax.set_title(area)
            axes[0][0].legend(fontsize=7)
            fig.suptitle(
                f"Table II sweep: {metric.replace('_', ' ')} (error bars: 95 % t-interval over seeds){partial}"
            )
            fig.tight_layout()
            path = d / f"table2_{metric}.png"
            fig.savefig(path, dpi=110)
            plt.close(fig)
            paths.append(path)
    st = [r for r in rows if r["experiment"] == "study"]
    if st:
        groups = cells(st)
        varying = varying_parameters(groups)
        labels = [cell_label(i, varying) for i in groups]
        shown = [m for m in STUDY_METRICS if any(r.get(m[0]) is not None for r in st)]
        ncols = min(4, len(shown))  # a grid: one row of eleven panels is too wide to read
        nrows = -(-len(shown) // ncols)
        fig, axes = plt.subplots(nrows, ncols, figsize=(3.6 * ncols, 3.4 * nrows), squeeze=False)
        for ax in axes.flat[len(shown) :]:
            ax.set_visible(False)
        for ax, (key, text, paper_key) in zip(axes.flat, shown, strict=False):
            stats = [stat([r.get(key) for r in g]) for g in groups.values()]
            paper = [paper_study(paper_key, dict(i)["learner"]) for i in groups]
            _bars(ax, labels, {"ours": stats}, paper if paper_key else None, "")
            ax.set_title(text, fontsize=9)
            ax.tick_params(axis="x", labelrotation=45, labelsize=7)
        fig.suptitle(f"iCub study sweep (error bars: 95 % t-interval over seeds; black: paper){partial}")
        fig.tight_layout()
        path = d / "study.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths
