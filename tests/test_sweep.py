"""Sweeps: spec validation (one line naming the field, before any task), grid expansion and
keys, the result store, the report's statistics; on a 2-worker Dask LocalCluster (slow): a
Table II sweep end to end, a worker killed mid-sweep, resume after an interrupt."""

from __future__ import annotations

import csv
import json
import math
import os
import signal
import tomllib
from pathlib import Path

import pytest

from app.cli import main
from flexirob_core.errors import SweepSpecError
from flexirob_core.evaluation.sweep import ResultStore, expand, load_spec, parse_spec
from flexirob_core.evaluation.sweep_report import stat

ROOT = Path(__file__).resolve().parents[1]

GOOD = """
experiment = "table2"
[grid]
setups = ["A", "C"]
learners = ["reservoir", "esn-ridge"]
seeds = [0, 1, 2]
[grid.config]
interpolation_points = [5, 10]
[config]
training_points = 3
[learner.reservoir]
max_epochs = 40
[grid.learner.esn-ridge]
ridge = [1e-6, 1e-3]
"""

#: A study sweep of the fixed CAD model only, kinematic mode, seconds of simulated time: real
#: tasks (a closed visual loop reaching the asterisk) that each take about a second.
TINY_STUDY = """
experiment = "study"
[grid]
learners = ["cad"]
seeds = {seeds}
[config]
minutes = {minutes}
mode = "kinematic"
tracking = false
robustness = false
"""


def spec_of(text: str):
    return parse_spec(tomllib.loads(text), "test.toml")


def test_good_spec_expands_to_the_grid_with_unique_stable_keys():
    spec = spec_of(GOOD)
    tasks = expand(spec)
    # setups × interpolation_points × (reservoir + 2 esn-ridge ridges) × seeds
    assert len(tasks) == spec.n_tasks == 2 * 2 * 3 * 3
    assert len({t.key for t in tasks}) == len(tasks)
    assert [t.key for t in expand(spec_of(GOOD))] == [t.key for t in tasks]
    t = tasks[0]
    assert t.scene_text.startswith("#") or "[" in t.scene_text  # the scene travels as text
    assert t.config["training_points"] == 3 and t.config["helix_duration"] == 24.0  # defaults filled in
    assert {tuple(sorted(x.options.items())) for x in tasks if x.learner == "esn-ridge"} == {
        (("ridge", 1e-6),),
        (("ridge", 1e-3),),
    }


def test_key_changes_with_the_code_version_and_the_parameters(monkeypatch):
    import flexirob_core

    base = {t.key for t in expand(spec_of(GOOD))}
    monkeypatch.setattr(flexirob_core, "__version__", "9.9.9")
    assert base.isdisjoint({t.key for t in expand(spec_of(GOOD))})
    monkeypatch.undo()
    other = {t.key for t in expand(spec_of(GOOD.replace("max_epochs = 40", "max_epochs = 41")))}
    assert len(base & other) == len(base) // 3 * 2  # only the reservoir's tasks changed


