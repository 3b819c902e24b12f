"""Sweeps: a grid of independent experiment tasks — setups × learners × seeds × parameters ×
repetitions — their validation, their keys and the functions a worker runs (docs/sweeps.md).

A spec (TOML) is validated completely by :func:`load_spec` before anything runs; every problem
raises :class:`SweepSpecError` naming the field. :func:`expand` turns it into
:class:`SweepTask` s. A task carries everything a worker needs — the scene's TOML *text*, the
experiment options, the learner options — so a worker on another machine needs only the
flexirob package, not this checkout's files.

Keys: ``task.key`` = the first 16 hex digits of SHA-256 over the canonical JSON of the task's
parameters (experiment, setup, SHA-256 of the scene text, learner, seed, repetition, options)
and ``flexirob_core.__version__``. A result stored under that key is the result of exactly
that task with that code version, so a rerun skips it and a new version reruns everything.

Table II tasks share their expensive parts: the virtual tutor teaches (setup, seed, tutor
options) once (:func:`teach_setup`) and the untaught baseline runs once per (taught setup,
points) (:func:`run_baseline`); a cell (:func:`run_table2_cell`) trains its learner and runs
the learned posture source. The study runs one learner (or fixed model) and seed per task
(:func:`run_study_task`). The simulation is deterministic for a seed, so ``repetitions`` > 1
re-run identical work: they measure the wall-time spread and check determinism.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
import os
import socket
import time
import tomllib
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from flexirob_core.errors import FlexirobError, SweepError, SweepSpecError

EXPERIMENTS = ("table2", "study")
SETUPS = ("A", "B", "C", "D", "D*")
#: The study's fixed models (no learning): the CAD model without the tool, the tool-aware one.
FIXED_MODELS = ("cad", "reference")

MAX_SPEC_BYTES = 1_000_000
MAX_TASKS = 10_000
MAX_SEED = 2**31 - 1
MAX_SEEDS = 1000
MAX_REPETITIONS = 100
MAX_RETRIES = 10
MAX_AXIS_VALUES = 100


@dataclass(frozen=True)
class Option:
    """One experiment option: its type, default, bounds (numbers) or choices (strings)."""

    kind: type
    default: Any
    meaning: str
    lo: float | None = None
    hi: float | None = None
    choices: tuple[str, ...] = ()


#: Table II options. The evaluation points are the first k of the paper's seeded 25 / 50 / 25
#: (fewer = shorter, same protocol); the tutor options shorten teaching (fewer samples).
TABLE2_OPTIONS: dict[str, Option] = {
    "training_points": Option(int, 25, "evaluation points per training area (first k of 25)", 1, 25),
    "interpolation_points": Option(int, 50, "evaluation points in the interpolation area (first k of 50)", 1, 50),
    "helix_duration": Option(float, 24.0, "s the tutor takes for one area's helix", 2.0, 120.0),
    "helix_turns": Option(float, 3.0, "turns of the tutor's helix", 0.5, 10.0),
    "drag_speed": Option(float, 0.25, "m/s, the tutor's handle speed dragging to an area", 0.05, 1.0),
    "baseline": Option(bool, True, "also run the untaught baseline (home posture) on the same points"),
}

#: Study options (flexirob_core.study.experiments.StudyConfig); durations in simulated minutes.
STUDY_OPTIONS: dict[str, Option] = {
    "minutes": Option(float, 2.0, "simulated minutes of learning in A (and from scratch in B)", 0.01, 120.0),
    "generalization_minutes": Option(float, None, "minutes in B with learning off (default: minutes)", 0.0, 120.0),
    "tracking_minutes": Option(float, None, "minutes of context C (default: min(1, minutes))", 0.0, 120.0),
    "mode": Option(str, "physics", "physics (pybullet 1 kHz) or kinematic", choices=("physics", "kinematic")),
    "noise_mm": Option(float, 2.0, "camera noise σ per axis, mm", 0.0, 100.0),
    "delay_ms": Option(float, 0.0, "camera delay, ms", 0.0, 1000.0),
    "robustness": Option(bool, True, "also learn from scratch in B"),
    "tracking": Option(bool, True, "also track the moving target of context C"),
}

OPTIONS = {"table2": TABLE2_OPTIONS, "study": STUDY_OPTIONS}


def _type_name(v: Any) -> str:
    return {bool: "a boolean", int: "an integer", float: "a number", str: "a string", list: "a list"}.get(
        type(v), type(v).__name__
    )


def _check_option(where: str, value: Any, opt: Option) -> Any:
    """``value`` checked against ``opt`` (ints accepted for floats); raise SweepSpecError."""
    want = {bool: "a boolean", int: "an integer", float: "a number", str: "a string"}[opt.kind]
    ok = (
        isinstance(value, bool)
        if opt.kind is bool
        else isinstance(value, str)
        if opt.kind is str
        else isinstance(value, int) and not isinstance(value, bool)
        if opt.kind is int
        else isinstance(value, int | float) and not isinstance(value, bool)
    )
    if not ok:
        raise SweepSpecError(f"{where}: must be {want}, got {_type_name(value)} {value!r}")
    if opt.kind is float:
        value = float(value)
        if not math.isfinite(value):
            raise SweepSpecError(f"{where}: must be finite, got {value}")
    if opt.lo is not None and not opt.lo <= value <= (opt.hi if opt.hi is not None else math.inf):
        raise SweepSpecError(f"{where}: must be in [{opt.lo:g}, {opt.hi:g}], got {value}")
    if opt.choices and value not in opt.choices:
        raise SweepSpecError(f"{where}: must be one of {', '.join(opt.choices)}, got {value!r}")
    return value


def _config_class(name: str, where: str) -> type:
    """The learner's config dataclass, from its constructor's ``config`` annotation (building a
    learner can cost seconds — an ESN's spectral radius — so validation never does)."""
    import types
    import typing

    from flexirob_core.learning.base import learner_class

    try:
        cls = learner_class(name)
    except FlexirobError as exc:
        raise SweepSpecError(f"{where}: {exc}") from None
    hint = typing.get_type_hints(cls.__init__).get("config")
    candidates = typing.get_args(hint) if isinstance(hint, types.UnionType) else (hint,)
    for c in candidates:
        if isinstance(c, type) and dataclasses.is_dataclass(c):
            return c
    raise SweepSpecError(f"{where}: learner {name!r} declares no config dataclass, its options cannot be checked")


def _learner_defaults(name: str, where: str) -> dict[str, Any]:
    """The learner's configuration fields and their defaults; SweepSpecError if ``name`` is unknown."""
    config = _config_class(name, where)()
    return {f.name: getattr(config, f.name) for f in dataclasses.fields(config)}


def _check_learner_option(where: str, value: Any, default: Any) -> Any:
    """A learner option has the type of its default (ints accepted for floats, lists for tuples)."""
    if isinstance(default, tuple):
        ok = isinstance(value, list)
    elif isinstance(default, bool):
        ok = isinstance(value, bool)
    elif isinstance(default, int):
        ok = isinstance(value, int) and not isinstance(value, bool)
    elif isinstance(default, float):
        ok = isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
    else:
        ok = isinstance(value, type(default))
    if not ok:
        raise SweepSpecError(f"{where}: must be {_type_name(default)} like its default {default!r}, got {value!r}")
    return float(value) if isinstance(default, float) else value


# ---------------------------------------------------------------------------------------------
# the spec


@dataclass(frozen=True)
class SweepSpec:
    """A validated spec. ``config`` / ``options`` hold fixed values, ``*_axes`` the swept ones."""

    experiment: str
    name: str
    setups: tuple[str, ...]
    learners: tuple[str, ...]
    seeds: tuple[int, ...]
    repetitions: int = 1
    retries: int = 2
    config: dict[str, Any] = field(default_factory=dict)
    config_axes: dict[str, tuple] = field(default_factory=dict)
    options: dict[str, dict[str, Any]] = field(default_factory=dict)
    option_axes: dict[str, dict[str, tuple]] = field(default_factory=dict)
    scene_texts: dict[str, str] = field(default_factory=dict, repr=False)
    budget: float | None = None  # wall-time budget of each fit, s (table2; None: none)

    @property
    def n_tasks(self) -> int:
        n_config = math.prod(len(v) for v in self.config_axes.values())
        per_learner = sum(math.prod(len(v) for v in self.option_axes.get(n, {}).values()) for n in self.learners)
        return max(1, len(self.setups)) * per_learner * len(self.seeds) * self.repetitions * n_config


def _table(d: dict, key: str, where: str) -> dict:
    v = d.get(key, {})
    if not isinstance(v, dict):
        raise SweepSpecError(f"{where}: must be a table, got {_type_name(v)}")
    return v


def _unknown(d: dict, allowed: Iterable[str], where: str) -> None:
    allowed = list(allowed)
    for k in d:
        if k not in allowed:
            raise SweepSpecError(f"{where}{k}: unknown field (known: {', '.join(allowed) or 'none'})")


def _int(d: dict, key: str, where: str, default: int, lo: int, hi: int) -> int:
    v = d.get(key, default)
    if not isinstance(v, int) or isinstance(v, bool):
        raise SweepSpecError(f"{where}: must be an integer, got {_type_name(v)} {v!r}")
    if not lo <= v <= hi:
        raise SweepSpecError(f"{where}: must be in [{lo}, {hi}], got {v}")
    return v


def _names(d: dict, key: str, where: str) -> list[str]:
    v = d.get(key)
    if v is None:
        raise SweepSpecError(f"{where}: missing (a list of names)")
    if not isinstance(v, list) or not v:
        raise SweepSpecError(f"{where}: must be a non-empty list of names, got {v!r}")
    for i, s in enumerate(v):
        if not isinstance(s, str):
            raise SweepSpecError(f"{where}[{i}]: must be a string, got {_type_name(s)} {s!r}")
    if len(set(v)) != len(v):
        raise SweepSpecError(f"{where}: lists a name twice")
    return v


def _seeds(grid: dict) -> tuple[int, ...]:
    v = grid.get("seeds", 1)
    if isinstance(v, int) and not isinstance(v, bool):
        if not 1 <= v <= MAX_SEEDS:
            raise SweepSpecError(f"grid.seeds: a count must be in [1, {MAX_SEEDS}], got {v}")
        return tuple(range(v))
    if not isinstance(v, list) or not v or len(v) > MAX_SEEDS:
        raise SweepSpecError(f"grid.seeds: must be a count or a non-empty list of ≤ {MAX_SEEDS} integers, got {v!r}")
    for i, s in enumerate(v):
        if not isinstance(s, int) or isinstance(s, bool) or not 0 <= s <= MAX_SEED:
            raise SweepSpecError(f"grid.seeds[{i}]: must be an integer in [0, {MAX_SEED}], got {s!r}")
    if len(set(v)) != len(v):
        raise SweepSpecError("grid.seeds: lists a seed twice")
    return tuple(v)


def _axis(where: str, values: Any) -> list:
    if not isinstance(values, list) or not values:
        raise SweepSpecError(f"{where}: a grid axis must be a non-empty list of values, got {values!r}")
    if len(values) > MAX_AXIS_VALUES:
        raise SweepSpecError(f"{where}: more than {MAX_AXIS_VALUES} values")
    return values


def parse_spec(data: dict, source: str = "<spec>") -> SweepSpec:
    """Validate a parsed TOML spec (docs/sweeps.md); raise SweepSpecError naming the field."""
    _unknown(data, ("experiment", "name", "repetitions", "retries", "budget", "grid", "config", "learner"), "")
    experiment = data.get("experiment")
    if experiment not in EXPERIMENTS:
        raise SweepSpecError(f"experiment: must be one of {', '.join(EXPERIMENTS)}, got {experiment!r}")
    name = data.get("name", Path(source).stem)
    if not isinstance(name, str) or not name or len(name) > 100:
        raise SweepSpecError(f"name: must be a string of 1–100 characters, got {name!r}")
    repetitions = _int(data, "repetitions", "repetitions", 1, 1, MAX_REPETITIONS)
    retries = _int(data, "retries", "retries", 2, 0, MAX_RETRIES)
    budget = _budget(data, experiment)
    grid = _table(data, "grid", "grid")
    _unknown(grid, ("setups", "learners", "seeds", "config", "learner"), "grid.")

    scene_texts: dict[str, str] = {}
    if experiment == "table2":
        setups = _names(grid, "setups", "grid.setups")
        for i, s in enumerate(setups):
            if s not in SETUPS:
                raise SweepSpecError(f"grid.setups[{i}]: unknown setup {s!r} (known: {', '.join(SETUPS)})")
            scene_texts[s] = _scene_text(s, f"grid.setups[{i}]")
    elif "setups" in grid:
        raise SweepSpecError("grid.setups: the study has no setups (its contexts A, B, C are fixed)")
    else:
        setups = []
    learners = _names(grid, "learners", "grid.learners")
    defaults: dict[str, dict[str, Any]] = {}
    for i, n in enumerate(learners):
        where = f"grid.learners[{i}]"
        if experiment == "study":
            if n in FIXED_MODELS:
                defaults[n] = {}
                continue
            from flexirob_core.study.experiments import check_learner

            try:
                check_learner(n)
            except FlexirobError as exc:
                raise SweepSpecError(f"{where}: {exc}") from None
        defaults[n] = _learner_defaults(n, where)
    seeds = _seeds(grid)

    known = OPTIONS[experiment]
    config: dict[str, Any] = {}
    for k, v in _table(data, "config", "config").items():
        if k not in known:
            raise SweepSpecError(f"config.{k}: unknown {experiment} option (known: {', '.join(known)})")
        config[k] = _check_option(f"config.{k}", v, known[k])
    config_axes: dict[str, tuple] = {}
    for k, v in _table(grid, "config", "grid.config").items():
        if k not in known:
            raise SweepSpecError(f"grid.config.{k}: unknown {experiment} option (known: {', '.join(known)})")
        if k in config:
            raise SweepSpecError(f"grid.config.{k}: also fixed in config.{k}")
        values = _axis(f"grid.config.{k}", v)
        config_axes[k] = tuple(_check_option(f"grid.config.{k}[{i}]", x, known[k]) for i, x in enumerate(values))

    options: dict[str, dict[str, Any]] = {}
    option_axes: dict[str, dict[str, tuple]] = {}
    for section, target in (("learner", options), ("grid.learner", option_axes)):
        table = _table(data, "learner", "learner") if section == "learner" else _table(grid, "learner", "grid.learner")
        for lname, opts in table.items():
            where = f"{section}.{lname}"
            if lname not in learners:
                raise SweepSpecError(f"{where}: {lname!r} is not in grid.learners")
            if not isinstance(opts, dict):
                raise SweepSpecError(f"{where}: must be a table of options, got {_type_name(opts)}")
            fields = defaults[lname]
            checked: dict[str, Any] = {}
            for k, v in opts.items():
                if k == "seed":
                    raise SweepSpecError(f"{where}.seed: the seed comes from grid.seeds")
                if k not in fields:
                    known_opts = ", ".join(f for f in fields if f != "seed") or "none"
                    raise SweepSpecError(f"{where}.{k}: unknown {lname} option (known: {known_opts})")
                if section == "grid.learner":
                    if k in options.get(lname, {}):
                        raise SweepSpecError(f"{where}.{k}: also fixed in learner.{lname}.{k}")
                    values = _axis(f"{where}.{k}", v)
                    checked[k] = tuple(
                        _check_learner_option(f"{where}.{k}[{i}]", x, fields[k]) for i, x in enumerate(values)
                    )
                else:
                    checked[k] = _check_learner_option(f"{where}.{k}", v, fields[k])
            target[lname] = checked

    spec = SweepSpec(
        experiment=experiment,
        name=name,
        setups=tuple(setups),
        learners=tuple(learners),
        seeds=seeds,
        repetitions=repetitions,
        retries=retries,
        config=config,
        config_axes=config_axes,
        options=options,
        option_axes=option_axes,
        scene_texts=scene_texts,
        budget=budget,
    )
    if spec.n_tasks > MAX_TASKS:
        raise SweepSpecError(f"grid: {spec.n_tasks} tasks, more than the bound {MAX_TASKS}")
    _check_learner_values(spec)
    return spec


def _budget(data: dict, experiment: str) -> float | None:
    """The spec's ``budget``: wall-time budget of each fit, s, within (0, limits.FIT_MAX_BUDGET_S]."""
    from flexirob_core import limits

    if "budget" not in data:
        return None
    v = data["budget"]
    if experiment != "table2":
        raise SweepSpecError("budget: only table2 fits a learner (the study's learners learn online in the loop)")
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise SweepSpecError(f"budget: must be a number of seconds, got {_type_name(v)} {v!r}")
    if not (math.isfinite(v) and 0 < v <= limits.FIT_MAX_BUDGET_S):
        raise SweepSpecError(f"budget: must be in (0, {limits.FIT_MAX_BUDGET_S:g}] s, got {v!r}")
    return float(v)


def _check_learner_values(spec: SweepSpec) -> None:
    """Check every learner option combination with its config's own ``validated()``, which
    names the bad value (the learner itself is built only on a worker)."""
    from flexirob_core.learning.base import configure

    for lname in spec.learners:
        if lname in FIXED_MODELS:
            continue
        cls = _config_class(lname, f"learner.{lname}")
        for opts in _option_combinations(spec, lname):
            try:
                config = configure(None, cls, opts, lname)
                if hasattr(config, "validated"):
                    config.validated()
            except FlexirobError as exc:
                raise SweepSpecError(f"learner.{lname}: {exc}") from None


def _scene_text(setup: str, where: str) -> str:
    from flexirob_core.cell.scene import scene_path

    try:
        path = scene_path(setup)
        return path.read_text(encoding="utf-8")
    except (FlexirobError, OSError) as exc:
        raise SweepSpecError(f"{where}: cannot read the scene of setup {setup!r}: {exc}") from None


def load_spec(path: str | os.PathLike[str]) -> SweepSpec:
    """Read and validate a spec file (at most MAX_SPEC_BYTES); raise SweepSpecError."""
    p = Path(path)
    if not p.is_file():
        raise SweepSpecError(f"{p}: no such spec file")
    if p.stat().st_size > MAX_SPEC_BYTES:
        raise SweepSpecError(f"{p}: larger than {MAX_SPEC_BYTES} bytes")
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise SweepSpecError(f"{p}: invalid TOML: {exc}") from None
    try:
        return parse_spec(data, str(p))
    except SweepSpecError as exc:
        raise SweepSpecError(f"{p}: {exc}") from None


# ---------------------------------------------------------------------------------------------
# tasks


@dataclass(frozen=True)
class SweepTask:
    """One independent unit of work: one row of the result table."""

    experiment: str
    setup: str | None
    learner: str
    seed: int
    repetition: int
    config: dict[str, Any]  # experiment options (defaults filled in)
    options: dict[str, Any]  # learner options beside the learner's defaults
    version: str
    scene_text: str = field(default="", repr=False)

    def params(self) -> dict[str, Any]:
        """The task's identity as JSON: what its key hashes."""
        return {
            "experiment": self.experiment,
            "setup": self.setup,
            "scene_sha256": hashlib.sha256(self.scene_text.encode()).hexdigest() if self.scene_text else None,
            "learner": self.learner,
            "seed": self.seed,
            "repetition": self.repetition,
            "config": self.config,
            "options": self.options,
            "version": self.version,
        }

    @property
    def key(self) -> str:
        return _digest(self.params())

    @property
    def tutor_options(self) -> dict[str, float]:
        return {k: self.config[k] for k in ("helix_duration", "helix_turns", "drag_speed")}

    @property
    def teach_key(self) -> str:
        """Tasks with the same taught session (setup, scene, seed, tutor, code) share its teaching."""
        p = self.params()
        return _digest(
            {k: p[k] for k in ("setup", "scene_sha256", "seed", "repetition", "version")} | self.tutor_options
        )

    @property
    def baseline_key(self) -> str | None:
        if not self.config.get("baseline"):
            return None
        return _digest(
            {"teach": self.teach_key, **{k: self.config[k] for k in ("training_points", "interpolation_points")}}
        )


def _digest(obj: Any) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True, separators=(",", ":")).encode()).hexdigest()[:16]


