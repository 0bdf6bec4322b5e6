"""tactile.native: the Rust core serves the GP and SFV, and agrees with the NumPy reference."""

import numpy as np
import pytest

from tactile import native


def _rust_or_skip(name):
    if not native._has(name):
        pytest.skip(f"tactile._core has no {name} in this build")


def test_backends_are_rust_when_the_extension_exports_them():
    report = native.backend_report()
    assert report["gp"] == ("rust" if native._has("GaussianProcess") else "interim-numpy")
    assert report["sfv"] == ("rust" if native._has("SubsetScores") else "interim-numpy")


def test_rust_gp_posterior_equals_the_numpy_reference():
    _rust_or_skip("GaussianProcess")
    rng = np.random.default_rng(0)
    x = rng.normal(size=(70, 4))
    y = np.stack([np.sin(x[:, 0]), x[:, 1] * x[:, 2]], axis=1) + 0.05 * rng.normal(size=(70, 2))
    hyper = native.GpHyper(1.3, 0.02, np.array([0.9, 1.1, 1.6, 3.0]))
    xs = rng.normal(size=(20, 4))
    mean, var = native.fit_gp(x, y, hyper).predict(xs)
    ref_mean, ref_var = native._InterimGp(x, y, hyper).predict(xs)
    k = native._se(x / hyper.length_scales, x / hyper.length_scales, 1.3) + 0.02 * np.eye(70)
    tol = 100 * np.linalg.cond(k) * len(x) * np.finfo(float).eps
    np.testing.assert_allclose(mean, ref_mean, atol=tol, rtol=0)
    np.testing.assert_allclose(var, ref_var, atol=tol, rtol=0)


def test_rust_optimiser_reaches_at_least_the_numpy_optimum():
    _rust_or_skip("GaussianProcess")
    rng = np.random.default_rng(1)
    x = rng.normal(size=(60, 3))
    y = (np.sin(2 * x[:, :1]) + 0.1 * rng.normal(size=(60, 1)))

    def lml(h):
        from scipy.linalg import cho_factor, cho_solve

        k = native._se(x / h.length_scales, x / h.length_scales, h.signal_variance)
        k += h.noise_variance * np.eye(len(x))
        c = cho_factor(k, lower=True)
        return float(-0.5 * (y * cho_solve(c, y)).sum() - np.log(np.diag(c[0])).sum())

    rust = native.optimise_gp(x, y, restarts=2, seed=0)
    ref = native._interim_optimise(x, y, 2, 0)
    assert lml(rust) >= lml(ref) - 1e-3 * abs(lml(ref))


def test_rust_shapley_values_equal_the_numpy_reference():
    _rust_or_skip("SubsetScores")
    scores = np.random.default_rng(2).uniform(size=1 << 5)
    players = list("abcde")
    np.testing.assert_allclose(native.shapley_values(scores, players), native._interim_shapley(scores, 5),
                               atol=1e-12)
