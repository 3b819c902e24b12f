"""How fast a long session exports to MCAP (and to a LeRobot folder): seconds and messages/s.

Makes a realistic long state stream without simulating it (a smooth random walk of the 7 joints
within their limits at 50 Hz, poses from our forward kinematics, a handle pulled a third of the
time, mode changes, a trajectory a minute and contacts now and then — what a browser session
records), wraps it in a session of scene A with two taught areas, and times the exports.

    python benchmarks/bench_export.py --minutes 13          # the 13-minute browser session of issue 26
    python benchmarks/bench_export.py --minutes 13 --lerobot
    git show 753db54:flexirob_core/persistence/export_mcap.py > /tmp/export_mcap_before.py
    python benchmarks/bench_export.py --minutes 13 --before /tmp/export_mcap_before.py   # ratio in one run

``--before FILE`` times another version of ``export_mcap.py`` (loaded from FILE) on the same
session, alternating with this one, and prints the ratio: on a shared machine only ratios
measured in one run compare.
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from flexirob_core.cell.scene import scene_path
from flexirob_core.persistence.session import Session
from flexirob_core.persistence.stream import StateStream, Trajectory, quaternion_xyzw
from flexirob_core.robot.model import LWR_SPEC, RobotModel
from flexirob_core.teaching.events import Event
from flexirob_core.teaching.recorder import AreaRecord


def long_session(minutes: float, rate_hz: float = 50.0, seed: int = 0) -> Session:
    """A session of scene A whose stream lasts ``minutes`` (module docstring)."""
    rng = np.random.default_rng(seed)
    robot = RobotModel(LWR_SPEC)
    n = int(round(minutes * 60.0 * rate_hz))
    t = np.arange(n) / rate_hz
    lo, hi = robot.q_min * 0.8, robot.q_max * 0.8
    steps = np.cumsum(rng.normal(0.0, 0.004, (n, 7)), axis=0)
    q = np.clip(robot.home + steps, lo, hi)
    dq = np.gradient(q, t, axis=0)
    hand_p, hand_o, elbow_p, elbow_o = (np.zeros((n, k)) for k in (3, 4, 3, 4))
    for i in range(n):
        poses = robot.link_poses(q[i])
        p, R = poses[LWR_SPEC.ee_frame]
        hand_p[i], hand_o[i] = p, quaternion_xyzw(R)
        p, R = poses[LWR_SPEC.elbow_frame]
        elbow_p[i], elbow_o[i] = p, quaternion_xyzw(R)
    force = np.zeros((n, 3, 3))
    pulled = (t % 9.0) < 3.0
    force[pulled, 0] = rng.normal(0.0, 8.0, (int(pulled.sum()), 3))
    mode = np.where(pulled, 1, np.where((t % 9.0) < 6.0, 2, 0)).astype(np.uint8)
    hit = np.flatnonzero((t % 40.0) < 0.6)
    trajectories = []
    for t0 in np.arange(20.0, t[-1] - 5.0, 60.0):
        i0, i1 = int(t0 * rate_hz), int((t0 + 4.0) * rate_hz)
        trajectories.append(
            Trajectory(
                float(t[i0]),
                float(t[i1]),
                hand_p[[i0, i1]].astype(np.float32),
                hand_p[i0:i1:1].astype(np.float32),
                completed=True,
                stop_reason="trajectory finished",
            )
        )
    events = [
        Event(float(t[i]), "mode", "holding", "gravity_compensation", "force 12.0 N > 8 N")
        for i in np.flatnonzero(np.diff(pulled.astype(int)) > 0)
    ]
    stream = StateStream(
        rate_hz=rate_hz,
        joint_names=tuple(f"lwr_a{k}" for k in range(1, 8)),
        handles=("hand", "elbow", "wrist"),
        modes=("holding", "gravity_compensation", "impedance", "executing"),
        columns={
            "t": t,
            "q": q.astype(np.float32),
            "dq": dq.astype(np.float32),
            "hand_position": hand_p.astype(np.float32),
            "hand_orientation": hand_o.astype(np.float32),
            "elbow_position": elbow_p.astype(np.float32),
            "elbow_orientation": elbow_o.astype(np.float32),
            "force": force.astype(np.float32),
            "mode": mode,
        },
        pair_names=(("lwr_link_4", "crate_right"),),
        collision_row=hit.astype(np.int32),
        collision_pair=np.zeros(len(hit), np.int32),
        events=events,
        trajectories=trajectories,
    )
    areas = []
    for k, name in enumerate(("left", "right")):
        start = int(n * (0.1 + 0.4 * k))  # each area a tenth of the stream, a sample every 0.1 s
        sel = slice(start, start + n // 10, 5)
        areas.append(
            AreaRecord(
                name=name,
                q_init=q[sel.start].copy(),
                t=t[sel].copy(),
                x=hand_p[sel].copy(),
                q=q[sel].copy(),
                dq=dq[sel].copy(),
                force=np.zeros((len(t[sel]), 3)),
            )
        )
    text = scene_path("A").read_text()
    return Session(
        scene_name="setup_A", scene_text=text, robot=LWR_SPEC.name, areas=areas, events=events, stream=stream
    )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--minutes", type=float, default=13.0)
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--lerobot", action="store_true", help="also time --to lerobot")
    ap.add_argument("--before", default=None, help="another export_mcap.py to compare with (its path)")
    args = ap.parse_args()
    from flexirob_core.persistence.export_mcap import export_mcap

    session = long_session(args.minutes)
    print(f"stream: {len(session.stream)} rows, {session.stream.duration / 60:.1f} min at 50 Hz")
    versions = [("this", export_mcap)]
    if args.before:
        spec = importlib.util.spec_from_file_location("export_mcap_before", args.before)
        assert spec is not None and spec.loader is not None
        mod = importlib.util.module_from_spec(spec)
        sys.modules["export_mcap_before"] = mod  # its dataclasses look their module up
        spec.loader.exec_module(mod)
        versions.insert(0, ("before", mod.export_mcap))
    times: dict[str, list[float]] = {name: [] for name, _ in versions}
    with tempfile.TemporaryDirectory() as d:
        for _ in range(args.repeat):
            for name, export in versions:
                t0 = time.perf_counter()
                report = export(session, Path(d) / f"{name}.mcap")
                dt = time.perf_counter() - t0
                times[name].append(dt)
                size = (Path(d) / f"{name}.mcap").stat().st_size
                print(
                    f"mcap ({name}): {dt:.2f} s, {report.messages} messages ({report.messages / dt:,.0f} msg/s), "
                    f"{size / 1e6:.1f} MB"
                )
        if args.before:
            ratio = min(times["before"]) / min(times["this"])
            print(f"speed-up (best before / best this): {ratio:.1f}x")
        if args.lerobot:
            from flexirob_core.persistence.export_lerobot import export_lerobot

            t0 = time.perf_counter()
            lr = export_lerobot(session, Path(d) / "lerobot")
            dt = time.perf_counter() - t0
            print(f"lerobot: {dt:.2f} s, {lr.frames} frames in {lr.episodes} episodes")


if __name__ == "__main__":
    main()
