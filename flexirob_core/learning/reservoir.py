"""The FlexIRob reservoir network: BPDC-trained readout plus intrinsic plasticity (paper Sec. III).

Network (paper eqs. 1–2, Δt = 1). State z(k) = (u(k), y(k), q(k)) with input u = end-effector
position (3, linear neurons), reservoir y (N = 300 logistic neurons) and output q (7 joint
angles, linear neurons)::

    x(k+1) = W_inp u(k) + W_res y(k) + W_fb q(k)          (W_net z(k) with Δt = 1)
    y_i    = 1 / (1 + exp(−a_i x_i − b_i))                 (parametrised logistic, gain a, bias b)
    q̂      = W_out y                                       (linear readout, the only trained weights)

Learning, online and per network iteration:

* BPDC, simplified (eq. 3), a normalised LMS step on the readout::

      Δw_ij = η_BPDC / ‖y‖² · y_j (q_i − q̂_i)             (y: the state that produced q̂)

* intrinsic plasticity (eqs. 4–5, Triesch's rule for the logistic, desired mean activity μ)::

      Δb_i = η_IP (1 − (2 + 1/μ) y_i + y_i² / μ)
      Δa_i = η_IP / a_i + x_i Δb_i

Interpretation decisions (the paper leaves them open; see docs/reservoir.md):

* **Table I connection rows.** "sparseness" is the connection probability (density) of a
  sub-matrix; "init. range" r draws the present weights uniformly from [−r, r]. Input→reservoir
  0.2/0.1, reservoir→reservoir 0.02/0.02. The "reservoir-output" row 0.2/0.1 is used for *both*
  the fixed output→reservoir feedback W_fb and the initial readout W_out (the trained matrix).
* **"Cycles".** The network is iterated ``cycles`` times per sample with the input held, so the
  Δt = 1 dynamics of a static mapping settle (the reservoir is strongly contractive: spectral
  radius ≈ 0.03); BPDC and IP adapt at every iteration of the adapting sweep. Table I's value
  (100) is :data:`PAPER_CYCLES`; the default is 10, which is faithful (the held state has
  settled to machine precision after ~10 iterations) and needs about as many BPDC steps in total
  to converge as 100 but far fewer evaluation iterations — see the benchmark for both.
* **Sample order.** The adapting sweep presents the samples in a seeded random order per epoch
  (``shuffle=True``): a normalised-LMS readout swept area by area forgets the first area; the
  evaluation sweep runs in the given order. ``shuffle=False`` sweeps in the given order.
* **Output feedback.** The feedback q(k) is the network's own output q̂ in both sweeps (no
  teacher forcing) so training and use see the same dynamics; ``teacher_forcing=True`` feeds the
  target instead during the adapting sweep.
* **Normalisation.** Inputs and outputs are mapped per dimension from the training data's
  [min, max] to [−1, 1] (a dimension with a range below 1e-9 gets range 1 so it maps to 0).
  The normalisation is part of the exported parameters.
* **MSE.** ``mse`` (the stopping criterion) is the mean over samples of the squared error of the
  7-vector output, summed over joints, in normalised units: MSE = 1/n Σ_k ‖q̂_n(k) − q_n(k)‖².
  Summing over joints makes the paper's 0.2 a meaningful bar (≈ 0.029 per joint, ≈ 6° joint
  error on the synthetic data) rather than one a mean predictor nearly meets. ``mse_rad`` follows
  the :class:`~flexirob_core.learning.base.FitProgress` contract: mean over samples *and* joints, rad².
* **Epochs.** One adapting sweep through the data in the given order (state reset at its start),
  then one evaluation sweep without adaptation (state reset); stop when the evaluation MSE is
  below ``mse_threshold`` (0.2) or after ``max_epochs`` (1000).
* μ = 0.2 (desired mean activity; the paper does not give it), initial gains a = 1, biases b = 0.
  :data:`FAST_START` (``ReservoirConfig.fast()``) is a documented option with other values for
  these three (and η_BPDC) that reaches the criterion in 10–110× fewer epochs on our data; it is not
  the default (the browser tool's training worker uses it, see training_worker.TOOL_START).

Determinism: all random weights come from ``numpy.random.default_rng(seed)``; the update order
is fixed, so one seed gives bit-identical weights.

Backends: the inner loops (adapting sweep, evaluation sweep, ``predict_one``'s iterations) run in
a numba-compiled kernel (:mod:`flexirob_core.learning.reservoir_kernels`, ``backend="numba"``, the
default when numba is importable) or in the numpy reference code (``backend="numpy"``). Both
compute the same operations in the same order; they differ only by floating-point rounding in
the dot products and ``exp`` (see docs/reservoir.md for by how much). The backend is a run-time
choice, not part of the exported parameters.
"""

