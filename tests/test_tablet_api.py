"""The drawing pad's HTTP API (app/tablet.py) against a real TeachingApp (a recovered trained
session of scene A): one set of drawing settings, bounded requests (size while streaming,
points, path length, non-finite numbers, deep JSON, absurd speeds), refused requests leave
nothing behind, and a burst of hostile and valid requests keeps memory bounded."""

from __future__ import annotations

import json
import shutil
import socket
import threading
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
from starlette.testclient import TestClient

from app.drawing import MAX_STROKE_POINTS, SPEED_MAX, SPEED_MIN
from app.path_lines import CONTACT, executed_lines
from app.server import _port_free
from app.tablet import MAX_BODY_BYTES, TabletServer, make_tablet_app
from app.teaching_app import TeachingApp
from tests.browser.helpers import TRAINED_A


@pytest.fixture(scope="module")
def teaching(tmp_path_factory):
    sessions = tmp_path_factory.mktemp("api") / "sessions"
    sessions.mkdir()
    shutil.copy(TRAINED_A, sessions / "last.flexirob")
    app = TeachingApp("A", sessions_dir=sessions).start()
    assert app.learner is not None
    yield app
    app.close()


@pytest.fixture(scope="module")
def client(teaching):
    with TestClient(make_tablet_app(teaching)) as c:
        yield c


def _uv(client, pts_ab):
    w = client.get("/api/scene").json()["window"]
    return [[(a - w[0]) / (w[1] - w[0]), (b - w[2]) / (w[3] - w[2])] for a, b in pts_ab]


def _wait_idle(app, timeout=60.0):
    deadline = time.monotonic() + timeout
    while app.snapshot().executing:
        assert time.monotonic() < deadline, "execution did not end"
        time.sleep(0.1)


def test_scene_and_settings_are_one_source_of_truth(client):
    s = client.get("/api/settings").json()
    assert s["limits"]["speed"] == [SPEED_MIN, SPEED_MAX]
    lo, hi = s["limits"]["offset"]["horizontal"]
    r = client.post("/api/settings", json={"plane": "horizontal", "offset": round((lo + hi) / 2, 3), "speed": 0.2})
    assert r.status_code == 200 and r.json()["version"] > s["version"]
    # Every reader sees the same (the panel reads the same object).
    assert client.get("/api/pad").json()["settings"]["plane"] == "horizontal"
    scene = client.get("/api/scene").json()
    assert scene["settings"]["offset"] == pytest.approx((lo + hi) / 2, abs=1e-3)
    assert {a["name"] for a in scene["areas"]} == {"left", "right", "interpolation"}
    r = client.post("/api/settings", json={"plane": "vertical", "offset": 0.395, "speed": 0.3})
    assert r.status_code == 200


@pytest.mark.parametrize(
    "body, status, words",
    [
        ({"speed": 1e9}, 400, "speed must be between"),
        ({"speed": -0.1}, 400, "speed must be between"),
        ({"speed": "fast"}, 400, "speed must be a number"),
        ({"speed": True}, 400, "speed must be a number"),
        ({"plane": "diagonal"}, 400, "unknown drawing plane"),
        ({"offset": 5.0}, 400, "offset of the vertical plane must be between"),
        ({"colour": "red"}, 400, "unknown setting"),
    ],
)
def test_bad_settings_are_refused_and_change_nothing(client, body, status, words):
    before = client.get("/api/settings").json()
    r = client.post("/api/settings", json=body)
    assert r.status_code == status and words in r.json()["error"]
    assert client.get("/api/settings").json() == before


def _raw(points_text: str) -> bytes:
    return ('{"points": ' + points_text + "}").encode()


@pytest.mark.parametrize(
    "body, words",
    [
        (_raw("[[0.1, Infinity], [0.2, 0.2]]"), "non-finite number Infinity"),
        (_raw("[[0.1, NaN], [0.2, 0.2]]"), "non-finite number NaN"),
        (_raw("[[0.1, 1e999], [0.2, 0.2]]"), "out of range"),
        (_raw("[[0.1, -1e999], [0.2, 0.2]]"), "out of range"),
        (_raw("[[1.5, 0.5], [0.2, 0.2]]"), "outside the pad"),
        (_raw("[[-0.01, 0.5], [0.2, 0.2]]"), "outside the pad"),
        (_raw('[["0.1", 0.5], [0.2, 0.2]]'), "non-number coordinate"),
        (_raw("[[true, 0.5], [0.2, 0.2]]"), "non-number coordinate"),
        (_raw("[[0.1, 0.5, 0.3], [0.2, 0.2]]"), "[u, v] pair"),
        (_raw("[[0.1, 0.5]]"), "2 to"),
        (_raw("[[0.1, " + "9" * 5000 + "], [0.2, 0.2]]"), "not JSON"),
        (b"[" * 100_000 + b"]" * 100_000, "nested deeper"),
        (_raw("[" * 50 + "]" * 50), "nested deeper"),
        (b"this is not json", "not JSON"),
        (b"[1, 2]", "JSON object"),
        (b"{}", "missing field 'points'"),
    ],
)
@pytest.mark.parametrize("endpoint", ["/api/stroke", "/api/preview"])
def test_bad_strokes_get_400_and_leave_nothing(client, teaching, endpoint, body, words):
    n = len(teaching.trajectories)
    r = client.post(endpoint, content=body, headers={"Content-Type": "application/json"})
    assert r.status_code == 400, r.text
    assert words in r.json()["error"]
    assert len(teaching.trajectories) == n


