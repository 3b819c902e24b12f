"""The BPDC reservoir: eqs. 3–5 by hand, learning the two-area task, determinism, round trip."""

from __future__ import annotations

import numpy as np
import pytest
from synthetic import two_area_dataset, two_posture_wiggles

from flexirob_core.errors import DatasetError, LearnerError, TrainingCancelled
from flexirob_core.learning.reservoir import ReservoirConfig, ReservoirLearner


@pytest.fixture(scope="module")
def data():
    return two_area_dataset(180, seed=0)


@pytest.fixture(scope="module")
def heldout():
    return two_area_dataset(60, seed=3)  # other helix samples, ±2 mm jitter


@pytest.fixture(scope="module")
def trained(data):
    x, q, _ = data
    learner = ReservoirLearner(seed=0)
    result = learner.fit(x, q)
    return learner, result


def test_table_one_defaults():
    c = ReservoirConfig()
    assert (c.n_reservoir, c.inp_sparseness, c.inp_range, c.res_sparseness, c.res_range) == (300, 0.2, 0.1, 0.02, 0.02)
    assert (c.out_sparseness, c.out_range, c.eta_ip, c.eta_bpdc) == (0.2, 0.1, 0.00015, 0.015)
    assert (c.mse_threshold, c.max_epochs) == (0.2, 1000)
    with pytest.raises(Exception):
        c.cycles = 3  # frozen


