"""The Monte-Carlo JSD loss against its defining properties and a quadrature reference."""

import math

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from tactile.jsd import LN2, jsd_monte_carlo, jsd_quadrature  # noqa: E402


def _pairs(n, seed=0):
    g = torch.Generator().manual_seed(seed)
    mu_p = torch.randn(n, generator=g, dtype=torch.float64) * 2
    mu_q = torch.randn(n, generator=g, dtype=torch.float64) * 2
    lv_p = torch.randn(n, generator=g, dtype=torch.float64)
    lv_q = torch.randn(n, generator=g, dtype=torch.float64)
    return mu_p, lv_p, mu_q, lv_q


def test_is_non_negative_and_at_most_ln2_for_random_pairs():
    mu_p, lv_p, mu_q, lv_q = _pairs(500)
    j = jsd_monte_carlo(mu_p, lv_p, mu_q, lv_q, samples=4, generator=torch.Generator().manual_seed(1))
    assert (j >= 0).all()
    assert (j <= LN2 + 1e-12).all()


def test_is_exactly_symmetric_with_shared_draws():
    mu_p, lv_p, mu_q, lv_q = _pairs(200)
    eps = torch.randn((32, 200), generator=torch.Generator().manual_seed(2), dtype=torch.float64)
    a = jsd_monte_carlo(mu_p, lv_p, mu_q, lv_q, eps=eps)
    b = jsd_monte_carlo(mu_q, lv_q, mu_p, lv_p, eps=eps)
    torch.testing.assert_close(a, b, rtol=1e-12, atol=1e-15)


def test_is_zero_for_identical_distributions():
    mu_p, lv_p, _, _ = _pairs(100)
    j = jsd_monte_carlo(mu_p, lv_p, mu_p, lv_p, samples=8)
    assert float(j.abs().max()) <= 1e-12


def test_far_apart_distributions_approach_ln2():
    j = jsd_monte_carlo(torch.tensor(0.0), torch.tensor(0.0), torch.tensor(60.0), torch.tensor(0.0),
                        samples=64)
    assert abs(float(j) - LN2) < 1e-6  # float32 inputs


def test_converges_to_the_quadrature_reference_as_samples_grow():
    rng = np.random.default_rng(3)
    cases = [(rng.normal(0, 1.5), math.exp(rng.normal()), rng.normal(0, 1.5), math.exp(rng.normal()))
             for _ in range(6)]
    ref = np.array([jsd_quadrature(*c) for c in cases])
    mu_p = torch.tensor([c[0] for c in cases], dtype=torch.float64)
    lv_p = torch.log(torch.tensor([c[1] for c in cases], dtype=torch.float64))
    mu_q = torch.tensor([c[2] for c in cases], dtype=torch.float64)
    lv_q = torch.log(torch.tensor([c[3] for c in cases], dtype=torch.float64))
    errors = []
    for samples in (16, 256, 4096, 65536):
        g = torch.Generator().manual_seed(samples)
        est = jsd_monte_carlo(mu_p, lv_p, mu_q, lv_q, samples=samples, generator=g).numpy()
        err = np.abs(est - ref).max()
        errors.append(err)
        # Per-sample terms lie in (-inf, ln 2] with spread below ~1: a 5-sigma bound.
        assert err <= 5.0 / math.sqrt(samples), (samples, err)
    assert errors[-1] < errors[0]
    assert errors[-1] < 0.01


def test_quadrature_reference_matches_the_closed_form_limits():
    assert jsd_quadrature(0.0, 1.0, 0.0, 1.0) == pytest.approx(0.0, abs=1e-10)
    assert jsd_quadrature(0.0, 1.0, 80.0, 1.0) == pytest.approx(LN2, abs=1e-8)


def test_gradient_pulls_the_model_mean_towards_the_reference():
    mu_q = torch.tensor([1.0], dtype=torch.float64, requires_grad=True)
    lv_q = torch.tensor([0.0], dtype=torch.float64, requires_grad=True)
    eps = torch.randn((256, 1), generator=torch.Generator().manual_seed(4), dtype=torch.float64)
    j = jsd_monte_carlo(torch.tensor([0.0], dtype=torch.float64), torch.tensor([0.0], dtype=torch.float64),
                        mu_q, lv_q, eps=eps)
    j.sum().backward()
    assert torch.isfinite(mu_q.grad).all() and float(mu_q.grad) > 0
    # Finite-difference check of the reparameterised estimate (fixed draws).
    h = 1e-6
    up = jsd_monte_carlo(0.0, 0.0, torch.tensor([1.0 + h], dtype=torch.float64), lv_q.detach(), eps=eps)
    dn = jsd_monte_carlo(0.0, 0.0, torch.tensor([1.0 - h], dtype=torch.float64), lv_q.detach(), eps=eps)
    assert float(mu_q.grad) == pytest.approx(float((up - dn) / (2 * h)), rel=1e-5)