BAD = [
    ('experiment = "table3"', "experiment"),
    ('experiment = "table2"\nfoo = 1\n[grid]\nsetups=["A"]\nlearners=["reservoir"]', "foo: unknown field"),
    ('experiment = "table2"\n[grid]\nsetups=["A", "E"]\nlearners=["reservoir"]', "grid.setups[1]: unknown setup 'E'"),
    ('experiment = "table2"\n[grid]\nsetups=["A"]\nlearners=["reservoir", "svm"]', "grid.learners[1]"),
    ('experiment = "table2"\n[grid]\nsetups=["A"]\nlearners=["reservoir"]\nseeds=[0, -1]', "grid.seeds[1]"),
    ('experiment = "table2"\n[grid]\nsetups=["A"]\nlearners=["reservoir"]\nseeds="3"', "grid.seeds"),
    ('experiment = "table2"\n[grid]\nsetups=["A"]\nlearners=["reservoir"]\n[config]\nfoo=1', "config.foo"),
    (
        'experiment = "table2"\n[grid]\nsetups=["A"]\nlearners=["reservoir"]\n[config]\ntraining_points="3"',
        "config.training_points: must be an integer",
    ),
    (
        'experiment = "table2"\n[grid]\nsetups=["A"]\nlearners=["reservoir"]\n[config]\ntraining_points=30',
        "config.training_points: must be in [1, 25]",
    ),
    (
        'experiment = "table2"\n[grid]\nsetups=["A"]\nlearners=["reservoir"]\n[grid.config]\nbaseline=true',
        "grid.config.baseline: a grid axis must be a non-empty list",
    ),
    (
        'experiment = "table2"\n[grid]\nsetups=["A"]\nlearners=["reservoir"]\n[grid.config]\nbaseline=[true, 1]',
        "grid.config.baseline[1]: must be a boolean",
    ),
    (
        'experiment = "table2"\n[grid]\nsetups=["A"]\nlearners=["reservoir"]\n[learner.reservoir]\nsize=3',
        "learner.reservoir.size: unknown reservoir option",
    ),
    (
        'experiment = "table2"\n[grid]\nsetups=["A"]\nlearners=["reservoir"]\n[learner.reservoir]\nmax_epochs=2.5',
        "learner.reservoir.max_epochs: must be an integer",
    ),
    (
        'experiment = "table2"\n[grid]\nsetups=["A"]\nlearners=["reservoir"]\n[learner.reservoir]\nn_reservoir=0',
        "learner.reservoir: n_reservoir must be >= 1",
    ),
    (
        'experiment = "table2"\n[grid]\nsetups=["A"]\nlearners=["reservoir"]\n[learner.lwpr]\nw_gen=0.2',
        "learner.lwpr: 'lwpr' is not in grid.learners",
    ),
    ('experiment = "table2"\nrepetitions=0\n[grid]\nsetups=["A"]\nlearners=["reservoir"]', "repetitions: must be in"),
    ('experiment = "table2"\n[grid]\nsetups=["A"]\nlearners=["reservoir"]\nrepeat=2', "grid.repeat: unknown field"),
    ('experiment = "study"\n[grid]\nsetups=["A"]\nlearners=["issgpr"]', "grid.setups: the study has no setups"),
    ('experiment = "study"\n[grid]\nlearners=["reservoir"]', "grid.learners[0]: 'reservoir' is not an online"),
    ('experiment = "study"\n[grid]\nlearners=["cad"]\n[config]\nmode="fast"', "config.mode: must be one of"),
]


@pytest.mark.parametrize(("text", "field"), BAD)
def test_bad_spec_is_refused_with_one_line_naming_the_field(text, field):
    with pytest.raises(SweepSpecError) as info:
        spec_of(text)
    message = str(info.value)
    assert field in message
    assert "\n" not in message


def test_too_many_tasks_is_refused_before_expanding():
    text = GOOD.replace("seeds = [0, 1, 2]", "seeds = 1000").replace("[5, 10]", "[1, 2, 3, 4, 5, 6]")
    with pytest.raises(SweepSpecError, match=r"grid: \d+ tasks, more than the bound 10000"):
        spec_of(text)


def test_cli_refuses_a_bad_spec_before_any_task_starts(tmp_path, capsys):
    spec = tmp_path / "bad.toml"
    spec.write_text(GOOD.replace('"C"]', '"Q"]'))
    out = tmp_path / "out"
    assert main(["sweep", str(spec), "--out", str(out)]) == 1
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "grid.setups[1]: unknown setup 'Q'" in err
    assert not out.exists()  # nothing was created, no cluster started


def test_shipped_specs_are_valid_and_sized_as_documented():
    specs = {
        name: load_spec(ROOT / "examples" / "sweeps" / f"{name}.toml")
        for name in ("smoke", "table2", "table2-reservoir", "study")
    }
    assert {name: spec.n_tasks for name, spec in specs.items()} == {
        "smoke": 4,
        "table2": 250,
        "table2-reservoir": 50,
        "study": 20,
    }
    # the reservoir-only spec's tasks are table2's (same keys), so one folder serves both
    full = {t.key for t in expand(specs["table2"])}
    assert {t.key for t in expand(specs["table2-reservoir"])} <= full


def test_t_interval_matches_the_formula():
    s = stat([1.0, 2.0, 3.0, None])
    assert s.n == 3 and s.mean == 2.0 and s.std == 1.0
    assert math.isclose(s.ci, 4.302652729749464 / math.sqrt(3))  # t_{0.975, 2}
    assert stat([5]).ci is None and stat([]).mean is None


