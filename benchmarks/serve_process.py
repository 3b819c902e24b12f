"""Helpers of the ``flexirob serve`` benchmarks (``bench_restart.py``, ``bench_shutdown.py``): free
ports, the server as a subprocess timed until it is ready, idle keep-alive connections, the
process's CPU seconds. Not a benchmark itself."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
import urllib.request
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CLOCK_TICKS = os.sysconf("SC_CLK_TCK")


def free_port() -> int:
    """A port with its successor free too (viser's, and the tablet page's on the next one)."""
    for _ in range(100):
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            port = s.getsockname()[1]
        if port >= 65535:
            continue
        with socket.socket() as s2:
            try:
                s2.bind(("127.0.0.1", port + 1))
            except OSError:
                continue
        return port
    raise RuntimeError("no two free consecutive ports")


def cpu_seconds(pid: int) -> float:
    """User + system CPU seconds of process ``pid`` so far (its threads included; Linux /proc)."""
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLOCK_TICKS  # utime, stime


def answers(url: str) -> bool:
    """True if ``url`` answers HTTP 200 within a second."""
    try:
        with urllib.request.urlopen(url, timeout=1.0) as r:
            return r.status == 200
    except OSError:
        return False


@dataclass
class Served:
    """A running ``flexirob serve`` and how long it took to start."""

    proc: subprocess.Popen
    port: int
    ready_s: float  # spawn → "flexirob serve: ready" printed
    answers_s: float  # spawn → both ports answer HTTP 200
    cpu_ready_s: float  # CPU seconds the process had used when it printed "ready"
    lines: list[str] = field(default_factory=list)  # what it printed up to "ready"

    def wait(self, timeout: float = 60.0) -> tuple[float, int, str]:
        """Seconds until it exits (from now), its exit code, and the rest of its output."""
        t0 = time.perf_counter()
        try:
            out, _ = self.proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            out, _ = self.proc.communicate()
            return float("inf"), self.proc.returncode, out
        return time.perf_counter() - t0, self.proc.returncode, out


def serve(sessions: Path, port: int | None = None, extra: tuple[str, ...] = (), timeout: float = 120.0) -> Served:
    """Start ``flexirob serve --light`` on ``sessions`` (free ports unless ``port``) and wait until it is
    ready and both its ports answer."""
    port = free_port() if port is None else port
    cmd = [sys.executable, "-m", "app", "serve", "--port", str(port), "--sessions", str(sessions), "--light", *extra]
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines: list[str] = []
    assert proc.stdout is not None
    ready = cpu = None
    for line in proc.stdout:
        lines.append(line.rstrip())
        if "flexirob serve: ready" in line:
            ready = time.perf_counter() - t0
            cpu = cpu_seconds(proc.pid)
            break
    if ready is None or cpu is None:
        proc.wait()
        raise RuntimeError("flexirob serve ended before it was ready:\n" + "\n".join(lines))
    while not (answers(f"http://127.0.0.1:{port + 1}/api/status") and answers(f"http://127.0.0.1:{port}/")):
        if time.perf_counter() - t0 > timeout:
            proc.kill()
            raise RuntimeError("flexirob serve did not answer on its ports")
        time.sleep(0.02)
    return Served(proc, port, ready, time.perf_counter() - t0, cpu, lines)


def idle_keepalive(port: int, path: str = "/") -> socket.socket:
    """A connection to 127.0.0.1:``port`` that sent one HTTP/1.1 keep-alive request, read the start
    of its answer and now stays open, idle (as a browser keeps one)."""
    s = socket.create_connection(("127.0.0.1", port), timeout=5.0)
    s.sendall(f"GET {path} HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nConnection: keep-alive\r\n\r\n".encode())
    s.recv(1024)
    return s
