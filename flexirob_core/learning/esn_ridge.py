"""Echo-state network with a batch ridge-regression readout: the fast baseline learner.

Same reservoir size as the FlexIRob network (N = 300) but the classic ESN recipe instead of
online BPDC/IP: a fixed random tanh reservoir, no output feedback, and a readout fitted in one
shot by ridge regression on the collected states::

    h(k) = (1 − α) h(k−1) + α tanh(W_in [1; u(k)] + W h(k−1))        (α: leak rate)
    q̂(k) = W_out [1; u(k); h(k)]
    W_out = Q^T S (S^T S + λ I)^−1                                     (S: stacked [1; u; h] rows)

W is scaled to spectral radius ρ. Inputs and outputs are normalised per dimension to [−1, 1]
exactly as in :mod:`flexirob_core.learning.reservoir`, and ``mse`` / ``mse_rad`` are defined the same
way (summed over joints in normalised units; mean over joints in rad²). One fit is one "epoch".
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np

from flexirob_core.errors import LearnerError, TrainingCancelled, TrainingError
from flexirob_core.learning.base import (
    STOP_DONE,
    Budget,
    BudgetSpent,
    FitResult,
    Learner,
    ProgressCallback,
    checked_arrays,
    configure,
    fit_result_from_json,
    fit_result_to_json,
    register_learner,
    validate_dataset,
)
from flexirob_core.learning.normaliser import Normaliser


@dataclass(frozen=True)
class EsnRidgeConfig:
    """ESN construction and readout parameters."""

    n_reservoir: int = 300
    density: float = 0.1
    spectral_radius: float = 0.5
    input_scaling: float = 1.0
    leak_rate: float = 1.0  # 1: no leak, as a static map wants
    ridge: float = 1e-3
    seed: int = 0

    def validated(self) -> EsnRidgeConfig:
        if self.n_reservoir < 1:
            raise LearnerError("n_reservoir must be >= 1")
        if not 0.0 < self.density <= 1.0:
            raise LearnerError("density must be in (0, 1]")
        if not 0.0 < self.leak_rate <= 1.0:
            raise LearnerError("leak_rate must be in (0, 1]")
        for f in ("spectral_radius", "input_scaling", "ridge"):
            v = getattr(self, f)
            if not (np.isfinite(v) and v >= 0):
                raise LearnerError(f"{f} must be a finite number >= 0")
        return self


@register_learner
class EsnRidgeLearner(Learner):
    """Echo-state network + ridge readout (see the module docstring)."""

    name = "esn-ridge"
    n_in = 3
    n_out = 7

    def __init__(self, config: EsnRidgeConfig | None = None, **overrides) -> None:
        cfg = configure(config, EsnRidgeConfig, overrides, "esn-ridge")
        self.config = cfg.validated()
        rng = np.random.default_rng(cfg.seed)
        n = cfg.n_reservoir
        self.w_in = rng.uniform(-cfg.input_scaling, cfg.input_scaling, (n, 1 + self.n_in))
        w = np.where(rng.random((n, n)) < cfg.density, rng.uniform(-1.0, 1.0, (n, n)), 0.0)
        rho = float(np.max(np.abs(np.linalg.eigvals(w)))) if n > 1 else float(abs(w[0, 0]))
        self.w = w * (cfg.spectral_radius / rho) if rho > 0 else w
        self.w_out = np.zeros((self.n_out, 1 + self.n_in + n))
        self.norm_x = Normaliser(np.zeros(self.n_in), np.ones(self.n_in))
        self.norm_q = Normaliser(np.zeros(self.n_out), np.ones(self.n_out))
        self._fitted = False
        self.result: FitResult | None = None
        self.reset()

    def reset(self) -> None:
        self._h = np.zeros(self.config.n_reservoir)

    def _step(self, u: np.ndarray) -> np.ndarray:
        """Advance the state with normalised input u; return the feature row [1; u; h]."""
        a = self.config.leak_rate
        pre = self.w_in[:, 0] + self.w_in[:, 1:] @ u + self.w @ self._h
        self._h = (1.0 - a) * self._h + a * np.tanh(pre)
        return np.concatenate(([1.0], u, self._h))

    def _states(self, u: np.ndarray, budget: Budget | None = None) -> np.ndarray:
        self.reset()
        rows = []
        for k, uk in enumerate(u):
            if budget is not None and k % 1024 == 0:
                budget.check()
            rows.append(self._step(uk))
        return np.array(rows)

    def fit(
        self,
        x: np.ndarray,
        q: np.ndarray,
        progress: ProgressCallback | None = None,
        *,
        budget: Budget | float | None = None,
    ) -> FitResult:
        """One pass: collect the states, solve the ridge readout. The ``budget`` is looked at
        while the states are collected; spent before the solve, it is a :class:`TrainingError`
        (one pass has no partial model to keep)."""
        x, q = validate_dataset(x, q, self.n_in, self.n_out)
        clock = Budget.of(budget)
        t0 = time.perf_counter()
        self._fitted = False
        self.norm_x, self.norm_q = Normaliser.fit(x), Normaliser.fit(q)
        u, qn = self.norm_x.forward(x), self.norm_q.forward(q)
        try:
            s = self._states(u, clock)
        except BudgetSpent:
            raise TrainingError(
                f"esn-ridge: the {clock.seconds:g} s time budget ran out while reading {len(x)} samples "
                "through the reservoir: give a larger budget (--budget) or fewer samples"
            ) from None
        gram = s.T @ s + self.config.ridge * np.eye(s.shape[1])
        # C order: the same memory layout as after import, so predictions match bit for bit
        self.w_out = np.ascontiguousarray(np.linalg.solve(gram, s.T @ qn).T)
        err = s @ self.w_out.T - qn
        mse = float(np.mean(np.sum(err * err, axis=1)))
        mse_rad = float(np.mean(err * err * self.norm_q.half_range**2))
        if not np.isfinite(mse):
            raise LearnerError("ridge readout is not finite (ill-conditioned data)")
        if progress is not None:
            try:
                progress(clock.progress(1, 1, mse, mse_rad))
            except TrainingCancelled:
                self._fitted = False
                raise
        self._fitted = True
        self.reset()
        self.result = FitResult(
            1,
            mse,
            mse_rad,
            True,
            time.perf_counter() - t0,
            len(x),
            (mse,),
            stop_reason=STOP_DONE,
            budget_s=clock.seconds,
        )
        return self.result

    def predict_one(self, x: np.ndarray) -> np.ndarray:
        if not self._fitted:
            raise LearnerError("the esn-ridge learner is not trained yet (call fit first)")
        x = np.asarray(x, dtype=np.float64).reshape(-1)
        if x.shape != (self.n_in,) or not np.all(np.isfinite(x)):
            raise LearnerError(f"x must be {self.n_in} finite numbers, got shape {x.shape}")
        return self.norm_q.inverse(self.w_out @ self._step(self.norm_x.forward(x)))

    @property
    def is_fitted(self) -> bool:
        return self._fitted

    def export_params(self) -> tuple[dict, dict[str, np.ndarray]]:
        config = {"learner": self.name, "config": dataclasses.asdict(self.config), "fitted": self._fitted}
        if self.result is not None:
            config["result"] = fit_result_to_json(self.result)
        arrays = {
            "w_in": self.w_in,
            "w": self.w,
            "w_out": self.w_out,
            "x_centre": self.norm_x.centre,
            "x_half_range": self.norm_x.half_range,
            "q_centre": self.norm_q.centre,
            "q_half_range": self.norm_q.half_range,
        }
        return config, {k: v.copy() for k, v in arrays.items()}

    @classmethod
    def import_params(cls, config: dict, arrays: dict[str, np.ndarray]) -> EsnRidgeLearner:
        try:
            cfg = EsnRidgeConfig(**config["config"])
        except (KeyError, TypeError) as exc:
            raise LearnerError(f"bad esn-ridge parameters: {exc}") from None
        self = cls.__new__(cls)
        self.config = cfg.validated()
        n = cfg.n_reservoir
        got = checked_arrays(
            arrays,
            {
                "w_in": (n, 1 + cls.n_in),
                "w": (n, n),
                "w_out": (cls.n_out, 1 + cls.n_in + n),
                "x_centre": (cls.n_in,),
                "x_half_range": (cls.n_in,),
                "q_centre": (cls.n_out,),
                "q_half_range": (cls.n_out,),
            },
        )
        self.w_in, self.w, self.w_out = got["w_in"], got["w"], got["w_out"]
        self.norm_x = Normaliser(got["x_centre"], got["x_half_range"])
        self.norm_q = Normaliser(got["q_centre"], got["q_half_range"])
        self._fitted = bool(config.get("fitted", True))
        self.result = fit_result_from_json(config["result"]) if "result" in config else None
        self.reset()
        return self
