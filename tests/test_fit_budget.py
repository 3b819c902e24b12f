"""Training within a budget (issue 27, item 1): every learner's fit stops when its wall-time
budget is spent, keeps its best epoch so far, and says in words that the criterion was not met,
by how much and what to try. The clock is a fake one (one second per look), so nothing here
measures time: the tests check where the fit stopped and what it says."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest
from synthetic import free_joints_dataset, two_area_dataset

from app.cli import main
from app.status import TrainingState
from flexirob_core import limits
from flexirob_core.errors import LearnerError, SweepSpecError, TrainingError
from flexirob_core.evaluation.sweep import expand, parse_spec
from flexirob_core.learning import base
from flexirob_core.learning.base import (
    STOP_BUDGET,
    STOP_CRITERION,
    STOP_DONE,
    STOP_EPOCHS,
    Budget,
    FitProgress,
    FitResult,
    check_budget,
    fit_within,
    learner_class,
)
from flexirob_core.learning.esn_ridge import EsnRidgeLearner
from flexirob_core.learning.reservoir import FAST_START, ReservoirLearner
from flexirob_core.learning.training_worker import TOOL_BUDGET_S, TrainingWorker


def ticking(step: float = 1.0):
    """A fake clock: ``step`` seconds later at every look."""
    counter = itertools.count()
    return lambda: step * next(counter)


@pytest.fixture(scope="module")
def hard():
    """Issue 27's hard map, small: the fast start does not meet the criterion on it soon."""
    x, q, _ = free_joints_dataset(60)
    return x, q


def normalised_mse(net: ReservoirLearner, x: np.ndarray, q: np.ndarray) -> float:
    err = (net.predict(x) - q) / net.norm_q.half_range
    return float(np.mean(np.sum(err * err, axis=1)))


def test_the_reservoir_stops_at_its_budget_and_keeps_its_best_epoch(hard):
    x, q = hard
    net = ReservoirLearner(n_reservoir=100, overlap_epochs=False, **FAST_START)
    seen: list[FitProgress] = []
    r = net.fit(x, q, seen.append, budget=Budget(150.0, clock=ticking()))
    assert r.stop_reason == STOP_BUDGET and not r.converged and r.budget_s == 150.0
    assert r.epochs == len(r.mse_history) < net.config.max_epochs  # stopped long before the cap
    # the best epoch is kept, not the last: its MSE, and the model predicts exactly that MSE
    best = int(np.argmin(r.mse_history))
    assert r.best_epoch == best + 1 < r.epochs and r.mse == r.mse_history[best] < r.mse_history[-1]
    assert normalised_mse(net, x, q) == pytest.approx(r.mse, rel=1e-12)
    # progress carries the budget
    assert seen and all(p.budget_s == 150.0 for p in seen)
    assert "of the 150 s budget" in seen[-1].budget_words()
    # and the result says it in words: not met, by how much, what to try
    words = r.describe()
    assert "criterion was not met" in words and "150 s time budget ran out" in words
    assert f"MSE {r.mse:.3f} against the criterion 0.2" in words and f"{r.mse - 0.2:.3f} above it" in words
    assert "more or cleaner samples" in words and "--learner esn-ridge" in words and "--budget" in words


def test_with_overlapped_epochs_too(hard):
    x, q = hard
    net = ReservoirLearner(n_reservoir=100, overlap_epochs=True, **FAST_START)
    r = net.fit(x, q, budget=Budget(60.0, clock=ticking()))
    assert r.stop_reason == STOP_BUDGET and not r.converged
    assert r.mse == min(r.mse_history) and normalised_mse(net, x, q) == pytest.approx(r.mse, rel=1e-12)


def test_a_large_dataset_is_stopped_within_a_sweep(hard, monkeypatch):
    """The budget is looked at between chunks of a sweep, not only between epochs."""
    from flexirob_core.learning import reservoir

    x, q = hard
    monkeypatch.setattr(reservoir, "CHUNK_ITERATIONS", 100)  # 10 samples per chunk at 10 cycles
    looks = ticking()
    net = ReservoirLearner(n_reservoir=50, overlap_epochs=False, **FAST_START)
    r = net.fit(x, q, budget=Budget(20.0, clock=looks))
    # 1 look at the start, 6 per sweep of 60 samples: the first epoch (adapt + evaluate) takes 13
    assert r.stop_reason == STOP_BUDGET and r.epochs == 1