from __future__ import annotations

import dataclasses
import os
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from flexirob_core.errors import LearnerError, TrainingCancelled, TrainingError
from flexirob_core.learning.base import (
    STOP_BUDGET,
    STOP_CRITERION,
    STOP_EPOCHS,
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

try:
    from flexirob_core.learning.reservoir_kernels import jagged_diagonal as _jagged_diagonal
    from flexirob_core.learning.reservoir_kernels import sweep_kernel as _sweep_kernel
except ImportError:  # numba missing: the numpy reference path still works
    _sweep_kernel = None  # type: ignore[assignment]
    _jagged_diagonal = None  # type: ignore[assignment]

BACKENDS = ("auto", "numba", "numpy")

PAPER_CYCLES = 100
"""Table I's "cycles"."""

CHUNK_ITERATIONS = 20_000
"""Network iterations between two looks at a fit's budget within a sweep (≈ 0.2–0.4 s): a sweep
of a large dataset runs in chunks (the state carries over, so the result is the same bit for
bit); a sweep of up to 2000 samples × 10 cycles is one chunk."""

FAST_START: dict[str, float] = {"gain_init": 80.0, "bias_init": -5.0, "mu": 0.05, "eta_bpdc": 0.05}
"""Documented option for fast training (off by default; ``ReservoirConfig.fast()``).

Everything of BPDC + IP stays: eqs. 3–5, Table I's weights, η_IP, cycles, epochs and the
criterion. Three of the four values are ones the paper does not give:

* initial gain a = 80 (ours otherwise 1): IP (eq. 5, Δa ≈ η_IP/a) grows a only as
  a² ≈ 1 + 2 η_IP · (adapting iterations), ≈ +1 in a² per epoch on 320 samples × 10 cycles, and
  with Table I's ±0.1 input weights the states are nearly affine in (u, q̂) until a ≈ 20–40 — the
  readout cannot fit a non-affine map before that (the paper default's hundreds of epochs);
* IP's desired mean activity μ = 0.05 (ours otherwise 0.2) and initial bias b = −5 (otherwise
  0, so that a·x + b starts in the range IP drives it to): sparser activity shrinks the
  common-mode component of the states y > 0, which dominates the normalised-LMS step of eq. 3;
  the readout's small-eigenvalue directions, where the non-affine part of the map lives, then
  converge several times faster (eigenvalues > 10⁻³ of the normalised state correlation after one
  epoch on the wiggle set: 1 with the paper's start, 8 with a = 80 alone, 14 with this start);
* η_BPDC = 0.05 instead of Table I's 0.015 is the one deviation from a value the paper gives
  (with 0.015 the same start needs 1.3–2.4× the epochs on the wiggle sets).

Measured in docs/reservoir.md and ``benchmarks/bench_training_speed.py``.
"""


@dataclass(frozen=True)
class ReservoirConfig:
    """Construction and learning parameters; defaults are Table I of the FlexIRob paper."""

    n_reservoir: int = 300
    inp_sparseness: float = 0.2
    inp_range: float = 0.1
    res_sparseness: float = 0.02
    res_range: float = 0.02
    out_sparseness: float = 0.2  # output→reservoir feedback and initial readout
    out_range: float = 0.1
    eta_ip: float = 0.00015
    eta_bpdc: float = 0.015
    mu: float = 0.2  # IP's desired mean activity
    cycles: int = 10  # network iterations per sample (Table I: 100, see docstring)
    mse_threshold: float = 0.2  # normalised units
    max_epochs: int = 1000
    teacher_forcing: bool = False
    shuffle: bool = True  # present samples in a seeded random order in the adapting sweep
    gain_init: float = 1.0
    bias_init: float = 0.0
    seed: int = 0

    @classmethod
    def fast(cls, **overrides) -> ReservoirConfig:
        """Table I with :data:`FAST_START` (a = 80, b = −5, μ = 0.05, η_BPDC 0.05) and ``overrides``."""
        return cls(**{**FAST_START, **overrides}).validated()

    def validated(self) -> ReservoirConfig:
        """Return self or raise :class:`LearnerError` naming the bad field."""
        if self.n_reservoir < 1:
            raise LearnerError("n_reservoir must be >= 1")
        for f in ("inp_sparseness", "res_sparseness", "out_sparseness"):
            v = getattr(self, f)
            if not 0.0 <= v <= 1.0:
                raise LearnerError(f"{f} must be in [0, 1], got {v}")
        for f in ("inp_range", "res_range", "out_range", "eta_ip", "eta_bpdc"):
            if not (np.isfinite(getattr(self, f)) and getattr(self, f) >= 0):
                raise LearnerError(f"{f} must be a finite number >= 0")
        if not 0.0 < self.mu < 1.0:
            raise LearnerError(f"mu must be in (0, 1), got {self.mu}")
        if self.cycles < 1:
            raise LearnerError(f"cycles must be >= 1, got {self.cycles}")
        if self.max_epochs < 1:
            raise LearnerError(f"max_epochs must be >= 1, got {self.max_epochs}")
        if not (np.isfinite(self.mse_threshold) and self.mse_threshold >= 0):
            raise LearnerError("mse_threshold must be a finite number >= 0")
        if not self.gain_init > 0:
            raise LearnerError("gain_init must be > 0")
        return self


def _sparse_uniform(rng: np.random.Generator, shape: tuple[int, int], density: float, r: float) -> np.ndarray:
    """Dense array with each entry present with probability ``density``, uniform in [−r, r]."""
    mask = rng.random(shape) < density
    return np.where(mask, rng.uniform(-r, r, shape), 0.0)


def ip_update(x: np.ndarray, y: np.ndarray, a: np.ndarray, eta_ip: float, mu: float) -> tuple[np.ndarray, np.ndarray]:
    """Intrinsic plasticity steps (Δa, Δb) of eqs. 4–5 for activations x and outputs y."""
    db = eta_ip * (1.0 - (2.0 + 1.0 / mu) * y + (y * y) / mu)
    da = eta_ip / a + x * db
    return da, db


def bpdc_update(y: np.ndarray, q: np.ndarray, q_hat: np.ndarray, eta: float) -> np.ndarray:
    """Readout step ΔW_out (n_out × N) of eq. 3: η / ‖y‖² · (q − q̂) y^T."""
    return np.multiply.outer((eta / (y @ y + 1e-12)) * (q - q_hat), y)


@register_learner
class ReservoirLearner(Learner):
    """The paper's reservoir network (see the module docstring for every interpretation)."""

    name = "reservoir"
    n_in = 3
    n_out = 7

    def __init__(
        self,
        config: ReservoirConfig | None = None,
        *,
        backend: str = "auto",
        overlap_epochs: bool | None = None,
        **overrides,
    ) -> None:
        self.backend = _resolve_backend(backend)
        # evaluate epoch e in a second thread during epoch e + 1's adapting sweep (numba only)
        self.overlap_epochs = (os.cpu_count() or 1) >= 2 if overlap_epochs is None else bool(overlap_epochs)
        cfg = configure(config, ReservoirConfig, overrides, "reservoir")
        self.config = cfg.validated()
        self._init_weights()
        self._fitted = False
        self.result: FitResult | None = None
        self.norm_x = Normaliser(np.zeros(self.n_in), np.ones(self.n_in))
        self.norm_q = Normaliser(np.zeros(self.n_out), np.ones(self.n_out))
        self.reset()

    # --- construction -------------------------------------------------------------------------
    def _init_weights(self) -> None:
        c = self.config
        rng = np.random.default_rng(c.seed)
        n = c.n_reservoir
        # Fixed order of draws: the same seed gives bit-identical weights.
        self.w_inp = _sparse_uniform(rng, (n, self.n_in), c.inp_sparseness, c.inp_range)
        self.w_res = _sparse_uniform(rng, (n, n), c.res_sparseness, c.res_range)
        self.w_fb = _sparse_uniform(rng, (n, self.n_out), c.out_sparseness, c.out_range)
        self.w_out = _sparse_uniform(rng, (self.n_out, n), c.out_sparseness, c.out_range)
        self.gain = np.full(n, c.gain_init)
        self.bias = np.full(n, c.bias_init)
        self._refresh_sparse()

    def _refresh_sparse(self) -> None:
        """Derived forms of the fixed weights; call after replacing w_res or w_fb."""
        # numpy: CSR pays off for W_res only (~2 % dense: 5 µs vs 11 µs per product at N = 300).
        self._w_res_csr = sp.csr_matrix(self.w_res)
        # numba: W_res in jagged-diagonal form (same terms in the same order as scipy's CSR
        # product, so bit-identical to it, ≈ 25 % faster than CSR in the kernel: no mispredicted
        # exit per row); W_fb transposed so its product is a vector loop.
        csr = self._w_res_csr
        if _jagged_diagonal is not None:
            self._w_res_parts = _jagged_diagonal(
                csr.indptr.astype(np.int64),
                csr.indices.astype(np.int64),
                np.ascontiguousarray(csr.data, dtype=np.float64),
            )
        self._w_fb_t = np.ascontiguousarray(self.w_fb.T, dtype=np.float64)

    # --- dynamics -----------------------------------------------------------------------------
    def reset(self) -> None:
        self._y = np.zeros(self.config.n_reservoir)
        self._q_fb = np.zeros(self.n_out)  # normalised output 0 = centre of the trained range

    def _sweep(self, u: np.ndarray, target: np.ndarray | None, budget: Budget | None = None) -> np.ndarray:
        """Run the normalised sequence u (n×3) from a reset state; adapt if ``target`` is given.

        Returns the normalised output q̂ (n×7) of the last iteration of every sample. With a
        ``budget``, raises :class:`BudgetSpent` between chunks once it is spent.
        """
        if self.backend == "numpy":
            return self._sweep_numpy(u, target, budget)
        self.reset()
        drive = u @ self.w_inp.T  # same numpy product as the reference path
        return self._run_kernel(drive, target, budget)

    def _run_kernel(self, drive: np.ndarray, target: np.ndarray | None, budget: Budget | None = None) -> np.ndarray:
        """Run the compiled kernel from the current state (self._y, self._q_fb) and keep its end state."""
        self._own_arrays()
        out, self._y, self._q_fb = self._kernel(
            drive, target, self.w_out, self.gain, self.bias, self._y, self._q_fb, budget
        )
        return out

    def _chunk(self, budget: Budget | None) -> int:
        """Samples per chunk of a sweep: all of them without a budget."""
        if budget is None or budget.seconds is None:
            return 1 << 62
        return max(1, CHUNK_ITERATIONS // self.config.cycles)

    def _own_arrays(self) -> None:
        # The kernel updates w_out, gain and bias in place: make sure they are the learner's own
        # contiguous float64 arrays (a no-op unless someone assigned another array).
        for name in ("w_out", "gain", "bias"):
            arr = getattr(self, name)
            if not (
                isinstance(arr, np.ndarray)
                and arr.dtype == np.float64
                and arr.flags.c_contiguous
                and arr.flags.writeable
            ):
                setattr(self, name, np.array(arr, dtype=np.float64, order="C"))

    def _kernel(self, drive, target, w_out, gain, bias, y=None, q_fb=None, budget: Budget | None = None):
        """One compiled sweep over ``drive`` with explicit weights and start state (default: reset).

        Adapts ``w_out``, ``gain``, ``bias`` in place if ``target`` is given; touches nothing of
        self otherwise, so it can run in a thread beside another sweep. Returns (q̂, y, q_fb).
        With a ``budget`` the sweep runs in chunks and raises :class:`BudgetSpent` before a chunk
        once the budget is spent.
        """
        c = self.config
        adapt = target is not None
        tgt = np.ascontiguousarray(target, dtype=np.float64) if adapt else np.zeros((0, self.n_out))
        y = np.zeros(c.n_reservoir) if y is None else np.array(y, dtype=np.float64)
        q_fb = np.zeros(self.n_out) if q_fb is None else np.array(q_fb, dtype=np.float64)
        out = np.empty((len(drive), self.n_out))
        perm, jd_ptr, jd_col, jd_val = self._w_res_parts
        drive = np.ascontiguousarray(drive, dtype=np.float64)
        step = self._chunk(budget)
        for k0 in range(0, len(drive), step):
            if budget is not None:
                budget.check()
            k1 = min(k0 + step, len(drive))
            _sweep_kernel(
                drive[k0:k1],
                tgt[k0:k1] if adapt else tgt,
                adapt,
                adapt and c.teacher_forcing,
                c.cycles,
                perm,
                jd_ptr,
                jd_col,
                jd_val,
                self._w_fb_t,
                w_out,
                gain,
                bias,
                y,
                q_fb,
                c.eta_bpdc,
                c.eta_ip,
                2.0 + 1.0 / c.mu,
                1.0 / c.mu,
                out[k0:k1],
            )
        return out, y, q_fb

    def _sweep_numpy(self, u: np.ndarray, target: np.ndarray | None, budget: Budget | None = None) -> np.ndarray:
        """The numpy reference of :meth:`_sweep`."""
        c = self.config
        self.reset()
        y, q_fb = self._y, self._q_fb
        w_res, w_fb, w_out = self._w_res_csr, self.w_fb, self.w_out
        a, b = self.gain, self.bias
        drive = u @ self.w_inp.T  # input contribution, constant while a sample is held
        out = np.empty((len(u), self.n_out))
        adapt = target is not None
        eta, eta_ip, mu = c.eta_bpdc, c.eta_ip, c.mu
        k_y2 = 2.0 + 1.0 / mu
        inv_mu = 1.0 / mu
        tf = adapt and c.teacher_forcing
        step = self._chunk(budget)
        for k in range(len(u)):
            if budget is not None and k % step == 0:
                budget.check()
            d = drive[k]
            for _ in range(c.cycles):
                x = d + w_res @ y + w_fb @ q_fb
                y = 1.0 / (1.0 + np.exp(-(a * x + b)))
                q_hat = w_out @ y
                if target is not None:
                    qk = target[k]
                    # eq. 3 (in place: w_out is the learner's array)
                    w_out += np.multiply.outer((eta / (y @ y)) * (qk - q_hat), y)
                    # eqs. 4–5, with the pre-update gain in Δa
                    db = eta_ip * (1.0 - k_y2 * y + inv_mu * (y * y))
                    a += eta_ip / a + x * db
                    b += db
                    q_fb = qk if tf else q_hat
                else:
                    q_fb = q_hat
            out[k] = q_hat
        self._y, self._q_fb = y, q_fb
        return out

    def predict_one(self, x: np.ndarray) -> np.ndarray:
        if not self._fitted:
            raise LearnerError("the reservoir is not trained yet (call fit first)")
        x = np.asarray(x, dtype=np.float64).reshape(-1)
        if x.shape != (self.n_in,) or not np.all(np.isfinite(x)):
            raise LearnerError(f"x must be {self.n_in} finite numbers, got shape {x.shape}")
        d = self.w_inp @ self.norm_x.forward(x)
        if self.backend != "numpy":
            return self.norm_q.inverse(self._run_kernel(d[None, :], None)[0])
        y, q_fb = self._y, self._q_fb
        for _ in range(self.config.cycles):
            xa = d + self._w_res_csr @ y + self.w_fb @ q_fb
            y = 1.0 / (1.0 + np.exp(-(self.gain * xa + self.bias)))
            q_fb = self.w_out @ y
        self._y, self._q_fb = y, q_fb
        return self.norm_q.inverse(q_fb)

    def predict(self, x: np.ndarray) -> np.ndarray:
        if not self._fitted:
            raise LearnerError("the reservoir is not trained yet (call fit first)")
        x = np.asarray(x, dtype=np.float64)
        if x.ndim != 2 or x.shape[1] != self.n_in:
            raise LearnerError(f"x must have shape (n, {self.n_in}), got {x.shape}")
        if not np.all(np.isfinite(x)):
            raise LearnerError("x contains NaN or inf")
        return self.norm_q.inverse(self._sweep(self.norm_x.forward(x), None))

    # --- training -----------------------------------------------------------------------------
    def fit(
        self,
        x: np.ndarray,
        q: np.ndarray,
        progress: ProgressCallback | None = None,
        *,
        budget: Budget | float | None = None,
    ) -> FitResult:
        """Epochs of (adapting sweep, evaluation sweep) until MSE < threshold, the epoch cap, or the budget.

        Starts from the seed's initial weights, so refitting is deterministic. A fit that stops
        without meeting the criterion (epoch cap, or ``budget`` seconds of wall time spent — looked
        at between chunks of a sweep, :data:`CHUNK_ITERATIONS`) keeps the weights of its best
        epoch (lowest evaluation MSE). A budget spent before the first epoch's evaluation is a
        :class:`TrainingError` (there is no model to keep). If ``progress`` raises
        :class:`TrainingCancelled` the learner is left unfitted and the error propagates.
        """
        x, q = validate_dataset(x, q, self.n_in, self.n_out)
        c = self.config
        clock = Budget.of(budget)
        t0 = time.perf_counter()
        self._init_weights()
        self._fitted = False
        self.norm_x, self.norm_q = Normaliser.fit(x), Normaliser.fit(q)
        u, qn = self.norm_x.forward(x), self.norm_q.forward(q)
        scale2 = self.norm_q.half_range**2
        history: list[float] = []
        mse = mse_rad = float("inf")
        converged = False
        epoch = 0
        stop_reason = STOP_EPOCHS
        # the best epoch so far: (mse, mse_rad, epoch, (w_out, gain, bias))
        best: tuple[float, float, int, tuple[np.ndarray, np.ndarray, np.ndarray]] | None = None
        # With the compiled kernel (it releases the GIL) the evaluation sweep of epoch e runs on a
        # snapshot of the weights in a second thread while the main thread already runs the
        # adapting sweep of epoch e + 1; if epoch e stops the fit, the snapshot is put back. The
        # arithmetic is the same as one sweep after the other, so are the results (bit for bit).
        overlap = self.backend == "numba" and self.overlap_epochs
        pool = ThreadPoolExecutor(1, thread_name_prefix="reservoir-eval") if overlap else None
        order_rng = np.random.default_rng([c.seed, 1])

        def adapting_sweep() -> None:
            if c.shuffle:
                idx = order_rng.permutation(len(u))
                self._sweep(u[idx], qn[idx], clock)
            else:
                self._sweep(u, qn, clock)

        try:
            with np.errstate(over="ignore"):  # exp overflow saturates the logistic to 0, harmless
                adapting_sweep()
                for epoch in range(1, c.max_epochs + 1):
                    snapshot = None
                    if pool is not None and epoch < c.max_epochs:
                        self._own_arrays()
                        snapshot = (self.w_out.copy(), self.gain.copy(), self.bias.copy())
                        drive = u @ self.w_inp.T  # as in _sweep
                        evaluation = pool.submit(self._kernel, drive, None, *snapshot, None, None, clock)
                        look_ahead: BaseException | None = None
                        try:
                            adapting_sweep()  # epoch + 1, on the live arrays
                        except BudgetSpent as exc:
                            look_ahead = exc  # epoch's own evaluation may still have finished
                        q_eval = evaluation.result()[0]  # BudgetSpent if the evaluation ran out
                    else:
                        look_ahead = None
                        q_eval = self._sweep(u, None, clock)
                    err = q_eval - qn
                    mse = float(np.mean(np.sum(err * err, axis=1)))
                    mse_rad = float(np.mean(err * err * scale2))
                    stop = mse < c.mse_threshold or not np.isfinite(mse) or epoch == c.max_epochs
                    if stop and snapshot is not None:  # undo the look-ahead sweep of epoch + 1
                        self.w_out, self.gain, self.bias = snapshot
                    if not np.isfinite(mse):
                        raise LearnerError(f"training diverged at epoch {epoch} (MSE is not finite)")
                    history.append(mse)
                    if best is None or mse < best[0]:
                        weights = snapshot or (self.w_out.copy(), self.gain.copy(), self.bias.copy())
                        best = (mse, mse_rad, epoch, weights)
                    if progress is not None:
                        progress(clock.progress(epoch, c.max_epochs, mse, mse_rad))
                    if mse < c.mse_threshold:
                        converged = True
                        stop_reason = STOP_CRITERION
                        break
                    if look_ahead is not None:
                        raise look_ahead
                    if snapshot is None and epoch < c.max_epochs:
                        adapting_sweep()  # epoch + 1
        except TrainingCancelled:
            self._fitted = False
            raise
        except BudgetSpent:
            stop_reason = STOP_BUDGET
            if best is None:
                self._fitted = False
                raise TrainingError(
                    f"the {clock.seconds:g} s time budget ran out before the first epoch of {len(x)} samples "
                    "finished: give a larger budget (--budget) or fewer samples, or try the esn-ridge learner "
                    "(--learner esn-ridge)"
                ) from None
        finally:
            if pool is not None:
                pool.shutdown(wait=True)
        best_epoch = epoch
        if not converged and best is not None:  # keep the best epoch so far
            mse, mse_rad, best_epoch, (self.w_out, self.gain, self.bias) = best
        self._fitted = True
        self.reset()
        self.result = FitResult(
            len(history),
            mse,
            mse_rad,
            converged,
            time.perf_counter() - t0,
            len(x),
            tuple(history),
            stop_reason=stop_reason,
            mse_threshold=c.mse_threshold,
            budget_s=clock.seconds,
            best_epoch=best_epoch,
        )
        return self.result

    @property
    def is_fitted(self) -> bool:
        return self._fitted

    # --- parameters ---------------------------------------------------------------------------
    def export_params(self) -> tuple[dict, dict[str, np.ndarray]]:
        config = {"learner": self.name, "config": dataclasses.asdict(self.config), "fitted": self._fitted}
        if self.result is not None:
            config["result"] = fit_result_to_json(self.result)
        arrays = {
            "w_inp": self.w_inp,
            "w_res": self.w_res,
            "w_fb": self.w_fb,
            "w_out": self.w_out,
            "gain": self.gain,
            "bias": self.bias,
            "x_centre": self.norm_x.centre,
            "x_half_range": self.norm_x.half_range,
            "q_centre": self.norm_q.centre,
            "q_half_range": self.norm_q.half_range,
        }
        return config, {k: v.copy() for k, v in arrays.items()}

    @classmethod
    def import_params(cls, config: dict, arrays: dict[str, np.ndarray], backend: str = "auto") -> ReservoirLearner:
        try:
            cfg = ReservoirConfig(**config["config"])
        except (KeyError, TypeError) as exc:
            raise LearnerError(f"bad reservoir parameters: {exc}") from None
        self = cls(cfg, backend=backend)
        n = cfg.n_reservoir
        shapes = {
            "w_inp": (n, cls.n_in),
            "w_res": (n, n),
            "w_fb": (n, cls.n_out),
            "w_out": (cls.n_out, n),
            "gain": (n,),
            "bias": (n,),
            "x_centre": (cls.n_in,),
            "x_half_range": (cls.n_in,),
            "q_centre": (cls.n_out,),
            "q_half_range": (cls.n_out,),
        }
        got = checked_arrays(arrays, shapes)
        self.w_inp, self.w_res, self.w_fb, self.w_out = got["w_inp"], got["w_res"], got["w_fb"], got["w_out"]
        self.gain, self.bias = got["gain"], got["bias"]
        self.norm_x = Normaliser(got["x_centre"], got["x_half_range"])
        self.norm_q = Normaliser(got["q_centre"], got["q_half_range"])
        self._refresh_sparse()
        self._fitted = bool(config.get("fitted", True))
        if "result" in config:
            self.result = fit_result_from_json(config["result"])
        self.reset()
        return self


def _resolve_backend(backend: str) -> str:
    """ "auto" → "numba" if numba is importable, else "numpy"; "numba" without numba is an error."""
    if backend not in BACKENDS:
        raise LearnerError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if backend == "auto":
        return "numba" if _sweep_kernel is not None else "numpy"
    if backend == "numba" and _sweep_kernel is None:
        raise LearnerError("backend 'numba' needs the numba package (pip install numba)")
    return backend
