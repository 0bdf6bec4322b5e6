"""The GP oracle: posterior against scikit-learn, the LML optimiser, the windowed problem."""

import numpy as np
import pytest

from tactile.native import GpHyper, fit_gp, optimise_gp
from tactile.oracle import WindowGp, online_gp_forecast


def _data(n=60, d=3, p=2, seed=0):
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(n, d))
    y = np.stack([np.sin(x[:, 0]) + 0.5 * x[:, 1], np.cos(x[:, 2])], axis=1)[:, :p]
    return x, y + 0.05 * rng.normal(size=y.shape)


def test_posterior_matches_scikit_learn_with_the_same_fixed_kernel():
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel

    x, y = _data()
    hyper = GpHyper(1.7, 0.01, np.array([0.8, 1.3, 2.0]))
    post = fit_gp(x, y, hyper)
    xs = np.random.default_rng(1).normal(size=(25, 3))
    mean, var = post.predict(xs)
    kernel = ConstantKernel(1.7, "fixed") * RBF([0.8, 1.3, 2.0], "fixed") + WhiteKernel(0.01, "fixed")
    ref = GaussianProcessRegressor(kernel, optimizer=None, normalize_y=False).fit(x, y)
    ref_mean, ref_sd = ref.predict(xs, return_std=True)
    xs_ = x / hyper.length_scales
    k = 1.7 * np.exp(-0.5 * ((xs_[:, None] - xs_[None]) ** 2).sum(-1)) + 0.01 * np.eye(len(x))
    tol = 100 * np.linalg.cond(k) * len(x) * np.finfo(float).eps
    np.testing.assert_allclose(mean, ref_mean, rtol=0, atol=tol)
    # scikit-learn's std includes the WhiteKernel noise, as ours does.
    np.testing.assert_allclose(var, ref_sd[:, 0] ** 2 if ref_sd.ndim == 2 else ref_sd**2, rtol=1e-8, atol=tol)
    assert (var > 0).all()


def test_optimised_hyperparameters_beat_a_poor_start_on_the_marginal_likelihood():
    from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel

    x, y = _data(n=80, p=1)
    best = optimise_gp(x, y, restarts=2, seed=0)

    def lml(h):
        from sklearn.gaussian_process import GaussianProcessRegressor

        k = ConstantKernel(h.signal_variance) * RBF(h.length_scales) + WhiteKernel(h.noise_variance)
        gpr = GaussianProcessRegressor(k, optimizer=None).fit(x, y)
        return gpr.log_marginal_likelihood_value_

    poor = GpHyper(1.0, 0.5, np.full(3, 10.0))
    assert lml(best) > lml(poor) + 10
    # The irrelevant third input (only in the 2nd output, absent here) gets a long length scale.
    assert best.length_scales[2] > best.length_scales[0]


def test_window_gp_prior_mean_is_the_zero_order_hold_for_input_channels():
    rng = np.random.default_rng(2)
    x = rng.normal(size=(40, 4, 2))
    y = rng.normal(size=(40, 3, 3))
    gp = WindowGp([0, 2], n_out=3, horizon=3)
    gp.fit_scale(x, y)
    gp.hyper = [GpHyper(1e-8, 1.0, np.ones(8))] * 3  # a GP with no signal returns its prior mean
    gp.condition(x, y)
    out = gp.predict(x[:5])
    np.testing.assert_allclose(out.mean[:, :, 0], np.repeat(x[:5, -1:, 0], 3, 1), atol=1e-6)
    np.testing.assert_allclose(out.mean[:, :, 2], np.repeat(x[:5, -1:, 1], 3, 1), atol=1e-6)
    np.testing.assert_allclose(out.mean[:, :, 1], 0.0, atol=1e-6)


def test_online_forecast_uses_only_windows_whose_targets_precede_the_origin():
    t = np.arange(400) * 0.05
    stream = np.stack([np.sin(t), np.cos(t)], axis=1)
    gp = WindowGp([0, 1], 2, horizon=5)
    gp.fit_scale(np.stack([stream[i : i + 4] for i in range(300)]),
                 np.stack([stream[i + 4 : i + 9] for i in range(300)]))
    gp.hyper = [GpHyper(1.0, 1e-4, np.full(8, 2.0))] * 2
    origins = np.arange(200, 390, 5)
    out = online_gp_forecast(gp, stream, origins, window=4, history=100)
    truth = np.stack([stream[o : o + 5] for o in origins])
    zoh = np.repeat(stream[origins - 1][:, None, :], 5, 1)
    assert np.sqrt(((out.mean - truth) ** 2).mean()) < 0.2 * np.sqrt(((zoh - truth) ** 2).mean())
    # Changing the samples being forecast must not change the forecast (no look-ahead).
    poked = stream.copy()
    poked[origins[3] : origins[3] + 5] += 10.0
    again = online_gp_forecast(gp, poked, origins[3:4], window=4, history=100)
    np.testing.assert_allclose(again.mean[0], out.mean[3])


def test_too_little_history_is_an_error_naming_the_origin():
    gp = WindowGp([0], 1, horizon=2)
    gp.scale = np.ones((2, 1))
    gp.hyper = [GpHyper(1.0, 0.1, np.ones(3))]
    with pytest.raises(ValueError, match="origin 10"):
        online_gp_forecast(gp, np.zeros((50, 1)), np.array([10]), window=3)
