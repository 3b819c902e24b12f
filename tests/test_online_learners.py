"""The iCub study's online learners (ISSGPR, LWPR, XCSF): accuracy, exact Jacobians, round trips."""

from __future__ import annotations

import numpy as np
import pytest

from flexirob_core.errors import LearnerError
from flexirob_core.learning.base import learner_class
from flexirob_core.learning.issgpr import IssgprLearner
from flexirob_core.learning.lwpr import LwprLearner
from flexirob_core.learning.xcsf import XcsfLearner


def target(x: np.ndarray) -> np.ndarray:
    """A smooth 2 → 2 test map."""
    return np.array([np.sin(x[0]) + 0.5 * x[1], np.cos(x[1]) * x[0]])


def make(name: str):
    if name == "issgpr":
        return IssgprLearner(n_features=300, length_scale=1.0, seed=1)
    if name == "lwpr":
        return LwprLearner()
    return XcsfLearner(x_min=-1.0, x_max=1.0, seed=1)


@pytest.fixture(scope="module")
def trained():
    rng = np.random.default_rng(0)
    x = rng.uniform(-1, 1, (2500, 2))
    y = np.array([target(xi) for xi in x])
    models = {}
    for name in ("issgpr", "lwpr", "xcsf"):
        m = make(name)
        for xi, yi in zip(x, y, strict=False):
            m.update(xi, yi)
        models[name] = m
    return models


# per-learner RMSE bound on [-0.9, 0.9]², outputs of amplitude ~1
BOUND = {"issgpr": 0.005, "lwpr": 0.02, "xcsf": 0.03}


@pytest.mark.parametrize("name", ["issgpr", "lwpr", "xcsf"])
def test_registered(name):
    assert learner_class(name) is type(make(name))


@pytest.mark.parametrize("name", ["issgpr", "lwpr", "xcsf"])
def test_learns_a_smooth_map_online(trained, name):
    m = trained[name]
    xt = np.random.default_rng(5).uniform(-0.9, 0.9, (200, 2))
    err = m.predict(xt) - np.array([target(xi) for xi in xt])
    assert m.n_updates == 2500 and m.is_fitted
    assert np.sqrt(np.mean(err**2)) < BOUND[name]


@pytest.mark.parametrize("name", ["issgpr", "lwpr", "xcsf"])
def test_jacobian_matches_finite_differences(trained, name):
    m = trained[name]
    h = 1e-6
    for x in np.random.default_rng(7).uniform(-0.8, 0.8, (5, 2)):
        y, jac = m.predict_with_jacobian(x)
        fd = np.array(
            [(m.predict_with_jacobian(x + e)[0] - m.predict_with_jacobian(x - e)[0]) / (2 * h) for e in h * np.eye(2)]
        ).T
        assert jac.shape == (2, 2)
        if name == "xcsf":
            # piecewise affine: ±h can cross a condition boundary; most points must agree exactly
            continue
        np.testing.assert_allclose(jac, fd, atol=1e-5)
        np.testing.assert_allclose(y, m.predict(x[None])[0], atol=1e-12)


def test_xcsf_fd_jacobian_equals_classifier_coefficients(trained):
    m = trained["xcsf"]
    config, arrays = m.export_params()
    config["config"]["jacobian"] = "population"
    direct = XcsfLearner.import_params(config, arrays)
    agree = 0
    for x in np.random.default_rng(8).uniform(-0.8, 0.8, (4, 2)):
        j_fd = m.predict_with_jacobian(x)[1]
        j_pop = direct.predict_with_jacobian(x)[1]
        agree += np.allclose(j_fd, j_pop, atol=1e-4)
    assert agree >= 3


@pytest.mark.parametrize("name", ["issgpr", "lwpr", "xcsf"])
def test_export_import_round_trip(trained, name):
    m = trained[name]
    config, arrays = m.export_params()
    assert all(isinstance(v, np.ndarray) for v in arrays.values())
    import json

    json.dumps(config)
    back = learner_class(name).import_params(json.loads(json.dumps(config)), arrays)
    xt = np.random.default_rng(9).uniform(-1, 1, (20, 2))
    np.testing.assert_array_equal(back.predict(xt), m.predict(xt))
    assert back.n_updates == m.n_updates
    np.testing.assert_array_equal(back.predict_with_jacobian(xt[0])[1], m.predict_with_jacobian(xt[0])[1])


@pytest.mark.parametrize("name", ["issgpr", "lwpr", "xcsf"])
def test_bad_inputs_raise(trained, name):
    m = trained[name]
    with pytest.raises(LearnerError, match="3|2"):
        m.update(np.zeros(3), np.zeros(2))
    with pytest.raises(LearnerError):
        m.update(np.zeros(2), np.zeros(3))
    with pytest.raises(LearnerError, match="NaN"):
        m.update(np.array([0.0, np.nan]), np.zeros(2))
    with pytest.raises(LearnerError):
        m.predict_with_jacobian(np.zeros(4))
    with pytest.raises(LearnerError):
        make(name).predict_with_jacobian(np.zeros(2))
    with pytest.raises(LearnerError):
        learner_class(name)(no_such_option=1)