@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_bpdc_and_ip_equal_hand_computed_values(backend):
    """One adapting iteration of a 5-neuron network against eqs. 1–5 written out by hand."""
    net = ReservoirLearner(
        n_reservoir=5, cycles=1, eta_bpdc=0.015, eta_ip=0.00015, mu=0.2, shuffle=False, backend=backend
    )
    rng = np.random.default_rng(7)
    net.w_inp = rng.uniform(-1, 1, (5, 3))
    net.w_res = rng.uniform(-0.5, 0.5, (5, 5))
    net.w_fb = rng.uniform(-0.5, 0.5, (5, 7))
    net.w_out = rng.uniform(-0.5, 0.5, (7, 5))
    net.gain = rng.uniform(0.5, 1.5, 5)
    net.bias = rng.uniform(-0.5, 0.5, 5)
    net._refresh_sparse()
    u = np.array([[0.3, -0.7, 0.2]])
    target = rng.uniform(-1, 1, (1, 7))
    w_out0, a0, b0 = net.w_out.copy(), net.gain.copy(), net.bias.copy()

    # by hand: from the reset state y = 0, q = 0 the activation is the input drive alone
    eta, eta_ip, mu = 0.015, 0.00015, 0.2
    x = [sum(net.w_inp[i, j] * u[0, j] for j in range(3)) for i in range(5)]
    y = [1.0 / (1.0 + np.exp(-a0[i] * x[i] - b0[i])) for i in range(5)]
    q_hat = [sum(w_out0[i, j] * y[j] for j in range(5)) for i in range(7)]
    norm2 = sum(v * v for v in y)
    w_expected = np.array(
        [[w_out0[i, j] + eta / norm2 * y[j] * (target[0, i] - q_hat[i]) for j in range(5)] for i in range(7)]
    )
    db = [eta_ip * (1 - (2 + 1 / mu) * y[i] + y[i] ** 2 / mu) for i in range(5)]
    da = [eta_ip / a0[i] + x[i] * db[i] for i in range(5)]

    out = net._sweep(u, target)
    np.testing.assert_allclose(out[0], q_hat, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(net.w_out, w_expected, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(net.gain, a0 + np.array(da), rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(net.bias, b0 + np.array(db), rtol=1e-13, atol=1e-15)


def test_weights_follow_table_one_sparseness_and_ranges():
    net = ReservoirLearner(seed=3)
    for w, density, r in ((net.w_inp, 0.2, 0.1), (net.w_res, 0.02, 0.02), (net.w_fb, 0.2, 0.1), (net.w_out, 0.2, 0.1)):
        assert np.max(np.abs(w)) <= r
        assert abs(np.mean(w != 0) - density) < 0.35 * density + 0.02


def test_learns_two_areas_and_predicts_held_out_points(trained, data, heldout):
    learner, result = trained
    _, q, area = data
    assert result.converged and result.mse < 0.2
    assert result.epochs == len(result.mse_history) and result.samples == len(q)
    posture_gap = np.degrees(np.linalg.norm(q[area == 0].mean(0) - q[area == 1].mean(0)))
    xt, qt, at = heldout
    err = np.degrees(np.linalg.norm(learner.predict(xt) - qt, axis=1))
    for a in (0, 1):
        assert err[at == a].mean() < 0.25 * posture_gap, (a, err[at == a].mean(), posture_gap)


def test_fixed_seed_gives_identical_weights(data):
    x, q, _ = data
    runs = []
    for _ in range(2):
        net = ReservoirLearner(seed=5, max_epochs=2, mse_threshold=0.0)
        net.fit(x[::3], q[::3])
        runs.append(net.export_params()[1])
    for k in runs[0]:
        assert np.array_equal(runs[0][k], runs[1][k]), k
    other = ReservoirLearner(seed=6)
    assert not np.array_equal(other.w_res, ReservoirLearner(seed=5).w_res)


def test_export_import_round_trip_is_exact(trained, heldout):
    learner, _ = trained
    config, arrays = learner.export_params()
    clone = ReservoirLearner.import_params(config, arrays)
    for k, v in clone.export_params()[1].items():
        assert np.array_equal(v, arrays[k])
    assert clone.config == learner.config and clone.result == learner.result
    xt = heldout[0]
    assert np.array_equal(clone.predict(xt), learner.predict(xt))


def test_import_rejects_bad_arrays(trained):
    config, arrays = trained[0].export_params()
    with pytest.raises(LearnerError, match="w_out"):
        ReservoirLearner.import_params(config, {**arrays, "w_out": arrays["w_out"][:, :5]})
    with pytest.raises(LearnerError, match="gain"):
        ReservoirLearner.import_params(config, {k: v for k, v in arrays.items() if k != "gain"})
    bad = arrays["bias"].copy()
    bad[0] = np.nan
    with pytest.raises(LearnerError):
        ReservoirLearner.import_params(config, {**arrays, "bias": bad})


def test_predict_before_fit_and_bad_config_are_clear_errors():
    with pytest.raises(LearnerError, match="not trained"):
        ReservoirLearner().predict(np.zeros((2, 3)))
    with pytest.raises(LearnerError, match="cycles"):
        ReservoirLearner(cycles=0)
    with pytest.raises(LearnerError, match="bad reservoir option"):
        ReservoirLearner(no_such_option=1)


def test_bad_data_is_a_dataset_error():
    with pytest.raises(DatasetError):
        ReservoirLearner().fit(np.zeros((0, 3)), np.zeros((0, 7)))
    x = np.zeros((20, 3))
    x[3, 1] = np.inf
    with pytest.raises(DatasetError, match="NaN or inf"):
        ReservoirLearner().fit(x, np.zeros((20, 7)))


def test_cancel_from_progress_leaves_learner_unfitted(data):
    x, q, _ = data

    def stop(p):
        raise TrainingCancelled("stop")

    net = ReservoirLearner(max_epochs=5)
    with pytest.raises(TrainingCancelled):
        net.fit(x[::4], q[::4], stop)
    assert not net.is_fitted


def test_predict_one_matches_predict(trained, heldout):
    learner, _ = trained
    xt = heldout[0][:20]
    seq = learner.predict(xt)
    learner.reset()
    steps = np.array([learner.predict_one(v) for v in xt])
    np.testing.assert_allclose(steps, seq, rtol=0, atol=1e-12)


def test_compiled_backend_equals_numpy_reference(data):
    """The numba kernel computes what the numpy reference computes, up to rounding (≲ 1e-12)."""
    x, q, _ = data
    x, q = x[::6], q[::6]
    nets = {}
    for backend in ("numpy", "numba"):
        net = ReservoirLearner(
            n_reservoir=40, res_sparseness=0.2, seed=2, max_epochs=4, mse_threshold=0.0, backend=backend
        )
        assert net.backend == backend
        nets[backend] = (net, net.fit(x, q))
    (ref, r_ref), (fast, r_fast) = nets["numpy"], nets["numba"]
    assert r_fast.epochs == r_ref.epochs == 4
    np.testing.assert_allclose(r_fast.mse_history, r_ref.mse_history, rtol=1e-12, atol=0)
    a_ref, a_fast = ref.export_params()[1], fast.export_params()[1]
    for k in a_ref:
        np.testing.assert_allclose(a_fast[k], a_ref[k], rtol=1e-12, atol=1e-15, err_msg=k)
    np.testing.assert_allclose(fast.predict(x), ref.predict(x), rtol=1e-12, atol=1e-14)
    ref.reset(), fast.reset()
    for v in x[:5]:
        np.testing.assert_allclose(fast.predict_one(v), ref.predict_one(v), rtol=1e-12, atol=1e-14)
    # teacher forcing and the unshuffled order go through the same kernel
    for opts in ({"teacher_forcing": True}, {"shuffle": False, "cycles": 3}):
        w = [
            ReservoirLearner(n_reservoir=30, seed=4, max_epochs=2, mse_threshold=0.0, backend=b, **opts)
            for b in ("numpy", "numba")
        ]
        for net in w:
            net.fit(x, q)
        np.testing.assert_allclose(w[1].w_out, w[0].w_out, rtol=1e-12, atol=1e-15, err_msg=str(opts))
        np.testing.assert_allclose(w[1].gain, w[0].gain, rtol=1e-12, err_msg=str(opts))


def test_backend_choice():
    assert ReservoirLearner().backend == "numba"  # numba is a dependency
    with pytest.raises(LearnerError, match="backend"):
        ReservoirLearner(backend="cuda")
    config, arrays = ReservoirLearner(n_reservoir=10).export_params()
    assert "backend" not in config["config"]  # a run-time choice, not a parameter
    assert ReservoirLearner.import_params(config, arrays, backend="numpy").backend == "numpy"


def test_overlapped_evaluation_is_bit_identical_to_sequential_epochs(data):
    """Evaluating epoch e in a thread during epoch e + 1's adapting sweep changes no bit, also when
    epoch e is the last one (the look-ahead sweep is undone)."""
    x, q, _ = data
    x, q = x[::3], q[::3]
    probe = ReservoirLearner(n_reservoir=60, seed=1, max_epochs=6, mse_threshold=0.0, overlap_epochs=False)
    hist = probe.fit(x, q).mse_history
    assert hist[3] < min(hist[:3])
    for opts in ({"max_epochs": 3, "mse_threshold": 0.0}, {"mse_threshold": hist[3] * (1 + 1e-9)}):
        runs = []
        for overlap in (False, True):
            net = ReservoirLearner(n_reservoir=60, seed=1, overlap_epochs=overlap, **opts)
            seen = []
            result = net.fit(x, q, lambda p: seen.append((p.epoch, p.mse)))
            runs.append((net.export_params()[1], result.mse_history, seen, result.epochs))
        (a0, h0, s0, e0), (a1, h1, s1, e1) = runs
        assert e0 == e1 == (3 if "max_epochs" in opts else 4) and h0 == h1 and s0 == s1
        for k in a0:
            assert np.array_equal(a0[k], a1[k]), (opts, k)


def test_fast_start_is_a_named_option_off_by_default():
    """FAST_START deviates (η_BPDC) and changes the initial gain: never the default."""
    from flexirob_core.learning.reservoir import FAST_START

    default, fast = ReservoirConfig(), ReservoirConfig.fast()
    assert (default.gain_init, default.bias_init, default.mu, default.eta_bpdc) == (1.0, 0.0, 0.2, 0.015)
    for key, value in FAST_START.items():
        assert getattr(fast, key) == value != getattr(default, key), key
    assert ReservoirConfig.fast(seed=3).seed == 3 and fast.eta_ip == default.eta_ip and fast.cycles == default.cycles
    with pytest.raises(LearnerError, match="gain_init"):
        ReservoirConfig.fast(gain_init=0.0)


def test_fast_start_reaches_the_criterion_sooner(data):
    """On the two-area set the fast start meets MSE < 0.2 within a few epochs; the paper's default
    (initial gain 1) has not got there after as many epochs."""
    x, q, _ = data
    x, q = x[::2], q[::2]
    r_fast = ReservoirLearner(ReservoirConfig.fast(max_epochs=10)).fit(x, q)
    assert r_fast.converged and r_fast.mse < 0.2
    r_paper = ReservoirLearner(max_epochs=r_fast.epochs).fit(x, q)
    assert not r_paper.converged and min(r_paper.mse_history) > 0.2


def test_fast_start_reaches_the_criterion_on_the_wiggle_set_deterministically():
    """The two-posture wiggle set (the paper default needs ≈ 900 epochs on it) is met within 20
    epochs by the fast start, with the same epochs, MSE history and weights on a second run."""
    x, q, _ = two_posture_wiggles(160, seed=1)
    runs = []
    for _ in range(2):
        net = ReservoirLearner(ReservoirConfig.fast(seed=0, max_epochs=20))
        runs.append((net.fit(x, q), net.export_params()[1]))
    (r0, a0), (r1, a1) = runs
    assert r0.converged and r0.mse < 0.2 and r0.epochs <= 20
    assert r0.mse_history == r1.mse_history and r0.epochs == r1.epochs
    for k in a0:
        assert np.array_equal(a0[k], a1[k]), k
    paper = ReservoirLearner(max_epochs=r0.epochs).fit(x, q)
    assert not paper.converged and min(paper.mse_history) > 0.5


def test_jagged_diagonal_form_holds_the_csr_matrix_exactly():
    """W_res's JAD form (the kernel's layout) has every entry once, rows by decreasing length,
    each row's entries in column order; empty rows and an empty matrix are fine."""
    import scipy.sparse as sp

    from flexirob_core.learning.reservoir_kernels import jagged_diagonal

    rng = np.random.default_rng(0)
    dense = np.where(rng.random((9, 9)) < 0.3, rng.uniform(-1, 1, (9, 9)), 0.0)
    dense[4] = 0.0  # an empty row
    for w in (dense, np.zeros((5, 5))):
        csr = sp.csr_matrix(w)
        perm, jd_ptr, jd_col, jd_val = jagged_diagonal(csr.indptr, csr.indices, csr.data)
        assert sorted(perm) == list(range(len(w)))
        lengths = np.diff(csr.indptr)[perm]
        assert np.all(np.diff(lengths) <= 0)
        rebuilt = np.zeros_like(w)
        last_col = np.full(len(w), -1)
        for d in range(len(jd_ptr) - 1):
            for r in range(jd_ptr[d + 1] - jd_ptr[d]):
                i, j = perm[r], jd_col[jd_ptr[d] + r]
                assert j > last_col[i]  # column order within a row, as CSR sums it
                last_col[i] = j
                rebuilt[i, j] = jd_val[jd_ptr[d] + r]
        assert np.array_equal(rebuilt, w) and len(jd_val) == csr.nnz


def test_training_worker_starts_the_tool_from_the_fast_start():
    """The browser tool trains through the worker: its reservoir fits use FAST_START under the
    caller's options; ``tool_start=False`` keeps the paper's defaults; other learners get nothing."""
    from flexirob_core.learning.reservoir import FAST_START
    from flexirob_core.learning.training_worker import TrainingWorker

    x, q, _ = two_area_dataset(20, seed=0)
    assert TrainingWorker("reservoir", x, q, {"seed": 3}).options == {**FAST_START, "seed": 3}
    assert TrainingWorker("reservoir", x, q, {"mu": 0.1}).options["mu"] == 0.1
    assert TrainingWorker("reservoir", x, q, {"seed": 3}, tool_start=False).options == {"seed": 3}
    assert TrainingWorker("esn-ridge", x, q).options == {}
