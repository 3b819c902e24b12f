"""The study's protocol (paper Sec. IV, Figs. 4–8) and its summary (SPEC §11).

Per learner and seed, on the arm with the unknown tool:

1. **Learning from scratch** (Fig. 4, 5): the asterisk in context A for M simulated minutes,
   learning online; asterisk durations trial after trial; the 5th asterisk's path.
2. **Generalization** (Fig. 6): the model learnt in (1) runs context B for M_g minutes with
   learning off; completed asterisks and reaches are counted.
3. **Tracking** (Fig. 8): the model of (1) — learning on, as the paper's tracking followed its
   training — follows the randomly moving target of context C for M_c minutes; mean error.
4. **Robustness** (Fig. 7): a fresh learner with the same (A-tuned) parameters learns from
   scratch in context B for M minutes.

The fixed models run the same tasks once per seed: the CAD model (no tool: the paper's KDL
line) and the tool-aware reference. Seeds change the camera noise, the target's hand-guided
bows, the exploration and the learners' random initialisation.

Summary numbers: ``cad_asterisk_s`` is the median CAD asterisk duration in A;
``final_vs_cad_ratio`` = (mean over seeds of the learner's last completed asterisk in A) /
``cad_asterisk_s`` (< 1: the learner ends better than the CAD model).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from flexirob_core.errors import LearnerError
from flexirob_core.robot.model import RobotModel

from .arm import joint_box, make_arm
from .episode import EpisodeResult, run_episode
from .models import KinematicTipModel, LearnedTipModel, TipModel
from .reaching import ReachingParams
from .tasks import CONTEXT_A, CONTEXT_B, AsteriskTask, RandomWalkTarget, TargetTask
from .tool import Camera, Tool

#: The paper's numbers (Droniou et al., Sec. IV and the video).
PAPER = {
    "first_asterisk_s": {"issgpr": 140.0, "lwpr": 190.0, "xcsf": 280.0},
    "generalization_asterisks": {"issgpr": 5, "lwpr": 0, "xcsf": 0},
    "generalization_reaches": {"issgpr": 80, "lwpr": 1, "xcsf": 4},
    "ends_better_than_cad": {"issgpr": True, "lwpr": False, "xcsf": False},
}

#: Learner options the study uses (the paper's parameters are the learners' defaults). ISSGPR
#: re-solves its weights at most every 10 updates (0.1 s at 100 Hz): a full solve of the
#: 1000 × 1000 triangular system every cycle costs more than the cycle itself.
DEFAULT_OVERRIDES: dict[str, dict] = {"issgpr": {"solve_every": 10}}


@dataclass(frozen=True)
class StudyConfig:
    """What to run. Durations in simulated minutes; ``mode`` "physics" or "kinematic"."""

    learners: tuple[str, ...] = ("issgpr", "lwpr", "xcsf")
    seeds: int = 1
    minutes: float = 2.0
    generalization_minutes: float | None = None  # default: = minutes
    tracking_minutes: float | None = None  # default: min(1, minutes)
    mode: str = "physics"
    noise_m: float = 0.002
    delay_s: float = 0.0
    tool_offset: tuple[float, float, float] = Tool().offset
    overrides: dict = field(default_factory=dict)  # learner name → options (beside the defaults)
    robustness: bool = True
    tracking: bool = True

    @property
    def gen_min(self) -> float:
        return self.minutes if self.generalization_minutes is None else self.generalization_minutes

    @property
    def track_min(self) -> float:
        return min(1.0, self.minutes) if self.tracking_minutes is None else self.tracking_minutes

    def validated(self) -> StudyConfig:
        if self.seeds < 1:
            raise ValueError("seeds must be >= 1")
        if not self.minutes > 0 or self.gen_min < 0 or self.track_min < 0:
            raise ValueError("minutes must be > 0 (generalization/tracking >= 0)")
        if self.mode not in ("physics", "kinematic"):
            raise ValueError(f"mode must be physics or kinematic, got {self.mode!r}")
        if self.noise_m < 0 or self.delay_s < 0:
            raise ValueError("noise and delay must be >= 0")
        if not self.learners:
            raise ValueError("no learner given")
        for name in self.learners:
            check_learner(name)
        return self


def check_learner(name: str) -> None:
    """Raise :class:`LearnerError` unless ``name`` is a registered online learner."""
    from flexirob_core.learning.base import learner_class
    from flexirob_core.learning.online import OnlineLearner

    cls = learner_class(name)
    if not issubclass(cls, OnlineLearner):
        raise _not_online(name)


def _not_online(name: str) -> LearnerError:
    return LearnerError(
        f"{name!r} is not an online learner (the study needs issgpr, lwpr, xcsf or another OnlineLearner)"
    )


def make_learner_model(
    name: str, seed: int, overrides: dict | None = None, q_range: tuple[np.ndarray, np.ndarray] | None = None
) -> LearnedTipModel:
    """The learner ``name`` as a tool-tip model; ``q_range`` is the joint box the arm keeps q in."""
    from flexirob_core.learning.base import learner_class
    from flexirob_core.learning.online import OnlineLearner

    opts = {**DEFAULT_OVERRIDES.get(name, {}), **(overrides or {}).get(name, {})}
    learner = learner_class(name)(seed=seed, **opts)
    if not isinstance(learner, OnlineLearner):  # the tip model needs values and Jacobians
        raise _not_online(name)
    if q_range is not None:  # the joints stay in the limits the arm clips to (XCSF scales onto them)
        learner.expect_inputs_in(*q_range)
    return LearnedTipModel(learner, name=name)


def _episode(
    model: TipModel, task: TargetTask, minutes: float, cfg: StudyConfig, seed: int, camera: Camera
) -> EpisodeResult:
    tool = Tool(cfg.tool_offset)
    robot = tool.robot()
    arm = make_arm(cfg.mode, robot, robot.home)
    try:
        return run_episode(model, task, arm, camera, tool, 60.0 * minutes, ReachingParams(), seed=seed)
    finally:
        arm.close()


def _camera(cfg: StudyConfig, seed: int, k: int) -> Camera:
    return Camera(noise_m=cfg.noise_m, delay_s=cfg.delay_s, seed=1000 * seed + k)


def _summary(r: EpisodeResult) -> dict:
    return {
        "asterisk_durations_s": [round(d, 2) for d in r.asterisk_durations],
        "asterisks": r.asterisks,
        "reaches": r.reaches,
        "reflexes": r.reflexes,
        "tracking_error_mm": round(1e3 * r.tracking_error_m, 2),
        "max_dq_rad_s": round(r.max_dq, 3),
        "wall_s": round(r.wall_s, 2),
        "sim_s": r.duration_s,
        "update_ms_median": round(float(np.median(r.update_ms)), 3) if r.update_ms else None,
    }


def _traces(r: EpisodeResult) -> dict:
    return {
        "t": r.t,
        "tip": r.tip,
        "target": r.target,
        "reach_times": r.reach_times,
        "asterisk_durations": r.asterisk_durations,
    }


def run_fixed(kind: str, seed: int, cfg: StudyConfig) -> dict:
    """The CAD (``kind`` = "cad") or tool-aware ("reference") model on A, B and C."""
    tool = Tool(cfg.tool_offset)
    robot = RobotModel.lwr() if kind == "cad" else tool.robot()
    out: dict = {"kind": kind, "seed": seed, "summary": {}, "traces": {}}
    jobs: list[tuple[str, TargetTask, float]] = [
        ("A", AsteriskTask(CONTEXT_A, seed=seed), cfg.minutes),
        ("B", AsteriskTask(CONTEXT_B, seed=seed), cfg.gen_min),
    ]
    if cfg.tracking and cfg.track_min > 0:
        jobs.append(("C", RandomWalkTarget(CONTEXT_A, seed=seed), cfg.track_min))
    for k, (ctx, task, minutes) in enumerate(jobs):
        if minutes <= 0:
            continue
        cam = _camera(cfg, seed, k)
        r = _episode(KinematicTipModel(robot, cam, kind), task, minutes, cfg, seed, cam)
        out["summary"][ctx] = _summary(r)
        out["traces"][ctx] = _traces(r)
    return out


def run_learner(name: str, seed: int, cfg: StudyConfig) -> dict:
    """Experiments 1–4 of the module docstring for one learner and seed."""
    out: dict = {"learner": name, "seed": seed, "summary": {}, "traces": {}}
    q_range = joint_box(Tool(cfg.tool_offset).robot())
    model = make_learner_model(name, seed, cfg.overrides, q_range)
    cam = _camera(cfg, seed, 0)
    r = _episode(model, AsteriskTask(CONTEXT_A, seed=seed), cfg.minutes, cfg, seed, cam)
    out["summary"]["A"], out["traces"]["A"] = _summary(r), _traces(r)
    out["n_samples_A"] = model.n_samples
    if cfg.gen_min > 0:
        model.learning = False
        cam = _camera(cfg, seed, 1)
        r = _episode(model, AsteriskTask(CONTEXT_B, seed=seed), cfg.gen_min, cfg, seed, cam)
        out["summary"]["B_generalization"], out["traces"]["B_generalization"] = _summary(r), _traces(r)
    if cfg.tracking and cfg.track_min > 0:
        model.learning = True
        cam = _camera(cfg, seed, 2)
        r = _episode(model, RandomWalkTarget(CONTEXT_A, seed=seed), cfg.track_min, cfg, seed, cam)
        out["summary"]["C"], out["traces"]["C"] = _summary(r), _traces(r)
    if cfg.robustness:
        fresh = make_learner_model(name, seed + 7919, cfg.overrides, q_range)
        cam = _camera(cfg, seed, 3)
        r = _episode(fresh, AsteriskTask(CONTEXT_B, seed=seed), cfg.minutes, cfg, seed, cam)
        out["summary"]["B_learning"], out["traces"]["B_learning"] = _summary(r), _traces(r)
    return out


def _call(job: tuple) -> dict:
    fn, args = job
    return fn(*args)


def run_study(cfg: StudyConfig, jobs: int = 1, progress: Callable[[str], None] | None = None) -> dict:
    """Run every experiment; return {"config", "fixed": [...], "learners": [...]} (raw runs).

    Runs are independent and deterministic per seed, so ``jobs`` > 1 worker processes give the
    same result faster. ``progress(text)`` is called as runs finish.
    """
    cfg = cfg.validated()
    work: list[tuple[Callable[[str, int, StudyConfig], dict], tuple[str, int, StudyConfig]]]
    work = [(run_fixed, (kind, s, cfg)) for s in range(cfg.seeds) for kind in ("cad", "reference")]
    work += [(run_learner, (name, s, cfg)) for name in cfg.learners for s in range(cfg.seeds)]
    results = []
    if jobs <= 1:
        for job in work:
            results.append(_call(job))
            if progress:
                progress(_describe(results[-1]))
    else:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            for res in pool.map(_call, work):
                results.append(res)
                if progress:
                    progress(_describe(res))
    return {
        "config": {**asdict(cfg), "learners": list(cfg.learners)},
        "fixed": [r for r in results if "kind" in r],
        "learners": [r for r in results if "learner" in r],
    }


def _describe(res: dict) -> str:
    who = res.get("learner") or res.get("kind")
    a = res["summary"].get("A", {})
    return (
        f"{who} seed {res['seed']}: A {a.get('asterisks', 0)} asterisks, {a.get('reaches', 0)} reaches, "
        f"{a.get('wall_s', 0):.0f} s wall"
    )


def _mean(xs: list) -> float | None:
    xs = [x for x in xs if x is not None]
    return round(float(np.mean(xs)), 2) if xs else None


def summarize(raw: dict) -> dict:
    """The JSON summary (module docstring) from :func:`run_study`'s raw runs."""

    def fixed_durations(kind: str, ctx: str) -> list[float]:
        return [
            d
            for r in raw["fixed"]
            if r["kind"] == kind
            for d in r["summary"].get(ctx, {}).get("asterisk_durations_s", [])
        ]

    def fixed_stat(kind: str, ctx: str, key: str) -> float | None:
        return _mean([r["summary"][ctx][key] for r in raw["fixed"] if r["kind"] == kind and ctx in r["summary"]])

    cad = fixed_durations("cad", "A")
    ref = fixed_durations("reference", "A")
    cad_s = round(float(np.median(cad)), 2) if cad else None
    out = {
        "cad_asterisk_s": cad_s,
        "reference_asterisk_s": round(float(np.median(ref)), 2) if ref else None,
        "cad": {
            ctx: {k: fixed_stat("cad", ctx, k) for k in ("asterisks", "reaches", "tracking_error_mm")}
            for ctx in ("A", "B", "C")
        },
        "reference": {
            ctx: {k: fixed_stat("reference", ctx, k) for k in ("asterisks", "reaches", "tracking_error_mm")}
            for ctx in ("A", "B", "C")
        },
        "learners": {},
        "paper": PAPER,
        "config": raw["config"],
    }
    for name in raw["config"]["learners"]:
        runs = [r for r in raw["learners"] if r["learner"] == name]
        per_seed = [r["summary"]["A"]["asterisk_durations_s"] for r in runs]
        n_trials = max((len(d) for d in per_seed), default=0)
        mean_curve = [_mean([d[i] for d in per_seed if len(d) > i]) for i in range(n_trials)]
        firsts = [d[0] if d else None for d in per_seed]
        lasts = [d[-1] if d else None for d in per_seed]
        last = _mean(lasts)
        upd = [r["summary"]["A"]["update_ms_median"] for r in runs]
        entry: dict[str, Any] = {
            "first_asterisk_s": _mean(firsts),
            "asterisk_durations_s": mean_curve,
            "asterisk_durations_per_seed_s": per_seed,
            "seeds_without_asterisk": sum(f is None for f in firsts),
            "final_asterisk_s": last,
            "final_vs_cad_ratio": round(last / cad_s, 3) if (last is not None and cad_s) else None,
            "update_ms_median": _mean(upd),
            "reaches_A": _mean([r["summary"]["A"]["reaches"] for r in runs]),
        }
        gen = [r["summary"]["B_generalization"] for r in runs if "B_generalization" in r["summary"]]
        entry["generalization_asterisks"] = _mean([g["asterisks"] for g in gen])
        entry["generalization_reaches"] = _mean([g["reaches"] for g in gen])
        trk = [r["summary"]["C"]["tracking_error_mm"] for r in runs if "C" in r["summary"]]
        entry["tracking_error_mm"] = _mean(trk)
        rob = [r["summary"]["B_learning"] for r in runs if "B_learning" in r["summary"]]
        rob_d = [g["asterisk_durations_s"] for g in rob]
        entry["robustness_B"] = {
            "first_asterisk_s": _mean([d[0] if d else None for d in rob_d]),
            "final_asterisk_s": _mean([d[-1] if d else None for d in rob_d]),
            "asterisks": _mean([g["asterisks"] for g in rob]),
            "asterisk_durations_s": [
                _mean([d[i] for d in rob_d if len(d) > i]) for i in range(max((len(d) for d in rob_d), default=0))
            ],
        }
        entry["wall_s"] = round(sum(sum(s["wall_s"] for s in r["summary"].values()) for r in runs), 1)
        out["learners"][name] = entry
    return out


def default_jobs() -> int:
    return max(1, min(2, os.cpu_count() or 1))
