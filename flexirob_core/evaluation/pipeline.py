"""Headless pipelines: teach a scene with the virtual tutor, train a learner, evaluate, and
reproduce the paper's Table II — the same steps a browser user takes, without the browser."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np

from flexirob_core.cell.scene import Scene, load_scene, scene_from_text, scene_path
from flexirob_core.cell.workcell import WorkCell
from flexirob_core.evaluation.protocol import (
    EvaluationError,
    evaluation_boxes,
    evaluation_points,
    run_points,
    summarise,
)
from flexirob_core.learning.base import FitProgress, FitResult, Learner, fit_within, learner_class
from flexirob_core.persistence.session import Session
from flexirob_core.teaching.tutor import TutorScript, VirtualTutor

Progress = Callable[[str], None]


def scene_from_session(session: Session) -> Scene:
    """The scene a session was taught in, from the TOML text it carries."""
    return scene_from_text(session.scene_text, Path(f"<session scene {session.scene_name}>"))


def teach(scene: Scene | str, seed: int = 0, progress: Progress | None = None) -> Session:
    """The virtual tutor teaches every training area of ``scene``; returns the new session."""
    if isinstance(scene, str):
        scene = load_scene(scene_path(scene))
    rng = np.random.default_rng(seed)
    script = TutorScript(helix_phase=float(rng.uniform(0, 2 * np.pi)))
    cell = WorkCell(scene)
    try:
        cell.run(0.1)
        VirtualTutor(cell, script, progress).teach_all()
        text = scene.path.read_text() if scene.path is not None and scene.path.is_file() else ""
        return Session(
            scene_name=scene.name,
            scene_text=text,
            robot=cell.robot.spec.name,
            areas=list(cell.recorder.areas),
            events=list(cell.interaction.events),
        )
    finally:
        cell.close()


def train(
    session: Session,
    learner: str = "reservoir",
    seed: int = 0,
    progress: Callable[[FitProgress], None] | None = None,
    budget: float | None = None,
    **config,
) -> tuple[Learner, FitResult]:
    """Fit a learner on the session's samples (in this process) and store it in the session.

    ``budget``: wall-time budget of the fit, s (None: none — reproductions stay deterministic)."""
    x, q, _ = session.dataset()
    cls = learner_class(learner)
    model = cls(seed=seed, **config)
    result = fit_within(model, x, q, progress, budget)
    session.learner_name = learner
    session.learner_config = {"seed": seed, **config}
    session.model = model.export_params()  # its config carries the fit result
    return model, result


def trained_learner(session: Session) -> Learner:
    if session.model is None or session.learner_name is None:
        raise EvaluationError("the session has no trained model: train it first")
    config, arrays = session.model
    return learner_class(session.learner_name).import_params(config, arrays)


def _run_posture(scene: Scene, points, posture=None, reset=None, label: str = "", say: Progress = lambda m: None):
    """Execute the evaluation points on a fresh work cell; ``posture=None`` = the home posture."""
    cell = WorkCell(scene)
    cell.collision_distance = False  # only contacts are counted
    try:
        home = cell.robot.home.copy()
        source = posture if posture is not None else (lambda x: home)
        cell.run(0.05)
        return run_points(cell, source, points, reset, progress=lambda i, n: say(f"{label}: trajectory {i}/{n}"))
    finally:
        cell.close()


def evaluate(
    session: Session,
    seed: int = 0,
    baseline: bool = True,
    progress: Progress | None = None,
    keep_runs: bool = False,
    baseline_run=None,
) -> dict:
    """Run the evaluation protocol on the session's scene; store and return the results.

    The untaught baseline (null-space target = home posture) runs on the same points, unless
    ``baseline`` is False or a ``baseline_run`` from an earlier call on the same points is given
    (it does not depend on the learner).
    """
    scene = scene_from_session(session)
    learner = trained_learner(session)
    boxes = evaluation_boxes(session.areas)
    points = evaluation_points(boxes, seed)
    say = progress or (lambda message: None)
    t0 = time.perf_counter()
    runs = {"learned": _run_posture(scene, points, learner.predict_one, learner.reset, "learned", say)}
    if baseline_run is not None:
        runs["baseline"] = baseline_run
    elif baseline:
        runs["baseline"] = _run_posture(scene, points, label="baseline", say=say)
    areas = summarise(runs["learned"], runs.get("baseline"))
    result = {
        "scene": session.scene_name,
        "seed": seed,
        "learner": session.learner_name,
        "points": [len(a) for a in session.areas],
        "area_names": [a.name for a in session.areas],
        "areas": areas,
        "boxes": {n: {"min": b.min.tolist(), "max": b.max.tolist()} for n, b in boxes.items()},
        "seconds": time.perf_counter() - t0,
    }
    training = session.model[0].get("result", {}) if session.model else {}
    result.update({k: training[k] for k in ("epochs", "mse", "mse_rad", "converged") if k in training})
    session.evaluation = result
    if keep_runs:
        result["_runs"] = runs
    return result


#: The paper's Table II (and Sec. V-B for D*): training points per area, epochs, final MSE,
#: per area (error mean mm, error std mm, collisions). None = not reported.
PAPER_TABLE_II: dict[str, dict] = {
    "A": {
        "points": [177, 195],
        "epochs": 202,
        "mse": "< 0.2",
        "areas": {"left": (2.0, 0.6, 0), "right": (1.6, 0.8, 0), "interpolation": (1.9, 0.5, 0)},
    },
    "B": {
        "points": [250, 232],
        "epochs": 237,
        "mse": "< 0.2",
        "areas": {"left": (1.8, 0.6, 0), "right": (2.0, 0.7, 0), "interpolation": (1.9, 0.5, 0)},
    },
    "C": {
        "points": [125, 155],
        "epochs": 275,
        "mse": "< 0.2",
        "areas": {"left": (2.0, 0.6, 0), "right": (1.6, 0.7, 0), "interpolation": (1.7, 0.6, 0)},
    },
    "D": {
        "points": [159, 163],
        "epochs": 1000,
        "mse": "0.2017",
        "areas": {"left": (1.9, 0.6, 0), "right": (1.6, 0.7, 0), "interpolation": (1.6, 0.5, 16)},
    },
    "D*": {
        "points": None,
        "epochs": None,
        "mse": None,
        "areas": {"left": (None, None, None), "right": (None, None, None), "interpolation": (None, None, 3)},
    },
}


def reproduce_setup(
    name: str,
    seed: int = 0,
    learners: Sequence[str] = ("reservoir",),
    figures_dir: str | None = None,
    progress: Progress | None = None,
) -> dict[str, dict]:
    """Tutor → train → evaluate one setup for each learner: {learner: entry of reproduce's JSON}.

    The setup is taught once and the untaught baseline executed once; every learner trains on
    the same session and runs the same evaluation points.
    """
    say = progress or (lambda message: None)
    t0 = time.perf_counter()
    say(f"{name}: teaching")
    taught = teach(name, seed=seed)
    t_teach = time.perf_counter() - t0
    out: dict[str, dict] = {}
    baseline_run = None
    for learner in learners:
        t1 = time.perf_counter()
        session = replace(taught)
        say(f"{name}: training {learner} on {session.sample_count} samples")
        _, fit = train(session, learner, seed=seed)
        say(f"{name}: evaluating {learner} ({fit.epochs} epochs, MSE {fit.mse:.3f})")
        result = evaluate(session, seed=seed, keep_runs=True, baseline_run=baseline_run)
        runs = result.pop("_runs")
        baseline_run = runs["baseline"]
        if figures_dir is not None:
            from flexirob_core.evaluation.figures import setup_figure

            suffix = "" if len(learners) == 1 else f"_{learner}"
            path = Path(figures_dir) / f"setup_{name.replace('*', 'star')}{suffix}.png"
            setup_figure(scene_from_session(session), session, runs["learned"], result, path)
            result["figure"] = str(path)
        result.update(
            {
                "setup": name,
                "learner": learner,
                "epochs": fit.epochs,
                "mse": fit.mse,
                "mse_rad": fit.mse_rad,
                "converged": fit.converged,
                "train_seconds": fit.seconds,
                "teach_seconds": t_teach,
                "seconds": time.perf_counter() - t1 + (t_teach if not out else 0.0),
            }
        )
        out[learner] = result
    return out
