"""Time to the paper's criterion (MSE < 0.2, docs/reservoir.md) on several kinds of taught data.

Kinds of data (every sample comes from forward kinematics or from the simulated robot's physics):

* ``synthetic``    — tests/synthetic.py ``two_area_dataset(180)``: two IK-followed helices, 360 samples;
* ``wiggle s``     — ``two_posture_wiggles(160, seed=s)``, s = 0, 1, 2: two postures, helix-like ±0.18 rad
  wiggles on six joints, 320 samples (the kind that needed ≈ 600 epochs / 30 s);
* ``wiggle1-1000`` — the same with 500 per posture (1000 samples, the issue's size bound); only on request;
* ``tutor X``      — a session of setup X taught by the virtual tutor (``pipeline.teach(X)``);
* ``hand-drag A``  — a browser-like session of setup A: the hand handle (the browser's capped spring)
  is dragged to each area with the elbow handle, let go, then wandered by hand-like smooth random
  motions inside the area while impedance mode records; no elbow/wrist steadying, no scripted helix.
* ``free3-300``, ``free3-1000`` — issue 27's hard map (``free_joints_dataset``): x = FK(q) with A1, A2,
  A4 varying freely (uniform ± 0.8 rad, random order) around two postures, 300 and 1000 samples —
  before the budget the fast start ran to the 1000-epoch cap on it without meeting the criterion;
* ``wobbly``       — ours: the wiggle set taught by a wobbling arm (``wobbly_wiggles``: σ 0.05 rad on
  six joints, x by FK), whose samples disagree about the posture: an irreducible error.
  The last three are only run on request (``--kinds free3-300 free3-1000 wobbly``).

``--budget S`` gives every fit a wall-time budget (as ``flexirob train --budget``; the code before
the budget ignores it and runs to the epoch cap), ``--esn-ridge`` adds an esn-ridge row per kind.

Sessions are taught once and cached as ``.npz`` (x, q, area) in ``--cache`` (teaching one takes
≈ 20–40 s of CPU). For each data set and learner configuration it prints epochs, the final MSE,
CPU seconds of the fitting process (``time.process_time``, both threads) and wall seconds, and
the 1-minute load average before and after (the machine is shared: wall seconds depend on it).
``--heldout`` instead fits on 4 of every 5 samples and prints the mean joint-vector error (degrees)
on the 5th (interpolation between taught samples), to compare what the configurations learn.

    python benchmarks/bench_training_speed.py                  # all kinds, all configs
    python benchmarks/bench_training_speed.py --kinds synthetic wiggle1 --configs fast
"""

from __future__ import annotations

import argparse
import inspect
import os
import platform
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]

from synthetic import two_area_dataset, two_posture_wiggles  # noqa: E402

try:  # issue 27's kinds (tests/synthetic.py of a checkout before it has none)
    from synthetic import free_joints_dataset, wobbly_wiggles
except ImportError:  # pragma: no cover
    free_joints_dataset = wobbly_wiggles = None  # type: ignore[assignment]

from flexirob_core.learning.reservoir import FAST_START, ReservoirLearner  # noqa: E402

SETUPS = ("A", "B", "C", "D", "D*")

CONFIGS: dict[str, dict] = {
    "paper (default)": {},
    "fast": dict(FAST_START),
    "fast, Table I η": {**FAST_START, "eta_bpdc": 0.015},  # the start alone, no deviation from Table I
}


