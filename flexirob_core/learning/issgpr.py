"""ISSGPR: incremental sparse-spectrum Gaussian-process regression (Gijsberts & Metta 2013).

A GP with the squared-exponential kernel k(x, x') = σ_f² exp(−½ Σ_i (x_i − x'_i)² / ℓ_i²) is
approximated by D random Fourier features (Rahimi & Recht; Lázaro-Gredilla's sparse spectrum)::

    φ(x) = σ_f √(2/D) cos(Ω x + b),   Ω_ji ~ N(0, 1/ℓ_i²),  b_j ~ U[0, 2π)      (D,)
    E[φ(x)ᵀφ(x')] = k(x, x')

and the GP posterior mean becomes regularised least squares in feature space::

    A = λ I + Σ_k φ(x_k) φ(x_k)ᵀ = RᵀR        (R: D×D upper triangular)
    c = Σ_k φ(x_k) y_kᵀ                        (D × n_out, one column per output)
    W = A⁻¹ c = R⁻¹ (R⁻ᵀ c)                    (two triangular solves)
    ŷ(x) = μ + Wᵀ φ(x)                         (μ: the prior mean; c then sums φ (y − μ)ᵀ)

λ is the noise variance σ_n² (output units², e.g. m²). Each sample costs one rank-one Cholesky
update R ← chol(RᵀR + φφᵀ) — O(D²), done by a numba-compiled Givens sweep — plus the O(D·n_out)
update of c. The weights come from two triangular solves (numba, single-threaded, O(D²)),
lazily: only when a prediction is asked for after new data (``solve_every = 1``: every
prediction is exact), or at most every ``solve_every`` updates (larger values trade staleness
of the weights for time in a control loop that predicts every cycle).

The Jacobian is derived analytically (no finite differences)::

    ∂ŷ/∂x = Wᵀ ∂φ/∂x = −σ_f √(2/D) Wᵀ diag(sin(Ω x + b)) Ω                       (n_out × n_in)

**The paper's parameters** (iCub study: D = 1000, "γ 1e−6, λ 1e−12"). Gijsberts' iCub
implementation names the regulariser λ and the kernel width γ in k = exp(−γ‖Δx‖²), i.e.
ℓ = 1/√(2γ): γ = 1e−6 would give ℓ ≈ 707 input units (the iCub reports joint angles in
degrees: ≈ 12 rad), a nearly polynomial model, and λ = 1e−12 next to no regularisation. Read as
printed they do not transfer to a model in SI units, so we read them as *unit-scaled* terms:
γ = 1e−6 → our ``regulariser`` λ = σ_n² = 1e−6 m² (1 mm tip noise, the default), and
λ = 1e−12 → ``jitter``, a numerical floor added to the diagonal of A (harmless, default 1e−12).
**Length scales** (``length_scale = None``, the default): chosen by the marginal likelihood of
an exact GP on the first ``fit_samples`` (200) samples — type-II maximum likelihood over one
ℓ_i per input and σ_f, with σ_n² = ``regulariser`` fixed (L-BFGS-B on log ℓ, log σ_f, analytic
gradient, numba; started at ℓ_i = the inputs' standard deviation, σ_f = the outputs' RMS;
bounded to ℓ ∈ [1e−2, 1e2], σ_f ∈ [1e−3, 1e3]). Only the fitted ℓ is used: σ_f stays
``signal_amplitude``, because with D ≪ N the prior scale of the weights acts as the ridge and
the fitted σ_f made the errors twice as large (docs/online-learners.md). Until the fit the model
runs with the provisional ℓ = 1; at sample ``fit_samples`` the features are redrawn with the
fitted ℓ (same random draws, Ω = Ω₀ diag(1/ℓ)) and A, c rebuilt from the kept samples — a
one-off cost (≈ 1 s CPU for D = 1000, 7 inputs). A batch :meth:`IssgprLearner.fit` (Table II,
the browser's training) fits ℓ first on ``fit_samples`` samples spread evenly over the whole
batch — every taught area, not the first one only — and takes the batch's mean as the prior
mean μ (streaming keeps μ = 0, as in the iCub study's runs): away from the data a GP falls
back to its prior mean (with random features only roughly: between the areas, not arbitrarily
far), and μ = 0 is the arm pointing straight up. A number or one number per input fixes ℓ
instead (the earlier default was 1 rad for every joint).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numba
import numpy as np
from scipy.optimize import minimize

from flexirob_core.errors import LearnerError
from flexirob_core.learning.base import configure, register_learner
from flexirob_core.learning.online import OnlineLearner, as_vector


@numba.njit(cache=True, fastmath=False)
def _cholupdate(r: np.ndarray, v: np.ndarray) -> None:
    """In place: R ← upper Cholesky factor of RᵀR + v vᵀ (v is overwritten). O(D²).

    Givens sweep: at step k, rotate row k of R against the remaining part of v so that v_k
    becomes 0; row k of R is contiguous in C order, which keeps the inner loop cache friendly.
    """
    n = v.shape[0]
    for k in range(n):
        rkk = r[k, k]
        vk = v[k]
        if vk == 0.0:
            continue
        rad = np.sqrt(rkk * rkk + vk * vk)
        c = rad / rkk
        s = vk / rkk
        r[k, k] = rad
        for j in range(k + 1, n):
            rkj = (r[k, j] + s * v[j]) / c
            v[j] = c * v[j] - s * rkj
            r[k, j] = rkj


@numba.njit(cache=True)
def _solve_normal(r: np.ndarray, c: np.ndarray) -> np.ndarray:
    """W = (RᵀR)⁻¹ c by forward (Rᵀ t = c) and back (R W = t) substitution. O(D² n_out).

    Single-threaded on purpose: a threaded BLAS solve of this size slows down tenfold when the
    cores are shared (measured: 1.4 ms with one thread, 21 ms with two busy ones). Both sweeps
    walk rows of the C-ordered R, which are contiguous.
    """
    n, m = c.shape
    t = c.copy()
    for k in range(n):  # Rᵀ t = c, column-oriented (axpy) form
        for j in range(m):
            t[k, j] /= r[k, k]
        for i in range(k + 1, n):
            rki = r[k, i]
            for j in range(m):
                t[i, j] -= rki * t[k, j]
    w = np.empty_like(t)
    for k in range(n - 1, -1, -1):  # R w = t, row-oriented (dot) form
        for j in range(m):
            acc = t[k, j]
            for i in range(k + 1, n):
                acc -= r[k, i] * w[i, j]
            w[k, j] = acc / r[k, k]
    return w


MIN_FIT, MAX_FIT = 10, 2000  # the fit is an exact GP: O(N³) time, O(N²) memory


@numba.njit(cache=True)
def _gp_nll(sq: np.ndarray, y: np.ndarray, theta: np.ndarray, noise_var: float) -> tuple[float, np.ndarray]:
    """Negative log marginal likelihood of a zero-mean SE-kernel GP and its gradient (see
    :func:`fit_hyperparameters`); sq[i] = squared differences of input i (n_in, N, N).

    Single-threaded (own Cholesky and substitutions): threaded BLAS calls of this size are
    ~100× slower on the shared 2-core machine (see :func:`_solve_normal`)."""
    n_in, n = sq.shape[0], sq.shape[1]
    m = y.shape[1]
    sf2 = np.exp(2.0 * theta[n_in])
    inv_ell2 = np.exp(-2.0 * theta[:n_in])
    kf = np.empty((n, n))
    for a in range(n):
        for b in range(n):
            acc = 0.0
            for i in range(n_in):
                acc += sq[i, a, b] * inv_ell2[i]
            kf[a, b] = sf2 * np.exp(-0.5 * acc)
    low = kf.copy()  # K = L Lᵀ, in place (lower triangle)
    for a in range(n):
        low[a, a] += noise_var + 1e-10 * sf2
    for j in range(n):
        d = low[j, j]
        for k in range(j):
            d -= low[j, k] * low[j, k]
        if d <= 0.0:
            return 1e25, np.zeros(n_in + 1)
        d = np.sqrt(d)
        low[j, j] = d
        for i in range(j + 1, n):
            acc = low[i, j]
            for k in range(j):
                acc -= low[i, k] * low[j, k]
            low[i, j] = acc / d
    kinv = np.zeros((n, n))  # K⁻¹ = L⁻ᵀ L⁻¹, column by column
    col = np.empty(n)
    for c in range(n):
        for i in range(n):  # L t = e_c
            acc = 1.0 if i == c else 0.0
            for k in range(i):
                acc -= low[i, k] * col[k]
            col[i] = acc / low[i, i]
        for i in range(n - 1, -1, -1):  # Lᵀ u = t
            acc = col[i]
            for k in range(i + 1, n):
                acc -= low[k, i] * kinv[k, c]
            kinv[i, c] = acc / low[i, i]
    alpha = np.zeros((n, m))  # loops, not BLAS (threads)
    for a in range(n):
        for b in range(n):
            for j in range(m):
                alpha[a, j] += kinv[a, b] * y[b, j]
    value = 0.0
    for a in range(n):
        value += m * np.log(low[a, a])
        for j in range(m):
            value += 0.5 * y[a, j] * alpha[a, j]
    grad = np.zeros(n_in + 1)
    for a in range(n):
        for b in range(n):
            w_ab = m * kinv[a, b]
            for j in range(m):
                w_ab -= alpha[a, j] * alpha[b, j]
            wk = w_ab * kf[a, b]
            grad[n_in] += wk
            for i in range(n_in):
                grad[i] += 0.5 * wk * sq[i, a, b] * inv_ell2[i]
    return value, grad


def fit_hyperparameters(
    x: np.ndarray, y: np.ndarray, noise_var: float, signal_amplitude: float | None = None
) -> tuple[np.ndarray, float]:
    """(ℓ (n_in,), σ_f) maximising the GP marginal likelihood of (x, y), σ_n² = noise_var fixed
    (and σ_f = ``signal_amplitude`` if given).

    NLL(θ) = ½ Σ_j y_jᵀK⁻¹y_j + m Σ log diag(chol K), K = σ_f² exp(−½ Σ_i Δ_i²/ℓ_i²) + σ_n² I,
    m outputs; ∂NLL/∂θ = ½ tr((m K⁻¹ − Σ_j α_j α_jᵀ) ∂K/∂θ), α_j = K⁻¹y_j, θ = (log ℓ, log σ_f).
    """
    n_in = x.shape[1]
    sq = np.ascontiguousarray(np.transpose((x[:, None, :] - x[None, :, :]) ** 2, (2, 0, 1)))
    y = np.ascontiguousarray(y, dtype=np.float64)
    std = x.std(axis=0)
    theta0 = np.r_[np.log(np.where(std > 0, std, 1.0)), np.log(max(np.sqrt(np.mean(y**2)), 1e-3))]
    bounds = [(np.log(1e-2), np.log(1e2))] * n_in + [(np.log(1e-3), np.log(1e3))]
    if signal_amplitude is not None:
        theta0[n_in] = np.log(signal_amplitude)
        bounds[n_in] = (theta0[n_in], theta0[n_in])
    theta0 = np.clip(theta0, [b[0] for b in bounds], [b[1] for b in bounds])
    res = minimize(
        lambda t: _gp_nll(sq, y, np.ascontiguousarray(t, dtype=np.float64), float(noise_var)),
        theta0,
        jac=True,
        method="L-BFGS-B",
        bounds=bounds,
        options={"maxiter": 100},
    )
    theta = res.x if np.all(np.isfinite(res.x)) else theta0
    return np.exp(theta[:n_in]), float(np.exp(theta[n_in]))


@dataclass(frozen=True)
class IssgprConfig:
    """ISSGPR parameters (see the module docstring for the maths and the paper's values)."""

    n_features: int = 1000
    length_scale: float | tuple[float, ...] | None = None  # ℓ, input units (rad); None: fitted (docstring)
    fit_samples: int = 200  # samples for the marginal-likelihood fit of ℓ, σ_f (length_scale None)
    signal_amplitude: float = 1.0  # σ_f, output units (m)
    regulariser: float = 1e-6  # λ = σ_n², output units² (m²)
    jitter: float = 1e-12  # numerical floor on A's diagonal
    solve_every: int = 1  # re-solve W at most every k updates
    n_in: int | None = None  # None: from the first sample
    n_out: int | None = None
    seed: int = 0

    def validated(self) -> IssgprConfig:
        if self.n_features < 1:
            raise LearnerError("issgpr: n_features must be >= 1")
        if not MIN_FIT <= self.fit_samples <= MAX_FIT:
            raise LearnerError(f"issgpr: fit_samples must be in [{MIN_FIT}, {MAX_FIT}]")
        ls = np.atleast_1d(np.asarray(1.0 if self.length_scale is None else self.length_scale, float))
        if ls.size == 0 or not np.all(np.isfinite(ls)) or np.any(ls <= 0):
            raise LearnerError("issgpr: length_scale must be None or finite and > 0")
        if not (np.isfinite(self.signal_amplitude) and self.signal_amplitude > 0):
            raise LearnerError("issgpr: signal_amplitude must be finite and > 0")
        if not (
            np.isfinite(self.regulariser)
            and np.isfinite(self.jitter)
            and self.regulariser + self.jitter > 0
            and min(self.regulariser, self.jitter) >= 0
        ):
            raise LearnerError("issgpr: regulariser and jitter must be >= 0 with a positive sum")
        if self.solve_every < 1:
            raise LearnerError("issgpr: solve_every must be >= 1")
        for f in ("n_in", "n_out"):
            v = getattr(self, f)
            if v is not None and v < 1:
                raise LearnerError(f"issgpr: {f} must be >= 1")
        if ls.size > 1 and self.n_in is not None and ls.size != self.n_in:
            raise LearnerError(f"issgpr: {ls.size} length scales for n_in = {self.n_in}")
        return self


@register_learner
class IssgprLearner(OnlineLearner):
    """Incremental sparse-spectrum GPR with analytic Jacobians (see the module docstring)."""

    name = "issgpr"

    def __init__(self, config: IssgprConfig | None = None, **overrides) -> None:
        cfg = configure(config, IssgprConfig, overrides, "issgpr")
        self.config = cfg.validated()
        self.n_in, self.n_out = cfg.n_in, cfg.n_out
        self._n = 0
        self.omega: np.ndarray | None = None  # (D, n_in)
        self.phase: np.ndarray | None = None  # (D,)
        self.r: np.ndarray | None = None  # (D, D) upper triangular
        self.c: np.ndarray | None = None  # (D, n_out)
        self._w: np.ndarray | None = None  # (D, n_out), valid when not stale
        self._stale = 0  # updates since the last solve
        # length_scale None: samples kept for the fit, then the fitted (ℓ, σ_f)
        self._fit_x: list[np.ndarray] = []
        self._fit_y: list[np.ndarray] = []
        self.fitted: tuple[np.ndarray, float] | None = None
        #: μ (n_out,): the GP's constant prior mean, output units; None = 0 (streaming). A batch
        #: fit takes the batch's mean, so that far from every sample the prediction falls back to
        #: the mean taught posture, not to q = 0 (the arm straight up).
        self.y_mean: np.ndarray | None = None
        if self.n_in is not None:
            self._draw_features(self.n_in)
        if self.n_in is not None and self.n_out is not None:
            self._init_stats(self.n_out)

    # --- construction -----------------------------------------------------------------------
    def _draw_features(self, n_in: int) -> None:
        cfg = self.config
        ls = np.atleast_1d(np.asarray(1.0 if cfg.length_scale is None else cfg.length_scale, float))
        if ls.size not in (1, n_in):
            raise LearnerError(f"issgpr: {ls.size} length scales for {n_in} inputs")
        rng = np.random.default_rng(cfg.seed)
        d = cfg.n_features
        self._omega0 = rng.standard_normal((d, n_in))
        self.omega = self._omega0 / np.broadcast_to(ls, (n_in,))
        self.phase = rng.uniform(0.0, 2.0 * np.pi, d)
        self.n_in = n_in
        self._sf = cfg.signal_amplitude

    def _init_stats(self, n_out: int) -> None:
        d = self.config.n_features
        self.r = np.sqrt(self.config.regulariser + self.config.jitter) * np.eye(d)
        self.c = np.zeros((d, n_out))
        self._w = np.zeros((d, n_out))
        self._stale = 0

    def _feature_map(self) -> tuple[np.ndarray, np.ndarray]:
        """(Ω (D, n_in), b (D,)), drawn once n_in is known (config or first update)."""
        if self.omega is None or self.phase is None:
            raise LearnerError("issgpr: features used before the first update (n_in unknown)")
        return self.omega, self.phase

    def _stats(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(R, c, W as last solved), allocated once n_in and n_out are known."""
        if self.r is None or self.c is None or self._w is None:
            raise LearnerError("issgpr: predict before any update")
        return self.r, self.c, self._w

    @property
    def _amp(self) -> float:
        return self._sf * np.sqrt(2.0 / self.config.n_features)

    def features(self, x: np.ndarray) -> np.ndarray:
        """φ(x) (D,) for one input x (n_in,)."""
        omega, phase = self._feature_map()
        return self._amp * np.cos(omega @ x + phase)

    # --- learning ---------------------------------------------------------------------------
    def update(self, x: np.ndarray, y: np.ndarray) -> None:
        if self.n_in is None:
            self._draw_features(as_vector(x, None, "x", self.name).size)
        x = as_vector(x, self.n_in, "x", self.name)
        if self.n_out is None:
            self.n_out = as_vector(y, None, "y", self.name).size
            self._init_stats(self.n_out)
        elif self.r is None:
            self._init_stats(self.n_out)
        y = as_vector(y, self.n_out, "y", self.name)
        phi = self.features(x)
        r, c, _ = self._stats()
        c += np.outer(phi, self._centred(y))  # in place: c is self.c
        _cholupdate(r, phi.copy())
        self._n += 1
        self._stale += 1
        if self.config.length_scale is None and self.fitted is None:
            self._fit_x.append(x)
            self._fit_y.append(y)
            if len(self._fit_x) >= self.config.fit_samples:
                self._refit()

    def _prepare_batch(self, x: np.ndarray, q: np.ndarray) -> None:
        """Batch fit: with ``length_scale`` None and at least ``fit_samples`` samples, ℓ is fitted
        first on ``fit_samples`` samples spread evenly over the whole batch, and the batch's mean
        is the prior mean; then fit streams every sample in. (Streaming alone would fit ℓ on the
        first ``fit_samples``: a taught session lists its areas one after another, so that is one
        area, whose few centimetres say nothing about the length scale across the gap to the next
        one — a short ℓ there and the posterior falls back to its mean between the areas, which
        must then be a taught posture, not q = 0.)"""
        n = len(x)
        if self.config.length_scale is None and self.fitted is None and n >= self.config.fit_samples:
            if self.n_in is None:
                self._draw_features(x.shape[1])
            pick = np.unique(np.linspace(0, n - 1, self.config.fit_samples).round().astype(int))
            self.y_mean = q.mean(axis=0)
            self._set_length_scales(x[pick], q[pick] - self.y_mean)

    def _centred(self, y: np.ndarray) -> np.ndarray:
        """y − μ (the GP models the deviation from its prior mean)."""
        return y if self.y_mean is None else y - self.y_mean

    def _set_length_scales(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Fit ℓ, σ_f on (x, y) by the marginal likelihood; redraw the features with ℓ. Returns Ω."""
        ell, sf = fit_hyperparameters(x, y, self.config.regulariser + self.config.jitter)
        self.fitted = (ell, sf)
        self.omega = self._omega0 / ell
        self._fit_x, self._fit_y = [], []
        return self.omega

    def _refit(self) -> None:
        """Fit ℓ, σ_f on the kept samples, redraw the features with them and rebuild A, c."""
        x, y = np.array(self._fit_x), np.array(self._fit_y)
        _, phase = self._feature_map()
        omega = self._set_length_scales(x, y)
        # σ_f stays signal_amplitude: with D ≪ N the weights' prior scale acts as the ridge, and the
        # fitted σ_f (0.42 m on the 7 → 3 stream) doubled the error (docs/online-learners.md)
        phi = self._amp * np.cos(x @ omega.T + phase)  # (N, D)
        a = phi.T @ phi
        a[np.diag_indices_from(a)] += self.config.regulariser + self.config.jitter
        self.r = np.ascontiguousarray(np.linalg.cholesky(a).T)
        self.c = phi.T @ self._centred(y)
        self._stale = max(self._stale, 1)

    @property
    def n_updates(self) -> int:
        return self._n

    def weights(self, force: bool = False) -> np.ndarray:
        """W (D × n_out), re-solved if new data arrived (and ``solve_every`` allows, or ``force``)."""
        r, c, w = self._stats()
        if self._stale and (force or self._stale >= self.config.solve_every or self._n <= self.config.solve_every):
            self._w = w = _solve_normal(r, c)
            self._stale = 0
        return w

    # --- prediction -------------------------------------------------------------------------
    def predict_with_jacobian(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if self.r is None:
            raise LearnerError("issgpr: predict before any update")
        x = as_vector(x, self.n_in, "x", self.name)
        w = self.weights()
        omega, phase = self._feature_map()
        arg = omega @ x + phase
        amp = self._amp
        y = amp * (w.T @ np.cos(arg))
        jac = -amp * ((w.T * np.sin(arg)) @ omega)
        return (y if self.y_mean is None else y + self.y_mean), jac

    def predict(self, x: np.ndarray) -> np.ndarray:
        """ŷ (n × n_out) for inputs x (n × n_in), vectorised (the map is static)."""
        if self.r is None:
            raise LearnerError("issgpr: predict before any update")
        x = np.asarray(x, dtype=np.float64)
        if x.ndim != 2 or x.shape[1] != self.n_in or not np.all(np.isfinite(x)):
            raise LearnerError(f"issgpr: x must be finite with shape (n, {self.n_in}), got {x.shape}")
        omega, phase = self._feature_map()
        y = self._amp * np.cos(x @ omega.T + phase) @ self.weights()
        return y if self.y_mean is None else y + self.y_mean

    # --- persistence ------------------------------------------------------------------------
    def export_params(self) -> tuple[dict, dict[str, np.ndarray]]:
        cfg = dataclasses.asdict(self.config)
        cfg.update(n_in=self.n_in, n_out=self.n_out)
        if isinstance(cfg["length_scale"], tuple):
            cfg["length_scale"] = list(cfg["length_scale"])
        config = {"learner": self.name, "config": cfg, "n_updates": self._n}
        if self.fitted is not None:
            config["fitted"] = {"length_scale": [float(v) for v in self.fitted[0]], "signal_amplitude": self.fitted[1]}
        arrays: dict[str, np.ndarray] = {}
        if self.r is not None:
            omega, phase = self._feature_map()
            r, c, _ = self._stats()
            arrays = {
                "omega": omega.copy(),
                "phase": phase.copy(),
                "r": r.copy(),
                "c": c.copy(),
                "w": self.weights(force=True).copy(),
            }
            if self.y_mean is not None:
                arrays["y_mean"] = self.y_mean.copy()
            if self.config.length_scale is None and self.fitted is None:  # still collecting for the fit
                n_in, n_out = omega.shape[1], c.shape[1]
                arrays["fit_x"] = np.array(self._fit_x).reshape(-1, n_in)
                arrays["fit_y"] = np.array(self._fit_y).reshape(-1, n_out)
        return config, arrays

    @classmethod
    def import_params(cls, config: dict, arrays: dict[str, np.ndarray]) -> IssgprLearner:
        learner, n = cls._rebuild(config)
        if not isinstance(learner, IssgprLearner):  # _rebuild makes a cls
            raise LearnerError("bad issgpr parameters: not an ISSGPR model")
        self = learner
        if not arrays:
            return self
        d, ni, no = self.config.n_features, self.n_in, self.n_out
        if ni is None or no is None:
            raise LearnerError("bad issgpr parameters: arrays given but config n_in/n_out missing")
        want = {"omega": (d, ni), "phase": (d,), "r": (d, d), "c": (d, no), "w": (d, no)}
        for k, shape in want.items():
            if k not in arrays or np.shape(arrays[k]) != shape:
                raise LearnerError(f"bad issgpr parameters: array {k!r} missing or not of shape {shape}")
        self.omega, self.phase = np.array(arrays["omega"], float), np.array(arrays["phase"], float)
        self.r, self.c = np.array(arrays["r"], float), np.array(arrays["c"], float)
        self._w, self._stale, self._n = np.array(arrays["w"], float), 0, n
        if "y_mean" in arrays:  # absent in models written before 0.3.0's batch fit: a zero mean
            if np.shape(arrays["y_mean"]) != (no,) or not np.all(np.isfinite(arrays["y_mean"])):
                raise LearnerError(f"bad issgpr parameters: array 'y_mean' not finite of shape ({no},)")
            self.y_mean = np.array(arrays["y_mean"], float)
        if self.config.length_scale is None:
            fitted = config.get("fitted")
            if fitted is not None:
                try:
                    ell = np.asarray(fitted["length_scale"], float).reshape(ni)
                    self.fitted = (ell, float(fitted["signal_amplitude"]))
                except (KeyError, TypeError, ValueError) as exc:
                    raise LearnerError(f"bad issgpr parameters: fitted length scales ({exc})") from None
            else:  # still collecting: the provisional features are Ω₀ (ℓ = 1)
                fx, fy = (
                    np.asarray(arrays.get("fit_x", np.zeros((0, ni))), float),
                    np.asarray(arrays.get("fit_y", np.zeros((0, no))), float),
                )
                if fx.ndim != 2 or fx.shape[1:] != (ni,) or fy.shape != (fx.shape[0], no):
                    raise LearnerError("bad issgpr parameters: arrays 'fit_x'/'fit_y' missing or of the wrong shape")
                self._omega0 = self._feature_map()[0].copy()
                self._fit_x, self._fit_y = list(fx), list(fy)
        return self
