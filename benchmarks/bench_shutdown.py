"""How long ``flexirob serve`` takes to exit on SIGTERM and on Ctrl-C (SIGINT), with and without idle
connections open (the README promises < 2 s).

    python benchmarks/bench_shutdown.py [--runs 3] [--tab]

For each signal and each condition the server is started as a subprocess on free ports with a
temporary sessions folder (``benchmarks/serve_process.py``), then the connections are opened,
the signal is sent and the seconds until the process has exited are printed, with its exit code
and whether it said "stopped (session saved)". Conditions:

* ``none`` — nothing connected;
* ``keep-alive`` — three idle HTTP/1.1 keep-alive connections on each port (the viser port and
  the tablet page's): each sent one ``GET /`` with ``Connection: keep-alive``, read the start of
  the answer and stays open;
* ``keep-alive + bare`` — the same plus three connections on each port that sent nothing (a
  browser's speculative pre-connections);
* ``websocket`` — a viser websocket client connected (the handshake a tab does) and idle;
* ``tab`` (``--tab``) — a headless Chromium tab on the 3D view (Playwright, ``/usr/bin/chromium``).
"""

from __future__ import annotations

import argparse
import os
import signal
import socket
import statistics
import sys
import tempfile
import time
from contextlib import ExitStack
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from serve_process import idle_keepalive, serve


def bare(port: int) -> socket.socket:
    return socket.create_connection(("127.0.0.1", port), timeout=5.0)


def viser_websocket(stack: ExitStack, port: int) -> None:
    """An idle viser client: the websocket handshake with viser's subprotocol, nothing read after."""
    import viser
    from websockets.sync.client import connect

    proto = f"viser-v{viser.__version__}"
    ws = connect(f"ws://127.0.0.1:{port}", subprotocols=[proto], open_timeout=10)  # type: ignore[list-item]
    stack.callback(ws.close)


def run_once(condition: str, sig: signal.Signals, folder: Path, browser=None) -> tuple[float, int, bool]:
    served = serve(folder)
    port = served.port
    with ExitStack() as stack:
        if condition.startswith("keep-alive"):
            for p in (port, port + 1):
                for _ in range(3):
                    stack.enter_context(idle_keepalive(p))
        if condition == "keep-alive + bare":
            for p in (port, port + 1):
                for _ in range(3):
                    stack.enter_context(bare(p))
        if condition == "websocket":
            viser_websocket(stack, port)
        if condition == "tab":
            page = browser.new_context(viewport={"width": 1280, "height": 860}).new_page()
            stack.callback(page.context.close)
            page.goto(f"http://127.0.0.1:{port}/")
            page.wait_for_selector("canvas", timeout=30_000)
        time.sleep(3.0)  # the connections settle, the simulation and the render loop run
        t0 = time.perf_counter()
        served.proc.send_signal(sig)
        waited, code, out = served.wait()
        seconds = time.perf_counter() - t0 if waited != float("inf") else waited
    return seconds, code, "stopped (session saved)" in out


def main() -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--runs", type=int, default=3, help="runs of each signal and condition (default 3)")
    ap.add_argument("--tab", action="store_true", help="also with a headless Chromium tab open (Playwright)")
    args = ap.parse_args()
    conditions = ["none", "keep-alive", "keep-alive + bare", "websocket"] + (["tab"] if args.tab else [])
    results: dict[tuple[str, str], list[float]] = {}
    with ExitStack() as outer, tempfile.TemporaryDirectory(prefix="flexirob-bench-shutdown-") as tmp:
        browser = None
        if args.tab:
            from playwright.sync_api import sync_playwright

            pw = outer.enter_context(sync_playwright())
            browser = pw.chromium.launch(executable_path="/usr/bin/chromium", args=["--no-sandbox"])
            outer.callback(browser.close)
        k = 0
        for run in range(args.runs):
            for sig in (signal.SIGTERM, signal.SIGINT):
                for condition in conditions:
                    k += 1
                    seconds, code, saved = run_once(condition, sig, Path(tmp) / f"sessions-{k}", browser)
                    results.setdefault((sig.name, condition), []).append(seconds)
                    print(
                        f"  run {run + 1} {sig.name:7s} {condition:18s} exit after {seconds:5.2f} s, "
                        f"code {code}, {'session saved' if saved else 'NOT SAVED'}",
                        flush=True,
                    )
    print(f"load average {os.getloadavg()[0]:.1f}; median / max seconds to exit:")
    for (sig_name, condition), secs in results.items():
        print(f"  {sig_name:7s} {condition:18s} {statistics.median(secs):5.2f} / {max(secs):5.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