def _option_combinations(spec: SweepSpec, learner: str) -> Iterator[dict[str, Any]]:
    axes = spec.option_axes.get(learner, {})
    fixed = spec.options.get(learner, {})
    for values in itertools.product(*axes.values()):
        yield {**fixed, **dict(zip(axes, values, strict=True))}


def expand(spec: SweepSpec) -> list[SweepTask]:
    """Every task of the grid, in a stable order (setup, config, learner, options, seed, rep)."""
    from flexirob_core import __version__

    defaults = {k: o.default for k, o in OPTIONS[spec.experiment].items()}
    tasks: list[SweepTask] = []
    setups: tuple[str | None, ...] = spec.setups or (None,)
    for setup in setups:
        for cvalues in itertools.product(*spec.config_axes.values()):
            config = {**defaults, **spec.config, **dict(zip(spec.config_axes, cvalues, strict=True))}
            if spec.budget is not None:  # only when given: the keys of specs without one stay as they were
                config["budget"] = spec.budget
            for learner in spec.learners:
                for opts in _option_combinations(spec, learner):
                    for seed in spec.seeds:
                        for rep in range(spec.repetitions):
                            tasks.append(
                                SweepTask(
                                    experiment=spec.experiment,
                                    setup=setup,
                                    learner=learner,
                                    seed=seed,
                                    repetition=rep,
                                    config=config,
                                    options=opts,
                                    version=__version__,
                                    scene_text=spec.scene_texts.get(setup, "") if setup else "",
                                )
                            )
    return tasks


