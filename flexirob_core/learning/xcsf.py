"""XCSF: the learning-classifier-system regressor of the iCub study, wrapping the ``xcsf`` package.

XCSF (Wilson; Butz) keeps a population of classifiers, each a *condition* (here an axis-aligned
hyperrectangle, centre–spread form) and a *linear prediction* trained by recursive least squares::

    ŷ_k(x) = W_k [1; u],   u = (x − x_min)/(x_max − x_min) ∈ [0, 1]^n_in   (inputs scaled)
    ŷ(x)   = Σ_{k ∈ [M](x)} F_k ŷ_k(x) / Σ_{k ∈ [M](x)} F_k                (fitness-weighted)

with [M](x) the classifiers matching x and F_k their fitness. A genetic algorithm evolves the
conditions; covering creates a classifier when none matches.

**Jacobian.** Within a region where the match set does not change, ŷ is affine and its Jacobian
is the fitness-weighted mean of the classifiers' slopes, J = Σ F_k W_k[:, 1:] / Σ F_k ·
diag(1/(x_max − x_min)) — the Jacobian XCSF "learns directly" in the study. ``xcsf`` exposes the
population only as JSON, and serialising 1500 classifiers takes ≈ 0.5 s, far too slow for a
control cycle. So by default (``jacobian="fd"``) J is computed by **central finite differences
of** ``predict`` with a small step (``fd_step``, in scaled units): whenever x ± h stays in the
same match set this equals the coefficient formula to rounding; across a condition boundary it
is a difference quotient of the (discontinuous) prediction. ``jacobian="population"`` reads the
coefficients from the JSON population (exact, slow; the tests check the two agree).

**Paper's parameters → xcsf.** maxPopulationSize 1500 → ``pop_size``; ε₀ 0.005 → ``e0`` (in
output units: m); Δ 0.1 → ``delta``; startCondensation 500 → after 500 updates the GA is
switched off (``theta_ea`` = 10⁹: xcsf has no condensation mode — covering and deletion stay
on). converConditionRange/minConditionStretch have no xcsf counterpart; covering uses xcsf's
``spread_min`` (default 0.1 of the scaled range). Linear predictions are RLS (``rls_linear``).

**Input range.** xcsf's conditions live in [0, 1]^n_in, so the inputs are scaled from
``x_min``..``x_max``. The range is, first found first used:

1. ``x_min``/``x_max`` given in the config;
2. the box told by :meth:`expect_inputs_in` before the first update — the iCub study tells the
   joint limits its arm clips to (minus the arm's margin), so no input ever leaves the range;
3. in a batch :meth:`fit` (the teaching tool, Table II), the **whole dataset's** per-input
   [min, max], widened on each side by ``range_margin`` (0.25) × the span;
4. online with nothing known: the first ``range_samples`` (100) samples' [min, max], widened
   the same way, then XCSF is built and the kept samples replayed into it — nothing is lost.
   Until then the prediction is the mean of the outputs seen, with J = 0.

A span below ``min_span`` (0.1 input units) counts as ``min_span``. Inputs that later leave the
range reach XCSF as values outside [0, 1], where it learns poorly — rule 4 is the last resort:
an arm that babbles slowly out of its first 100 postures leaves that range (in the study the
first asterisk took 33.8 s with rule 4 against 20.0 s with the joint limits, seed 0; the earlier
default of ±π rad for every joint is far wider than a ±0.5 rad workspace: nMSE 0.08 instead
of 0.009 after 20k samples).

Export stores xcsf's own binary save file (``XCS.save``) as a uint8 array (no pickle), so an
imported learner predicts exactly like the exported one.
"""

from __future__ import annotations

import dataclasses
import json
import os
import tempfile
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from flexirob_core.errors import LearnerError
from flexirob_core.learning.base import configure, register_learner
from flexirob_core.learning.online import OnlineLearner, as_vector

if TYPE_CHECKING:
    import xcsf  # no type information: XCS is Any to the checker (ignore_missing_imports)

_GA_OFF = 10**9
MAX_RANGE_SAMPLES = 10_000