def tutor_session(setup: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    from flexirob_core.evaluation.pipeline import teach

    return teach(setup, seed=0).dataset()


def hand_drag_session(setup: str = "A", seconds_per_area: float = 20.0, seed: int = 0):
    """Browser-like teaching of ``setup`` through handle forces only (module docstring)."""
    from flexirob_core.cell.posture import reference_posture
    from flexirob_core.cell.scene import load_scene, scene_path
    from flexirob_core.cell.workcell import WorkCell
    from flexirob_core.teaching.interaction_controller import Mode

    rng = np.random.default_rng(seed)
    scene = load_scene(scene_path(setup))
    cell = WorkCell(scene)
    robot = cell.robot
    try:
        cell.run(0.1)
        for name in scene.training_areas:
            q_goal = reference_posture(robot, scene, name)
            q0 = cell.state.q.copy()
            # drag hand and elbow along a joint blend's point paths, ≈ 0.25 m/s, as a person sweeps the arm
            blend = [q0 + a * (q_goal - q0) for a in np.linspace(0.0, 1.0, 40)]
            hands = [robot.fk_ee(q) for q in blend]
            elbows = [robot.elbow_position(q) for q in blend]
            for h, e in zip(hands, elbows, strict=True):
                cell.set_handle("hand", h)
                cell.set_handle("elbow", e)
                cell.run(0.06)
            cell.run(1.0)
            cell.release_all()
            cell.next_area_name = name
            deadline = cell.t + 6.0
            while cell.mode is not Mode.IMPEDANCE and cell.t < deadline:
                cell.run(0.01)
            if cell.mode is not Mode.IMPEDANCE:
                raise RuntimeError(f"hand-drag: no impedance mode in area {name}")
            area = scene.area(name)
            lo, hi = area.min + 0.02, area.max - 0.02
            x0 = robot.fk_ee(cell.state.q)
            k_lead = cell.interaction.control.k_x / cell.spring.stiffness
            # hand-like wandering: a sum of three smooth random sinusoids per axis, 0.1–0.5 Hz
            freq = rng.uniform(0.1, 0.5, (3, 3))
            phase = rng.uniform(0, 2 * np.pi, (3, 3))
            amp = (hi - lo) / 2.0 / 3.0
            centre = (lo + hi) / 2.0
            steps = int(seconds_per_area / cell.backend.dt)
            for k in range(steps):
                t = k * cell.backend.dt
                ramp = min(1.0, t / 1.5)
                target = centre + amp * np.sin(2 * np.pi * freq * t + phase).sum(axis=0)
                target = x0 + ramp * (target - x0)
                cell.set_handle("hand", target + k_lead * (target - x0))
                cell.step()
                if cell.mode is not Mode.IMPEDANCE:
                    raise RuntimeError(f"hand-drag: recording stopped in area {name} ({cell.mode.value})")
            cell.release_all()
            cell.interaction.finish_area()
            cell.next_area_name = None
            cell.run(0.2)
        return cell.recorder.dataset()
    finally:
        cell.close()


def cached(cache: Path, tag: str, make: Callable[[], tuple]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    path = cache / f"{tag.replace('*', 'star').replace(' ', '_')}.npz"
    if path.is_file():
        with np.load(path) as f:
            return f["x"], f["q"], f["area"]
    t0 = time.process_time()
    x, q, area = make()
    cache.mkdir(parents=True, exist_ok=True)
    np.savez(path, x=x, q=q, area=area)
    print(f"  (made {tag}: {len(x)} samples in {time.process_time() - t0:.0f} s CPU, cached in {path})", flush=True)
    return x, q, area


def data_sets(kinds: list[str], cache: Path) -> dict[str, tuple]:
    makers: dict[str, Callable[[], tuple]] = {
        "synthetic": lambda: two_area_dataset(180, seed=0),
        "wiggle0": lambda: two_posture_wiggles(160, seed=0),
        "wiggle1": lambda: two_posture_wiggles(160, seed=1),
        "wiggle2": lambda: two_posture_wiggles(160, seed=2),
        "wiggle1-1000": lambda: two_posture_wiggles(500, seed=1),  # the 1000-sample bound; not in the defaults
        "hand-drag A": lambda: hand_drag_session("A"),
        "free3-300": lambda: free_joints_dataset(300),  # issue 27's hard map; not in the defaults
        "free3-1000": lambda: free_joints_dataset(1000),
        "wobbly": lambda: wobbly_wiggles(160),
    }
    for s in SETUPS:
        makers[f"tutor {s}"] = lambda s=s: tutor_session(s)
    out = {}
    for kind in kinds:
        if kind not in makers:
            raise SystemExit(f"unknown kind {kind!r}; known: {', '.join(makers)}")
        out[kind] = (
            makers[kind]()
            if kind == "synthetic" or kind.startswith(("wiggle", "free3", "wobbly"))
            else cached(cache, kind, makers[kind])
        )
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    default_kinds = ["synthetic", "wiggle0", "wiggle1", "wiggle2", *[f"tutor {s}" for s in SETUPS], "hand-drag A"]
    ap.add_argument("--kinds", nargs="+", default=default_kinds, help="data sets (default: all)")
    ap.add_argument("--configs", nargs="+", default=list(CONFIGS), choices=list(CONFIGS))
    ap.add_argument("--max-epochs", type=int, default=1000)
    ap.add_argument("--cache", type=Path, default=Path("/tmp/flexirob_bench_sessions"))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--heldout", action="store_true", help="fit on 4/5 of each set, report the error on the rest")
    ap.add_argument("--budget", type=float, default=None, help="wall-time budget of every fit, s (default: none)")
    ap.add_argument("--esn-ridge", action="store_true", help="also fit esn-ridge on every kind")
    args = ap.parse_args(argv)
    ReservoirLearner(n_reservoir=8, max_epochs=1).fit(np.random.default_rng(0).random((12, 3)), np.zeros((12, 7)))
    print(
        f"machine: {platform.machine()}, {os.cpu_count()} cores (load {os.getloadavg()[0]:.1f}), "
        f"Python {platform.python_version()}, numpy {np.__version__}"
    )
    sets = data_sets(args.kinds, args.cache)
    last = "held-out °" if args.heldout else "wall s"
    header = f"{'data':14s} {'n':>5s} {'config':16s} {'epochs':>7s} {'conv':>5s} {'MSE':>7s} {'CPU s':>7s} {last:>10s}"
    print(header)
    print("-" * len(header))
    budgeted = "budget" in inspect.signature(ReservoirLearner.fit).parameters
    if args.budget is not None and not budgeted:
        print(f"(this checkout's fit takes no budget: --budget {args.budget:g} ignored, fits run to the epoch cap)")
    configs: list[tuple[str, Callable[[], object]]] = [
        (c, lambda c=c: ReservoirLearner(seed=args.seed, max_epochs=args.max_epochs, **CONFIGS[c]))
        for c in args.configs
    ]
    if args.esn_ridge:
        from flexirob_core.learning.esn_ridge import EsnRidgeLearner

        configs.append(("esn-ridge", lambda: EsnRidgeLearner(seed=args.seed)))
    for kind, (x, q, _) in sets.items():
        test = np.arange(len(x)) % 5 == 4 if args.heldout else np.zeros(len(x), dtype=bool)
        for cname, make in configs:
            net = make()
            c0, t0 = time.process_time(), time.perf_counter()
            if args.budget is not None and budgeted:
                r = net.fit(x[~test], q[~test], budget=args.budget)  # type: ignore[attr-defined]
            else:
                r = net.fit(x[~test], q[~test])  # type: ignore[attr-defined]
            cpu, wall = time.process_time() - c0, time.perf_counter() - t0
            if args.heldout:
                err = np.degrees(np.linalg.norm(net.predict(x[test]) - q[test], axis=1)).mean()
                tail = f"{err:10.2f}"
            else:
                tail = f"{wall:10.2f}"
            print(
                f"{kind:14s} {r.samples:5d} {cname:16s} {r.epochs:7d} {'yes' if r.converged else 'no':>5s} "
                f"{r.mse:7.3f} {cpu:7.2f} {tail}",
                flush=True,
            )
            if hasattr(r, "describe") and not r.converged:
                print(f"    {r.describe()}", flush=True)
    print(
        f"(seed {args.seed}; CPU = process time of the fit incl. the overlapped evaluation thread; "
        f"wall depends on load: 1-min load average now {os.getloadavg()[0]:.1f})"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