# ---------------------------------------------------------------------------------------------
# what a worker runs


def worker_name() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def _check_version(task: SweepTask) -> None:
    """A result is keyed by the client's code version: a worker running another one must refuse."""
    from flexirob_core import __version__

    if __version__ != task.version:
        raise SweepError(f"worker {worker_name()} runs flexirob {__version__}, the sweep needs {task.version}")


@dataclass
class TaughtSetup:
    """A session the virtual tutor taught, and the wall time it took (s)."""

    session: Any  # flexirob_core.persistence.session.Session
    teach_s: float
    teach_cpu_s: float  # CPU time of the worker process (s): what the work costs, whatever the load
    reused: bool = False  # read from DIR/taught/ (an earlier run taught it; the times are that run's)


def _scene(setup: str, text: str):
    from flexirob_core.cell.scene import parse_scene

    return parse_scene(tomllib.loads(text), Path(f"<sweep scene {setup}>"))


def teach_setup(setup: str, scene_text: str, seed: int, tutor: dict[str, float]) -> TaughtSetup:
    """The virtual tutor teaches the scene given as TOML text, as pipeline.teach does for a file,
    with the tutor's timing options and the helix phase drawn from ``seed``."""
    from flexirob_core.cell.workcell import WorkCell
    from flexirob_core.persistence.session import Session
    from flexirob_core.teaching.tutor import TutorScript, VirtualTutor

    t0, c0 = time.perf_counter(), time.process_time()
    scene = _scene(setup, scene_text)
    rng = np.random.default_rng(seed)
    script = TutorScript(helix_phase=float(rng.uniform(0, 2 * np.pi)), **tutor)
    cell = WorkCell(scene)
    try:
        cell.run(0.1)
        VirtualTutor(cell, script).teach_all()
        session = Session(
            scene_name=scene.name,
            scene_text=scene_text,
            robot=cell.robot.spec.name,
            areas=list(cell.recorder.areas),
            events=list(cell.interaction.events),
        )
    finally:
        cell.close()
    return TaughtSetup(session, time.perf_counter() - t0, time.process_time() - c0)


