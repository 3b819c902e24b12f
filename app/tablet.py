"""The drawing pad's HTTP endpoint: a small Starlette app on its own localhost port (SPEC §12).

viser's HTTP server serves only its own client, so the pad lives here (JSON formats:
``docs/drawing-pad.md``):

* ``GET /`` — ``static/tablet.html`` (+ ``/static/…``);
* ``GET /api/status`` — the app's full JSON status (unchanged contract);
* ``GET /api/scene`` — what the pad draws for the current plane and offset (:func:`app.drawing.scene_drawing`);
* ``GET|POST /api/settings`` — the one set of drawing settings (plane, offset, speed);
* ``GET /api/pad?since=K`` — the pad's live state: hand, mode, the executing trajectory's trail
  (from its K-th cycle) and colliding stretches, the last result with predicted vs actual
  contact, split into the approach from the hand and the stroke;
* ``POST /api/preview`` — ``{"points": [[u, v], …]}``: the kinematic preview of that stroke, the
  approach from the hand judged as a stretch of its own;
* ``POST /api/stroke`` — ``{"points": …, "settings_version": N}``: execute it;
* ``POST /api/stop`` — stop the execution.

Every request body is bounded: ``MAX_BODY_BYTES`` counted while it streams in (413 before it is
read whole), JSON nested deeper than ``MAX_JSON_DEPTH`` or holding NaN/Infinity is refused with
400, and so are points outside the pad (never clipped), too many points or too long a path
(the bounds of :mod:`app.drawing`). Nothing of a refused request is kept.
"""

from __future__ import annotations

import json
import math
import sys
import threading
import time
import uuid
from collections.abc import Callable
from pathlib import Path

import numpy as np
import uvicorn
from starlette.applications import Starlette
from starlette.concurrency import run_in_threadpool
from starlette.requests import ClientDisconnect, Request
from starlette.responses import FileResponse, JSONResponse, Response
from starlette.routing import Mount, Route
from starlette.staticfiles import StaticFiles

from flexirob_core.errors import FlexirobError
from flexirob_core.execution.preview import on_approach

from .drawing import (
    DrawingSettings,
    PreviewService,
    parse_points,
    parse_segments,
    scene_drawing,
    stroke_task_path,
    world_task_path,
)
from .path_lines import colliding_ranges

STATIC_DIR = Path(__file__).resolve().parents[1] / "static"
MAX_BODY_BYTES = 512 * 1024  # a 5 000-point stroke is ≈ 200 kB of JSON
MAX_JSON_DEPTH = 8  # {"points": [[u, v]]} is 3 deep
NO_STORE = {"Cache-Control": "no-store"}


class BadRequest(Exception):
    def __init__(self, status: int, message: str) -> None:
        super().__init__(message)
        self.status = status


def _refuse_constant(name: str) -> float:
    raise BadRequest(400, f"non-finite number {name} in the request")


def _finite_float(text: str) -> float:
    x = float(text)
    if not math.isfinite(x):
        raise BadRequest(400, f"number {text[:20]} is out of range")
    return x


def _depth(text: bytes) -> int:
    """Deepest bracket nesting of a JSON text (brackets inside strings are not counted)."""
    raw = np.frombuffer(text, dtype=np.uint8)
    steps = (raw == 0x5B).astype(np.int32) + (raw == 0x7B) - (raw == 0x5D) - (raw == 0x7D)
    if not len(raw) or int(np.cumsum(steps).max()) <= MAX_JSON_DEPTH:
        return 0 if not len(raw) else int(np.cumsum(steps).max())  # an upper bound, within the limit
    depth = best = 0
    in_str = esc = False
    for ch in text:
        if in_str:
            if esc:
                esc = False
            elif ch == 0x5C:  # backslash
                esc = True
            elif ch == 0x22:
                in_str = False
        elif ch == 0x22:
            in_str = True
        elif ch in (0x5B, 0x7B):
            depth += 1
            if depth > best:
                best = depth
                if best > MAX_JSON_DEPTH:
                    return best
        elif ch in (0x5D, 0x7D):
            depth -= 1
    return best


