"""numba-compiled inner loops of :class:`~flexirob_core.learning.reservoir.ReservoirLearner`.

One kernel, :func:`sweep_kernel`, runs a normalised input sequence through the network —
``cycles`` Δt = 1 iterations per held sample — and, in the adapting sweep, applies BPDC (eq. 3)
and intrinsic plasticity (eqs. 4–5) at every iteration, exactly as the numpy reference
``ReservoirLearner._sweep_numpy`` does, operation for operation:

    x    = (d + W_res y) + W_fb q_fb
    y    = 1 / (1 + exp(−(a x + b)))
    q̂    = W_out y
    W_out += (η / (y·y)) (q − q̂) yᵀ                  (adapting sweep only)
    Δb   = η_IP ((1 − (2 + 1/μ) y) + (1/μ) y²);  a += η_IP / a + x Δb;  b += Δb
    q_fb = q̂  (or the target with teacher forcing)

Only the summation order of the three dot products differs from numpy/BLAS (fixed here, so a
compiled run is bit-reproducible): W_res y is summed over each row's entries in column order — the
same order as scipy's CSR mat-vec, so that term is bit-identical —, W_fb q_fb over the 7 columns
in order, and y·y and W_out y with 8 interleaved partial sums.

W_res is stored in jagged-diagonal form (JAD, see :func:`jagged_diagonal`): rows sorted by their
number of entries, longest first, and the w-th entries of all rows that have one stored
together. The product then runs diagonal by diagonal over independent rows — no branch on each
row's length (with CSR's ≈ 6 entries per row the loop exit is mispredicted on every row) — and
still adds each row's terms in column order, starting from 0.0, exactly as CSR does. ``exp`` is LLVM's/libm's rather than
numpy's SIMD one. No fast-math: no reassociation, no fused multiply-add.

Kept free of any import from the package so that a spawned training process loads it from the
on-disk cache (``cache=True``) without compiling.
"""

from __future__ import annotations

import numpy as np
from numba import njit

_LANES = 8


