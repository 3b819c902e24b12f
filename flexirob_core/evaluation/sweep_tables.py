"""A sweep's summary as Markdown tables, to paste into a README or a paper: the same numbers as
:func:`~flexirob_core.evaluation.sweep_report.report_text` (mean ± sample std over seeds, the
95 % t-interval where the table has room), one row per learner, the paper's values beside ours.

Table II: a column per setup, each cell "left / right / interpolation" (the areas the setup's
rows have, in that order); collisions are trajectories with ≥ 1 collision. Study: a row per
model, the metrics the paper reports as "paper / ours".

A cell with fewer seeds than the table's most says so ("n = 3"), and a partial sweep's tables
start with "partial: n of N tasks".
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from flexirob_core.evaluation.sweep_report import (
    AREA_ORDER,
    STUDY_METRICS,
    Stat,
    SweepProgress,
    areas_in,
    by_learner_and_setup,
    cell_label,
    cells,
    derive_ratios,
    paper_study,
    paper_table2,
    stat,
    varying_parameters,
)

#: The study's columns: what the paper reports, the CAD comparison and the other two contexts.
STUDY_COLUMNS = (
    "first_asterisk_s",
    "final_vs_cad_ratio",
    "generalization_asterisks",
    "generalization_reaches",
    "tracking_error_mm",
    "robustness_first_asterisk_s",
)


def _spread(s: Stat, fmt: str) -> str:
    """Mean ± std, or the mean alone when the std rounds to 0 at this precision (the seeds agree)."""
    if s.mean is None:
        return "—"
    if s.std is None or fmt.format(s.std) == fmt.format(0.0):
        return fmt.format(s.mean)
    return s.text(fmt, interval=False)


def _count(s: Stat) -> str:
    """A collision count: integers without decimals ("0", "3"), a spread with one."""
    if s.mean is not None and not s.std and float(s.mean).is_integer():  # every seed the same count
        return f"{s.mean:.0f}"
    return _spread(s, "{:.1f}")


def _interval(s: Stat) -> str:
    """The 95 % t-interval of a count, clipped at 0 (a count is never negative)."""
    if s.ci is None or s.mean is None:
        return "—"
    return f"[{max(0.0, s.mean - s.ci):.1f}, {s.mean + s.ci:.1f}]"


def _row(cells_: list[str]) -> str:
    return "| " + " | ".join(cells_) + " |"


def _n_note(n: int, most: int) -> str:
    return f" (n = {n})" if n != most else ""


def _learner_rows(table: dict[str, dict[str, list]], setups: list[str], cell: Callable[[str, list], str]) -> list[str]:
    """One Markdown row per learner: ``cell(setup, rows)`` per setup, a dash where no row is."""
    return [
        _row([label, *(cell(s, per_setup[s]) if per_setup.get(s) else "—" for s in setups)])
        for label, per_setup in table.items()
    ]


def _mse_and_error(rs: list[dict[str, Any]]) -> str:
    mse = stat([r.get("mse") for r in rs])
    # the reservoir stops at 0.2; a batch learner's MSE can be 1e-5: fixed point would show 0.000
    fine = mse.mean is not None and abs(mse.mean) < 0.01
    err = stat([r.get("interpolation_error_mm_mean") for r in rs])
    return f"{_spread(mse, '{:.1e}' if fine else '{:.3f}')} · {_spread(err, '{:.2f}')}"


def _table2_markdown(rows: list[dict[str, Any]]) -> list[str]:
    groups = cells(rows)
    table = by_learner_and_setup(groups)
    setups = list(dict.fromkeys(r["setup"] for r in rows))
    most = max(len(rs) for rs in groups.values())
    areas = {s: [a for a in AREA_ORDER if a in areas_in([r for r in rows if r["setup"] == s])] for s in setups}
    header = _row(["learner", *setups])
    rule = _row(["---"] * (len(setups) + 1))

    def paper_cell(setup: str, index: int) -> str:
        vals = [(paper_table2(setup, a) or (None, None, None))[index] for a in areas[setup]]
        return " / ".join("—" if v is None else f"{v:g}" for v in vals)

    def counts(setup: str, rs: list[dict[str, Any]], suffix: str = "collisions") -> str:
        return " / ".join(_count(stat([r.get(f"{a}_{suffix}") for r in rs])) for a in areas[setup])

    out = [
        f"Collisions of the taught robot, {' / '.join(a for a in AREA_ORDER if any(a in v for v in areas.values()))} "
        f"(trajectories with ≥ 1 collision; mean ± std over seeds, {most} seeds):",
        "",
        header,
        rule,
        _row(["paper (reservoir)", *(paper_cell(s, 2) for s in setups)]),
    ]
    out += _learner_rows(table, setups, lambda s, rs: counts(s, rs) + _n_note(len(rs), most))
    # The untaught baseline is one run per (setup, seed), shared by the learners: count it once.
    once = {s: list({r["seed"]: r for r in rows if r["setup"] == s}.values()) for s in setups}
    out.append(_row(["baseline (untaught)", *(counts(s, once[s], "baseline_collisions") for s in setups)]))

    out += ["", "Interpolation collisions, 95 % t-interval over seeds (clipped at 0):", "", header, rule]
    out += _learner_rows(table, setups, lambda s, rs: _interval(stat([r.get("interpolation_collisions") for r in rs])))
    out += ["", "Normalised training MSE · mean task error in the interpolation area (mm):", "", header, rule]
    out += _learner_rows(table, setups, lambda s, rs: _mse_and_error(rs))
    return out


def _study_markdown(rows: list[dict[str, Any]]) -> list[str]:
    groups = cells(rows)
    varying = varying_parameters(groups)
    most = max(len(rs) for rs in groups.values())
    shown = [m for m in STUDY_METRICS if m[0] in STUDY_COLUMNS and any(r.get(m[0]) is not None for r in rows)]
    out = [
        f"iCub study: mean ± std over seeds ({most} seeds; paper / ours where the paper reports it):",
        "",
        _row(["model", *(text for _, text, _ in shown)]),
        _row(["---"] * (len(shown) + 1)),
    ]
    for ident, rs in groups.items():
        name = dict(ident)["learner"]
        line = [cell_label(ident, varying) + _n_note(len(rs), most)]
        for key, _, paper_key in shown:
            s = stat([r.get(key) for r in rs])
            fmt = "{:.0f}" if key.endswith("reaches") else "{:.2f}" if key.endswith("ratio") else "{:.1f}"
            ours = _spread(s, fmt) + (f" (n = {s.n})" if 0 < s.n != len(rs) else "")
            p = paper_study(paper_key, name)
            line.append(f"{p:g} / {ours}" if isinstance(p, int | float) else ours)
        out.append(_row(line))
    return out


def markdown_tables(rows: list[dict[str, Any]], progress: SweepProgress | None = None) -> str:
    """The Markdown summary of a sweep's rows (module docstring)."""
    rows = derive_ratios(rows)
    out: list[str] = []
    if progress is not None and not progress.complete:
        out += [f"partial: {progress.finished} of {progress.total} tasks", ""]
    for experiment, fmt in (("table2", _table2_markdown), ("study", _study_markdown)):
        rs = [r for r in rows if r["experiment"] == experiment]
        if rs:
            out += fmt(rs) + [""]
    return "\n".join(out).rstrip() + "\n"
