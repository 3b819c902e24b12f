"""sweep-report on a partial sweep: it says how many of the folder's spec tasks have finished,
names the cells' missing seeds, derives final_vs_cad_ratio only where the seed's CAD run exists
(and says on how many seeds), and refuses an unreadable spec.toml with one line. Its Markdown
tables (report.md) hold the same statistics, computed by hand here."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from app.cli import main
from flexirob_core.errors import SweepError
from flexirob_core.evaluation.sweep import ResultStore, expand, parse_spec
from flexirob_core.evaluation.sweep_report import load_table, report_text, sweep_progress
from flexirob_core.evaluation.sweep_tables import markdown_tables

SPEC = """
experiment = "study"
[grid]
learners = ["cad", "issgpr"]
seeds = 3
[config]
minutes = 0.1
mode = "kinematic"
"""


TABLE2_SPEC = """
experiment = "table2"
[grid]
setups = ["A", "D"]
learners = ["reservoir", "lwpr"]
seeds = 3
"""


def _folder(tmp_path: Path, finished: dict[tuple, dict], spec_text: str = SPEC) -> Path:
    """A result folder as `flexirob sweep` leaves it after an interrupt: spec.toml, the raw
    results of the tasks in ``finished`` ((learner, seed) or (setup, learner, seed) → metrics),
    results.csv."""
    spec = parse_spec(tomllib.loads(spec_text), "spec.toml")
    tasks = expand(spec)
    store = ResultStore(tmp_path)
    store.write_spec(spec_text)
    for t in tasks:
        metrics = finished.get((t.learner, t.seed)) or finished.get((t.setup, t.learner, t.seed))
        if metrics is not None:
            store.add(
                {
                    "key": t.key,
                    "params": t.params(),
                    "metrics": metrics,
                    "wall_s": 1.0,
                    "worker": "h:1",
                    "finished": "now",
                    "detail": {},
                }
            )
    store.write_table(tasks)
    return tmp_path


def test_a_partial_sweep_says_n_of_n_and_what_is_missing(tmp_path, capsys):
    out = _folder(
        tmp_path,
        {
            ("cad", 0): {"median_asterisk_s": 20.0, "final_asterisk_s": 20.0},
            ("cad", 1): {"median_asterisk_s": 18.0, "final_asterisk_s": 18.0},
            ("issgpr", 0): {"median_asterisk_s": 19.0, "final_asterisk_s": 17.0},
            ("issgpr", 2): {"median_asterisk_s": 19.0, "final_asterisk_s": 16.0},  # its CAD run is missing
        },
    )
    assert main(["sweep-report", str(out)]) == 0
    text = capsys.readouterr().out
    first = text.splitlines()[0]
    assert first == "PARTIAL SWEEP: 4 of 6 tasks of spec.toml finished; not yet run: cad seeds 2; issgpr seeds 1"
    ratio = next(line for line in text.splitlines() if "last / CAD asterisk" in line)
    assert "0.85" in ratio and "(n = 1)" in ratio  # 17 / 20 on seed 0 only
    assert (out / "report.txt").read_text().startswith("PARTIAL SWEEP: 4 of 6")
    assert (out / "figures" / "study.png").stat().st_size > 1000


def test_a_complete_sweep_says_so_at_the_end(tmp_path):
    done = {(n, s): {"median_asterisk_s": 20.0, "final_asterisk_s": 19.0} for n in ("cad", "issgpr") for s in range(3)}
    out = _folder(tmp_path, done)
    rows = load_table(out)
    progress = sweep_progress(out, rows)
    assert progress is not None and progress.complete and progress.missing == ()
    text = report_text(rows, progress)
    assert text.startswith("iCub study sweep") and text.endswith("6 of 6 tasks of spec.toml finished (complete)")


def test_without_spec_toml_there_is_no_progress_and_a_bad_one_is_refused(tmp_path):
    out = _folder(tmp_path, {("cad", 0): {"median_asterisk_s": 20.0}})
    rows = load_table(out)
    (out / "spec.toml").unlink()
    assert sweep_progress(out, rows) is None
    (out / "spec.toml").write_text('experiment = "study"\n[grid]\nlearners = ["nope"]\nseeds = 1\n')
    with pytest.raises(SweepError, match=r"spec\.toml: the folder's spec cannot be read.*nope"):
        sweep_progress(out, rows)


def _t2_metrics(interp: int, baseline_left: int, mse: float = 0.19) -> dict:
    m = {"n_samples": 500, "epochs": 40, "mse": mse, "interpolation_error_mm_mean": 0.1}
    for area, n in (("left", 25), ("right", 25), ("interpolation", 50)):
        m |= {f"{area}_collisions": 0, f"{area}_trajectories": n, f"{area}_baseline_collisions": 0}
    m["interpolation_collisions"] = interp
    m["left_baseline_collisions"] = baseline_left
    return m


def test_markdown_table2_has_the_papers_row_each_learner_and_the_baseline_once(tmp_path, capsys):
    finished = {}
    for seed, (interp, base) in enumerate([(28, 20), (30, 22), (32, 24)]):
        finished[("D", "reservoir", seed)] = _t2_metrics(interp, base)
        finished[("D", "lwpr", seed)] = _t2_metrics(40, base, 0.0013)  # same baseline: one run per (setup, seed)
        finished[("A", "reservoir", seed)] = _t2_metrics(0, 25)
    out = _folder(tmp_path, finished, TABLE2_SPEC)
    assert main(["sweep-report", str(out), "--markdown"]) == 0
    text = capsys.readouterr().out
    assert text.rstrip() == (out / "report.md").read_text().rstrip()
    lines = text.splitlines()
    assert lines[0] == "partial: 9 of 12 tasks"  # A · lwpr not run
    assert "| learner | A | D |" in lines
    assert "| paper (reservoir) | 0 / 0 / 0 | 0 / 0 / 16 |" in lines
    assert "| reservoir | 0 / 0 / 0 | 0 / 0 / 30.0 ± 2.0 |" in lines
    assert "| lwpr | — | 0 / 0 / 40 |" in lines
    # baseline left in D: 20, 22, 24 counted once per seed → 22.0 ± 2.0 (counted per learner: ± 1.8)
    assert "| baseline (untaught) | 25 / 0 / 0 | 22.0 ± 2.0 / 0 / 0 |" in lines
    # 30 ± t(0.975, 2) · 2 / √3 = 30 ± 4.97
    assert "| reservoir | [0.0, 0.0] | [25.0, 35.0] |" in lines
    assert "| lwpr | — | 1.3e-03 · 0.10 |" in lines  # a small MSE in scientific notation, not 0.001
    assert "| reservoir | 0.190 · 0.10 | 0.190 · 0.10 |" in lines
    # the text report lists a spread count per seed, in seed order
    text_lines = (out / "report.txt").read_text().splitlines()
    at = text_lines.index("setup D · reservoir · n = 3 (seeds 0, 1, 2)")
    block = text_lines[at : at + 20]
    i = next(k for k, line in enumerate(block) if line.strip().startswith("interpolation collisions of 50"))
    assert block[i + 1].split() == ["per", "seed", "28,", "30,", "32"]


def test_markdown_study_puts_the_paper_beside_ours_and_counts_seeds(tmp_path):
    out = _folder(
        tmp_path,
        {
            ("cad", 0): {"median_asterisk_s": 20.0, "first_asterisk_s": 21.0},
            ("cad", 1): {"median_asterisk_s": 20.0, "first_asterisk_s": 23.0},
            ("cad", 2): {"median_asterisk_s": 20.0, "first_asterisk_s": 25.0},
            ("issgpr", 0): {"first_asterisk_s": 30.0, "final_asterisk_s": 18.0, "generalization_asterisks": 4},
            ("issgpr", 1): {"first_asterisk_s": 34.0, "final_asterisk_s": 18.0, "generalization_asterisks": 6},
        },
    )
    rows = load_table(out)
    text = markdown_tables(rows, sweep_progress(out, rows))
    lines = text.splitlines()
    assert lines[0] == "partial: 5 of 6 tasks"
    header = next(line for line in lines if line.startswith("| model |"))
    columns = [c.strip() for c in header.strip("|").split("|")]
    assert columns == ["model", "first asterisk in A (s)", "last / CAD asterisk", "B, learning off: asterisks"]
    assert "| issgpr (n = 2) | 140 / 32.0 ± 2.8 | 0.90 | 5 / 5.0 ± 1.4 |" in lines  # 18 / 20 on both seeds
    assert "| cad | 23.0 ± 2.0 | — | — |" in lines
