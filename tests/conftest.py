"""Shared fixtures: one robot model and one plant per test module (pybullet clients are cheap
but not free)."""

from __future__ import annotations

import numpy as np
import pytest

from flexirob_core.robot.model import RobotModel


@pytest.fixture(scope="module")
def lwr() -> RobotModel:
    return RobotModel.lwr()


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(1234)


def pytest_collection_modifyitems(config, items) -> None:
    """Groups for ``pytest -n 2 --dist loadgroup`` (CI): a test module stays on one worker (its
    module fixtures are built once), and all real-browser modules share one worker, one after the
    other — two servers and two Chromiums at once on 2 cores make the browser tests flaky."""
    for item in items:
        group = "browser" if "browser" in item.path.parent.parts[-1:] else item.path.stem
        item.add_marker(pytest.mark.xdist_group(group))
