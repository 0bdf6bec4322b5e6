"""The one door from the Python analysis code to ``tactile._core``.

Training, SFV and evaluation call the Rust crates (gp, sfv, signal) through
the functions here. Where the extension does not (yet) export a part, an
interim NumPy stand-in of the same mathematics runs instead and
:func:`backend_report` says so; the stand-ins are the ``_interim_*``
functions below, kept private so nothing else depends on them.

Shapes: ``x`` is ``[n, d]`` float64, ``y`` is ``[n, p]`` float64. The GP has a
squared-exponential ARD kernel
``k(x, x') = s^2 exp(-1/2 sum_d (x_d - x'_d)^2 / l_d^2)``, Gaussian noise
``sigma_n^2``, zero prior mean, and all ``p`` outputs share the kernel, so
the posterior variance is one number per test point.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from threadpoolctl import threadpool_limits

try:  # the wheel's extension; absent when running from a source tree
    from tactile import _core
except ImportError:  # pragma: no cover - depends on the install
    _core = None

__all__ = [
    "GpHyper",
    "GpPosterior",
    "backend_report",
    "fit_gp",
    "optimise_gp",
    "shapley_values",
]


def _has(name: str) -> bool:
    return _core is not None and hasattr(_core, name)


def backend_report() -> dict[str, str]:
    """Which implementation serves each part: ``"rust"`` or ``"interim-numpy"``."""
    return {
        "gp": "rust" if _has("GaussianProcess") else "interim-numpy",
        "sfv": "rust" if _has("SubsetScores") else "interim-numpy",
    }


@dataclass
class GpHyper:
    """Hyperparameters of the SE-ARD GP (natural units, not logs)."""

    signal_variance: float
    noise_variance: float
    length_scales: np.ndarray = field(repr=False)

    def restrict(self, dims: np.ndarray) -> GpHyper:
        """The same kernel on a subset of input dimensions (ARD restriction)."""
        return GpHyper(self.signal_variance, self.noise_variance, self.length_scales[dims].copy())


class GpPosterior:
    """A fitted GP: :meth:`predict` gives the posterior mean ``[m, p]`` and variance ``[m]``.

    The variance is of the latent function plus the noise (the predictive
    distribution of a new observation).
    """

    def __init__(self, x: np.ndarray, y: np.ndarray, hyper: GpHyper) -> None:
        x = np.ascontiguousarray(x, dtype=np.float64)
        y = np.ascontiguousarray(y, dtype=np.float64)
        if x.ndim != 2 or y.ndim != 2 or x.shape[0] != y.shape[0]:
            raise ValueError(f"GP data shapes disagree: x {x.shape}, y {y.shape}")
        if x.shape[1] != len(hyper.length_scales):
            raise ValueError(
                f"GP input has {x.shape[1]} dims but {len(hyper.length_scales)} length scales"
            )
        self.hyper = hyper
        self._x = x
        if _has("GaussianProcess"):
            self._rust = _core.GaussianProcess.fit(x, y, _rust_hyper(hyper))
        else:
            self._rust = None
            with threadpool_limits(1):
                self._interim = _InterimGp(x, y, hyper)

    def predict(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x = np.ascontiguousarray(x, dtype=np.float64)
        if self._rust is not None:
            mean, std = self._rust.predict(x)
            # One shared kernel: the latent std is the same for every output column.
            return np.asarray(mean), np.asarray(std)[:, 0] ** 2 + self.hyper.noise_variance
        with threadpool_limits(1):
            return self._interim.predict(x)


def fit_gp(x: np.ndarray, y: np.ndarray, hyper: GpHyper) -> GpPosterior:
    """Condition the GP on ``(x, y)`` with fixed hyperparameters."""
    return GpPosterior(x, y, hyper)


def optimise_gp(x: np.ndarray, y: np.ndarray, restarts: int = 2, seed: int = 0) -> GpHyper:
    """Hyperparameters maximising the log marginal likelihood of ``(x, y)``.

    Bounded quasi-Newton (L-BFGS-B) on log-parameters from ``restarts`` starts.
    Inputs and targets are expected standardised (order-one scales).
    """
    x = np.ascontiguousarray(x, dtype=np.float64)
    y = np.ascontiguousarray(y, dtype=np.float64)
    if _has("GaussianProcess"):
        d = x.shape[1]
        start = GpHyper(1.0, 0.1, np.full(d, math.sqrt(d)))
        gp, _ = _core.GaussianProcess.optimise(
            x, y, _rust_hyper(start), restarts=restarts, seed=seed, max_iterations=_MAX_ITERATIONS,
            signal_variance_bounds=_SV_BOUNDS, length_scale_bounds=_LS_BOUNDS,
            noise_variance_bounds=_NV_BOUNDS,
        )
        h = gp.hyperparameters
        return GpHyper(float(h.signal_variance), float(h.noise_variance),
                       np.asarray(h.length_scales, dtype=np.float64))
    # Multithreaded BLAS on small matrices on a loaded 2-core box is ~20x slower.
    with threadpool_limits(1):
        return _interim_optimise(x, y, restarts, seed)


def shapley_values(scores: np.ndarray, players: list[str]) -> np.ndarray:
    """Exact Shapley values from the table of all ``2^M`` subset scores.

    ``scores[mask]`` is v(S) for the subset whose bit ``i`` marks player ``i``.
    """
    scores = np.asarray(scores, dtype=np.float64)
    m = len(players)
    if scores.shape != (1 << m,):
        raise ValueError(f"need {1 << m} subset scores for {m} players, got {scores.shape}")
    if _has("SubsetScores"):
        return np.asarray(_core.SubsetScores(players, scores).shapley().values)
    return _interim_shapley(scores, m)


_SV_BOUNDS = (1e-3, 1e2)
# Targets are standardised residuals (unit variance). With ~90 ARD length scales
# and a few hundred windows the likelihood otherwise prefers an interpolating,
# near-zero-noise fit that is overconfident and worse than the zero-order hold.
# Contact forces make it worse: out of contact the force and its residual are
# exactly zero, so the likelihood drives the noise to the bound although the
# force is noisy in contact (heteroscedastic noise; robot f_x NRMSE 2.4 against
# 0.3 with no floor). With a floor of 0.1 (the GP claims to explain at most
# 90 % of the residual variance) the oracle beats the hold on the tapping task
# (see tactile/oracle.py); 1e-2 left its forces worse than the hold.
_NV_BOUNDS = (1e-1, 1e1)
_LS_BOUNDS = (1e-2, 1e3)
_MAX_ITERATIONS = 50


def _rust_hyper(h: GpHyper):
    return _core.Hyperparameters("squared-exponential", float(h.signal_variance),
                                 np.asarray(h.length_scales, dtype=np.float64), float(h.noise_variance))


# --- interim stand-ins (until tactile._core exports these parts) -------------


class _InterimGp:
    def __init__(self, x: np.ndarray, y: np.ndarray, hyper: GpHyper) -> None:
        from scipy.linalg import cho_factor, cho_solve

        self._x = x / hyper.length_scales
        self._sv = hyper.signal_variance
        self._nv = hyper.noise_variance
        k = _se(self._x, self._x, self._sv)
        k[np.diag_indices_from(k)] += self._nv
        self._chol = cho_factor(k, lower=True)
        self._alpha = cho_solve(self._chol, y)
        self._ls = hyper.length_scales

    def predict(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        from scipy.linalg import solve_triangular

        ks = _se(x / self._ls, self._x, self._sv)
        mean = ks @ self._alpha
        v = solve_triangular(self._chol[0], ks.T, lower=True)
        var = np.maximum(self._sv - np.einsum("ij,ij->j", v, v), 0.0) + self._nv
        return mean, var


def _se(a: np.ndarray, b: np.ndarray, sv: float) -> np.ndarray:
    d2 = (a * a).sum(1)[:, None] + (b * b).sum(1)[None, :] - 2.0 * a @ b.T
    return sv * np.exp(-0.5 * np.maximum(d2, 0.0))


def _interim_optimise(x: np.ndarray, y: np.ndarray, restarts: int, seed: int) -> GpHyper:
    from scipy.linalg import cho_factor, cho_solve
    from scipy.optimize import minimize

    n, d = x.shape
    p = y.shape[1]

    def negative_lml(theta: np.ndarray) -> tuple[float, np.ndarray]:
        sv, nv = math.exp(theta[0]), math.exp(theta[1])
        ls = np.exp(theta[2:])
        xs = x / ls
        kf = _se(xs, xs, sv)
        k = kf.copy()
        k[np.diag_indices_from(k)] += nv
        try:
            chol = cho_factor(k, lower=True)
        except np.linalg.LinAlgError:
            return 1e10, np.zeros_like(theta)
        alpha = cho_solve(chol, y)
        logdet = 2.0 * np.log(np.diag(chol[0])).sum()
        lml = -0.5 * (y * alpha).sum() - 0.5 * p * logdet - 0.5 * n * p * math.log(2 * math.pi)
        w = alpha @ alpha.T - p * cho_solve(chol, np.eye(n))
        grad = np.empty_like(theta)
        grad[0] = 0.5 * (w * kf).sum()
        grad[1] = 0.5 * nv * np.trace(w)
        # sum_ab wk_ab (x_aj - x_bj)^2 = 2 sum_a x_aj^2 r_a - 2 x_j^T wk x_j, wk symmetric.
        wk = w * kf
        r = wk.sum(1)
        grad[2:] = (xs * xs).T @ r - np.einsum("aj,aj->j", xs, wk @ xs)
        return -lml, -grad

    rng = np.random.default_rng(seed)
    bounds = [tuple(map(math.log, _SV_BOUNDS)), tuple(map(math.log, _NV_BOUNDS))]
    bounds += [tuple(map(math.log, _LS_BOUNDS))] * d
    best = None
    for r in range(max(restarts, 1)):
        start = np.concatenate(
            [[0.0, math.log(0.1)], np.full(d, math.log(math.sqrt(d)))]
        )
        if r:
            start = start + rng.normal(0.0, 0.5, size=start.shape)
        res = minimize(negative_lml, start, jac=True, method="L-BFGS-B", bounds=bounds,
                       options={"maxiter": _MAX_ITERATIONS})
        if best is None or res.fun < best.fun:
            best = res
    theta = best.x
    return GpHyper(math.exp(theta[0]), math.exp(theta[1]), np.exp(theta[2:]))


def _interim_shapley(scores: np.ndarray, m: int) -> np.ndarray:
    fact = [math.factorial(k) for k in range(m + 1)]
    sizes = np.array([bin(s).count("1") for s in range(1 << m)])
    values = np.zeros(m)
    for a in range(m):
        bit = 1 << a
        for s in range(1 << m):
            if s & bit:
                continue
            k = sizes[s]
            values[a] += fact[k] * fact[m - k - 1] / fact[m] * (scores[s | bit] - scores[s])
    return values
