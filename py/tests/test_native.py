"""tactile.native: the Rust core serves the GP and SFV, and agrees with textbook references."""

import math

import numpy as np

from tactile import native


def _se(a, b, sv):
    d2 = (a * a).sum(1)[:, None] + (b * b).sum(1)[None, :] - 2.0 * a @ b.T
    return sv * np.exp(-0.5 * np.maximum(d2, 0.0))


def _lml(x, y, h):
    from scipy.linalg import cho_factor, cho_solve

    k = _se(x / h.length_scales, x / h.length_scales, h.signal_variance) + h.noise_variance * np.eye(len(x))
    c = cho_factor(k, lower=True)
    return float(-0.5 * (y * cho_solve(c, y)).sum() - y.shape[1] * np.log(np.diag(c[0])).sum())


def test_there_is_no_other_backend_than_the_extension():
    assert not hasattr(native, "backend_report") and not hasattr(native, "_InterimGp")


def test_rust_gp_posterior_equals_the_closed_form():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(70, 4))
    y = np.stack([np.sin(x[:, 0]), x[:, 1] * x[:, 2]], axis=1) + 0.05 * rng.normal(size=(70, 2))
    hyper = native.GpHyper(1.3, 0.02, np.array([0.9, 1.1, 1.6, 3.0]))
    xs = rng.normal(size=(20, 4))
    mean, var = native.fit_gp(x, y, hyper).predict(xs)
    xl, sl = x / hyper.length_scales, xs / hyper.length_scales
    k = _se(xl, xl, 1.3) + 0.02 * np.eye(70)
    ks = _se(sl, xl, 1.3)
    ref_mean = ks @ np.linalg.solve(k, y)
    ref_var = 1.3 - np.einsum("ij,ji->i", ks, np.linalg.solve(k, ks.T)) + 0.02
    tol = 100 * np.linalg.cond(k) * len(x) * np.finfo(float).eps
    np.testing.assert_allclose(mean, ref_mean, atol=tol, rtol=0)
    np.testing.assert_allclose(var, ref_var, atol=tol, rtol=0)


def test_rust_optimiser_improves_the_likelihood_over_its_start():
    rng = np.random.default_rng(1)
    x = rng.normal(size=(60, 3))
    y = np.sin(2 * x[:, :1]) + 0.1 * rng.normal(size=(60, 1))
    start = native.GpHyper(1.0, 0.1, np.full(3, math.sqrt(3)))
    assert _lml(x, y, native.optimise_gp(x, y, restarts=2, seed=0)) > _lml(x, y, start)


def test_rust_shapley_values_equal_the_brute_force_formula():
    m = 5
    scores = np.random.default_rng(2).uniform(size=1 << m)
    ref = np.zeros(m)
    for a in range(m):
        for s in range(1 << m):
            if not s & (1 << a):
                k = bin(s).count("1")
                w = math.factorial(k) * math.factorial(m - k - 1) / math.factorial(m)
                ref[a] += w * (scores[s | 1 << a] - scores[s])
    np.testing.assert_allclose(native.shapley_values(scores, list("abcde")), ref, atol=1e-12)
