"""``flexirob serve`` stops cleanly on SIGTERM with idle connections open: it exits with code 0 and
the session is saved. No timing is asserted here (the seconds are ``benchmarks/bench_shutdown.py``'s);
the unit test checks the rule that keeps the stop short: nothing waits on viser's server thread
longer than a bound, and the autosave comes before viser is stopped."""

from __future__ import annotations

import json
import signal
import socket
import subprocess
import sys
import threading
import urllib.request
from contextlib import ExitStack
from pathlib import Path

import pytest

from app.server import Running
from flexirob_core.persistence.session import validate_session_file
from tests.browser.helpers import free_port_pair

ROOT = Path(__file__).resolve().parents[1]


def _keepalive(port: int) -> socket.socket:
    """A connection that sent one HTTP/1.1 keep-alive request, read the start of the answer and
    stays open, idle (as a browser keeps one)."""
    s = socket.create_connection(("127.0.0.1", port), timeout=10)
    s.sendall(f"GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nConnection: keep-alive\r\n\r\n".encode())
    assert s.recv(1024).startswith(b"HTTP/1.1 200"), port
    return s


def _status(tablet_port: int) -> dict:
    with urllib.request.urlopen(f"http://127.0.0.1:{tablet_port}/api/status", timeout=10) as r:
        return json.load(r)


@pytest.mark.slow
def test_sigterm_with_idle_keepalive_connections_and_a_websocket_exits_0_and_saves(tmp_path):
    import viser
    from websockets.sync.client import connect

    port, sessions = free_port_pair(), tmp_path / "sessions"
    proc = subprocess.Popen(
        [sys.executable, "-m", "app", "serve", "--port", str(port), "--sessions", str(sessions), "--light"],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        assert proc.stdout is not None
        lines = []
        for line in proc.stdout:
            lines.append(line)
            if "flexirob serve: ready" in line:
                break
        assert proc.poll() is None, "".join(lines)
        with ExitStack() as stack:
            for p in (port, port + 1):  # the 3D view's port and the tablet page's
                for _ in range(3):
                    stack.enter_context(_keepalive(p))
            ws = connect(
                f"ws://127.0.0.1:{port}",
                subprotocols=[f"viser-v{viser.__version__}"],  # type: ignore[list-item]
                open_timeout=30,
            )
            stack.callback(ws.close)
            assert isinstance(ws.recv(timeout=30), bytes)  # accepted: viser sends the scene's messages
            seen = _status(port + 1)
            assert not (sessions / "last.flexirob").exists()  # nothing autosaved yet: the stop must save
            proc.send_signal(signal.SIGTERM)
            out, _ = proc.communicate(timeout=60)  # a hang guard, not a timing check
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, out
    assert "flexirob serve: stopped (session saved)" in out
    session = validate_session_file(sessions / "last.flexirob")
    assert session.scene_name == "A"
    assert session.stream is not None and session.stream.t_end >= seen["t"] - 0.1  # recorded until the stop


@pytest.mark.slow
def test_a_second_signal_during_the_stop_does_not_cut_the_autosave_short(tmp_path):
    """Ctrl-C pressed twice (or SIGTERM then SIGINT): the stop goes on, exits 0 and saves."""
    import time

    port, sessions = free_port_pair(), tmp_path / "sessions"
    proc = subprocess.Popen(
        [sys.executable, "-m", "app", "serve", "--port", str(port), "--sessions", str(sessions), "--light"],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        assert proc.stdout is not None
        for line in proc.stdout:
            if "flexirob serve: ready" in line:
                break
        proc.send_signal(signal.SIGINT)
        time.sleep(0.05)  # the first one has started the stop (it takes longer than this)
        proc.send_signal(signal.SIGINT)
        proc.send_signal(signal.SIGTERM)
        out, _ = proc.communicate(timeout=60)  # a hang guard, not a timing check
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, out
    assert "flexirob serve: stopped (session saved)" in out and "interrupted" not in out
    assert validate_session_file(sessions / "last.flexirob").scene_name == "A"


class _Part:
    def __init__(self, log: list[str], name: str) -> None:
        self.log, self.name = log, name

    def stop(self) -> None:
        self.log.append(f"{self.name}.stop")

    def close(self) -> None:
        self.log.append(f"{self.name}.close")


class _StuckViser:
    """A viser server whose stop() does not return until released (as viser's does while an idle
    keep-alive connection is open)."""

    def __init__(self, log: list[str]) -> None:
        self.log = log
        self.entered = threading.Event()
        self.release = threading.Event()

    def stop(self) -> None:
        self.log.append("viser.stop")
        self.entered.set()
        self.release.wait(60)


def test_stop_saves_first_and_does_not_wait_for_a_stuck_viser():
    log: list[str] = []
    viser_server = _StuckViser(log)
    running = Running(
        app=_Part(log, "app"),  # type: ignore[arg-type]
        server=viser_server,  # type: ignore[arg-type]
        view=_Part(log, "view"),  # type: ignore[arg-type]
        tablet=_Part(log, "tablet"),  # type: ignore[arg-type]
        url="",
        tablet_url="",
    )
    try:
        running.stop(viser_wait_s=0.05)
        assert viser_server.entered.is_set()  # viser was asked to stop …
        assert not viser_server.release.is_set()  # … and stop() returned while viser's stop still runs
        assert log == ["tablet.stop", "view.stop", "app.close", "viser.stop"]  # the autosave (app.close) first
    finally:
        viser_server.release.set()