def _points(session, seed: int, training_points: int, interpolation_points: int):
    """The protocol's seeded points, keeping the first k of each area (the approach always)."""
    from flexirob_core.evaluation.protocol import APPROACH, evaluation_boxes, evaluation_points

    boxes = evaluation_boxes(session.areas)
    kept: list[tuple[str, np.ndarray]] = []
    count: dict[str, int] = {}
    for area, x in evaluation_points(boxes, seed):
        limit = interpolation_points if area == "interpolation" else training_points
        count[area] = count.get(area, 0) + 1
        if area == APPROACH or count[area] <= limit:
            kept.append((area, x))
    return boxes, kept


def _execute(session, points, learner=None):
    """Run the points on a fresh work cell with the learner's postures (None: the home posture)."""
    from flexirob_core.cell.workcell import WorkCell
    from flexirob_core.evaluation.pipeline import scene_from_session
    from flexirob_core.evaluation.protocol import run_points

    cell = WorkCell(scene_from_session(session))
    cell.collision_distance = False  # only contacts are counted, as in pipeline.evaluate
    try:
        home = cell.robot.home.copy()
        source = learner.predict_one if learner is not None else (lambda x: home)
        cell.run(0.05)
        return run_points(cell, source, points, learner.reset if learner is not None else None)
    finally:
        cell.close()