def test_a_budget_spent_before_the_first_epoch_is_an_error_saying_so(hard):
    x, q = hard
    net = ReservoirLearner(n_reservoir=50, **FAST_START)
    with pytest.raises(TrainingError, match="budget ran out before the first epoch of 60 samples"):
        net.fit(x, q, budget=Budget(1.0, clock=ticking(10.0)))
    assert not net.is_fitted
    with pytest.raises(TrainingError, match="esn-ridge: the 1 s time budget ran out"):
        EsnRidgeLearner(n_reservoir=50).fit(x, q, budget=Budget(1.0, clock=ticking(10.0)))


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_a_fit_within_its_budget_is_unchanged(backend, monkeypatch):
    """Same weights, history and words as without a budget: the chunks (here of 3 samples) and
    the looks at the clock change nothing, bit for bit."""
    from flexirob_core.learning import reservoir

    x, q, _ = two_area_dataset(40)
    a = ReservoirLearner(n_reservoir=60, backend=backend, **FAST_START)
    b = ReservoirLearner(n_reservoir=60, backend=backend, **FAST_START)
    ra = a.fit(x, q)
    monkeypatch.setattr(reservoir, "CHUNK_ITERATIONS", 30)
    rb = b.fit(x, q, budget=Budget(3600.0, clock=ticking(1e-6)))
    assert ra.mse_history == rb.mse_history and ra.converged and rb.converged
    assert ra.stop_reason == rb.stop_reason == STOP_CRITERION and rb.budget_s == 3600.0
    pa, pb = a.export_params()[1], b.export_params()[1]
    assert pa.keys() == pb.keys() and all(np.array_equal(pa[k], pb[k]) for k in pa)
    assert "the criterion MSE < 0.2 was met" in rb.describe() and "of the 3600 s budget" in rb.describe()


def test_the_epoch_cap_keeps_the_best_epoch_too(hard):
    x, q = hard
    net = ReservoirLearner(n_reservoir=100, overlap_epochs=False, max_epochs=60, **FAST_START)
    r = net.fit(x, q)
    assert r.stop_reason == STOP_EPOCHS and r.epochs == 60 and r.mse == min(r.mse_history)
    assert normalised_mse(net, x, q) == pytest.approx(r.mse, rel=1e-12)
    assert "epoch cap of 60 epochs" in r.describe() and "--budget" not in r.describe()


def test_an_online_learner_stops_mid_stream_and_keeps_what_it_learned():
    x, q, _ = two_area_dataset(40)
    learner = learner_class("lwpr")()
    r = fit_within(learner, x, q, None, Budget(30.0, clock=ticking()))
    # one look at the start, one per sample: 29 samples learned when the 30th look finds it spent
    assert r.stop_reason == STOP_BUDGET and r.samples_seen == 29 and learner.n_updates == 29
    assert np.isfinite(r.mse) and "29 of 80 samples" in r.describe()
    done = learner_class("lwpr")().fit(x, q, budget=3600.0)
    assert done.stop_reason == STOP_DONE and done.converged and done.samples_seen is None


def test_a_learner_without_a_budget_argument_is_stopped_through_its_progress(hard):
    """docs/extending.md's learners written before budgets: fit_within still bounds them."""

    class Old(EsnRidgeLearner):
        def fit(self, x, q, progress=None):  # type: ignore[override]
            for epoch in range(1, 1000):
                progress(FitProgress(epoch, 1000, 1.0, 1.0, 0.0))
            raise AssertionError("not stopped")

    x, q = hard
    with pytest.raises(TrainingError, match="the 5 s time budget ran out after epoch"):
        fit_within(Old(n_reservoir=10), x, q, None, Budget(5.0, clock=ticking()))


@pytest.mark.parametrize("bad", [0, -1.0, limits.FIT_MAX_BUDGET_S * 1.01, float("nan"), float("inf"), "20", True])
def test_budgets_out_of_bounds_are_refused_before_anything_runs(bad, hard):
    x, q = hard
    with pytest.raises(LearnerError, match="budget must be"):
        check_budget(bad)
    with pytest.raises(LearnerError, match="budget must be"):
        TrainingWorker("reservoir", x, q, budget_s=bad)  # nothing started
    assert check_budget(limits.FIT_MAX_BUDGET_S) == limits.FIT_MAX_BUDGET_S and check_budget(None) is None