def test_too_many_points_and_too_long_a_path_are_refused(client, teaching):
    n = len(teaching.trajectories)
    many = [[0.5, 0.5 + 0.1 * (k % 2)] for k in range(MAX_STROKE_POINTS + 1)]
    r = client.post("/api/stroke", json={"points": many})
    assert r.status_code == 400 and f"2 to {MAX_STROKE_POINTS} points" in r.json()["error"]
    # A zig-zag across the pad within the point cap: hundreds of metres of path, refused
    # before anything is resampled.
    zig = [[0.05 + 0.9 * (k % 2), 0.5] for k in range(MAX_STROKE_POINTS)]
    r = client.post("/api/preview", json={"points": zig})
    assert r.status_code == 400 and "m long; at most" in r.json()["error"]
    assert len(teaching.trajectories) == n


def test_declared_oversize_body_is_refused_before_reading(client):
    r = client.post("/api/stroke", content=b"x" * (MAX_BODY_BYTES + 1), headers={"Content-Type": "application/json"})
    assert r.status_code == 413


def test_stale_settings_and_busy_robot_are_409_and_not_trajectories(client, teaching):
    _wait_idle(teaching)
    s = client.get("/api/settings").json()
    pts = _uv(client, [(-0.10 + 0.2 * k / 10, 0.50) for k in range(11)])
    r = client.post("/api/stroke", json={"points": pts, "settings_version": s["version"] - 1})
    assert r.status_code == 409 and "settings changed" in r.json()["error"]
    n = len(teaching.trajectories)
    r = client.post("/api/preview", json={"points": pts})
    assert r.status_code == 200 and r.json()["executable"]
    r = client.post("/api/stroke", json={"points": pts, "settings_version": s["version"]})
    assert r.status_code == 200, r.text
    r2 = client.post("/api/stroke", json={"points": pts})
    assert r2.status_code == 409 and "already being executed" in r2.json()["error"]
    assert len(teaching.trajectories) == n + 1  # the refused one is not a trajectory
    _wait_idle(teaching)
    t = client.get("/api/pad").json()["trajectory"]
    assert t["id"] == r.json()["id"] and t["done"] and t["completed"]
    assert t["predicted_colliding_fraction"] == 0.0 and t["actual_colliding_fraction"] == 0.0
    assert len(t["trail"]) == t["cycles"] > 10


@pytest.mark.parametrize(
    "field, value, words",
    [
        ("speed", "fast", "field 'speed' must be a number, got a string"),
        ("speed", None, "field 'speed' must be a number, got null"),
        ("speed", True, "field 'speed' must be a number, got a boolean"),
        ("offset", [0.3], "field 'offset' must be a number, got a list"),
        ("plane", 3, "field 'plane' must be a string, got an integer"),
        ("plane", None, "field 'plane' must be a string, got null"),
        ("settings_version", "7", "field 'settings_version' must be an integer, got a string"),
        ("settings_version", 1.5, "field 'settings_version' must be an integer, got a number"),
    ],
)
@pytest.mark.parametrize("endpoint", ["/api/stroke", "/api/preview"])
def test_a_field_of_the_wrong_type_is_400_naming_it_not_409(client, teaching, endpoint, field, value, words):
    """Issue 27: a malformed stroke is a bad request (400, the field named), not a settings
    change (409 "draw again"); nothing is kept."""
    _wait_idle(teaching)
    n = len(teaching.trajectories)
    pts = _uv(client, [(-0.10 + 0.2 * k / 10, 0.50) for k in range(11)])
    r = client.post(endpoint, json={"points": pts, field: value})
    assert r.status_code == 400, r.text
    assert words in r.json()["error"] and "settings changed" not in r.json()["error"]
    assert len(teaching.trajectories) == n