@dataclass
class BaselineRun:
    run: Any  # flexirob_core.evaluation.protocol.EvaluationRun
    baseline_s: float
    baseline_cpu_s: float


def run_baseline(taught: TaughtSetup, seed: int, training_points: int, interpolation_points: int) -> BaselineRun:
    """The untaught baseline (null-space target = home posture) on the task's points."""
    t0, c0 = time.perf_counter(), time.process_time()
    _, points = _points(taught.session, seed, training_points, interpolation_points)
    run = _execute(taught.session, points)
    return BaselineRun(run, time.perf_counter() - t0, time.process_time() - c0)


def run_table2_cell(task: SweepTask, taught: TaughtSetup, baseline: BaselineRun | None) -> dict:
    """Train ``task.learner`` on the taught session, run the protocol; the task's result."""
    from flexirob_core.evaluation.pipeline import train
    from flexirob_core.evaluation.protocol import summarise

    _check_version(task)
    t0, c0 = time.perf_counter(), time.process_time()
    session = dataclasses.replace(taught.session)
    model, fit = train(session, task.learner, seed=task.seed, budget=task.config.get("budget"), **task.options)
    t1 = time.perf_counter()
    boxes, points = _points(session, task.seed, task.config["training_points"], task.config["interpolation_points"])
    learned = _execute(session, points, model)
    areas = summarise(learned, baseline.run if baseline is not None else None)
    t2 = time.perf_counter()
    metrics: dict[str, Any] = {
        "n_samples": session.sample_count,
        "epochs": fit.epochs,
        "mse": fit.mse,
        "mse_rad": fit.mse_rad,
        "converged": fit.converged,
    }
    for area, a in areas.items():
        for k in ("error_mm_mean", "error_mm_std", "collisions", "trajectories", "stopped", "baseline_collisions"):
            metrics[f"{area}_{k}"] = a.get(k)
    metrics |= {
        "teach_s": taught.teach_s,
        "teach_cpu_s": taught.teach_cpu_s,
        "teach_reused": taught.reused,
        "baseline_s": baseline.baseline_s if baseline is not None else None,
        "baseline_cpu_s": baseline.baseline_cpu_s if baseline is not None else None,
        "train_s": t1 - t0,
        "eval_s": t2 - t1,
    }
    detail = {
        "points": [len(a) for a in session.areas],
        "area_names": [a.name for a in session.areas],
        "areas": areas,
        "boxes": {n: {"min": b.min.tolist(), "max": b.max.tolist()} for n, b in boxes.items()},
    }
    metrics["cpu_s"] = time.process_time() - c0
    return _result(task, metrics, detail, time.perf_counter() - t0)