def test_the_worker_has_the_tools_budget_and_reports_it(hard):
    x, q = hard
    assert 0 < TOOL_BUDGET_S <= 20.0
    w = TrainingWorker("esn-ridge", x, q, {"n_reservoir": 30})
    assert w.budget_s == TOOL_BUDGET_S
    w.start()
    seen: list[FitProgress] = []
    w.wait(seen.append, timeout=60)
    assert w.result is not None and w.result.budget_s == TOOL_BUDGET_S
    assert seen and seen[-1].budget_s == TOOL_BUDGET_S


def test_the_command_line_bar_shows_the_budget():
    import io

    from app.cli.train import ProgressBar

    stream = io.StringIO()
    ProgressBar(stream)(FitProgress(3, 1000, 0.5, 0.01, 4.2, 20.0))
    assert "epoch 3/1000" in stream.getvalue() and "4.2 s of the 20 s budget" in stream.getvalue()


def test_the_train_panel_state_shows_the_budget():
    t = TrainingState(state="running", samples=300, budget_s=20.0)
    t.progress(FitProgress(3, 1000, 0.5, 0.01, 4.2, 20.0))
    j = t.status().to_json()
    assert j["budget_s"] == 20.0 and j["elapsed_s"] == 4.2


def test_describe_for_a_result_without_a_criterion_that_ran_out():
    r = FitResult(0, 0.3, 0.01, False, 5.0, 100, (0.3,), stop_reason=STOP_BUDGET, budget_s=5.0, samples_seen=40)
    words = r.describe()
    assert "5 s time budget ran out" in words and "40 of 100 samples" in words and "esn-ridge" in words


# --- the command line and the sweep spec ---------------------------------------------------------
@pytest.fixture()
def hard_file(tmp_path, hard):
    x, q = hard
    np.savez(tmp_path / "hard.npz", x=x, q=q, joint_convention=np.array("lwr4-public"))
    return tmp_path


def test_flexirob_train_budget(hard_file, monkeypatch, capsys):
    monkeypatch.setattr(base, "FIT_CLOCK", ticking())
    d = hard_file
    argv = ["train", str(d / "hard.npz"), "--out", str(d / "m.npz"), "--json", str(d / "r.json"), "--quiet"]
    assert main([*argv, "--budget", "40"]) == 0
    out = capsys.readouterr().out
    assert "the criterion was not met — the 40 s time budget ran out" in out and "--learner esn-ridge" in out
    r = json.loads((d / "r.json").read_text())
    assert r["stop_reason"] == STOP_BUDGET and r["budget_s"] == 40.0 and not r["converged"]
    assert f"reached MSE {r['mse']:.3f} against the criterion 0.2 ({r['mse'] - 0.2:.3f} above it" in out


@pytest.mark.parametrize("value", ["0", "-3", "3601", "abc", "nan"])
def test_flexirob_train_refuses_a_bad_budget_in_one_line(hard_file, value, capsys):
    d = hard_file
    capsys.readouterr()
    assert main(["train", str(d / "hard.npz"), "--out", str(d / "m.npz"), "--budget", value]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--budget" in err[0] and not (d / "m.npz").exists()


def _spec(**extra):
    return {"experiment": "table2", "grid": {"setups": ["A"], "learners": ["reservoir"], "seeds": 1}, **extra}


def test_the_sweep_spec_budget():
    spec = parse_spec(_spec(budget=30))
    assert spec.budget == 30.0 and all(t.config["budget"] == 30.0 for t in expand(spec))
    # without it the tasks (and their keys) are what they were
    assert all("budget" not in t.config for t in expand(parse_spec(_spec())))
    for bad in (0, -1, 4000, "30", True):
        with pytest.raises(SweepSpecError, match="budget: must be"):
            parse_spec(_spec(budget=bad))
    with pytest.raises(SweepSpecError, match="budget: only table2"):
        parse_spec({"experiment": "study", "grid": {"learners": ["lwpr"], "seeds": 1}, "budget": 30})