@dataclass(frozen=True)
class XcsfConfig:
    """XCSF parameters (see the module docstring for the paper's mapping)."""

    pop_size: int = 1500
    e0: float = 0.005
    delta: float = 0.1
    condensation_from: int | None = 500  # updates after which the GA stops (None: never)
    theta_ea: int = 50
    beta: float = 0.1
    condition: str = "hyperrectangle_csr"  # or "hyperellipsoid"
    spread_min: float = 0.1  # scaled input units
    rls_lambda: float = 1.0  # RLS forgetting factor
    rls_scale_factor: float = 1000.0  # RLS initial covariance
    x_min: float | tuple[float, ...] | None = None  # input range mapped onto [0, 1]; None: from the data
    x_max: float | tuple[float, ...] | None = None
    range_samples: int = 100  # samples whose range sets x_min/x_max when they are None
    range_margin: float = 0.25  # each side, × the span of those samples
    min_span: float = 0.1  # input units
    jacobian: str = "fd"  # "fd" or "population"
    fd_step: float = 1e-6  # scaled input units
    n_in: int | None = None
    n_out: int | None = None
    seed: int = 0

    def validated(self) -> XcsfConfig:
        if self.pop_size < 1:
            raise LearnerError("xcsf: pop_size must be >= 1")
        if not (
            self.e0 > 0
            and 0 < self.delta <= 1
            and 0 < self.beta <= 1
            and self.spread_min > 0
            and 0 < self.rls_lambda <= 1
            and self.rls_scale_factor > 0
            and self.fd_step > 0
        ):
            raise LearnerError("xcsf: e0, delta, beta, spread_min, rls_*, fd_step out of range")
        if self.condition not in ("hyperrectangle_csr", "hyperrectangle_ubr", "hyperellipsoid"):
            raise LearnerError(f"xcsf: unsupported condition {self.condition!r}")
        if self.jacobian not in ("fd", "population"):
            raise LearnerError("xcsf: jacobian must be 'fd' or 'population'")
        if (self.x_min is None) != (self.x_max is None):
            raise LearnerError("xcsf: give both x_min and x_max, or neither (range from the data)")
        if not (1 <= self.range_samples <= MAX_RANGE_SAMPLES and 0 <= self.range_margin <= 10 and self.min_span > 0):
            raise LearnerError(
                f"xcsf: range_samples must be in [1, {MAX_RANGE_SAMPLES}], range_margin in [0, 10], min_span > 0"
            )
        if self.x_min is None:
            return self
        lo = np.atleast_1d(np.asarray(self.x_min, float))
        hi = np.atleast_1d(np.asarray(self.x_max, float))
        if lo.size != hi.size and 1 not in (lo.size, hi.size):
            raise LearnerError("xcsf: x_min and x_max sizes differ")
        if not (
            np.all(np.isfinite(lo))
            and np.all(np.isfinite(hi))
            and np.all(np.broadcast_to(hi, np.broadcast_shapes(lo.shape, hi.shape)) > lo)
        ):
            raise LearnerError("xcsf: x_max must exceed x_min (finite)")
        return self