def _study_config(task: SweepTask):
    from flexirob_core.study.experiments import StudyConfig

    c = task.config
    learners = (task.learner,) if task.learner not in FIXED_MODELS else ()
    return StudyConfig(
        learners=learners,
        seeds=1,
        minutes=c["minutes"],
        generalization_minutes=c["generalization_minutes"],
        tracking_minutes=c["tracking_minutes"],
        mode=c["mode"],
        noise_m=c["noise_mm"] / 1e3,
        delay_s=c["delay_ms"] / 1e3,
        overrides={task.learner: task.options} if task.options else {},
        robustness=c["robustness"],
        tracking=c["tracking"],
    )


def _durations(s: dict | None) -> list[float]:
    return list(s.get("asterisk_durations_s", [])) if s else []


def run_study_task(task: SweepTask) -> dict:
    """One learner (experiments 1–4) or one fixed model (A, B, C) of the study for one seed."""
    from flexirob_core.study.experiments import run_fixed, run_learner

    _check_version(task)
    t0, c0 = time.perf_counter(), time.process_time()
    cfg = _study_config(task)
    if task.learner in FIXED_MODELS:
        raw = run_fixed(task.learner, task.seed, cfg)
        gen = raw["summary"].get("B")
    else:
        raw = run_learner(task.learner, task.seed, cfg)
        gen = raw["summary"].get("B_generalization")
    s = raw["summary"]
    a, c, rob = s.get("A"), s.get("C"), s.get("B_learning")
    d_a, d_rob = _durations(a), _durations(rob)
    metrics = {
        "first_asterisk_s": d_a[0] if d_a else None,
        "final_asterisk_s": d_a[-1] if d_a else None,
        "median_asterisk_s": float(np.median(d_a)) if d_a else None,
        "asterisks_A": a["asterisks"] if a else None,
        "reaches_A": a["reaches"] if a else None,
        "generalization_asterisks": gen["asterisks"] if gen else None,
        "generalization_reaches": gen["reaches"] if gen else None,
        "tracking_error_mm": c["tracking_error_mm"] if c else None,
        "robustness_first_asterisk_s": d_rob[0] if d_rob else None,
        "robustness_final_asterisk_s": d_rob[-1] if d_rob else None,
        "update_ms_median": a.get("update_ms_median") if a else None,
        "sim_wall_s": sum(x["wall_s"] for x in s.values()),
        "cpu_s": time.process_time() - c0,
    }
    return _result(task, metrics, {"summary": s, "n_samples_A": raw.get("n_samples_A")}, time.perf_counter() - t0)