def test_only_a_real_settings_change_is_409(client, teaching):
    _wait_idle(teaching)
    s = client.get("/api/settings").json()
    pts = _uv(client, [(-0.10 + 0.2 * k / 10, 0.50) for k in range(11)])
    other = SPEED_MIN if s["speed"] != SPEED_MIN else SPEED_MAX
    for change in ({"speed": other}, {"plane": "horizontal" if s["plane"] != "horizontal" else "vertical"}):
        r = client.post("/api/preview", json={"points": pts, **change})
        assert r.status_code == 409 and "settings changed" in r.json()["error"], (change, r.text)
    r = client.post("/api/preview", json={"points": pts, "speed": s["speed"], "settings_version": s["version"]})
    assert r.status_code == 200, r.text


def _rss_mb() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    raise RuntimeError("no VmRSS")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _stream_body(port: int, path: str, total: int, chunk: int = 64 * 1024) -> tuple[int, int]:
    """POST a chunked body of ``total`` bytes lazily; return (status, bytes sent when the
    server answered)."""
    s = socket.create_connection(("127.0.0.1", port), timeout=10)
    s.sendall(
        f"POST {path} HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nTransfer-Encoding: chunked\r\n\r\n".encode()
    )
    sent, block = 0, b"[" * chunk
    try:
        while sent < total:
            s.settimeout(0.0)
            try:
                head = s.recv(64)
                if head:
                    return int(head.split()[1]), sent
            except BlockingIOError:
                pass
            s.settimeout(10)
            s.sendall(f"{chunk:x}\r\n".encode() + block + b"\r\n")
            sent += chunk
        s.sendall(b"0\r\n\r\n")
        s.settimeout(10)
        return int(s.recv(64).split()[1]), sent
    except (BrokenPipeError, ConnectionResetError):
        return 413, sent  # the server hung up on the body (after answering)
    finally:
        s.close()


@pytest.mark.slow
def test_burst_of_hostile_and_valid_requests_keeps_memory_bounded(teaching):
    """20 streamed 8 MB bodies, 20 zig-zag strokes of 5 000 points, 10 deep and 10 non-finite
    bodies, all at once with valid previews: the process grows < 150 MB and a valid stroke
    executes afterwards."""
    import urllib.error
    import urllib.request

    port = _free_port()
    srv = TabletServer(teaching, "127.0.0.1", port).start()
    base = f"http://127.0.0.1:{port}"

    def post(path, data: bytes) -> int:
        req = urllib.request.Request(base + path, data=data, headers={"Content-Type": "application/json"})
        try:
            with urllib.request.urlopen(req, timeout=60) as r:
                return r.status
        except urllib.error.HTTPError as e:
            return e.code

    try:
        _wait_idle(teaching)
        w = json.load(urllib.request.urlopen(base + "/api/scene"))["window"]
        valid = [[(a - w[0]) / (w[1] - w[0]), (0.5 - w[2]) / (w[3] - w[2])] for a in np.linspace(-0.1, 0.1, 9)]
        zig = json.dumps({"points": [[0.05 + 0.9 * (k % 2), 0.2 + 0.6 * (k % 3) / 2] for k in range(5000)]}).encode()
        deep = b"[" * 100_000 + b"]" * 100_000
        inf = b'{"points": [[0.1, Infinity], [0.3, 0.3]]}'
        jobs = (
            [lambda: _stream_body(port, "/api/stroke", 8 * 2**20)[0]] * 20
            + [lambda: post("/api/stroke", zig)] * 20
            + [lambda: post("/api/preview", deep)] * 10
            + [lambda: post("/api/stroke", inf)] * 10
            + [lambda: post("/api/preview", json.dumps({"points": valid}).encode())] * 2
        )
        n = len(teaching.trajectories)
        rss0 = _rss_mb()
        with ThreadPoolExecutor(16) as pool:
            codes = list(pool.map(lambda f: f(), jobs))
        growth = _rss_mb() - rss0
        assert codes[:20] == [413] * 20 and set(codes[20:60]) == {400} and codes[60:] == [200, 200], codes
        assert growth < 150.0, f"RSS grew by {growth:.0f} MB"
        assert len(teaching.trajectories) == n
        # Still serving: a valid stroke executes to the end.
        assert post("/api/stroke", json.dumps({"points": valid}).encode()) == 200
        _wait_idle(teaching)
        assert teaching.trajectories[-1].result.completed
        print(f"burst: RSS growth {growth:.1f} MB")
    finally:
        srv.stop()