def test_result_store_writes_atomically_and_reloads(tmp_path):
    spec = spec_of(TINY_STUDY.format(seeds=2, minutes=0.1))
    tasks = expand(spec)
    store = ResultStore(tmp_path)
    result = {
        "key": tasks[0].key,
        "params": tasks[0].params(),
        "metrics": {"asterisks_A": 1},
        "wall_s": 1.0,
        "worker": "h:1",
        "finished": "now",
        "detail": {},
    }
    store.add(result)
    (tmp_path / "raw" / f"{tasks[1].key}.json").write_text("{trunc")  # not ours: ignored, reruns
    table = store.write_table(tasks)
    again = ResultStore(tmp_path)
    assert tasks[0].key in again and tasks[1].key not in again
    rows = list(csv.DictReader(table.open()))
    assert [r["key"] for r in rows] == [tasks[0].key] and rows[0]["asterisks_A"] == "1"
    assert not [p for p in tmp_path.rglob("*.tmp")]
    umask = os.umask(0)
    os.umask(umask)
    mode = (tmp_path / "raw" / f"{tasks[0].key}.json").stat().st_mode & 0o777
    assert mode == 0o666 & ~umask  # shareable, not mkstemp's 0600


def test_a_kept_taught_session_reloads_and_a_damaged_one_is_taught_again(tmp_path):
    from flexirob_core.evaluation.sweep import TaughtSetup
    from flexirob_core.persistence.session import load_session

    session = load_session(ROOT / "tests" / "data" / "trained_A.flexirob")
    store = ResultStore(tmp_path)
    assert store.taught("k1") is None
    store.add_taught("k1", TaughtSetup(session, 61.5, 60.25))
    back = ResultStore(tmp_path).taught("k1")
    assert back is not None and back.reused and (back.teach_s, back.teach_cpu_s) == (61.5, 60.25)
    for a, b in zip(session.dataset(), back.session.dataset(), strict=True):
        assert a.tobytes() == b.tobytes()  # bit for bit: a cell trains on exactly these samples
    (tmp_path / "taught" / "k1.flexirob").write_bytes(b"PK\x03\x04 not a session")
    assert store.taught("k1") is None
    (tmp_path / "taught" / "k2.json").write_text('{"teach_key": "k1", "teach_s": 1, "teach_cpu_s": 1}')
    assert store.taught("k2") is None  # a file under another key is not this session


# --------------------------------------------------------------------------------------------
# on a real 2-worker Dask LocalCluster


def _keys_in_table(directory: Path) -> list[str]:
    with (directory / "results.csv").open() as f:
        return [r["key"] for r in csv.DictReader(f)]


@pytest.mark.slow
def test_table2_sweep_on_two_workers_then_report(tmp_path, capsys):
    spec = tmp_path / "t2.toml"
    spec.write_text(
        (ROOT / "examples" / "sweeps" / "smoke.toml")
        .read_text()
        .replace('setups = ["A", "C"]', 'setups = ["A"]')
        .replace("helix_duration = 4.0", "helix_duration = 3.0")
        .replace("training_points = 3", "training_points = 2")
        .replace("interpolation_points = 6", "interpolation_points = 3")
        .replace("max_epochs = 50", "max_epochs = 20")
    )
    out = tmp_path / "out"
    assert main(["sweep", str(spec), "--out", str(out), "--workers", "2"]) == 0
    keys = _keys_in_table(out)
    assert len(keys) == 2 == len(set(keys))
    raw = [json.loads((out / "raw" / f"{k}.json").read_text()) for k in keys]
    for r in raw:
        m = r["metrics"]
        assert m["n_samples"] > 50 and m["epochs"] >= 1  # samples came from the tutor's forces
        assert m["left_trajectories"] == 2 and m["interpolation_trajectories"] == 3 and m["right_trajectories"] == 2
        assert m["left_baseline_collisions"] is not None
    assert {r["params"]["seed"] for r in raw} == {0, 1}
    capsys.readouterr()
    assert main(["sweep-report", str(out)]) == 0
    text = capsys.readouterr().out
    assert "setup A · reservoir · n = 2 (seeds 0, 1)" in text and "paper 2.0 ± 0.6" in text
    assert (out / "figures" / "table2_collisions.png").stat().st_size > 1000
    assert (out / "report.txt").read_text().startswith("Table II sweep")
    assert any(line.startswith("| reservoir | ") for line in (out / "report.md").read_text().splitlines())

    # A second learner into the same folder trains on the sessions the first run taught (not
    # taught again), and a cell run again on a kept session gives the result it gave before.
    assert len(list((out / "taught").glob("*.flexirob"))) == 2 == len(list((out / "taught").glob("*.json")))
    first = {r["params"]["seed"]: r for r in raw}
    (out / "raw" / f"{first[0]['key']}.json").unlink()
    spec.write_text(spec.read_text().replace('learners = ["reservoir"]', 'learners = ["reservoir", "esn-ridge"]'))
    capsys.readouterr()
    assert main(["sweep", str(spec), "--out", str(out), "--workers", "2"]) == 0
    assert "2 taught session(s) reused" in capsys.readouterr().err
    again = [json.loads((out / "raw" / f"{k}.json").read_text()) for k in _keys_in_table(out)]
    assert len(again) == 4 and all(r["metrics"]["teach_reused"] for r in again if r["key"] != first[1]["key"])
    redo = next(r for r in again if r["key"] == first[0]["key"])
    same = ("n_samples", "epochs", "mse", "left_collisions", "interpolation_collisions", "interpolation_error_mm_mean")
    assert {k: redo["metrics"][k] for k in same} == {k: first[0]["metrics"][k] for k in same}
    for r in again:
        assert r["metrics"]["n_samples"] == first[r["params"]["seed"]]["metrics"]["n_samples"]