async def read_json(request: Request) -> dict:
    """The request's JSON object, bounded (module docstring); raise :class:`BadRequest`."""
    declared = request.headers.get("content-length")
    if declared is not None and declared.isdigit() and int(declared) > MAX_BODY_BYTES:
        raise BadRequest(413, f"the request is larger than {MAX_BODY_BYTES // 1024} kB")
    chunks, size = [], 0
    try:
        async for chunk in request.stream():
            size += len(chunk)
            if size > MAX_BODY_BYTES:
                raise BadRequest(413, f"the request is larger than {MAX_BODY_BYTES // 1024} kB")
            chunks.append(chunk)
    except ClientDisconnect:
        raise BadRequest(400, "the request body was cut off") from None
    body = b"".join(chunks)
    del chunks
    if _depth(body) > MAX_JSON_DEPTH:
        raise BadRequest(400, f"the request's JSON is nested deeper than {MAX_JSON_DEPTH} levels")
    try:
        data = json.loads(body, parse_constant=_refuse_constant, parse_float=_finite_float)
    except (ValueError, UnicodeDecodeError):  # JSONDecodeError, or an integer of > 4300 digits
        raise BadRequest(400, "the request body is not JSON") from None
    except RecursionError:
        raise BadRequest(400, "the request's JSON is nested too deeply") from None
    if not isinstance(data, dict):
        raise BadRequest(400, "the request body must be a JSON object")
    for k, v in data.items():
        if isinstance(v, int) and not isinstance(v, bool) and abs(v) > 1e15:
            raise BadRequest(400, f"{k} is out of range")
    return data


#: The optional fields of a stroke or preview request beside its points / segments, and their JSON types.
STROKE_FIELDS: dict[str, str] = {
    "settings_version": "an integer",
    "plane": "a string",
    "speed": "a number",
    "offset": "a number",
}


def _json_type(v: object) -> str:
    if v is None:
        return "null"
    return {
        bool: "a boolean",
        int: "an integer",
        float: "a number",
        str: "a string",
        list: "a list",
        dict: "an object",
    }.get(type(v), type(v).__name__)


def check_stroke_fields(data: dict) -> None:
    """Raise BadRequest(400) naming the first of :data:`STROKE_FIELDS` whose value has the wrong
    JSON type (null included): such a stroke is malformed, not drawn under other settings."""
    for field, want in STROKE_FIELDS.items():
        if field not in data:
            continue
        v = data[field]
        if want == "a string":
            ok = isinstance(v, str)
        elif want == "an integer":
            ok = isinstance(v, int) and not isinstance(v, bool)
        else:
            ok = isinstance(v, int | float) and not isinstance(v, bool)
        if not ok:
            shown = json.dumps(v)[:40] if isinstance(v, str | int | float) else ""
            raise BadRequest(400, f"bad stroke: field {field!r} must be {want}, got {_json_type(v)} {shown}".rstrip())


def _error(status: int, message: str) -> JSONResponse:
    return JSONResponse({"ok": False, "error": message}, status_code=status, headers=NO_STORE)