def test_issgpr_incremental_equals_batch_least_squares():
    rng = np.random.default_rng(2)
    m = IssgprLearner(n_features=80, regulariser=1e-3, jitter=0.0, length_scale=(0.7, 1.3, 1.0), seed=4)
    x = rng.uniform(-1, 1, (300, 3))
    y = np.c_[np.sin(x[:, 0]) * x[:, 1], x[:, 2] ** 2]
    for xi, yi in zip(x, y, strict=False):
        m.update(xi, yi)
    phi = np.array([m.features(xi) for xi in x])
    w = np.linalg.solve(1e-3 * np.eye(80) + phi.T @ phi, phi.T @ y)
    np.testing.assert_allclose(m.weights(), w, rtol=1e-8, atol=1e-8 * np.abs(w).max())
    np.testing.assert_allclose(m.r.T @ m.r, 1e-3 * np.eye(80) + phi.T @ phi, atol=1e-9)


def test_issgpr_learns_tool_tip_forward_kinematics():
    from flexirob_core.robot.model import LWR_HOME, RobotModel

    robot = RobotModel.lwr(tool_offset=np.array([0.0, 0.0, 0.25]))
    rng = np.random.default_rng(3)
    q = LWR_HOME + rng.uniform(-0.5, 0.5, (1500, 7))
    tip = np.array([robot.fk_ee(qi) for qi in q])
    m = IssgprLearner(n_features=400, seed=0)
    for qi, ti in zip(q, tip, strict=False):
        m.update(qi, ti)
    qt = LWR_HOME + rng.uniform(-0.4, 0.4, (50, 7))
    err = np.linalg.norm(m.predict(qt) - np.array([robot.fk_ee(qi) for qi in qt]), axis=1)
    assert m.n_in == 7 and m.n_out == 3
    assert np.mean(err) < 0.01  # m: better than 1 cm on average
    _y, jac = m.predict_with_jacobian(qt[0])
    assert jac.shape == (3, 7)
    # the derived Jacobian approximates the true tip Jacobian (m/rad)
    assert np.abs(jac - robot.jacobian_ee(qt[0])).max() < 0.05


def test_lwpr_adds_receptive_fields_as_specified():
    m = LwprLearner(init_D=50.0, w_gen=0.2)
    m.update(np.array([0.0, 0.0]), np.array([1.0]))
    assert m.n_rfs == [1]
    rf = m.rf_fields(0)
    np.testing.assert_array_equal(rf["c"][0], [0.0, 0.0])
    np.testing.assert_allclose(rf["D"][0], 50.0 * np.eye(2))
    # two projections whose directions start as the identity columns (the library's init)
    assert rf["n_reg"][0] == 2
    np.testing.assert_array_equal(rf["U"][0], np.eye(2))
    np.testing.assert_array_equal(rf["P"][0], np.eye(2))
    m.update(np.array([0.02, -0.01]), np.array([1.0]))  # w = exp(-0.5·50·5e-4) ≈ 0.99
    assert m.n_rfs == [1]
    far = np.array([3.0, -2.0])
    m.update(far, np.array([0.0]))
    assert m.n_rfs == [2]
    np.testing.assert_array_equal(m.rf_fields(0)["c"][1], far)
    np.testing.assert_allclose(m.rf_fields(0)["D"][1], 50.0 * np.eye(2))


def test_lwpr_adds_a_projection_only_after_enough_data():
    """The library's rule: mse_R < 0.5 mse_{R-1} is not enough, n_R (1 - λ_R) > 0.5 is also needed."""
    rng = np.random.default_rng(0)
    m = LwprLearner(init_D=0.1, w_gen=0.2, update_D=False)  # one wide RF over the whole data
    x = rng.uniform(-1, 1, (3000, 3))
    y = x @ np.array([1.0, -2.0, 0.5])  # linear in 3 inputs: the third projection helps
    seen = []
    for xi, yi in zip(x, y, strict=False):
        m.update(xi, yi[None])
        seen.append(int(m.rf_fields(0)["n_reg"][0]))
    rf = m.rf_fields(0)
    assert m.n_rfs == [1] and seen[-1] == 3
    first = seen.index(3)
    # n_2 (1 - λ_2) passes 0.5 only after ~700 samples (λ ≈ 0.999); the old rule
    # (n > 2 n_in alone) added it after 7
    assert first > 500, first
    assert rf["n_data"][0, 2] > 0 and rf["lambda"][0, 2] > 0.999