def test_oversize_body_is_refused_while_it_streams(teaching):
    port = _free_port()
    srv = TabletServer(teaching, "127.0.0.1", port).start()
    try:
        status, sent = _stream_body(port, "/api/stroke", 64 * 2**20)
        assert status == 413 and sent < 16 * 2**20, sent  # answered long before 64 MB were sent
    finally:
        srv.stop()


def test_port_check_ignores_time_wait_but_not_a_listener():
    # As the real servers (asyncio, uvicorn) do: their listener sets SO_REUSEADDR, and so do
    # the connections it accepts.
    listener = socket.socket()
    listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    listener.bind(("127.0.0.1", 0))
    listener.listen()
    port = listener.getsockname()[1]
    assert not _port_free("127.0.0.1", port)
    c = socket.create_connection(("127.0.0.1", port))
    conn, _ = listener.accept()
    conn.close()  # the server side closes first: its end of the connection stays in TIME_WAIT
    time.sleep(0.05)
    c.close()
    listener.close()
    time.sleep(0.05)
    with socket.socket() as plain, pytest.raises(OSError):
        plain.bind(("127.0.0.1", port))  # what the old check did: blocked by TIME_WAIT
    assert _port_free("127.0.0.1", port)


def test_trace_thread_stops_with_the_server(teaching):
    port = _free_port()
    srv = TabletServer(teaching, "127.0.0.1", port).start()
    srv.stop()
    assert not srv.thread.is_alive()
    assert not any(t.name == "flexirob-tablet" and t.is_alive() for t in threading.enumerate())


def test_pad_geometry_sections_silhouettes_and_reach():
    """app/drawing.py against scene B's numbers: a vertical plane through the ceiling box cuts
    it in a rectangle, a horizontal one cuts the post in its circle; off-plane obstacles keep
    their silhouette; the reach disc is the sphere's section; left (+y) is on the pad's left."""
    import math

    from app.drawing import REACH_MARGIN, DrawingSettings, scene_drawing
    from flexirob_core.cell.scene import LWR_REACH, load_scene, scene_path

    scene = load_scene(scene_path("B"))
    st = DrawingSettings(scene)
    st.update(plane="vertical", offset=0.35)
    d = scene_drawing(scene, st)
    ceiling = next(o for o in d["obstacles"] if o["name"] == "ceiling")
    sec = np.array(ceiling["section"])  # box centre (0.35, -0.25, 0.62), size (0.70, 0.90, 0.04)
    assert sec[:, 0].min() == pytest.approx(-0.20, abs=1e-3) and sec[:, 0].max() == pytest.approx(0.70, abs=1e-3)
    assert sec[:, 1].min() == pytest.approx(0.60, abs=1e-3) and sec[:, 1].max() == pytest.approx(0.64, abs=1e-3)
    post = next(o for o in d["obstacles"] if o["name"] == "post")  # at x = 0.30 ± 0.04: not cut
    assert post["section"] is None
    sil = np.array(post["silhouette"])
    assert sil[:, 0].mean() == pytest.approx(-0.30, abs=0.01)  # y = +0.30 (left) → a = −0.30
    a, b, r = d["reach"]
    assert (a, b) == pytest.approx((0.0, 0.3105)) and r == pytest.approx(
        math.sqrt((LWR_REACH - REACH_MARGIN) ** 2 - 0.35**2), abs=1e-6
    )
    st.update(plane="horizontal", offset=0.45)
    d = scene_drawing(scene, st)
    post = next(o for o in d["obstacles"] if o["name"] == "post")
    sec = np.array(post["section"])  # radius 0.04 round (x, y) = (0.30, 0.30) → (a, b) = (−0.30, 0.30)
    assert np.linalg.norm(sec - [-0.30, 0.30], axis=1) == pytest.approx(0.04, abs=2e-3)
    assert next(o for o in d["obstacles"] if o["name"] == "ceiling")["section"] is None  # z 0.60–0.64
    left = next(x for x in d["areas"] if x["name"] == "left")
    assert np.array(left["silhouette"])[:, 0].max() < 0  # the robot's left is the pad's left


