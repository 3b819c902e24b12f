"""Online regressors with Jacobians: the learner interface of the iCub study (SPEC §11).

The study's learners (ISSGPR, LWPR, XCSF) learn a smooth map y = f(x) one sample at a time —
on the arm, the tool tip position y (3, m) as a function of the joint angles x = q (7, rad) —
and give the Jacobian ∂f/∂x with each prediction, which the reaching controller inverts.

The same objects are :class:`~flexirob_core.learning.base.Learner` s, so they also plug into the
teaching tool as x → q maps: ``fit`` there simply streams the dataset through :meth:`update`
(in the given order, ``epochs`` times) and reports progress per pass.
"""

from __future__ import annotations

import time
from abc import abstractmethod

import numpy as np

from flexirob_core.errors import LearnerError, TrainingError
from flexirob_core.learning.base import (
    STOP_BUDGET,
    STOP_DONE,
    Budget,
    BudgetSpent,
    FitResult,
    Learner,
    ProgressCallback,
    validate_dataset,
)

#: Samples the error of a budget-stopped fit is measured on (evenly spaced over those seen), so
#: that measuring it costs a bounded time after the budget ran out.
BUDGET_EVAL_SAMPLES = 1000


def as_vector(v: np.ndarray, n: int | None, what: str, learner: str) -> np.ndarray:
    """v as a finite float vector of length n (any length if n is None), else LearnerError."""
    a = np.asarray(v, dtype=np.float64).reshape(-1)
    if n is not None and a.shape != (n,):
        raise LearnerError(f"{learner}: {what} must have {n} elements, got shape {np.shape(v)}")
    if a.size == 0 or not np.all(np.isfinite(a)):
        raise LearnerError(f"{learner}: {what} must be non-empty and finite (no NaN/inf)")
    return a


class OnlineLearner(Learner):
    """A regressor updated one sample at a time, predicting values and Jacobians.

    Subclasses set ``n_in``/``n_out`` (from the constructor, or from the first sample) and
    implement :meth:`update` and :meth:`predict_with_jacobian`.
    """

    n_in: int | None = None
    n_out: int | None = None
    #: Passes through the data that ``fit`` makes (the study learns online, in one pass).
    fit_passes: int = 1

    @abstractmethod
    def update(self, x: np.ndarray, y: np.ndarray) -> None:
        """Learn from one sample x (n_in,) → y (n_out,)."""

    @abstractmethod
    def predict_with_jacobian(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(y (n_out,), J (n_out, n_in)) with J = ∂f/∂x at x."""

    @property
    @abstractmethod
    def n_updates(self) -> int:
        """How many samples the learner has seen (0 = empty model)."""

    def expect_inputs_in(self, lo: np.ndarray, hi: np.ndarray) -> None:
        """Tell an empty learner the box its inputs will stay in (e.g. the joint limits the arm clips to).

        Learners that scale their inputs onto a fixed range (XCSF) use it instead of guessing the
        range from the first samples; the others do not need it and ignore it.
        """

    @classmethod
    def _rebuild(cls, config: dict) -> tuple[OnlineLearner, int]:
        """A fresh learner from exported ``config`` and its update count (arrays not yet loaded)."""
        try:
            return cls(**dict(config["config"])), int(config.get("n_updates", 0))
        except (KeyError, TypeError, ValueError) as exc:
            raise LearnerError(f"bad {cls.name} parameters: {exc}") from None

    # --- the Learner interface (static maps: no internal state to reset) --------------------
    @property
    def is_fitted(self) -> bool:
        return self.n_updates > 0

    def reset(self) -> None:
        pass

    def predict_one(self, x: np.ndarray) -> np.ndarray:
        if not self.is_fitted:
            raise LearnerError(f"{self.name}: predict before any update")
        return self.predict_with_jacobian(np.asarray(x, float))[0]

    def _prepare_batch(self, x: np.ndarray, q: np.ndarray) -> None:
        """Before a batch :meth:`fit` streams the (validated) dataset into an empty learner: take
        what streaming alone would guess from the first samples from the whole dataset instead
        (XCSF its input range, ISSGPR its length scales and prior mean). Default: nothing."""

    def fit(
        self,
        x: np.ndarray,
        q: np.ndarray,
        progress: ProgressCallback | None = None,
        *,
        budget: Budget | float | None = None,
    ) -> FitResult:
        """Stream the dataset through :meth:`update` (``fit_passes`` times), then measure the error.

        With a ``budget`` (s) the stream stops at the sample where it is spent and keeps the model
        of the samples seen; its error is then measured on at most :data:`BUDGET_EVAL_SAMPLES` of
        them, evenly spaced (``samples_seen`` in the result says how far it got)."""
        x, q = validate_dataset(x, q, n_in=self.n_in or np.shape(x)[-1], n_out=self.n_out or np.shape(q)[-1])
        clock = Budget.of(budget)
        if self.n_updates == 0:
            self._prepare_batch(x, q)
        t0 = time.perf_counter()
        scale = np.var(q, axis=0).sum() or 1.0
        mse_rad = float("nan")
        history: list[float] = []
        seen = len(x)
        passes = 0
        for p in range(1, self.fit_passes + 1):
            k = 0
            try:
                for k in range(len(x)):
                    clock.check()
                    self.update(x[k], q[k])
            except BudgetSpent:
                seen = k if p == 1 else len(x)
                if self.n_updates == 0:
                    raise TrainingError(
                        f"{self.name}: the {clock.seconds:g} s time budget ran out before the first sample was "
                        "learned: give a larger budget (--budget)"
                    ) from None
                idx = np.unique(np.linspace(0, seen - 1, min(seen, BUDGET_EVAL_SAMPLES)).round().astype(int))
                err = np.array([self.predict_one(xi) for xi in x[idx]]) - q[idx]
                mse_rad = float(np.mean(err**2))
                history.append(mse_rad * q.shape[1] / scale)
                return FitResult(
                    passes,
                    history[-1],
                    mse_rad,
                    False,
                    time.perf_counter() - t0,
                    len(x),
                    tuple(history),
                    stop_reason=STOP_BUDGET,
                    budget_s=clock.seconds,
                    samples_seen=seen,
                )
            passes = p
            err = np.array([self.predict_one(xi) for xi in x]) - q
            mse_rad = float(np.mean(err**2))
            history.append(mse_rad * q.shape[1] / scale)
            if progress is not None:
                progress(clock.progress(p, self.fit_passes, history[-1], mse_rad))
        return FitResult(
            self.fit_passes,
            history[-1],
            mse_rad,
            True,
            time.perf_counter() - t0,
            len(x),
            tuple(history),
            stop_reason=STOP_DONE,
            budget_s=clock.seconds,
        )