class LiveTrace:
    """The trajectories as the pad knows them: each gets an id, and remembers the path it runs,
    its approach (leading segments from the hand) and the preview's prediction. Keeps the last 20.
    Their colliding stretches come from the executor's per-cycle contact flags."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._records: list[dict] = []
        self._next = 1

    def entry(self, record) -> dict:
        with self._lock:
            for e in self._records:
                if e["record"] is record:
                    return e
            e = {"id": self._next, "record": record, "predicted": None, "path": None, "approach": 0}
            self._next += 1
            self._records = [*self._records[-19:], e]
            return e


def stretch_shares(flags, path, approach: int, cycle_s: float) -> dict[str, float] | None:
    """Contact time on the approach and on the stroke, each over all cycles of a run
    (``flags``: contact per cycle of ``cycle_s`` s); None without an approach or a path."""
    f = np.asarray(flags, bool).reshape(-1)
    if path is None or approach <= 0 or not len(f):
        return None
    on = on_approach(path, approach, np.arange(len(f)) * cycle_s)
    return {"approach": float(np.count_nonzero(f & on)) / len(f), "stroke": float(np.count_nonzero(f & ~on)) / len(f)}


PreviewShown = Callable[[np.ndarray | None, np.ndarray | None, np.ndarray | None, int], None]
"""(points (n, 3), colliding (n − 1,), unreachable (n − 1,), approach segments) of the latest
preview, or None, None, None, 0 when it is gone (executed): the server draws it in the 3D view."""


def make_tablet_app(app, settings: DrawingSettings | None = None, on_preview: PreviewShown | None = None) -> Starlette:
    """The Starlette app of the pad for the façade ``app`` (module docstring)."""

    def show(points, colliding, unreachable, approach: int = 0) -> None:
        if on_preview is None:
            return
        try:
            on_preview(points, colliding, unreachable, approach)
        except Exception as exc:  # the 3D view's drawing must not fail the pad's request
            print(f"flexirob serve: preview not drawn in 3D: {type(exc).__name__}: {exc}", file=sys.stderr)

    settings = settings or getattr(app, "drawing", None) or DrawingSettings()
    previews = PreviewService()
    trace = LiveTrace()
    boot = uuid.uuid4().hex[:12]  # a pad seeing a new one knows the server restarted

    def current_settings() -> DrawingSettings:
        settings.bind(app.scene)  # a new scene (switch, import) resets the offsets
        return settings

    async def index(request: Request):
        return FileResponse(STATIC_DIR / "tablet.html", headers=NO_STORE)

    async def favicon(request: Request):
        return Response(status_code=204)

    async def status(request: Request):
        return JSONResponse(await run_in_threadpool(app.status), headers=NO_STORE)

    async def scene(request: Request):
        def build():
            s = current_settings()
            return {**scene_drawing(s.scene, s), "server": boot}

        return JSONResponse(await run_in_threadpool(build), headers=NO_STORE)

    async def settings_endpoint(request: Request):
        if request.method == "GET":
            return JSONResponse({"ok": True, **current_settings().to_json()}, headers=NO_STORE)
        try:
            data = await read_json(request)
            unknown = set(data) - {"plane", "offset", "speed"}
            if unknown:
                raise BadRequest(400, f"unknown setting(s): {', '.join(sorted(unknown))[:80]}")
            new = current_settings().update(data.get("plane"), data.get("offset"), data.get("speed"))
        except BadRequest as exc:
            return _error(exc.status, str(exc))
        except FlexirobError as exc:
            return _error(400, str(exc))
        return JSONResponse({"ok": True, **new}, headers=NO_STORE)

    def planned(data: dict):
        """The stroke's path; BadRequest if it is not acceptable. ``segments`` (strokes each on
        its own plane and offset) or ``points`` (one stroke under the current settings).

        A field of the wrong type (or null) is a 400 naming the field; 409 is only for a stroke
        drawn under other drawing settings than the current ones."""
        check_stroke_fields(data)
        if "segments" in data:
            s = current_settings()
            snap = s.to_json()
            try:
                world = parse_segments(data["segments"], s)
                start = app.handle_position("hand")
                path = world_task_path(world, float(snap["speed"]), start)
            except FlexirobError as exc:
                raise BadRequest(400, f"bad stroke: {exc}") from None
            key = world.tobytes() + str(snap["speed"]).encode()
            return s, snap, path, key, int(np.linalg.norm(world[0] - start) > 1e-9)
        if "points" not in data:
            raise BadRequest(400, "bad stroke: missing field 'points'")
        try:
            uv = parse_points(data["points"])
        except FlexirobError as exc:
            raise BadRequest(400, f"bad stroke: {exc}") from None
        s = current_settings()
        snap = s.to_json()
        # The stroke was drawn under the pad's settings: if another pad changed them since,
        # executing it would put it elsewhere than it was drawn.
        version = data.get("settings_version")
        stale = version is not None and version != snap["version"]
        for field in ("plane", "speed", "offset"):
            if field in data and data[field] != snap[field]:
                stale = True
        if stale:
            raise BadRequest(
                409,
                f"the drawing settings changed (now the {snap['plane']} plane at {snap['offset']:.2f} m, "
                f"{snap['speed']:.2f} m/s): look at the pad and draw again",
            )
        plane = s.drawing_plane()
        start = app.handle_position("hand")  # the approach starts where the hand is (as execute_stroke)
        try:
            path = stroke_task_path(plane, uv, float(snap["speed"]), start)
        except FlexirobError as exc:
            raise BadRequest(400, f"bad stroke: {exc}") from None
        key = uv.tobytes() + str(snap["version"]).encode()
        approach = int(np.linalg.norm(plane.to_world(uv[:1])[0] - start) > 1e-9)
        return s, snap, path, key, approach

    async def preview(request: Request):
        try:
            data = await read_json(request)
            s, snap, path, key, approach = await run_in_threadpool(planned, data)
            res = await run_in_threadpool(previews.run, app, s.scene, path, key, approach)
        except BadRequest as exc:
            return _error(exc.status, str(exc))
        except FlexirobError as exc:
            return _error(409, str(exc))
        await run_in_threadpool(show, res.points, res.colliding, res.unreachable, res.approach)
        frame = s.frames[snap["plane"]]
        ab = frame.to_plane(res.points)
        return JSONResponse(
            {
                "ok": True,
                "settings_version": snap["version"],
                "points": np.round(ab[:, :2], 4).tolist(),
                "approach": approach,
                "colliding": res.colliding.astype(int).tolist(),
                "unreachable": res.unreachable.astype(int).tolist(),
                "colliding_fraction": res.colliding_fraction,
                "unreachable_fraction": res.unreachable_fraction,
                "collision_pairs": sorted(f"{a}|{b}" for a, b in res.collision_pairs),
                "stretches": [
                    {
                        "kind": st.kind,
                        "segments": list(st.segments),
                        "colliding": st.colliding,
                        "unreachable": st.unreachable,
                        "colliding_fraction": st.colliding_fraction,
                        "length_m": st.length,
                        "collision_pairs": sorted(f"{a}|{b}" for a, b in st.pairs),
                    }
                    for st in res.stretches
                ],
                "executable": res.executable,
                "out_of_reach": bool(res.out_of_reach is not None and res.out_of_reach.any()),
                "max_error_mm": round(1000 * res.max_error, 1),
                "abort_error_mm": round(1000 * res.abort_error, 1),
                "length_m": path.length,
                "duration_s": res.duration,
                "seconds": res.seconds,
            },
            headers=NO_STORE,
        )

    async def stroke(request: Request):
        try:
            data = await read_json(request)
            _, snap, path, key, approach = await run_in_threadpool(planned, data)
        except BadRequest as exc:
            return _error(exc.status, str(exc))
        # Refuse what the façade would refuse before it records anything (a refused stroke
        # is not a trajectory).
        if not app.trained:
            return _error(409, "train the network first (the robot needs a learned posture to execute)")
        if app.execution_trail(since=1 << 30).executing:
            return _error(409, "a trajectory is already being executed")
        planes = {(g.get("plane"), g.get("offset")) for g in data.get("segments", [])} or {
            (snap["plane"], snap["offset"])
        }
        label = (
            f"stroke on the {next(iter(planes))[0]} plane at {next(iter(planes))[1]:.2f} m"
            if len(planes) == 1
            else f"path drawn on {len(planes)} planes"
        )
        try:
            record = await run_in_threadpool(app.execute, path, label)
        except FlexirobError as exc:
            app.say(f"stroke not executed: {exc}")
            return _error(409, str(exc))
        await run_in_threadpool(show, None, None, None, 0)
        e = trace.entry(record)
        e["path"], e["approach"] = path, approach
        found = previews.find(key)
        e["predicted"] = None if found is None else found.colliding_fraction
        e["predicted_stretches"] = (
            None if found is None or not approach else {st.kind: st.colliding_fraction for st in found.stretches}
        )
        return JSONResponse(
            {"ok": True, "id": e["id"], "message": f"executing {label} ({path.length:.2f} m, {path.duration:.1f} s)"},
            headers=NO_STORE,
        )

    async def stop(request: Request):
        try:
            await run_in_threadpool(app.stop_execution)
        except FlexirobError as exc:
            return _error(409, str(exc))
        return JSONResponse({"ok": True}, headers=NO_STORE)

    keys: dict[str, tuple | None] = {"samples": None, "trajectory": None}

    def pad_state(since: int) -> dict:
        s = current_settings()
        snap = s.to_json()
        frame = s.frames[snap["plane"]]
        # The keys of the last snapshot: this one copies no sample points or trajectory lines.
        live = app.snapshot(samples_key=keys["samples"], trajectory_key=keys["trajectory"])
        if live.samples is not None:
            keys["samples"] = live.samples.key
        if live.trajectory is not None:
            keys["trajectory"] = live.trajectory.key
        hand = frame.to_plane(np.asarray(live.handles["hand"], float)[None, :])[0]
        tr = app.execution_trail(since=since)
        rec = tr.record
        traj = None
        if rec is not None:
            e = trace.entry(rec)
            done = rec.result is not None
            actual = actual_split = None
            if done and rec.result.cycles:
                actual = rec.result.collision_cycles / rec.result.cycles
                actual_split = stretch_shares(rec.result.cycle_colliding, e["path"], e["approach"], rec.result.cycle_s)
            pts = frame.to_plane(tr.trail) if len(tr.trail) else np.zeros((0, 3))
            traj = {
                "id": e["id"],
                "label": rec.label,
                "executing": tr.executing,
                "done": done,
                "trail_start": since,
                "cycles": tr.cycles,
                "trail": np.round(pts[:, :2], 4).tolist(),
                "hits": [list(h) for h in colliding_ranges(tr.cycle_colliding)],
                "completed": bool(rec.result.completed) if done else False,
                "stop_reason": rec.result.stop_reason if done else "",
                "error_mean_mm": _num(rec.result.error_mean_mm) if done else None,
                "collided": bool(rec.result.collided) if done else False,
                "predicted_colliding_fraction": e["predicted"],
                "actual_colliding_fraction": actual,
                "predicted_stretches": e.get("predicted_stretches"),
                "actual_stretches": actual_split,
            }
        return {
            "ok": True,
            "server": boot,
            "scene": s.scene.name,
            "settings": snap,
            "mode": live.mode,
            "trained": app.trained,
            "executing": live.executing,
            "hand": np.round(hand, 4).tolist(),
            "colliding": bool(live.colliding_links),
            "trajectory": traj,
            "messages": app.messages[-3:],
        }

    async def pad(request: Request):
        try:
            since = int(request.query_params.get("since", "0"))
        except ValueError:
            return _error(400, "since must be an integer")
        since = max(0, min(since, 1_000_000))
        return JSONResponse(await run_in_threadpool(pad_state, since), headers=NO_STORE)

    starlette = Starlette(
        routes=[
            Route("/", index),
            Route("/favicon.ico", favicon),
            Route("/api/status", status),
            Route("/api/scene", scene),
            Route("/api/settings", settings_endpoint, methods=["GET", "POST"]),
            Route("/api/pad", pad),
            Route("/api/preview", preview, methods=["POST"]),
            Route("/api/stroke", stroke, methods=["POST"]),
            Route("/api/stop", stop, methods=["POST"]),
            Mount("/static", StaticFiles(directory=STATIC_DIR), name="static"),
        ]
    )
    starlette.state.trace = trace
    starlette.state.settings = settings
    return starlette


def _num(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


class TabletServer:
    """uvicorn in a daemon thread."""

    def __init__(
        self,
        app,
        host: str,
        port: int,
        settings: DrawingSettings | None = None,
        on_preview: PreviewShown | None = None,
    ) -> None:
        self.asgi = make_tablet_app(app, settings, on_preview)
        config = uvicorn.Config(
            self.asgi,
            host=host,
            port=port,
            log_level="warning",
            access_log=False,
            lifespan="off",
            timeout_graceful_shutdown=1,
        )
        self.server = uvicorn.Server(config)
        self.thread = threading.Thread(target=self.server.run, name="flexirob-tablet", daemon=True)

    def start(self, timeout: float = 10.0) -> TabletServer:
        self.thread.start()
        deadline = time.monotonic() + timeout
        while not self.server.started:
            if not self.thread.is_alive() or time.monotonic() > deadline:
                raise FlexirobError("the tablet server could not start (is the port in use?)")
            time.sleep(0.02)
        return self

    def stop(self) -> None:
        self.server.should_exit = True
        self.thread.join(1.5)