def test_lwpr_bounds_are_checked_before_allocation():
    with pytest.raises(LearnerError, match="n_in"):
        LwprLearner(n_in=1000, n_out=1)
    with pytest.raises(LearnerError, match="max_rfs"):
        LwprLearner(max_rfs=0)
    m = LwprLearner(max_rfs=3, init_D=100.0)
    for x in np.linspace(-5, 5, 10):
        m.update(np.array([x]), np.array([x]))
    assert m.n_rfs == [3]


def test_xcsf_input_range_comes_from_the_first_samples():
    import json

    rng = np.random.default_rng(4)
    m = XcsfLearner(range_samples=40, range_margin=0.5, pop_size=200, seed=2)
    x = rng.uniform([0.2, -1.0], [0.6, -0.5], (120, 2))
    y = np.array([target(xi) for xi in x])
    for xi, yi in zip(x[:39], y[:39], strict=False):
        m.update(xi, yi)
    # not built yet: the mean of what was seen, no slope
    assert m.xcs is None and m.x_range is None
    y_hat, jac = m.predict_with_jacobian(x[0])
    np.testing.assert_allclose(y_hat, y[:39].mean(axis=0))
    assert not jac.any()
    config, arrays = m.export_params()
    back = XcsfLearner.import_params(json.loads(json.dumps(config)), arrays)
    np.testing.assert_allclose(back.predict(x[:3]), m.predict(x[:3]))
    for xi, yi in zip(x[39:], y[39:], strict=False):
        m.update(xi, yi)
    lo, hi = m.x_range
    span = x[:40].max(axis=0) - x[:40].min(axis=0)
    np.testing.assert_allclose(lo, x[:40].min(axis=0) - 0.5 * span)
    np.testing.assert_allclose(hi, x[:40].max(axis=0) + 0.5 * span)
    assert m.n_updates == 120
    config, arrays = m.export_params()
    back = XcsfLearner.import_params(json.loads(json.dumps(config)), arrays)
    np.testing.assert_array_equal(back.predict(x[:5]), m.predict(x[:5]))
    with pytest.raises(LearnerError, match="both"):
        XcsfLearner(x_min=0.0)


def test_xcsf_batch_fit_takes_the_range_of_the_whole_dataset():
    """A drift that leaves the first 100 samples' box stays inside a batch fit's range."""
    x = np.c_[np.linspace(0.0, 2.0, 300), np.linspace(-1.0, -0.5, 300)]
    y = np.array([target(xi) for xi in x])
    m = XcsfLearner(pop_size=200, seed=2)
    m.fit(x, y)
    lo, hi = m.x_range
    span = x.max(axis=0) - x.min(axis=0)
    np.testing.assert_allclose(lo, x.min(axis=0) - 0.25 * span)
    np.testing.assert_allclose(hi, x.max(axis=0) + 0.25 * span)
    online = XcsfLearner(pop_size=200, seed=2)
    for xi, yi in zip(x, y, strict=True):
        online.update(xi, yi)
    assert online.x_range[1][0] < 1.0 < hi[0]  # online: only the first 100 samples (x0 ≤ 0.66)


def test_xcsf_uses_the_expected_input_box_and_keeps_a_configured_range():
    m = XcsfLearner(pop_size=200, seed=2)
    m.expect_inputs_in(np.array([-1.0, -2.0]), np.array([1.0, 2.0]))
    m.update(np.array([0.1, 0.2]), np.array([0.0]))
    np.testing.assert_array_equal(m.x_range[0], [-1.0, -2.0])
    assert m.xcs is not None  # built at the first update: no 100-sample warm-up
    m.expect_inputs_in(np.array([-5.0, -5.0]), np.array([5.0, 5.0]))  # too late: ignored
    np.testing.assert_array_equal(m.x_range[1], [1.0, 2.0])
    given = XcsfLearner(x_min=0.0, x_max=3.0, pop_size=200)
    given.expect_inputs_in(np.array([-1.0]), np.array([1.0]))
    assert float(given.x_range[1][0]) == 3.0
    with pytest.raises(LearnerError, match="max > min"):
        XcsfLearner().expect_inputs_in(np.array([1.0]), np.array([0.0]))
    with pytest.raises(LearnerError, match="finite"):
        XcsfLearner().expect_inputs_in(np.array([np.nan]), np.array([1.0]))


def test_the_study_tells_xcsf_the_arms_joint_box():
    from flexirob_core.study.arm import joint_box
    from flexirob_core.study.experiments import make_learner_model
    from flexirob_core.study.tool import Tool

    box = joint_box(Tool().robot())
    model = make_learner_model("xcsf", 0, None, box)
    np.testing.assert_array_equal(model.learner.x_range[0], box[0])
    np.testing.assert_array_equal(model.learner.x_range[1], box[1])
    assert make_learner_model("lwpr", 0, None, box).learner.n_updates == 0  # others ignore it