def _jsonable(v: Any) -> Any:
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_jsonable(x) for x in v]
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None  # JSON has no NaN; an empty area's error is "no value"
    return v


def _result(task: SweepTask, metrics: dict, detail: dict, wall_s: float) -> dict:
    return _jsonable(
        {
            "key": task.key,
            "params": task.params(),
            "metrics": metrics,
            "wall_s": wall_s,
            "worker": worker_name(),
            "finished": datetime.now(UTC).isoformat(timespec="seconds"),
            "detail": detail,
        }
    )


# ---------------------------------------------------------------------------------------------
# the result folder


PARAM_COLUMNS = ("key", "experiment", "setup", "learner", "seed", "repetition")
TAIL_COLUMNS = ("wall_s", "worker", "version", "finished")


def row_of(result: dict) -> dict[str, Any]:
    """One flat table row: the task's parameters, its metrics, its wall time and worker."""
    p = result["params"]
    row: dict[str, Any] = {"key": result["key"], **{k: p[k] for k in PARAM_COLUMNS[1:]}}
    row |= {f"config.{k}": v for k, v in p["config"].items()}
    row |= {f"option.{k}": v for k, v in p["options"].items()}
    row |= result["metrics"]
    row |= {"wall_s": result["wall_s"], "worker": result["worker"], "version": p["version"]}
    row["finished"] = result["finished"]
    return row


