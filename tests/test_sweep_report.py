"""sweep-report on a partial sweep: it says how many of the folder's spec tasks have finished,
names the cells' missing seeds, derives final_vs_cad_ratio only where the seed's CAD run exists
(and says on how many seeds), and refuses an unreadable spec.toml with one line."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from app.cli import main
from flexirob_core.errors import SweepError
from flexirob_core.evaluation.sweep import ResultStore, expand, parse_spec
from flexirob_core.evaluation.sweep_report import load_table, report_text, sweep_progress

SPEC = """
experiment = "study"
[grid]
learners = ["cad", "issgpr"]
seeds = 3
[config]
minutes = 0.1
mode = "kinematic"
"""


def _folder(tmp_path: Path, finished: dict[tuple[str, int], dict]) -> Path:
    """A result folder as `flexirob sweep` leaves it after an interrupt: spec.toml, the raw
    results of the tasks in ``finished`` ((learner, seed) → metrics), results.csv."""
    spec = parse_spec(tomllib.loads(SPEC), "study.toml")
    tasks = expand(spec)
    store = ResultStore(tmp_path)
    store.write_spec(SPEC)
    for t in tasks:
        metrics = finished.get((t.learner, t.seed))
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
