"""The background training worker: progress, result, cancel (< 1 s), crash and bad data."""

from __future__ import annotations

import os
import time

import numpy as np
import pytest
from synthetic import two_area_dataset

from flexirob_core.errors import DatasetError, LearnerError, TrainingCancelled
from flexirob_core.learning.training_worker import TrainingError, TrainingWorker


@pytest.fixture(scope="module")
def data():
    x, q, _ = two_area_dataset(180, seed=0)
    return x, q


def _gone(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    # a zombie still answers kill(0); check its state
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split()[2] == "Z"
    except FileNotFoundError:
        return True


def test_streams_progress_and_hands_back_the_learner(data):
    x, q = data
    w = TrainingWorker("reservoir", x, q, {"seed": 0}).start()
    seen = []
    learner = w.wait(seen.append, timeout=60)
    assert w.state == "done" and learner.is_fitted
    assert [p.epoch for p in seen] == list(range(1, w.result.epochs + 1))
    assert all(p.elapsed_s >= 0 and np.isfinite(p.mse_rad) for p in seen)
    # the child computed exactly what an in-process fit computes
    from flexirob_core.learning.reservoir import ReservoirLearner

    local = ReservoirLearner(**w.options)  # the worker's fit starts from TOOL_START, within TOOL_BUDGET_S
    local.fit(x, q, budget=w.budget_s)
    assert np.array_equal(local.export_params()[1]["w_out"], learner.export_params()[1]["w_out"])
    assert w.result == local.result.__class__(**{**local.result.__dict__, "seconds": w.result.seconds})


def test_iterator_interface(data):
    x, q = data
    w = TrainingWorker("esn-ridge", x, q).start()
    reports = list(w.progress())
    assert len(reports) == 1 and w.learner.is_fitted


def test_cancel_kills_the_process_within_one_second(data):
    x, q = data
    w = TrainingWorker("reservoir", x, q, {"mse_threshold": 0.0, "max_epochs": 1000}).start()
    deadline = time.monotonic() + 30
    while not w.poll(timeout=0.1) and time.monotonic() < deadline:
        pass  # wait for the first epoch so the child is really busy
    assert w.latest is not None
    pid = w.pid
    t0 = time.monotonic()
    w.cancel()
    while not _gone(pid) and time.monotonic() - t0 < 1.0:
        time.sleep(0.01)
    assert _gone(pid) and time.monotonic() - t0 < 1.0
    assert w.state == "cancelled"
    with pytest.raises(TrainingCancelled):
        w.learner


def test_child_crash_becomes_a_clear_error(data, monkeypatch):
    x, q = data
    w = TrainingWorker("reservoir", x, q, {"crash_for_test": "exit"})
    # an unknown option makes the child raise: reported as LearnerError, not a hang
    w.start()
    with pytest.raises(LearnerError, match="bad reservoir option"):
        w.wait(timeout=30)
    assert w.state == "failed"


def test_hard_exit_of_the_child(data):
    x, q = data
    w = TrainingWorker("reservoir", x, q, {"max_epochs": 1000, "mse_threshold": 0.0}).start()
    while w.latest is None:
        w.poll(timeout=0.1)
    os.kill(w.pid, 9)  # as if the OOM killer struck
    with pytest.raises(TrainingError, match="died unexpectedly"):
        w.wait(timeout=10)


def test_bad_data_is_rejected_before_a_process_starts():
    with pytest.raises(DatasetError, match="empty"):
        TrainingWorker("reservoir", np.zeros((0, 3)), np.zeros((0, 7)))
    with pytest.raises(DatasetError, match="NaN"):
        TrainingWorker("reservoir", np.full((20, 3), np.nan), np.zeros((20, 7)))
    with pytest.raises(DatasetError, match="samples"):
        TrainingWorker("reservoir", np.zeros((20, 3)), np.zeros((19, 7)))
    with pytest.raises(DatasetError, match="shape"):
        TrainingWorker("reservoir", np.zeros((20, 2)), np.zeros((20, 7)))
    with pytest.raises(DatasetError, match="too few"):
        TrainingWorker("reservoir", np.zeros((3, 3)), np.zeros((3, 7)))
    with pytest.raises(LearnerError, match="unknown learner"):
        TrainingWorker("nope", np.zeros((20, 3)), np.zeros((20, 7)))


def test_usable_from_a_background_thread(data):
    import threading

    x, q = data
    w = TrainingWorker("esn-ridge", x, q).start()
    out = {}
    t = threading.Thread(target=lambda: out.setdefault("learner", w.wait(timeout=30)))
    t.start()
    t.join(30)
    assert out["learner"].is_fitted