def write_text(path: Path, text: str) -> None:
    """Write ``text`` atomically, readable as the umask allows (a temp file is created 0600, but
    a sweep's results are meant to be shared with the people reading them)."""
    from flexirob_core.persistence.atomic_file import atomic_write

    umask = os.umask(0)
    os.umask(umask)
    with atomic_write(path, "w", SweepError) as f:
        os.fchmod(f.fileno(), 0o666 & ~umask)
        f.write(text)


class ResultStore:
    """DIR/raw/<key>.json per finished task (written atomically), DIR/results.csv the table,
    DIR/failed/<key>.json for tasks that raised (retried by the next run), and
    DIR/taught/<teach key>.flexirob + .json: each taught Table II session with its teaching
    times, so that a later run into the folder (more learners, more points) trains on the same
    sessions without teaching them again (≈ 1 CPU-min per setup and seed)."""

    def __init__(self, out_dir: str | os.PathLike[str]) -> None:
        self.dir = Path(out_dir)
        if self.dir.exists() and not self.dir.is_dir():
            raise SweepError(f"{self.dir}: is a file, not a folder")
        try:
            (self.dir / "raw").mkdir(parents=True, exist_ok=True)
            (self.dir / "failed").mkdir(exist_ok=True)
        except OSError as exc:
            raise SweepError(f"{self.dir}: cannot create the output folder: {exc.strerror or exc}") from None
        self.results: dict[str, dict] = {}
        for f in sorted((self.dir / "raw").glob("*.json")):
            try:
                r = json.loads(f.read_text(encoding="utf-8"))
            except (OSError, ValueError):
                continue  # unreadable (never written by us: writes are atomic): the task reruns
            if isinstance(r, dict) and r.get("key") == f.stem:
                self.results[f.stem] = r

    def __contains__(self, key: str) -> bool:
        return key in self.results

    def _write(self, path: Path, text: str) -> None:
        write_text(path, text)

    def add(self, result: dict) -> None:
        key = result["key"]
        self._write(self.dir / "raw" / f"{key}.json", json.dumps(result, indent=1) + "\n")
        self.results[key] = result
        (self.dir / "failed" / f"{key}.json").unlink(missing_ok=True)

    def fail(self, task: SweepTask, error: str) -> None:
        doc = {"key": task.key, "params": task.params(), "error": error, "worker": None}
        self._write(self.dir / "failed" / f"{task.key}.json", json.dumps(doc, indent=1) + "\n")

    def taught(self, teach_key: str) -> TaughtSetup | None:
        """The session an earlier run taught under ``teach_key``, or None if there is none or it
        does not load (a damaged file is taught again, never trusted)."""
        from flexirob_core.persistence.session import load_session

        base = self.dir / "taught" / teach_key
        meta_path = base.with_suffix(".json")
        if not meta_path.is_file():
            return None
        try:
            meta = json.loads(meta_path.read_text(encoding="utf-8"))
            if meta.get("teach_key") != teach_key:
                return None
            session = load_session(base.with_suffix(".flexirob"))
            return TaughtSetup(session, float(meta["teach_s"]), float(meta["teach_cpu_s"]), reused=True)
        except (OSError, ValueError, KeyError, TypeError, AttributeError, FlexirobError):
            return None

    def add_taught(self, teach_key: str, taught: TaughtSetup) -> None:
        """Keep a taught session (the session file first: its .json marks it complete)."""
        from flexirob_core.persistence.session import save_session

        base = self.dir / "taught" / teach_key
        base.parent.mkdir(exist_ok=True)
        save_session(taught.session, base.with_suffix(".flexirob"))
        meta = {"teach_key": teach_key, "teach_s": taught.teach_s, "teach_cpu_s": taught.teach_cpu_s}
        self._write(base.with_suffix(".json"), json.dumps(meta, indent=1) + "\n")

    def write_spec(self, text: str) -> None:
        self._write(self.dir / "spec.toml", text)

    def write_table(self, tasks: list[SweepTask]) -> Path:
        """results.csv: one row per finished task of ``tasks``, in the grid's order."""
        import csv
        import io

        rows = [row_of(self.results[t.key]) for t in tasks if t.key in self.results]
        columns: list[str] = []
        for r in rows:
            columns += [c for c in r if c not in columns and c not in TAIL_COLUMNS]
        columns += list(TAIL_COLUMNS)
        buf = io.StringIO()
        w = csv.DictWriter(buf, columns, lineterminator="\n")
        w.writeheader()
        w.writerows(rows)
        path = self.dir / "results.csv"
        self._write(path, buf.getvalue())
        return path