def test_a_path_joined_across_two_depths_runs_through_both(client, teaching):
    """Strokes drawn at two offsets of the vertical plane make one 3D path (plane by plane)."""
    s = client.get("/api/settings").json()
    w = client.get("/api/scene").json()["window"]

    def uv(a, b):
        return [(a - w[0]) / (w[1] - w[0]), (b - w[2]) / (w[3] - w[2])]

    segs = [
        {"plane": "vertical", "offset": 0.36, "points": [uv(-0.15, 0.5), uv(0.0, 0.5)]},
        {"plane": "vertical", "offset": 0.44, "points": [uv(0.0, 0.5), uv(0.15, 0.5)]},
    ]
    r = client.post("/api/preview", json={"segments": segs})
    assert r.status_code == 200, r.text
    n = len(teaching.trajectories)
    bad = [{**segs[0], "offset": 2.0}]
    r = client.post("/api/preview", json={"segments": bad})
    assert r.status_code == 400 and "segment 0: offset" in r.json()["error"]
    r = client.post("/api/stroke", json={"segments": [{**segs[0], "plane": "diagonal"}]})
    assert r.status_code == 400 and "unknown drawing plane" in r.json()["error"]
    _wait_idle(teaching)
    r = client.post("/api/stroke", json={"segments": segs})
    assert r.status_code == 200, r.text
    rec = teaching.trajectories[-1]
    assert len(teaching.trajectories) == n + 1
    xs = rec.planned[:, 0]  # the planned path visits both depths (x = 0.36 m, then 0.44 m)
    assert np.any(np.abs(xs - 0.36) < 1e-6) and np.any(np.abs(xs - 0.44) < 1e-6)
    _wait_idle(teaching)
    assert s["version"] == client.get("/api/settings").json()["version"]  # settings untouched


def test_contact_on_the_approach_is_reported_as_the_approachs(client, teaching):
    """Issue 23, item 6: the approach from the hand runs the arm into crate_left, the stroke drawn
    after it is clear. The preview judges the two stretches apart, the executed run's contact is
    on the approach, and only the stretches that touched are red — the pad's hits and the 3D
    lines alike. "On the approach" is checked against the path's geometry: it descends from the
    hand (z 0.378 m) to the stroke's start (z 0.286 m), the stroke climbs from there."""
    _wait_idle(teaching)
    before = client.get("/api/settings").json()
    client.post("/api/settings", json={"plane": "vertical", "offset": 0.40, "speed": 0.1})
    try:
        first = _uv(client, [(-0.371 + 0.002 * k, 0.378) for k in range(3)])  # (a, b) = (−y, z)
        assert client.post("/api/stroke", json={"points": first}).status_code == 200
        _wait_idle(teaching)
        stroke = _uv(client, [(0.059, 0.286 + 0.08 * k / 16) for k in range(17)])
        j = client.post("/api/preview", json={"points": stroke}).json()
        assert j["executable"] and j["approach"] == 1, j
        approach, drawn = j["stretches"]
        assert (approach["kind"], approach["segments"], drawn["kind"]) == ("approach", [0, 1], "stroke")
        assert approach["colliding"] and any(p.endswith("|crate_left") for p in approach["collision_pairs"])
        assert not drawn["colliding"] and drawn["colliding_fraction"] == 0.0
        assert approach["colliding_fraction"] == pytest.approx(j["colliding_fraction"]) and j["colliding_fraction"] > 0
        assert j["colliding"][0] == 1 and not any(j["colliding"][1:])

        r = client.post("/api/stroke", json={"points": stroke})
        assert r.status_code == 200, r.text
        _wait_idle(teaching)
        t = client.get("/api/pad").json()["trajectory"]
        assert t["id"] == r.json()["id"] and t["done"] and t["completed"], t["stop_reason"]
        assert t["predicted_stretches"]["stroke"] == 0.0 and t["predicted_stretches"]["approach"] > 0
        result = teaching.trajectories[-1].result
        flags = np.array(result.cycle_colliding)
        on_approach = np.arange(len(flags)) < np.argmin(np.array(result.x_target)[:, 2])
        assert flags.any() and not flags[~on_approach].any(), "the executed contact is on the approach"
        assert t["actual_stretches"]["approach"] == pytest.approx(flags.sum() / len(flags))
        assert t["actual_stretches"]["stroke"] == 0.0

        # Red where it touched, and only there: the pad's hits (it draws points i0 − 1 … i1 of
        # each range red) and the 3D view's segments are the same, and far from the whole path.
        pad_red = np.zeros(len(flags) - 1, bool)
        for i0, i1 in t["hits"]:
            assert flags[i0:i1].all() and (i0 == 0 or not flags[i0 - 1]) and (i1 == len(flags) or not flags[i1])
            pad_red[max(0, i0 - 1) : i1] = True
        view = teaching.snapshot().trajectory
        _, colors = executed_lines(view.executed, view.colliding)
        red_3d = np.all(colors[:, 0] == CONTACT, axis=1)
        assert np.array_equal(red_3d, pad_red)
        assert 0 < red_3d.sum() < 0.5 * len(red_3d)
    finally:
        client.post("/api/settings", json={k: before[k] for k in ("plane", "offset", "speed")})