def jagged_diagonal(
    indptr: np.ndarray, indices: np.ndarray, data: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """JAD form (perm, jd_ptr, jd_col, jd_val) of a CSR matrix (plain numpy, built once per network).

    ``perm[r]`` is the row stored at position r (rows by decreasing length, ties in row order);
    diagonal w holds entry w of rows perm[0 : jd_ptr[w + 1] − jd_ptr[w]], at
    ``jd_col/jd_val[jd_ptr[w] + r]``.
    """
    lengths = np.diff(indptr).astype(np.int64)
    perm = np.argsort(-lengths, kind="stable").astype(np.int64)
    width = int(lengths.max()) if len(lengths) else 0
    counts = np.array([np.count_nonzero(lengths > w) for w in range(width)], dtype=np.int64)
    jd_ptr = np.zeros(width + 1, dtype=np.int64)
    jd_ptr[1:] = np.cumsum(counts)
    jd_col = np.empty(int(jd_ptr[-1]), dtype=np.int64)
    jd_val = np.empty(int(jd_ptr[-1]), dtype=np.float64)
    for w in range(width):
        rows = perm[: counts[w]]
        src = indptr[rows] + w
        jd_col[jd_ptr[w] : jd_ptr[w + 1]] = indices[src]
        jd_val[jd_ptr[w] : jd_ptr[w + 1]] = data[src]
    return perm, jd_ptr, jd_col, jd_val


@njit(cache=True, nogil=True)
def _dot8(w, i, v):
    """Σ_j w[i, j] v[j] with 8 interleaved partial sums, combined pairwise (fixed order)."""
    n = v.shape[0]
    s0 = s1 = s2 = s3 = s4 = s5 = s6 = s7 = 0.0
    j = 0
    while j + _LANES <= n:
        s0 += w[i, j] * v[j]
        s1 += w[i, j + 1] * v[j + 1]
        s2 += w[i, j + 2] * v[j + 2]
        s3 += w[i, j + 3] * v[j + 3]
        s4 += w[i, j + 4] * v[j + 4]
        s5 += w[i, j + 5] * v[j + 5]
        s6 += w[i, j + 6] * v[j + 6]
        s7 += w[i, j + 7] * v[j + 7]
        j += _LANES
    s = ((s0 + s1) + (s2 + s3)) + ((s4 + s5) + (s6 + s7))
    while j < n:
        s += w[i, j] * v[j]
        j += 1
    return s


@njit(cache=True, nogil=True)
def _sumsq8(v):
    """Σ_j v[j]² with 8 interleaved partial sums (fixed order)."""
    n = v.shape[0]
    s0 = s1 = s2 = s3 = s4 = s5 = s6 = s7 = 0.0
    j = 0
    while j + _LANES <= n:
        s0 += v[j] * v[j]
        s1 += v[j + 1] * v[j + 1]
        s2 += v[j + 2] * v[j + 2]
        s3 += v[j + 3] * v[j + 3]
        s4 += v[j + 4] * v[j + 4]
        s5 += v[j + 5] * v[j + 5]
        s6 += v[j + 6] * v[j + 6]
        s7 += v[j + 7] * v[j + 7]
        j += _LANES
    s = ((s0 + s1) + (s2 + s3)) + ((s4 + s5) + (s6 + s7))
    while j < n:
        s += v[j] * v[j]
        j += 1
    return s


@njit(cache=True, nogil=True)
def sweep_kernel(
    drive,
    target,
    adapt,
    teacher_forcing,
    cycles,
    perm,
    jd_ptr,
    jd_col,
    jd_val,
    w_fb_t,
    w_out,
    a,
    b,
    y,
    q_fb,
    eta,
    eta_ip,
    k_y2,
    inv_mu,
    out,
):
    """Run ``cycles`` iterations per row of ``drive`` (n×N, the input term W_inp u).

    State ``y`` (N) and ``q_fb`` (n_out) are read and updated in place; with ``adapt`` the
    readout ``w_out`` (n_out×N), gains ``a`` and biases ``b`` are updated in place towards
    ``target`` (n×n_out). ``W_res`` is in JAD form (:func:`jagged_diagonal`), ``w_fb_t`` is
    W_fbᵀ (n_out×N, contiguous). Writes the last iteration's q̂ of each sample to ``out``.
    """
    n = drive.shape[0]
    n_res = y.shape[0]
    n_out = w_out.shape[0]
    x = np.empty(n_res)
    f = np.empty(n_res)
    w_y = np.empty(n_res)  # (W_res y) in JAD row order
    q_hat = np.empty(n_out)
    c = np.empty(n_out)
    for k in range(n):
        for _ in range(cycles):
            # feedback term W_fb q_fb, summed over the outputs in order
            for i in range(n_res):
                f[i] = 0.0
            for j in range(n_out):
                qj = q_fb[j]
                for i in range(n_res):
                    f[i] += w_fb_t[j, i] * qj
            # x = (d + W_res y) + W_fb q_fb with the *previous* y, then the new y
            for r in range(n_res):
                w_y[r] = 0.0
            for w in range(jd_ptr.shape[0] - 1):
                p0 = jd_ptr[w]
                for r in range(jd_ptr[w + 1] - p0):
                    w_y[r] += jd_val[p0 + r] * y[jd_col[p0 + r]]
            for r in range(n_res):
                i = perm[r]
                x[i] = (drive[k, i] + w_y[r]) + f[i]
            for i in range(n_res):
                y[i] = 1.0 / (1.0 + np.exp(-(a[i] * x[i] + b[i])))
            for i in range(n_out):
                q_hat[i] = _dot8(w_out, i, y)
            if adapt:
                # eq. 3, the normalised LMS step on the readout
                s = eta / _sumsq8(y)
                for i in range(n_out):
                    c[i] = s * (target[k, i] - q_hat[i])
                for i in range(n_out):
                    ci = c[i]
                    for j in range(n_res):
                        w_out[i, j] += ci * y[j]
                # eqs. 4–5, with the pre-update gain in Δa
                for i in range(n_res):
                    yi = y[i]
                    db = eta_ip * ((1.0 - k_y2 * yi) + inv_mu * (yi * yi))
                    a[i] += eta_ip / a[i] + x[i] * db
                    b[i] += db
                if teacher_forcing:
                    for i in range(n_out):
                        q_fb[i] = target[k, i]
                else:
                    for i in range(n_out):
                        q_fb[i] = q_hat[i]
            else:
                for i in range(n_out):
                    q_fb[i] = q_hat[i]
        for i in range(n_out):
            out[k, i] = q_hat[i]