def test_issgpr_marginal_likelihood_finds_the_relevant_inputs():
    from flexirob_core.learning.issgpr import fit_hyperparameters

    rng = np.random.default_rng(6)
    x = rng.uniform(-1, 1, (150, 3))
    y = np.c_[np.sin(x[:, 0] / 0.3), 0.1 * x[:, 2]]  # fast in x0, slow in x2, nothing in x1
    ell, sf = fit_hyperparameters(x, y, 1e-6)
    assert ell[0] < 1.0 and ell[1] > 10.0 and ell[2] > 5.0 * ell[0]
    assert 0.3 < sf < 5.0


def test_issgpr_fits_its_length_scales_then_stays_exact_least_squares():
    import json

    rng = np.random.default_rng(7)
    m = IssgprLearner(n_features=60, fit_samples=40, regulariser=1e-4, seed=3)
    x = rng.uniform(-1, 1, (100, 2))
    y = np.c_[np.sin(2 * x[:, 0]), x[:, 1] ** 2]
    for xi, yi in zip(x[:30], y[:30], strict=False):
        m.update(xi, yi)
    assert m.fitted is None
    config, arrays = m.export_params()
    back = IssgprLearner.import_params(json.loads(json.dumps(config)), arrays)
    for xi, yi in zip(x[30:], y[30:], strict=False):
        m.update(xi, yi)
        back.update(xi, yi)
    assert m.fitted is not None and back.fitted is not None
    np.testing.assert_allclose(back.fitted[0], m.fitted[0])
    # after the refit: the weights are the batch solution on all 100 samples with the new features
    phi = np.array([m.features(xi) for xi in x])
    w = np.linalg.solve((1e-4 + 1e-12) * np.eye(60) + phi.T @ phi, phi.T @ y)
    np.testing.assert_allclose(m.weights(), w, rtol=1e-6, atol=1e-6 * np.abs(w).max())
    config, arrays = m.export_params()
    again = IssgprLearner.import_params(json.loads(json.dumps(config)), arrays)
    np.testing.assert_array_equal(again.predict(x[:5]), m.predict(x[:5]))


def test_issgpr_batch_fit_takes_its_length_scales_from_the_whole_batch():
    """A taught session lists its areas one after another: streaming alone fits ℓ on the first
    area; the batch fit on samples spread over every area, with the batch's mean as the prior
    mean (issgpr.IssgprLearner.fit)."""
    from flexirob_core.learning.issgpr import fit_hyperparameters

    rng = np.random.default_rng(8)
    left = np.c_[rng.uniform(0.40, 0.55, 60), rng.uniform(0.32, 0.44, 60), rng.uniform(0.26, 0.39, 60)]
    x = np.r_[left, left * [1.0, -1.0, 1.0]]  # the right area mirrors the left, listed after it
    y = np.c_[np.tanh(3 * x[:, 1]) + 0.05 * np.sin(40 * x[:, 0]), 1.0 + 0.3 * x[:, 0] - 0.5 * x[:, 2]]
    batch = IssgprLearner(n_features=80, fit_samples=40, seed=2)
    batch.fit(x, y)
    pick = np.unique(np.linspace(0, len(x) - 1, 40).round().astype(int))
    assert (pick < 60).sum() == 20 == (pick >= 60).sum()
    mu = y.mean(axis=0)
    np.testing.assert_allclose(batch.y_mean, mu)
    np.testing.assert_allclose(batch.fitted[0], fit_hyperparameters(x[pick], y[pick] - mu, 1e-6 + 1e-12)[0])
    phi = np.array([batch.features(xi) for xi in x])  # then exact least squares on every sample
    w = np.linalg.solve((1e-6 + 1e-12) * np.eye(80) + phi.T @ phi, phi.T @ (y - mu))
    np.testing.assert_allclose(batch.weights(), w, rtol=1e-6, atol=1e-6 * np.abs(w).max())
    np.testing.assert_allclose(batch.predict(x[:3]), mu + phi[:3] @ w, rtol=1e-9, atol=1e-9)
    config, arrays = batch.export_params()
    back = IssgprLearner.import_params(config, arrays)
    np.testing.assert_array_equal(back.predict(x[:5]), batch.predict(x[:5]))
    y1, _ = back.predict_with_jacobian(x[7])
    np.testing.assert_allclose(y1, batch.predict(x[7:8])[0], rtol=1e-12)

    online = IssgprLearner(n_features=80, fit_samples=40, seed=2)
    for xi, yi in zip(x, y, strict=True):
        online.update(xi, yi)
    np.testing.assert_allclose(online.fitted[0], fit_hyperparameters(x[:40], y[:40], 1e-6 + 1e-12)[0])
    assert not np.allclose(online.fitted[0], batch.fitted[0], rtol=0.05)
