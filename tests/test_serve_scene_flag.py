"""``flexirob serve --scene X`` over a sessions folder that recovers a session: X wins over a recovered
session of another scene (kept as a dated file, *Back to the previous session* brings it back, one
start-up line says so); the same scene, or no ``--scene``, recovers as before."""

from __future__ import annotations

import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from app.cli import main
from app.teaching_app import TeachingApp
from flexirob_core.persistence.session import load_session, validate_session_file
from tests.browser.helpers import free_port_pair

ROOT = Path(__file__).resolve().parents[1]
TRAINED_A = ROOT / "tests" / "data" / "trained_A.flexirob"  # the tutor's session of scene A, trained


@pytest.fixture
def sessions(tmp_path) -> Path:
    """A sessions folder whose autosave is a taught and trained session of scene A."""
    folder = tmp_path / "sessions"
    folder.mkdir()
    shutil.copy(TRAINED_A, folder / "last.flexirob")
    return folder


def test_asked_scene_wins_and_the_recovered_session_is_one_click_away(sessions):
    recovered = load_session(sessions / "last.flexirob")
    assert recovered.scene_name == "A" and recovered.sample_count > 100 and recovered.model is not None
    app = TeachingApp("B", sessions_dir=sessions, scene_asked=True)
    try:
        assert app.scene_name == "B" and app.session().sample_count == 0 and not app.trained
        kept = sorted(sessions.glob("session-A-*.flexirob"))
        assert len(kept) == 1
        said = [m for m in app.messages if "as asked" in m]
        assert len(said) == 1 and not any(m.startswith("recovered the last session") for m in app.messages)
        assert said[0].startswith("scene B as asked (--scene); the recovered session of scene A (2 areas, ")
        assert f"is kept as {kept[0]}" in said[0] and "'Back to the previous session'" in said[0]
        assert app.previous_session == "A"  # the Teach panel shows the button
        assert app.status()["teaching"]["previous"] == "A"
        # The autosave is the asked scene's from now on (a restart without --scene starts on B).
        assert load_session(sessions / "last.flexirob").scene_name == "B"
        # The kept file is the recovered session, complete.
        copy = validate_session_file(kept[0])
        assert copy.sample_count == recovered.sample_count and copy.model is not None
        # One click brings it back: areas, samples and the trained network.
        app.restore_previous()
        assert app.scene_name == "A" and app.session().sample_count == recovered.sample_count and app.trained
    finally:
        app.close()


def test_asked_scene_equal_to_the_recovered_one_recovers_it(sessions):
    app = TeachingApp("A", sessions_dir=sessions, scene_asked=True)
    try:
        assert app.scene_name == "A" and app.session().sample_count > 100 and app.trained
        assert any(m.startswith("recovered the last session: scene A") for m in app.messages)
        assert not list(sessions.glob("session-*.flexirob")) and app.previous_session is None
    finally:
        app.close()


def test_without_scene_asked_the_recovered_session_wins(sessions):
    app = TeachingApp("B", sessions_dir=sessions)  # what `flexirob serve` without --scene passes
    try:
        assert app.scene_name == "A" and app.session().sample_count > 100
        assert not list(sessions.glob("session-*.flexirob"))
    finally:
        app.close()


def test_asked_scene_over_a_recovered_session_that_holds_nothing(tmp_path):
    sessions = tmp_path / "sessions"
    TeachingApp("A", sessions_dir=sessions).close()  # an autosave of an empty session of A
    app = TeachingApp("B", sessions_dir=sessions, scene_asked=True)
    try:
        assert app.scene_name == "B"
        assert any("scene B as asked (--scene)" in m and "held nothing taught" in m for m in app.messages)
        assert not list(sessions.glob("session-*.flexirob")) and app.previous_session is None
    finally:
        app.close()


def test_cli_passes_scene_none_unless_given(monkeypatch, tmp_path):
    import app.server

    seen: list[object] = []
    monkeypatch.setattr(app.server, "serve", lambda **kw: seen.append(kw["scene"]) or 0)
    monkeypatch.setattr(signal, "signal", lambda *a: None)  # run() installs a SIGTERM handler
    assert main(["serve", "--sessions", str(tmp_path)]) == 0
    assert main(["serve", "--scene", "B", "--sessions", str(tmp_path)]) == 0
    assert seen == [None, "B"]


@pytest.mark.slow
def test_serve_scene_flag_over_a_recovered_session_says_so_in_one_line(sessions):
    import json
    import urllib.request

    port = free_port_pair()
    cmd = [sys.executable, "-m", "app", "serve", "--scene", "B", "--port", str(port), "--sessions", str(sessions)]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        assert proc.stdout is not None
        lines = []
        for line in proc.stdout:
            lines.append(line.rstrip())
            if "flexirob serve: ready" in line:
                break
        with urllib.request.urlopen(f"http://127.0.0.1:{port + 1}/api/status", timeout=30) as r:
            status = json.load(r)
        proc.send_signal(signal.SIGTERM)
        proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    said = [ln for ln in lines if "as asked" in ln]
    kept = sorted(sessions.glob("session-A-*.flexirob"))
    assert len(said) == 1 and len(kept) == 1, lines
    assert said[0].startswith("flexirob serve: scene B as asked (--scene); the recovered session of scene A")
    assert str(kept[0]) in said[0]
    assert not any("recovered the last session" in ln for ln in lines), lines
    assert status["scene"] == "B" and status["teaching"]["previous"] == "A"
