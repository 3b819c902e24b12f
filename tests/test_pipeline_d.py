"""Integration: the paper's D → D* argument through the whole pipeline (tutor → train →
evaluate), in its own module so that parallel test workers can share the slow work."""

from __future__ import annotations

import pytest

from flexirob_core.evaluation import pipeline

pytestmark = pytest.mark.slow


def test_a_middle_area_reduces_interpolation_collisions_in_d():
    """The paper's D → D* argument: a third, middle training area helps where D's interpolation
    fails. Here D must actually be hard (some collisions) and D* no worse (in fact far better)."""
    results = {}
    for setup in ("D", "D*"):
        session = pipeline.teach(setup, seed=0)
        pipeline.train(session, "reservoir", seed=0)
        results[setup] = pipeline.evaluate(session, seed=0, baseline=False)["areas"]["interpolation"]["collisions"]
    assert results["D"] >= 5, results
    assert results["D*"] < results["D"], results