@register_learner
class XcsfLearner(OnlineLearner):
    """XCSF with hyperrectangle conditions and RLS linear predictions (see the module docstring)."""

    name = "xcsf"

    def __init__(self, config: XcsfConfig | None = None, **overrides) -> None:
        cfg = configure(config, XcsfConfig, overrides, "xcsf")
        self.config = cfg.validated()
        self.n_in, self.n_out = cfg.n_in, cfg.n_out
        self._n = 0
        self.xcs: xcsf.XCS | None = None  # built once n_in, n_out and the input range are known
        self._ga_off = False
        self._kept_x: list[np.ndarray] = []  # samples kept until the range is known
        self._kept_y: list[np.ndarray] = []
        self.x_range: tuple[np.ndarray, np.ndarray] | None = None
        if cfg.x_min is not None:
            self.x_range = (np.atleast_1d(np.asarray(cfg.x_min, float)), np.atleast_1d(np.asarray(cfg.x_max, float)))
        if self.n_in is not None and self.n_out is not None and self.x_range is not None:
            self._build()

    def _range_from_data(self, x: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Rules 3/4 of the module docstring: the samples' [min, max], widened by the margin."""
        x = np.array(self._kept_x) if x is None else np.asarray(x, float)
        lo, hi = x.min(axis=0), x.max(axis=0)
        span = np.maximum(hi - lo, self.config.min_span)
        mid = 0.5 * (lo + hi)
        half = 0.5 * span * (1.0 + 2.0 * self.config.range_margin)
        return mid - half, mid + half

    def expect_inputs_in(self, lo: np.ndarray, hi: np.ndarray) -> None:
        """Rule 2: use the box [lo, hi] as the input range (only before the first update)."""
        if self._n or self.x_range is not None:
            return  # a configured or already learned range stays
        lo_a, hi_a = (np.atleast_1d(np.asarray(v, float)).reshape(-1) for v in (lo, hi))
        if lo_a.shape != hi_a.shape or not (np.all(np.isfinite(lo_a)) and np.all(np.isfinite(hi_a))):
            raise LearnerError("xcsf: the expected input box must be two finite vectors of one size")
        if self.n_in is not None and lo_a.size != self.n_in:
            raise LearnerError(f"xcsf: the expected input box has {lo_a.size} values, the inputs {self.n_in}")
        if not np.all(hi_a > lo_a):
            raise LearnerError("xcsf: the expected input box needs max > min on every input")
        self.x_range = (lo_a, hi_a)
        if self.n_in is not None and self.n_out is not None:
            self._build()

    def _prepare_batch(self, x: np.ndarray, q: np.ndarray) -> None:
        """Rule 3: an empty learner without a range takes it from the whole dataset (then fit streams it)."""
        if self.x_range is None:
            self.x_range = self._range_from_data(x)

    def _dims(self) -> tuple[int, int]:
        """(n_in, n_out), known from the config or the first update."""
        if self.n_in is None or self.n_out is None:
            raise LearnerError("xcsf: n_in/n_out unknown before the first update")
        return self.n_in, self.n_out

    def _build(self) -> xcsf.XCS:
        """Build XCSF for the known dimensions and input range; returns it (also kept as ``xcs``)."""
        import xcsf  # imported here: the package is only needed when this learner is used

        cfg = self.config
        n_in, n_out = self._dims()
        if self.x_range is None:
            raise LearnerError("xcsf: XCSF built before the input range is known")
        lo, hi = self.x_range
        if lo.size not in (1, n_in) or hi.size not in (1, n_in):
            raise LearnerError(f"xcsf: x_min/x_max must have 1 or {n_in} values")
        self._lo = np.broadcast_to(lo, (n_in,)).copy()
        self._span = np.broadcast_to(hi, (n_in,)) - self._lo
        xcs = xcsf.XCS(
            x_dim=n_in,
            y_dim=n_out,
            n_actions=1,
            omp_num_threads=1,
            random_state=int(cfg.seed),
            pop_size=cfg.pop_size,
            max_trials=1,
            perf_trials=10**9,
            e0=cfg.e0,
            delta=cfg.delta,
            beta=cfg.beta,
            loss_func="mae",
            ea={"theta_ea": cfg.theta_ea},
            condition={"type": cfg.condition, "args": {"min": 0.0, "max": 1.0, "spread_min": cfg.spread_min}},
            prediction={
                "type": "rls_linear",
                "args": {"x0": 1.0, "scale_factor": cfg.rls_scale_factor, "lambda": cfg.rls_lambda},
            },
        )
        self.xcs = xcs
        self._ga_off = False
        return xcs

    def _scaled(self, x: np.ndarray) -> np.ndarray:
        return (x - self._lo) / self._span

    @property
    def n_updates(self) -> int:
        return self._n

    def update(self, x: np.ndarray, y: np.ndarray) -> None:
        x = as_vector(x, self.n_in, "x", self.name)
        y = as_vector(y, self.n_out, "y", self.name)
        self.n_in, self.n_out = x.size, y.size
        if self.xcs is None and self.x_range is not None:
            self._build()
        self._n += 1
        if self.xcs is None:  # still learning the input range
            self._kept_x.append(x)
            self._kept_y.append(y)
            if len(self._kept_x) < self.config.range_samples:
                return
            self.x_range = self._range_from_data()
            xcs = self._build()
            for xi, yi in zip(self._kept_x, self._kept_y, strict=True):
                xcs.fit(self._scaled(xi)[None], yi[None], shuffle=False, warm_start=True, verbose=False)
            self._kept_x, self._kept_y = [], []
        else:
            xcs = self.xcs
            xcs.fit(self._scaled(x)[None], y[None], shuffle=False, warm_start=True, verbose=False)
        cond = self.config.condensation_from
        if cond is not None and self._n >= cond and not self._ga_off:
            xcs.set_params(ea={"theta_ea": _GA_OFF})  # "condensation": no more GA
            self._ga_off = True

    def _check(self, x: np.ndarray) -> np.ndarray:
        if self._n == 0:
            raise LearnerError("xcsf: predict before any update")
        return as_vector(x, self.n_in, "x", self.name)

    def _warmup_mean(self) -> np.ndarray:
        return np.mean(self._kept_y, axis=0)

    def predict(self, x: np.ndarray) -> np.ndarray:
        """ŷ (n × n_out) for inputs x (n × n_in) (a static map: no state)."""
        x = np.asarray(x, dtype=np.float64)
        if x.ndim != 2 or x.shape[1] != self.n_in or not np.all(np.isfinite(x)):
            raise LearnerError(f"xcsf: x must be finite with shape (n, {self.n_in}), got {x.shape}")
        self._check(x[0] if len(x) else np.zeros(x.shape[1]))
        n_out = self._dims()[1]
        if self.xcs is None:
            return np.broadcast_to(self._warmup_mean(), (len(x), n_out)).copy()
        return np.asarray(self.xcs.predict(self._scaled(x)), float).reshape(len(x), n_out)

    def predict_with_jacobian(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x = self._check(x)
        n, n_out = self._dims()
        if self.xcs is None:
            return self._warmup_mean(), np.zeros((n_out, n))
        u = self._scaled(x)
        if self.config.jacobian == "population":
            return self._population_jacobian(self.xcs, u)
        h = self.config.fd_step
        # one batched predict: the point itself and ±h along every scaled input
        pts = np.vstack([u, u + h * np.eye(n), u - h * np.eye(n)])
        p = np.asarray(self.xcs.predict(pts), float)
        jac = (p[1 : n + 1] - p[n + 1 :]).T / (2.0 * h) / self._span
        return p[0], jac

    def _population_jacobian(self, xcs: xcsf.XCS, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Fitness-weighted slopes of the classifiers matching u, read from xcsf's JSON (slow)."""
        n_in, n_out = self._dims()
        y = np.asarray(xcs.predict(u[None]), float)[0]  # sets each classifier's current_match
        cls = json.loads(xcs.json(True, False, True))["classifiers"]
        match = [c for c in cls if c.get("current_match")]
        if not match:
            return y, np.zeros((n_out, n_in))
        fit = np.array([c["fitness"] for c in match])
        w = np.array([c["prediction"]["weights"] for c in match]).reshape(len(match), n_out, n_in + 1)
        slope = np.einsum("k,kij->ij", fit, w[:, :, 1:]) / fit.sum()
        return y, slope / self._span

    @property
    def population_size(self) -> int:
        """Number of macro-classifiers."""
        return 0 if self.xcs is None else int(self.xcs.pset_size())

    # --- persistence: xcsf's own save file as bytes (no pickle) ------------------------------
    def export_params(self) -> tuple[dict, dict[str, np.ndarray]]:
        cfg = dataclasses.asdict(self.config)
        cfg.update(n_in=self.n_in, n_out=self.n_out)
        for f in ("x_min", "x_max"):
            if isinstance(cfg[f], tuple):
                cfg[f] = list(cfg[f])
        config = {
            "learner": self.name,
            "config": cfg,
            "n_updates": self._n,
            "ga_off": self._ga_off,
        }
        if self.x_range is not None and self.config.x_min is None:
            config["x_range"] = [[float(v) for v in self.x_range[0]], [float(v) for v in self.x_range[1]]]
        arrays = {}
        if self._kept_x:
            arrays["kept_x"] = np.array(self._kept_x)
            arrays["kept_y"] = np.array(self._kept_y)
        if self.xcs is not None:
            fd, path = tempfile.mkstemp(suffix=".xcsf")
            os.close(fd)
            try:
                self.xcs.save(path)
                with open(path, "rb") as fh:
                    arrays["xcsf_state"] = np.frombuffer(fh.read(), dtype=np.uint8).copy()
            finally:
                os.unlink(path)
        return config, arrays

    @classmethod
    def import_params(cls, config: dict, arrays: dict[str, np.ndarray]) -> XcsfLearner:
        learner, n_updates = cls._rebuild(config)
        if not isinstance(learner, XcsfLearner):  # _rebuild makes a cls
            raise LearnerError("bad xcsf parameters: not an XCSF model")
        self = learner
        self._n = n_updates
        if self.config.x_min is None and "x_range" in config:  # range learned from the data
            try:
                lo, hi = (np.asarray(v, float).reshape(-1) for v in config["x_range"])
            except (TypeError, ValueError) as exc:
                raise LearnerError(f"bad xcsf parameters: x_range ({exc})") from None
            if lo.shape != (self.n_in,) or hi.shape != lo.shape or not np.all(hi > lo):
                raise LearnerError("bad xcsf parameters: x_range must be two vectors of n_in values, max > min")
            self.x_range = (lo, hi)
            self._build()
        elif self.config.x_min is None and self._n:
            kx, ky = np.asarray(arrays.get("kept_x", ())), np.asarray(arrays.get("kept_y", ()))
            if kx.shape != (self._n, self.n_in) or ky.shape != (self._n, self.n_out):
                raise LearnerError("bad xcsf parameters: arrays 'kept_x'/'kept_y' missing or of the wrong shape")
            self._kept_x, self._kept_y = list(kx.astype(float)), list(ky.astype(float))
        xcs = self.xcs
        if xcs is None:
            return self
        state = arrays.get("xcsf_state")
        if state is None or np.asarray(state).dtype != np.uint8 or np.asarray(state).ndim != 1:
            raise LearnerError("bad xcsf parameters: uint8 array 'xcsf_state' missing")
        fd, path = tempfile.mkstemp(suffix=".xcsf")
        try:
            with os.fdopen(fd, "wb") as fh:
                fh.write(np.asarray(state).tobytes())
            xcs.load(path)
        except Exception as exc:  # xcsf raises its own types on a corrupt file
            raise LearnerError(f"bad xcsf parameters: cannot load the saved state ({exc})") from None
        finally:
            os.unlink(path)
        self._ga_off = bool(config.get("ga_off", False))
        if self._ga_off:
            xcs.set_params(ea={"theta_ea": _GA_OFF})
        return self
