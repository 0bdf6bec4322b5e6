"""Jensen-Shannon divergence between Gaussians, by Monte Carlo (paper eq. 5-7).

For P = N(mu_P, sigma_P^2) (the GP posterior) and Q = N(mu_Q, sigma_Q^2) (the
network), with the mixture M = (P + Q) / 2,

    JSD(P || Q) = 1/2 KL(P || M) + 1/2 KL(Q || M),
    KL(P || M) ~= 1/L sum_l [log p(x_l) - log m(x_l)],  x_l = mu_P + sigma_P eps_l,

and likewise for Q with x_l = mu_Q + sigma_Q eps_l. The reparameterisation
keeps the estimate differentiable in (mu_Q, log sigma_Q^2). Each summand equals
``ln 2 - softplus(log q(x) - log p(x))``, so the estimate never exceeds ln 2.
Both halves use the same standard-normal draws eps_l (common random numbers),
which makes the estimate exactly symmetric in P and Q and exactly zero when
P = Q. The true JSD is >= 0 but an L-sample estimate can dip below it near
P = Q; the estimate is clamped to [0, ln 2] elementwise.

The divergence is taken per scalar output (each channel and horizon step its
own univariate Gaussian) and averaged, so the loss stays in [0, ln 2] for any
number of outputs instead of saturating at ln 2 as the joint divergence of 90
independent dimensions would.

:func:`jsd_quadrature` is the independent numerical reference used by tests.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["LN2", "jsd_monte_carlo", "jsd_quadrature"]

LN2 = math.log(2.0)


def jsd_monte_carlo(mu_p, log_var_p, mu_q, log_var_q, samples: int = 16, generator=None, eps=None):
    """Elementwise Monte-Carlo JSD of univariate Gaussians (torch tensors, broadcastable).

    Args:
        mu_p, log_var_p: the reference distribution P (the GP oracle).
        mu_q, log_var_q: the model distribution Q (the network).
        samples: L, the number of reparameterised draws per distribution.
        generator: an optional ``torch.Generator`` for the draws (seeded runs).
        eps: optional pre-drawn standard-normal noise of shape ``[L, *shape]``.

    Returns:
        A tensor of the broadcast shape with values in [0, ln 2] (nats).
    """
    import torch

    ref = next((t for t in (mu_q, log_var_q, mu_p, log_var_p) if isinstance(t, torch.Tensor)), None)
    dtype = ref.dtype if ref is not None else torch.float64
    mu_p, log_var_p, mu_q, log_var_q = torch.broadcast_tensors(
        *(torch.as_tensor(t, dtype=dtype) for t in (mu_p, log_var_p, mu_q, log_var_q)))
    if eps is None:
        if samples < 1:
            raise ValueError(f"samples must be >= 1, got {samples}")
        eps = torch.randn(
            (samples, *mu_p.shape), generator=generator, dtype=mu_p.dtype, device=mu_p.device
        )
    sd_p = torch.exp(0.5 * log_var_p)
    sd_q = torch.exp(0.5 * log_var_q)

    def log_density(x, mu, log_var, sd):
        return -0.5 * (((x - mu) / sd) ** 2 + log_var + math.log(2.0 * math.pi))

    x_p = mu_p + sd_p * eps
    x_q = mu_q + sd_q * eps
    # log p - log m = ln 2 - softplus(log q - log p): stable for far-apart P and Q.
    kl_pm = LN2 - torch.nn.functional.softplus(
        log_density(x_p, mu_q, log_var_q, sd_q) - log_density(x_p, mu_p, log_var_p, sd_p)
    )
    kl_qm = LN2 - torch.nn.functional.softplus(
        log_density(x_q, mu_p, log_var_p, sd_p) - log_density(x_q, mu_q, log_var_q, sd_q)
    )
    estimate = 0.5 * (kl_pm.mean(0) + kl_qm.mean(0))
    return torch.clamp(estimate, 0.0, LN2)


def jsd_quadrature(mu_p: float, var_p: float, mu_q: float, var_q: float) -> float:
    """JSD of two univariate Gaussians by adaptive quadrature (reference; nats)."""
    from scipy import integrate
    from scipy.special import logsumexp

    sd_p, sd_q = math.sqrt(var_p), math.sqrt(var_q)

    def log_n(x, mu, sd):
        return -0.5 * ((x - mu) / sd) ** 2 - math.log(sd) - 0.5 * math.log(2.0 * math.pi)

    def integrand(x):
        lp, lq = log_n(x, mu_p, sd_p), log_n(x, mu_q, sd_q)
        lm = logsumexp([lp, lq]) - LN2
        return 0.5 * (math.exp(lp) * (lp - lm) + math.exp(lq) * (lq - lm))

    lo = min(mu_p - 12 * sd_p, mu_q - 12 * sd_q)
    hi = max(mu_p + 12 * sd_p, mu_q + 12 * sd_q)
    points = sorted({mu_p, mu_q})
    value, _ = integrate.quad(integrand, lo, hi, points=points, limit=400, epsabs=1e-12, epsrel=1e-10)
    return float(np.clip(value, 0.0, LN2))
