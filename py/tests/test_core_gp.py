"""Bindings of tactile-gp: shapes, agreement with scikit-learn, error mapping."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel, Matern

import tactile
from tactile import GaussianProcess, GpError, Hyperparameters, OnlineGaussianProcess, TactileError


def _data(rng: np.random.Generator, n: int = 40, d: int = 3, p: int = 2) -> tuple[np.ndarray, np.ndarray]:
    x = rng.uniform(-2.0, 2.0, size=(n, d))
    w = rng.normal(size=(d, p))
    y = np.sin(x) @ w + 0.05 * rng.normal(size=(n, p))
    return x, y


def _sklearn(kernel_name: str, h: Hyperparameters, x: np.ndarray, y: np.ndarray, normalize: bool) -> GaussianProcessRegressor:
    ls = h.length_scales
    base = {
        "squared-exponential": RBF(length_scale=ls, length_scale_bounds="fixed"),
        "matern32": Matern(length_scale=ls, length_scale_bounds="fixed", nu=1.5),
        "matern52": Matern(length_scale=ls, length_scale_bounds="fixed", nu=2.5),
    }[kernel_name]
    kernel = ConstantKernel(h.signal_variance, constant_value_bounds="fixed") * base
    ref = GaussianProcessRegressor(kernel=kernel, alpha=h.noise_variance, optimizer=None, normalize_y=normalize)
    return ref.fit(x, y)


@pytest.mark.parametrize("kernel", ["squared-exponential", "matern32", "matern52"])
@pytest.mark.parametrize("standardise", [False, True])
def test_the_posterior_agrees_with_scikit_learn(rng: np.random.Generator, kernel: str, standardise: bool) -> None:
    x, y = _data(rng)
    xt = rng.uniform(-2.0, 2.0, size=(15, 3))
    h = Hyperparameters(kernel, 1.3, [0.7, 1.1, 2.0], 1e-2)
    gp = GaussianProcess.fit(x, y, h, standardise=standardise)
    ref = _sklearn(kernel, h, x, y, standardise)
    mean, std = gp.predict(xt)
    ref_mean, ref_std = ref.predict(xt, return_std=True)
    assert mean.shape == (15, 2) and std.shape == (15, 2)
    assert mean.dtype == np.float64 and std.dtype == np.float64
    scale = np.abs(ref_mean).max()
    np.testing.assert_allclose(mean, ref_mean, rtol=0, atol=1e-9 * scale * len(x))
    np.testing.assert_allclose(std, ref_std, rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(gp.log_marginal_likelihood(), ref.log_marginal_likelihood_value_, rtol=1e-9)
    np.testing.assert_allclose(gp.predict_mean(xt), mean, rtol=0, atol=1e-12 * scale)


def test_the_joint_covariance_has_one_m_by_m_block_per_output_with_the_variances_on_its_diagonal(rng: np.random.Generator) -> None:
    x, y = _data(rng, p=3)
    xt = rng.uniform(-2.0, 2.0, size=(7, 3))
    gp = GaussianProcess.fit(x, y, Hyperparameters("matern52", 2.0, [1.0], 1e-3), standardise=True)
    mean, cov = gp.predict_cov(xt)
    _, std = gp.predict(xt)
    assert mean.shape == (7, 3)
    assert cov.shape == (3, 7, 7)
    for c in range(3):
        np.testing.assert_allclose(np.diag(cov[c]), std[:, c] ** 2, rtol=1e-9, atol=1e-14)
        np.testing.assert_allclose(cov[c], cov[c].T, atol=1e-14)


def test_the_fitted_model_reports_its_shapes_and_factors(rng: np.random.Generator) -> None:
    x, y = _data(rng, n=25, d=4, p=2)
    h = Hyperparameters("squared-exponential", 1.0, 0.9, 1e-4)
    gp = GaussianProcess.fit(x, y, h)
    assert (gp.n_samples, gp.input_dim, gp.outputs) == (25, 4, 2)
    assert gp.hyperparameters == h
    l = gp.cholesky_factor
    assert l.shape == (25, 25)
    assert np.allclose(np.triu(l, 1), 0.0)
    assert gp.alpha.shape == (25, 2)
    assert gp.observation_noise.shape == (2,)
    np.testing.assert_array_equal(gp.output_offset, [0.0, 0.0])
    np.testing.assert_array_equal(gp.output_scale, [1.0, 1.0])
    assert gp.jitter >= 0.0
    assert "n_samples=25" in repr(gp)


def test_the_likelihood_gradient_matches_central_differences(rng: np.random.Generator) -> None:
    x, y = _data(rng, n=30, d=2, p=1)
    h = Hyperparameters("matern32", 0.8, [0.6, 1.4], 5e-2)
    value, grad = GaussianProcess.fit(x, y, h).log_marginal_likelihood_gradient()
    theta = h.to_log_vector()
    assert grad.shape == theta.shape == (4,)
    eps = 1e-6
    for i in range(len(theta)):
        up, down = theta.copy(), theta.copy()
        up[i] += eps
        down[i] -= eps
        lml_up = GaussianProcess.fit(x, y, Hyperparameters.from_log_vector("matern32", up)).log_marginal_likelihood()
        lml_down = GaussianProcess.fit(x, y, Hyperparameters.from_log_vector("matern32", down)).log_marginal_likelihood()
        fd = (lml_up - lml_down) / (2 * eps)
        assert abs(grad[i] - fd) <= 1e-5 * max(1.0, abs(value)), (i, grad[i], fd)


def test_optimising_raises_the_likelihood_and_is_deterministic_for_a_seed(rng: np.random.Generator) -> None:
    x, y = _data(rng, n=50, d=2, p=1)
    initial = Hyperparameters("squared-exponential", 1.0, [1.0, 1.0], 1e-1)
    start = GaussianProcess.fit(x, y, initial, standardise=True).log_marginal_likelihood()
    gp, report = GaussianProcess.optimise(x, y, initial, standardise=True, restarts=3, seed=7)
    assert gp.log_marginal_likelihood() > start
    assert report.starts == 4
    assert report.log_marginal_likelihoods.shape == (4,)
    assert report.thetas.shape == (4, 4) and report.initial_thetas.shape == (4, 4)
    assert len(report.iterations) == len(report.evaluations) == len(report.converged) == 4
    np.testing.assert_allclose(gp.log_marginal_likelihood(), report.log_marginal_likelihoods[report.best], rtol=1e-12)
    np.testing.assert_allclose(gp.hyperparameters.to_log_vector(), report.thetas[report.best], rtol=1e-12)
    again, _ = GaussianProcess.optimise(x, y, initial, standardise=True, restarts=3, seed=7)
    assert again.hyperparameters == gp.hyperparameters


def test_bounds_that_pin_a_group_hold_it_fixed(rng: np.random.Generator) -> None:
    x, y = _data(rng, n=30, d=1, p=1)
    gp, _ = GaussianProcess.optimise(x, y, Hyperparameters("matern52", 1.0, [1.0], 1e-2), noise_variance_bounds=(1e-2, 1e-2), restarts=0)
    assert gp.hyperparameters.noise_variance == pytest.approx(1e-2, rel=1e-12)


def test_hyperparameters_round_trip_through_json_and_the_log_vector() -> None:
    h = Hyperparameters("matern32", 2.5, [0.5, 4.0], 1e-3)
    assert Hyperparameters.from_json(h.to_json()) == h
    back = Hyperparameters.from_log_vector("matern32", h.to_log_vector())
    np.testing.assert_allclose(back.length_scales, h.length_scales, rtol=1e-15)
    assert back.kernel == "matern32"
    assert '"signal-variance":2.5' in h.to_json()
    assert "matern32" in repr(h)
    assert Hyperparameters("matern32", 2.5, [0.5, 4.0], 1e-3) != Hyperparameters("matern52", 2.5, [0.5, 4.0], 1e-3)


def test_bad_inputs_raise_gp_error_naming_the_offending_value(rng: np.random.Generator) -> None:
    x, y = _data(rng, n=10, d=2, p=1)
    h = Hyperparameters("squared-exponential", 1.0, [1.0], 1e-2)
    bad = x.copy()
    bad[3, 1] = np.nan
    with pytest.raises(GpError, match=r"row 3, column 1"):
        GaussianProcess.fit(bad, y, h)
    with pytest.raises(GpError, match=r"target rows"):
        GaussianProcess.fit(x, y[:5], h)
    with pytest.raises(GpError, match=r"empty"):
        GaussianProcess.fit(np.zeros((0, 2)), np.zeros((0, 1)), h)
    with pytest.raises(GpError, match=r"signal-variance"):
        GaussianProcess.fit(x, y, Hyperparameters("squared-exponential", -1.0, [1.0], 1e-2))
    with pytest.raises(GpError, match=r"length-scales"):
        GaussianProcess.fit(x, y, Hyperparameters("squared-exponential", 1.0, [1.0, 1.0, 1.0], 1e-2))
    gp = GaussianProcess.fit(x, y, h)
    with pytest.raises(GpError, match=r"test input columns"):
        gp.predict(np.zeros((4, 3)))
    assert issubclass(GpError, TactileError) and issubclass(TactileError, Exception)
    assert GpError.__module__ == "tactile" and tactile.GpError is GpError


def test_arrays_of_the_wrong_rank_or_an_unknown_kernel_raise_value_error(rng: np.random.Generator) -> None:
    x, y = _data(rng, n=10, d=2, p=1)
    h = Hyperparameters("squared-exponential", 1.0, [1.0], 1e-2)
    with pytest.raises(ValueError, match=r"x must be a 2-D array of shape \(n, d\), got shape \(10,\)"):
        GaussianProcess.fit(x[:, 0], y, h)
    with pytest.raises(ValueError, match=r'unknown kernel "rbf"'):
        Hyperparameters("rbf", 1.0, [1.0], 0.0)


def test_lists_and_integer_arrays_are_accepted_as_float64() -> None:
    gp = GaussianProcess.fit([[0], [1], [2]], [[0], [1], [4]], Hyperparameters("squared-exponential", 1, 1, 1e-6))
    mean = gp.predict_mean(np.array([[1]], dtype=np.int64))
    assert mean.dtype == np.float64
    assert mean[0, 0] == pytest.approx(1.0, abs=1e-4)


def test_the_online_window_equals_a_batch_fit_on_the_same_samples(rng: np.random.Generator) -> None:
    x, y = _data(rng, n=30, d=3, p=2)
    h = Hyperparameters("squared-exponential", 1.0, [1.0], 1e-2)
    online = OnlineGaussianProcess(h, 3, 2, capacity=20)
    ids = [online.push(x[i], y[i]) for i in range(30)]
    assert ids == list(range(30))
    assert len(online) == 20 and online.ids == list(range(10, 30))
    batch = GaussianProcess.fit(x[10:], y[10:], h)
    mean, var = online.predict_one(x[0])
    ref_mean, ref_std = batch.predict(x[:1])
    assert mean.shape == var.shape == (2,)
    np.testing.assert_allclose(mean, ref_mean[0], rtol=1e-9, atol=1e-10)
    np.testing.assert_allclose(var, ref_std[0] ** 2, rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(online.inputs, x[10:])
    np.testing.assert_allclose(online.targets, y[10:])

    online.replace_target(15, [5.0, -5.0])
    y2 = y[10:].copy()
    y2[5] = [5.0, -5.0]
    np.testing.assert_allclose(online.predict_one(x[0])[0], GaussianProcess.fit(x[10:], y2, h).predict_mean(x[:1])[0], rtol=1e-9, atol=1e-10)
    np.testing.assert_allclose(online.to_fitted().predict_mean(x[:1]), GaussianProcess.fit(x[10:], y2, h).predict_mean(x[:1]), rtol=1e-9, atol=1e-10)

    assert online.pop_oldest() == 10
    assert online.ids[0] == 11
    with pytest.raises(GpError, match=r"sample 10 is not in the window"):
        online.replace_target(10, [0.0, 0.0])
    assert online.log_marginal_likelihood() == pytest.approx(online.to_fitted().log_marginal_likelihood(), rel=1e-9)


def test_the_online_window_refits_its_hyperparameters(rng: np.random.Generator) -> None:
    x, y = _data(rng, n=40, d=2, p=1)
    online = OnlineGaussianProcess(Hyperparameters("matern52", 1.0, [1.0, 1.0], 1e-1), 2, 1, 40, standardise=True)
    for i in range(40):
        online.push(x[i], y[i])
    initial = Hyperparameters("matern52", 1.0, [1.0, 1.0], 1e-1)
    online.set_hyperparameters(initial)  # standardises by the window's statistics
    before = online.log_marginal_likelihood()
    report = online.refit_hyperparameters(restarts=1, seed=3)
    assert report.starts == 2
    assert online.log_marginal_likelihood() >= before
    online.set_hyperparameters(initial)
    assert online.log_marginal_likelihood() == pytest.approx(before, rel=1e-9)
    assert (online.capacity, online.input_dim, online.outputs) == (40, 2, 1)


def test_online_errors_map_to_gp_error() -> None:
    h = Hyperparameters("squared-exponential", 1.0, [1.0], 1e-2)
    with pytest.raises(GpError, match=r"capacity"):
        OnlineGaussianProcess(h, 2, 1, 0)
    online = OnlineGaussianProcess(h, 2, 1, 5)
    with pytest.raises(GpError):
        online.pop_oldest()
    with pytest.raises(GpError, match=r"sample input length"):
        online.push([1.0, 2.0, 3.0], [0.0])
    with pytest.raises(GpError, match=r"sample 0 is not in the window"):
        online.replace_target(0, [1.0])
