"""The learner interface: the mapping end-effector position x (3, m) → joint angles q (7, rad).

Every learner of flexirob (the BPDC reservoir, the ridge echo-state network, and the online
regressors of the iCub study) implements :class:`Learner`, so the teaching tool, the training
worker, sessions and the evaluation treat them alike.

A learner may be stateful (a recurrent network has an internal state): ``predict_one`` advances
that state by one step, ``reset`` returns it to its initial value, ``predict`` runs a whole
sequence from a reset state. Parameters export as a JSON-able ``dict`` of configuration plus a
``dict`` of numpy arrays (no pickle), and import back exactly.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import time
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from flexirob_core import limits
from flexirob_core.errors import DatasetError, LearnerError, TrainingError


@dataclass(frozen=True)
class FitProgress:
    """One progress report of a fit: the epoch just finished and its evaluation MSE.

    ``mse`` is in the learner's normalised output units (see the learner's docstring);
    ``mse_rad`` is the same error in radians² (mean over joints and samples).
    """

    epoch: int
    max_epochs: int
    mse: float
    mse_rad: float
    elapsed_s: float
    budget_s: float | None = None  # the fit's wall-time budget, s (None: no budget)

    def budget_words(self) -> str:
        """The time in words: "3.2 s of the 20 s budget" (or "3.2 s" without a budget)."""
        if self.budget_s is None:
            return f"{self.elapsed_s:.1f} s"
        return f"{self.elapsed_s:.1f} s of the {self.budget_s:g} s budget"


#: Why a fit stopped (:attr:`FitResult.stop_reason`).
STOP_CRITERION = "criterion"  # the MSE went below the learner's criterion
STOP_EPOCHS = "epochs"  # the epoch cap was reached before the criterion
STOP_BUDGET = "budget"  # the wall-time budget ran out before the criterion
STOP_DONE = "done"  # a learner without a criterion made all its passes

TRY_INSTEAD = (
    "try more or cleaner samples (spread over each area, none taken while colliding), "
    "or the esn-ridge learner (--learner esn-ridge), which fits in one pass"
)
"""What to try when a fit does not meet its criterion (part of :meth:`FitResult.describe`)."""


@dataclass(frozen=True)
class FitResult:
    """Outcome of :meth:`Learner.fit`.

    ``mse`` / ``mse_rad`` are those of the model the learner keeps: the epoch that met the
    criterion, or — when the fit stopped without meeting it — the best epoch so far
    (``best_epoch``). ``epochs`` counts the epochs run. ``stop_reason`` is one of
    :data:`STOP_CRITERION`, :data:`STOP_EPOCHS`, :data:`STOP_BUDGET`, :data:`STOP_DONE` (empty
    in results written before it existed); :meth:`describe` says it in words.
    """

    epochs: int
    mse: float
    mse_rad: float
    converged: bool
    seconds: float
    samples: int
    mse_history: tuple[float, ...] = ()
    stop_reason: str = ""
    mse_threshold: float | None = None  # the learner's criterion (normalised MSE), if it has one
    budget_s: float | None = None  # the fit's wall-time budget, s (None: no budget)
    best_epoch: int = 0  # the epoch whose model is kept (0: the last one)
    samples_seen: int | None = None  # samples an online pass took before the budget ran out (None: all)

    def describe(self) -> str:
        """The outcome in words: met or not, by how much (MSE reached vs criterion), what to try."""
        epochs = f"{self.epochs} epoch" if self.epochs == 1 else f"{self.epochs} epochs"
        took = f"{self.seconds:.1f} s"
        if self.budget_s is not None:
            took += f" of the {self.budget_s:g} s budget"
        mse = f"MSE {self.mse:.3f} (normalised), {self.mse_rad:.4f} rad²"
        thr = self.mse_threshold
        if self.converged and self.stop_reason != STOP_BUDGET:
            if thr is None:
                return f"trained in {epochs}: {mse}, {took}"
            first = " after the first pass over the data" if self.epochs == 1 else ""
            return f"trained in {epochs} (the criterion MSE < {thr:g} was met{first}): {mse}, {took}"
        if self.stop_reason == STOP_BUDGET:
            why = f"the {self.budget_s:g} s time budget ran out after {epochs}"
        else:
            why = f"it stopped at the epoch cap of {epochs}"
        if self.samples_seen is not None and self.samples_seen < self.samples:
            why += f" and {self.samples_seen} of {self.samples} samples"
        if thr is None:
            return (
                f"training stopped before the end: {why}; {mse}, {took}; the model of the samples seen is kept. "
                f"Give a larger budget (--budget) or fewer samples, or {TRY_INSTEAD.split(', or ', 1)[1]}"
            )
        best = f"epoch {self.best_epoch}" if self.best_epoch else "the last epoch"
        gap = self.mse - thr
        ratio = f", {self.mse / thr:.1f}× the criterion" if thr > 0 else ""
        larger = "; a larger budget (--budget) may help too" if self.stop_reason == STOP_BUDGET else ""
        return (
            f"the criterion was not met — {why}. The best model ({best}) reached MSE {self.mse:.3f} "
            f"against the criterion {thr:g} ({gap:.3f} above it{ratio}) and is kept ({self.mse_rad:.4f} rad², "
            f"{took}). To meet it, {TRY_INSTEAD}{larger}"
        )


FIT_CLOCK: Callable[[], float] = time.perf_counter
"""The wall clock a :class:`Budget` counts on unless it is given one (tests put a fake one here)."""


class BudgetSpent(Exception):
    """Raised inside a fit by :meth:`Budget.check` once the budget is spent (the learner catches it)."""


def check_budget(seconds: float | None, what: str = "budget") -> float | None:
    """``seconds`` as a float within ``0 < s ≤ limits.FIT_MAX_BUDGET_S`` (None: no budget); else LearnerError."""
    if seconds is None:
        return None
    if isinstance(seconds, bool) or not isinstance(seconds, (int, float)):
        raise LearnerError(f"{what} must be a number of seconds, got {type(seconds).__name__} {seconds!r}")
    s = float(seconds)
    if not (math.isfinite(s) and 0.0 < s <= limits.FIT_MAX_BUDGET_S):
        raise LearnerError(f"{what} must be in (0, {limits.FIT_MAX_BUDGET_S:g}] s, got {seconds!r}")
    return s


class Budget:
    """A fit's wall-time budget: ``seconds`` (None: unlimited) counted on ``clock`` from :meth:`start`.

    A learner's ``fit(..., budget=...)`` takes a number of seconds or a Budget (tests pass one with
    a fake clock), turns it into a started Budget with :meth:`of`, and calls :meth:`check`
    between units of work (an epoch, a chunk of a sweep, a sample): once the budget is spent it
    raises :class:`BudgetSpent`, and the learner stops and keeps its best model so far.
    """

    def __init__(self, seconds: float | None = None, clock: Callable[[], float] | None = None) -> None:
        self.seconds = check_budget(seconds)
        self.clock = clock or FIT_CLOCK
        self._t0 = self.clock()

    @classmethod
    def of(cls, budget: Budget | float | None) -> Budget:
        b = budget if isinstance(budget, Budget) else cls(budget)
        b.start()
        return b

    def start(self) -> None:
        self._t0 = self.clock()

    def elapsed(self) -> float:
        return self.clock() - self._t0

    @property
    def spent(self) -> bool:
        return self.seconds is not None and self.elapsed() >= self.seconds

    def check(self) -> None:
        """Raise :class:`BudgetSpent` if the budget is spent."""
        if self.seconds is not None and self.elapsed() >= self.seconds:
            raise BudgetSpent

    def progress(self, epoch: int, max_epochs: int, mse: float, mse_rad: float) -> FitProgress:
        """A progress report stamped with the elapsed time and this budget."""
        return FitProgress(epoch, max_epochs, mse, mse_rad, self.elapsed(), self.seconds)


def fit_within(
    learner: Learner,
    x: np.ndarray,
    q: np.ndarray,
    progress: ProgressCallback | None = None,
    budget: Budget | float | None = None,
) -> FitResult:
    """``learner.fit`` with a budget, also for a learner whose ``fit`` takes no ``budget``.

    Such a learner (written before budgets existed, docs/extending.md) is stopped from its
    progress callback once the budget is spent: a :class:`TrainingError` saying so."""
    if budget is None:
        return learner.fit(x, q, progress)
    if "budget" in inspect.signature(learner.fit).parameters:
        return learner.fit(x, q, progress, budget=budget)
    b = Budget.of(budget)

    def guarded(p: FitProgress) -> None:
        if progress is not None:
            progress(dataclasses.replace(p, budget_s=b.seconds))
        if b.spent:
            raise TrainingError(f"{learner.name}: the {b.seconds:g} s time budget ran out after epoch {p.epoch}")

    return learner.fit(x, q, guarded)


ProgressCallback = Callable[[FitProgress], None]
"""Called after every epoch. Raising :class:`~flexirob_core.errors.TrainingCancelled` from it
stops the fit (the learner is then left unfitted)."""


MIN_SAMPLES = 10


def validate_dataset(x: np.ndarray, q: np.ndarray, n_in: int = 3, n_out: int = 7) -> tuple[np.ndarray, np.ndarray]:
    """Check a dataset and return it as float64 arrays; raise :class:`DatasetError` naming the problem."""
    x = np.asarray(x)
    q = np.asarray(q)
    if x.size == 0 or q.size == 0:
        raise DatasetError("the dataset is empty (no samples)")
    if x.ndim != 2 or x.shape[1] != n_in:
        raise DatasetError(f"x must have shape (n, {n_in}), got {x.shape}")
    if q.ndim != 2 or q.shape[1] != n_out:
        raise DatasetError(f"q must have shape (n, {n_out}), got {q.shape}")
    if x.shape[0] != q.shape[0]:
        raise DatasetError(f"x has {x.shape[0]} samples but q has {q.shape[0]}")
    if not (np.issubdtype(x.dtype, np.number) and np.issubdtype(q.dtype, np.number)):
        raise DatasetError("x and q must be numeric arrays")
    x = x.astype(np.float64)
    q = q.astype(np.float64)
    for name, a in (("x", x), ("q", q)):
        bad = ~np.isfinite(a)
        if bad.any():
            row = int(np.argwhere(bad)[0][0])
            raise DatasetError(f"{name} contains NaN or inf (first at sample {row})")
    if x.shape[0] < MIN_SAMPLES:
        raise DatasetError(f"too few samples: {x.shape[0]} (at least {MIN_SAMPLES} are needed)")
    return x, q


class Learner(ABC):
    """Interface of every x → q learner. See the module docstring."""

    #: Registry name used on the command line and in session files.
    name: ClassVar[str]

    if TYPE_CHECKING:
        # The constructor contract every learner keeps (each defines its own ``__init__``): its
        # config dataclass or None (the defaults), plus keyword overrides of that config's fields
        # (``seed=…``, …) as :func:`configure` applies them. Declared for the type checker only.
        def __init__(self, config: Any = None, **overrides: Any) -> None: ...

    @abstractmethod
    def fit(
        self,
        x: np.ndarray,
        q: np.ndarray,
        progress: ProgressCallback | None = None,
        *,
        budget: Budget | float | None = None,
    ) -> FitResult:
        """Train on samples x (n×3, m) → q (n×7, rad), in the given order.

        ``budget``: wall-time budget in seconds (or a :class:`Budget`; None: none). A fit that
        runs out of it stops and keeps its best model so far; its result says so
        (``stop_reason`` :data:`STOP_BUDGET`, :meth:`FitResult.describe`)."""

    @abstractmethod
    def reset(self) -> None:
        """Return the internal state (if any) to its initial value."""

    @abstractmethod
    def predict_one(self, x: np.ndarray) -> np.ndarray:
        """Predict q (7,) for one x (3,), advancing the internal state by one step."""

    def predict(self, x: np.ndarray) -> np.ndarray:
        """Predict q (n×7) for the sequence x (n×3), starting from a reset state.

        (Learners with other dimensions set ``n_in``; their outputs have their own size.)"""
        x = np.asarray(x, dtype=np.float64)
        n_in = getattr(self, "n_in", None) or 3
        if x.ndim != 2 or x.shape[1] != n_in:
            raise LearnerError(f"x must have shape (n, {n_in}), got {x.shape}")
        self.reset()
        return np.array([self.predict_one(xi) for xi in x]).reshape(len(x), -1)

    @property
    @abstractmethod
    def is_fitted(self) -> bool:
        """True once :meth:`fit` has completed."""

    @abstractmethod
    def export_params(self) -> tuple[dict, dict[str, np.ndarray]]:
        """Return (JSON-able config and metadata, named arrays) that :meth:`import_params` restores."""

    @classmethod
    @abstractmethod
    def import_params(cls, config: dict, arrays: dict[str, np.ndarray]) -> Learner:
        """Rebuild a learner from :meth:`export_params` output; raise :class:`LearnerError` if invalid."""

    @classmethod
    def check_params_bounds(cls, config: object, shapes: dict[str, tuple[tuple[int, ...], np.dtype]]) -> None:
        """Refuse declared sizes beyond ``flexirob_core.limits`` before anything is constructed.

        ``config``: exported parameters or construction options (any JSON-like nesting);
        ``shapes``: array name → (shape, dtype) as declared (e.g. by .npy headers). Checked:
        every integer option named in ``LEARNER_SIZE_BOUNDS`` (n_reservoir, n_features,
        pop_size, …), or named ``n_*`` / ``*_size``, within its bound; the nesting depth; the
        number of arrays and their bytes together. Called by the session and model loaders
        before :meth:`import_params`; a learner may extend it.
        """
        check_config_bounds(config, cls.name if hasattr(cls, "name") else "learner")
        if len(shapes) > limits.MODEL_MAX_ARRAYS:
            raise LearnerError(f"{len(shapes)} parameter arrays, more than the limit of {limits.MODEL_MAX_ARRAYS}")
        total = 0
        for key, (shape, dtype) in shapes.items():
            if len(shape) > limits.NPY_MAX_NDIM or any(int(d) < 0 for d in shape):
                raise LearnerError(f"parameter array {key!r} has shape {tuple(shape)}, which is not allowed")
            total += math.prod(int(d) for d in shape) * np.dtype(dtype).itemsize
            if total > limits.MODEL_MAX_BYTES:
                raise LearnerError(
                    f"parameter arrays declare more than the {limits.MODEL_MAX_BYTES} byte limit (at {key!r})"
                )


def configure(config, default_cls: type, overrides: dict, learner: str):
    """The learner's config dataclass: ``config`` (or the defaults) with keyword overrides.

    An unknown option becomes a :class:`LearnerError` naming the learner, not a TypeError.
    """
    cfg = config or default_cls()
    if overrides:
        # JSON (session files, exported parameters) has lists where the frozen configs keep tuples.
        overrides = {k: tuple(v) if isinstance(v, list) else v for k, v in overrides.items()}
        try:
            cfg = dataclasses.replace(cfg, **overrides)
        except TypeError as exc:
            raise LearnerError(f"bad {learner} option: {exc}") from None
    return cfg


def checked_arrays(arrays: dict[str, np.ndarray], shapes: dict[str, tuple[int, ...]]) -> dict[str, np.ndarray]:
    """Copies of the named arrays as float64, checked for presence, shape and finiteness."""
    out = {}
    for key, shape in shapes.items():
        if key not in arrays:
            raise LearnerError(f"parameter array {key!r} is missing")
        a = np.asarray(arrays[key])
        if a.shape != shape:
            raise LearnerError(f"parameter array {key!r} has shape {a.shape}, expected {shape}")
        if not np.issubdtype(a.dtype, np.number) or not np.all(np.isfinite(a)):
            raise LearnerError(f"parameter array {key!r} is not finite numbers")
        out[key] = np.array(a, dtype=np.float64)
    return out


def check_config_bounds(config: object, learner: str) -> None:
    """Size options anywhere in ``config`` within ``flexirob_core.limits``; LearnerError names the option."""

    def walk(v: object, where: str, depth: int) -> None:
        if depth > limits.LEARNER_MAX_CONFIG_DEPTH:
            raise LearnerError(
                f"{learner}: {where or 'config'} is nested more than {limits.LEARNER_MAX_CONFIG_DEPTH} deep"
            )
        if isinstance(v, dict):
            for k, item in v.items():
                key = str(k)
                path = f"{where}.{key}" if where else key
                if isinstance(item, (int, float)) and not isinstance(item, bool):
                    _check_size_option(key, item, path, learner)
                else:
                    walk(item, path, depth + 1)
        elif isinstance(v, (list, tuple)):
            for i, item in enumerate(v):
                walk(item, f"{where}[{i}]", depth + 1)

    walk(config, "", 0)


def _check_size_option(key: str, value: float, where: str, learner: str) -> None:
    bound = limits.LEARNER_SIZE_BOUNDS.get(key)
    if bound is None and (key.startswith("n_") or key.endswith("_size")) and key != "n_updates":
        bound = limits.LEARNER_GENERIC_SIZE_MAX
    if bound is not None and not (math.isfinite(value) and value <= bound):
        raise LearnerError(f"{learner}: option {where} = {value!r} exceeds its limit of {bound}")


def fit_result_to_json(r: FitResult) -> dict:
    d = dataclasses.asdict(r)
    d["mse_history"] = list(r.mse_history)
    return d


def fit_result_from_json(d: dict) -> FitResult:
    try:
        return FitResult(**{**d, "mse_history": tuple(d.get("mse_history", ()))})
    except TypeError as exc:
        raise LearnerError(f"bad fit result in parameters: {exc}") from None


_REGISTRY: dict[str, type[Learner]] = {}


def register_learner(cls: type[Learner]) -> type[Learner]:
    """Class decorator: make a learner available by its ``name``."""
    _REGISTRY[cls.name] = cls
    return cls


def learner_class(name: str) -> type[Learner]:
    """The learner class registered under ``name``; raise :class:`LearnerError` listing the known ones."""
    _load_builtin_learners()
    try:
        return _REGISTRY[name]
    except KeyError:
        known = ", ".join(sorted(_REGISTRY))
        raise LearnerError(f"unknown learner {name!r} (known: {known})") from None


def learner_names() -> list[str]:
    _load_builtin_learners()
    return sorted(_REGISTRY)


def _load_builtin_learners() -> None:
    # Imported lazily so that importing the interface does not import every learner.
    import importlib

    for module in ("reservoir", "esn_ridge", "issgpr", "lwpr", "xcsf"):
        try:
            importlib.import_module(f"{__package__}.{module}")
        except ModuleNotFoundError as exc:  # a learner module not written yet
            if exc.name != f"{__package__}.{module}":
                raise
