"""The naive student (tests/browser/naive_student.py) teaches A, B and D from scratch in the real
browser, knowing nothing of the scenes but what the page says, then trains. Each scene's figures
(drags, slider settings, presses, discards, simulated seconds, samples per area) go to
``test-artifacts/naive_student.json`` and the README. The goal (issue 23): ≤ 6 drags and ≤ 60
simulated s per area, no discard — asserted on drags and discards; the seconds are recorded."""

from __future__ import annotations

import json

import pytest

from .helpers import ARTIFACTS, ServerProcess, open_viewer, shot
from .naive_student import NaiveStudent

pytestmark = pytest.mark.browser
sync_api = pytest.importorskip("playwright.sync_api")

RESULTS: dict[str, list[dict]] = {}


@pytest.mark.parametrize("scene", ["A", "B", "D"])
def test_a_naive_student_teaches_the_scene_from_the_page_alone(browser, tmp_path, scene):
    srv = ServerProcess(tmp_path / "sessions", scene=scene, max_epochs=40, extra=("--light",))
    page = None
    try:
        page, client = open_viewer(browser, srv)
        student = NaiveStudent(srv, page, client)
        logs = []
        while (area := student.next_area()) is not None:
            assert area not in [log.name for log in logs], f"the guide named {area} twice"
            logs.append(student.teach(area))
            shot(page, f"naive_{scene}_{area}")
        assert [log.name for log in logs] == list(srv.status()["teaching"]["scene_areas"])
        page.get_by_role("button", name="Train network").click()
        student.wait_text(r"trained in \d+ epoch", 120)
        shot(page, f"naive_{scene}_trained")
        RESULTS[scene] = [log.to_json() for log in logs]
        ARTIFACTS.mkdir(exist_ok=True)
        (ARTIFACTS / "naive_student.json").write_text(json.dumps(RESULTS, indent=1))
        print(
            f"\nnaive student, scene {scene}: "
            + "; ".join(
                f"{log.name}: {log.drags} drags, {log.slider_moves} slider, {log.presses} presses, "
                f"{log.discards} discards, {log.sim_seconds:.0f} s, {log.samples} samples"
                for log in logs
            )
        )
        for log in logs:
            assert log.discards == 0 and log.drags + log.slider_moves <= 6, log
            assert log.samples >= 5, log
    finally:
        if page is not None:
            page.context.close()
        srv.stop()