@pytest.mark.slow
def test_a_worker_killed_mid_sweep_loses_and_duplicates_nothing(tmp_path):
    from distributed import Client, LocalCluster

    from flexirob_core.evaluation.sweep_runner import run_sweep

    spec = spec_of(TINY_STUDY.format(seeds=8, minutes=0.4))
    killed: list[int] = []
    with LocalCluster(n_workers=2, threads_per_worker=1, host="127.0.0.1", dashboard_address=None) as cluster:
        with Client(cluster) as client:
            pids = client.run(os.getpid)

            def kill_one(result, done, total):
                if killed:
                    return
                busy = [w for w, tasks in client.processing().items() if tasks]
                if busy:
                    killed.append(pids[busy[0]])
                    os.kill(pids[busy[0]], signal.SIGKILL)  # its running task is lost mid-way

            outcome = run_sweep(spec, tmp_path, scheduler=cluster.scheduler_address, on_result=kill_one)
    assert killed, "no worker was busy to kill"
    assert (outcome.ran, outcome.failed) == (8, 0)
    keys = _keys_in_table(tmp_path)
    assert sorted(keys) == sorted(t.key for t in expand(spec))  # every row, once
    workers = {json.loads((tmp_path / "raw" / f"{k}.json").read_text())["worker"] for k in keys}
    assert len(workers) >= 2  # the restarted worker (a new pid) took over


@pytest.mark.slow
def test_resume_after_an_interrupt_runs_only_the_missing_tasks(tmp_path, capsys):
    from flexirob_core.evaluation.sweep_runner import run_sweep

    text = TINY_STUDY.format(seeds=6, minutes=0.2)
    spec = spec_of(text)
    first: list[str] = []

    def interrupt(result, done, total):
        first.append(result["key"])
        if len(first) == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(spec, tmp_path, n_workers=2, on_result=interrupt)
    kept = {p.stem for p in (tmp_path / "raw").glob("*.json")}
    assert kept == set(first)  # what finished is on disk, nothing else

    path = tmp_path / "spec.toml"
    path.write_text(text)
    ran: list[str] = []
    outcome = run_sweep(load_spec(path), tmp_path, n_workers=2, on_result=lambda r, d, t: ran.append(r["key"]))
    assert outcome.skipped == 2 and outcome.ran == 4
    assert set(ran).isdisjoint(kept) and len(ran) == 4
    assert sorted(_keys_in_table(tmp_path)) == sorted(t.key for t in expand(spec))


def test_a_worker_with_another_code_version_refuses_the_task():
    import dataclasses

    from flexirob_core.errors import SweepError
    from flexirob_core.evaluation.sweep import run_study_task

    task = dataclasses.replace(expand(spec_of(TINY_STUDY.format(seeds=1, minutes=0.1)))[0], version="0.0.0-other")
    with pytest.raises(SweepError, match="runs flexirob .*, the sweep needs 0.0.0-other"):
        run_study_task(task)
